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
from symbolic.nsb import NsbGains, nsb_velocity
from symbolic.projection import EstimateBounds, project_rate
from symbolic.rotations import rotation_matrix

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])

REFERENCE_NAMES = ("x_d", "y_d", "z_d", "psi_d", "eta1_d", "eta2_d", "eta3_d")
FILTER_NAMES = ("phi_f", "phi_f_dot", "theta_f", "theta_f_dot")
STATE_NAMES = REFERENCE_NAMES + FILTER_NAMES + bs.ESTIMATE_NAMES + armc.ESTIMATE_NAMES
N_STATE = len(STATE_NAMES)
ESTIMATE_NAMES = bs.ESTIMATE_NAMES + armc.ESTIMATE_NAMES
ESTIMATE_SLICE = slice(len(REFERENCE_NAMES) + len(FILTER_NAMES), N_STATE)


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


def split_state(xc: SX) -> dict[str, SX]:
    """Name the blocks of the controller state."""
    return {
        "q_cd": xc[0:7],
        "filter": xc[7:11],
        "uav_estimates": xc[11:24],
        "arm_estimates": xc[24:28],
    }


def nsb_with_rate(
    q_c: SX, q_c_dot: SX, p_d: SX, v_d: SX, a_d: SX, params: ControllerParams
) -> tuple[dict[str, SX], SX]:
    """NSB outputs (16) and the exact time derivative of ``q_dot_cd``.

    Differentiates along the measured motion ``q_c_dot`` and the trajectory
    (``p_d' = v_d``, ``v_d' = a_d``). The inputs may be any expressions: the derivative
    is taken with respect to fresh symbols, then substituted.
    """
    sq, sp, sv = SX.sym("q_c", 7), SX.sym("p_d", 3), SX.sym("v_d", 3)
    sqd, sa = SX.sym("q_c_dot", 7), SX.sym("a_d", 3)
    nsb = nsb_velocity(sq, sp, sv, params.arm, params.nsb)
    rate = ca.jtimes(nsb["q_dot_cd"], ca.vertcat(sq, sp, sv), ca.vertcat(sqd, sv, sa))
    keys = list(nsb)
    values = ca.substitute(
        [nsb[k] for k in keys] + [rate],
        [sq, sp, sv, sqd, sa],
        [q_c, p_d, v_d, q_c_dot, a_d],
    )
    return dict(zip(keys, values[:-1], strict=True)), values[-1]


def agent_controller(
    q: SX, q_dot: SX, xc: SX, p_d: SX, v_d: SX, a_d: SX, params: ControllerParams
) -> dict[str, SX]:
    """Inputs and controller-state rate of one aerial manipulator (see ``_agent_controller``).

    The measurement ``q`` may be any expression (e.g. with noise added): the controller is
    built on a fresh symbol, whose Jacobians CasADi can take, then substituted.
    """
    qs = SX.sym("q_measured", 9)
    out = _agent_controller(qs, q_dot, xc, p_d, v_d, a_d, params)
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
    q: SX, q_dot: SX, xc: SX, p_d: SX, v_d: SX, a_d: SX, params: ControllerParams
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
        Gains and the nominal model.

    Returns
    -------
    dict
        ``thrust`` [N], ``torque`` (3,) [N m], ``joint_torque`` (3,) [N m], ``xc_dot``
        (28,), ``u`` (3,) [N], and the intermediate signals (errors, references).
    """
    blocks = split_state(xc)
    q_c, q_c_dot = q[am.CONTROLLED], q_dot[am.CONTROLLED]
    nsb, q_ddot_cd = nsb_with_rate(q_c, q_c_dot, p_d, v_d, a_d, params)
    q_dot_cd = nsb["q_dot_cd"]
    q_cd = blocks["q_cd"]

    est = bs.UavEstimates.from_vector(blocks["uav_estimates"])
    gains = params.backstepping
    pos = bs.position_control(
        q[0:3], q_dot[0:3], q_cd[0:3], q_dot_cd[0:3], q_ddot_cd[0:3], est, gains, params.gravity
    )
    thrust, phi_raw, theta_raw = bs.thrust_and_attitude(pos["u"], q_cd[3])

    phi_f, phi_f_dot, theta_f, theta_f_dot = (blocks["filter"][k] for k in range(4))
    w, z = params.filter_omega, params.filter_damping
    phi_f_ddot = w**2 * (phi_raw - phi_f) - 2 * z * w * phi_f_dot
    theta_f_ddot = w**2 * (theta_raw - theta_f) - 2 * z * w * theta_f_dot
    att_d = ca.vertcat(phi_f, theta_f, q_cd[3])
    att_dot_d = ca.vertcat(phi_f_dot, theta_f_dot, q_dot_cd[3])
    att_ddot_d = ca.vertcat(phi_f_ddot, theta_f_ddot, q_ddot_cd[3])
    att = bs.attitude_control(q[3:6], q_dot[3:6], att_d, att_dot_d, att_ddot_d, est, gains)

    up_body = rotation_matrix(q[3:6]).T @ E3
    arm = armc.arm_control(
        q[6:9],
        q_dot[6:9],
        q_cd[4:7],
        q_dot_cd[4:7],
        q_ddot_cd[4:7],
        blocks["arm_estimates"],
        params.arm,
        params.gravity,
        up_body,
        params.arm_lambda,
        params.arm_kd,
        params.arm_gamma,
    )
    estimate_rate = ca.vertcat(bs.estimate_rates(pos, att), arm["a_hat_dot"])
    projected = estimate_rate
    if params.bounds is not None:
        projected = project_rate(xc[ESTIMATE_SLICE], estimate_rate, params.bounds)
    xc_dot = ca.vertcat(q_dot_cd, phi_f_dot, phi_f_ddot, theta_f_dot, theta_f_ddot, projected)
    return {
        "thrust": thrust,
        "torque": att["torque"],
        "joint_torque": arm["tau"],
        "xc_dot": xc_dot,
        "estimate_rate": estimate_rate,
        "estimate_rate_projected": projected,
        "u": pos["u"],
        "phi_raw": phi_raw,
        "theta_raw": theta_raw,
        "q_cd": q_cd,
        "q_dot_cd": q_dot_cd,
        "q_ddot_cd": q_ddot_cd,
        "e1": pos["e1"],
        "e2": pos["e2"],
        "e_att": att["e_att"],
        "e_att_rate": att["e_att_rate"],
        "s": arm["s"],
        "q_err": arm["q_err"],
        "Y": arm["Y"],
        "att_d": att_d,
        "nsb": nsb,
        "estimates": est,
        "a_hat": blocks["arm_estimates"],
    }
