"""The multibody plants: agents on the quasi-static bar, or on a swinging payload's cables."""

from __future__ import annotations

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import load as load_mod
from symbolic import lyapunov as lyap
from symbolic import payload as payload_mod
from symbolic.backstepping import euler_couplings
from symbolic.closed_loop.agent import _agent_terms, _total_rate, agent_closed_loop
from symbolic.closed_loop.layout import E3, N_NOISE, SX, agent_slice, payload_slice, split_agent
from symbolic.closed_loop.parts import AgentPlant, Exogenous, LoadParams, locked_inertia
from symbolic.controller import ControllerParams
from symbolic.payload import PayloadModel
from symbolic.rotations import rotation_matrix


def paper_references(load_ref: SX, load: LoadParams) -> list[dict[str, SX]]:
    """Each agent's desired end-effector trajectory from the load's, (6)."""
    return load_mod.ee_desired_trajectory(
        load_ref, load.length, load.cable_length_1, load.cable_length_2
    )


def load_coupling(
    x: SX,
    load_ref: SX,
    plants: list[AgentPlant],
    load: LoadParams,
    gravity: SX,
    refs: list[dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """What ties the paper's two agents together: load pose, tensions and references.

    The load pose and cable tensions (7)-(10) follow from both end-effectors; each agent's
    desired end-effector trajectory is ``refs``, by default the paper's (6).
    """
    if len(plants) != 2:  # (7)-(10): the bar hangs from two end-effectors
        raise ValueError(f"the quasi-static bar is carried by two agents, not {len(plants)}")
    refs = paper_references(load_ref, load) if refs is None else refs
    p_ee = [am.ee_position(x[agent_slice(i)][0:9], plants[i].arm) for i in range(2)]
    pose = load_mod.load_pose_from_ee(
        p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
    )
    attach = [pose["attach_1"], pose["attach_2"]]
    tension = [load_mod.cable_tension(p_ee[i], attach[i], load.mass, gravity) for i in range(2)]
    return {"refs": refs, "p_ee": p_ee, "pose": pose, "tension": tension}


def paper_closed_loop(
    x: SX,
    exo: Exogenous,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    load: LoadParams,
    gravity: SX,
    with_lyapunov: bool = True,
    held: dict[str, SX] | None = None,
    refs: list[dict[str, SX]] | None = None,
    controls: list | None = None,
) -> dict[str, SX]:
    """Closed loop with the multibody plant and the quasi-static load.

    The plant saturates the commands at each agent's limits. With ``held`` (``thrust``
    (2,), ``torque`` and ``joint_torque`` (3x2)) the plant is driven by those inputs
    instead and the controller state does not move (the zero-order-hold plant). ``refs``:
    the end-effector references, by default the paper's (6); ``controls``: other
    controllers than the paper's (``_multibody_agents``).
    Returns ``x_dot`` and named signals for recording (per agent lists).
    """
    tied = load_coupling(x, exo.load_ref, plants, load, gravity, refs)
    out = _multibody_agents(
        x, exo, plants, controllers, tied["refs"], tied["tension"], gravity, with_lyapunov, held,
        controls=controls,
    )  # fmt: skip
    out.update({"p_ee": tied["p_ee"], "pose": tied["pose"]})
    return out


def _multibody_agents(
    x: SX,
    exo: Exogenous,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    refs: list[dict[str, SX]],
    tension: list[SX],
    gravity: SX,
    with_lyapunov: bool,
    held: dict[str, SX] | None = None,
    payload_rate: SX | None = None,
    controls: list | None = None,
) -> dict[str, SX]:
    """The multibody agents (one per entry of ``plants``) pulled by their cables.

    With them, the Lyapunov bookkeeping.

    ``tension`` is each cable's force on the load; the design model's unknowns are defined
    from the agents' motion.

    ``payload_rate``: the rate of state entries after the agents' (the swinging payload),
    appended to ``x_dot`` so that time derivatives along the loop see it. ``controls``:
    per agent, another controller than the paper's (``agent_closed_loop``); it has no
    Lyapunov function (``with_lyapunov`` must be False).
    """
    assert controls is None or not with_lyapunov
    n = len(plants)
    agents = [split_agent(x[agent_slice(i)]) for i in range(n)]

    x_dot_parts, sig = [], {k: [] for k in ("ctl", "q_ddot", "truth", "thrust_vector")}
    for i in range(n):
        q, q_dot, xc = agents[i]
        pl = plants[i]
        held_i = None
        if held is not None:
            held_i = {
                "thrust": held["thrust"][i],
                "torque": held["torque"][:, i],
                "joint_torque": held["joint_torque"][:, i],
            }
        agent = agent_closed_loop(
            x[agent_slice(i)],
            tension[i],
            refs[i],
            exo.wind[:, i],
            exo.noise[:N_NOISE, i],
            pl,
            controllers[i],
            gravity,
            held_i,
            None if controls is None else controls[i],
        )
        ctl, q_ddot = agent["ctl"], agent["q_ddot"]
        x_dot_parts.append(agent["x_dot"])
        truth, thrust_vec = _design_unknowns(pl, ctl, q, q_dot, q_ddot, controllers[i], gravity)
        sig["ctl"].append(ctl)
        sig["q_ddot"].append(q_ddot)
        sig["truth"].append(truth)
        sig["thrust_vector"].append(thrust_vec)
    if payload_rate is not None:
        x_dot_parts.append(payload_rate)
    x_dot = ca.vertcat(*x_dot_parts)
    out = {"x_dot": x_dot, "tension": tension, "refs": refs, **sig}
    if not with_lyapunov:
        return out
    out["lyapunov"] = _lyapunov_terms(
        x, x_dot, exo, agents, plants, controllers, tension, sig, gravity
    )
    return out


def _design_unknowns(pl: AgentPlant, ctl: dict, q, q_dot, q_ddot, cp, gravity):
    """The design model's unknowns defined from the multibody's motion (module docstring).

    ``m``: the whole aerial manipulator's mass; ``I``: its locked inertia at the rest
    posture; ``F_dis``, ``tau_dis``: what the design model's (3)-(4) leave over. Also the
    thrust vector applied.
    """
    rot = rotation_matrix(q[3:6])
    m_true = pl.uav_mass + ca.sum1(pl.arm.link_mass)
    thrust_vec = rot @ E3 * ctl["applied_thrust"]
    f_dis = m_true * q_ddot[0:3] - thrust_vec + m_true * gravity * E3
    coupling = euler_couplings(q_dot[3:6])
    inertia = locked_inertia(pl, cp.nsb.rest_posture[1:4])
    ix, iy, iz = inertia[0], inertia[1], inertia[2]
    gyro = ca.vertcat((iy - iz) * coupling[0], (iz - ix) * coupling[1], (ix - iy) * coupling[2])
    tau_dis = inertia * q_ddot[3:6] - gyro - ctl["torque"]
    return lyap.UavTruth(m_true, inertia, f_dis, tau_dis), thrust_vec


def _lyapunov_terms(x, x_dot, exo, agents, plants, controllers, tension, sig, gravity) -> list:
    """Each agent's Lyapunov function, its rate along the loop and the residual's parts."""
    lyap_terms = []
    for i in range(len(plants)):
        q, q_dot, _ = agents[i]
        pl, cp = plants[i], controllers[i]
        a_true = ca.vertcat(pl.arm.link_mass, tension[i][2])
        terms = _agent_terms(
            q, q_dot, sig["q_ddot"][i], sig["ctl"][i], cp, pl.arm, a_true, sig["truth"][i], gravity
        )
        lyap_terms.append(terms)
    # one forward sweep for every quantity whose time derivative is needed
    # with the tip load (the cable's vertical pull, constant on the quasi-static plant, not
    # on the swinging one), whose rate is the arm's share of the disturbance rate
    stacked = ca.vertcat(
        *[
            ca.vertcat(t["V_uav"], t["V_arm"], tr.force, tr.torque, tension[i][2])
            for i, (t, tr) in enumerate(zip(lyap_terms, sig["truth"], strict=True))
        ]
    )
    rates = _total_rate(stacked, x, x_dot, exo)
    for i in range(len(plants)):
        r = rates[9 * i : 9 * i + 9]
        terms, ctl, truth = lyap_terms[i], sig["ctl"][i], sig["truth"][i]
        est, gains = ctl["estimates"], controllers[i].backstepping
        terms["V_dot_uav"], terms["V_dot_arm"] = r[0], r[1]
        terms["lag"] = ca.dot(ctl["e2"], sig["thrust_vector"][i] - ctl["u"]) / truth.mass
        dist = ca.dot((truth.force - est.force) / gains.gamma_force, r[2:5]) / truth.mass
        dist += ca.dot((truth.torque - est.torque) / (gains.gamma_torque * truth.inertia), r[5:8])
        tip_tilde = tension[i][2] - ctl["a_hat"][3]
        dist += tip_tilde * r[8] / controllers[i].arm_gamma[3]
        terms["disturbance_rate"] = dist
    return lyap_terms


def swing_closed_loop(
    x: SX,
    exo: Exogenous,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    load: LoadParams | None,
    payload: PayloadModel,
    gravity: SX,
    with_lyapunov: bool = True,
    held: dict[str, SX] | None = None,
    refs: list[dict[str, SX]] | None = None,
    extra_rate: SX | None = None,
    controls: list | None = None,
) -> dict[str, SX]:
    """Closed loop with the multibody agents and the swinging payload on pull-only cables.

    The state is the agents' (``agent_slice``, one per cable) then the payload's 13
    (``payload_slice``). The controllers are the paper's, unchanged; their references are
    ``refs``, by default (6) with the load's nominal geometry (``load``, the paper's bar; None
    for another payload, with ``refs`` given), as if the cables hung vertically.
    ``held`` as for ``paper_closed_loop`` (the plant driven by given inputs, the
    controllers still). ``extra_rate``: the rate of states after the payload's (the
    load-aware references' correction filter), appended. ``controls`` as for
    ``paper_closed_loop``.
    """
    tied = swing_coupling(x, exo.load_ref, plants, load, payload, gravity, refs)
    rate = (
        tied["payload_rate"] if extra_rate is None else ca.vertcat(tied["payload_rate"], extra_rate)
    )
    out = _multibody_agents(
        x, exo, plants, controllers, tied["refs"], tied["tension"], gravity, with_lyapunov,
        held, payload_rate=rate, controls=controls,
    )  # fmt: skip
    out.update({k: tied[k] for k in ("p_ee", "pose", "cables", "quasi_static")})
    return out


def swing_coupling(
    x: SX,
    load_ref: SX,
    plants: list[AgentPlant],
    load: LoadParams | None,
    payload: PayloadModel,
    gravity: SX,
    refs: list[dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """What ties the agents to the swinging payload: cable forces, payload rate, references.

    One agent per cable (``len(plants)`` of each). Also the quasi-static pose (7)-(9) of the
    same end-effectors (the reference the swing is measured from; only for the paper's bar,
    ``load``: None for another payload, whose ``quasi_static`` is None and whose ``refs``
    must be given) and the payload's own pose as ``centre``, ``alpha``, ``beta`` of its body
    x axis (the bar's direction from attachment point 1 to 2). ``refs`` as for
    ``load_coupling``.
    """
    n = len(plants)
    if refs is None:
        refs = paper_references(load_ref, load)
    x_payload = x[payload_slice(n)]
    p_ee, v_ee = [], []
    for i in range(n):
        q, q_dot, _ = split_agent(x[agent_slice(i)])
        p = am.ee_position(q, plants[i].arm)
        p_ee.append(p)
        v_ee.append(ca.jtimes(p, q, q_dot))
    cables = payload_mod.cable_tensions(x_payload, ca.horzcat(*p_ee), ca.horzcat(*v_ee), payload)
    rate = payload_mod.payload_rate(x_payload, cables["force_payload"], payload, gravity)
    quasi = None
    if load is not None:
        quasi = load_mod.load_pose_from_ee(
            p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
        )
    return {
        "refs": refs,
        "tension": [cables["force_payload"][:, i] for i in range(n)],
        "payload_rate": rate,
        "p_ee": p_ee,
        "cables": cables,
        "pose": payload_mod.bar_pose(x_payload),
        "quasi_static": quasi,
    }
