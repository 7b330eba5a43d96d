"""One run of a campaign, drawn and flown: the work a worker does for each run.

``run_one`` draws run ``index`` and flies it (``run_values``); the helpers are shared with
the batches (``runtime.studies.campaign.batch``). Libraries and the scenario file's data
are loaded once per worker process (``_WORKER``).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from runtime.core.library import Library, team_library
from runtime.scenario import ScenarioError, read_scenario_data, scenario_from_data, set_value
from runtime.studies.campaign.file import Campaign, draw

_WORKER: dict = {}


def run_one(campaign: Campaign, index: int) -> dict:
    """Run ``index`` of the campaign; never raises for a bad draw or a diverged run."""
    values = draw(campaign, scenario_data(campaign.scenario), index)
    record = {"index": index, "seed": [campaign.seed, index], "values": values}
    return record | run_values(
        campaign.scenario,
        values | campaign.fixed_values(),
        campaign.duration_s,
        campaign.record_every,
    )


def scenario_data(path: str) -> dict:
    """A scenario file's data with its bases merged, parsed once per worker process."""
    if "base" not in _WORKER:
        _WORKER["base"] = {}
    if path not in _WORKER["base"]:
        _WORKER["base"][path] = read_scenario_data(Path(path))
    return _WORKER["base"][path]


def run_values(
    scenario: str, values: dict, duration_s: float | None, record_every: int | None
) -> dict:
    """Fly ``scenario`` with ``values`` (dotted key -> value); status and flat metrics.

    Never raises for bad values (status ``invalid``) or a diverged run.
    """
    from runtime.analysis.flight import fly

    try:
        sc = drawn_scenario(scenario, values, record_every)
        run = fly(sc, worker_library(sc), duration_s)
    except ScenarioError as exc:
        return {"status": "invalid", "error": str(exc), "metrics": {}}
    return run_summary(run)


def worker_library(sc) -> Library:
    """The library that flies ``sc``, loaded once per worker (a team's own)."""
    if "lib" not in _WORKER:
        _WORKER["lib"] = Library()
        _WORKER["teams"] = {}
    if sc.team_size is None:
        return _WORKER["lib"]
    key = (sc.kind, sc.team_size)
    if key not in _WORKER["teams"]:
        _WORKER["teams"][key] = team_library(*key)
    return _WORKER["teams"][key]


def drawn_scenario(scenario: str, values: dict, record_every: int | None):
    """The scenario with a run's ``values`` set (its start checked when it flies)."""
    data = copy.deepcopy(scenario_data(scenario))
    for key, v in values.items():
        set_value(data, key, v)
    if record_every is not None:
        set_value(data, "simulation.record_every", record_every)
    return scenario_from_data(data, Path(scenario), check_start=False)  # fly checks it


def run_summary(run) -> dict:
    """A flown run's status, criterion, flat metrics and wall time (a ``runs.jsonl`` line)."""
    m, wall = run.metrics, run.wall_s
    lp = m["load_position_error"]
    flat = {
        "load_rms_m": lp["after_settle"]["rms_m"],
        "load_max_m": lp["after_settle"]["max_m"],
        "load_max_after_step_m": lp.get("after_mass_step", {}).get("max_m"),
        "recovery_time_s": lp.get("recovery_time_s"),
        "min_obstacle_distance_m": min(m["obstacle"]["min_distance_m"]),
        "max_roll_pitch_rad": m["max_roll_pitch_rad"],
        "thrust_max_n": m["thrust_range_n"][1],
        "tension_z_min_n": m["tension_z_min_n"],
        "estimates_max_abs": m["estimates"]["max_abs"],
    }
    swing = m.get("swing")
    flat.update(
        {
            "swing_rms_m": swing and swing["rms_after_settle_m"],
            "swing_residual_rms_m": swing and swing["residual_rms_after_settle_m"],
            "slack_events": swing and sum(swing["slack_events"]),
            "min_cable_tension_n": swing and min(swing["min_tension_n"]),
        }
    )
    flat = {k: (None if v is None or not np.isfinite(v) else float(v)) for k, v in flat.items()}
    return {
        "status": m["status"],
        "criterion_passed": m["criterion"]["passed"],
        "criterion_checks": m["criterion"]["checks"],
        "metrics": flat,
        "wall_time_s": wall,
    }
