"""Several runs of one family in one loop (Monte Carlo): their agents share SIMD lanes.

A campaign's runs of one scenario differ in parameters, start, noise and wind, not in
structure. ``batch_functions(kind, runs)`` writes the family ``kind`` for ``runs`` runs side
by side: the state is the runs' states stacked, each run's load ties its own agents through
the family's coupling (called once per run), and the agents of all runs go through the
lanes (``lane_groups`` over ``2 runs`` agents, each lane reading its own run's ``world`` and
``obstacle``). Every lane performs the scalar agent's operations and every run's coupling
is the family's, so each run is bit-identical to the same run flown alone (tested).

Inputs are the single run's, stacked: a per-agent parameter vector has one column per
agent of every run (run-major), a shared one (``load``, ``world``, ``obstacle``, ...) one
column per run; ``events`` one column per run; the stage samples and the noise stack the
runs' rows. The step's time and its length are common to all runs.
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.agents import _agent_pair, _coupling, lane_groups
from codegen.closed_loop.integrate import _chunk, _rk4, _with_events
from codegen.closed_loop.kinds import CHUNK_STEPS, MULTIBODY, PAPER_AGENTS, SWINGING
from codegen.closed_loop.plant import Plant
from codegen.params import EVENTS
from symbolic import closed_loop as cl

#: The families a batch is generated for: the multibody ones whose agents run in lanes.
BATCH_KINDS = ("paper", "swing")


def _per_agent_inputs(plant: Plant) -> set[str]:
    """The parameter inputs with one column per agent (the others: one per run)."""
    return {k for k, v in plant.inputs.items() if v.shape[1] == plant.n and plant.n > 1}


def _batch_params(plant: Plant, runs: int) -> dict[str, ca.MX]:
    """The batch's parameter symbols: per-agent ones (size, n runs), the rest (size, runs)."""
    per_agent = _per_agent_inputs(plant)
    return {
        k: ca.MX.sym(k, v.shape[0], (plant.n if k in per_agent else 1) * runs)
        for k, v in plant.inputs.items()
    }


def _run_params(plant: Plant, params: dict[str, ca.MX], r: int) -> dict[str, ca.MX]:
    """Run ``r``'s columns of the batch's parameters."""
    per_agent, n = _per_agent_inputs(plant), plant.n
    return {
        k: (v[:, n * r : n * (r + 1)] if k in per_agent else v[:, r]) for k, v in params.items()
    }


def _name(plant: Plant, runs: int, noisy: bool) -> str:
    """``<kind>_batch<runs>``, or ``<kind>_noiseless_batch<runs>`` (exact measurement)."""
    return f"{plant.kind}_batch{runs}" if noisy else f"{plant.kind}_noiseless_batch{runs}"


def _batch_rhs(
    plant: Plant, coupling: ca.Function, lanes: dict, runs: int, widest: int, noisy: bool
):
    """``<name>_rhs``: each run's coupling, then all runs' agents in the lanes.

    Without ``noisy`` the exact-measurement agents (``_agent_pair(False, ...)``), as the
    family's ``<kind>_noiseless_rhs``.
    """
    n, n_x = plant.n, plant.x.shape[0]
    params = _batch_params(plant, runs)
    ins = {
        "x": ca.MX.sym("x", n_x * runs),
        "load_ref": ca.MX.sym("load_ref", plant.load_ref.shape[0], runs),
        "wind": ca.MX.sym("wind", 3, n * runs),
        **({"noise": ca.MX.sym("noise", plant.noise_rows, n * runs)} if noisy else {}),
        **params,
    }
    per_agent_keys = ("x", "tension", "p_d", "v_d", "a_d", "arm_v_d", "arm_a_d", "trig")
    columns: dict[str, list] = {}
    extras = []
    for r in range(runs):
        run = {
            "x": ins["x"][n_x * r : n_x * (r + 1)],
            "load_ref": ins["load_ref"][:, r],
            **_run_params(plant, params, r),
        }
        noise = ins["noise"][:, n * r : n * (r + 1)] if noisy else ca.MX(plant.noise_rows, n)
        if plant.cable_noise is not None:  # the payload measurement's errors
            run["cable_noise"], run["agent_noise"] = noise[cl.N_NOISE :, :], noise[: cl.N_NOISE, :]
        c = coupling(**{k: run[k] for k in coupling.name_in()})
        given = {
            "x": ca.reshape(run["x"][: cl.N_AGENT * n], cl.N_AGENT, n),
            **{k: c[k] for k in per_agent_keys[1:] if k in c},
            # each lane its own run's: repeated for the run's agents
            **{k: ca.repmat(run[k], 1, n) for k in ("world", "obstacle")},
        }
        for k, v in given.items():
            columns.setdefault(k, []).append(v)
        tail = []
        if plant.plant in SWINGING:
            tail.append(c["payload_rate"])
        if plant.n_filter:
            tail.append(c["filter_rate"])
        extras.append(tail)
    per_agent = {k: ca.horzcat(*v) for k, v in columns.items()}
    # already one column per agent of every run, run-major: handed on whole, as slicing
    # them by run and joining the slices again costs a copy of each (the controller's 96
    # gains per agent) in every stage, measured
    per_agent.update({k: ins[k] for k in ("uav", "limits", "arm", "arm_nominal", "ctrl")})
    agents_only = n_x == cl.N_AGENT * n  # no payload or filter states: x is the agents'
    if agents_only:
        per_agent["x"] = ca.reshape(ins["x"], cl.N_AGENT, n * runs)
    per_agent["wind"] = ins["wind"]
    if noisy:
        rows = ins["noise"]
        per_agent["noise"] = rows if plant.noise_rows == cl.N_NOISE else rows[: cl.N_NOISE, :]
    parts = []
    for group in lane_groups(n * runs, widest):
        whole = group == list(range(n * runs))
        out = lanes[len(group)](**{k: v if whole else v[:, group] for k, v in per_agent.items()})[
            "x_dot"
        ]
        kept = len(dict.fromkeys(group))
        parts.append(out if kept == len(group) else out[:, :kept])
    agents = ca.horzcat(*parts)
    x_dot = ca.vec(agents) if agents_only else ca.vertcat(
        *[ca.vertcat(ca.vec(agents[:, n * r : n * (r + 1)]), *extras[r]) for r in range(runs)]
    )  # fmt: skip
    name = f"{_name(plant, runs, noisy)}_rhs"
    return ca.Function(name, list(ins.values()), [x_dot], list(ins), ["x_dot"])


def _batch_step(rhs: ca.Function, plant: Plant, runs: int, noisy: bool) -> ca.Function:
    """``<name>_step``: one RK4 step of every run, as the family's ``_step``.

    Each run's load-mass event applies from its own ``events`` column.
    """
    n, n_ref = plant.n, plant.load_ref.shape[0]
    x, t, h = ca.MX.sym("x", rhs.size1_in(0)), ca.MX.sym("t"), ca.MX.sym("dt")
    exo = {
        "load_ref_stages": ca.MX.sym("load_ref_stages", n_ref * runs, 3),
        "wind_stages": ca.MX.sym("wind_stages", 3 * n * runs, 3),
        **({"noise": ca.MX.sym("noise", plant.noise_rows * n * runs)} if noisy else {}),
    }
    events = ca.MX.sym("events", EVENTS.size, runs)
    params = _batch_params(plant, runs)
    by_run = [_run_params(plant, params, r) for r in range(runs)]
    at_t = [_with_events(plant.plant, p, events[:, r], t) for r, p in enumerate(by_run)]
    # the parameters an event does not change are handed on whole (no copy per step)
    args = {k: params[k] if all(a[k] is p[k] for a, p in zip(at_t, by_run, strict=True))
            else ca.horzcat(*[a[k] for a in at_t]) for k in params}  # fmt: skip
    if noisy:
        args["noise"] = ca.reshape(exo["noise"], plant.noise_rows, n * runs)

    def f(xx, k):
        load_ref = ca.reshape(exo["load_ref_stages"][:, k], n_ref, runs)
        wind = ca.reshape(exo["wind_stages"][:, k], 3, n * runs)
        return rhs(x=xx, load_ref=load_ref, wind=wind, **args)["x_dot"]

    ins = {"x": x, "t": t, "dt": h, **exo, **params, "events": events}
    name = f"{_name(plant, runs, noisy)}_step"
    return ca.Function(name, list(ins.values()), [_rk4(f, x, h, 1)], list(ins), ["x_next"])


def batch_functions(kind: str, runs: int, widest: int = 8) -> list[ca.Function]:
    """The family ``kind`` (``BATCH_KINDS``) for ``runs`` runs in one loop.

    The lanes Functions (each lane its own run's ``world`` and ``obstacle``), the family's
    coupling, the batch's rhs, RK4 step and chunk, with measurement errors
    (``<kind>_batch<runs>_*``) and exact (``<kind>_noiseless_batch<runs>_*``), as the
    family's loops. The records are the family's own, per run (the runtime calls the main
    library's on each run's states).
    """
    if kind not in BATCH_KINDS:
        raise ValueError(f"{kind}: a batch is generated for {', '.join(BATCH_KINDS)}")
    plant = Plant(kind, PAPER_AGENTS)
    assert plant.plant in MULTIBODY and plant.has_lyapunov
    widths = sorted({len(g) for g in lane_groups(plant.n * runs, widest)})
    coupling = _coupling(plant)
    out = [coupling]
    for noisy in (True, False):
        lanes = {w: _agent_pair(noisy, w, plant.agent_variant, shared=()) for w in widths}
        rhs = _batch_rhs(plant, coupling, lanes, runs, widest, noisy)
        step = _batch_step(rhs, plant, runs, noisy)
        out += [*lanes.values(), rhs, step, _chunk(step, _name(plant, runs, noisy), CHUNK_STEPS)]
    return out
