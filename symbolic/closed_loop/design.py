"""The controllers' design model in closed loop, where the paper's certificate holds."""

from __future__ import annotations

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import arm as arm_mod
from symbolic import load as load_mod
from symbolic import lyapunov as lyap
from symbolic import quadrotor as quad
from symbolic.arm import ArmModel
from symbolic.closed_loop.agent import _agent_terms, _total_rate
from symbolic.closed_loop.layout import E3, N_NOISE, SX, agent_slice, split_agent
from symbolic.closed_loop.multibody import paper_references
from symbolic.closed_loop.parts import DesignTruth, Exogenous, LoadParams
from symbolic.controller import ControllerParams, agent_controller
from symbolic.rotations import rotation_matrix


def design_closed_loop(
    x: SX,
    exo: Exogenous,
    arms: list[ArmModel],
    truths: list[DesignTruth],
    controllers: list[ControllerParams],
    load: LoadParams,
    gravity: SX,
    with_lyapunov: bool = True,
    refs: list[dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """Closed loop of the agents, each on the controllers' design model (matched case).

    The wind adds to each agent's constant ``F_dis``. ``refs`` as for ``load_coupling``.
    """
    wind, wind_rate = exo.wind, exo.wind_rate
    refs = paper_references(exo.load_ref, load) if refs is None else refs
    x_dot_parts, sig = [], {k: [] for k in ("ctl", "q_ddot", "truth", "thrust_vector")}
    p_ee = []
    n = len(truths)
    agents = [split_agent(x[agent_slice(i)]) for i in range(n)]
    for i in range(n):
        q, q_dot, xc = agents[i]
        tr, cp = truths[i], controllers[i]
        ctl = agent_controller(
            q + exo.noise[:N_NOISE, i], q_dot, xc, refs[i]["p"], refs[i]["v"], refs[i]["a"], cp
        )
        ctl["applied_thrust"] = ctl["thrust"]
        ctl["applied_torque"], ctl["applied_joint_torque"] = ctl["torque"], ctl["joint_torque"]
        ctl["cable_force_ee"] = -tr.tip_load * E3  # world frame: the body-frame pull below
        force = tr.force + wind[:, i]
        zeta_ddot = quad.translational_acceleration_from_force(ctl["u"], force, tr.mass, gravity)
        euler_ddot = quad.attitude_acceleration(q_dot[3:6], ctl["torque"], tr.torque, tr.inertia)
        up_body = rotation_matrix(q[3:6]).T @ E3
        eta_ddot = arm_mod.joint_acceleration(
            q[6:9],
            q_dot[6:9],
            ctl["joint_torque"],
            -tr.tip_load * up_body,
            arms[i],
            gravity * up_body,
        )
        q_ddot = ca.vertcat(zeta_ddot, euler_ddot, eta_ddot)
        x_dot_parts += [q_dot, q_ddot, ctl["xc_dot"]]
        sig["ctl"].append(ctl)
        sig["q_ddot"].append(q_ddot)
        sig["truth"].append(lyap.UavTruth(tr.mass, tr.inertia, force, tr.torque))
        sig["thrust_vector"].append(ctl["u"])
        p_ee.append(am.ee_position(q, arms[i]))
    x_dot = ca.vertcat(*x_dot_parts)
    pose = load_mod.load_pose_from_ee(
        p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
    )
    out = {"x_dot": x_dot, "p_ee": p_ee, "pose": pose, "refs": refs, **sig}
    if not with_lyapunov:
        return out
    lyap_terms = []
    for i in range(n):
        q, q_dot, _ = agents[i]
        ctl, truth, tr = sig["ctl"][i], sig["truth"][i], truths[i]
        a_true = ca.vertcat(arms[i].link_mass, tr.tip_load)
        terms = _agent_terms(
            q, q_dot, sig["q_ddot"][i], ctl, controllers[i], arms[i], a_true, truth, gravity
        )
        terms["lag"] = ca.SX(0)  # the thrust vector is the commanded one
        est, gains = ctl["estimates"], controllers[i].backstepping
        terms["disturbance_rate"] = (
            ca.dot((truth.force - est.force) / gains.gamma_force, wind_rate[:, i]) / truth.mass
        )
        lyap_terms.append(terms)
    stacked = ca.vertcat(*[ca.vertcat(t["V_uav"], t["V_arm"]) for t in lyap_terms])
    rates = _total_rate(stacked, x, x_dot, exo)
    for i in range(n):
        lyap_terms[i]["V_dot_uav"], lyap_terms[i]["V_dot_arm"] = rates[2 * i], rates[2 * i + 1]
    out["lyapunov"] = lyap_terms
    return out
