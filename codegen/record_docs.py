"""Unit and meaning of every recorded signal: the manifest's record layout and docs/results.md.

Frames: "world" is the inertial frame (z up); per-agent signals have the agent on their
second axis in ``result.npz`` (``(T, N, k)``, or ``(T, N)`` for a scalar per agent).
"""

from __future__ import annotations

#: name -> (unit, meaning). Every name of ``closed_loop.record_layout`` must be here.
RECORD_DOCS: dict[str, tuple[str, str]] = {
    "load_pos": ("m", "load (payload) centre, world frame; (7)-(9) on the quasi-static plant"),
    "load_att": ("rad", "load attitude [alpha, beta]: heading and elevation of the bar's axis"),
    "load_pos_des": ("m", "desired load centre, world frame"),
    "load_att_des": ("rad", "desired load attitude [alpha, beta]"),
    "splay_cos": (
        "-",
        "argument of the arccos of (7)-(8) per cable; within (-1, 1) where the geometry exists",
    ),
    "uav_pos": ("m", "quadrotor position, world frame"),
    "uav_pos_des": ("m", "quadrotor position reference of the NSB (16), world frame"),
    "uav_euler": ("rad", "roll, pitch, yaw (ZYX, (1))"),
    "uav_euler_des": ("rad", "roll, pitch, yaw references (commanded attitude)"),
    "ee_pos": ("m", "end-effector position, world frame"),
    "ee_pos_des": ("m", "end-effector reference ((6), or the load-aware one), world frame"),
    "eta": ("rad", "joint angles"),
    "eta_des": ("rad", "joint-angle references of the NSB (16)"),
    "thrust": ("N", "applied collective thrust (after actuator limits)"),
    "torque": ("N m", "applied body torque (after limits); enters (3) through W(1)^T"),
    "joint_torque": ("N m", "applied joint torques (after limits)"),
    "thrust_cmd": ("N", "commanded collective thrust (before limits)"),
    "torque_cmd": ("N m", "commanded body torque (before limits)"),
    "joint_torque_cmd": ("N m", "commanded joint torques (before limits)"),
    "thrust_vector_cmd": ("N", "the position loop's thrust vector u of (17), world frame"),
    "tension": ("N", "each cable's force on the load, world frame (zero on the design model)"),
    "cable_force_ee": ("N", "the cable's force on the end-effector, world frame"),
    "obstacle_distance": ("m", "quadrotor-obstacle distance (horizontal for a pole)"),
    "obstacle_activation": ("-", "obstacle subtask's activation in [0, 1] (0: inactive)"),
    "joint_activation": ("-", "joint-limit subtask's activation per joint in [0, 1]"),
    "nsb_damping": ("-", "damping of the NSB's pseudo-inverses (0: far from singular)"),
    "estimates": (
        "mixed",
        "the 17 adaptive estimates, in manifest state.estimate_names order (units there)",
    ),
    "estimates_true": ("mixed", "the true values of those estimates (the plant's)"),
    "inertia_locked_arm": (
        "kg m^2",
        "diagonal of the Euler-angle block of the mass matrix (the arm held), body axes",
    ),
    "V": ("mixed", "Lyapunov function (21) of the agent; sums squared errors of mixed units"),
    "V_uav": ("mixed", "its quadrotor part"),
    "V_arm": ("mixed", "its arm part"),
    "Vdot": ("mixed/s", "dV/dt along the closed loop"),
    "Vdot_uav": ("mixed/s", "its quadrotor part"),
    "Vdot_arm": ("mixed/s", "its arm part"),
    "Vdot_nominal": ("mixed/s", "the design model's rate (22), <= 0"),
    "Vdot_nominal_uav": ("mixed/s", "its quadrotor part"),
    "Vdot_nominal_arm": ("mixed/s", "its arm part"),
    "Vdot_residual": ("mixed/s", "Vdot - Vdot_nominal: what the design model leaves out"),
    "residual_lag": ("mixed/s", "share of the attitude loop's lag behind the thrust vector"),
    "residual_disturbance_rate": ("mixed/s", "share of the disturbances' rates"),
    "residual_arm_coupling": ("mixed/s", "share of the arm's coupling"),
    "residual_projection": ("mixed/s", "share of the parameter projection (<= 0)"),
    "payload_quat": ("-", "payload attitude quaternion [w, x, y, z], world from body"),
    "load_pos_quasi_static": ("m", "(7)-(9) of the same end-effectors (vertical cables)"),
    "swing": ("m", "payload centre minus load_pos_quasi_static, world frame"),
    "swing_residual": (
        "m",
        "attachment points' mean offset from where the references mean them to hang from the "
        "actual end-effectors (cables along the planned forces), world frame; for the paper's "
        "references (vertical cables) the same as swing",
    ),
    "cable_tension": ("N", "cable tension (>= 0)"),
    "cable_taut": ("-", "1 while the cable is taut, 0 while slack"),
    "cable_angle": ("rad", "cable angle from the vertical"),
    "cable_stretch": ("m", "cable length minus its unstretched length (< 0: slack)"),
    "attach_pos_read": ("m", "attachment point as the swing feedback read it (after the lag)"),
    "attach_vel_read": ("m/s", "its velocity as read"),
}


def npz_shape(shape: tuple[int, ...]) -> list:
    """One sample's shape in ``result.npz`` from its record shape: (k, N) -> [N, k]."""
    if len(shape) == 2:
        k, n = shape
        return [n] if k == 1 else [n, k]
    return list(shape)
