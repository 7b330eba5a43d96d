"""The agents in SIMD lanes: the coupling that ties them, the agents' lanes Function, its rhs."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from codegen import lanes as simd
from codegen.closed_loop.integrate import _mx_params
from codegen.closed_loop.kinds import SWINGING, SX
from codegen.closed_loop.plant import Plant, _agent_models
from codegen.model import make
from codegen.optimize import trigonometry_as_input
from codegen.params import (
    ARM,
    CTRL,
    LIMITS,
    OBSTACLE,
    UAV,
    WORLD,
)
from codegen.unpack import (
    arm_model,
    gravity,
    load_params,
)
from symbolic import closed_loop as cl
from symbolic.layout import COORDINATES


def lane_groups(n: int, widest: int = 4) -> list[list[int]]:
    """The agents' groups, each one call of the agents' Function of its width (lanes).

    ``widest`` lanes at a time while more than half of them are filled, then half as
    wide, down to a pair: with 8 lanes, 5 to 8 agents in one call, 3 or 4 in a quad, 1 or
    2 in a pair (a padded lane repeats the group's last agent, its result dropped). Two
    agents are one pair, as the paper's two.
    """
    groups, first = [], 0
    while first < n:
        left, width = n - first, widest
        while width > 2 and left <= width // 2:
            width //= 2
        take = min(width, left)
        groups.append([first + k for k in range(take)] + [first + take - 1] * (width - take))
        first += take
    return groups


#: The agents' Function of each lane count is ``<variant>_[noisy_]agent_<group>``.
GROUP_NAMES = {2: "pair", 4: "quad", 8: "octet"}


def _coupling(plant: Plant) -> ca.Function:
    """``<kind>_coupling``: what ties the agents together, for a multibody plant.

    Each cable's force on the load (``closed_loop.load_coupling``, or for ``swing`` the
    payload's cables and its rate, ``closed_loop.swing_coupling``), each agent's references,
    and the sine and cosine of each agent's angles, which the two-lane agents read instead of
    computing them again.
    """
    p, n = plant.inputs, plant.n
    arms = [arm_model(p["arm"][:, i]) for i in range(n)]
    stub = [cl.AgentPlant(None, None, arms[i], None) for i in range(n)]
    load, g = (load_params(p["load"]) if "load" in p else None), gravity(p["world"])
    ins = {"x": plant.x, "load_ref": plant.load_ref, "arm": p["arm"]}
    if load is not None:
        ins["load"] = p["load"]
    extra = {}
    refs = plant.refs()
    if plant.plant in SWINGING:
        payload = plant.payload_model()
        tied = cl.swing_coupling(plant.x, plant.load_ref, stub, load, payload, g, refs)
        ins["payload"] = p["payload"]
        extra["payload_rate"] = tied["payload_rate"]
    else:
        tied = cl.load_coupling(plant.x, plant.load_ref, stub, load, g, refs)
    if refs is not None:
        ins["load_aware"] = p["load_aware"]
    if plant.references == "load_aware":  # the tilt-aware references' vehicles
        ins["arm_nominal"], ins["ctrl"] = p["arm_nominal"], p["ctrl"]
    if plant.n_filter:  # the swing feedback's measured end-effectors
        ins["agent_noise"] = plant.agent_noise
    if plant.cable_noise is not None:
        ins["cable_noise"] = plant.cable_noise
    if plant.filter_rate is not None:
        extra["filter_rate"] = plant.filter_rate
    ins["world"] = p["world"]
    return make(
        f"{plant.kind}_coupling",
        ins,
        {
            "tension": ca.horzcat(*tied["tension"]),
            **{f"{k}_d": ca.horzcat(*[r[k] for r in tied["refs"]]) for k in ("p", "v", "a")},
            **(_arm_references(tied["refs"]) if plant.load_aware_agent else {}),
            "trig": ca.horzcat(*[_trig(plant.x[cl.agent_slice(i)]) for i in range(n)]),
            **extra,
        },
    )


def _arm_references(refs: list[dict[str, SX]]) -> dict[str, SX]:
    """``arm_v_d``, ``arm_a_d`` (3, N): what the arm realises alone of each reference.

    Zero where the references have no such part (no swing feedback).
    """
    return {f"arm_{k}_d": ca.horzcat(*[r.get(f"arm_{k}", SX.zeros(3)) for r in refs]) for k in "va"}


#: The inputs the agents of one run share (the lanes Function takes them once).
SHARED = ("world", "obstacle")


def _agent_pair(
    noisy: bool,
    lanes: int = 2,
    variant: str = "paper",
    shared: tuple[str, ...] = SHARED,
    effort: bool = False,
) -> ca.Function:
    """One agent's closed loop (``agent_closed_loop``), run for both agents as two SIMD lanes.

    With ``noisy`` each agent's controller sees its state plus its column of ``noise``. The
    same pair serves every multibody plant of its ``variant`` (``AGENT_VARIANTS``): only the
    coupling differs. Without ``noisy`` the estimates are not projected (the paper's laws;
    9 % fewer instructions in the pair, measured): a run that projects uses the noisy pair
    with zero noise (``runtime.engine``). The load-aware agent also takes ``arm_v_d``,
    ``arm_a_d`` (``_arm_references``). ``shared``: the inputs every lane reads once (empty:
    each lane its own, ``..._unshared``: lanes of different runs, ``closed_loop.batch``).
    With ``effort`` (``..._effort``, the gradient's) each agent also gives its applied body
    and joint torques squared, summed: the cost's effort at the state it is evaluated at.
    """
    load_aware = variant == "load_aware"
    arm_refs = {"arm_v_d": SX.sym("arm_v_d", 3), "arm_a_d": SX.sym("arm_a_d", 3)}
    xa = SX.sym("x", cl.N_AGENT)
    single = {
        "x": xa,
        "tension": SX.sym("tension", 3),
        "p_d": SX.sym("p_d", 3),
        "v_d": SX.sym("v_d", 3),
        "a_d": SX.sym("a_d", 3),
        **(arm_refs if load_aware else {}),
        "wind": SX.sym("wind", 3),
        **({"noise": SX.sym("noise", cl.N_NOISE)} if noisy else {}),
        "uav": UAV.symbol(),
        "limits": LIMITS.symbol(),
        "arm": ARM.symbol(),
        "arm_nominal": ARM.symbol("arm_nominal"),
        "ctrl": CTRL.symbol(),
        "world": WORLD.symbol(),
        "obstacle": OBSTACLE.symbol(),
    }
    plants, ctrls = _agent_models(single, load_aware)
    if not noisy:
        ctrls = replace(ctrls, bounds=None)
    refs = {"p": single["p_d"], "v": single["v_d"], "a": single["a_d"]}
    if load_aware:
        refs.update(arm_v=single["arm_v_d"], arm_a=single["arm_a_d"])
    agent = cl.agent_closed_loop(
        xa,
        single["tension"],
        refs,
        single["wind"],
        single["noise"] if noisy else SX.zeros(cl.N_NOISE),
        plants,
        ctrls,
        gravity(single["world"]),
    )
    outs = {"x_dot": agent["x_dot"]}
    if effort:
        ctl = agent["ctl"]
        outs["effort"] = ca.sumsqr(ctl["applied_torque"]) + ca.sumsqr(ctl["applied_joint_torque"])
    one = make(f"{variant}_agent" + ("_effort" if effort else ""), single, outs)
    # the coupling already takes sine and cosine of every attitude and joint angle
    one = trigonometry_as_input(one, "x", ANGLES, "trig")
    group = GROUP_NAMES[lanes]
    pair_name = f"{variant}_noisy_agent_{group}" if noisy else f"{variant}_agent_{group}"
    if tuple(shared) != SHARED:
        pair_name += "_unshared" if not shared else "_sharing_" + "_".join(shared)
    if effort:
        pair_name += "_effort"
    return simd.pair_function(one, pair_name, set(shared), lanes)


def _lanes_rhs(
    plant: Plant,
    coupling: ca.Function,
    pair: dict[int, ca.Function],
    noisy: bool,
    widest: int = 4,
):
    """``<kind>_rhs`` (``<kind>_noiseless_rhs``): the coupling, then the agents in lanes.

    The load ties the agents together only through ``coupling`` (small); the rest is the
    agents' Function of each group of ``lane_groups(n, widest)`` (``pair[lanes]``: two
    lanes, or up to ``widest`` for a team). For a swinging payload the coupling also gives
    its rate, appended.
    """
    n = plant.n
    ins = {
        "x": ca.MX.sym("x", plant.x.shape[0]),
        "load_ref": ca.MX.sym("load_ref", plant.load_ref.shape[0]),
        "wind": ca.MX.sym("wind", 3, n),
        **({"noise": ca.MX.sym("noise", plant.noise_rows, n)} if noisy else {}),
        **_mx_params(plant),
    }
    given = dict(ins)
    if plant.cable_noise is not None:  # the payload measurement's errors (exact: zero)
        rows = plant.noise_rows - cl.N_NOISE
        given["cable_noise"] = ins["noise"][cl.N_NOISE :, :] if noisy else ca.MX(rows, n)
        given["agent_noise"] = ins["noise"][: cl.N_NOISE, :] if noisy else ca.MX(cl.N_NOISE, n)
    c = coupling(**{k: given[k] for k in coupling.name_in()})
    per_agent = {
        "x": ca.reshape(ins["x"][: cl.N_AGENT * n], cl.N_AGENT, n),
        **{k: c[k] for k in ("tension", "p_d", "v_d", "a_d", "arm_v_d", "arm_a_d") if k in c},
        **{k: ins[k] for k in ("wind", "uav", "limits", "arm", "arm_nominal", "ctrl")},
        **({"noise": ins["noise"][: cl.N_NOISE, :]} if noisy else {}),
        "trig": c["trig"],
    }
    parts, efforts = [], []
    for group in lane_groups(n, widest):
        args = {k: v[:, group] for k, v in per_agent.items()}
        args.update({"world": ins["world"], "obstacle": ins["obstacle"]})
        out = pair[len(group)](**args)
        kept = len(dict.fromkeys(group))  # padded lanes repeat the last agent: dropped
        for key, kept_parts in (("x_dot", parts), ("effort", efforts)):
            if key in out:
                kept_parts.append(out[key] if kept == len(group) else out[key][:, :kept])
    x_dot = ca.vec(ca.horzcat(*parts))
    if plant.plant in SWINGING:
        x_dot = ca.vertcat(x_dot, c["payload_rate"])
    if plant.n_filter:
        x_dot = ca.vertcat(x_dot, c["filter_rate"])
    name = f"{plant.kind}_rhs" if noisy else f"{plant.kind}_noiseless_rhs"
    outs = {"x_dot": x_dot}
    if efforts:  # the gradient's: the agents' effort too (``_agent_pair(effort=True)``)
        name, outs["effort"] = f"{name}_effort", ca.sum2(ca.horzcat(*efforts))
    return ca.Function(name, list(ins.values()), list(outs.values()), list(ins), list(outs))


#: Entries of an agent's state whose sine and cosine the dynamics use: roll, pitch, yaw
#: and the three joints (the coordinates' ``euler`` and ``joints`` blocks, adjacent).
ANGLES = list(range(COORDINATES.slice("euler").start, COORDINATES.slice("joints").stop))


def _trig(x_agent: SX) -> SX:
    """``[sin, cos]`` of each of an agent's ``ANGLES``, interleaved (``trigonometry_as_input``)."""
    return ca.vertcat(*[f(x_agent[k]) for k in ANGLES for f in (ca.sin, ca.cos)])
