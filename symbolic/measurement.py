"""What a robot measures, in the controller's coordinates (beyond the paper).

A flight computer's state estimator gives the attitude as a unit quaternion and the angular
velocity in the body frame; the controller (paper Section IV) reads ZYX Euler angles
``Phi = [phi, theta, psi]`` and their rates, the coordinates of (1)-(2). The conversions:

* ``euler_from_quaternion``: ``q = [w, x, y, z]`` (scalar first, world from body, the
  same rotation as ``rotations.rotation_matrix``), normalised first so that an estimator's
  drift off the unit sphere does not leak into the angles; pitch is clipped to
  ``[-pi/2, pi/2]`` (``asin`` of a rounded argument just above 1 would be NaN);
* ``euler_rates``: ``Phi_dot = T(Phi) omega_B``, the inverse of (2)
  (``rotations.euler_rate_matrix``), singular at ``theta = +-pi/2`` like the Euler
  angles themselves.

The yaw from ``atan2`` lies in ``(-pi, pi]``; the packaged controller unwraps it (its C
API, ``codegen/templates``), so a crossing of ``+-pi`` does not jump the yaw error by 2 pi.
"""

from __future__ import annotations

import casadi as ca

from symbolic.rotations import euler_rate_matrix

SX = ca.SX


def euler_from_quaternion(quat: SX) -> SX:
    """ZYX Euler angles ``[phi, theta, psi]`` [rad] of the quaternion ``[w, x, y, z]``."""
    w, x, y, z = (quat[k] / ca.norm_2(quat) for k in range(4))
    phi = ca.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = ca.asin(ca.fmin(ca.fmax(2 * (w * y - z * x), -1), 1))
    psi = ca.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return ca.vertcat(phi, theta, psi)


def euler_rates(euler: SX, omega_body: SX) -> SX:
    """Euler-angle rates [rad/s] from body angular velocity ``omega_body`` [rad/s], (2)."""
    return euler_rate_matrix(euler) @ omega_body


def coordinates(
    position: SX, velocity: SX, quat: SX, omega_body: SX, joints: SX, joint_rates: SX
) -> tuple[SX, SX]:
    """The controller's ``q = [zeta, Phi, eta]`` and ``q_dot`` (9 each) of one vehicle.

    ``position``, ``velocity`` (3,): the quadrotor's centre of mass and its velocity in
    the world frame [m, m/s]; ``quat`` (4,): its attitude ``[w, x, y, z]``; ``omega_body``
    (3,): its angular velocity in the body frame [rad/s]; ``joints``, ``joint_rates`` (3,):
    the arm's joint angles and rates [rad, rad/s].
    """
    euler = euler_from_quaternion(quat)
    q = ca.vertcat(position, euler, joints)
    q_dot = ca.vertcat(velocity, euler_rates(euler, omega_body), joint_rates)
    return q, q_dot
