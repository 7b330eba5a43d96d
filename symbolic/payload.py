"""A rigid payload hanging from N >= 2 pull-only cables (beyond the paper's quasi-static load).

State (13): world position of the centre of mass ``p`` [m], its velocity ``v`` [m/s], an
orientation quaternion ``quat = [w, x, y, z]`` (world from body) and the body-frame angular
velocity ``omega`` [rad/s].

* Orientation without Euler angles: the quaternion is integrated as it comes,
  ``quat_dot = 1/2 quat (x) [0, omega]``, and the rotation is always formed from
  ``quat / |quat|`` (``rotation_from_quaternion``), so ``R`` is orthonormal to rounding
  whatever the norm drift of fixed-step integration (which the rate keeps at zero exactly).
* A slender bar: its attachment points lie on its axis, so the cables exert no torque about
  that axis, and with equal transverse moments the axial spin decouples (``omega_x`` stays
  constant): the small axial moment (a solid cylinder's ``m r^2 / 2``) never divides a
  non-zero torque. The inertia is a full symmetric tensor in the body frame, inverted in
  closed form (``symmetric_inverse_3x3``), so plates and boxes use the same code.
* Cables: massless, a stiff pull-only spring-damper along the straight line from the
  attachment point to the end-effector: ``T = max(0, k s + c s_dot)`` while the stretch
  ``s = |e - a| - L`` is positive, zero when slack. The spring's force is continuous at
  ``s = 0`` (no energy created when a cable tightens or goes slack, and no time lost: the
  switch is a ``max`` inside the right-hand side); the damper only ever removes energy.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic.layout import PAYLOAD_STATE
from symbolic.linalg import symmetric_inverse_3x3
from symbolic.rotations import skew

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])
#: The state's entries and their units, in state order.
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
STATE_UNITS = ("m",) * 3 + ("m/s",) * 3 + ("-",) * 4 + ("rad/s",) * 3
N_STATE = PAYLOAD_STATE.size
assert len(STATE_NAMES) == len(STATE_UNITS) == N_STATE


@dataclass(frozen=True)
class PayloadModel:
    """Symbols of a rigid payload and its N cables.

    Attributes
    ----------
    mass : SX
        Payload mass [kg].
    inertia : SX (3, 3)
        Inertia tensor about the centre of mass, body frame [kg m^2] (symmetric).
    attach : SX (3, N)
        Attachment point of cable i (column i) in the body frame, from the centre of mass [m].
    cable_length : SX (N,)
        Unstretched cable lengths [m].
    stiffness : SX (N,)
        Cable stiffness [N/m].
    damping : SX (N,)
        Cable damping [N s/m], acting only while taut.
    """

    mass: SX
    inertia: SX
    attach: SX
    cable_length: SX
    stiffness: SX
    damping: SX

    @property
    def n_cables(self) -> int:
        """Number of cables N."""
        return int(self.attach.shape[1])


def split_state(x: SX) -> tuple[SX, SX, SX, SX]:
    """``(p, v, quat, omega)`` of a 13-vector payload state."""
    return tuple(x[PAYLOAD_STATE.slice(b)] for b, _, _ in PAYLOAD_STATE.blocks)


def rotation_from_quaternion(quat: SX) -> SX:
    """World-from-body rotation of ``quat / |quat|`` (``quat = [w, x, y, z]``, any norm > 0).

    ``R = I + 2 (w [u]x + [u]x^2) / |quat|^2`` with ``u = [x, y, z]``: orthonormal for any
    non-zero quaternion, the unit quaternion's rotation for a unit one.
    """
    w, u = quat[0], quat[1:4]
    k = skew(u)
    return ca.SX.eye(3) + (2 / ca.sumsqr(quat)) * (w * k + k @ k)


def quaternion_rate(quat: SX, omega_body: SX) -> SX:
    """``quat_dot = 1/2 quat (x) [0, omega_body]``: keeps ``|quat|`` constant exactly."""
    w, u = quat[0], quat[1:4]
    return 0.5 * ca.vertcat(-ca.dot(u, omega_body), w * omega_body + ca.cross(u, omega_body))


def attachment_points(x: SX, model: PayloadModel) -> tuple[SX, SX]:
    """World positions (3, N) and velocities (3, N) of the attachment points."""
    p, v, quat, omega = split_state(x)
    rot = rotation_from_quaternion(quat)
    n = model.n_cables
    pos = ca.horzcat(*[p + rot @ model.attach[:, i] for i in range(n)])
    vel = ca.horzcat(*[v + rot @ ca.cross(omega, model.attach[:, i]) for i in range(n)])
    return pos, vel


def cable_tensions(x: SX, ee_pos: SX, ee_vel: SX, model: PayloadModel) -> dict[str, SX]:
    """Each cable's tension and geometry.

    Parameters
    ----------
    x : SX (13,)
        Payload state.
    ee_pos, ee_vel : SX (3, N)
        End-effector positions [m] and velocities [m/s], world frame (cable i: column i).

    Returns
    -------
    dict
        ``tension`` (N,) [N] (>= 0), ``direction`` (3, N): unit vectors from attachment point
        to end-effector, ``force_payload`` (3, N): each cable's force on the payload (world),
        ``stretch`` (N,) [m] (negative when slack), ``taut`` (N,): 1 or 0,
        ``attach_pos`` (3, N).
    """
    attach_pos, attach_vel = attachment_points(x, model)
    tension, dirs, stretch, taut = [], [], [], []
    for i in range(model.n_cables):
        chord = ee_pos[:, i] - attach_pos[:, i]
        length = ca.norm_2(chord)
        u = chord / length
        s = length - model.cable_length[i]
        s_dot = ca.dot(u, ee_vel[:, i] - attach_vel[:, i])
        is_taut = s > 0
        pull = ca.fmax(model.stiffness[i] * s + model.damping[i] * s_dot, 0)
        tension.append(ca.if_else(is_taut, pull, 0))
        dirs.append(u)
        stretch.append(s)
        taut.append(is_taut)
    tension = ca.vertcat(*tension)
    dirs = ca.horzcat(*dirs)
    force = ca.horzcat(*[tension[i] * dirs[:, i] for i in range(model.n_cables)])
    return {
        "tension": tension,
        "direction": dirs,
        "force_payload": force,
        "stretch": ca.vertcat(*stretch),
        "taut": ca.vertcat(*taut),
        "attach_pos": attach_pos,
    }


def payload_rate(x: SX, force_payload: SX, model: PayloadModel, gravity: SX) -> SX:
    """``x_dot`` (13) of the payload under cable forces (3, N) at its attachment points.

    Newton: ``m v_dot = sum F_i - m g e3``; Euler, body frame:
    ``J omega_dot = sum r_i x R^T F_i - omega x J omega``.
    """
    p, v, quat, omega = split_state(x)
    rot = rotation_from_quaternion(quat)
    force = ca.sum2(force_payload)
    torque_body = ca.SX.zeros(3)
    for i in range(model.n_cables):
        torque_body += ca.cross(model.attach[:, i], rot.T @ force_payload[:, i])
    inertia_inv, _ = symmetric_inverse_3x3(model.inertia)
    omega_dot = inertia_inv @ (torque_body - ca.cross(omega, model.inertia @ omega))
    v_dot = force / model.mass - gravity * E3
    return ca.vertcat(v, v_dot, quaternion_rate(quat, omega), omega_dot)


def energy(x: SX, ee_pos: SX, model: PayloadModel, gravity: SX) -> dict[str, SX]:
    """Kinetic, gravitational and cable (spring) energy [J]; the damper stores none."""
    p, v, _, omega = split_state(x)
    attach_pos, _ = attachment_points(x, model)
    spring = 0
    for i in range(model.n_cables):
        s = ca.norm_2(ee_pos[:, i] - attach_pos[:, i]) - model.cable_length[i]
        spring += 0.5 * model.stiffness[i] * ca.fmax(s, 0) ** 2
    return {
        "kinetic": 0.5 * model.mass * ca.dot(v, v) + 0.5 * ca.dot(omega, model.inertia @ omega),
        "potential": model.mass * gravity * p[2],
        "cable": spring,
    }


def bar_pose(x: SX) -> dict[str, SX]:
    """Centre and attitude of a bar whose axis is body x, as a load pose of (6).

    ``alpha`` is the heading of the axis (attachment 1 to 2), ``beta`` its elevation.
    """
    p, _, quat, _ = split_state(x)
    axis = rotation_from_quaternion(quat)[:, 0]
    return {
        "centre": p,
        "alpha": ca.atan2(axis[1], axis[0]),
        "beta": ca.asin(ca.fmin(ca.fmax(axis[2], -1), 1)),
    }


def bar_rest_state(load_pose: SX, model: PayloadModel, gravity: SX) -> SX:
    """The bar at rest at the load pose ``[x, y, z, alpha, beta]``, on vertical cables.

    Lowered by the cables' mean static stretch ``m g / (N k)``: exact for equal stiffness,
    each vertical cable then carrying ``m g / N``.
    """
    alpha, beta = load_pose[3], load_pose[4]
    # body x along (cos b cos a, cos b sin a, sin b): a turn by alpha about z after -beta about y
    q_yaw = ca.vertcat(ca.cos(alpha / 2), 0, 0, ca.sin(alpha / 2))
    w, z = q_yaw[0], q_yaw[3]
    c, s = ca.cos(beta / 2), -ca.sin(beta / 2)
    quat = ca.vertcat(w * c, -z * s, w * s, z * c)  # q_yaw (x) [c, 0, s, 0]
    n = model.n_cables
    stretch = model.mass * gravity / (n * ca.sum1(model.stiffness) / n)
    centre = load_pose[0:3] - stretch * E3
    return ca.vertcat(centre, ca.SX.zeros(3), quat, ca.SX.zeros(3))
