"""A tuning's objective at one point and its exact gradient, one scenario at a time.

A scenario's objective is ``F_s = sum_f a_f sqrt(J_f / T) + sum_p w_p J_p / T``: ``J`` the
run's cost terms (``runtime.core.adjoint``), ``T`` its time after the settle time, ``f``
the ``[objective]`` figures (RMS values after the settle time, as the flown metrics
``load_rms_m`` and ``swing_residual_rms_m`` at every step) and ``p`` the ``[penalties]``
(means of squared excesses). Its gradient with respect to the run's parameter vectors and
start state is one reverse sweep, the terms weighted by ``dF_s/dJ``; for a few variables,
the forward sensitivities along each variable's direction instead (``by_tangent``). The
tuned keys reach those vectors and the start state through the scenario's own reading
(``Scenario.param_arrays``, ``initial_state``); its derivative with respect to each
variable (its direction there) is a central difference of that reading, which is exact for
the keys that enter the vectors linearly and, for the others (a log-scaled key, a cable
length in the hover start), within the step's square, ``1e-12`` relative at the step
``1e-6``.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.analysis.flight import initial_state, measurement_noise
from runtime.core.adjoint import CostLimits, RunGradient, prefer_tangent
from runtime.core.library import adjoint_library
from runtime.scenario import ScenarioError
from runtime.studies.campaign.runs import drawn_scenario, worker_library
from runtime.studies.tuning.file import OBJECTIVE, PENALTIES, Tuning

#: The variables' step in the central differences of the scenario's reading.
READING_STEP = 1e-6

_ADJOINTS: dict = {}  # gradient libraries, loaded once per worker process


def _reading(tuning: Tuning, index: int, u: np.ndarray):
    """Scenario ``index`` at variables ``u``: the scenario, its parameter vectors, start."""
    file, _, own = tuning.scenarios[index]
    sc = drawn_scenario(file, {**own, **tuning.fixed, **tuning.decode(u)}, None)
    lib = worker_library(sc)
    params = sc.param_arrays(lib.parameter_fields)
    return sc, lib, params, initial_state(sc, lib, params)


def limits(tuning: Tuning) -> CostLimits:
    """The penalties' limits (the defaults where a penalty is not asked for: weight 0)."""
    given = {name: limit for name, (limit, _) in tuning.penalties.items()}
    return CostLimits(**given)


def figures(tuning: Tuning, terms: dict[str, float], counted_s: float) -> dict[str, float]:
    """The objective's figures and the penalties' means from a run's cost terms."""
    out = {f: math.sqrt(max(terms[OBJECTIVE[f]], 0.0) / counted_s) for f in OBJECTIVE}
    out |= {p: terms[PENALTIES[p]] / counted_s for p in PENALTIES}
    return out


def _value_and_weights(tuning: Tuning, terms: dict, counted_s: float):
    fig = figures(tuning, terms, counted_s)
    value = sum(a * fig[f] for f, a in tuning.objective.items())
    value += sum(w * fig[p] for p, (_, w) in tuning.penalties.items())
    weights = {}
    for f, a in tuning.objective.items():
        if fig[f] > 0:  # d sqrt(J / T) / dJ
            weights[OBJECTIVE[f]] = a / (2.0 * counted_s * fig[f])
    for p, (_, w) in tuning.penalties.items():
        weights[PENALTIES[p]] = w / counted_s
    return value, fig, weights


def _directions(tuning: Tuning, index: int, u: np.ndarray, wrt: list[str]) -> list[dict]:
    """Each variable's direction in the run's parameter vectors ``wrt`` and start state.

    The central difference of the scenario's reading, within the bounds: one-sided at a
    bound (a key outside its range reads as an error).
    """
    low, high = tuning.bounds()
    out = []
    for j in range(u.size):
        ends = (min(u[j] + READING_STEP, high[j]), max(u[j] - READING_STEP, low[j]))
        sides = []
        for end in ends:
            step = u.copy()
            step[j] = end
            _, _, p, x = _reading(tuning, index, step)
            sides.append((p, x))
        (p_up, x_up), (p_down, x_down) = sides
        span = ends[0] - ends[1]
        direction = {"x0": (x_up - x_down) / span}
        for name in wrt:
            if name != "x0":
                up, down = np.asarray(p_up[name], float), np.asarray(p_down[name], float)
                with np.errstate(invalid="ignore"):  # unmoved entries (inf ones too)
                    direction[name] = np.where(up == down, 0.0, up - down) / span
        out.append(direction)
    return out


def _run_gradient(tuning: Tuning, sc, lib, params: dict) -> RunGradient:
    if sc.kind not in _ADJOINTS:
        _ADJOINTS[sc.kind] = adjoint_library(sc.kind)
    simulation = sc.simulation
    zoh = simulation.controller == "zoh"
    winds = [a.wind for a in sc.agents]
    return RunGradient(_ADJOINTS[sc.kind], lib, sc.kind, params,
                       sc.trajectory, simulation.dt_s, winds, zoh, limits(tuning),
                       simulation.settle_time_s)  # fmt: skip


def by_tangent(tuning: Tuning) -> bool:
    """Whether a point's gradient is by forward sensitivities (``Tuning.sensitivities``)."""
    if tuning.sensitivities == "auto":
        return prefer_tangent(tuning.n_vars)
    return tuning.sensitivities == "forward"


def scenario_objective(tuning: Tuning, index: int, u: list[float], gradient: bool = True) -> dict:
    """Scenario ``index``'s ``F_s`` at ``u``, its figures and (``gradient``) dF_s/du.

    ``value`` is None for a run that cannot be read or does not stay finite (``why``). The
    gradient is the reverse sweep's, or the forward sensitivities' along each variable's
    direction (``by_tangent``); the two agree to rounding (tests/test_tune.py).
    """
    u = np.asarray(u, float)
    try:
        sc, lib, params, x0 = _reading(tuning, index, u)
    except ScenarioError as exc:
        return {"index": index, "value": None, "why": str(exc)}
    rg = _run_gradient(tuning, sc, lib, params)
    duration = sc.simulation.duration_s
    n_macro = int(round(duration / sc.simulation.dt_s)) // rg.loop.sub + 1
    noise = measurement_noise(sc, n_macro, rg.loop.n_noise // len(sc.agents))
    tangent = gradient and by_tangent(tuning)
    if tangent:
        directions = _directions(tuning, index, u, rg.wrt)
        run = rg.tangent(x0, duration, directions, noise)
    else:
        run = rg.forward(x0, duration, noise)
    if run.counted_s <= 0:
        return {"index": index, "value": None, "why": "the run ends before its settle time"}
    value, fig, weights = _value_and_weights(tuning, run.terms, run.counted_s)
    out = {"index": index, "value": value, "figures": fig, "terms": run.terms}
    if not math.isfinite(value):
        return out | {"value": None, "why": "the run does not stay finite"}
    if not gradient:
        return out
    if tangent:
        grad = sum(w * run.d_terms[t] for t, w in weights.items())
        return out | {"gradient": np.asarray(grad, float).reshape(u.size).tolist()}
    g = rg.backward(run, weights).grads
    grad = np.zeros(u.size)
    for j, direction in enumerate(_directions(tuning, index, u, rg.wrt)):
        grad[j] = float(g["x0"] @ direction["x0"])
        grad[j] += sum(float(np.sum(g[n] * d.reshape(g[n].shape)))
                       for n, d in direction.items() if n != "x0")  # fmt: skip
    return out | {"gradient": grad.tolist()}
