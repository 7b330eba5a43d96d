"""Rotation matrices and Euler-angle kinematics, ZYX convention (paper eqs. (1)-(2))."""

from __future__ import annotations

import casadi as ca

SX = ca.SX


def rot_x(angle: SX) -> SX:
    """Elementary rotation about x by ``angle`` [rad]."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(angle: SX) -> SX:
    """Elementary rotation about y by ``angle`` [rad]."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(angle: SX) -> SX:
    """Elementary rotation about z by ``angle`` [rad]."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def skew(v: SX) -> SX:
    """Cross-product matrix: ``skew(a) @ b == cross(a, b)``."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0)
    )


def rotation_matrix(euler: SX) -> SX:
    """World-from-body rotation ``R_world_body`` for ZYX Euler angles (1).

    Parameters
    ----------
    euler : SX (3,)
        Roll, pitch, yaw ``[phi, theta, psi]`` [rad].

    Returns
    -------
    SX (3, 3)
        ``Rz(psi) @ Ry(theta) @ Rx(phi)``.

    Notes
    -----
    Entry (1, 2) of (1) is printed as ``-s_psi c_theta + ...``; the product of the
    elementary rotations gives ``-s_psi c_phi + c_psi s_theta s_phi``, which is used
    here (the printed entry would make R non-orthogonal).
    """
    phi, theta, psi = euler[0], euler[1], euler[2]
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def euler_rate_matrix(euler: SX) -> SX:
    """``T(Phi)`` of (2): Euler-angle rates from body rates, ``Phi_dot = T @ omega_B``."""
    phi, theta = euler[0], euler[1]
    sp, cp, st, ct = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
    tt = st / ct  # not tan(theta): sin and cos are shared with R and W
    return ca.vertcat(
        ca.horzcat(1, sp * tt, cp * tt), ca.horzcat(0, cp, -sp), ca.horzcat(0, sp / ct, cp / ct)
    )


def body_rate_matrix(euler: SX) -> SX:
    """Inverse of (2): body rates from Euler-angle rates, ``omega_B = W @ Phi_dot``."""
    phi, theta = euler[0], euler[1]
    sp, cp, st, ct = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
    return ca.vertcat(
        ca.horzcat(1, 0, -st), ca.horzcat(0, cp, sp * ct), ca.horzcat(0, -sp, cp * ct)
    )
