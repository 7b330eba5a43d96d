"""Load-aware end-effector references (beyond the paper): cables along the force they must pull.

The paper's (6) places each end-effector straight above its attachment point, as if the
payload hung still. Here the references come from the payload's desired motion through the
differential flatness of cable-suspended loads: the payload's desired pose and its
derivatives fix the wrench the cables must apply,

    F = m (a + g e3),    M = R (J omega_dot_b + omega_b x J omega_b)        (world frame),

which is split into one force ``T_i`` per cable with ``sum T_i = F`` and
``sum r_i x T_i = M`` (``r_i = R a_i``, the attachment points from the centre of mass).
Cable i must then point along ``T_i``, so its end-effector is at

    e_i = p + r_i + (L_i + |T_i| / k_i) T_i / |T_i|

(the cable's length plus its stretch under ``T_i``, stiffness ``k_i``). At rest
``T_i = m g e3 / 2`` and ``e_i`` is (6) lifted by the static stretch. When the payload
accelerates, the end-effectors lead it instead of hanging above it.

The split is the only part that depends on the number of cables (``distribute_wrench``):
for two attachment points on one line (the bar) the moment about that line cannot be
applied and the axial force is shared by the lever rule; for N > 2 it is the minimum-norm
solution.

The reference's velocity needs the payload's jerk, its acceleration the snap and its jerk
the crackle: ``feedforward_trajectory`` differentiates exactly along ``load_ref`` with six
levels ``[pose, rate, acceleration, jerk, snap, crackle]`` (30 entries).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic.backstepping import thrust_and_attitude
from symbolic.linalg import symmetric_inverse_3x3
from symbolic.payload import PayloadModel
from symbolic.rotations import rot_z, rotation_matrix

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])
#: Levels of ``load_ref`` the load-aware references read: pose and five derivatives.
N_LEVELS = 6
N_REF = 5 * N_LEVELS


def bar_model(mass: SX, length: SX, cable_length: SX, stiffness: SX, radius: SX) -> PayloadModel:
    """The references' model of a bar: ``mass``, ``length``, two cables at its ends.

    A ``payload.PayloadModel`` of a solid cylinder of ``radius``, body x along its axis
    (attachment 1 to 2). The references use the cables' stiffness (their stretch), not
    their damping (zero here).
    """
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12
    inertia = ca.diag(ca.vertcat(axial, transverse, transverse))
    half = 0.5 * length
    attach = ca.horzcat(ca.vertcat(-half, 0, 0), ca.vertcat(half, 0, 0))
    return PayloadModel(mass, inertia, attach, cable_length, stiffness, ca.SX.zeros(2))


def bar_rotation(alpha: SX, beta: SX) -> SX:
    """World-from-body rotation of a bar at heading ``alpha``, elevation ``beta``.

    ``Rz(alpha) Ry(-beta)``: body x is ``bar_direction(alpha, beta)``, body y horizontal.
    """
    ca_, sa, cb, sb = ca.cos(alpha), ca.sin(alpha), ca.cos(beta), ca.sin(beta)
    return ca.vertcat(
        ca.horzcat(ca_ * cb, -sa, -ca_ * sb),
        ca.horzcat(sa * cb, ca_, -sa * sb),
        ca.horzcat(sb, 0, cb),
    )


def bar_angular_velocity(attitude: SX, rate: SX) -> SX:
    """World angular velocity of ``bar_rotation``: ``alpha_dot e3 - beta_dot Rz(alpha) e2``."""
    alpha = attitude[0]
    axis_y = ca.vertcat(-ca.sin(alpha), ca.cos(alpha), 0)  # Rz(alpha) e2
    return rate[0] * E3 - rate[1] * axis_y


def bar_angular_motion(attitude: SX, rate: SX, accel: SX) -> tuple[SX, SX]:
    """World angular velocity and acceleration of ``bar_rotation`` along ``(alpha, beta)``.

    ``bar_angular_velocity`` and its derivative, exactly (the arguments must be symbols).
    """
    omega = bar_angular_velocity(attitude, rate)
    omega_dot = ca.jtimes(omega, ca.vertcat(attitude, rate), ca.vertcat(rate, accel))
    return omega, omega_dot


def payload_wrench(
    model: PayloadModel, rot: SX, omega: SX, omega_dot: SX, accel: SX, gravity: SX
) -> tuple[SX, SX]:
    """Force and moment about the centre of mass (world) the cables must apply.

    Newton ``F = m (a + g e3)``; Euler in the body frame,
    ``M_b = J omega_dot_b + omega_b x J omega_b``, returned in the world frame.
    """
    force = model.mass * (accel + gravity * E3)
    w_b, wd_b = rot.T @ omega, rot.T @ omega_dot
    moment = rot @ (model.inertia @ wd_b + ca.cross(w_b, model.inertia @ w_b))
    return force, moment


def distribute_wrench(force: SX, moment: SX, arms: SX) -> SX:
    """Cable forces (3, N) with ``sum T_i = force`` and ``sum arms_i x T_i = moment``.

    ``arms`` (3, N): attachment points from the centre of mass, world frame. For N = 2
    the points lie on one line of direction ``d``: the moment about ``d`` cannot be applied
    and is dropped; with ``r_i = s_i d``,
    ``T_1 = (s_2 F + d x M) / (s_2 - s_1)`` and ``T_2 = F - T_1`` (the axial force shared
    by the lever rule, the transverse moment exactly). For N > 2 (points not on one line)
    the minimum-norm solution ``G^T (G G^T)^-1 [F; M]`` of the 6 x 3N grasp matrix, in
    closed form: with ``c`` the points' centroid and ``p_i = r_i - c``, the multipliers of
    the two constraints give ``T_i = F / N + mu x p_i``, where ``K mu = M - c x F`` and
    ``K = sum_i (|p_i|^2 I - p_i p_i^T)`` (symmetric, positive definite unless the points
    are on one line): one 3 x 3 symmetric inverse instead of a 6 x 6 solve.
    """
    n = arms.shape[1]
    if n == 2:
        gap = arms[:, 1] - arms[:, 0]
        d = gap / ca.norm_2(gap)
        s1, s2 = ca.dot(d, arms[:, 0]), ca.dot(d, arms[:, 1])
        t1 = (s2 * force + ca.cross(d, moment)) / (s2 - s1)
        return ca.horzcat(t1, force - t1)
    centroid = ca.sum2(arms) / n
    spread = [arms[:, i] - centroid for i in range(n)]
    k = SX.zeros(3, 3)
    for p in spread:
        k += ca.dot(p, p) * SX.eye(3) - p @ p.T
    k_inv, _ = symmetric_inverse_3x3(k)
    mu = k_inv @ (moment - ca.cross(centroid, force))
    return ca.horzcat(*[force / n + ca.cross(mu, p) for p in spread])


def cable_reach(model: PayloadModel, cable_forces: SX) -> list[SX]:
    """Each cable's stretched length times its unit direction, ``(L_i + |T_i| / k_i) T_i / |T_i|``.

    From its attachment point to its end-effector, for the cable forces ``T_i`` (3, N).
    """
    out = []
    for i in range(model.attach.shape[1]):
        t = cable_forces[:, i]
        pull = ca.norm_2(t)
        reach = model.cable_length[i] + pull / model.stiffness[i]
        out.append(reach * t / pull)
    return out


def ee_targets(model: PayloadModel, centre: SX, rot: SX, cable_forces: SX) -> list[SX]:
    """End-effector positions that point each cable along its force: ``e_i`` (module doc)."""
    reach = cable_reach(model, cable_forces)
    return [centre + rot @ model.attach[:, i] + r for i, r in enumerate(reach)]


def bar_ee_references(
    levels: list[SX], model: PayloadModel, gravity: SX, lead: SX | None = None
) -> dict[str, SX]:
    """End-effector positions for a bar's desired ``[pose, rate, acceleration]``.

    ``levels`` holds at least the first three levels of ``load_ref`` (5 entries each).
    Returns ``targets`` (a list, one (3,) per cable) and what they are built from:
    ``forces`` (3, N), ``rotation``, ``omega``, ``omega_dot`` (world). ``lead`` [-]
    (beyond the paper; None: 1) blends the cable forces between the ones that move the
    payload along its path (1) and the ones that hold it still at its pose (0: every cable
    vertical, the targets those of (6) lifted by the static stretch).
    """
    pose, rate, accel = levels[0], levels[1], levels[2]
    rot = bar_rotation(pose[3], pose[4])
    omega, omega_dot = bar_angular_motion(pose[3:5], rate[3:5], accel[3:5])
    force, moment = payload_wrench(model, rot, omega, omega_dot, accel[0:3], gravity)
    forces = distribute_wrench(force, moment, rot @ model.attach)
    if lead is not None:
        still = distribute_wrench(model.mass * gravity * E3, SX.zeros(3), rot @ model.attach)
        forces = lead * forces + (1 - lead) * still
    return {
        "targets": ee_targets(model, pose[0:3], rot, forces),
        "forces": forces,
        "rotation": rot,
        "omega": omega,
        "omega_dot": omega_dot,
    }


@dataclass(frozen=True)
class TiltModel:
    """What the tilt-aware references need to know of each vehicle (beyond the paper).

    ``weight`` [-]: 1 tilt-aware, 0 the level vehicle of (16) (then ``tilt_offsets`` is
    zero); ``ee_body`` (3, N): each nominal end-effector in its vehicle's body frame at
    the rest posture [m]; ``rest_yaw`` (N,): each vehicle's rest yaw [rad].
    """

    weight: SX
    ee_body: SX
    rest_yaw: SX


def attachment_accelerations(levels: list[SX], model: PayloadModel) -> list[SX]:
    """Desired acceleration of each attachment point, ``d^2/dt^2 (p + R_d a_i)`` (exact).

    ``levels`` holds at least the pose, its rate and acceleration (5 entries each).
    """
    pose = levels[0]
    rot = bar_rotation(pose[3], pose[4])
    state, rate = ca.vertcat(*levels[:2]), ca.vertcat(*levels[1:3])
    out = []
    for i in range(model.attach.shape[1]):
        point = pose[0:3] + rot @ model.attach[:, i]
        velocity = ca.jtimes(point, levels[0], levels[1])
        out.append(ca.jtimes(velocity, state, rate))
    return out


def tilt_offsets(levels: list[SX], model: PayloadModel, tilt: TiltModel, gravity: SX) -> list[SX]:
    """How far each end-effector moves when its vehicle takes the feedforward tilt [m].

    The vehicle's thrust must point along ``a_i + g e3``, with ``a_i`` its attachment
    point's desired acceleration (``attachment_accelerations``: in steady motion the
    vehicle, its cable and the attachment point accelerate together; the references' lead
    and the tilt's own offset change the vehicle's acceleration by terms of the payload's
    snap, left out). Its roll and pitch at the rest yaw ``psi_r`` follow from that direction
    as the backstepping's (``backstepping.thrust_and_attitude``), and the end-effector at
    the rest posture moves by ``(R(phi_ff, theta_ff, psi_r) - Rz(psi_r)) r_b`` from where
    (16) places it with the vehicle level. A function of the load reference alone, so no
    loop closes through the fast attitude dynamics; its rates come from the reference's
    derivatives. Times ``tilt.weight``.
    """
    out = []
    for i, accel in enumerate(attachment_accelerations(levels, model)):
        yaw = tilt.rest_yaw[i]
        _, phi, theta = thrust_and_attitude(accel + gravity * E3, yaw)
        tilted = rotation_matrix(ca.vertcat(phi, theta, yaw)) - rot_z(yaw)
        out.append(tilt.weight * (tilted @ tilt.ee_body[:, i]))
    return out


def feedforward_trajectory(
    load_ref: SX,
    model: PayloadModel,
    gravity: SX,
    tilt: TiltModel | None = None,
    lead: SX | None = None,
) -> list[dict[str, SX]]:
    """Desired end-effector position and its first three derivatives, per agent.

    ``load_ref`` (30,) stacks the payload pose ``[x, y, z, alpha, beta]`` and its first
    five derivatives. Differentiation is exact (chain rule along ``load_ref``). With
    ``tilt``, each target less its ``tilt_offsets`` (the vehicle's position that puts the
    tilted vehicle's end-effector on the target, as the NSB (16) computes it level).
    ``lead``: the cables' lead (``bar_ee_references``; 0: the paper's vertical cables, so
    that ``lead = 0`` with ``tilt`` is the paper's references made tilt-aware).
    Returns one dict per cable with ``p``, ``v``, ``a``, ``j`` (3,).
    """
    levels = [load_ref[5 * k : 5 * k + 5] for k in range(N_LEVELS)]
    targets = bar_ee_references(levels, model, gravity, lead)["targets"]
    offsets = [None] * len(targets)
    if tilt is not None:
        offsets = tilt_offsets(levels, model, tilt, gravity)
    out = []
    for target, offset in zip(targets, offsets, strict=True):
        p = target if offset is None else target - offset
        v = ca.jtimes(p, ca.vertcat(*levels[:3]), ca.vertcat(*levels[1:4]))
        a = ca.jtimes(v, ca.vertcat(*levels[:4]), ca.vertcat(*levels[1:5]))
        j = ca.jtimes(a, ca.vertcat(*levels[:5]), ca.vertcat(*levels[1:6]))
        ref = {"p": p, "v": v, "a": a, "j": j}
        if offset is not None:  # the end-effector's own target (records, swing rate)
            ref["ee_p"] = target
            ref["ee_v"] = ca.jtimes(target, ca.vertcat(*levels[:3]), ca.vertcat(*levels[1:4]))
        out.append(ref)
    return out


def intended_attachments(
    load_ref: SX, model: PayloadModel, gravity: SX, ee_pos: SX, lead: SX | None = None
) -> SX:
    """Where the references mean each attachment point to hang from the end-effectors (3, N).

    ``e_i - (L_i + |T_i| / k_i) T_i / |T_i|`` for the actual end-effector ``e_i`` and the
    feedforward cable force ``T_i`` (``bar_ee_references``, with the references' ``lead``):
    the cable along the force the references planned. The residual swing is the
    attachment points' mean offset from these (the planned lead of the cables is not swing).
    """
    levels = [load_ref[5 * k : 5 * k + 5] for k in range(3)]
    forces = bar_ee_references(levels, model, gravity, lead)["forces"]
    reach = cable_reach(model, forces)
    return ca.horzcat(*[ee_pos[:, i] - r for i, r in enumerate(reach)])


#: States of the correction per cable: the filtered correction ``c`` and its rate, the
#: swing-damping correction ``d`` and its rate (3 each).
FILTER_STATES_PER_CABLE = 12


@dataclass(frozen=True)
class FeedbackGains:
    """Gains of the swing feedback (``feedback_references``).

    ``position`` [1/s^2], ``velocity`` [1/s]: the payload's commanded acceleration
    ``a_d + position (p_d - p) + velocity (v_d - v)`` from its measured position and
    velocity; ``swing_rate`` [1/s]: each end-effector accelerated by ``swing_rate`` times
    its cable's measured horizontal swing rate (the attachment point's velocity relative
    to the end-effector), washed out at ``swing_washout`` [rad/s] (critically damped) so
    that the end-effector returns to its path; ``filter_omega`` [rad/s],
    ``filter_damping`` [-]: the second-order filter of the correction, whose states give
    its first two derivatives exactly; ``swing_arm_share``, ``correction_arm_share`` [-]
    (beyond the NSB's minimum-norm split; None or 0: the split): the fractions of the
    swing-damping and the position/velocity corrections that the arm joints realise alone
    (``nsb.nsb_velocity``'s ``v_arm``), where moving the vehicle would first swing its
    end-effector the other way; ``measured_top`` [-] (None or 0: the reference's): 1 takes
    each cable's swing rate against its end-effector's measured velocity
    (``feedback_references``' ``top_velocity``) instead of its reference velocity.
    """

    position: SX
    velocity: SX
    swing_rate: SX
    swing_washout: SX
    filter_omega: SX
    filter_damping: SX
    swing_arm_share: SX | None = None
    correction_arm_share: SX | None = None
    measured_top: SX | None = None


def feedback_references(
    load_ref: SX,
    model: PayloadModel,
    gravity: SX,
    payload_position: SX,
    payload_velocity: SX,
    filter_state: SX,
    gains: FeedbackGains,
    attach_velocity: SX,
    tilt: TiltModel | None = None,
    top_velocity: SX | None = None,
    lead: SX | None = None,
) -> tuple[list[dict[str, SX]], SX]:
    """The feedforward references corrected by the payload's measured motion.

    The correction of cable i is how far its end-effector target moves when the payload's
    desired acceleration ``a_d`` is replaced by the commanded one (``FeedbackGains``): the
    cables tilt to pull the payload back onto its path, which damps its swing along and
    across. It is not used raw (its rate would need the payload's acceleration): a
    second-order filter ``c'' = w^2 (raw - c) - 2 z w c'`` gives the correction ``c`` and
    its two rates; the swing-rate term ``d'' = k s' - w_s^2 d - 2 w_s d'`` a second one
    (``filter_state``: ``[c_i, c_i', d_i, d_i']`` per cable, 12 N); both are added to the
    feedforward's ``p``, ``v``, ``a`` (no jerk: the raw correction's rate is not known).
    ``attach_velocity`` (3, N): each attachment point's measured velocity; its cable's
    swing rate ``s'`` is taken relative to the end-effector's *reference* velocity (the
    measured end-effector would close a loop through the attitude: a tilt swings the
    end-effector, 0.79 m below the rotors, and that loop went unstable at 12 rad/s with
    ``swing_rate = 2/s``, measured). Returns the references and the filter's rate.
    With zero gains the correction stays zero: the references are the feedforward ones.
    ``tilt``: the feedforward references are tilt-aware (``feedforward_trajectory``); the
    swing rate is then taken against the end-effector's own target velocity. With the arm
    shares, each reference also carries ``arm_v``, ``arm_a``: the part of its velocity the
    joints realise alone, and its rate. ``top_velocity`` (3, N): each end-effector's
    velocity as the NSB (16) sees it, the vehicle level (``gains.measured_top``); with the
    tilt, the feedforward tilt's rate is added (the vehicle is meant to tilt so). None:
    ideal tracking, the end-effectors on their references (what ``measured_top`` reads).
    ``lead``: the feedforward's cable lead (``feedforward_trajectory``); the correction is
    the commanded acceleration's change of the leading cables either way.
    """
    refs = feedforward_trajectory(load_ref, model, gravity, tilt, lead)
    commanded, nominal = _commanded_targets(
        load_ref, model, gravity, payload_position, payload_velocity, gains
    )
    horizontal = _HORIZONTAL
    w, z = gains.filter_omega, gains.filter_damping
    rates = []
    for i, ref in enumerate(refs):
        block = filter_state[FILTER_STATES_PER_CABLE * i : FILTER_STATES_PER_CABLE * (i + 1)]
        c, c_dot = block[0:3], block[3:6]
        raw = commanded["targets"][i] - nominal["targets"][i]
        c_ddot = w**2 * (raw - c) - 2 * z * w * c_dot
        # swing damping at the acceleration level: with the cable's top at x_s and its
        # bottom s away, the pendulum s'' = -(g/L) s - x_s'' is damped by x_s'' = k s'
        # (damping ratio k / (2 sqrt(g/L))); d is washed out to keep the top on its path
        d, d_dot = block[6:9], block[9:12]
        ws = gains.swing_washout
        v_top = ref.get("ee_v", ref["v"]) + c_dot + d_dot
        if gains.measured_top is not None and top_velocity is not None:  # measured motion
            measured = top_velocity[:, i] + ref.get("ee_v", ref["v"]) - ref["v"]
            v_top = v_top + gains.measured_top * (measured - v_top)
        swing_rate = horizontal * (attach_velocity[:, i] - v_top)
        d_ddot = gains.swing_rate * swing_rate - ws**2 * d - 2 * ws * d_dot
        ref["p"] = ref["p"] + c + d
        ref["v"] = ref["v"] + c_dot + d_dot
        ref["a"] = ref["a"] + c_ddot + d_ddot
        if "ee_p" in ref:
            ref["ee_p"] = ref["ee_p"] + c + d
        if gains.swing_arm_share is not None:
            k_d, k_c = gains.swing_arm_share, gains.correction_arm_share
            ref["arm_v"] = k_d * d_dot + k_c * c_dot
            ref["arm_a"] = k_d * d_ddot + k_c * c_ddot
        del ref["j"]  # not defined: the raw correction's rate is not known
        ref.pop("ee_v", None)
        rates.append(ca.vertcat(c_dot, c_ddot, d_dot, d_ddot))
    return refs, ca.vertcat(*rates)


#: horizontal only: the stiff cables tie the payload's height to the end-effectors'
_HORIZONTAL = ca.DM([1.0, 1.0, 0.0])


def _commanded_targets(load_ref, model, gravity, payload_position, payload_velocity, gains):
    """The end-effector targets for the commanded payload acceleration, and for the desired.

    The commanded acceleration is the desired one plus the horizontal position and velocity
    feedback of the measured payload (``FeedbackGains.position``, ``velocity``).
    """
    levels = [load_ref[5 * k : 5 * k + 5] for k in range(3)]
    accel_cmd = levels[2][0:3] + _HORIZONTAL * (
        gains.position * (levels[0][0:3] - payload_position)
        + gains.velocity * (levels[1][0:3] - payload_velocity)
    )
    commanded = bar_ee_references(
        [levels[0], levels[1], ca.vertcat(accel_cmd, levels[2][3:5])], model, gravity
    )
    return commanded, bar_ee_references(levels, model, gravity)
