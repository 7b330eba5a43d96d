"""The gradient of a run's cost: the reverse-mode derivative of a chunk of RK4 steps.

A run's cost is a sum over its steps, ``J = sum_k w_k l(x_k, t_k)``, with ``l`` the load's
position error squared [m^2] and ``w_k`` the weight of step ``k`` (the step's length, or 0
past the run's end). ``adjoint_functions(kind)`` writes, beside the family's exact-measurement
chunk, ``<kind>_noiseless_adjoint_chunk``: for one chunk from its start state ``x0``, the
chunk's cost ``J_c`` and the gradient of ``J_c + lam_end . x_K`` with respect to ``x0`` and
every parameter vector, where ``lam_end`` is the adjoint of the chunk's last state (the
gradient of the rest of the run's cost with respect to it). Chained from the last chunk to
the first, starting from ``lam_end = 0``, these give the gradient of the whole run's cost,
storing only each chunk's start state (``runtime/core/adjoint.py``). CasADi's reverse mode
of the chunk (the states of every step are its outputs, so its reverse sweep reads them
rather than integrating again) generates the C.
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.agents import _agent_pair, _coupling, _lanes_rhs
from codegen.closed_loop.integrate import _chunk, _step
from codegen.closed_loop.kinds import CHUNK_STEPS, MULTIBODY, PAPER_AGENTS
from codegen.closed_loop.plant import Plant
from codegen.model import make
from symbolic.layout import LOAD_POSE, level

#: The families a gradient library is generated for (the paper's two agents in lanes).
ADJOINT_KINDS = ("paper", "swing")


def _cost(plant: Plant) -> ca.Function:
    """``<kind>_cost``: the load's position error squared [m^2] at one state and reference.

    The load's position is the plant's own: the quasi-static bar's centre from the
    end-effectors (``paper``), the swinging payload's (``swing``), as recorded in
    ``load_pos``; the reference's is ``load_pos_des``.
    """
    pose = plant.build(with_lyapunov=False)["pose"]
    error = pose["centre"] - plant.load_ref[level(LOAD_POSE, "position", 0)]
    ins = {"x": plant.x, "load_ref": plant.load_ref, **plant.inputs}
    return make(f"{plant.kind}_cost", ins, {"l": ca.sumsqr(error)})


def _adjoint_chunk(chunk: ca.Function, cost: ca.Function, params: list[str]) -> ca.Function:
    """``<chunk>``'s cost over its steps and its reverse-mode gradient (module docstring).

    Step ``k`` (1 ... K) of the chunk ends at the chunk's half-step sample ``2 k``, where its
    state's cost is taken with the weight ``step_weights[k - 1]``.
    """
    ins = {n: ca.MX.sym(n, chunk.sparsity_in(i)) for i, n in enumerate(chunk.name_in())}
    states = chunk(**ins)["x"]
    k = states.shape[1]
    refs = ins["load_ref_half_steps"][:, 2::2]
    costs = cost.map(k)(states, refs, *[ca.repmat(ins[p], 1, k) for p in params])
    weights = ca.MX.sym("step_weights", 1, k)
    lam_end = ca.MX.sym("lam_end", states.shape[0])
    total = ca.dot(weights, costs)
    chained = total + ca.dot(lam_end, states[:, k - 1])
    name = chunk.name().removesuffix("_chunk") + "_adjoint_chunk"
    symbols = [*ins.values(), weights, lam_end]
    # one reverse sweep of the chunk's Function (``reverse(1)``): 3.9x the chunk's time over
    # 100 steps, where ``ca.gradient`` of the same expression took 30x (measured)
    forward = ca.Function(f"{name}_forward", symbols, [chained, total])
    nominal = forward(*symbols)
    adjoints = forward.reverse(1)(*symbols, *nominal, 1.0, 0.0)
    wrt = ["x0", *params]
    at = {n: i for i, n in enumerate(ins)}
    return ca.Function(
        name,
        symbols,
        [nominal[1], *[ca.reshape(adjoints[at[n]], ins[n].shape) for n in wrt]],
        [*ins, "step_weights", "lam_end"],
        ["J", *[f"d_{n}" for n in wrt]],
    )


def adjoint_functions(kind: str) -> list[ca.Function]:
    """The family ``kind``'s exact-measurement chunk, its cost and its adjoint chunk.

    The chunk is the main library's ``<kind>_noiseless_chunk`` (the same Functions, so the
    same C), for the forward pass whose chunk start states the reverse sweep starts from.
    """
    if kind not in ADJOINT_KINDS:
        raise ValueError(f"{kind}: a gradient library is generated for {', '.join(ADJOINT_KINDS)}")
    plant = Plant(kind, PAPER_AGENTS)
    assert plant.plant in MULTIBODY and plant.has_lyapunov
    pair = _agent_pair(False, 2, plant.agent_variant)
    coupling = _coupling(plant)
    rhs = _lanes_rhs(plant, coupling, {2: pair}, noisy=False)
    step = _step(rhs, plant, f"{kind}_noiseless")
    chunk = _chunk(step, f"{kind}_noiseless", CHUNK_STEPS)
    cost = _cost(plant)
    return [pair, coupling, rhs, step, chunk, cost, _adjoint_chunk(chunk, cost, list(plant.inputs))]
