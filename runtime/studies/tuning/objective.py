"""A tuning's objective at one point and its exact gradient, one scenario at a time.

A scenario's objective is ``F_s = sum_f a_f sqrt(J_f / T) + sum_p w_p J_p / T``: ``J`` the
run's cost terms (``runtime.core.adjoint``), ``T`` its time after the settle time, ``f``
the ``[objective]`` figures (RMS values after the settle time, as the flown metrics
``load_rms_m`` and ``swing_residual_rms_m`` at every step) and ``p`` the ``[penalties]``
(means of squared excesses). Its gradient with respect to the run's parameter vectors and
start state is one reverse sweep, the terms weighted by ``dF_s/dJ``. The tuned keys reach
those vectors and the start state through the scenario's own reading (``Scenario.param_arrays``,
``initial_state``); its derivative with respect to each variable is a central difference of
that reading, which is exact for the keys that enter the vectors linearly and, for the
others (a log-scaled key, a cable length in the hover start), within the step's square,
``1e-12`` relative at the step ``1e-6``.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.analysis.flight import initial_state, measurement_noise
from runtime.core.adjoint import CostLimits, RunGradient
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


def scenario_objective(tuning: Tuning, index: int, u: list[float], gradient: bool = True) -> dict:
    """Scenario ``index``'s ``F_s`` at ``u``, its figures and (``gradient``) dF_s/du.

    ``value`` is None for a run that cannot be read or does not stay finite (``why``).
    """
    u = np.asarray(u, float)
    try:
        sc, lib, params, x0 = _reading(tuning, index, u)
    except ScenarioError as exc:
        return {"index": index, "value": None, "why": str(exc)}
    if sc.kind not in _ADJOINTS:
        _ADJOINTS[sc.kind] = adjoint_library(sc.kind)
    simulation = sc.simulation
    zoh = simulation.controller == "zoh"
    winds = [a.wind for a in sc.agents]
    rg = RunGradient(
        _ADJOINTS[sc.kind],
        lib,
        sc.kind,
        params,
        sc.trajectory,
        simulation.dt_s,
        winds,
        zoh,
        limits(tuning),
        simulation.settle_time_s,
    )
    n_macro = int(round(simulation.duration_s / simulation.dt_s)) // rg.loop.sub + 1
    noise = measurement_noise(sc, n_macro, rg.loop.n_noise // len(sc.agents))
    fwd = rg.forward(x0, simulation.duration_s, noise)
    if fwd.counted_s <= 0:
        return {"index": index, "value": None, "why": "the run ends before its settle time"}
    value, fig, weights = _value_and_weights(tuning, fwd.terms, fwd.counted_s)
    out = {"index": index, "value": value, "figures": fig, "terms": fwd.terms}
    if not math.isfinite(value):
        return out | {"value": None, "why": "the run does not stay finite"}
    if not gradient:
        return out
    g = rg.backward(fwd, weights).grads
    grad = np.zeros(u.size)
    low, high = tuning.bounds()
    for j in range(u.size):  # through the scenario's reading, by central differences
        # within the bounds: one-sided at a bound (a key outside its range reads as an error)
        ends = (min(u[j] + READING_STEP, high[j]), max(u[j] - READING_STEP, low[j]))
        sides = []
        for end in ends:
            step = u.copy()
            step[j] = end
            _, _, p, x = _reading(tuning, index, step)
            sides.append((p, x))
        (p_up, x_up), (p_down, x_down) = sides
        d = float(g["x0"] @ (x_up - x_down))
        for name, gv in g.items():
            if name != "x0":
                up, down = np.asarray(p_up[name], float), np.asarray(p_down[name], float)
                with np.errstate(invalid="ignore"):  # unmoved entries (inf ones too)
                    diff = np.where(up == down, 0.0, up - down)
                d += float(np.sum(gv * diff.reshape(gv.shape)))
        grad[j] = d / (ends[0] - ends[1])
    return out | {"gradient": grad.tolist()}
