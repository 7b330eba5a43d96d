"""The cable-suspended bar: desired end-effector positions, load pose and tensions (6)-(11).

The load is quasi-static, as in the paper: its pose is an algebraic function of the two
end-effector positions (7)-(9) and each cable carries half of its weight (10).
"""

from __future__ import annotations

import casadi as ca

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])

#: The bar hangs on two cables, one from each end-effector (7)-(10): the paper's families
#: have as many agents (teams of N have their own payload, ``symbolic/payload.py``).
BAR_CABLES = 2


def bar_direction(alpha: SX, beta: SX) -> SX:
    """Unit vector from attach point 1 to attach point 2 for load attitude (alpha, beta)."""
    return ca.vertcat(ca.cos(beta) * ca.cos(alpha), ca.cos(beta) * ca.sin(alpha), ca.sin(beta))


def ee_desired_from_load(
    load_pose: SX, load_length: SX, cable_length_1: SX, cable_length_2: SX
) -> tuple[SX, SX]:
    """Desired end-effector positions from a load pose ``[x, y, z, alpha, beta]`` (6) [m].

    Assumes vertical cables: each end-effector sits ``L_str,i`` straight above its
    attach point ``p_L -/+ (L_L / 2) d(alpha, beta)``.
    """
    centre = load_pose[0:3]
    half = 0.5 * load_length * bar_direction(load_pose[3], load_pose[4])
    return centre - half + cable_length_1 * E3, centre + half + cable_length_2 * E3


def load_pose_from_ee(
    p_ee_1: SX, p_ee_2: SX, load_length: SX, cable_length_1: SX, cable_length_2: SX
) -> dict[str, SX]:
    """Load attach points, centre and attitude from the two end-effector positions (7)-(9).

    Returns
    -------
    dict
        ``attach_1``, ``attach_2`` (3,) [m], ``centre`` (3,) [m], ``alpha``, ``beta`` [rad],
        and ``splay_cos_1``, ``splay_cos_2``: the arguments of the arccos in (7)-(8), whose
        magnitude must stay below 1 for the geometry to exist.

    Notes
    -----
    The splay of (7)-(8) is measured between ``zeta_me,i - L_str,i mu3`` (the points the
    cables reach hanging vertically), not between the end-effectors, so that unequal cables
    round-trip with (6) (beyond the paper; identical to it for equal cables).
    ``theta_R`` of (9) is taken as ``atan2(y_2 - y_1, x_2 - x_1)``: the printed
    ``atan((y_1 - y_2)/(x_1 - x_2))`` is the same angle modulo pi, and atan2 picks the
    branch for which (7)-(8) place attach point 1 on agent 1's side.
    """
    # Unequal cables (beyond the paper): (7)-(8) measure the splay from the distance
    # between the end-effectors, which equals the bar's length when the cables hang
    # vertically only if L_str,1 = L_str,2. Measured between the points each cable would
    # reach hanging vertically, ``zeta_me,i - L_str,i mu3``, it is the bar's length for
    # vertical cables of any lengths, so (6) -> (7)-(9) round-trips exactly; for equal
    # lengths the vector is the paper's ``zeta_me,2 - zeta_me,1`` to the bit.
    gap = p_ee_2 - p_ee_1 - (cable_length_2 - cable_length_1) * E3
    ee_dis = ca.norm_2(gap)
    cos_1 = (ee_dis - load_length) / (2 * cable_length_1)
    cos_2 = (ee_dis - load_length) / (2 * cable_length_2)
    # sin(acos(c)) = sqrt(1 - c^2): same value, smooth at c = 0 (vertical cables).
    z_1 = p_ee_1[2] - cable_length_1 * ca.sqrt(1 - cos_1**2)
    z_2 = p_ee_2[2] - cable_length_2 * ca.sqrt(1 - cos_2**2)
    l_xy = ca.sqrt(load_length**2 - (z_1 - z_2) ** 2)
    dx, dy = p_ee_2[0] - p_ee_1[0], p_ee_2[1] - p_ee_1[1]
    theta_r = ca.atan2(dy, dx)
    mid_x = 0.5 * (p_ee_1[0] + p_ee_2[0])
    mid_y = 0.5 * (p_ee_1[1] + p_ee_2[1])
    # (cos, sin)(theta_r) without the trigonometry: the unit horizontal direction 1 -> 2
    half_xy = 0.5 * l_xy * ca.vertcat(dx, dy) / ca.sqrt(dx**2 + dy**2)
    attach_1 = ca.vertcat(mid_x - half_xy[0], mid_y - half_xy[1], z_1)
    attach_2 = ca.vertcat(mid_x + half_xy[0], mid_y + half_xy[1], z_2)
    centre = 0.5 * (attach_1 + attach_2)
    beta = ca.asin((z_2 - z_1) / load_length)
    return {
        "attach_1": attach_1,
        "attach_2": attach_2,
        "centre": centre,
        "alpha": theta_r,
        "beta": beta,
        "splay_cos_1": cos_1,
        "splay_cos_2": cos_2,
    }


def cable_tension(p_ee: SX, attach: SX, load_mass: SX, gravity: SX) -> SX:
    """Force of cable i on the load, ``T_L,i`` of (10) [N], world frame.

    ``P = zeta_me - p_attach``, ``sin(theta_str) = P_z / |P|``, so
    ``T = m_L g P / (2 sin(theta_str) |P|) = m_L g P / (2 P_z)``: each cable carries half
    the weight vertically. The cable is slack when ``P_z <= 0``.
    """
    p = p_ee - attach
    return load_mass * gravity * p / (2 * p[2])


def load_interaction(p_uav: SX, p_ee: SX, rot: SX, tension: SX) -> tuple[SX, SX]:
    """Force (world) and torque (body) of the load on the quadrotor (11).

    The cable pulls the end-effector towards the load, ``f_ee = -T_L,i``; carried to the
    quadrotor by the arm this gives ``F_Load = f_ee`` and
    ``tau_Load = R^T ((zeta_me - zeta) x f_ee) = R^T ((zeta - zeta_me) x T_L,i)``.
    (11) writes a rotation ``R`` in front of both; ``T_L,i`` of (10) is already in the
    world frame, so the rotation is applied once, to express the torque in the body frame.
    """
    f_ee = -tension
    return f_ee, rot.T @ ca.cross(p_ee - p_uav, f_ee)


def ee_desired_trajectory(
    load_ref: SX, load_length: SX, cable_length_1: SX, cable_length_2: SX
) -> list[dict[str, SX]]:
    """Desired end-effector position and its first three derivatives for both agents (6).

    ``load_ref`` (20,) stacks the load pose ``[x, y, z, alpha, beta]`` and its first,
    second and third time derivatives. Differentiation is exact (chain rule through (6)).
    Returns one dict per agent with ``p``, ``v``, ``a``, ``j`` (3,).
    """
    pose, rate, acc, jerk = (load_ref[5 * k : 5 * k + 5] for k in range(4))
    targets = ee_desired_from_load(pose, load_length, cable_length_1, cable_length_2)
    out = []
    for p in targets:
        v = ca.jtimes(p, pose, rate)
        a = ca.jtimes(v, ca.vertcat(pose, rate), ca.vertcat(rate, acc))
        j = ca.jtimes(a, ca.vertcat(pose, rate, acc), ca.vertcat(rate, acc, jerk))
        out.append({"p": p, "v": v, "a": a, "j": j})
    return out
