"""The gradient of a run's cost: the reverse-mode derivative of a chunk of RK4 steps.

A run's cost is a weighted sum over its steps of per-step terms (``COST_TERMS``),
``J = sum_t a_t sum_k w_k l_t(x_k, t_k)``: ``a_t`` the term's weight, ``w_k`` the weight of
step ``k`` (the step's length, 0 before a settle time or past the run's end), ``l_t`` a term
taken at the state that ends the step. ``adjoint_functions(kind)`` writes, for the family's
measured-state chunk ``<kind>_chunk`` (its noise an input, its estimates projected when the
scenario asks) and, for the zero-order-hold families, ``<kind>_zoh_chunk``:

- ``<chunk>_terms``: the chunk's states and each term's sum over its steps (the forward
  pass, whose per-term sums a run's objective may need before its weights are known);
- ``<chunk>_adjoint``: for one chunk from its start state ``x0``, the gradient of
  ``J_c + lam_end . x_K`` (``J_c`` the chunk's cost) with respect to ``x0`` and every
  parameter vector,
  ``lam_end`` the adjoint of the chunk's last state (the gradient of the rest of the run's
  cost with respect to it).

Chained from the last chunk to the first, starting from ``lam_end = 0``, these give the
gradient of the whole run's cost, storing only each chunk's start state
(``runtime/core/adjoint.py``). CasADi's reverse mode of the chunk (``Function.reverse(1)``;
the states of every step are its outputs, so its reverse sweep reads them rather than
integrating again) generates the C.
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.agents import _agent_pair
from codegen.closed_loop.integrate import _with_events
from codegen.closed_loop.kinds import MULTIBODY, PAPER_AGENTS, SWINGING, ZOH_KINDS
from codegen.closed_loop.plant import Plant
from codegen.closed_loop.records import _record
from codegen.model import make

#: The families a gradient library is generated for: the paper's controller on both
#: plants, the load-aware one and the geometric baseline on the swinging plant.
ADJOINT_KINDS = ("paper", "swing", "swing_load_aware", "swing_geometric")

#: The per-step terms of a run's cost, each taken at the state ending a step (units in the
#: names): the load's position error squared; its swing that no plan intends (the record
#: ``swing_residual``, zero on the quasi-static plant); the control effort, every agent's
#: applied body and joint torques squared; and three smooth (continuously differentiable)
#: penalties, zero inside their limit (``COST_LIMITS``): each vehicle's roll and pitch past
#: the tilt limit, each cable's tension below the minimum, each agent's closest obstacle
#: distance below the clearance, squared and summed.
COST_TERMS = (
    "load_error_m2",
    "swing_residual_m2",
    "effort_n2m2",
    "tilt_excess_rad2",
    "tension_deficit_n2",
    "clearance_deficit_m2",
)

#: The limits of the penalties, the input ``cost_limits``.
COST_LIMITS = ("tilt_max_rad", "tension_min_n", "clearance_min_m")


def _cost_terms(plant: Plant) -> ca.Function:
    """``<kind>_cost_terms``: ``COST_TERMS`` at one state.

    From the recorded signals' own expressions (``records._record``); the caller passes the
    parameters in effect at the state's time.
    """
    ex = plant.build(with_lyapunov=False)
    rec = _record(plant, ex)
    limits = ca.SX.sym("cost_limits", len(COST_LIMITS))
    tilt_max, tension_min, clearance = (limits[i] for i in range(len(COST_LIMITS)))
    swinging = plant.plant in SWINGING
    # the cables' tensions: the swinging plant's own; the quasi-static bar's, their norms
    tension = rec["cable_tension"] if swinging else ca.sqrt(ca.sum1(rec["tension"] ** 2))
    terms = ca.vertcat(
        ca.sumsqr(rec["load_pos"] - rec["load_pos_des"]),
        ca.sumsqr(rec["swing_residual"]) if swinging else ca.SX(0),
        ca.sumsqr(rec["torque"]) + ca.sumsqr(rec["joint_torque"]),
        ca.sumsqr(ca.fmax(0, ca.fabs(rec["uav_euler"][:2, :]) - tilt_max)),
        ca.sumsqr(ca.fmax(0, tension_min - tension)),
        ca.sumsqr(ca.fmax(0, clearance - rec["obstacle_distance"])),
    )
    exo = plant.exo
    ins = {"x": plant.x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    return make(f"{plant.kind}_cost_terms", {**ins, **plant.inputs, "cost_limits": limits},
                {"l": terms})  # fmt: skip


def _adjoint_chunk(chunk: ca.Function, terms: ca.Function, plant: Plant) -> list[ca.Function]:
    """``<chunk>_terms`` and ``<chunk>_adjoint`` (module docstring).

    Column ``k`` (1 ... K) of the chunk's states ends its step (or period) at the half-step
    sample ``s k``, ``s`` the half steps per column; the term is taken there with the
    parameters in effect at its time and the measurement error the next step holds.
    """
    ins = {n: ca.MX.sym(n, chunk.sparsity_in(i)) for i, n in enumerate(chunk.name_in())}
    states = chunk(**ins)["x"]
    k = states.shape[1]
    stride = (ins["load_ref_half_steps"].shape[1] - 1) // k
    at_end = slice(stride, None, stride)
    t_end = ins["t"] + stride / 2 * ins["dt"]
    params = {n: ins[n] for n in plant.inputs}
    effective = _with_events(plant.plant, params, ins["events"], t_end)
    wind = ins["wind_half_steps"][:, at_end]
    limits = ca.MX.sym("cost_limits", len(COST_LIMITS))
    # the state ending step k is measured with the error of step k + 1 (the controller's
    # measurement of it, as recorded): the chunk's errors shifted, the next chunk's first last
    noise_end = ca.MX.sym("noise_end", ins["noise"].shape[0])
    measured = ca.horzcat(ins["noise"][:, 1:], noise_end)
    per_step = terms.map(k)(
        states,
        ins["load_ref_half_steps"][:, at_end],
        ca.reshape(wind, 3, plant.n * k),
        ca.reshape(measured, plant.noise_rows, plant.n * k),
        *[
            v if v.shape[1] == k * params[n].shape[1] else ca.repmat(v, 1, k)
            for n, v in effective.items()
        ],
        ca.repmat(limits, 1, k),
    )
    weights = ca.MX.sym("step_weights", 1, k)
    sums = ca.mtimes(per_step, weights.T)  # each term's weighted sum over the steps
    base = chunk.name()
    forward = ca.Function(
        f"{base}_terms",
        [*ins.values(), noise_end, weights, limits],
        [states, sums],
        [*ins, "noise_end", "step_weights", "cost_limits"],
        ["x", "terms"],
    )
    term_weights = ca.MX.sym("term_weights", len(COST_TERMS))
    lam_end = ca.MX.sym("lam_end", states.shape[0])
    total = ca.dot(term_weights, sums)
    chained = total + ca.dot(lam_end, states[:, k - 1])
    symbols = [*ins.values(), noise_end, weights, limits, term_weights, lam_end]
    names = [*ins, "noise_end", "step_weights", "cost_limits", "term_weights", "lam_end"]
    # one reverse sweep of the chunk's Function (``reverse(1)``): 3.9x the chunk's time over
    # 100 steps, where ``ca.gradient`` of the same expression took 30x (measured). The
    # reverse integrates the chunk again itself: its nominal outputs are not read (zeros
    # give the same gradient to the bit, measured), so none are computed, and the chunk's
    # cost is the forward pass's.
    value = ca.Function(f"{base}_value", symbols, [chained])
    adjoints = value.reverse(1)(*symbols, 0.0, 1.0)
    wrt = ["x0", *plant.inputs]
    at = {n: i for i, n in enumerate(ins)}
    adjoint = ca.Function(
        f"{base}_adjoint",
        symbols,
        [ca.reshape(adjoints[at[n]], ins[n].shape) for n in wrt],
        names,
        [f"d_{n}" for n in wrt],
    )
    return [forward, adjoint]


def adjoint_functions(kind: str) -> list[ca.Function]:
    """The family ``kind``'s measured-state chunks, the cost terms and their adjoints.

    The chunks are the main library's ``<kind>_chunk`` and ``<kind>_zoh_chunk`` (the same
    Functions, so the same C) with the Functions they call.
    """
    if kind not in ADJOINT_KINDS:
        raise ValueError(f"{kind}: a gradient library is generated for {', '.join(ADJOINT_KINDS)}")
    plant = Plant(kind, PAPER_AGENTS)
    assert plant.plant in MULTIBODY
    from codegen.closed_loop import _family  # the package imports this module

    pairs = {noisy: {2: _agent_pair(noisy, 2, plant.agent_variant)} for noisy in (True, False)}
    # the measured-state loops and what they call (their C calls them by name): not the
    # records, the exact-measurement loop or the software-in-the-loop plant
    unused = ("record", "noiseless", "plant_period", "measurement")
    family = {f.name(): f for f in _family(plant, {plant.agent_variant: pairs})}
    called = [f for name, f in family.items() if not any(u in name for u in unused)]
    exact_pair, noisy_pair = pairs[False][2], pairs[True][2]
    called = [f for f in called if f.name() != exact_pair.name()]
    if plant.has_lyapunov and noisy_pair.name() not in family:  # the agents in lanes
        called.append(noisy_pair)
    terms = _cost_terms(plant)
    out = [*called, terms]
    for name in (f"{kind}_chunk", f"{kind}_zoh_chunk"):
        if name in family:
            out += _adjoint_chunk(family[name], terms, plant)
    assert (f"{kind}_zoh_chunk" in family) == (kind in ZOH_KINDS)
    return out
