"""Lyapunov functions of the quadrotor loops (21) and of the arm, and their nominal rates (22).

The "true" parameters are inputs: for the design model they are its constants; for the
full plant they are defined from the plant's own accelerations (see ``closed_loop``),
so that ``V`` is a function of the state and ``V_dot - nominal`` is the residual.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic.backstepping import BacksteppingGains, UavEstimates

SX = ca.SX


@dataclass(frozen=True)
class UavTruth:
    """The design model's unknowns: mass [kg], inertia (3,) [kg m^2], disturbances [N], [N m]."""

    mass: SX
    inertia: SX
    force: SX
    torque: SX

    @property
    def theta(self) -> SX:
        """``[Theta_phi, Theta_theta, Theta_psi]`` from the inertia."""
        ix, iy, iz = self.inertia[0], self.inertia[1], self.inertia[2]
        return ca.vertcat((iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz)


def uav_lyapunov(
    e1: SX,
    e2: SX,
    e_att: SX,
    e_att_rate: SX,
    est: UavEstimates,
    truth: UavTruth,
    gains: BacksteppingGains,
) -> SX:
    """``V`` of (21), with the sums over the error index (NOTES.md).

    ``V = 1/2 (|e1|^2 + |e2|^2 + sum e_{3..8}^2 + m~^2/(g_m m) + sum I~^2/(g_I I)
    + sum Theta~^2/g_Theta + F~^T g_F^-1 F~ / m + sum tau~^2/(g_tau I))``.
    """
    m_t = truth.mass - est.mass
    i_t = truth.inertia - est.inertia
    th_t = truth.theta - est.theta
    f_t = truth.force - est.force
    t_t = truth.torque - est.torque
    v = ca.dot(e1, e1) + ca.dot(e2, e2) + ca.dot(e_att, e_att) + ca.dot(e_att_rate, e_att_rate)
    v += m_t**2 / (gains.gamma_m * truth.mass)
    v += ca.sum1(i_t**2 / (gains.gamma_inertia * truth.inertia))
    v += ca.sum1(th_t**2 / gains.gamma_theta)
    v += ca.sum1(f_t**2 / gains.gamma_force) / truth.mass
    v += ca.sum1(t_t**2 / (gains.gamma_torque * truth.inertia))
    return 0.5 * v


def uav_nominal_rate(e1: SX, e2: SX, e_att: SX, e_att_rate: SX, gains: BacksteppingGains) -> SX:
    """``-sum c_i e_i^2`` of (22)."""
    c_a = gains.c_att[0::2]
    c_b = gains.c_att[1::2]
    return -(
        ca.dot(gains.c1 * e1, e1)
        + ca.dot(gains.c2 * e2, e2)
        + ca.dot(c_a * e_att, e_att)
        + ca.dot(c_b * e_att_rate, e_att_rate)
    )


def arm_lyapunov(s: SX, mass_matrix: SX, a_tilde: SX, gamma: SX) -> SX:
    """``V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~`` of the Slotine-Li controller."""
    return 0.5 * ca.dot(s, mass_matrix @ s) + 0.5 * ca.sum1(a_tilde**2 / gamma)


def arm_nominal_rate(s: SX, k_d: SX) -> SX:
    """``-s^T K_D s``."""
    return -k_d * ca.dot(s, s)
