"""A baseline from the cable-suspended-payload literature (beyond the paper).

The geometric cascade of Lee and Sreenath for quadrotors carrying a rigid body on cables,
written for this toolkit's aerial manipulators with their arms held at the rest posture:

1. **Payload wrench** (PID on the measured payload pose, with the desired motion's
   feedforward): ``F = m (a_d + g e3) - M (k_x e_x + k_v e_v + k_i int e_x)`` and, in the
   body frame, ``M_b = J' (-k_R e_R - k_W e_W) + w x J w - J (w x R^T w_d - R^T w_d')``
   with ``e_R = vee(R_d^T R - R^T R_d) / 2``, ``e_W = w - R^T w_d``; gains from natural
   frequencies and damping ratios (``k_x = w_x^2``, ``k_v = 2 z w_x``, the attitude's
   likewise). ``M`` and ``J'`` are the masses the corrections move: vertically the
   payload's and the vehicles' (on taut cables they move as one chain: the vehicles'
   thrust holds their own weight and the payload's *desired* acceleration only, so a
   force error accelerates them too), horizontally the payload's alone (it swings
   under the vehicles first); ``J'`` adds each vehicle as a point mass at its attachment
   point through that point's vertical motion (``m c c^T``, ``c = r x e3``). Scaled by
   the payload's 0.1 kg alone, the vertical loop of the 2.5 kg chain ran at 0.2 rad/s
   and the paper's load-mass step sank the payload 7 m; scaled by 2.5 kg on every axis,
   the horizontal loop asked the payload for 5 rad/s and the hover went unstable within
   3 s on the swinging plant (both measured).
2. **Split** into cable forces ``T_i`` by ``load_aware.distribute_wrench`` (the
   pseudo-inverse: minimum norm; for the bar the moment about its axis is dropped).
3. **Cable-direction loop** per vehicle: with ``n`` the measured unit vector from the
   attachment point to the vehicle's cable point (below) and ``l`` their distance, the
   cable point of a vehicle of mass ``m`` obeys ``m x_ee'' = u - m g e3 - t n``; with
   ``x_ee = x_att + l n`` the thrust vector
   ``u = m (g e3 + a_att) + n n^T T_i - m l |n'|^2 n + m l (I - n n^T) n''_c`` makes the
   tension ``t = n^T T_i`` and ``(I - n n^T) n'' = (I - n n^T) n''_c``, with
   ``n''_c = -k_q (n - n_d) - k_w n'`` towards ``n_d = T_i / |T_i|``.
4. **Attitude loop** on SO(3): the desired attitude has body z along ``u`` and the rest
   yaw; thrust ``u . R e3``; body torque ``J (-k_R e_R - k_W W) + W x J W`` plus the
   known torques of the arm's weight and the desired cable pull about the quadrotor's
   centre (``J`` the locked aerial manipulator's inertia at the measured joints).

The cable point. Lee and Sreenath attach each cable at its vehicle's centre; here it
hangs from the end-effector, 0.79 m below and 0.27 m ahead of the rotors (the rest
posture). Measured from the real end-effector, every tilt of the quadrotor swings the
cable's top the wrong way and feeds straight back into the thrust direction: the hover
went unstable within 0.5 s (measured). Measured from where the end-effector would be
with the quadrotor level, the tilt that accelerates the vehicle pushes the real cable the
other way (by 0.79 m per radian against the cable's 0.5 m): the payload lagged 31 cm over
the paper's first 2 m leg without feedback (measured). ``cable_point`` therefore places
it where the end-effector is at the attitude of the *feedforward* thrust, a function of
the desired motion only: statically right, and no fast feedback (the same leg: 5 cm).
The remaining non-collocation limits the cable loop to about 2 rad/s (at 4 rad/s the
paper run's load error grew to 1.5 m RMS, measured), below the 4.4 rad/s of the swing,
and the payload's horizontal loop to 0.5 rad/s (at 0.7 rad/s: 0.9 m RMS).

Simplifications of this baseline, stated because they cost it accuracy: the desired cable
direction's rates and the desired body rates are taken as zero (the inner loops are made
faster instead); ``a_att`` is the attachment point's *desired* acceleration; the
end-effector's offset from the quadrotor's centre is ignored in the translational loop
(the thrust accelerates the vehicle as if the cable were attached at its centre); the
vehicle's mass and inertia are known (the quadrotor's true ones with the nominal arm).
Added to the cascade: the integral term ``k_i`` (without it the paper's load-mass step,
0.1 to 0.2 kg against a 0.1 kg model, leaves a steady error ``g dm / (M k_x)``).
The arms are held at the rest posture by the paper's Slotine-Li arm loop. There is no
obstacle avoidance: the baseline flies the payload's path regardless.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import arm as arm_mod
from symbolic import arm_control as armc
from symbolic import load_aware as la
from symbolic.arm import ArmModel
from symbolic.backstepping import thrust_and_attitude
from symbolic.payload import PayloadModel
from symbolic.rotations import body_rate_matrix, rotation_matrix

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class GeometricGains:
    """Gains of the cascade's loops.

    Natural frequencies [rad/s], damping ratios [-], and the payload position loop's
    integral gain [1/s^3].
    """

    payload_omega: SX
    payload_vertical_omega: SX
    payload_damping: SX
    payload_integral: SX
    payload_attitude_omega: SX
    cable_omega: SX
    cable_damping: SX
    attitude_omega: SX
    attitude_damping: SX


@dataclass(frozen=True)
class PayloadMeasurement:
    """The payload as the baseline measures it: centre, velocity, rotation, world rate."""

    position: SX
    velocity: SX
    rotation: SX
    omega: SX


def vee(m: SX) -> SX:
    """The vector of a skew-symmetric matrix."""
    return ca.vertcat(m[2, 1], m[0, 2], m[1, 0])


def attitude_error(rot: SX, rot_d: SX) -> SX:
    """``e_R = vee(R_d^T R - R^T R_d) / 2`` (body frame)."""
    return 0.5 * vee(rot_d.T @ rot - rot.T @ rot_d)


def cable_forces(
    measured: PayloadMeasurement,
    load_ref: SX,
    model: PayloadModel,
    gains: GeometricGains,
    gravity: SX,
    integral: SX,
    vehicle_mass: SX,
) -> dict[str, SX]:
    """Desired cable forces on the payload and its attachment points' desired accelerations.

    Both (3, N); the forces from the payload PD wrench (module docstring, 1-2).
    ``load_ref`` holds at least the pose and three derivatives (5 entries each);
    ``integral`` (3,) the time integral of the payload's position error [m s];
    ``vehicle_mass`` (N,) each vehicle's mass: the feedback gains are per unit of the mass
    the corrections move, the payload's and the vehicles' (module docstring).
    """
    pose, rate, accel = load_ref[0:5], load_ref[5:10], load_ref[10:15]
    rot_d = la.bar_rotation(pose[3], pose[4])
    omega_d, omega_d_dot = la.bar_angular_motion(pose[3:5], rate[3:5], accel[3:5])
    # horizontal and vertical loops: the payload swings under the vehicles horizontally,
    # while vertically it moves with them on the stiff cables (faster)
    w = ca.vertcat(gains.payload_omega, gains.payload_omega, gains.payload_vertical_omega)
    z = gains.payload_damping
    e_x, e_v = measured.position - pose[0:3], measured.velocity - rate[0:3]
    # masses the corrections move: the payload's horizontally, with the vehicles' vertically
    moved = ca.vertcat(model.mass, model.mass, model.mass + ca.sum1(vehicle_mass))
    feedback = w**2 * e_x + 2 * z * w * e_v + gains.payload_integral * w**3 * integral
    force = model.mass * (accel[0:3] + gravity * E3) - moved * feedback
    rot, j = measured.rotation, model.inertia
    # turning the payload moves the vehicles with the attachment points' vertical motion:
    # a point mass m at r adds m c c^T, c = r x e3 (body frame: R^T c)
    j_moved = j
    for i in range(model.n_cables):
        c = rot.T @ ca.cross(rot @ model.attach[:, i], E3)
        j_moved = j_moved + vehicle_mass[i] * (c @ c.T)
    w_b = rot.T @ measured.omega
    wd_b = rot.T @ omega_d
    w_r, z = gains.payload_attitude_omega, gains.payload_damping
    e_r, e_w = attitude_error(rot, rot_d), w_b - wd_b
    moment_b = (
        j_moved @ (-(w_r**2) * e_r - 2 * z * w_r * e_w)
        + ca.cross(w_b, j @ w_b)
        - j @ (ca.cross(w_b, wd_b) - rot.T @ omega_d_dot)
    )
    forces = la.distribute_wrench(force, rot @ moment_b, rot @ model.attach)
    levels = ca.vertcat(pose, rate, accel)
    rates = ca.vertcat(rate, accel, load_ref[15:20])
    attach_accel = []
    for i in range(model.n_cables):
        p_att = pose[0:3] + rot_d @ model.attach[:, i]
        v_att = ca.jtimes(p_att, levels, rates)
        attach_accel.append(ca.jtimes(v_att, levels, rates))
    return {"forces": forces, "attach_accel": ca.horzcat(*attach_accel), "position_error": e_x}


def cable_point(
    uav_position: SX,
    uav_velocity: SX,
    load_ref: SX,
    feedforward_force: SX,
    attach_accel: SX,
    vehicle_mass: SX,
    rest: SX,
    arm: ArmModel,
    gravity: SX,
) -> tuple[SX, SX, SX]:
    """The vehicle's cable point, its velocity and its offset from the quadrotor's centre.

    The end-effector at the rest posture with the quadrotor at the attitude of the
    feedforward thrust ``m (g e3 + a_att) + T_ff`` (module docstring); ``feedforward_force``
    the cable's desired force from the desired motion alone, ``attach_accel`` the
    attachment point's desired acceleration, both functions of ``load_ref`` only (pose and
    three derivatives, 20 entries), whose rate gives the offset's.
    """
    thrust_ff = vehicle_mass * (gravity * E3 + attach_accel) + feedforward_force
    _, phi_ff, theta_ff = thrust_and_attitude(thrust_ff, rest[0])
    rot_ff = rotation_matrix(ca.vertcat(phi_ff, theta_ff, rest[0]))
    offset = rot_ff @ arm_mod.ee_position_body(rest[1:4], arm)
    ref = SX.sym("load_ref", load_ref.shape[0])
    rate = ca.jtimes(ca.substitute(offset, load_ref, ref), ref, ca.vertcat(ref[5:], SX.zeros(5)))
    rate = ca.substitute(rate, ref, load_ref)
    return uav_position + offset, uav_velocity + rate, offset


def agent_controller(
    q: SX,
    q_dot: SX,
    xc: SX,
    cable: SX,
    cable_rate: SX,
    offset: SX,
    force: SX,
    attach_accel: SX,
    uav_mass: SX,
    uav_inertia: SX,
    arm: ArmModel,
    rest: SX,
    arm_gains: tuple[SX, SX, SX],
    gains: GeometricGains,
    gravity: SX,
    integral_rate: SX,
) -> dict[str, SX]:
    """Thrust, body torque and joint torques of one vehicle (module docstring, 3-4).

    ``cable`` (3,): from the attachment point to the vehicle's cable point (``cable_point``)
    and ``cable_rate`` its rate, measured; ``offset`` (3,) the cable point from the
    quadrotor's centre (world); ``force`` (3,) the desired force of this cable on the payload;
    ``attach_accel`` the attachment point's desired acceleration; ``rest`` ``[psi, eta]``
    (4,) the rest posture; ``arm_gains`` ``(Lambda, K_D, Gamma (4,))`` of the arm loop;
    ``xc`` the controller state of the paper's layout: its first three entries integrate
    ``integral_rate`` (the payload position error), the arm estimates move, the rest stays.
    Returns the signals under the paper controller's names where they mean the same.
    """
    euler, eta = q[3:6], q[6:9]
    mass = uav_mass + ca.sum1(arm.link_mass)
    length = ca.norm_2(cable)
    n = cable / length
    n_dot = (cable_rate - n * ca.dot(n, cable_rate)) / length
    n_d = force / ca.norm_2(force)
    wq, zq = gains.cable_omega, gains.cable_damping
    n_ddot_c = -(wq**2) * (n - n_d) - 2 * zq * wq * n_dot
    tangent = SX.eye(3) - n @ n.T
    u = (
        mass * (gravity * E3 + attach_accel)
        + n * ca.dot(n, force)
        - mass * length * ca.sumsqr(n_dot) * n
        + mass * length * (tangent @ n_ddot_c)
    )
    rot = rotation_matrix(euler)
    thrust = ca.dot(u, rot @ E3)
    _, phi_d, theta_d = thrust_and_attitude(u, rest[0])
    att_d = ca.vertcat(phi_d, theta_d, rest[0])
    rot_d = rotation_matrix(att_d)
    omega = body_rate_matrix(euler) @ q_dot[3:6]
    inertia, _ = am.body_inertia_and_bias(eta, SX.zeros(9), uav_mass, uav_inertia, arm)
    j = inertia[3:6, 3:6]
    wa, za = gains.attitude_omega, gains.attitude_damping
    e_r = attitude_error(rot, rot_d)
    # the arm's weight and the desired cable pull act about the quadrotor's centre
    g_b = -gravity * (rot.T @ E3)
    coms = arm_mod.link_com_positions(eta, arm)
    known = sum(ca.cross(coms[k], arm.link_mass[k] * g_b) for k in range(3))
    known += ca.cross(arm_mod.ee_position_body(eta, arm), rot.T @ (-force))
    torque = j @ (-(wa**2) * e_r - 2 * za * wa * omega) + ca.cross(omega, j @ omega) - known

    lam, k_d, gamma = arm_gains
    up_body = rot.T @ E3
    zero = SX.zeros(3)
    arm_out = armc.arm_control(
        eta, q_dot[6:9], rest[1:4], zero, zero, xc[24:28], arm, gravity, up_body, lam, k_d, gamma
    )
    # the quadrotor position that would put the cable along n_d (recorded as its reference)
    q_cd = ca.vertcat(q[0:3] - cable + length * n_d, rest)
    xc_dot = ca.vertcat(integral_rate, SX.zeros(21), arm_out["a_hat_dot"])
    return {
        "thrust": thrust,
        "torque": torque,
        "joint_torque": arm_out["tau"],
        "xc_dot": xc_dot,
        "u": u,
        "q_cd": q_cd,
        "att_d": att_d,
        "cable_direction_error": n - n_d,
        "s": arm_out["s"],
        "a_hat": xc[24:28],
    }
