"""A campaign file and its draws.

Its keys and distributions are checked (``load_campaign``); each run draws its values
from its own seed (``draw_values``).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from runtime.scenario import (
    CriterionParams,
    ScenarioError,
    effective_value,
    read_scenario_data,
    read_study_file,
    scenario_from_data,
)

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "log_uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "scale_uniform": ("low", "high"),
    "scale_normal": ("mean", "std"),
    "choice": ("values",),
}
#: Optional key of every distribution: ``tie = true`` draws one value for every element of
#: a vector key (the same gain on every axis).
OPTIONAL = ("tie",)
CAMPAIGN_KEYS = (
    "name",
    "scenario",
    "runs",
    "seed",
    "duration_s",
    "record_every",
    "parameters",
    "criterion",
)
#: Metrics kept per run, and whether larger is worse (for the worst-run ranking).
METRICS = {
    "load_rms_m": True,
    "load_max_m": True,
    "load_max_after_step_m": True,
    "recovery_time_s": True,
    "min_obstacle_distance_m": False,
    "max_roll_pitch_rad": True,
    "thrust_max_n": True,
    "tension_z_min_n": False,
    "estimates_max_abs": True,
    "swing_rms_m": True,
    "swing_residual_rms_m": True,
    "slack_events": True,
    "min_cable_tension_n": False,
}


class CampaignError(ScenarioError):
    """A campaign file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Campaign:
    """A checked campaign file."""

    name: str
    path: str
    scenario: str
    runs: int
    seed: int
    duration_s: float | None
    record_every: int | None
    parameters: dict
    criterion: dict = field(default_factory=dict)
    """The campaign's own pass-criterion bounds over the scenario's (``[criterion]``)."""

    def fixed_values(self) -> dict:
        """The values every run sets besides its draws: ``{dotted key: value}``."""
        return {f"criterion.{k}": v for k, v in self.criterion.items()}


def _fail(path, key, msg):
    raise CampaignError(f"{path}: {key}: {msg}")


def load_campaign(path: Path) -> Campaign:
    """Read and check a campaign file (its scenario is checked too)."""
    path = Path(path)
    required = ("name", "scenario", "runs", "seed")
    data = read_study_file(path, "campaign file", CAMPAIGN_KEYS, required, CampaignError)
    if not isinstance(data["runs"], int) or isinstance(data["runs"], bool) or data["runs"] < 1:
        _fail(path, "runs", f"expected a positive integer, got {data['runs']!r}")
    if not isinstance(data["seed"], int) or isinstance(data["seed"], bool) or data["seed"] < 0:
        _fail(path, "seed", f"expected a non-negative integer, got {data['seed']!r}")
    duration = data.get("duration_s")
    if duration is not None and (
        not isinstance(duration, int | float) or not math.isfinite(duration) or duration <= 0
    ):
        _fail(path, "duration_s", f"must be a positive number, got {duration!r}")
    rec = data.get("record_every")
    if rec is not None and (not isinstance(rec, int) or rec < 1):
        _fail(path, "record_every", f"expected a positive integer, got {rec!r}")
    scenario = (path.parent / data["scenario"]).resolve()
    base = read_scenario_data(scenario)
    scenario_from_data(copy.deepcopy(base), scenario)  # the base scenario must be valid
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        _fail(path, "parameters", "expected a table")
    for key, spec in params.items():
        where = f"parameters.{key}"
        if not isinstance(spec, dict) or "dist" not in spec:
            _fail(path, where, "expected a table with 'dist' and its parameters")
        kind = spec["dist"]
        if kind not in DISTRIBUTIONS:
            _fail(
                path, f"{where}.dist", f"expected one of {', '.join(DISTRIBUTIONS)}, got {kind!r}"
            )
        for arg in DISTRIBUTIONS[kind]:
            if arg not in spec:
                _fail(path, f"{where}.{arg}", f"missing for dist = {kind!r}")
        extra = set(spec) - {"dist", *DISTRIBUTIONS[kind], *OPTIONAL}
        if extra:
            _fail(path, f"{where}.{sorted(extra)[0]}", "unknown key")
        check_distribution(path, where, spec)
        if effective_value(base, key) is None:
            _fail(path, where, "not a key of the scenario (see docs/scenarios.md)")
    crit = data.get("criterion", {})
    if not isinstance(crit, dict):
        _fail(path, "criterion", "expected a table")
    known = [f.name for f in fields(CriterionParams)]
    for key, v in crit.items():
        if key not in known:
            _fail(path, f"criterion.{key}", f"unknown key (expected one of {', '.join(known)})")
        if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
            _fail(path, f"criterion.{key}", f"expected a number, got {v!r}")
    return Campaign(
        name=str(data["name"]),
        path=str(path),
        scenario=str(scenario),
        runs=int(data["runs"]),
        seed=int(data["seed"]),
        duration_s=None if duration is None else float(duration),
        record_every=rec,
        parameters=params,
        criterion={k: float(v) for k, v in crit.items()},
    )


def check_distribution(path, where: str, spec: dict) -> None:
    """The numbers of one distribution: ``low < high`` (both positive for ``log_uniform``)."""
    kind = spec["dist"]
    if "tie" in spec and not isinstance(spec["tie"], bool):
        _fail(path, f"{where}.tie", f"expected true or false, got {spec['tie']!r}")
    if kind == "choice":
        if not isinstance(spec["values"], list) or not spec["values"]:
            _fail(path, f"{where}.values", "expected a non-empty list")
        return
    a, b = (spec[k] for k in DISTRIBUTIONS[kind])
    for name, v in zip(DISTRIBUTIONS[kind], (a, b), strict=True):
        items = v if isinstance(v, list) else [v]  # one number, or one per element
        ok = bool(items) and all(
            not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x)
            for x in items
        )
        if not ok:
            _fail(path, f"{where}.{name}", f"expected a finite number or a list, got {v!r}")
    lo, hi = np.asarray(a, float), np.asarray(b, float)
    if kind in ("uniform", "log_uniform", "scale_uniform") and not np.all(lo < hi):
        _fail(path, f"{where}.high", f"must be > low ({a}), got {b}")
    if kind == "log_uniform" and not np.all(lo > 0):
        _fail(path, f"{where}.low", f"must be > 0 for a log-uniform draw, got {a}")
    if kind in ("normal", "scale_normal") and not np.all(hi >= 0):
        _fail(path, f"{where}.std", f"must be >= 0, got {b}")


def draw_values(parameters: dict, base: dict, seed: list[int]) -> dict:
    """Values of ``parameters`` (``{dotted key: distribution}``) drawn from ``seed``.

    Keys in sorted order, each from the same generator; ``tie``: one draw for every element
    of a vector key. Returns ``{dotted key: value}`` shaped as the scenario's value.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    out = {}
    for key in sorted(parameters):
        spec = parameters[key]
        kind = spec["dist"]
        current = effective_value(base, key)
        full = np.shape(current)
        shape = () if spec.get("tie", False) else full
        if kind == "uniform":
            v = rng.uniform(spec["low"], spec["high"], shape)
        elif kind == "log_uniform":
            v = np.exp(rng.uniform(np.log(spec["low"]), np.log(spec["high"]), shape))
        elif kind == "normal":
            v = rng.normal(spec["mean"], spec["std"], shape)
        elif kind == "scale_uniform":
            v = np.asarray(current, float) * rng.uniform(spec["low"], spec["high"])
        elif kind == "scale_normal":
            v = np.asarray(current, float) * rng.normal(spec["mean"], spec["std"])
        else:
            v = np.asarray(spec["values"])[rng.integers(len(spec["values"]))]
        if kind not in ("scale_uniform", "scale_normal"):
            v = np.broadcast_to(v, full)
        out[key] = np.asarray(v).tolist()
    return out


def draw(campaign: Campaign, base: dict, index: int) -> dict:
    """The parameter values of run ``index``: ``{dotted key: value}``, reproducible."""
    return draw_values(campaign.parameters, base, [campaign.seed, index])
