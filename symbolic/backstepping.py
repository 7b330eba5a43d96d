"""Adaptive backstepping for one quadrotor (paper eqs. (17)-(20), read as in NOTES.md).

Design model: ``m zeta_ddot = u - m g mu3 + F_dis`` with the thrust vector ``u`` of (17),
and ``I_x phi_ddot = (I_y - I_z) theta_dot psi_dot + tau_x + tau_dis_x`` (and cyclic),
with unknown constant ``m``, ``I``, ``Theta`` and disturbances ``F_dis``, ``tau_dis``.

Errors (backstepping, NOTES.md sign): ``e1 = zeta - zeta_d``, ``e2 = e1_dot + c1 e1``;
``e3 = phi - phi_d``, ``e4 = e3_dot + c3 e3``; ``e5``, ``e6`` for theta; ``e7``, ``e8``
for psi. With these the laws (19)-(20) give ``V_dot = -sum c_i e_i^2`` (22).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])

#: Names of the 13 adaptive estimates, in state order.
ESTIMATE_NAMES = (
    "m_hat",
    "Ix_hat",
    "Iy_hat",
    "Iz_hat",
    "Theta_phi_hat",
    "Theta_theta_hat",
    "Theta_psi_hat",
    "Fx_hat",
    "Fy_hat",
    "Fz_hat",
    "tau_x_hat",
    "tau_y_hat",
    "tau_z_hat",
)
#: Their units, in the same order.
ESTIMATE_UNITS = ("kg",) + ("kg m^2",) * 3 + ("-",) * 3 + ("N",) * 3 + ("N m",) * 3


@dataclass(frozen=True)
class BacksteppingGains:
    """Symbols of the backstepping gains and adaptation rates (Table I).

    ``c1``, ``c2`` are per-axis (3,); ``c_att`` is ``[c3, c4, c5, c6, c7, c8]``;
    ``gamma_m`` scalar; ``gamma_inertia``, ``gamma_theta``, ``gamma_force``,
    ``gamma_torque`` are (3,), ordered x/phi, y/theta, z/psi.
    """

    c1: SX
    c2: SX
    c_att: SX
    gamma_m: SX
    gamma_inertia: SX
    gamma_theta: SX
    gamma_force: SX
    gamma_torque: SX


@dataclass(frozen=True)
class UavEstimates:
    """The 13 estimates of ``ESTIMATE_NAMES`` split by meaning."""

    mass: SX
    inertia: SX
    theta: SX
    force: SX
    torque: SX

    @staticmethod
    def from_vector(v: SX) -> UavEstimates:
        """Split a 13-vector."""
        return UavEstimates(v[0], v[1:4], v[4:7], v[7:10], v[10:13])


def thrust_and_attitude(u: SX, psi_d: SX) -> tuple[SX, SX, SX]:
    """Thrust ``F`` and desired roll/pitch that realise the thrust vector ``u`` (17).

    ``F = |u|``, ``phi_d = asin((ux s_psi - uy c_psi) / F)``,
    ``theta_d = atan2(ux c_psi + uy s_psi, uz)``, so that ``R(phi_d, theta_d, psi_d) mu3 F = u``.
    """
    f = ca.norm_2(u)
    s, c = ca.sin(psi_d), ca.cos(psi_d)
    phi_d = ca.asin((u[0] * s - u[1] * c) / f)
    theta_d = ca.atan2(u[0] * c + u[1] * s, u[2])
    return f, phi_d, theta_d


def euler_couplings(euler_rate: SX) -> SX:
    """Couplings of (4): ``[theta_dot psi_dot, phi_dot psi_dot, phi_dot theta_dot]``."""
    p, q, r = euler_rate[0], euler_rate[1], euler_rate[2]
    return ca.vertcat(q * r, p * r, p * q)


def position_control(
    zeta: SX,
    zeta_dot: SX,
    zeta_d: SX,
    zeta_dot_d: SX,
    zeta_ddot_d: SX,
    est: UavEstimates,
    gains: BacksteppingGains,
    gravity: SX,
) -> dict[str, SX]:
    """Thrust vector ``u`` (17)-(18) and the rates of ``m_hat``, ``F_hat`` (19)-(20).

    Returns ``u`` (3,) [N], ``e1``, ``e2`` (3,), ``F_bar`` (3,) [m/s^2] and
    ``estimate_dot`` = ``[m_hat_dot, F_hat_dot (3)]``.
    """
    c1, c2 = gains.c1, gains.c2
    e1 = zeta - zeta_d
    e2 = zeta_dot - zeta_dot_d + c1 * e1
    e1_dot = e2 - c1 * e1
    f_bar = -e1 - c2 * e2 + gravity * E3 + zeta_ddot_d - c1 * e1_dot  # (18), eta_dd -> zeta_dd
    u = est.mass * f_bar - est.force  # (17)
    rates = ca.vertcat(-gains.gamma_m * ca.dot(e2, f_bar), gains.gamma_force * e2)  # (19), (20)
    return {"u": u, "e1": e1, "e2": e2, "F_bar": f_bar, "estimate_dot": rates}


def attitude_control(
    euler: SX,
    euler_rate: SX,
    att_d: SX,
    att_dot_d: SX,
    att_ddot_d: SX,
    est: UavEstimates,
    gains: BacksteppingGains,
) -> dict[str, SX]:
    """Body torques (17)-(18) and the rates of ``I_hat``, ``Theta_hat``, ``tau_hat`` (19)-(20).

    ``att_d`` is the desired ``[phi, theta, psi]`` [rad] with its first two derivatives.
    Returns ``torque`` (3,) [N m], ``e_att`` = ``[e3, e5, e7]``, ``e_att_rate`` =
    ``[e4, e6, e8]``, ``tau_bar`` (3,) and ``estimate_dot`` =
    ``[I_hat_dot (3), Theta_hat_dot (3), tau_hat_dot (3)]``.
    """
    c_a = gains.c_att[0::2]  # c3, c5, c7
    c_b = gains.c_att[1::2]  # c4, c6, c8
    e_a = euler - att_d
    e_b = euler_rate - att_dot_d + c_a * e_a
    e_a_dot = e_b - c_a * e_a
    coupling = euler_couplings(euler_rate)
    tau_bar = -e_a - c_b * e_b + att_ddot_d - c_a * e_a_dot - est.theta * coupling  # (18)
    torque = est.inertia * tau_bar - est.torque  # (17)
    rates = ca.vertcat(
        -gains.gamma_inertia * e_b * tau_bar,  # (19)
        gains.gamma_theta * e_b * coupling,  # (19)
        gains.gamma_torque * e_b,  # (20)
    )
    return {
        "torque": torque,
        "e_att": e_a,
        "e_att_rate": e_b,
        "tau_bar": tau_bar,
        "estimate_dot": rates,
    }


def estimate_rates(position: dict[str, SX], attitude: dict[str, SX]) -> SX:
    """The 13 estimate rates in ``ESTIMATE_NAMES`` order."""
    p, a = position["estimate_dot"], attitude["estimate_dot"]
    return ca.vertcat(p[0], a[0:3], a[3:6], p[1:4], a[6:9])
