"""Null-space-based (NSB) reference generator (paper eqs. (13)-(16), NOTES.md).

Tasks act on the controlled coordinates ``q_c = [x, y, z, psi, eta1, eta2, eta3]`` (14):

1. main task: end-effector position, ``v1 = Jc^+ (p_dot_d + Lambda (p_d - p(q_c)))`` (16);
2. obstacle avoidance for the quadrotor body (distance to a point or a vertical pole);
3. arm joint limits;
4. a rest posture for yaw and joints, which fixes the remaining redundancy.

Lower-priority velocities are projected into the null space of the higher ones,
``v = v1 + N1 (v2 + N2 (v3 + N3 v4))``, ``Ni = I - Ji^+ Ji``. Subtasks switch on
smoothly (a quintic blend of the distance), never with a hard switch (NOTES.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic.arm import ArmModel
from symbolic.linalg import symmetric_inverse_3x3

SX = ca.SX


@dataclass(frozen=True)
class NsbGains:
    """Symbols of the NSB parameters.

    Attributes
    ----------
    main_gain : SX (3,)
        ``Lambda_NSB`` per axis [1/s].
    obstacle : SX (3,)
        Obstacle position (a point, or a point on the pole's axis) [m].
    obstacle_vertical_weight : SX
        1 for a point obstacle, 0 for an infinite vertical pole [-].
    activation_radius : SX
        ``R``: the obstacle task is active inside this distance and drives towards it [m].
    blend_width : SX
        The task fades in between ``R`` and ``R - blend_width`` [m].
    obstacle_gain : SX
        Gain of the obstacle task [1/s].
    obstacle_above_main : SX
        0: main task first (the paper); 1: obstacle avoidance outranks tracking [-].
    joint_lower, joint_upper : SX (3,)
        Joint limits [rad].
    joint_margin : SX
        The joint-limit task activates within this margin of a limit [rad].
    joint_gain : SX
        Gain of the joint-limit task [1/s].
    rest_posture : SX (4,)
        Rest ``[psi, eta1, eta2, eta3]`` [rad].
    rest_gain : SX
        Gain of the rest-posture task [1/s].
    damping_max : SX
        Largest damping ``lambda`` of the pseudo-inverse [m].
    damping_threshold : SX
        Damping starts below this value of ``sqrt(det(Jc Jc^T))`` [m^3].
    """

    main_gain: SX
    obstacle: SX
    obstacle_vertical_weight: SX
    activation_radius: SX
    blend_width: SX
    obstacle_gain: SX
    obstacle_above_main: SX
    joint_lower: SX
    joint_upper: SX
    joint_margin: SX
    joint_gain: SX
    rest_posture: SX
    rest_gain: SX
    damping_max: SX
    damping_threshold: SX


def smoothstep(x: SX) -> SX:
    """Quintic blend, 0 for x <= 0, 1 for x >= 1, C2 everywhere."""
    t = ca.fmin(ca.fmax(x, 0), 1)
    return t * t * t * (t * (6 * t - 15) + 10)


def nsb_coordinates(q_c: SX) -> SX:
    """Nine generalised coordinates with roll and pitch set to zero.

    Why: (16) drops ``Ju q_dot_u``; feeding the NSB the measured roll and pitch closes a
    loop through the fast attitude dynamics that diverged in the prototype (NOTES.md),
    so the main task sees the end-effector of the level vehicle.
    """
    return ca.vertcat(q_c[0:3], 0, 0, q_c[3], q_c[4:7])


def level_ee_velocity(q_c: SX, q_c_dot: SX, arm: ArmModel) -> SX:
    """The end-effector's velocity as (16) sees it: the vehicle level (``nsb_coordinates``).

    ``q_c`` may be any expression (a measurement with its error): the derivative is taken
    on a fresh symbol, then substituted.
    """
    qs = SX.sym("q_c", 7)
    p = am.ee_position(nsb_coordinates(qs), arm)
    return ca.substitute(ca.jtimes(p, qs, q_c_dot), qs, q_c)


def damped_pseudo_inverse(jac: SX, damping_max: SX, threshold: SX) -> tuple[Callable[[SX], SX], SX]:
    """Right pseudo-inverse ``J^T (J J^T + lambda^2 I)^-1`` of a 3xn ``J``, variable damping.

    ``lambda^2 = damping_max^2 (1 - w / threshold)^2`` while the manipulability
    ``w = sqrt(det(J J^T))`` is below ``threshold``, else 0 (exact inverse (16)).
    Returns the pseudo-inverse as an operator ``v -> J^+ v`` (applied as ``J^T (A^-1 v)``:
    fewer operations than forming the 7x3 matrix, in the C and in its time derivative)
    and ``lambda^2``. For ``Jc`` of (15) ``J J^T >= I`` (its UAV columns are the identity),
    so with a threshold below 1 the damping never acts there.
    """
    jjt = jac @ jac.T
    _, det = symmetric_inverse_3x3(jjt)
    w = ca.sqrt(ca.fmax(det, 0))
    ratio = ca.fmax(1 - w / threshold, 0)
    lam2 = damping_max**2 * ratio**2
    inv, _ = symmetric_inverse_3x3(jjt + lam2 * ca.SX.eye(3))

    def apply(v: SX) -> SX:
        return jac.T @ (inv @ v)

    return apply, lam2


#: Entries of ``q_c`` that move the end-effector without a tilt first: the vehicle's height
#: (its thrust's magnitude) and the three joints.
COLLOCATED = [2, 4, 5, 6]


def arm_path_velocity(jc: SX, v_arm: SX, damping_max: SX, threshold: SX) -> tuple[SX, SX]:
    """Rates of the joints and of the vehicle's height that move the end-effector by ``v_arm``.

    ``S J_a^+ v_arm`` (7,) in ``q_c``'s order, with ``J_a = Jc[:, COLLOCATED]`` (the
    vehicle's z and the joints; the vehicle's horizontal translation and yaw stay still) and
    the damped inverse of ``damped_pseudo_inverse``, and the end-effector velocity it gives,
    ``J_a J_a^+ v_arm`` (``v_arm`` itself away from a singular ``J_a``). Why: moving the
    vehicle sideways to move its end-effector needs a tilt first, which swings the
    end-effector the other way (a right-half-plane zero near ``sqrt(g / h)``, ``h`` the
    end-effector's depth below the rotors); the joints and the thrust move it directly. The
    height is in the set because the joints alone are ill-conditioned at the rest posture
    (links 2 and 3 nearly in line: ``|det J_eta| = 3.2e-3 m^3``, and 1 cm along x would take
    0.13 rad and 0.22 rad of joints 2 and 3 to keep the height), with it they are not.
    """
    j_a = jc[:, COLLOCATED]
    pinv, _ = damped_pseudo_inverse(j_a, damping_max, threshold)
    rates = pinv(v_arm)
    full = ca.SX.zeros(7)
    for k, entry in enumerate(COLLOCATED):
        full[entry] = rates[k]
    return full, j_a @ rates


def row_pseudo_inverse(row: SX) -> SX:
    """Pseudo-inverse of a nonzero 1xn Jacobian."""
    return row.T / ca.dot(row, row)


def obstacle_distance(p_uav: SX, obstacle: SX, vertical_weight: SX) -> SX:
    """Distance from the quadrotor to the obstacle [m]: to a point, or to a vertical pole."""
    d = p_uav - obstacle
    return ca.sqrt(d[0] ** 2 + d[1] ** 2 + vertical_weight * d[2] ** 2)


def nsb_velocity(
    q_c: SX,
    p_d: SX,
    v_d: SX,
    arm: ArmModel,
    gains: NsbGains,
    v_arm: SX | None = None,
    arm_threshold: SX | None = None,
) -> dict[str, SX]:
    """Desired velocity of the controlled coordinates ``q_dot_cd`` (16) with the subtasks.

    Parameters
    ----------
    q_c : SX (7,)
        Measured ``[x, y, z, psi, eta]`` [m, rad].
    p_d, v_d : SX (3,)
        Desired end-effector position [m] and velocity [m/s] from (6).
    arm : ArmModel
        The controller's (nominal) arm geometry.
    gains : NsbGains
        Task parameters.
    v_arm : SX (3,), optional
        The part of ``v_d`` the arm joints and the vehicle's height realise alone (beyond the
        paper; None: (16) as written). The main task becomes ``Jc^+ (v_d - J_a J_a^+ v_arm +
        Lambda e) + S J_a^+ v_arm``, with ``J_a`` the columns ``COLLOCATED`` of ``Jc`` and
        ``S`` placing their rates in ``q_c``: still ``Jc q_dot = v_d + Lambda e`` exactly, but
        the vehicle's horizontal share of ``v_arm`` is zero (``arm_path_velocity``).
    arm_threshold : SX, optional
        The damping of ``J_a^+`` starts below this ``sqrt(det(J_a J_a^T))`` [m^3].

    Returns
    -------
    dict
        ``q_dot_cd`` (7,), the main-task error ``e_main`` (3,), ``Jc``, ``N1``, the
        subtask velocity ``v_sub`` (already projected into ``N1``), the obstacle
        distance and activation, the joint-limit activations and ``lambda^2``.
    """
    q9 = nsb_coordinates(q_c)
    p = am.ee_position(q9, arm)
    jc = ca.jacobian(p, q_c)
    jc_pinv, lam2 = damped_pseudo_inverse(jc, gains.damping_max, gains.damping_threshold)
    e_main = p_d - p
    if v_arm is None:
        v_main = jc_pinv(v_d + gains.main_gain * e_main)
    else:
        by_arm, realised = arm_path_velocity(jc, v_arm, gains.damping_max, arm_threshold)
        v_main = jc_pinv(v_d - realised + gains.main_gain * e_main) + by_arm

    # Projectors applied as v - J^+ (J v): matrix-vector products only (cheaper C than 7x7).
    def n_main(v: SX) -> SX:
        return v - jc_pinv(jc @ v)

    dist, h_obs, v_obs, n_obs = _obstacle_task(q_c, gains)

    eta = q_c[4:7]
    v_joint, keep_joint, h_joint = _joint_limit_task(eta, gains)

    # rest posture for yaw and joints
    rest = gains.rest_posture - ca.vertcat(q_c[3], eta)
    v_rest = ca.vertcat(ca.SX.zeros(3), gains.rest_gain * rest)

    v_low = v_joint + keep_joint * v_rest
    below = v_main + n_main(v_obs + n_obs(v_low))  # paper: tracking first
    above = v_obs + n_obs(v_main + n_main(v_low))  # option: avoidance first
    w = gains.obstacle_above_main
    q_dot_cd = (1 - w) * below + w * above
    return {
        "q_dot_cd": q_dot_cd,
        "e_main": e_main,
        "ee_level": p,
        "Jc": jc,
        "N1": ca.SX.eye(7) - jc_pinv(jc),
        "v_sub": below - v_main,
        "obstacle_distance": dist,
        "obstacle_activation": h_obs,
        "joint_activation": h_joint,
        "damping": lam2,
    }


def _obstacle_task(q_c: SX, gains: NsbGains):
    """The obstacle subtask: distance, activation, velocity and its null-space projector.

    The task variable is the distance, desired ``R``, active inside ``R``; the projector
    is applied as ``v - h J^+ (J v)``.
    """
    dist = obstacle_distance(q_c[0:3], gains.obstacle, gains.obstacle_vertical_weight)
    j_obs = ca.jacobian(dist, q_c)
    h_obs = smoothstep((gains.activation_radius - dist) / gains.blend_width)
    j_obs_pinv = row_pseudo_inverse(j_obs)
    v_obs = h_obs * j_obs_pinv * gains.obstacle_gain * (gains.activation_radius - dist)

    def n_obs(v: SX) -> SX:
        return v - h_obs * j_obs_pinv * (j_obs @ v)

    return dist, h_obs, v_obs, n_obs


def _joint_limit_task(eta: SX, gains: NsbGains) -> tuple[SX, SX, SX]:
    """The joint-limit subtask: its velocity, the diagonal of its projector, its activation.

    Each joint is pulled back to the edge of its margin, active near a limit.
    """
    h_hi = smoothstep((eta - (gains.joint_upper - gains.joint_margin)) / (0.5 * gains.joint_margin))
    h_lo = smoothstep(((gains.joint_lower + gains.joint_margin) - eta) / (0.5 * gains.joint_margin))
    target_hi = gains.joint_upper - gains.joint_margin
    target_lo = gains.joint_lower + gains.joint_margin
    v_joint_arm = gains.joint_gain * (h_hi * (target_hi - eta) + h_lo * (target_lo - eta))
    h_joint = h_hi + h_lo  # never both: the margins do not overlap for a sane range
    v_joint = ca.vertcat(ca.SX.zeros(4), v_joint_arm)
    keep_joint = ca.vertcat(ca.SX.ones(4), 1 - h_joint)  # N_joint = diag(keep_joint)
    return v_joint, keep_joint, h_joint
