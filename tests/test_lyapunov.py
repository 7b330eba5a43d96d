"""The Lyapunov certificate: identities of (21)-(22) and the arm's V, and the matched run."""

import numpy as np
import pytest

from runtime.engine import ClosedLoop
from runtime.initial import hover_state
from runtime.records import unpack
from runtime.trajectory import Waypoints

IDENTITY_TOL = 1e-9  # relative error of V_dot + sum c e^2 = 0


def random_design_case(rng, vectors):
    """A random closed-loop state, reference and set of unknowns for the design model."""
    truth = vectors["agents"]["truth"].copy()
    for i in range(2):
        truth[:, i] = [
            rng.uniform(0.8, 1.6),
            *rng.uniform(2e-3, 6e-3, 3),
            *rng.normal(scale=0.5, size=3),
            *rng.normal(scale=0.05, size=3),
            rng.uniform(0, 1),
        ]
    x = np.zeros(92)
    for i in range(2):
        o = 46 * i
        x[o : o + 3] = rng.normal(size=3)
        x[o + 3 : o + 6] = rng.uniform(-0.5, 0.5, 3)
        x[o + 6 : o + 9] = rng.uniform(-1, 1, 3)
        x[o + 9 : o + 18] = rng.normal(scale=0.5, size=9)
        xc = x[o + 18 : o + 46]
        xc[0:7] = x[[o, o + 1, o + 2, o + 5, o + 6, o + 7, o + 8]] + rng.normal(scale=0.2, size=7)
        xc[7:11] = rng.normal(scale=0.2, size=4)
        xc[11] = truth[0, i] * rng.uniform(0.7, 1.3)
        xc[12:15] = truth[1:4, i] * rng.uniform(0.7, 1.3, 3)
        xc[15:18] = rng.normal(scale=0.3, size=3)
        xc[18:24] = rng.normal(scale=0.3, size=6)
        xc[24:27] = rng.uniform(0.05, 0.2, 3)
        xc[27] = rng.uniform(0, 1)
    load_ref = rng.normal(scale=0.3, size=20)
    return x, load_ref, truth


def design_record(lib, vectors, x, load_ref, truth, arm=None, wind=None, wind_rate=None):
    f = lib.function("design_record")
    ag = vectors["agents"]
    out = f(
        noise=np.zeros((9, 2)),
        wind=np.zeros((3, 2)) if wind is None else wind,
        wind_rate=np.zeros((3, 2)) if wind_rate is None else wind_rate,
        x=x,
        load_ref=load_ref,
        arm=ag["arm"] if arm is None else arm,
        truth=truth,
        arm_nominal=ag["arm_nominal"] if arm is None else arm,
        ctrl=ag["ctrl"],
        load=vectors["load"],
        world=vectors["world"],
        obstacle=vectors["obstacle"],
    )
    return unpack(lib.manifest["records"]["design"], out["record"])


@pytest.mark.parametrize("part", ["uav", "arm"])
def test_design_model_vdot_plus_sum_c_e2_is_zero(lib, vectors, rng, part):
    """V_dot = -sum c_i e_i^2 (22) and V_dot = -s^T K_D s: 1000 random states each."""
    worst = 0.0
    for _ in range(1000):
        x, load_ref, truth = random_design_case(rng, vectors)
        # random arm masses: the unknowns of the arm's adaptive law
        arm = vectors["agents"]["arm"].copy()
        arm[0:3, :] = rng.uniform(0.05, 0.3, (3, 2))
        # a constant wind is one more constant disturbance
        r = design_record(
            lib, vectors, x, load_ref, truth, arm, wind=rng.normal(scale=0.3, size=(3, 2))
        )
        v_dot, nominal = r[f"Vdot_{part}"], r[f"Vdot_nominal_{part}"]
        assert np.all(nominal < 0)
        worst = max(worst, float(np.max(np.abs(v_dot - nominal) / np.abs(nominal))))
    assert worst <= IDENTITY_TOL
    print(f"worst relative error of the {part} identity: {worst:.2e}")


def random_paper_case(rng, vectors):
    x, load_ref, _ = random_design_case(rng, vectors)
    # end-effectors near their nominal spacing keep the cable geometry (7)-(9) defined
    for i, side in ((0, -1.0), (1, 1.0)):
        o = 46 * i
        x[o : o + 3] = [side * 1.0 + rng.normal(scale=0.05), rng.normal(scale=0.05), 2.0]
        x[o + 3 : o + 6] = rng.uniform(-0.2, 0.2, 3)
        x[o + 6 : o + 9] = [0.0, 0.6, -1.2] + rng.normal(scale=0.1, size=3)
    return x, load_ref


def test_paper_plant_residual_is_exactly_attributed(lib, vectors, rng):
    """For the full plant, V_dot - nominal = lag + disturbance rate + arm coupling."""
    f = lib.function("paper_record")
    ag = vectors["agents"]
    worst, n_finite = 0.0, 0
    for _ in range(300):
        x, load_ref = random_paper_case(rng, vectors)
        out = f(
            x=x,
            load_ref=load_ref,
            wind=rng.normal(scale=0.3, size=(3, 2)),
            wind_rate=rng.normal(scale=1.0, size=(3, 2)),
            noise=rng.normal(scale=0.01, size=(9, 2)),
            uav=ag["uav"],
            limits=ag["limits"],
            arm=ag["arm"],
            arm_nominal=ag["arm_nominal"],
            ctrl=ag["ctrl"],
            load=vectors["load"],
            world=vectors["world"],
            obstacle=vectors["obstacle"],
        )
        r = unpack(lib.manifest["records"]["paper"], out["record"])
        parts = r["residual_lag"] + r["residual_disturbance_rate"] + r["residual_arm_coupling"]
        scale = (
            np.abs(r["residual_lag"])
            + np.abs(r["residual_disturbance_rate"])
            + np.abs(r["residual_arm_coupling"])
            + np.abs(r["Vdot_nominal"])
        )
        assert np.all(np.isfinite(parts))
        n_finite += 1
        worst = max(worst, float(np.max(np.abs(r["Vdot_residual"] - parts) / scale)))
    assert n_finite == 300
    assert worst <= IDENTITY_TOL
    print(f"worst relative error of the residual attribution: {worst:.2e}")


def matched_loop(lib, vectors, dt=1e-3):
    ag = vectors["agents"]
    params = {
        **ag,
        "load": vectors["load"],
        "world": vectors["world"],
        "obstacle": vectors["obstacle"],
        "events": vectors["events"],
    }
    traj = Waypoints(np.array([0.0, 4.0]), np.array([[0, 0, 1, 0, 0], [1.0, 0.5, 1.3, 0.3, 0.1]]))
    loop = ClosedLoop(lib, "design", params, traj, dt)
    est = np.array([1.0, 3e-3, 3e-3, 4e-3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.08, 0.12, 0.1, 0.2])
    x0 = hover_state(
        lib,
        ag["arm"],
        vectors["load"],
        traj,
        [np.array([0.0, -0.6, -0.3])] * 2,
        [0.0, 0.0],
        [est, est],
        offsets=[np.array([0.05, -0.05, 0.1]), np.array([-0.05, 0.05, -0.1])],
    )
    return loop, x0


def test_design_model_time_varying_wind_is_the_only_residual(lib, vectors, rng):
    """A changing wind makes V_dot - nominal = F~^T gamma^-1 F_dot / m, nothing else."""
    worst = 0.0
    for _ in range(200):
        x, load_ref, truth = random_design_case(rng, vectors)
        rate = rng.normal(size=(3, 2))
        r = design_record(
            lib, vectors, x, load_ref, truth, wind=rng.normal(size=(3, 2)), wind_rate=rate
        )
        assert np.all(np.abs(r["residual_disturbance_rate"]) > 0)
        worst = max(
            worst,
            float(
                np.max(
                    np.abs(r["Vdot_residual"] - r["residual_disturbance_rate"])
                    / (np.abs(r["Vdot_nominal"]) + np.abs(r["Vdot_residual"]))
                )
            ),
        )
    assert worst <= IDENTITY_TOL


def test_matched_trajectory_vdot_nonpositive_and_v_nonincreasing(lib, vectors):
    """Along an integrated design-model trajectory: V_dot <= 1e-9 (1 + V) at every step.

    V_{k+1} - V_k <= 1e-10 (1 + V_k): RK4 at 1 kHz makes V non-increasing up to its local
    truncation error (measured below 1e-12 here).
    """
    loop, x0 = matched_loop(lib, vectors)
    res = loop.run(x0, 5.0, record_every=1)
    assert not res.stopped_early
    v, v_dot = res.signals["V"], res.signals["Vdot"]
    assert v.shape == (5001, 2)
    assert np.all(v_dot <= 1e-9 * (1 + v))
    assert np.all(np.diff(v, axis=0) <= 1e-10 * (1 + v[:-1]))
    assert np.all(v[-1] < 0.9 * v[0])  # and it really decreases
    # the design model has no residual: V_dot equals the nominal rate
    assert np.abs(v_dot - res.signals["Vdot_nominal"]).max() <= 1e-9 * (1 + np.abs(v_dot).max())
