"""Controller pieces: thrust/attitude extraction (17), NSB (16) with its subtasks."""

import dataclasses

import numpy as np
import pytest

from runtime.params import ControllerGains, ObstacleParams, pack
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
    ctrl = ctrl_vector(lib, joint_upper_rad=(3.0, 0.5, 2.5))  # eta2 near its limit below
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


def kinematic_run(lib, vectors, ctrl, offset, duration=20.0, dt=0.01):
    """NSB alone with perfect inner loops: integrate q_c' = q_dot_cd (RK4).

    The end-effector path runs along x at height 1.5 m, passing the pole at (2.5, 1.0)
    at horizontal distance ``offset``; the quadrotor starts straight above it.
    """
    f = lib.function("nsb_velocity")
    kin = lib.function("arm_kinematics")
    rest = np.array(ControllerGains().rest_eta_rad)
    ee_body = kin(eta=rest, arm=vectors["arm"])["ee"]
    start, goal = np.array([0.0, 1.0 - offset, 1.5]), np.array([5.0, 1.0 - offset, 1.5])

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

    q = np.concatenate([start - ee_body, [0.0], rest])
    min_dist, max_err = np.inf, 0.0
    for k in range(int(duration / dt)):
        t = k * dt
        o = rhs(t, q)
        min_dist = min(min_dist, o["obstacle_distance"][0])
        max_err = max(max_err, np.linalg.norm(o["e_main"]))
        k1 = o["q_dot_cd"]
        k2 = rhs(t + dt / 2, q + dt / 2 * k1)["q_dot_cd"]
        k3 = rhs(t + dt / 2, q + dt / 2 * k2)["q_dot_cd"]
        k4 = rhs(t + dt, q + dt * k3)["q_dot_cd"]
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return min_dist, max_err


def test_obstacle_subtask_keeps_the_safety_distance(lib, vectors):
    r = ObstacleParams().safety_distance_m
    ctrl = ctrl_vector(lib)
    min_dist, max_err = kinematic_run(lib, vectors, ctrl, offset=0.45)
    assert min_dist >= r
    assert max_err <= 0.01  # the arm absorbs the detour: tracking unharmed
    without, _ = kinematic_run(lib, vectors, ctrl_vector(lib, obstacle_gain=0.0), offset=0.45)
    assert without < r  # the subtask is what keeps the distance


def test_obstacle_above_main_task_trades_tracking_for_distance(lib, vectors):
    """A path straight past the pole: the arm cannot absorb the detour.

    Tracking first (paper): the end-effector stays on its path and the quadrotor enters the
    safety distance. Avoidance first (option): the distance holds and tracking gives way.
    """
    r = ObstacleParams().safety_distance_m
    below_dist, below_err = kinematic_run(lib, vectors, ctrl_vector(lib), offset=0.0)
    above_dist, above_err = kinematic_run(
        lib, vectors, ctrl_vector(lib, obstacle_above_main=True), offset=0.0
    )
    assert below_dist < r <= above_dist
    assert below_err <= 0.01 < above_err
