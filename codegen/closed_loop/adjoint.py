"""The gradient of a run's cost: its terms, and the functions of a gradient library.

A run's cost is a weighted sum over its steps of per-step terms (``COST_TERMS``),
``J = sum_t a_t sum_k w_k l_t(x_k)``: ``a_t`` the term's weight, ``w_k`` the weight of
step ``k`` (the step's length, 0 before a settle time or past the run's end), ``l_t`` a
term at the state ``x_k`` that ends the step, as the records show it (measured with the
error of the step it starts). ``adjoint_functions(kind)`` writes, for the family's
measured-state loop (its noise an input, its estimates projected when the scenario asks)
and, for the zero-order-hold families, its sampled loop, the steps that also give the
cost at their start and their reverse (``gradient``), and their chunks:

- ``<base>_grad_chunk``: ``k`` steps from ``x0``, every step's column (its end state, and
  for RK4 its stages) and each term's weighted sum (the forward pass, whose per-term
  sums a run's objective may need before its weights are known);
- ``<base>_grad_chunk_reverse``: from those columns and the adjoint ``lam_end`` of the
  chunk's last state (the gradient of the rest of the run's cost with respect to it), the
  adjoint of ``x0`` and the gradient of the chunk's cost plus ``lam_end . x_K`` with
  respect to every parameter vector;
- ``<base>_grad_chunk_tangent``: the forward pass with the forward sensitivities of a few
  parameter directions (``gradient.TANGENT_DIRECTIONS``) carried along: the terms'
  derivatives along them, without keeping anything of the run.

Chained from the last chunk to the first, starting from ``lam_end = 0``, these give the
gradient of the whole run's cost (``runtime/core/adjoint.py``).
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.agents import _agent_pair, _coupling, _lanes_rhs
from codegen.closed_loop.gradient import (
    grad_chunks,
    period_grad_reverse,
    period_grad_step,
    rk4_grad_reverse,
    rk4_grad_step,
    tangent_chunk,
    tangent_step,
)
from codegen.closed_loop.integrate import zoh_functions
from codegen.closed_loop.kinds import (
    CHUNK_STEPS,
    MULTIBODY,
    PAPER_AGENTS,
    SWINGING,
    ZOH_KINDS,
    ZOH_SUBSTEPS,
)
from codegen.closed_loop.plant import Plant
from codegen.closed_loop.records import _record
from codegen.closed_loop.vjp import coupling_vjp, lanes_rhs_vjp, pair_vjp, vjp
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


def _cost_terms(plant: Plant, effort: bool = True) -> ca.Function:
    """``<kind>_cost_terms``: ``COST_TERMS`` at one state.

    From the recorded signals' own expressions (``records._record``); the caller passes the
    parameters in effect at the state's time. Without ``effort`` (``..._cost_terms_lean``)
    that term is zero: a continuous step takes it from its agents (``_rhs_with_effort``).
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
        ca.sumsqr(rec["torque"]) + ca.sumsqr(rec["joint_torque"]) if effort else ca.SX(0),
        ca.sumsqr(ca.fmax(0, ca.fabs(rec["uav_euler"][:2, :]) - tilt_max)),
        ca.sumsqr(ca.fmax(0, tension_min - tension)),
        ca.sumsqr(ca.fmax(0, clearance - rec["obstacle_distance"])),
    )
    exo = plant.exo
    ins = {"x": plant.x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    name = f"{plant.kind}_cost_terms" + ("" if effort else "_lean")
    return make(name, {**ins, **plant.inputs, "cost_limits": limits}, {"l": terms})


def _rhs_with_effort(plant: Plant) -> tuple[list[ca.Function], dict]:
    """The rhs with the agents' effort and its product, measured and exact; what they call.

    The agents in SIMD lanes where the main library has them so (the paper's controllers
    on the multibody plants), their product in lanes too (``vjp.lanes_rhs_vjp``); the
    geometric baseline's rhs as one expression and its reverse mode (``vjp.vjp``). Returns
    the Functions and ``{noisy: (rhs, product)}``: with the measurement error an input, and
    exact (``<kind>_noiseless_...``, the controllers sharing the plant's trigonometry and
    kinematics, as the main library's exact-measurement loop).
    """
    kind = plant.kind
    out, pairs = [], {}
    if plant.plant in MULTIBODY and plant.has_lyapunov:
        coupling = _coupling(plant)
        coupling_back = coupling_vjp(coupling)
        out += [coupling, coupling_back]
        for noisy in (True, False):
            pair = _agent_pair(noisy, 2, plant.agent_variant, effort=True)
            pair_back = pair_vjp(pair)
            rhs = _lanes_rhs(plant, coupling, {2: pair}, noisy=noisy)
            rhs_back = lanes_rhs_vjp(plant, coupling, coupling_back, {2: pair_back}, noisy)
            out += [pair, pair_back, rhs, rhs_back]
            pairs[noisy] = (rhs, rhs_back)
        return out, pairs
    ex = plant.build(with_lyapunov=False)
    effort = sum(ca.sumsqr(c["applied_torque"]) + ca.sumsqr(c["applied_joint_torque"])
                 for c in ex["ctl"])  # fmt: skip
    exo = plant.exo
    base = {"x": plant.x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    for noisy in (True, False):
        outs = {"x_dot": ex["x_dot"], "effort": effort}
        ins = dict(base)
        name = f"{kind}_rhs_effort"
        if not noisy:  # the noise structurally zero (closed_loop._family's noiseless rhs)
            zero = ca.SX.zeros(exo.noise.shape)
            outs = {k: ca.substitute(v, exo.noise, zero) for k, v in outs.items()}
            del ins["noise"]
            name = f"{kind}_noiseless_rhs_effort"
        rhs = make(name, {**ins, **plant.inputs}, outs)
        rhs_back = vjp(rhs, f"{name}_vjp", ["x", *plant.inputs])
        out += [rhs, rhs_back]
        pairs[noisy] = (rhs, rhs_back)
    return out, pairs


def adjoint_functions(kind: str) -> list[ca.Function]:
    """The family ``kind``'s gradient steps and chunks (``gradient``) with what they call.

    The continuous RK4 step, measured (``<kind>``) and exact (``<kind>_noiseless``), and,
    for the zero-order-hold families, the period of ``<kind>_zoh_chunk``; each with the
    cost terms at its start.
    """
    if kind not in ADJOINT_KINDS:
        raise ValueError(f"{kind}: a gradient library is generated for {', '.join(ADJOINT_KINDS)}")
    plant = Plant(kind, PAPER_AGENTS)
    assert plant.plant in MULTIBODY
    out, rhs_pairs = _rhs_with_effort(plant)
    lean = _cost_terms(plant, effort=False)
    lean_back = vjp(lean, f"{lean.name()}_vjp", ["x", *plant.inputs])
    out += [lean, lean_back]
    for noisy, (rhs, rhs_back) in rhs_pairs.items():
        base = kind if noisy else f"{kind}_noiseless"
        step = rk4_grad_step(plant, rhs, lean, base)
        reverse = rk4_grad_reverse(plant, rhs_back, lean_back, base)
        out += [step, reverse, *grad_chunks(step, reverse, base, CHUNK_STEPS)]
        out += _tangents(step, reverse, base, CHUNK_STEPS)
    if kind in ZOH_KINDS:
        controllers, plant_rhs, period = zoh_functions(plant, plant.build(with_lyapunov=False))[:3]
        full = _cost_terms(plant)
        z_step = period_grad_step(plant, period, full)
        z_back = period_grad_reverse(plant, period, full)
        k = CHUNK_STEPS // ZOH_SUBSTEPS
        chunks = grad_chunks(z_step, z_back, f"{kind}_zoh", k)
        out += [controllers, plant_rhs, period, full, z_step, z_back, *chunks]
        out += _tangents(z_step, z_back, f"{kind}_zoh", k)
    return out


def _tangents(step: ca.Function, reverse: ca.Function, base: str, k: int) -> list[ca.Function]:
    """The tangent step of ``step`` and its chunk, by the parameters ``reverse`` gives."""
    wrt = [n.removeprefix("d_") for n in reverse.name_out()[1:]]
    tangent = tangent_step(step, wrt)
    return [tangent, tangent_chunk(tangent, base, k)]
