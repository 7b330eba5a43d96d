"""Controller pieces: thrust/attitude extraction (17), NSB (16) with its subtasks."""

import dataclasses

import numpy as np
import pytest

from runtime.scenario.params import ControllerGains, ObstacleParams, pack
from tests.reference import rotation


def test_thrust_and_attitude_invert_the_thrust_vector(lib, rng):
    f = lib.function("thrust_and_attitude")
    worst = 0.0
    for _ in range(1000):
        phi, theta, psi = rng.uniform(-1.3, 1.3), rng.uniform(-1.3, 1.3), rng.uniform(-np.pi, np.pi)
        thrust = rng.uniform(1, 30)
        u = rotation([phi, theta, psi]) @ [0, 0, thrust]
        out = f(u=u, psi_d=[psi])
        worst = max(
            worst,
            abs(out["thrust"][0] / thrust - 1),
            abs(out["phi_d"][0] - phi),
            abs(out["theta_d"][0] - theta),
        )
    assert worst <= 1e-12
    print(f"worst thrust/attitude extraction error: {worst:.2e}")


def ctrl_vector(lib, **changes):
    return pack(
        lib.parameter_fields("ctrl"),
        dataclasses.replace(ControllerGains(), **changes).fields(),
        "ctrl",
    )


def obstacle_vector(lib, **changes):
    return pack(
        lib.parameter_fields("obstacle"),
        dataclasses.replace(ObstacleParams(), **changes).fields(),
        "obstacle",
    )


def random_qc(rng, near_obstacle=False):
    xy = np.array([2.5, 1.0]) + (
        rng.uniform(-0.5, 0.5, 2) if near_obstacle else rng.uniform(3, 6, 2)
    )
    return np.concatenate(
        [xy, [rng.uniform(1, 3)], [rng.uniform(-1, 1)], rng.uniform(-1.0, 1.0, 3)]
    )


@pytest.mark.parametrize("near_obstacle", [False, True])
def test_main_task_error_obeys_first_order_dynamics(lib, vectors, rng, near_obstacle):
    """With q_dot_c = q_dot_cd, e_dot = v_d - Jc q_dot_cd = -Lambda e (16), subtasks or not."""
    f = lib.function("nsb_velocity")
    gains = np.array([1.0, 2.0, 3.0])
    ctrl = ctrl_vector(lib, nsb_gain=tuple(gains))
    worst, active = 0.0, 0.0
    for _ in range(300):
        q_c = random_qc(rng, near_obstacle)
        p_d = rng.normal(size=3)
        v_d = rng.normal(size=3)
        out = f(
            q_c=q_c,
            p_d=p_d,
            v_d=v_d,
            arm_nominal=vectors["arm"],
            ctrl=ctrl,
            obstacle=vectors["obstacle"],
        )
        e_dot = v_d - out["Jc"] @ out["q_dot_cd"]
        worst = max(worst, np.abs(e_dot + gains * out["e_main"]).max() / (1 + np.abs(v_d).max()))
        active = max(active, out["obstacle_activation"][0])
    assert worst <= 1e-9
    assert (active > 0.5) == near_obstacle
    print(f"worst |e_dot + Lambda e| (near obstacle: {near_obstacle}): {worst:.2e}")


def test_subtask_velocity_lies_in_the_null_space(lib, vectors, rng):
    f = lib.function("nsb_velocity")
    # eta2 near its limit below; unequal main-task gains per axis
    ctrl = ctrl_vector(lib, joint_upper_rad=(3.0, 0.5, 2.5), nsb_gain=(0.7, 1.9, 2.6))
    norms, worst = [], 0.0
    for _ in range(300):
        q_c = random_qc(rng, near_obstacle=True)
        q_c[5] = rng.uniform(0.35, 0.5)
        out = f(
            q_c=q_c,
            p_d=rng.normal(size=3),
            v_d=rng.normal(size=3),
            arm_nominal=vectors["arm"],
            ctrl=ctrl,
            obstacle=vectors["obstacle"],
        )
        norms.append(np.linalg.norm(out["v_sub"]))
        worst = max(worst, np.linalg.norm(out["Jc"] @ out["v_sub"]))
        assert np.abs(out["Jc"] @ out["N1"]).max() <= 1e-12
        assert out["damping"][0] == 0.0  # Jc Jc^T >= I: the exact pseudo-inverse is used
    assert np.median(norms) > 0.1  # the subtasks really act
    assert worst <= 1e-9
    print(f"worst |Jc v_sub|: {worst:.2e}")


def kinematic_run(lib, vectors, ctrl, offset, duration=20.0, dt=0.01, q0=None, travel=5.0):
    """NSB alone with perfect inner loops: integrate q_c' = q_dot_cd (RK4).

    The end-effector path runs ``travel`` metres along x at height 1.5 m, passing the pole at
    (2.5, 1.0) at horizontal distance ``offset`` (positive: on the -y side); the quadrotor
    starts straight above it at the rest posture, or at ``q0``. Returns the closest distance
    to the pole, the largest end-effector error and the trace of ``q_c`` and of the outputs.
    """
    f = lib.function("nsb_velocity")
    kin = lib.function("arm_kinematics")
    rest = np.array(ControllerGains().rest_eta_rad)
    ee_body = kin(eta=rest, arm=vectors["arm"])["ee"]
    start = np.array([0.0, 1.0 - offset, 1.5])
    goal = start + [travel, 0.0, 0.0]

    def path(t):
        tau = min(max(t / duration, 0.0), 1.0)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        ds = 30 * tau**2 * (1 - tau) ** 2 / duration
        return start + s * (goal - start), ds * (goal - start)

    def rhs(t, q):
        p, v = path(t)
        return f(
            q_c=q, p_d=p, v_d=v, arm_nominal=vectors["arm"], ctrl=ctrl, obstacle=vectors["obstacle"]
        )

    q = np.concatenate([start - ee_body, [0.0], rest]) if q0 is None else np.array(q0, float)
    min_dist, max_err = np.inf, 0.0
    trace, outs = [q], []
    for k in range(int(duration / dt)):
        t = k * dt
        o = rhs(t, q)
        outs.append(o)
        min_dist = min(min_dist, o["obstacle_distance"][0])
        max_err = max(max_err, np.linalg.norm(o["e_main"]))
        k1 = o["q_dot_cd"]
        k2 = rhs(t + dt / 2, q + dt / 2 * k1)["q_dot_cd"]
        k3 = rhs(t + dt / 2, q + dt / 2 * k2)["q_dot_cd"]
        k4 = rhs(t + dt, q + dt * k3)["q_dot_cd"]
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        trace.append(q)
    return min_dist, max_err, np.array(trace), outs


@pytest.mark.parametrize("offset", [0.45, -0.45], ids=["pass_on_minus_y", "pass_on_plus_y"])
def test_obstacle_subtask_keeps_the_safety_distance(lib, vectors, offset):
    """From either side of the pole: the subtask pushes the quadrotor away from it (the side
    it passes on is kept) and the end-effector stays on its path."""
    r = ObstacleParams().safety_distance_m
    ctrl = ctrl_vector(lib)
    min_dist, max_err, trace, _ = kinematic_run(lib, vectors, ctrl, offset=offset)
    assert min_dist >= r
    assert max_err <= 0.01  # the arm absorbs the detour: tracking unharmed
    without, _, trace_without, _ = kinematic_run(
        lib, vectors, ctrl_vector(lib, obstacle_gain=0.0), offset=offset
    )
    assert without < r  # the subtask is what keeps the distance
    # at the closest approach the quadrotor is displaced away from the pole, on its own side
    k = np.argmin(np.abs(trace_without[:, 0] - 2.5))
    side = np.sign(trace_without[k, 1] - 1.0)
    assert side == -np.sign(offset)
    assert side * (trace[k, 1] - trace_without[k, 1]) > 0.1


def test_obstacle_above_main_task_trades_tracking_for_distance(lib, vectors):
    """A path straight past the pole: the arm cannot absorb the detour.

    Tracking first (paper): the end-effector stays on its path and the quadrotor enters the
    safety distance. Avoidance first (option): the distance holds and tracking gives way.
    """
    r = ObstacleParams().safety_distance_m
    below_dist, below_err, _, _ = kinematic_run(lib, vectors, ctrl_vector(lib), offset=0.0)
    above_dist, above_err, _, _ = kinematic_run(
        lib, vectors, ctrl_vector(lib, obstacle_above_main=True), offset=0.0
    )
    assert below_dist < r <= above_dist
    assert below_err <= 0.01 < above_err


def hover_start(lib, vectors, eta, psi=0.0):
    """``q_c`` with the end-effector at the start of the path of ``kinematic_run(offset=2)``."""
    from tests.reference import rz

    ee_body = lib.function("arm_kinematics")(eta=np.array(eta), arm=vectors["arm"])["ee"]
    return np.concatenate([np.array([0.0, -1.0, 1.5]) - rz(psi) @ ee_body, [psi], eta])


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_joint_limit_subtask_moves_the_joint_out_of_its_margin(lib, vectors, side):
    """eta3 starts 0.05 rad from a limit (inside the 0.2 rad margin), where the rest posture
    also wants it: the joint-limit task, outranking the rest posture, moves it away from the
    limit while the end-effector holds still. Without the task it stays."""
    limit = {"upper": -0.25, "lower": -0.35}[side]
    sign = 1.0 if side == "upper" else -1.0
    start = limit - sign * 0.05
    limits = {
        "joint_upper_rad": (3.0, 1.5, limit if side == "upper" else 2.5),
        "joint_lower_rad": (-3.0, -1.5, limit if side == "lower" else -2.5),
        "rest_eta_rad": (0.0, -0.6, start),
    }
    q0 = hover_start(lib, vectors, [0.0, -0.6, start])
    runs = {}
    for gain in (2.0, 0.0):
        ctrl = ctrl_vector(lib, joint_gain=gain, **limits)
        _, err, trace, outs = kinematic_run(
            lib, vectors, ctrl, offset=2.0, duration=10.0, q0=q0, travel=0.0
        )
        runs[gain] = (err, trace, outs)
    err, trace, outs = runs[2.0]
    assert outs[0]["joint_activation"][2] == 1.0  # engaged from the start
    # monotone away from the limit, never towards it, until the task's pull towards the
    # margin's inner edge balances the rest posture's inside the blend: 0.15 rad from the
    # limit where it started 0.05 rad from it (equilibrium of 2 h (edge - eta) +
    # (1 - h) (rest - eta), h = 1/2 there)
    assert np.all(sign * np.diff(trace[:, 6]) <= 1e-12)
    assert abs(limit - trace[-1, 6]) >= 0.14
    assert err <= 1e-3  # the main task is untouched
    _, trace_off, _ = runs[0.0]
    assert abs(trace_off[-1, 6] - start) <= 1e-6  # without the task the rest posture holds it


def test_rest_posture_subtask_restores_the_posture_in_the_null_space(lib, vectors):
    """Yaw and joints start away from the rest posture with the end-effector on target: the
    posture returns towards rest (error down by e^-1 within 1/rest_gain s, within a factor)
    while the end-effector does not move; without the task the posture stays put."""
    rest = np.array([0.0, *ControllerGains().rest_eta_rad])
    start = rest + [0.3, -0.25, 0.2, -0.15]
    q0 = hover_start(lib, vectors, start[1:], psi=start[0])
    ctrl = ctrl_vector(lib, rest_gain=1.5)
    _, err, trace, _ = kinematic_run(
        lib, vectors, ctrl, offset=2.0, duration=4.0, q0=q0, travel=0.0
    )
    posture_err = np.linalg.norm(trace[:, 3:7] - rest, axis=1)
    assert err <= 1e-3
    assert np.all(np.diff(posture_err) <= 1e-12)  # monotone
    assert posture_err[-1] <= 0.1 * posture_err[0]
    _, _, trace_off, _ = kinematic_run(
        lib, vectors, ctrl_vector(lib, rest_gain=0.0), offset=2.0, duration=4.0, q0=q0, travel=0.0
    )
    assert np.abs(trace_off[-1, 3:7] - start).max() <= 1e-6


def test_nsb_sees_the_level_vehicle_at_the_measured_yaw(lib, vectors, rng):
    """The NSB's end-effector is that of the vehicle with roll = pitch = 0 and the measured yaw
    (nsb_coordinates), from the independent geometry."""
    from runtime.scenario.params import ArmParams
    from tests.reference import ArmPoE, rz

    f = lib.function("nsb_velocity")
    poe = ArmPoE(ArmParams())
    for _ in range(50):
        q_c = random_qc(rng)
        out = f(
            q_c=q_c,
            p_d=np.zeros(3),
            v_d=np.zeros(3),
            arm_nominal=vectors["arm"],
            ctrl=ctrl_vector(lib),
            obstacle=vectors["obstacle"],
        )
        want = q_c[:3] + rz(q_c[3]) @ poe.points(q_c[4:7])[0][3]
        assert np.abs(out["ee_level"] - want).max() <= 1e-12
        assert np.abs(out["e_main"] + want).max() <= 1e-12
