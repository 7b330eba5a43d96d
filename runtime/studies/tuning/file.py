"""A tuning file: the scenarios, the tuned keys with their bounds, the objective, the limits.

The tuned keys become the optimiser's variables ``u``: a ``scale = "log"`` key's element
``v = exp(u)``, a ``"linear"`` one's ``v = u (high - low)``, so that every variable moves on
a scale of about one; ``tie = true`` makes one variable of every element of a vector key.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.core.adjoint import ADJOINT_KINDS
from runtime.scenario import (
    ScenarioError,
    effective_value,
    flatten_keys,
    is_key,
    read_study_file,
    set_value,
)
from runtime.studies.campaign.runs import drawn_scenario, scenario_data
from runtime.studies.search import scenario_entries
from runtime.studies.tuning.draws import Tail, read_draws

TUNING_KEYS = (
    "name",
    "description",
    "optimizer",
    "iterations",
    "sensitivities",
    "start",
    "scenarios",
    "draws",
    "held_out",
    "fixed",
    "parameters",
    "objective",
    "penalties",
)
#: Optimisers: SciPy's L-BFGS-B, or IPOPT through CasADi's ``nlpsol`` (limited-memory
#: Hessian), both within the tuned keys' bounds.
OPTIMIZERS = ("lbfgsb", "ipopt")
#: How a point's gradient is computed: by the reverse sweep, by forward sensitivities (one
#: direction per variable), or by whichever the variables' count favours
#: (``runtime.core.adjoint.prefer_tangent``).
SENSITIVITIES = ("auto", "reverse", "forward")
#: The objective's figures, each a function of the cost terms' means after the settle time
#: (``runtime.core.adjoint``): the term and whether the figure is its root (an RMS).
OBJECTIVE = {
    "load_rms_m": "load_error_m2",
    "swing_residual_rms_m": "swing_residual_m2",
    "effort_rms_n_m": "effort_n2m2",
}
#: The penalties: each limit's cost term (a mean of its squared excess, times the weight).
PENALTIES = {
    "tilt_max_rad": "tilt_excess_rad2",
    "tension_min_n": "tension_deficit_n2",
    "clearance_min_m": "clearance_deficit_m2",
}
PARAMETER_KEYS = ("low", "high", "scale", "tie")


class TuningError(ScenarioError):
    """A tuning file that cannot be used; the message names the file and the key."""


def _fail(path, key, msg):
    raise TuningError(f"{path}: {key}: {msg}")


@dataclass(frozen=True)
class Tuned:
    """One tuned key: its start value, bounds (per element), scale and tie."""

    key: str
    start: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    log: bool
    tie: bool
    vector: bool  # a list in the scenario (else a number)

    @property
    def n_vars(self) -> int:
        """The optimiser's variables this key takes."""
        return 1 if self.tie else len(self.start)


@dataclass(frozen=True)
class Tuning:
    """A checked tuning file."""

    name: str
    path: str
    optimizer: str
    iterations: int
    scenarios: list[tuple[str, float, dict]]
    held_out: list[tuple[str, float, dict]]
    fixed: dict
    tuned: list[Tuned]
    objective: dict[str, float]
    penalties: dict[str, tuple[float, float]]  # limit name -> (limit, weight)
    sensitivities: str = "auto"
    tails: tuple[Tail, ...] = ()
    """The ``"worst"`` campaign draws (``draws.Tail``): counted apart from the weighted sum."""

    @property
    def n_vars(self) -> int:
        """The optimiser's variables."""
        return sum(t.n_vars for t in self.tuned)

    def start(self) -> np.ndarray:
        """The variables of the scenarios as written (a tied key: its elements' mean)."""
        return self.encode({t.key: list(t.start) for t in self.tuned})

    def encode(self, values: dict) -> np.ndarray:
        """Variables of ``values`` (key -> number or list)."""
        out = []
        for t in self.tuned:
            v = np.atleast_1d(np.asarray(values[t.key], float))
            u = np.log(v) if t.log else v / self._span(t)
            out += [float(u.mean())] if t.tie else list(map(float, u))
        return np.array(out)

    def decode(self, u: np.ndarray) -> dict:
        """The keys' values at variables ``u`` (a list where the scenario has one)."""
        out, i = {}, 0
        for t in self.tuned:
            part = np.full(len(t.start), u[i]) if t.tie else np.asarray(u[i : i + t.n_vars])
            i += t.n_vars
            v = np.exp(part) if t.log else part * self._span(t)
            out[t.key] = list(map(float, v)) if t.vector else float(v[0])
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The variables' lower and upper bounds."""
        lo, hi = [], []
        for t in self.tuned:
            a, b = np.asarray(t.low), np.asarray(t.high)
            if t.tie:  # one value within every element's bounds
                a, b = np.array([a.max()]), np.array([b.min()])
            lo += list(np.log(a) if t.log else a / self._span(t))
            hi += list(np.log(b) if t.log else b / self._span(t))
        return np.array(lo), np.array(hi)

    @staticmethod
    def _span(t: Tuned) -> float:
        """A linear key's unit: the width of its widest range."""
        return float(max(t.high) - min(t.low))


def _number(path, key, v, positive=False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        _fail(path, key, f"expected a number, got {v!r}")
    if positive and v <= 0:
        _fail(path, key, f"expected a number > 0, got {v!r}")
    return float(v)


def _tuned(path: Path, key: str, spec, base: dict, datas: dict) -> Tuned:
    where = f"parameters.{key}"
    if not isinstance(spec, dict) or not {"low", "high"} <= set(spec):
        _fail(path, where, "expected a table with low and high (and scale, tie)")
    extra = sorted(set(spec) - set(PARAMETER_KEYS))
    if extra:
        _fail(path, f"{where}.{extra[0]}", f"unknown key (expected {', '.join(PARAMETER_KEYS)})")
    for file, data in datas.items():
        if not is_key(data, key):
            _fail(path, where, f"not a key of {Path(file).name} (see docs/scenarios.md)")
    start = effective_value(base, key)
    items = start if isinstance(start, list) else [start]
    if not items or not all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in items
    ):  # a gradient moves numbers only
        _fail(path, where, f"a tuned key must hold numbers, its value is {start!r}")
    n = len(items)
    lo, hi = (np.broadcast_to(np.asarray(spec[b], float), (n,)) for b in ("low", "high"))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        _fail(
            path, f"{where}.high", f"expected finite low < high, got {spec['low']}, {spec['high']}"
        )
    scale = spec.get("scale", "log")
    if scale not in ("log", "linear"):
        _fail(path, f"{where}.scale", f"expected 'log' or 'linear', got {scale!r}")
    if scale == "log" and not np.all(lo > 0):
        _fail(path, f"{where}.low", "must be > 0 for scale = 'log'")
    tie = spec.get("tie", False)
    if not isinstance(tie, bool):
        _fail(path, f"{where}.tie", f"expected true or false, got {tie!r}")
    x = np.asarray(items, float)
    if np.any(x < lo) or np.any(x > hi):
        _fail(path, where, f"the scenario's value {start} lies outside [low, high]")
    return Tuned(
        key,
        tuple(map(float, x)),
        tuple(map(float, lo)),
        tuple(map(float, hi)),
        scale == "log",
        tie,
        isinstance(start, list),
    )


def _start(path: Path, start) -> dict:
    """The values of ``start``, a partial scenario file the tuning starts from (key -> value).

    Its keys are fixed unless tuned; a tuned key starts at its value there.
    """
    if start is None:
        return {}
    if not isinstance(start, str):
        _fail(path, "start", f"expected the path of a partial scenario file, got {start!r}")
    file = path.parent / start
    try:
        values = flatten_keys(tomllib.loads(file.read_text()))
    except FileNotFoundError:
        _fail(path, "start", f"no such file: {start}")
    except tomllib.TOMLDecodeError as exc:
        _fail(path, "start", f"{start}: malformed TOML: {exc}")
    if "base" in values:
        _fail(path, "start", f"{start}: a partial scenario file has no base")
    return values


def _objective(path: Path, objective, given) -> tuple[dict, dict]:
    """The ``[objective]`` figures' weights and the ``[penalties]`` (limit, weight), checked."""
    if not isinstance(objective, dict) or not objective:
        _fail(path, "objective", "expected a table of figure weights")
    for key, w in objective.items():
        if key not in OBJECTIVE:
            _fail(path, f"objective.{key}", f"expected one of {', '.join(OBJECTIVE)}")
        _number(path, f"objective.{key}", w)
    penalties = {}
    for key, spec in given.items():
        if key not in PENALTIES:
            _fail(path, f"penalties.{key}", f"expected one of {', '.join(PENALTIES)}")
        if not isinstance(spec, dict) or set(spec) != {"limit", "weight"}:
            _fail(path, f"penalties.{key}", "expected a table with limit and weight")
        penalties[key] = (
            _number(path, f"penalties.{key}.limit", spec["limit"]),
            _number(path, f"penalties.{key}.weight", spec["weight"]),
        )
    return {k: float(v) for k, v in objective.items()}, penalties


def load_tuning(path: Path) -> Tuning:
    """Read and check a tuning file (its scenarios are checked too)."""
    path = Path(path)
    required = ("name", "parameters", "objective")
    data = read_study_file(path, "tuning file", TUNING_KEYS, required, TuningError)
    optimizer = data.get("optimizer", "lbfgsb")
    if optimizer not in OPTIMIZERS:
        _fail(path, "optimizer", f"expected one of {', '.join(OPTIMIZERS)}, got {optimizer!r}")
    iterations = data.get("iterations", 50)
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        _fail(path, "iterations", f"expected a positive integer, got {iterations!r}")
    sensitivities = data.get("sensitivities", "auto")
    if sensitivities not in SENSITIVITIES:
        expected = ", ".join(SENSITIVITIES)
        _fail(path, "sensitivities", f"expected one of {expected}, got {sensitivities!r}")
    if "scenarios" not in data and "draws" not in data:
        _fail(path, "scenarios", "missing: a tuning needs [[scenarios]] or [[draws]]")
    scenarios = scenario_entries(path, data["scenarios"]) if "scenarios" in data else []
    tails: list[Tail] = []
    if "draws" in data:
        drawn, tails = read_draws(path, data["draws"], len(scenarios), _fail)
        scenarios += drawn
    held_out = scenario_entries(path, data["held_out"]) if "held_out" in data else []
    preset = _start(path, data.get("start"))
    fixed = {**preset, **flatten_keys(data.get("fixed", {}))}
    datas = {file: scenario_data(file) for file, _, _ in scenarios}
    for key in fixed:
        for file, d in datas.items():
            if not is_key(d, key):
                _fail(path, f"fixed.{key}", f"not a key of {Path(file).name}")
    for file, _, own in scenarios:
        sc = drawn_scenario(file, {**own, **fixed}, None)
        if sc.kind not in ADJOINT_KINDS:
            _fail(
                path,
                "scenarios",
                f"{Path(file).name} flies {sc.kind}; a gradient is "
                f"generated for {', '.join(ADJOINT_KINDS)}",
            )
    params = data["parameters"]
    if not isinstance(params, dict) or not params:
        _fail(path, "parameters", "expected a non-empty table of tuned keys")
    # by dotted key: nested tables down to the ones with bounds
    params = flatten_keys(params, leaf=lambda t: "low" in t or "high" in t)
    base = copy.deepcopy(scenario_data(scenarios[0][0]))
    for key, value in fixed.items():  # the start: the first scenario with the fixed values
        set_value(base, key, value)
    tuned = [_tuned(path, key, spec, base, datas) for key, spec in sorted(params.items())]
    names = {t.key for t in tuned}
    overlap = sorted(set(flatten_keys(data.get("fixed", {}))) & names)
    if overlap:
        _fail(path, f"fixed.{overlap[0]}", "also in [parameters]: a key is fixed or tuned")
    fixed = {k: v for k, v in fixed.items() if k not in names}  # tuned from its start value
    objective, penalties = _objective(path, data["objective"], data.get("penalties", {}))
    return Tuning(
        str(data["name"]),
        str(path),
        optimizer,
        iterations,
        scenarios,
        held_out,
        fixed,
        tuned,
        objective,
        penalties,
        sensitivities,
        tuple(tails),
    )
