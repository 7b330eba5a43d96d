"""Flying a campaign's runs: in this process, on local processes or on Dask.

Each run is appended to ``runs.jsonl`` as it finishes (``run_campaign``).
"""

from __future__ import annotations

import copy
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import fields
from pathlib import Path

import numpy as np

from runtime.core.library import ROOT, Library, team_library
from runtime.scenario import (
    CriterionParams,
    ScenarioError,
    read_scenario_data,
    scenario_from_data,
    set_value,
)
from runtime.studies.campaign.file import Campaign, draw, load_campaign
from runtime.studies.campaign.report import summarize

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

    if "lib" not in _WORKER:
        _WORKER["lib"] = Library()
        _WORKER["teams"] = {}
    data = copy.deepcopy(scenario_data(scenario))
    for key, v in values.items():
        set_value(data, key, v)
    if record_every is not None:
        set_value(data, "simulation.record_every", record_every)
    try:
        sc = scenario_from_data(data, Path(scenario), check_start=False)  # fly checks it
        lib = _WORKER["lib"]
        if sc.team_size is not None:  # a team's own library, loaded once per worker
            key = (sc.kind, sc.team_size)
            if key not in _WORKER["teams"]:
                _WORKER["teams"][key] = team_library(*key)
            lib = _WORKER["teams"][key]
        run = fly(sc, lib, duration_s)
    except ScenarioError as exc:
        return {"status": "invalid", "error": str(exc), "metrics": {}}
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


def read_runs(path: Path) -> dict[int, dict]:
    """Finished runs in ``runs.jsonl`` by index; a torn last line (a kill) is ignored."""
    runs = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            runs[int(rec["index"])] = rec
    return runs


def execute(campaign: Campaign, indices: list[int], workers: int, scheduler: str | None):
    """Yield run results as they finish, on Dask, local processes, or in this process."""
    if scheduler:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(scheduler, timeout="30s") as client:
            futures = client.map(run_one, [campaign] * len(indices), indices, pure=False)
            for fut in dask_completed(futures):
                yield fut.result()
        return
    if workers <= 1:
        for i in indices:
            yield run_one(campaign, i)
        return
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_one, campaign, i) for i in indices]
        for fut in as_completed(futures):
            yield fut.result()


def run_campaign(
    campaign: Campaign,
    out_dir: Path,
    workers: int,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict:
    """Run every missing run of the campaign into ``out_dir``; returns the summary."""
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    runs_path = out_dir / "runs.jsonl"
    done = read_runs(runs_path) if resume else {}
    if not resume and runs_path.exists():
        runs_path.unlink()
    if resume and runs_path.exists():  # rewrite without a torn last line before appending
        runs_path.write_text("".join(json.dumps(done[i]) + "\n" for i in sorted(done)))
    todo = [i for i in range(campaign.runs) if i not in done]
    failures = sum(1 for r in done.values() if r["status"] != "completed")
    sc = scenario_from_data(read_scenario_data(Path(campaign.scenario)), Path(campaign.scenario))
    if sc.team_size is not None:  # built here once if missing, not by each worker at once
        team_library(sc.kind, sc.team_size)
    start = time.perf_counter()
    bar = tqdm(
        total=campaign.runs,
        initial=len(done),
        unit="run",
        disable=not progress,
        desc=campaign.name,
        dynamic_ncols=True,
    )
    with open(runs_path, "a") as f:
        for rec in execute(campaign, todo, workers, scheduler):
            f.write(json.dumps(rec) + "\n")
            f.flush()
            done[rec["index"]] = rec
            failures += rec["status"] != "completed"
            bar.update(1)
            bar.set_postfix(failures=failures)
    bar.close()
    elapsed = time.perf_counter() - start
    summary = summarize(campaign, done, len(todo), elapsed, workers if not scheduler else None)
    summary["criterion"]["limits"] = criterion_limits(campaign)
    summary["provenance"] = campaign_provenance(campaign)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def criterion_limits(campaign: Campaign) -> dict[str, float]:
    """Each run's criterion bounds: the scenario's ``[criterion]`` with the campaign's over it."""
    data = copy.deepcopy(scenario_data(campaign.scenario))
    for key, v in campaign.fixed_values().items():
        set_value(data, key, v)
    sc = scenario_from_data(data, Path(campaign.scenario))
    return {f.name: float(getattr(sc.criterion, f.name)) for f in fields(CriterionParams)}


def benchmark_campaign(n_runs: int, workers: int = 2, name: str = "robustness") -> dict:
    """Throughput of ``n_runs`` runs of 10 s of campaign ``name`` on local workers."""
    import tempfile

    camp = load_campaign(ROOT / "scenarios" / "campaigns" / f"{name}.toml")
    camp = Campaign(**{**camp.__dict__, "runs": n_runs, "duration_s": 10.0})
    with tempfile.TemporaryDirectory() as tmp:
        s = run_campaign(camp, Path(tmp), workers, progress=False)
    return {
        "campaign": name,
        "runs": n_runs,
        "duration_s": 10.0,
        "workers": workers,
        "elapsed_s": s["elapsed_s"],
        "runs_per_s": s["runs_per_s"],
    }


def campaign_provenance(campaign: Campaign) -> dict:
    """What produced the campaign: its file and hash, and its scenario's provenance."""
    import hashlib

    from runtime.io.provenance import provenance

    lib = _WORKER.get("lib") or Library()
    path = Path(campaign.path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    base = provenance(Path(campaign.scenario), [], campaign.duration_s, lib)
    base.pop("command")  # each run's own command is in "worst"
    return {"campaign": str(path), "campaign_sha256": digest, **base}
