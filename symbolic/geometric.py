"""A baseline from the cable-suspended-payload literature (beyond the paper).

The geometric controller of Lee, Sreenath and Kumar for quadrotors carrying a rigid body
on cables, written for this toolkit's aerial manipulators:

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
2. **Split** into cable forces ``T_i`` by ``load_aware.distribute_wrench``: the minimum-norm
   solution of the grasp matrix (for the bar the moment about its axis cannot be applied;
   the axial force is shared equally, which is the minimum norm for its centred points).
3. **Cable-direction loop** per vehicle, on the sphere (their S^2 controller): with ``q``
   the measured unit vector from the cable's top to its attachment point (down), ``l`` the
   cable's length, ``w = q x q'``, the desired direction ``q_d = -T_i / |T_i|`` with its
   rate and acceleration (``feedforward``), ``w_d = q_d x q_d'``, ``e_q = q_d x q``,
   ``e_w = w + q^2 w_d`` (``q^`` the cross-product matrix), and ``a = a_att + g e3``
   (the attachment point's desired acceleration less gravity's):
   ``u = q q^T (m a + T_i) + m l |w|^2 q + m l q^ (-k_q e_q - k_w e_w - (q . w_d) q_d' -
   q^2 w_d') - m q^2 a``. The first two terms set the tension to ``-q . T_i``, the rest
   the cable's angular acceleration (tested by solving the constrained dynamics).
4. **Attitude loop** on SO(3): the desired attitude ``R_c`` has body z along ``u`` and the
   rest yaw (the backstepping's ZYX reading of a thrust direction); thrust ``u . R e3``;
   torque ``J (-k_R e_R - k_W e_W) + W x J W - J (W^ R^T R_c W_c)`` with
   ``e_W = W - R^T R_c W_c`` and ``W_c`` the desired body rate of the feedforward thrust
   (``feedforward``; its rate, one derivative of the load reference more than it carries,
   is left out), plus the known torques of the arm's weight and the cable's pull about the
   quadrotor's centre (``J`` the aerial manipulator's inertia at the measured joints).

The cable's top. Lee, Sreenath and Kumar attach each cable at its vehicle's centre of
mass, so the cable's top moves with what the thrust moves. Here it hangs from the
end-effector, 0.79 m below and 0.27 m ahead of the rotors (the rest posture): held fixed
in the body frame, every tilt of the quadrotor swings it the other way (the hover went
unstable within 0.5 s, measured), a non-collocated output their design does not cover.
The arm therefore holds the end-effector at a fixed offset from the vehicle in the *world*
frame: the joints track ``arm_inverse_kinematics(R^T r_w)``, ``r_w`` the rest posture's
offset at level attitude (``world_offset``), from the measured attitude and its rate. The
cable's top then moves as the vehicle translates, which is their model with the offset
``r_w`` in the translational kinematics (top = vehicle + ``r_w``); the cable is measured
from the real end-effector.

Simplifications, stated because they cost the baseline accuracy: the desired cable
direction's rates are the feedforward's (the payload feedback's rate would need the
payload's acceleration); ``a_att`` is the attachment point's *desired* acceleration; the
desired body rates' rate is left out; the joint references' acceleration is zero (the
attitude's acceleration is not measured); the vehicle's mass and inertia are known (the
quadrotor's true ones with the nominal arm). Added to the cascade: the integral term
``k_i`` (without it the paper's load-mass step, 0.1 to 0.2 kg against a 0.1 kg model,
leaves a steady error ``g dm / (M k_x)``). There is no obstacle avoidance.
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
from symbolic.rotations import body_rate_matrix, rot_z, rotation_matrix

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


def skew(v: SX) -> SX:
    """The cross-product matrix ``v^`` (``v^ w = v x w``)."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0)
    )


def world_offset(rest: SX, arm: ArmModel) -> SX:
    """The end-effector's offset from the vehicle at the rest posture, level: ``r_w``.

    ``Rz(rest_yaw) ee_body(rest_eta)`` [m], world frame; ``rest`` ``[psi, eta]`` (4,).
    """
    return rot_z(rest[0]) @ arm_mod.ee_position_body(rest[1:4], arm)


def arm_inverse_kinematics(target_body: SX, arm: ArmModel) -> SX:
    """Joint angles that put the end-effector at ``target_body`` (body frame) [rad].

    The arm of ``symbolic/arm.py``: joint 1 turns the plane of links 2 and 3 about body z,
    link 1 hangs along it, so ``eta1`` is the heading of the target's offset from joint 2
    and ``eta2``, ``eta3`` the planar two-link solution, elbow as at the rest posture
    (``eta3 < 0``; link 2 and 3 angles from straight down, positive towards -x).
    """
    length = arm.link_length
    t = target_body - arm.mount + length[0] * E3  # from joint 2
    eta1 = ca.atan2(t[1], t[0])
    reach, down = ca.sqrt(t[0] ** 2 + t[1] ** 2), -t[2]
    cos3 = (reach**2 + down**2 - length[1] ** 2 - length[2] ** 2) / (2 * length[1] * length[2])
    # a target out of reach gets the arm 1 mrad short of straight (or folded): acos' is
    # finite there, so the joints' reference rates stay finite too
    edge = ca.cos(1e-3)
    eta3 = -ca.acos(ca.fmin(ca.fmax(cos3, -edge), edge))
    # w = Ry(eta2) [(0, 0, -l2) + Ry(eta3)(0, 0, -l3)] = (reach, 0, -down) in joint 1's frame
    total = ca.atan2(-reach, down)
    eta2 = total - ca.atan2(length[2] * ca.sin(eta3), length[1] + length[2] * ca.cos(eta3))
    return ca.vertcat(eta1, eta2, eta3)


def feedforward(
    load_ref: SX,
    model: PayloadModel,
    vehicle_mass: SX,
    rest_yaw: SX,
    gravity: SX,
) -> list[dict[str, SX]]:
    """Each vehicle's desired motion from the load reference alone (``load_ref``, 30).

    Per cable: ``force`` (3,) the cable's desired force on the payload (``la.bar_ee_references``),
    ``q``, ``q_dot``, ``q_ddot`` the desired direction (down, ``-T / |T|``) and its first
    two rates, ``length`` (its stretched length), ``a_att`` the attachment point's desired
    acceleration, ``rotation`` the desired attitude of the feedforward thrust (the
    direction loop's ``u`` on the desired motion) and ``omega`` its body rate; exact
    rates along the reference (the payload's pose and five derivatives).
    """
    levels = [load_ref[5 * k : 5 * k + 5] for k in range(la.N_LEVELS)]

    def rate(expr, k):  # d/dt of an expression of the first k levels
        return ca.jtimes(expr, ca.vertcat(*levels[:k]), ca.vertcat(*levels[1 : k + 1]))

    built = la.bar_ee_references(levels[:3], model, gravity)
    accels = la.attachment_accelerations(levels, model)
    reach = la.cable_reach(model, built["forces"])
    out = []
    for i in range(model.n_cables):
        force = built["forces"][:, i]
        q = -force / ca.norm_2(force)
        q_dot = rate(q, 3)
        q_ddot = rate(q_dot, 4)
        length = ca.norm_2(reach[i])
        u = direction_thrust(
            q, q_dot, q, q_dot, q_ddot, force, accels[i], vehicle_mass[i], length,
            SX(0), SX(0), gravity,
        )  # fmt: skip
        _, phi, theta = thrust_and_attitude(u, rest_yaw[i])
        euler = ca.vertcat(phi, theta, rest_yaw[i])
        euler_rate = rate(euler, 5)
        out.append(
            {
                "force": force, "q": q, "q_dot": q_dot, "q_ddot": q_ddot, "length": length,
                "a_att": accels[i], "rotation": rotation_matrix(euler),
                "omega": body_rate_matrix(euler) @ euler_rate,
            }
        )  # fmt: skip
    return out


def direction_thrust(
    q: SX,
    q_dot: SX,
    q_d: SX,
    q_d_dot: SX,
    q_d_ddot: SX,
    force: SX,
    a_att: SX,
    mass: SX,
    length: SX,
    k_q: SX,
    k_w: SX,
    gravity: SX,
) -> SX:
    """The thrust vector of the cable-direction loop on the sphere (module docstring, 3).

    ``q``, ``q_dot``: the measured direction (top to attachment point) and its rate;
    ``q_d`` and its rates the desired one; ``force`` the desired cable force on the payload;
    ``a_att`` the attachment point's desired acceleration; ``mass`` the vehicle's, with its
    arm; ``length`` the cable's; ``k_q`` [1/s^2], ``k_w`` [1/s] the loop's gains.
    """
    w = ca.cross(q, q_dot)
    w_d = ca.cross(q_d, q_d_dot)
    w_d_dot = ca.cross(q_d, q_d_ddot)
    qh = skew(q)
    e_q = ca.cross(q_d, q)
    e_w = w + qh @ (qh @ w_d)
    a = a_att + gravity * E3
    parallel = q * ca.dot(q, mass * a + force) + mass * length * ca.sumsqr(w) * q
    angular = -k_q * e_q - k_w * e_w - ca.dot(q, w_d) * q_d_dot - qh @ (qh @ w_d_dot)
    return parallel + mass * length * (qh @ angular) - mass * (qh @ (qh @ a))


def agent_controller(q: SX, *args, **kwargs) -> dict[str, SX]:
    """``_agent_controller`` on a measurement ``q`` that may be any expression (noise added).

    Built on a fresh symbol, whose derivatives CasADi can take, then substituted.
    """
    qs = SX.sym("q_measured", 9)
    out = _agent_controller(qs, *args, **kwargs)
    keys = list(out)
    values = ca.substitute([out[k] for k in keys], [qs], [q])
    return dict(zip(keys, values, strict=True))


def _agent_controller(
    q: SX,
    q_dot: SX,
    xc: SX,
    attach: SX,
    attach_velocity: SX,
    force: SX,
    desired: dict[str, SX],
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

    ``q``, ``q_dot``: the measured coordinates; ``attach``, ``attach_velocity`` (3,): its
    cable's attachment point on the payload, measured; ``force`` (3,) the desired force of
    this cable on the payload (``cable_forces``); ``desired``: this vehicle's
    ``feedforward``; ``rest`` ``[psi, eta]`` (4,) the rest posture; ``arm_gains``
    ``(Lambda, K_D, Gamma (4,))`` of the arm loop; ``xc`` the controller state of the
    paper's layout: its first three entries integrate ``integral_rate`` (the payload
    position error), the arm estimates move, the rest stays. Returns the signals under the
    paper controller's names where they mean the same.
    """
    euler, eta = q[3:6], q[6:9]
    mass = uav_mass + ca.sum1(arm.link_mass)
    length, qm, qm_dot = _measured_cable(q, q_dot, attach, attach_velocity, arm)
    q_d = -force / ca.norm_2(force)
    wq, zq = gains.cable_omega, gains.cable_damping
    u = direction_thrust(
        qm, qm_dot, q_d, desired["q_dot"], desired["q_ddot"], force, desired["a_att"], mass,
        length, wq**2, 2 * zq * wq, gravity,
    )  # fmt: skip
    rot = rotation_matrix(euler)
    thrust = ca.dot(u, rot @ E3)
    _, phi_d, theta_d = thrust_and_attitude(u, rest[0])
    att_d = ca.vertcat(phi_d, theta_d, rest[0])
    rot_d = rotation_matrix(att_d)
    torque = _attitude_torque(
        euler, eta, q_dot, rot, rot_d, desired, force, uav_mass, uav_inertia, arm, gains, gravity
    )
    # the arm holds the end-effector at r_w from the vehicle in the world frame, from the
    # measured attitude and its rate
    r_w = world_offset(rest, arm)
    eta_d, eta_d_dot = _holding_joints(euler, q_dot, r_w, arm)
    lam, k_d, gamma = arm_gains
    up_body = rot.T @ E3
    arm_out = armc.arm_control(
        eta, q_dot[6:9], eta_d, eta_d_dot, SX.zeros(3), xc[24:28], arm, gravity, up_body,
        lam, k_d, gamma,
    )  # fmt: skip
    # the reactions of the motors of joints 1 and 2 on the vehicle, cancelled
    # (symbolic/controller.py: Extensions): the vehicle's attitude loop and the arm's
    # loop then act on their own bodies
    tau_arm = arm_out["tau"]
    torque = torque + ca.vertcat(
        -ca.sin(eta[0]) * tau_arm[1], ca.cos(eta[0]) * tau_arm[1], tau_arm[0]
    )
    # the vehicle position that puts the cable along q_d (recorded as its reference)
    q_cd = ca.vertcat(attach - length * q_d - r_w, rest[0], eta_d)
    xc_dot = ca.vertcat(integral_rate, SX.zeros(21), arm_out["a_hat_dot"])
    return {
        "thrust": thrust,
        "torque": torque,
        "joint_torque": arm_out["tau"],
        "xc_dot": xc_dot,
        "u": u,
        "q_cd": q_cd,
        "att_d": att_d,
        "cable_direction_error": ca.cross(q_d, qm),
        "s": arm_out["s"],
        "a_hat": xc[24:28],
    }


def _measured_cable(q: SX, q_dot: SX, attach: SX, attach_velocity: SX, arm: ArmModel):
    """The cable measured from the real end-effector: its length, unit direction and rate."""
    top = am.ee_position(q, arm)
    top_velocity = ca.jtimes(top, q, q_dot)
    chord = attach - top
    length = ca.norm_2(chord)
    qm = chord / length
    qm_dot = (
        attach_velocity - top_velocity - qm * ca.dot(qm, attach_velocity - top_velocity)
    ) / length
    return length, qm, qm_dot


def _attitude_torque(
    euler, eta, q_dot, rot, rot_d, desired, force, uav_mass, uav_inertia, arm, gains, gravity
) -> SX:
    """The body torque of the attitude loop (4), before the joint motors' reactions."""
    omega = body_rate_matrix(euler) @ q_dot[3:6]
    inertia, _ = am.body_inertia_and_bias(eta, SX.zeros(9), uav_mass, uav_inertia, arm)
    j = inertia[3:6, 3:6]
    wa, za = gains.attitude_omega, gains.attitude_damping
    e_r = attitude_error(rot, rot_d)
    omega_c = rot.T @ (desired["rotation"] @ desired["omega"])  # the desired body rate, here
    e_w = omega - omega_c
    # what the arm's weight and the cable's pull apply about the quadrotor's centre besides
    # the motors of joints 1 and 2, whose reactions are cancelled below: link 1's weight,
    # and at joint 2 the weight of links 2 and 3 and the pull (their moments about joint 2
    # are the motors'; about joint 1's vertical axis the weights have none at hover)
    g_b = -gravity * (rot.T @ E3)
    coms = arm_mod.link_com_positions(eta, arm)
    joint_2 = arm_mod.joint_positions(eta, arm)[1]
    carried = (arm.link_mass[1] + arm.link_mass[2]) * g_b + rot.T @ (-force)
    known = ca.cross(coms[0], arm.link_mass[0] * g_b) + ca.cross(joint_2, carried)
    return (
        j @ (-(wa**2) * e_r - 2 * za * wa * e_w)
        + ca.cross(omega, j @ omega)
        - j @ ca.cross(omega, omega_c)
        - known
    )


def _holding_joints(euler: SX, q_dot: SX, r_w: SX, arm: ArmModel) -> tuple[SX, SX]:
    """The joints holding the end-effector at ``r_w`` (world) from the vehicle, and their rate.

    The rate through the measured attitude's.
    """
    es = SX.sym("euler_ik", 3)  # differentiated on a symbol, then substituted
    eta_ik = arm_inverse_kinematics(rotation_matrix(es).T @ r_w, arm)
    eta_ik_dot = ca.jtimes(eta_ik, es, q_dot[3:6])
    eta_d, eta_d_dot = (ca.substitute(e, es, euler) for e in (eta_ik, eta_ik_dot))
    return eta_d, eta_d_dot
