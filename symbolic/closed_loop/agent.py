"""One agent in the loop: its plant, its controller, its Lyapunov function and rate."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import arm as arm_mod
from symbolic import arm_control as armc
from symbolic import lyapunov as lyap
from symbolic.closed_loop.layout import E3, SX, split_agent
from symbolic.closed_loop.parts import AgentPlant, Exogenous, saturate
from symbolic.controller import ControllerParams, agent_controller
from symbolic.projection import lyapunov_change
from symbolic.rotations import rotation_matrix


def _agent_terms(q, q_dot, q_ddot, ctl, cp: ControllerParams, true_arm, a_true, truth, gravity):
    """V, nominal rate and the explicit residual terms that do not need a time derivative."""
    gains = cp.backstepping
    est = ctl["estimates"]
    v_uav = lyap.uav_lyapunov(
        ctl["e1"], ctl["e2"], ctl["e_att"], ctl["e_att_rate"], est, truth, gains
    )
    nom_uav = lyap.uav_nominal_rate(ctl["e1"], ctl["e2"], ctl["e_att"], ctl["e_att_rate"], gains)
    eta, eta_dot = q[6:9], q_dot[6:9]
    s = ctl["s"]
    a_hat = ctl["a_hat"]
    a_tilde = a_true - a_hat
    m_true = arm_mod.mass_matrix(eta, true_arm)
    v_arm = lyap.arm_lyapunov(s, m_true, a_tilde, cp.arm_gamma)
    nom_arm = lyap.arm_nominal_rate(s, cp.arm_kd)
    up_body = rotation_matrix(q[3:6]).T @ E3
    eta_dot_r = eta_dot - s
    eta_ddot_r = ctl["q_ddot_cd"][4:7] - cp.arm_lambda * (eta_dot - ctl["q_dot_cd"][4:7])
    # torque the true fixed-base arm model (5) needs for the actual joint acceleration
    needed = armc.arm_torque_model(
        eta, eta_dot, eta_dot, q_ddot[6:9], a_true, true_arm, gravity, up_body
    )
    d = needed - ctl["joint_torque"]
    # the controller's own model term, as it evaluated it (at the measured state):
    # tau = Phi_n(a_hat) - K_D s
    phi_n = ctl["joint_torque"] + cp.arm_kd * s
    phi_t = armc.arm_torque_model(
        eta, eta_dot, eta_dot_r, eta_ddot_r, a_true, true_arm, gravity, up_body
    )
    arm_coupling = ca.dot(s, d + phi_n - phi_t + ctl["Y"] @ a_tilde)
    # what the projection of the estimates adds to V_dot (symbolic/projection.py): each
    # estimate's weight 1/g in V as in lyap.uav_lyapunov and lyap.arm_lyapunov
    true_values = ca.vertcat(
        truth.mass, truth.inertia, truth.theta, truth.force, truth.torque, a_true
    )
    weights = ca.vertcat(
        1 / (gains.gamma_m * truth.mass),
        1 / (gains.gamma_inertia * truth.inertia),
        1 / gains.gamma_theta,
        1 / (gains.gamma_force * truth.mass),
        1 / (gains.gamma_torque * truth.inertia),
        1 / cp.arm_gamma,
    )
    estimates = ca.vertcat(est.mass, est.inertia, est.theta, est.force, est.torque, a_hat)
    projection = lyapunov_change(
        true_values, estimates, ctl["estimate_rate"], ctl["estimate_rate_projected"], weights
    )
    return {
        "V_uav": v_uav,
        "V_arm": v_arm,
        "V": v_uav + v_arm,
        "nominal_uav": nom_uav,
        "nominal_arm": nom_arm,
        "arm_coupling": arm_coupling,
        "projection": projection,
        "arm_disturbance": d,
    }


def _total_rate(expr: SX, x: SX, x_dot: SX, exo: Exogenous) -> SX:
    """Time derivative of ``expr(x, exo)`` along the closed loop and the inputs.

    The measurement noise is held over a step: it has no rate. ``load_ref`` stacks the pose
    and its derivatives, each the rate of the one before; nothing depends on the rate of the
    last (jerk, or crackle for the load-aware references).
    """
    ref_dot = ca.vertcat(exo.load_ref[5:], ca.SX.zeros(5))
    return (
        ca.jtimes(expr, x, x_dot)
        + ca.jtimes(expr, exo.load_ref, ref_dot)
        + ca.jtimes(expr, ca.vec(exo.wind), ca.vec(exo.wind_rate))
    )


def agent_closed_loop(
    x_agent: SX,
    tension: SX,
    refs: dict[str, SX],
    wind: SX,
    noise: SX,
    plant: AgentPlant,
    controller: ControllerParams,
    gravity: SX,
    held: dict[str, SX] | None = None,
    control: Callable[[SX, SX, SX], dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """One agent of the paper closed loop, given its cable's tension and its references.

    The controller sees ``q + noise``; the plant saturates the commands (or, with
    ``held``, is driven by held inputs while the controller state stays put) and pulls
    the end-effector with ``-tension``. ``control(q_measured, q_dot, xc)``: another
    controller than the paper's (``geometric_controls``). Returns ``x_dot`` (46),
    ``q_ddot`` and the controller's signals ``ctl`` (with the applied inputs).
    """
    q, q_dot, xc = split_agent(x_agent)
    if control is None:
        arm_ref = (refs["arm_v"], refs["arm_a"]) if "arm_v" in refs else None
        ctl = agent_controller(
            q + noise, q_dot, xc, refs["p"], refs["v"], refs["a"], controller, arm_ref
        )
    else:
        ctl = control(q + noise, q_dot, xc)
    if held is None:
        cmd = (ctl["thrust"], ctl["torque"], ctl["joint_torque"])
    else:
        cmd = (held["thrust"], held["torque"], held["joint_torque"])
    lim = plant.limits
    applied = (
        ca.fmin(ca.fmax(cmd[0], 0), lim.thrust_max),
        saturate(cmd[1], lim.torque_max),
        saturate(cmd[2], lim.joint_torque_max),
    )
    ctl["applied_thrust"], ctl["applied_torque"], ctl["applied_joint_torque"] = applied
    # (10)-(11): T_L,i is the cable's force on the load; the end-effector is pulled by -T_L,i
    ctl["cable_force_ee"] = -tension
    q_ddot = am.accelerations_body(
        q,
        q_dot,
        applied[0],
        applied[1],
        applied[2],
        ctl["cable_force_ee"],
        plant.uav_mass,
        plant.uav_inertia,
        plant.arm,
        gravity,
        wind,
    )
    xc_dot = ctl["xc_dot"] if held is None else ca.SX.zeros(xc.shape[0])
    return {"x_dot": ca.vertcat(q_dot, q_ddot, xc_dot), "q_ddot": q_ddot, "ctl": ctl}
