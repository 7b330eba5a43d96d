"""One agent's whole controller: NSB references, command filter, backstepping, arm control.

Controller state (28), in order, named by ``STATE_NAMES``:

* ``q_cd`` (7): the NSB's desired ``[x, y, z, psi, eta1..3]``, integrated from (16);
* command filter (4): ``phi_f, phi_f_dot, theta_f, theta_f_dot``;
* the 13 quadrotor estimates of (19)-(20);
* the 4 arm estimates ``[m1, m2, m3, f_tip]``, their rates projected into a box when the
  parameters say so (``symbolic/projection.py``; beyond the paper).

Derivatives of the references (paper Section IV):

* ``zeta_dot_d``, ``psi_dot_d``, ``eta_dot_d`` are the NSB velocity (16) itself;
* ``zeta_ddot_d``, ``psi_ddot_d``, ``eta_ddot_d`` are its exact time derivative, by
  symbolic differentiation along the measured velocities and the load trajectory;
* ``phi_d``, ``theta_d`` come from the thrust vector ``u`` (17) through a second-order
  command filter, whose state gives their first two derivatives exactly: differentiating
  ``u`` itself would need the unknown acceleration of the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import arm_control as armc
from symbolic import backstepping as bs
from symbolic.arm import ArmModel
from symbolic.nsb import NsbGains, nsb_velocity, smoothstep
from symbolic.projection import EstimateBounds, project_rate
from symbolic.rotations import rotation_matrix

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])

REFERENCE_NAMES = ("x_d", "y_d", "z_d", "psi_d", "eta1_d", "eta2_d", "eta3_d")
FILTER_NAMES = ("phi_f", "phi_f_dot", "theta_f", "theta_f_dot")
STATE_NAMES = REFERENCE_NAMES + FILTER_NAMES + bs.ESTIMATE_NAMES + armc.ESTIMATE_NAMES
N_STATE = len(STATE_NAMES)
ESTIMATE_NAMES = bs.ESTIMATE_NAMES + armc.ESTIMATE_NAMES
ESTIMATE_UNITS = bs.ESTIMATE_UNITS + armc.ESTIMATE_UNITS
#: Units of the controller's states, in STATE_NAMES order.
STATE_UNITS = ("m", "m", "m", "rad", "rad", "rad", "rad") + ("rad", "rad/s") * 2 + ESTIMATE_UNITS
ESTIMATE_SLICE = slice(len(REFERENCE_NAMES) + len(FILTER_NAMES), N_STATE)


@dataclass(frozen=True)
class Extensions:
    """What the load-aware agent adds to the paper's controller (beyond the paper).

    ``arm_threshold`` [m^3]: the damping of the collocated path's inverse starts below
    this ``sqrt(det(J_a J_a^T))`` (``nsb.arm_path_velocity``); ``joint_reaction`` [-]: 1
    adds to the commanded body torque the reactions of the two motors mounted on the body
    side, cancelling them: joint 1 turns about body z and joint 2 about ``Rz(eta1) e_y``
    (link 1 turns about z only, so it passes every other torque to the body), their
    reactions on the vehicle are ``-tau_eta1 e_z - tau_eta2 Rz(eta1) e_y``; joint 3's acts
    on link 2 (0: the paper's torque, the reactions left to its torque estimates);
    ``dead_zone`` (3,): the adaptive laws' dead zones ``[position [m/s], attitude [rad/s],
    arm [rad/s]]`` on ``|e2|``, each ``|e_att_rate|`` and ``|s|`` (``dead_zone_rates``;
    0: none).
    """

    arm_threshold: SX
    joint_reaction: SX
    dead_zone: SX


@dataclass(frozen=True)
class ControllerParams:
    """Symbols of one agent's controller parameters.

    ``arm_lambda``, ``arm_kd``: ``K_p``, ``K_d`` of Table I [1/s], [N m s]; ``arm_gamma``
    (4,): adaptation rates of the arm estimates; ``filter_omega`` [rad/s] and
    ``filter_damping`` [-] of the roll/pitch command filter; ``arm``: the controller's
    nominal arm geometry and inertias; ``gravity`` [m/s^2]; ``bounds``: the box the
    estimates are projected into (``symbolic/projection.py``; None: the paper's laws).
    """

    nsb: NsbGains
    backstepping: bs.BacksteppingGains
    arm_lambda: SX
    arm_kd: SX
    arm_gamma: SX
    filter_omega: SX
    filter_damping: SX
    arm: ArmModel
    gravity: SX
    bounds: EstimateBounds | None = None
    extensions: Extensions | None = None


def dead_zone_rates(rate: SX, e2: SX, e_att_rate: SX, s: SX, zone: SX) -> SX:
    """The 17 estimate rates switched off while their loop's error is inside a dead zone.

    Beyond the paper. Each law (19)-(20) and the arm's is driven by its loop's error; a
    measurement error of the same size drives it too, and with no excitation the estimates
    drift on it (noise alone moved ``Iz_hat`` from 0.005 to 0.26 in 60 s at 200 Hz). Each
    group's rate is scaled by ``nsb.smoothstep((|e| - d) / d)``: zero while ``|e| <= d``,
    whole from ``|e| >= 2 d``, C2 between. The groups: ``m_hat``, ``F_hat`` on ``|e2|``
    (``zone[0]``); each axis's ``I_hat``, ``Theta_hat``, ``tau_hat`` on its ``e_att_rate``
    (``zone[1]``); the arm's on ``|s|`` (``zone[2]``). With ``d = 0`` the laws as they are
    (the scale is 1, its derivative 0, also at a zero error). Inside a zone ``V_dot`` keeps
    the cross terms the laws cancel outside it, bounded by the zone's width times the
    estimation error: ultimate boundedness instead of convergence (the record
    ``residual_projection`` holds their share, with the projection's).
    """

    def scale(error_norm, width):
        # no zone: exactly 1, whatever the error (its derivative too, at a zero error)
        off = width <= 0
        return off + (1 - off) * smoothstep((error_norm - width) / ca.fmax(width, 1e-12))

    w_pos = scale(ca.norm_2(e2), zone[0])
    w_att = [scale(ca.fabs(e_att_rate[k]), zone[1]) for k in range(3)]
    w_arm = scale(ca.norm_2(s), zone[2])
    # estimate order: m, I (3), Theta (3), F (3), tau (3), arm (4)
    weights = ca.vertcat(w_pos, *w_att, *w_att, w_pos, w_pos, w_pos, *w_att, *([w_arm] * 4))
    return weights * rate


def split_state(xc: SX) -> dict[str, SX]:
    """Name the blocks of the controller state."""
    return {
        "q_cd": xc[0:7],
        "filter": xc[7:11],
        "uav_estimates": xc[11:24],
        "arm_estimates": xc[24:28],
    }


def nsb_with_rate(
    q_c: SX,
    q_c_dot: SX,
    p_d: SX,
    v_d: SX,
    a_d: SX,
    params: ControllerParams,
    arm_ref: tuple[SX, SX] | None = None,
) -> tuple[dict[str, SX], SX]:
    """NSB outputs (16) and the exact time derivative of ``q_dot_cd``.

    Differentiates along the measured motion ``q_c_dot`` and the trajectory
    (``p_d' = v_d``, ``v_d' = a_d``; with ``arm_ref = (v_arm, a_arm)``, the part of
    ``v_d`` the arm realises alone and its rate, ``nsb.nsb_velocity``). The inputs may be
    any expressions: the derivative is taken with respect to fresh symbols, then
    substituted.
    """
    sq, sp, sv = SX.sym("q_c", 7), SX.sym("p_d", 3), SX.sym("v_d", 3)
    sqd, sa = SX.sym("q_c_dot", 7), SX.sym("a_d", 3)
    syms, rates, given = [sq, sp, sv], [sqd, sv, sa], [q_c, p_d, v_d, q_c_dot, a_d]
    if arm_ref is None:
        nsb = nsb_velocity(sq, sp, sv, params.arm, params.nsb)
    else:
        s_va, s_aa = SX.sym("v_arm", 3), SX.sym("a_arm", 3)
        threshold = params.extensions.arm_threshold
        nsb = nsb_velocity(sq, sp, sv, params.arm, params.nsb, s_va, threshold)
        syms.append(s_va)
        rates.append(s_aa)
        given += [arm_ref[0], arm_ref[1]]
    rate = ca.jtimes(nsb["q_dot_cd"], ca.vertcat(*syms), ca.vertcat(*rates))
    keys = list(nsb)
    free = [sq, sp, sv, sqd, sa] + syms[3:] + rates[3:]
    values = ca.substitute([nsb[k] for k in keys] + [rate], free, given)
    return dict(zip(keys, values[:-1], strict=True)), values[-1]


def agent_controller(
    q: SX,
    q_dot: SX,
    xc: SX,
    p_d: SX,
    v_d: SX,
    a_d: SX,
    params: ControllerParams,
    arm_ref: tuple[SX, SX] | None = None,
) -> dict[str, SX]:
    """Inputs and controller-state rate of one aerial manipulator (see ``_agent_controller``).

    The measurement ``q`` may be any expression (e.g. with noise added): the controller is
    built on a fresh symbol, whose Jacobians CasADi can take, then substituted.
    """
    qs = SX.sym("q_measured", 9)
    out = _agent_controller(qs, q_dot, xc, p_d, v_d, a_d, params, arm_ref)
    flat = [(k, None) for k, v in out.items() if isinstance(v, SX)]
    flat += [(k, j) for k, v in out.items() if isinstance(v, dict) for j in v]
    values = [out[k] if j is None else out[k][j] for k, j in flat]
    subbed = ca.substitute(values, [qs], [q])
    for (k, j), v in zip(flat, subbed, strict=True):
        if j is None:
            out[k] = v
        else:
            out[k][j] = v
    return out


def _agent_controller(
    q: SX,
    q_dot: SX,
    xc: SX,
    p_d: SX,
    v_d: SX,
    a_d: SX,
    params: ControllerParams,
    arm_ref: tuple[SX, SX] | None = None,
) -> dict[str, SX]:
    """Inputs and controller-state rate of one aerial manipulator.

    Parameters
    ----------
    q, q_dot : SX (9,)
        Measured generalised coordinates ``[zeta, Phi, eta]`` and their rates.
    xc : SX (28,)
        Controller state (module docstring).
    p_d, v_d, a_d : SX (3,)
        Desired end-effector position, velocity, acceleration from (6).
    params : ControllerParams
        Gains and the nominal model; ``params.extensions`` (None: the paper's controller)
        adds the load-aware agent's terms (``Extensions``).
    arm_ref : tuple of SX (3,), optional
        The part of ``v_d`` realised by the arm joints alone and its rate
        (``nsb.nsb_velocity``; needs ``params.extensions``).

    Returns
    -------
    dict
        ``thrust`` [N], ``torque`` (3,) [N m], ``joint_torque`` (3,) [N m], ``xc_dot``
        (28,), ``u`` (3,) [N], and the intermediate signals (errors, references).
    """
    blocks = split_state(xc)
    q_c, q_c_dot = q[am.CONTROLLED], q_dot[am.CONTROLLED]
    nsb, q_ddot_cd = nsb_with_rate(q_c, q_c_dot, p_d, v_d, a_d, params, arm_ref)
    q_dot_cd = nsb["q_dot_cd"]
    q_cd = blocks["q_cd"]

    est = bs.UavEstimates.from_vector(blocks["uav_estimates"])
    gains = params.backstepping
    pos = bs.position_control(
        q[0:3], q_dot[0:3], q_cd[0:3], q_dot_cd[0:3], q_ddot_cd[0:3], est, gains, params.gravity
    )
    thrust, phi_raw, theta_raw = bs.thrust_and_attitude(pos["u"], q_cd[3])

    att_d, att_dot_d, att_ddot_d, filter_rate = _attitude_references(
        blocks["filter"], phi_raw, theta_raw, q_cd[3], q_dot_cd[3], q_ddot_cd[3], params
    )
    att = bs.attitude_control(q[3:6], q_dot[3:6], att_d, att_dot_d, att_ddot_d, est, gains)

    up_body = rotation_matrix(q[3:6]).T @ E3
    arm = armc.arm_control(
        q[6:9], q_dot[6:9], q_cd[4:7], q_dot_cd[4:7], q_ddot_cd[4:7], blocks["arm_estimates"],
        params.arm, params.gravity, up_body, params.arm_lambda, params.arm_kd, params.arm_gamma,
    )  # fmt: skip
    torque = att["torque"]
    if params.extensions is not None:  # the body-side motors' reactions, cancelled
        tau, eta1 = arm["tau"], q[6]
        reaction = ca.vertcat(-ca.sin(eta1) * tau[1], ca.cos(eta1) * tau[1], tau[0])
        torque = torque + params.extensions.joint_reaction * reaction
    estimate_rate = ca.vertcat(bs.estimate_rates(pos, att), arm["a_hat_dot"])
    projected = _projected_rate(estimate_rate, xc[ESTIMATE_SLICE], pos, att, arm, params)
    xc_dot = ca.vertcat(q_dot_cd, filter_rate, projected)
    return {
        "thrust": thrust, "torque": torque, "joint_torque": arm["tau"], "xc_dot": xc_dot,
        "estimate_rate": estimate_rate, "estimate_rate_projected": projected, "u": pos["u"],
        "phi_raw": phi_raw, "theta_raw": theta_raw,
        "q_cd": q_cd, "q_dot_cd": q_dot_cd, "q_ddot_cd": q_ddot_cd,
        "e1": pos["e1"], "e2": pos["e2"], "e_att": att["e_att"], "e_att_rate": att["e_att_rate"],
        "s": arm["s"], "q_err": arm["q_err"], "Y": arm["Y"],
        "att_d": att_d, "nsb": nsb, "estimates": est, "a_hat": blocks["arm_estimates"],
    }  # fmt: skip


def _attitude_references(
    filt: SX, phi_raw: SX, theta_raw: SX, psi: SX, psi_dot: SX, psi_ddot: SX, params
) -> tuple[SX, SX, SX, SX]:
    """The filtered roll/pitch references with their rates, the yaw's, and the filter's rate.

    ``filt``: the command filter's state ``[phi_f, phi_f_dot, theta_f, theta_f_dot]``, a
    second-order low-pass of the raw roll and pitch commands (``filter_omega``,
    ``filter_damping``).
    """
    phi_f, phi_f_dot, theta_f, theta_f_dot = (filt[k] for k in range(4))
    w, z = params.filter_omega, params.filter_damping
    phi_f_ddot = w**2 * (phi_raw - phi_f) - 2 * z * w * phi_f_dot
    theta_f_ddot = w**2 * (theta_raw - theta_f) - 2 * z * w * theta_f_dot
    att_d = ca.vertcat(phi_f, theta_f, psi)
    att_dot_d = ca.vertcat(phi_f_dot, theta_f_dot, psi_dot)
    att_ddot_d = ca.vertcat(phi_f_ddot, theta_f_ddot, psi_ddot)
    return (
        att_d,
        att_dot_d,
        att_ddot_d,
        ca.vertcat(phi_f_dot, phi_f_ddot, theta_f_dot, theta_f_ddot),
    )


def _projected_rate(estimate_rate: SX, estimates: SX, pos: dict, att: dict, arm: dict, params):
    """The estimates' rate after the load-aware dead zones and the projection, if any."""
    projected = estimate_rate
    if params.extensions is not None:
        zone = params.extensions.dead_zone
        projected = dead_zone_rates(estimate_rate, pos["e2"], att["e_att_rate"], arm["s"], zone)
    if params.bounds is not None:
        projected = project_rate(estimates, projected, params.bounds)
    return projected
