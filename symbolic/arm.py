"""The 3-DOF arm: kinematics, Jacobians and Lagrangian dynamics (paper eq. (5)).

Geometry (body frame of the quadrotor, z up):

* joint 1 sits at ``mount`` and turns about the body z axis;
* link 1 (length ``L1``) points along -z from joint 1 to joint 2;
* joints 2 and 3 turn about the y axis of the frame rotated by joint 1;
* at ``eta = 0`` every link points straight down (-z), so the end-effector hangs
  ``L1 + L2 + L3`` below the mount; a positive ``eta2`` swings link 2 towards -x.

Each link k has a mass ``m_k``, its centre of mass at ``f_k`` of its length from its
proximal joint, and a diagonal inertia tensor in its own frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic.rotations import rot_y, rot_z

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ArmModel:
    """Symbols of one arm's physical parameters.

    Attributes
    ----------
    link_mass : SX (3,)
        Link masses [kg].
    link_length : SX (3,)
        Link lengths [m].
    com_fraction : SX (3,)
        Centre of mass of each link as a fraction of its length from the proximal joint [-].
    link_inertia : SX (9,)
        Diagonal inertia of links 1..3 in their own frames, ``[I1x, I1y, I1z, I2x, ...]``
        [kg m^2].
    mount : SX (3,)
        Position of joint 1 in the quadrotor body frame [m].
    """

    link_mass: SX
    link_length: SX
    com_fraction: SX
    link_inertia: SX
    mount: SX


def link_rotations(eta: SX) -> list[SX]:
    """Body-from-link rotations ``R_body_link_k`` for k = 1, 2, 3."""
    r1 = rot_z(eta[0])
    r2 = r1 @ rot_y(eta[1])
    r3 = r2 @ rot_y(eta[2])
    return [r1, r2, r3]


def joint_positions(eta: SX, arm: ArmModel) -> list[SX]:
    """Body-frame positions of joint 1, joint 2, joint 3 and the end-effector [m]."""
    rots = link_rotations(eta)
    points = [arm.mount]
    for k in range(3):
        points.append(points[-1] + rots[k] @ (-arm.link_length[k] * E3))
    return points


def link_com_positions(eta: SX, arm: ArmModel) -> list[SX]:
    """Body-frame positions of the three link centres of mass [m]."""
    p = joint_positions(eta, arm)
    return [p[k] + arm.com_fraction[k] * (p[k + 1] - p[k]) for k in range(3)]


def ee_position_body(eta: SX, arm: ArmModel) -> SX:
    """End-effector position in the quadrotor body frame [m]."""
    return joint_positions(eta, arm)[3]


def link_angular_jacobians(eta: SX) -> list[SX]:
    """Body-frame angular-velocity Jacobians: ``omega_link_k (body) = Jw_k @ eta_dot``."""
    axis1 = E3
    axis_y = rot_z(eta[0]) @ ca.DM([0.0, 1.0, 0.0])
    zero = ca.SX.zeros(3, 1)
    return [
        ca.horzcat(axis1, zero, zero),
        ca.horzcat(axis1, axis_y, zero),
        ca.horzcat(axis1, axis_y, axis_y),
    ]


def link_inertia_body(eta: SX, arm: ArmModel) -> list[SX]:
    """Inertia tensors of the links about their centres of mass, in the body frame."""
    rots = link_rotations(eta)
    out = []
    for k in range(3):
        diag = ca.diag(arm.link_inertia[3 * k : 3 * k + 3])
        out.append(rots[k] @ diag @ rots[k].T)
    return out


def mass_matrix(eta: SX, arm: ArmModel) -> SX:
    """Joint-space inertia matrix ``M(eta)`` of the arm on a fixed base (5)."""
    coms = link_com_positions(eta, arm)
    jws = link_angular_jacobians(eta)
    inertias = link_inertia_body(eta, arm)
    m = ca.SX.zeros(3, 3)
    for k in range(3):
        jv = ca.jacobian(coms[k], eta)
        m += arm.link_mass[k] * (jv.T @ jv) + jws[k].T @ inertias[k] @ jws[k]
    return m


def coriolis_matrix(eta: SX, eta_dot: SX, arm: ArmModel) -> SX:
    """``C(eta, eta_dot)`` of (5) from the Christoffel symbols of ``M``.

    ``C_ij = sum_k 0.5 (dM_ij/deta_k + dM_ik/deta_j - dM_jk/deta_i) eta_dot_k``, the
    choice that makes ``M_dot - 2 C`` skew-symmetric.
    """
    m = mass_matrix(eta, arm)
    # dmk[k] = dM/deta_k; vec/reshape are both column-major.
    dmk = [ca.reshape(ca.jacobian(ca.vec(m), eta[k]), 3, 3) for k in range(3)]
    c = ca.SX.zeros(3, 3)
    for i in range(3):
        for j in range(3):
            acc = 0
            for k in range(3):
                acc += 0.5 * (dmk[k][i, j] + dmk[j][i, k] - dmk[i][j, k]) * eta_dot[k]
            c[i, j] = acc
    return c


def potential_energy(eta: SX, arm: ArmModel, gravity_body: SX) -> SX:
    """Gravitational potential of the links [J]; ``gravity_body = g * R^T e3`` [m/s^2]."""
    coms = link_com_positions(eta, arm)
    return sum(arm.link_mass[k] * ca.dot(gravity_body, coms[k]) for k in range(3))


def gravity_vector(eta: SX, arm: ArmModel, gravity_body: SX) -> SX:
    """``G(eta)`` of (5), with gravity expressed in the (possibly tilted) body frame."""
    return ca.gradient(potential_energy(eta, arm, gravity_body), eta)


def kinetic_energy(eta: SX, eta_dot: SX, arm: ArmModel) -> SX:
    """Kinetic energy of the arm on a fixed base [J]."""
    return 0.5 * ca.dot(eta_dot, mass_matrix(eta, arm) @ eta_dot)


def ee_force_joint_torque(eta: SX, arm: ArmModel, force_body: SX) -> SX:
    """Joint torques ``J_m^T T_L`` of a force applied at the end-effector (5).

    Only the translational 3x3 block of ``J_m`` acts (NOTES.md), so the force is a
    pure force at the end-effector point, given in the body frame [N].
    """
    return ca.jacobian(ee_position_body(eta, arm), eta).T @ force_body


def joint_acceleration(
    eta: SX, eta_dot: SX, tau: SX, force_ee_body: SX, arm: ArmModel, gravity_body: SX
) -> SX:
    """Solve (5) for ``eta_ddot`` (base motion neglected, as in the paper)."""
    m = mass_matrix(eta, arm)
    rhs = (
        tau
        + ee_force_joint_torque(eta, arm, force_ee_body)
        - coriolis_matrix(eta, eta_dot, arm) @ eta_dot
        - gravity_vector(eta, arm, gravity_body)
    )
    return ca.solve(m, rhs)


def newton_euler_torque(
    eta: SX,
    eta_dot: SX,
    eta_dot_ref: SX,
    eta_ddot_ref: SX,
    arm: ArmModel,
    gravity_body: SX,
    force_ee_body: SX,
) -> SX:
    """``M eta_ddot_ref + C_ne(eta, eta_dot) eta_dot_ref + G - J^T f_ee``, Newton-Euler form.

    Summed over links: ``Jv^T m (Jv eta_ddot_ref + Jv_dot eta_dot_ref + g)`` and
    ``Jw^T (I alpha_ref + omega x I omega_ref)`` with ``omega = Jw eta_dot``,
    ``omega_ref = Jw eta_dot_ref``, ``alpha_ref = Jw eta_ddot_ref + Jw_dot eta_dot_ref``
    (Niemeyer-Slotine). ``C_ne`` is not the Christoffel matrix of ``coriolis_matrix`` but
    ``C_ne eta_dot`` is the same Coriolis vector and ``M_dot - 2 C_ne`` is skew-symmetric,
    all that the Slotine-Li argument needs, at a third of the operations of
    ``M eta_ddot_ref + coriolis_matrix(...) eta_dot_ref + ...``, which the tests compare it
    with (``arm_dynamics``).
    """
    # Jv_dot, Jw_dot are derivatives along eta_dot with eta_dot_ref held: take them with
    # respect to fresh symbols, since the reference may itself depend on eta.
    se, sd, sr, sa = (ca.SX.sym(n, 3) for n in ("eta_ne", "eta_dot_ne", "ref_ne", "ref_dd_ne"))
    coms = link_com_positions(se, arm)
    jws = link_angular_jacobians(se)
    rots = link_rotations(se)
    tau = -ca.jacobian(ee_position_body(se, arm), se).T @ force_ee_body
    for k in range(3):
        jv, jw, rot = ca.jacobian(coms[k], se), jws[k], rots[k]
        diag = ca.diag(arm.link_inertia[3 * k : 3 * k + 3])

        def inertia_times(v: SX, rot: SX = rot, diag: SX = diag) -> SX:
            return rot @ (diag @ (rot.T @ v))  # I_k v, evaluated in the link frame

        acc = jv @ sa + ca.jtimes(jv @ sr, se, sd)
        alpha = jw @ sa + ca.jtimes(jw @ sr, se, sd)
        moment = inertia_times(alpha) + ca.cross(jw @ sd, inertia_times(jw @ sr))
        tau += jv.T @ (arm.link_mass[k] * (acc + gravity_body)) + jw.T @ moment
    return ca.substitute(
        tau,
        ca.vertcat(se, sd, sr, sa),
        ca.vertcat(eta, eta_dot, eta_dot_ref, eta_ddot_ref),
    )
