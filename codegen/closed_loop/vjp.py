"""Vector-Jacobian products of the closed loop's right-hand sides, for the gradient of a run.

``vjp(f, name, wrt)``: for an SX Function ``f``, the Function of ``f``'s inputs and a seed
``s_<output>`` per output giving ``d_<input>``, the seeds' product with the outputs'
Jacobian, for the inputs ``wrt`` (CasADi's reverse mode of the expression graph: it holds
its own forward sweep, so no nominal output is passed).

``lanes_rhs_vjp``: the same for a right-hand side whose agents run in SIMD lanes
(``agents._lanes_rhs``), built by hand from its parts, since CasADi's reverse of the MX
right-hand side would evaluate the agents once more for their nominal outputs and then
reverse them in scalar code: the coupling (its outputs are the agents' inputs), each group's
agents' product in lanes (one agent's ``vjp``, ``lanes.pair_function``), the coupling's
product seeded with what the agents gave back; the adjoints summed by input.
"""

from __future__ import annotations

import casadi as ca

from codegen import lanes as simd
from codegen.closed_loop.agents import lane_groups
from codegen.closed_loop.integrate import _mx_params
from codegen.closed_loop.kinds import SX
from codegen.closed_loop.plant import Plant
from codegen.model import make
from symbolic import closed_loop as cl


def vjp(f: ca.Function, name: str, wrt: list[str] | None = None) -> ca.Function:
    """``name``: ``f``'s inputs and ``s_<output>`` seeds -> ``d_<input>`` for ``wrt``.

    ``wrt``: the inputs to differentiate by, all of them unless given.
    """
    syms = [SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = f.call(syms)
    seeds = {f"s_{f.name_out(j)}": SX.sym(f"s_{f.name_out(j)}", f.sparsity_out(j))
             for j in range(f.n_out())}  # fmt: skip
    wrt = list(f.name_in()) if wrt is None else wrt
    adj = ca.reverse(outs, [syms[f.index_in(n)] for n in wrt], [list(seeds.values())])[0]
    ins = {**dict(zip(f.name_in(), syms, strict=True)), **seeds}
    return make(name, ins, {f"d_{n}": a for n, a in zip(wrt, adj, strict=True)})


#: Inputs no gradient is taken by: the exogenous signals and the measurement errors.
_NOT_DIFFERENTIATED = ("load_ref", "wind", "noise", "agent_noise", "cable_noise")


def coupling_vjp(coupling: ca.Function) -> ca.Function:
    """``<kind>_coupling_vjp``: the coupling's product, by every input but the signals."""
    wrt = [n for n in coupling.name_in() if n not in _NOT_DIFFERENTIATED]
    return vjp(coupling, f"{coupling.name()}_vjp", wrt)


def pair_vjp(pair: ca.Function) -> ca.Function:
    """The agents' product in lanes: one agent's ``vjp`` in ``pair``'s lanes (``..._vjp``)."""
    one, shared, lanes = simd.registered(pair.name())
    wrt = [n for n in one.name_in() if n not in _NOT_DIFFERENTIATED]
    single = vjp(one, f"{one.name()}_vjp", wrt)
    return simd.pair_function(single, f"{pair.name()}_vjp", set(shared), lanes)


#: The coupling's outputs the agents read (``agents._lanes_rhs``).
_TO_AGENTS = ("tension", "p_d", "v_d", "a_d", "arm_v_d", "arm_a_d", "trig")


def lanes_rhs_vjp(
    plant: Plant,
    coupling: ca.Function,
    coupling_vjp: ca.Function,
    pairs_vjp: dict[int, ca.Function],
    noisy: bool = True,
    widest: int = 4,
) -> ca.Function:
    """``<kind>_rhs_effort_vjp``: the product of the measured-state rhs with its effort.

    Inputs: the rhs's (``x``, ``load_ref``, ``wind``, ``noise``, the parameter vectors) and
    the seeds ``s_x_dot``, ``s_effort``; outputs ``d_x`` and ``d_<vector>`` for every
    parameter vector (``pairs_vjp[lanes]``: ``pair_vjp`` of the effort pair of each width).
    Without ``noisy``: ``<kind>_noiseless_rhs_effort_vjp``, exact measurement, no noise.
    """
    n, nx = plant.n, plant.x.shape[0]
    ins = {
        "x": ca.MX.sym("x", nx),
        "load_ref": ca.MX.sym("load_ref", plant.load_ref.shape[0]),
        "wind": ca.MX.sym("wind", 3, n),
        **({"noise": ca.MX.sym("noise", plant.noise_rows, n)} if noisy else {}),
        **_mx_params(plant),
    }
    lam, s_effort = ca.MX.sym("s_x_dot", nx), ca.MX.sym("s_effort")
    given = dict(ins)
    if plant.cable_noise is not None:  # the payload measurement's errors (exact: zero)
        rows = plant.noise_rows - cl.N_NOISE
        given["cable_noise"] = ins["noise"][cl.N_NOISE :, :] if noisy else ca.MX(rows, n)
        given["agent_noise"] = ins["noise"][: cl.N_NOISE, :] if noisy else ca.MX(cl.N_NOISE, n)
    c_args = {k: given[k] for k in coupling.name_in()}
    c = coupling(**c_args)
    per_agent = {
        "x": ca.reshape(ins["x"][: cl.N_AGENT * n], cl.N_AGENT, n),
        **{k: c[k] for k in _TO_AGENTS if k in c},
        **{k: ins[k] for k in ("wind", "uav", "limits", "arm", "arm_nominal", "ctrl")},
        **({"noise": ins["noise"][: cl.N_NOISE, :]} if noisy else {}),
    }
    lam_agents = ca.reshape(lam[: cl.N_AGENT * n], cl.N_AGENT, n)
    back: dict[str, list] = {}  # d_<input> of the agents, their columns in agent order
    for group in lane_groups(n, widest):
        kept = len(dict.fromkeys(group))
        pad = len(group) - kept  # padded lanes repeat the last agent: no seed
        args = {k: v[:, group] for k, v in per_agent.items()}
        args.update({"world": ins["world"], "obstacle": ins["obstacle"]})
        args["s_x_dot"] = ca.horzcat(lam_agents[:, group[:kept]], ca.MX(cl.N_AGENT, pad))
        args["s_effort"] = ca.horzcat(ca.repmat(s_effort, 1, kept), ca.MX(1, pad))
        out = pairs_vjp[len(group)](**args)
        for key, v in out.items():
            back.setdefault(key.removeprefix("d_"), []).append(v[:, :kept] if pad else v)
    back_cat = {k: ca.horzcat(*v) for k, v in back.items()}
    seeds, offset = {}, cl.N_AGENT * n
    for name in coupling.name_out():
        if name in _TO_AGENTS:
            seeds[f"s_{name}"] = back_cat[name]
        else:  # the payload's and the references' filter rates, after the agents' states
            size = coupling.numel_out(coupling.index_out(name))
            seeds[f"s_{name}"] = lam[offset : offset + size]
            offset += size
    assert offset == nx, "the rhs's layout: agents, payload, filter (agents._lanes_rhs)"
    cv = coupling_vjp(**c_args, **seeds)
    d_x = cv["d_x"] + ca.vertcat(ca.vec(back_cat["x"]), ca.MX(nx - cl.N_AGENT * n, 1))
    grads = {"d_x": d_x}
    for key, sym in _mx_params(plant).items():
        total = ca.MX.zeros(sym.sparsity())
        if key in back_cat:  # shared inputs: one column per agent, summed
            part = back_cat[key]
            total += ca.sum2(part) if sym.shape[1] == 1 and part.shape[1] > 1 else part
        if f"d_{key}" in cv:
            total += cv[f"d_{key}"]
        grads[f"d_{key}"] = total
    all_ins = {**ins, "s_x_dot": lam, "s_effort": s_effort}
    name = f"{plant.kind}_rhs_effort_vjp" if noisy else f"{plant.kind}_noiseless_rhs_effort_vjp"
    return ca.Function(name, list(all_ins.values()),
                       list(grads.values()), list(all_ins), list(grads))  # fmt: skip
