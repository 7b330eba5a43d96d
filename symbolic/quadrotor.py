"""The quadrotor's decoupled dynamics (paper eq. (4)), the controllers' design model."""

from __future__ import annotations

import casadi as ca

from symbolic.rotations import rotation_matrix

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])


def translational_acceleration(euler: SX, thrust: SX, force_ext: SX, mass: SX, gravity: SX) -> SX:
    """World-frame acceleration ``zeta_ddot`` of (4) [m/s^2].

    ``m zeta_ddot = R(Phi) mu3 F - m g mu3 + F_ext``, with ``F_ext = F_mani + F_Load``.

    Notes
    -----
    (4) writes the weight as ``m_uav g`` with a different mass from the one on the left;
    here the weight of the mass that the thrust carries directly is ``m g`` and every
    other weight (the load's share) enters through ``force_ext``.
    """
    return rotation_matrix(euler) @ E3 * thrust / mass - gravity * E3 + force_ext / mass


def translational_acceleration_from_force(
    thrust_vector: SX, force_ext: SX, mass: SX, gravity: SX
) -> SX:
    """(4) with the thrust vector ``R mu3 F`` given directly (design model of (17)-(22))."""
    return thrust_vector / mass - gravity * E3 + force_ext / mass


def attitude_acceleration(euler_rate: SX, torque: SX, torque_ext: SX, inertia: SX) -> SX:
    """Euler-angle accelerations of (4) under Assumption 1 (``T = I``) [rad/s^2].

    ``I_x phi_ddot = (I_y - I_z) theta_dot psi_dot + tau_x + tau_ext_x`` and cyclic.
    ``inertia`` is ``[I_x, I_y, I_z]`` [kg m^2]; torques are in the body frame [N m].
    """
    ix, iy, iz = inertia[0], inertia[1], inertia[2]
    p, q, r = euler_rate[0], euler_rate[1], euler_rate[2]
    return ca.vertcat(
        ((iy - iz) * q * r + torque[0] + torque_ext[0]) / ix,
        ((iz - ix) * p * r + torque[1] + torque_ext[1]) / iy,
        ((ix - iy) * p * q + torque[2] + torque_ext[2]) / iz,
    )
