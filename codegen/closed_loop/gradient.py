"""The gradient's steps and chunks: a step that keeps what its reverse needs, and the reverse.

The cost of a run is taken at each step's start state ``x_k`` (with the step's measurement
error, exogenous samples and parameters: what the records show of the state that ended the
step before), weighted by the previous step's weight (``runtime/core/adjoint.py``).

- ``<step>_grad``: one step (RK4, or a zero-order-hold period) and the cost terms at its
  start; for RK4 the step's output column also holds the points its second, third and
  fourth stages evaluate the rhs at (``[x_next; X2; X3; X4]``), so that its reverse needs
  no rhs evaluation but the products; a period's column is its end state alone.
- ``<step>_grad_reverse``: from the adjoint ``lam_next`` of the step's end state, the
  adjoint of its start state and the parameters' gradients, the cost at the start seeded
  with ``term_seed``. For RK4 the reverse of the four stages is written out
  (``_rk4_reverse``), each a product of the rhs in lanes (``vjp.lanes_rhs_vjp``); for a
  period it is CasADi's reverse mode of the period (``Function.reverse(1)``).
- ``<kind>[_zoh]_grad_chunk`` and ``..._grad_chunk_reverse``: ``k`` of them in a loop,
  forwards then backwards (C: ``codegen/chunk.py``).
- ``<step>_grad_tangent`` and ``<kind>[_zoh]_grad_chunk_tangent``: forward sensitivities,
  ``TANGENT_DIRECTIONS`` directions at once: from the tangents of the start state and of
  the parameters, those of the end state and of the cost terms (CasADi's forward mode of
  the step, ``casadi.forward``); the chunk carries them over ``k`` steps with the state.
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.integrate import _mx_exo, _mx_params, _rk4_stages, _with_events
from codegen.closed_loop.kinds import PER_STEP, STAGED
from codegen.closed_loop.plant import Plant
from codegen.params import EVENTS

#: Gradient chunk name -> (its step's name, steps, "forward" or "reverse", whether the
#: step's column holds the RK4 stages): the chunks whose C ``codegen/chunk.py`` writes.
GRAD_CHUNKS: dict[str, tuple[str, int, str, bool]] = {}

#: The cost terms' count (``adjoint.COST_TERMS``) and where the effort is among them.
N_TERMS, EFFORT = 6, 2

#: Directions of a tangent step: the forward sensitivities of this many parameter
#: directions in one pass (docs/performance.md: the cost of a pass against this count).
TANGENT_DIRECTIONS = 4


def _step_inputs(plant: Plant, n_stages: int, noisy: bool = True) -> dict[str, ca.MX]:
    """A step's inputs (``integrate._step``): state, time, step, samples, parameters, events.

    Without ``noisy`` (exact measurement) there is no ``noise``.
    """
    x, t, h = ca.MX.sym("x", plant.x.shape[0]), ca.MX.sym("t"), ca.MX.sym("dt")
    exo = _mx_exo(n_stages, plant.load_ref.shape[0], plant.noise_rows, plant.n)
    if not noisy:
        del exo["noise"]
    return {"x": x, "t": t, "dt": h, **exo, **_mx_params(plant),
            "events": ca.MX.sym("events", EVENTS.size)}  # fmt: skip


def _at_stage(plant: Plant, ins: dict, k: int, rhs: bool = False) -> list[ca.MX]:
    """Exogenous inputs at stage sample ``k``: load reference, wind, noise (zero if exact).

    ``rhs``: for a right-hand side, which takes no noise without it (the noiseless one).
    """
    wind = ca.reshape(ins["wind_stages"][:, k], 3, plant.n)
    if "noise" in ins:
        noise = [ca.reshape(ins["noise"], plant.noise_rows, plant.n)]
    else:
        noise = [] if rhs else [ca.MX(plant.noise_rows, plant.n)]
    return [ins["load_ref_stages"][:, k], wind, *noise]


def rk4_grad_step(plant: Plant, rhs: ca.Function, cost: ca.Function, name: str) -> ca.Function:
    """``<name>_step_grad``: the RK4 step of ``rhs`` (``<kind>_rhs_effort``) with its stages.

    ``cost``: the terms but the effort (``adjoint._cost_terms(effort=False)``); the effort
    is the rhs's at the first stage, the step's start. An exact-measurement ``rhs``
    (``<kind>_noiseless_rhs_effort``, no noise input) gives a step without noise.
    """
    ins = _step_inputs(plant, 3, "noise" in rhs.name_in())
    limits = ca.MX.sym("cost_limits", 3)
    params = list(_with_events(plant.plant, _params(plant, ins), ins["events"], ins["t"]).values())
    efforts = {}

    def f(xx, k):
        out = rhs(xx, *_at_stage(plant, ins, k, rhs=True), *params)
        efforts.setdefault(k, out[1])  # stage 0 is the step's start
        return out[0]

    x_next, stages = _rk4_stages(f, ins["x"], ins["dt"])
    terms = cost(ins["x"], *_at_stage(plant, ins, 0), *params, limits)
    terms += ca.DM([float(i == EFFORT) for i in range(N_TERMS)]) * efforts[0]
    all_ins = {**ins, "cost_limits": limits}
    column = ca.vertcat(x_next, *stages)
    names = (list(all_ins), ["x_stages", "terms"])
    return ca.Function(f"{name}_step_grad", list(all_ins.values()), [column, terms], *names)


def _params(plant: Plant, ins: dict) -> dict[str, ca.MX]:
    return {k: ins[k] for k in plant.inputs}


def rk4_grad_reverse(
    plant: Plant, rhs_vjp: ca.Function, cost_vjp: ca.Function, name: str
) -> ca.Function:
    """``<name>_step_grad_reverse``: the reverse of ``rk4_grad_step`` (module docstring).

    ``rhs_vjp``: ``<kind>_rhs_effort_vjp``; ``cost_vjp``: the effort-free terms' product.
    """
    ins = _step_inputs(plant, 3, "noise" in rhs_vjp.name_in())
    nx = plant.x.shape[0]
    stages = ca.MX.sym("stages", 3 * nx)
    limits, seed = ca.MX.sym("cost_limits", 3), ca.MX.sym("term_seed", N_TERMS)
    lam = ca.MX.sym("lam_next", nx)
    raw = _params(plant, ins)
    effective = _with_events(plant.plant, raw, ins["events"], ins["t"])
    params = list(effective.values())
    points = [ins["x"], *(stages[i * nx : (i + 1) * nx] for i in range(3))]

    def product(i: int, s_x_dot: ca.MX, s_effort) -> dict[str, ca.MX]:
        at = _at_stage(plant, ins, (0, 1, 1, 2)[i], rhs=True)
        return rhs_vjp(points[i], *at, *params, s_x_dot, s_effort)

    d_start, d_params = _rk4_reverse(product, lam, ins["dt"], seed[EFFORT])
    c = cost_vjp(ins["x"], *_at_stage(plant, ins, 0), *params, limits, seed)
    d_start += c[0]
    d_eff = [d + c[1 + i] for i, d in enumerate(d_params)]
    # the parameters in effect at the step's time (the load-mass event) from the given ones
    d_raw = ca.reverse(params, list(raw.values()), [d_eff])[0] if params else []
    all_ins = {"x": ins["x"], "stages": stages, **{k: v for k, v in ins.items() if k != "x"},
               "cost_limits": limits, "term_seed": seed, "lam_next": lam}  # fmt: skip
    return ca.Function(f"{name}_step_grad_reverse", list(all_ins.values()), [d_start, *d_raw],
                       list(all_ins), ["lam", *(f"d_{k}" for k in raw)])  # fmt: skip


def _rk4_reverse(product, lam: ca.MX, h: ca.MX, s_effort: ca.MX):
    """The adjoint of an RK4 step's start and the parameters' from its end's ``lam``.

    The step ``x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)``, ``k_i = f(X_i)``, ``X_1 = x``,
    ``X_2 = x + h/2 k1``, ``X_3 = x + h/2 k2``, ``X_4 = x + h k3``: the adjoint ``kappa_i``
    of ``k_i`` is ``h/6 lam`` (``h/3 lam`` for the middle two) plus what ``X_{i+1}`` passes
    back; ``xi_i = J_i^T kappa_i`` (``product(i, kappa_i, ...)``, the effort seeded at
    the start only); the start's adjoint is ``lam + sum xi_i``.
    """
    sixth = h / 6
    o4 = product(3, sixth * lam, 0)
    o3 = product(2, 2 * sixth * lam + h * o4[0], 0)
    o2 = product(1, 2 * sixth * lam + 0.5 * h * o3[0], 0)
    o1 = product(0, sixth * lam + 0.5 * h * o2[0], s_effort)
    outs = (o1, o2, o3, o4)
    d_start = lam + o1[0] + o2[0] + o3[0] + o4[0]
    n_params = len(o1) - 1
    return d_start, [sum(o[1 + i] for o in outs) for i in range(n_params)]


def period_grad_step(plant: Plant, period: ca.Function, cost: ca.Function) -> ca.Function:
    """``<kind>_zoh_period_grad``: the period and the cost terms (``cost``, all) at its start."""
    ins, limits = _period_inputs(plant, period)
    params = list(_with_events(plant.plant, _params(plant, ins), ins["events"], ins["t"]).values())
    terms = cost(ins["x"], *_at_stage(plant, ins, 0), *params, limits)
    all_ins = {**ins, "cost_limits": limits}
    column = period(*ins.values())
    names = (list(all_ins), ["x_stages", "terms"])
    return ca.Function(f"{period.name()}_grad", list(all_ins.values()), [column, terms], *names)


def _period_inputs(plant: Plant, period: ca.Function) -> tuple[dict, ca.MX]:
    ins = {n: ca.MX.sym(n, period.sparsity_in(i)) for i, n in enumerate(period.name_in())}
    return ins, ca.MX.sym("cost_limits", 3)


def period_grad_reverse(plant: Plant, period: ca.Function, cost: ca.Function) -> ca.Function:
    """``<kind>_zoh_period_grad_reverse``: CasADi's reverse of ``lam . x+ + seed . terms``."""
    ins, limits = _period_inputs(plant, period)
    seed, lam = ca.MX.sym("term_seed", N_TERMS), ca.MX.sym("lam_next", plant.x.shape[0])
    params = list(_with_events(plant.plant, _params(plant, ins), ins["events"], ins["t"]).values())
    terms = cost(ins["x"], *_at_stage(plant, ins, 0), *params, limits)
    value = ca.dot(lam, period(*ins.values())) + ca.dot(seed, terms)
    all_ins = {**ins, "cost_limits": limits, "term_seed": seed, "lam_next": lam}
    symbols = list(all_ins.values())
    # one reverse sweep (``reverse(1)``) of the Function; its nominal output is not read
    adj = ca.Function(f"{period.name()}_value", symbols, [value]).reverse(1)(*symbols, 0.0, 1.0)
    at = {n: i for i, n in enumerate(all_ins)}
    wrt = list(plant.inputs)
    return ca.Function(f"{period.name()}_grad_reverse", symbols,
                       [adj[at["x"]], *(adj[at[k]] for k in wrt)],
                       list(all_ins), ["lam", *(f"d_{k}" for k in wrt)])  # fmt: skip


def grad_chunks(step: ca.Function, reverse: ca.Function, base: str, k: int) -> list[ca.Function]:
    """``<base>_grad_chunk`` and ``<base>_grad_chunk_reverse``: ``k`` steps, then back.

    Inputs given per step (``PER_STEP``) and the stage samples (``STAGED``) as for the
    main chunks (``integrate._chunk``). The forward chunk returns every step's column and
    the terms summed with ``start_weights`` (one per step); the reverse chunk takes those
    columns, ``term_weights`` and the adjoint ``lam_end`` of the last state, and returns
    the adjoint ``d_x0`` of the chunk's start and the parameters' gradients. The Functions
    are written as the loops they are (their C: ``codegen/chunk.py``).
    """
    structured = "stages" in reverse.name_in()
    ins = {}
    for i in range(step.n_in()):
        n, sp = step.name_in(i), step.sparsity_in(i)
        if n == "x":
            ins["x0"] = ca.MX.sym("x0", sp)
        elif n in STAGED:
            ins[STAGED[n]] = ca.MX.sym(STAGED[n], sp.size1(), (sp.size2() - 1) * k + 1)
        elif n in PER_STEP:
            ins[n] = ca.MX.sym(n, sp.size1(), sp.size2() * k)
        else:
            ins[n] = ca.MX.sym(n, sp)
    weights = ca.MX.sym("start_weights", 1, k)

    def args_of(j: int) -> dict[str, ca.MX]:
        out = {}
        for i in range(step.n_in()):
            n, sp = step.name_in(i), step.sparsity_in(i)
            if n in STAGED:
                n_s = sp.size2()
                out[n] = ins[STAGED[n]][:, (n_s - 1) * j : (n_s - 1) * j + n_s]
            elif n in PER_STEP:
                out[n] = ins[n][:, j * sp.size2() : (j + 1) * sp.size2()]
            elif n != "x":
                out[n] = ins[n]
        return out

    nx = ins["x0"].shape[0]
    x, cols, total = ins["x0"], [], 0
    for j in range(k):
        col, terms = step(x, *args_of(j).values())
        cols.append(col)
        total += weights[j] * terms
        x = col[:nx]
    fwd_ins = {**ins, "start_weights": weights}
    forward = ca.Function(f"{base}_grad_chunk", list(fwd_ins.values()),
                          [ca.horzcat(*cols), total], list(fwd_ins), ["x", "terms"])  # fmt: skip
    states = ca.MX.sym("x", step.sparsity_out(0).size1(), k)
    term_weights = ca.MX.sym("term_weights", N_TERMS)
    lam_end = ca.MX.sym("lam_end", nx)
    lam, sums = lam_end, None
    for j in reversed(range(k)):
        start = ins["x0"] if j == 0 else states[:nx, j - 1]
        extra = {"stages": states[nx:, j]} if structured else {}
        out = reverse(x=start, **extra, **args_of(j), term_seed=term_weights * weights[j],
                      lam_next=lam)  # fmt: skip
        lam = out["lam"]
        grads = [out[n] for n in reverse.name_out()[1:]]
        sums = grads if sums is None else [a + b for a, b in zip(sums, grads, strict=True)]
    rev_ins = {"x0": ins["x0"], "x": states, **{n: v for n, v in ins.items() if n != "x0"},
               "start_weights": weights, "term_weights": term_weights,
               "lam_end": lam_end}  # fmt: skip
    backward = ca.Function(f"{base}_grad_chunk_reverse", list(rev_ins.values()), [lam, *sums],
                           list(rev_ins), ["d_x0", *reverse.name_out()[1:]])  # fmt: skip
    GRAD_CHUNKS[forward.name()] = (step.name(), k, "forward", structured)
    GRAD_CHUNKS[backward.name()] = (reverse.name(), k, "reverse", structured)
    return [forward, backward]


def tangent_step(step: ca.Function, wrt: list[str], m: int = TANGENT_DIRECTIONS) -> ca.Function:
    """``<step>_tangent``: ``step`` (``<...>_step_grad``) with ``m`` forward sensitivities.

    Inputs ``step``'s, then ``dx`` (the start state's tangents, one column per direction)
    and ``d_<name>`` for each parameter vector of ``wrt`` (its tangents side by side);
    outputs the end state ``x_next``, its tangents ``dx_next``, the ``terms`` and their
    tangents ``d_terms`` (CasADi's forward mode, ``casadi.forward``, of the step's graph).
    """
    ins = {n: ca.MX.sym(n, step.sparsity_in(i)) for i, n in enumerate(step.name_in())}
    nx = ins["x"].shape[0]
    column, terms = step(*ins.values())
    seeds = {"dx": ca.MX.sym("dx", nx, m)}
    seeds |= {f"d_{n}": ca.MX.sym(f"d_{n}", ins[n].shape[0], ins[n].shape[1] * m) for n in wrt}
    by = ["x", *wrt]

    def direction(j: int) -> list[ca.MX]:
        return [s[:, j * ins[n].shape[1] : (j + 1) * ins[n].shape[1]]
                for n, s in zip(by, seeds.values(), strict=True)]  # fmt: skip

    seeded = [direction(j) for j in range(m)]
    tangents = ca.forward([column[:nx], terms], [ins[n] for n in by], seeded)
    outs = {"x_next": column[:nx], "dx_next": ca.horzcat(*(t[0] for t in tangents)),
            "terms": terms, "d_terms": ca.horzcat(*(t[1] for t in tangents))}  # fmt: skip
    all_ins = {**ins, **seeds}
    return ca.Function(f"{step.name()}_tangent", list(all_ins.values()), list(outs.values()),
                       list(all_ins), list(outs))  # fmt: skip


def tangent_chunk(tangent: ca.Function, base: str, k: int) -> ca.Function:
    """``<base>_grad_chunk_tangent``: ``k`` steps of ``tangent`` from ``x0`` and ``dx0``.

    Inputs as the forward chunk's (``grad_chunks``), then ``dx0`` and the parameters'
    tangents (``d_<name>``, fixed over the chunk); outputs the last state ``x`` and its
    tangents ``dx``, the terms summed with ``start_weights`` and their tangents so summed.
    Written as the loop it is (C: ``codegen/chunk.py``).
    """
    ins = {}
    for i in range(tangent.n_in()):
        n, sp = tangent.name_in(i), tangent.sparsity_in(i)
        if n == "x":
            ins["x0"] = ca.MX.sym("x0", sp)
        elif n == "dx":
            continue
        elif n in STAGED:
            ins[STAGED[n]] = ca.MX.sym(STAGED[n], sp.size1(), (sp.size2() - 1) * k + 1)
        elif n in PER_STEP:
            ins[n] = ca.MX.sym(n, sp.size1(), sp.size2() * k)
        elif not n.startswith("d_"):
            ins[n] = ca.MX.sym(n, sp)
    ins["start_weights"] = ca.MX.sym("start_weights", 1, k)
    ins["dx0"] = ca.MX.sym("dx0", tangent.sparsity_in(tangent.index_in("dx")))
    for i in range(tangent.n_in()):
        if tangent.name_in(i).startswith("d_"):
            ins[tangent.name_in(i)] = ca.MX.sym(tangent.name_in(i), tangent.sparsity_in(i))
    x, dx, total, d_total = ins["x0"], ins["dx0"], 0, 0
    for j in range(k):
        args = {}
        for i in range(tangent.n_in()):
            n, sp = tangent.name_in(i), tangent.sparsity_in(i)
            if n in STAGED:
                n_s = sp.size2()
                args[n] = ins[STAGED[n]][:, (n_s - 1) * j : (n_s - 1) * j + n_s]
            elif n in PER_STEP:
                args[n] = ins[n][:, j * sp.size2() : (j + 1) * sp.size2()]
            elif n not in ("x", "dx"):
                args[n] = ins[n]
        out = tangent(x=x, dx=dx, **args)
        x, dx = out["x_next"], out["dx_next"]
        w = ins["start_weights"][j]
        total, d_total = total + w * out["terms"], d_total + w * out["d_terms"]
    chunk = ca.Function(f"{base}_grad_chunk_tangent", list(ins.values()), [x, dx, total, d_total],
                        list(ins), ["x", "dx", "terms", "d_terms"])  # fmt: skip
    GRAD_CHUNKS[chunk.name()] = (tangent.name(), k, "tangent", False)
    return chunk
