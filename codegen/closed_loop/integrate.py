"""RK4 steps, chunks of steps, the zero-order-hold loop and the scheduled events."""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.kinds import (
    CHUNK_STEPS,
    CHUNKS,
    PAPER_AGENTS,
    PER_STEP,
    STAGED,
    SWINGING,
    ZOH_SUBSTEPS,
)
from codegen.closed_loop.plant import Plant
from codegen.model import make
from codegen.params import (
    EVENTS,
    LOAD,
    PAYLOAD,
)
from symbolic import closed_loop as cl


def _mx_params(plant: Plant) -> dict[str, ca.MX]:
    return {k: ca.MX.sym(k, v.sparsity()) for k, v in plant.inputs.items()}


def _mx_exo(
    n_stages: int, n_ref: int = cl.N_REF, noise_rows: int = cl.N_NOISE, n: int = PAPER_AGENTS
) -> dict:
    return {
        "load_ref_stages": ca.MX.sym("load_ref_stages", n_ref, n_stages),
        "wind_stages": ca.MX.sym("wind_stages", 3 * n, n_stages),
        "noise": ca.MX.sym("noise", noise_rows * n),
    }


def _rk4(f, x, h, n_sub: int):
    """``n_sub`` RK4 steps of ``x' = f(x, stage)``, stages 0, 1, ..., 2 n_sub at half steps."""
    for j in range(n_sub):
        x = _rk4_stages(f, x, h, j)[0]
    return x


def _rk4_stages(f, x, h, j: int = 0):
    """One RK4 step from stage ``2 j``: its end, and the points of its 2nd to 4th stages."""
    k1 = f(x, 2 * j)
    x2 = x + 0.5 * h * k1
    k2 = f(x2, 2 * j + 1)
    x3 = x + 0.5 * h * k2
    k3 = f(x3, 2 * j + 1)
    x4 = x + h * k3
    k4 = f(x4, 2 * j + 2)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), (x2, x3, x4)


def _step(rhs: ca.Function, plant: Plant, name: str) -> ca.Function:
    """One RK4 step calling ``rhs`` four times (MX, so the C calls rather than inlines it).

    ``load_ref_stages`` (20x3, or 30x3 for the load-aware references) and ``wind_stages``
    (6x3: both agents' forces, stacked) are
    the inputs at ``t``, ``t + dt/2`` and ``t + dt``; ``noise`` (18) is held over the step.
    For the paper plant the load mass of the whole step is chosen at its start from
    ``events``, so the mass step happens exactly at the first step starting at or after
    ``load_mass_step_time``. ``name`` is ``kind`` or ``kind_noiseless`` (an ``rhs``
    without the noise input).
    """
    x, t, h = ca.MX.sym("x", rhs.size1_in(0)), ca.MX.sym("t"), ca.MX.sym("dt")
    exo = _mx_exo(3, plant.load_ref.shape[0], plant.noise_rows, plant.n)
    with_noise = "noise" in rhs.name_in()
    if not with_noise:
        del exo["noise"]
    events = ca.MX.sym("events", EVENTS.size)
    params = _mx_params(plant)
    args = _with_events(plant.plant, params, events, t)
    fixed = list(args.values())
    noise = [ca.reshape(exo["noise"], plant.noise_rows, plant.n)] if with_noise else []

    def f(xx, k):
        wind = ca.reshape(exo["wind_stages"][:, k], 3, plant.n)
        return rhs(xx, exo["load_ref_stages"][:, k], wind, *noise, *fixed)

    ins = {"x": x, "t": t, "dt": h, **exo, **params, "events": events}
    return ca.Function(
        f"{name}_step", list(ins.values()), [_rk4(f, x, h, 1)], list(ins), ["x_next"]
    )


def _chunk(step: ca.Function, kind: str, k: int, name: str | None = None) -> ca.Function:
    """``k`` steps of ``step`` in one call; returns every state (n x k).

    Inputs that change per step (``PER_STEP``) are given for all ``k`` steps side by side;
    the rest once. A stage input of ``n_s`` columns (the samples at the step's half steps,
    ``STAGED``) is given as the ``(n_s - 1) k + 1`` samples at every half step of the chunk:
    step ``j`` reads columns ``(n_s - 1) j ... (n_s - 1) j + n_s - 1``, so consecutive steps
    share their end sample and the runtime fills the buffer with one contiguous copy of its
    trajectory samples. The Function (a ``mapaccum``) defines the chunk and its manifest
    entry; its C is a plain loop over the step (``codegen/chunk.py``), because
    ``mapaccum``'s C copies every fixed input ``k`` times and every state through its
    nested blocks.
    """
    acc = step.mapaccum(f"{name or kind + '_step'}_acc", k)
    per_step = set(PER_STEP)
    ins, args = {}, []
    for i in range(step.n_in()):
        n, sp = step.name_in(i), step.sparsity_in(i)
        if i == 0:
            ins["x0"] = ca.MX.sym("x0", sp)
            args.append(ins["x0"])
        elif n in STAGED:
            n_s = sp.size2()
            ins[STAGED[n]] = ca.MX.sym(STAGED[n], sp.size1(), (n_s - 1) * k + 1)
            cols = [(n_s - 1) * j + s for j in range(k) for s in range(n_s)]
            args.append(ins[STAGED[n]][:, cols])
        elif n in per_step:
            ins[n] = ca.MX.sym(n, sp.size1(), sp.size2() * k)
            args.append(ins[n])
        else:
            ins[n] = ca.MX.sym(n, sp)
            args.append(ca.repmat(ins[n], 1, k))
    chunk = ca.Function(name or f"{kind}_chunk", list(ins.values()), [acc(*args)], list(ins), ["x"])
    CHUNKS[chunk.name()] = (step.name(), k)
    return chunk


def zoh_functions(plant: Plant, ex_fast: dict) -> list[ca.Function]:
    """The controllers sampled every ``ZOH_SUBSTEPS`` steps, their inputs held in between.

    ``<kind>_zoh_period``: at the period's start each controller computes its inputs and
    its state rate from the (noisy) measurement; the plant runs ``ZOH_SUBSTEPS`` RK4 steps
    with those inputs held; the controller state advances by forward Euler over the period
    (a discrete-time implementation, as on an embedded computer). The controller state is
    each agent's (references, command filter, estimates) and, for the load-aware
    references, their correction filter; the payload measurement's lag is the sensor's and
    runs with the plant. Also ``<kind>_controllers``, ``<kind>_plant_rhs`` (the plant with
    held inputs), ``<kind>_plant_period`` (the plant alone over a period, for the
    software-in-the-loop program) and ``<kind>_zoh_chunk``.
    """
    kind, n = plant.kind, plant.n
    x, exo = plant.x, plant.exo
    ctl = ex_fast["ctl"]
    ctrl_out = {
        "thrust": ca.vertcat(*[c["thrust"] for c in ctl]),
        "torque": ca.horzcat(*[c["torque"] for c in ctl]),
        "joint_torque": ca.horzcat(*[c["joint_torque"] for c in ctl]),
        "xc_dot": ca.vertcat(*[c["xc_dot"] for c in ctl]),
    }
    if plant.n_filter:
        ctrl_out["filter_rate"] = plant.filter_rate[: plant.n_filter]
    base = {"x": x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    controllers = make(f"{kind}_controllers", {**base, **plant.inputs}, ctrl_out)
    held_ex = plant.build(with_lyapunov=False, held=True)
    plant_rhs = make(
        f"{kind}_plant_rhs", {**base, **plant.held, **plant.inputs}, {"x_dot": held_ex["x_dot"]}
    )

    sub = ZOH_SUBSTEPS
    xs, t, h = ca.MX.sym("x", x.numel()), ca.MX.sym("t"), ca.MX.sym("dt")
    exo_mx = _mx_exo(2 * sub + 1, plant.load_ref.shape[0], plant.noise_rows, n)
    events = ca.MX.sym("events", EVENTS.size)
    params = _mx_params(plant)
    fixed = list(_with_events(plant.plant, params, events, t).values())
    noise = ca.reshape(exo_mx["noise"], plant.noise_rows, n)
    wind0 = ca.reshape(exo_mx["wind_stages"][:, 0], 3, n)
    c = controllers(xs, exo_mx["load_ref_stages"][:, 0], wind0, noise, *fixed)
    u = c[:3]

    def f(xx, k):
        wind = ca.reshape(exo_mx["wind_stages"][:, k], 3, n)
        return plant_rhs(xx, exo_mx["load_ref_stages"][:, k], wind, noise, *u, *fixed)

    x_end = _rk4(f, xs, h, sub)
    # controller states: forward Euler over the period (the plant rhs leaves them still)
    n_xc = cl.N_AGENT - cl.N_PLANT
    xc_step = ca.MX.zeros(x.numel())
    for i in range(n):
        lo = cl.N_AGENT * i + cl.N_PLANT
        xc_step[lo : lo + n_xc] = c[3][n_xc * i : n_xc * (i + 1)]
    if plant.n_filter:
        block = cl.reference_filter_slice(plant.n_filter, n)
        xc_step[block] = c[4]
    x_next = x_end + sub * h * xc_step
    ins = {"x": xs, "t": t, "dt": h, **exo_mx, **params, "events": events}
    period = ca.Function(f"{kind}_zoh_period", list(ins.values()), [x_next], list(ins), ["x_next"])
    k_periods = CHUNK_STEPS // sub
    # the plant alone over one period, driven by held inputs (the software-in-the-loop
    # program flies the packaged controller on it): the same RK4 as the period above
    held = {k: ca.MX.sym(k, v.sparsity()) for k, v in plant.held.items()}
    u_held = list(held.values())

    def f_held(xx, k):
        wind = ca.reshape(exo_mx["wind_stages"][:, k], 3, n)
        return plant_rhs(xx, exo_mx["load_ref_stages"][:, k], wind, noise, *u_held, *fixed)

    ins_plant = {"x": xs, "t": t, "dt": h, **exo_mx, **held, **params, "events": events}
    plant_period = ca.Function(
        f"{kind}_plant_period", list(ins_plant.values()), [_rk4(f_held, xs, h, sub)],
        list(ins_plant), ["x_next"],
    )  # fmt: skip
    return [
        controllers, plant_rhs, period, plant_period,
        _chunk(period, kind, k_periods, f"{kind}_zoh_chunk"),
    ]  # fmt: skip


def _with_events(kind: str, params: dict[str, ca.MX], events: ca.MX, t: ca.MX) -> dict:
    """The parameters in effect at ``t`` (a scalar or a row of times).

    The load-mass step changes the quasi-static load's mass (``paper``) or the payload's,
    with its inertia (``swing``); the design plant has no load.
    """
    args = dict(params)
    if kind == "paper":
        args["load"] = _event_load(params["load"], events, t)
    if kind in SWINGING:
        args["payload"] = _event_payload(params["payload"], events, t)
    return args


def _event_payload(payload: ca.MX, events: ca.MX, t: ca.MX) -> ca.MX:
    """The ``payload`` vector at times ``t``.

    After the step its mass is ``load_mass_after`` and its inertia tensor scales with it.
    """
    n = t.size2()
    mass = payload[PAYLOAD.index("mass")]
    ratio = ca.if_else(
        t >= events[EVENTS.index("load_mass_step_time")],
        ca.repmat(events[EVENTS.index("load_mass_after")] / mass, 1, n),
        ca.DM.ones(1, n),
    )
    # the vector's mass, then its six inertia entries, then the cables (``payload_vector``)
    entries = [PAYLOAD.index(f"inertia_{e}") for e in ("xx", "yy", "zz", "xy", "xz", "yz")]
    inertia = slice(entries[0], entries[-1] + 1)
    assert PAYLOAD.index("mass") == 0 and entries == list(range(inertia.start, inertia.stop))
    return ca.vertcat(
        mass * ratio, ca.repmat(payload[inertia], 1, n) * ca.repmat(ratio, len(entries), 1),
        ca.repmat(payload[inertia.stop :], 1, n),
    )  # fmt: skip


def _event_load(load: ca.MX, events: ca.MX, t: ca.MX) -> ca.MX:
    """The ``load`` vector in effect at times ``t`` (a scalar or a row): one column per time.

    The mass switches at ``load_mass_step_time``; a step uses the value at its start.
    """
    n = t.size2()
    mass = ca.if_else(
        t >= events[EVENTS.index("load_mass_step_time")],
        ca.repmat(events[EVENTS.index("load_mass_after")], 1, n),
        ca.repmat(load[LOAD.index("mass")], 1, n),
    )
    # the mass is the vector's first field; the others do not change
    others = slice(LOAD.index("mass") + 1, LOAD.size)
    assert others.start == 1
    rest = ca.repmat(load[others], 1, n)
    return ca.vertcat(mass, rest)
