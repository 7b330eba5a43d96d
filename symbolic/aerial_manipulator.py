"""One aerial manipulator (quadrotor + 3-DOF arm) as a coupled multibody system.

Generalised coordinates ``q = [zeta, Phi, eta]`` (9): world position of the quadrotor's
centre of mass, ZYX Euler angles, joint angles. The equations of motion come from the
Lagrangian of the quadrotor body and the three links, with the exact Euler kinematics
``omega_B = W(Phi) Phi_dot``; they are (3) and (5) coupled without approximation.
The paper's decoupled forms (4), (5) and (12) are this system's approximations; the
Newton-Euler reaction of the arm on the quadrotor (12) is computed here exactly.
"""

from __future__ import annotations

import casadi as ca

from symbolic import arm as arm_mod
from symbolic.arm import ArmModel
from symbolic.linalg import gram, spd_solve
from symbolic.rotations import (
    body_rate_matrix,
    euler_rate_matrix,
    rot_y,
    rot_z,
    rotation_matrix,
    skew,
)

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])
E_Y = ca.DM([0.0, 1.0, 0.0])

#: Column indices of the controlled coordinates ``q_c = [x, y, z, psi, eta1..3]`` (14).
CONTROLLED = [0, 1, 2, 5, 6, 7, 8]
#: Column indices of the uncontrolled coordinates ``q_u = [phi, theta]`` (14).
UNCONTROLLED = [3, 4]


def split(q: SX) -> tuple[SX, SX, SX]:
    """``(zeta, Phi, eta)`` of a 9-vector of generalised coordinates."""
    return q[0:3], q[3:6], q[6:9]


def ee_position(q: SX, arm: ArmModel) -> SX:
    """End-effector position in the world frame, ``zeta_me(q)`` [m]."""
    zeta, euler, eta = split(q)
    return zeta + rotation_matrix(euler) @ arm_mod.ee_position_body(eta, arm)


def ee_jacobian(q: SX, arm: ArmModel) -> SX:
    """``J = d zeta_me / dq`` (13), 3x9."""
    return ca.jacobian(ee_position(q, arm), q)


def ee_jacobian_split(q: SX, arm: ArmModel) -> tuple[SX, SX]:
    """``(J_c, J_u)`` of (15): columns ``[x, y, z, psi, eta]`` (3x7) and ``[phi, theta]`` (3x2)."""
    jac = ee_jacobian(q, arm)
    return jac[:, CONTROLLED], jac[:, UNCONTROLLED]


def link_com_positions_world(q: SX, arm: ArmModel) -> list[SX]:
    """World positions of the three link centres of mass [m]."""
    zeta, euler, eta = split(q)
    rot = rotation_matrix(euler)
    return [zeta + rot @ c for c in arm_mod.link_com_positions(eta, arm)]


def kinetic_energy(q: SX, q_dot: SX, uav_mass: SX, uav_inertia: SX, arm: ArmModel) -> SX:
    """Kinetic energy of quadrotor body and links [J]."""
    _, euler, eta = split(q)
    _, euler_dot, eta_dot = split(q_dot)
    omega_b = body_rate_matrix(euler) @ euler_dot
    t = 0.5 * uav_mass * ca.dot(q_dot[0:3], q_dot[0:3])
    t += 0.5 * ca.dot(omega_b, ca.diag(uav_inertia) @ omega_b)
    coms = link_com_positions_world(q, arm)
    jws = arm_mod.link_angular_jacobians(eta)
    inertias = arm_mod.link_inertia_body(eta, arm)
    for k in range(3):
        v = ca.jtimes(coms[k], q, q_dot)
        w = omega_b + jws[k] @ eta_dot  # link rate in the body frame
        t += 0.5 * arm.link_mass[k] * ca.dot(v, v) + 0.5 * ca.dot(w, inertias[k] @ w)
    return t


def potential_energy(q: SX, uav_mass: SX, arm: ArmModel, gravity: SX) -> SX:
    """Gravitational potential energy [J] (zero at z = 0)."""
    coms = link_com_positions_world(q, arm)
    u = uav_mass * gravity * q[2]
    for k in range(3):
        u += arm.link_mass[k] * gravity * coms[k][2]
    return u


def generalized_force(
    q: SX,
    thrust: SX,
    torque: SX,
    joint_torque: SX,
    force_ee: SX,
    arm: ArmModel,
    force_uav: SX | None = None,
) -> SX:
    """Generalised forces of thrust, body torque, joint torques and an end-effector force.

    ``force_ee`` is the world-frame force on the end-effector (the cable's pull) [N];
    ``force_uav`` a world-frame force at the quadrotor's centre of mass (wind) [N].
    """
    _, euler, _ = split(q)
    rot = rotation_matrix(euler)
    q_thrust = ca.vertcat(rot @ E3 * thrust, body_rate_matrix(euler).T @ torque, joint_torque)
    q_ext = ee_jacobian(q, arm).T @ force_ee
    if force_uav is not None:
        q_ext += ca.vertcat(force_uav, ca.SX.zeros(6))
    return q_thrust + q_ext


def mass_matrix(q: SX, uav_mass: SX, uav_inertia: SX, arm: ArmModel) -> SX:
    """9x9 generalised inertia matrix of the aerial manipulator."""
    q_dot = ca.SX.sym("q_dot_mm", 9)
    t = kinetic_energy(q, q_dot, uav_mass, uav_inertia, arm)
    m = ca.jacobian(ca.gradient(t, q_dot), q_dot)
    return ca.substitute(m, q_dot, ca.SX.zeros(9))


def accelerations(
    q: SX,
    q_dot: SX,
    thrust: SX,
    torque: SX,
    joint_torque: SX,
    force_ee: SX,
    uav_mass: SX,
    uav_inertia: SX,
    arm: ArmModel,
    gravity: SX,
    force_uav: SX | None = None,
) -> SX:
    """``q_ddot`` from ``M(q) q_ddot + h(q, q_dot) = Q`` (Euler-Lagrange).

    ``h = d/dt(dT/dq_dot)|_(q_ddot = 0) - dT/dq + dU/dq``, the first term a directional
    derivative (``jtimes``) rather than a full Jacobian. The translational block of ``M``
    is the total mass times the identity, so ``zeta_ddot`` is eliminated first and a 6x6
    system is solved for the angular and joint accelerations (Schur complement).
    """
    m = mass_matrix(q, uav_mass, uav_inertia, arm)
    t = kinetic_energy(q, q_dot, uav_mass, uav_inertia, arm)
    u = potential_energy(q, uav_mass, arm, gravity)
    h = ca.jtimes(ca.gradient(t, q_dot), q, q_dot) - ca.gradient(t, q) + ca.gradient(u, q)
    b = generalized_force(q, thrust, torque, joint_torque, force_ee, arm, force_uav) - h
    return solve_mass_matrix(m, b, uav_mass + ca.sum1(arm.link_mass))


def solve_mass_matrix(m: SX, b: SX, m_total: SX) -> SX:
    """``M^-1 b`` for a 9x9 inertia whose translational block is ``m_total I``.

    The translational accelerations are eliminated first (Schur complement): a 6x6
    symmetric positive definite solve (LDL^T) instead of 9x9.
    """
    a, d = m[0:3, 3:9], m[3:9, 3:9]
    rest = spd_solve(d - a.T @ a / m_total, b[3:9] - a.T @ b[0:3] / m_total)
    return ca.vertcat((b[0:3] - a @ rest) / m_total, rest)


def arm_reaction_on_base(q: SX, q_dot: SX, q_ddot: SX, arm: ArmModel, gravity: SX) -> tuple[SX, SX]:
    """Force and torque of the arm on the quadrotor (12), exact Newton-Euler form.

    ``F_mani = -sum_k m_k (p_ddot_ck + g e3)`` and
    ``tau_mani = -sum_k [(p_ck - zeta) x m_k (p_ddot_ck + g e3) + d/dt(I_k omega_k)]``,
    both in the world frame, the torque about the quadrotor's centre of mass. A force
    on the end-effector is not included: it is ``F_Load``, ``tau_Load`` of (11).
    (12) in the paper is the small-rate approximation of these sums (NOTES.md).
    """
    zeta, euler, eta = split(q)
    rot = rotation_matrix(euler)
    coms = link_com_positions_world(q, arm)
    jws = arm_mod.link_angular_jacobians(eta)
    inertias = arm_mod.link_inertia_body(eta, arm)
    omega_b = body_rate_matrix(euler) @ q_dot[3:6]
    force = ca.SX.zeros(3)
    torque = ca.SX.zeros(3)
    for k in range(3):
        vel = ca.jacobian(coms[k], q) @ q_dot
        acc = ca.jacobian(vel, q) @ q_dot + ca.jacobian(vel, q_dot) @ q_ddot
        f_k = arm.link_mass[k] * (acc + gravity * E3)
        # Angular momentum of link k about its centre of mass, world frame.
        h_k = rot @ (inertias[k] @ (omega_b + jws[k] @ q_dot[6:9]))
        h_dot = ca.jacobian(h_k, q) @ q_dot + ca.jacobian(h_k, q_dot) @ q_ddot
        force -= f_k
        torque -= ca.cross(coms[k] - zeta, f_k) + h_dot
    return force, torque


def body_inertia_and_bias(
    eta: SX, nu: SX, uav_mass: SX, uav_inertia: SX, arm: ArmModel
) -> tuple[SX, SX]:
    """``M(eta)`` and the velocity terms ``b(eta, nu)`` of ``M nu_dot + b = Q`` (Hamel form).

    Newton-Euler, projected: every body k (the quadrotor and three links) has the velocity
    Jacobians ``Jv_k = [I, -[c_k]x, Jc_k]`` (centre of mass ``c_k``, body frame) and
    ``Jw_k``, and at ``nu_dot = 0`` the accelerations ``a_k``, ``alpha_k``; then
    ``M = sum Jv^T m Jv + Jw^T I Jw`` and
    ``b = sum Jv^T m a_k + Jw^T (I alpha_k + w_k x I w_k)``: the Hamel equations'
    ``d/dt(dT/dnu)`` and gyroscopic terms without differentiating the kinetic energy.

    Written out by blocks for the C: the translational blocks through the first moment
    ``h = sum m_k c_k``, the symmetric blocks from their lower triangles, and the rotational
    terms in each link's own frame, where its inertia is diagonal and the angular velocity
    and acceleration follow from the joint-by-joint recursion
    ``w_k = Q_k^T w_(k-1) + z_k eta_dot_k``,
    ``alpha_k = Q_k^T alpha_(k-1) + (Q_k^T w_(k-1)) x z_k eta_dot_k``.
    """
    se = ca.SX.sym("eta_ne", 3)  # derivatives are taken with respect to pure symbols
    sd = ca.SX.sym("eta_dot_ne", 3)
    sw = ca.SX.sym("w_ne", 3)
    v = nu[0:3]
    coms = arm_mod.link_com_positions(se, arm)
    # link k's frame relative to its parent (the body for link 1), and its joint axis there
    relative = [rot_z(se[0]), rot_y(se[1]), rot_y(se[2])]
    axes = [E3, E_Y, E_Y]
    omegas, alphas = [], []
    omega, alpha = sw, ca.SX.zeros(3)
    for k in range(3):
        carried = relative[k].T @ omega
        alpha = relative[k].T @ alpha + ca.cross(carried, axes[k] * sd[k])
        omega = carried + axes[k] * sd[k]
        omegas.append(omega)
        alphas.append(alpha)

    j_uav = ca.diag(uav_inertia)
    m_total = uav_mass + ca.sum1(arm.link_mass)
    first_moment, first_moment_jac = ca.SX.zeros(3), ca.SX.zeros(3, 3)
    m_ww, m_we, m_ee = j_uav, ca.SX.zeros(3, 3), ca.SX.zeros(3, 3)
    b_v = uav_mass * ca.cross(sw, v)
    b_w = ca.cross(sw, j_uav @ sw)
    b_e = ca.SX.zeros(3)
    for k in range(3):
        c, mk = coms[k], arm.link_mass[k]
        d = arm.link_inertia[3 * k : 3 * k + 3]
        jc = ca.jacobian(c, se)
        c_rel = jc @ sd  # velocity of the centre of mass relative to the body
        # link-frame angular velocity = rot_t w + omega_jac eta_dot
        jac = ca.jacobian(omegas[k], ca.vertcat(sw, sd))
        rot_t, omega_jac = jac[:, 0:3], jac[:, 3:6]
        first_moment += mk * c
        first_moment_jac += mk * jc
        m_ww += mk * (ca.dot(c, c) * ca.SX.eye(3) - gram(c.T)) + gram(rot_t, d)
        m_we += mk * ca.horzcat(*[ca.cross(c, jc[:, j]) for j in range(3)])
        m_we += rot_t.T @ (d * omega_jac)
        m_ee += mk * gram(jc) + gram(omega_jac, d)
        a_k = (
            ca.cross(sw, v)
            + ca.cross(sw, ca.cross(sw, c))
            + 2 * ca.cross(sw, c_rel)
            + ca.jtimes(c_rel, se, sd)
        )
        f_k = mk * a_k
        moment = d * alphas[k] + ca.cross(omegas[k], d * omegas[k])  # link frame
        b_v += f_k
        b_w += ca.cross(c, f_k) + rot_t.T @ moment
        b_e += jc.T @ f_k + omega_jac.T @ moment
    h_x = skew(first_moment)
    m = ca.blockcat(
        [
            [m_total * ca.SX.eye(3), -h_x, first_moment_jac],
            [h_x, m_ww, m_we],
            [first_moment_jac.T, m_we.T, m_ee],
        ]
    )
    b = ca.vertcat(b_v, b_w, b_e)
    return ca.substitute([m, b], [ca.vertcat(se, sd, sw)], [ca.vertcat(eta, nu[6:9], nu[3:6])])


def accelerations_body(
    q: SX,
    q_dot: SX,
    thrust: SX,
    torque: SX,
    joint_torque: SX,
    force_ee: SX,
    uav_mass: SX,
    uav_inertia: SX,
    arm: ArmModel,
    gravity: SX,
    force_uav: SX | None = None,
) -> SX:
    """``q_ddot`` of the same multibody as ``accelerations``, in body quasi-velocities.

    With ``nu = [v_B, omega_B, eta_dot]`` (``v_B = R^T zeta_dot``, ``omega_B = W(Phi)
    Phi_dot``) the Hamel equations read ``M(eta) nu_dot + b(eta, nu) = Q_B``, where the
    inertia depends on the three joint angles only and ``b`` comes from a Newton-Euler
    pass (``body_inertia_and_bias``). Three times cheaper C than the Euler-angle Lagrangian,
    and an independent derivation of the same accelerations (the tests compare the two).
    """
    zeta_dot, euler, eta = q_dot[0:3], q[3:6], q[6:9]
    euler_dot, eta_dot = q_dot[3:6], q_dot[6:9]
    rot = rotation_matrix(euler)
    w_mat = body_rate_matrix(euler)
    v, w = rot.T @ zeta_dot, w_mat @ euler_dot
    nu = ca.vertcat(v, w, eta_dot)
    m, bias = body_inertia_and_bias(eta, nu, uav_mass, uav_inertia, arm)

    # generalised forces in body coordinates
    g_b = -gravity * (rot.T @ E3)  # gravitational acceleration in the body frame
    coms = arm_mod.link_com_positions(eta, arm)
    f_b = ca.vertcat(0, 0, thrust) + uav_mass * g_b
    tau_b = torque
    tau_eta = joint_torque
    for k in range(3):
        fk = arm.link_mass[k] * g_b
        f_b += fk
        tau_b += ca.cross(coms[k], fk)
        tau_eta += ca.jacobian(coms[k], eta).T @ fk
    ee = arm_mod.ee_position_body(eta, arm)
    fe = rot.T @ force_ee
    f_b += fe
    tau_b += ca.cross(ee, fe)
    tau_eta += ca.jacobian(ee, eta).T @ fe
    if force_uav is not None:
        f_b += rot.T @ force_uav
    rhs = ca.vertcat(f_b, tau_b, tau_eta) - bias

    nu_dot = solve_mass_matrix(m, rhs, uav_mass + ca.sum1(arm.link_mass))
    v_dot, w_dot, eta_ddot = nu_dot[0:3], nu_dot[3:6], nu_dot[6:9]
    zeta_ddot = rot @ (v_dot + ca.cross(w, v))
    w_rate = ca.jtimes(w_mat @ euler_dot, euler, euler_dot)  # W_dot Phi_dot
    euler_ddot = euler_rate_matrix(euler) @ (w_dot - w_rate)  # W^-1 in closed form (2)
    return ca.vertcat(zeta_ddot, euler_ddot, eta_ddot)
