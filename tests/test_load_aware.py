"""The load-aware references (``symbolic/load_aware.py``): cables along the force they pull.

Against what the code does not contain: the statics of a bar on vertical cables, a
pendulum's steady tilt under a constant acceleration, the bar's angular momentum
differentiated numerically (SciPy rotations), finite differences of the references, the
minimum-norm solution of NumPy's pseudo-inverse for N > 2, and the payload's own dynamics
(``payload_dynamics``, checked against MuJoCo): flown along the references with the
end-effectors held on them, the payload follows its desired pose without swinging.
"""

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from runtime.core.library import Library
from runtime.scenario import load_scenario
from runtime.scenario.plant_params import PayloadParams
from symbolic import load_aware as la

G = 9.81


@pytest.fixture(scope="module")
def lib():
    return Library()


def model_vector(lib, mass, length, radius, cables, stiffness):
    values = {"mass": mass, "length": length, "radius": radius}
    values.update(feedback_position=0.0, feedback_velocity=0.0, filter_omega=10, filter_damping=1)
    values.update(feedback_swing_rate=0.0, feedback_swing_washout=0.5)
    values.update(measurement_from_cables=0.0, measurement_delay=0.0)
    values.update(
        tilt_feedforward=0.0, cable_lead=1.0, swing_arm_share=0.0, correction_arm_share=0.0
    )
    values.update(swing_rate_measured_top=0.0)
    for i, (c, k) in enumerate(zip(cables, stiffness, strict=True), start=1):
        values[f"cable_length_{i}"] = c
        values[f"stiffness_{i}"] = k
    return np.array([values[n] for n in lib.parameter_fields("load_aware")])


# non-degenerate: unequal cables and stiffnesses, a heavy short bar
MASS, LENGTH, RADIUS = 0.37, 1.3, 0.02
CABLES, STIFF = (0.45, 0.71), (9.0e3, 2.2e4)


def refs(lib, load_ref, vec=None):
    vec = model_vector(lib, MASS, LENGTH, RADIUS, CABLES, STIFF) if vec is None else vec
    return lib.function("load_aware_references")(load_ref=load_ref, load_aware=vec, world=[G])


def bar_ends(pose):
    d = np.array(
        [np.cos(pose[4]) * np.cos(pose[3]), np.cos(pose[4]) * np.sin(pose[3]), np.sin(pose[4])]
    )
    return pose[:3] - LENGTH / 2 * d, pose[:3] + LENGTH / 2 * d


def test_at_rest_the_cables_hang_vertically_with_their_static_stretch(lib):
    """Zero derivatives: each end-effector straight above its bar end by its cable's length
    plus the stretch of half the weight, (6) with the stretch, to 1e-12 m."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        pose = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-np.pi, np.pi, 1), [0.3]])
        out = refs(lib, np.concatenate([pose, np.zeros(25)]))
        for i, end in enumerate(bar_ends(pose)):
            reach = CABLES[i] + MASS * G / 2 / STIFF[i]
            assert np.abs(out["p_d"][:, i] - (end + reach * np.array([0, 0, 1]))).max() <= 1e-12
        assert np.abs(out["v_d"]).max() == 0 and np.abs(out["a_d"]).max() == 0


def test_a_constant_acceleration_tilts_both_cables_like_a_pendulum(lib):
    """A level bar accelerating at ``a``: each cable along ``a + g e3`` (the steady tilt
    ``atan(|a_h| / g)``), each carrying half of ``m |a + g e3|``."""
    a = np.array([1.7, -0.6, 0.9])
    pose = np.array([0.2, -0.1, 1.4, 0.4, 0.0])
    load_ref = np.concatenate([pose, [0.3, 0.1, -0.2, 0, 0], a, [0, 0], np.zeros(15)])
    out = refs(lib, load_ref)
    want = (a + G * np.array([0, 0, 1])) / np.linalg.norm(a + G * np.array([0, 0, 1]))
    half = MASS * np.linalg.norm(a + [0, 0, G]) / 2
    for i, end in enumerate(bar_ends(pose)):
        chord = out["p_d"][:, i] - end
        assert np.abs(chord / np.linalg.norm(chord) - want).max() <= 1e-12
        assert abs(np.linalg.norm(chord) - (CABLES[i] + half / STIFF[i])) <= 1e-12
        assert abs(np.linalg.norm(out["forces"][:, i]) - half) <= 1e-12


def test_cable_forces_apply_the_wrench_of_the_bars_momentum(lib):
    """Sum of the forces = m (a + g e3); their moment about the centre of mass = the rate of
    the bar's angular momentum ``R J R^T omega`` across its axis, with ``omega`` and the
    rate from central differences of SciPy rotations along a turning, tilting motion."""
    rng = np.random.default_rng(11)
    inertia = np.diag([MASS * RADIUS**2 / 2, *(2 * [MASS * (3 * RADIUS**2 + LENGTH**2) / 12])])

    def rot(t, p0, v0, a0):
        alpha, beta = p0 + v0 * t + a0 * t**2 / 2
        return Rotation.from_euler("ZY", [alpha, -beta])  # intrinsic: Rz(alpha) Ry(-beta)

    def momentum(t, p0, v0, a0, h=1e-6):
        r0, r1 = rot(t - h, p0, v0, a0).as_matrix(), rot(t + h, p0, v0, a0).as_matrix()
        w_hat = (r1 - r0) / (2 * h) @ rot(t, p0, v0, a0).as_matrix().T
        omega = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
        r = rot(t, p0, v0, a0).as_matrix()
        return r @ inertia @ r.T @ omega

    for _ in range(5):
        p0, v0, a0 = rng.uniform(-0.5, 0.5, 2), rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)
        acc = rng.uniform(-2, 2, 3)
        pose = np.concatenate([rng.uniform(-1, 1, 3), p0])
        load_ref = np.concatenate(
            [pose, rng.uniform(-1, 1, 3), v0, acc, a0, rng.uniform(-1, 1, 15)]
        )
        out = refs(lib, load_ref)
        r = rot(0, p0, v0, a0).as_matrix()
        assert np.abs(out["rotation"] - r).max() <= 1e-12
        h = 1e-4
        moment = (momentum(h, p0, v0, a0) - momentum(-h, p0, v0, a0)) / (2 * h)
        d = r[:, 0]
        moment_across = moment - d * (d @ moment)
        forces = out["forces"]
        assert np.abs(forces.sum(axis=1) - MASS * (acc + [0, 0, G])).max() <= 1e-12
        arms = [end - pose[:3] for end in bar_ends(pose)]
        applied = sum(np.cross(arms[i], forces[:, i]) for i in range(2))
        assert np.abs(applied - moment_across).max() <= 1e-6 * (1 + np.abs(moment).max())


def test_reference_rates_match_differences_along_the_3x_trajectory(lib):
    """``v``, ``a``, ``j`` against central differences of the level below (h = 1e-5)."""
    sc = load_scenario("scenarios/load_aware/paper_3x.toml")
    vec = sc.param_arrays(lib.parameter_fields)["load_aware"]
    times = np.linspace(0.3, 19.7, 60)
    times = times[np.min(np.abs(times[:, None] - sc.trajectory.times_s), axis=1) > 1e-3]
    h = 1e-5
    for t in times:
        lo, mid, hi = (
            refs(lib, sc.trajectory.evaluate([s], derivatives=5)[0], vec) for s in (t - h, t, t + h)
        )
        for low, high in (("p_d", "v_d"), ("v_d", "a_d"), ("a_d", "j_d")):
            fd = (hi[low] - lo[low]) / (2 * h)
            assert np.abs(fd - mid[high]).max() <= 1e-6 * (1 + np.abs(mid[high]).max())


def test_minimum_norm_split_for_three_or_more_cables():
    """N > 2 (attachment points not on a line): the forces apply the wrench exactly and are
    NumPy's pseudo-inverse solution (the smallest forces that do)."""
    rng = np.random.default_rng(8)
    for n in (3, 4):
        arms = rng.uniform(-1, 1, (3, n))
        wrench = rng.uniform(-3, 3, 6)
        a = ca.SX.sym("a", 3, n)
        f, m = ca.SX.sym("f", 3), ca.SX.sym("m", 3)
        fn = ca.Function("split", [f, m, a], [la.distribute_wrench(f, m, a)])
        forces = np.array(fn(wrench[:3], wrench[3:], arms))
        grasp = np.vstack(
            [np.hstack([np.eye(3)] * n), np.hstack([_skew(arms[:, i]) for i in range(n)])]
        )
        assert np.abs(grasp @ forces.reshape(-1, order="F") - wrench).max() <= 1e-12
        want = np.linalg.pinv(grasp) @ wrench
        assert np.abs(forces.reshape(-1, order="F") - want).max() <= 1e-10


def test_two_cables_on_a_line_share_the_axial_force_by_the_lever_rule():
    """Two attachment points on one line, unequal arms: the forces apply the force and the
    moment across the line exactly, and split the force along it inversely to the arms."""
    rng = np.random.default_rng(21)
    a = ca.SX.sym("a", 3, 2)
    f, m = ca.SX.sym("f", 3), ca.SX.sym("m", 3)
    fn = ca.Function("split", [f, m, a], [la.distribute_wrench(f, m, a)])
    for _ in range(5):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        s1, s2 = -rng.uniform(0.1, 0.5), rng.uniform(0.6, 1.2)
        arms = np.column_stack([s1 * d, s2 * d])
        force, moment = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        t = np.array(fn(force, moment, arms))
        assert np.abs(t.sum(axis=1) - force).max() <= 1e-12
        applied = np.cross(arms[:, 0], t[:, 0]) + np.cross(arms[:, 1], t[:, 1])
        assert np.abs(applied - (moment - d * (d @ moment))).max() <= 1e-12
        assert abs(d @ t[:, 0] - s2 / (s2 - s1) * (d @ force)) <= 1e-12


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _rk4(rate, x, dt):
    """One RK4 step of ``x' = rate(x, stage)``, stages 0, 1, 1, 2 at t, t + dt/2, t + dt."""
    k1 = rate(x, 0)
    k2 = rate(x + dt / 2 * k1, 1)
    k3 = rate(x + dt / 2 * k2, 1)
    k4 = rate(x + dt * k3, 2)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _fly_payload(lib, sc, params, ee_of_t, duration, dt=5e-4, after=0.0):
    """RK4 of the payload alone with its end-effectors moved along ``ee_of_t(t)``; the
    largest distance from its desired position after ``after`` seconds."""
    dyn = lib.function("payload_dynamics")
    x = lib.function("payload_rest_state")(
        load_pose=sc.trajectory.evaluate([0.0])[0, :5], payload=params["payload"], world=[G]
    )["x_payload"]
    worst = 0.0
    for k in range(int(round(duration / dt))):
        t = k * dt
        stages = [ee_of_t(t), ee_of_t(t + dt / 2), ee_of_t(t + dt)]

        def f(xx, s):
            return dyn(
                x_payload=xx, ee_pos=s[0], ee_vel=s[1], payload=params["payload"], world=[G]
            )["x_dot"]

        x = _rk4(lambda xx, stage, st=stages: f(xx, st[stage]), x, dt)
        if t + dt > after:
            err = np.linalg.norm(x[:3] - sc.trajectory.evaluate([t + dt])[0, :3])
            worst = max(worst, err)
    return worst


def test_the_payload_follows_its_references_without_swinging(lib):
    """The payload's own dynamics (pull-only spring-damper cables), end-effectors moved
    exactly along the references through the 3x trajectory's first manoeuvre (0-5 s: up
    0.5 m in 1.7 s, then the sideways start). After the first 0.5 s (the bar starts lowered
    by its cables' static stretch, 0.033 mm below the pose the references are for) it stays
    within 10 um of its desired position along the load-aware references (measured 2.6 um:
    the cables' damping, which the references leave out); along (6) it swings by
    centimetres (measured 5.0 cm)."""
    sc = load_scenario("scenarios/load_aware/paper_3x.toml", ["payload.damping_n_s_m=0.5"])
    params = sc.param_arrays(lib.parameter_fields)
    aware = lib.function("load_aware_references")
    paper = lib.function("ee_desired_trajectory")

    def load_aware(t):
        out = aware(
            load_ref=sc.trajectory.evaluate([t], derivatives=5)[0],
            load_aware=params["load_aware"],
            world=[G],
        )
        return out["p_d"], out["v_d"]

    def vertical(t):
        out = paper(load_ref=sc.trajectory.evaluate([t])[0], load=params["load"])
        return np.column_stack([out["p_1"], out["p_2"]]), np.column_stack([out["v_1"], out["v_2"]])

    worst_aware = _fly_payload(lib, sc, params, load_aware, 5.0, after=0.5)
    worst_paper = _fly_payload(lib, sc, params, vertical, 5.0, after=0.5)
    assert worst_aware <= 1e-5
    assert worst_paper >= 0.01


def test_payload_params_and_the_references_model_agree(lib):
    """The scenario's default load-aware model is its payload's bar (mass, length, cables,
    stiffness): the same statics as ``PayloadParams.bar``'s rest state."""
    sc = load_scenario("scenarios/load_aware/paper.toml")
    params = sc.param_arrays(lib.parameter_fields)
    bar = PayloadParams.bar(
        sc.load.mass_kg, sc.load.length_m, sc.payload.radius_m, sc.load.cable_length_m,
        sc.payload.stiffness_n_m, sc.payload.damping_n_s_m,
    )  # fmt: skip
    rest = lib.function("payload_rest_state")(
        load_pose=sc.trajectory.evaluate([0.0])[0, :5], payload=params["payload"], world=[G]
    )["x_payload"]
    out = lib.function("load_aware_references")(
        load_ref=sc.trajectory.evaluate([0.0], derivatives=5)[0],
        load_aware=params["load_aware"],
        world=[G],
    )
    # the references are the points the payload's cables reach from the rest state, stretched
    r = Rotation.from_quat(np.roll(rest[6:10], -1)).as_matrix()
    for i in range(2):
        end = rest[:3] + r @ np.array(bar.attach_m[i])
        stretch = bar.mass_kg * G / 2 / bar.stiffness_n_m[i]
        above = end + (bar.cable_length_m[i] + stretch) * np.array([0, 0, 1])
        # the rest state is lowered by the stretch; the references are for the pose itself
        assert np.abs(out["p_d"][:, i] - above - [0, 0, stretch]).max() <= 1e-12


def _swing_decay(lib, sc, params, vec, duration=6.0, dt=1e-3):
    """Payload and correction filter integrated together (RK4), the end-effectors held
    exactly on the corrected references (ideal tracking), from the rest pose displaced
    5 cm sideways at rest; returns the payload's horizontal offset from its desired
    position over the last second, largest."""
    dyn, fb = lib.function("payload_dynamics"), lib.function("load_aware_feedback")
    pose = sc.trajectory.evaluate([0.0])[0, :5]
    x = lib.function("payload_rest_state")(load_pose=pose, payload=params["payload"], world=[G])[
        "x_payload"
    ]
    x[1] += 0.05
    n_f = fb.inputs[2].size
    state = np.concatenate([x, np.zeros(n_f)])
    ref = np.concatenate([pose, np.zeros(25)])  # the desired payload at rest

    def rate(s):
        out = fb(load_ref=ref, x_payload=s[:13], filter=s[13:], load_aware=vec, world=[G])
        xd = dyn(
            x_payload=s[:13], ee_pos=out["p_d"], ee_vel=out["v_d"], payload=params["payload"],
            world=[G],
        )["x_dot"]  # fmt: skip
        return np.concatenate([xd, out["filter_rate"]])

    late = []
    for k in range(int(round(duration / dt))):
        state = _rk4(lambda s, _stage: rate(s), state, dt)
        if (k + 1) * dt > duration - 1.0:
            late.append(np.linalg.norm(state[0:2] - pose[0:2]))
    return max(late)


def test_swing_feedback_damps_a_swing_under_ideal_tracking(lib):
    """The feedback law itself: end-effectors exactly on the corrected references, a bar
    released 5 cm off its path swings on with the feedforward alone (cable damping only)
    and settles with the velocity gain 2 /s: its error obeys e'' = -(g/L + k_p) e - k_v e'
    (decay exp(-k_v t / 2)). Measured over the last second of 6 s: 4.8 cm without
    feedback, 0.24 mm with it (11.7 cm with the gain's sign flipped to -0.5)."""
    sc = load_scenario("scenarios/load_aware/paper.toml", ["payload.damping_n_s_m=0.0"])
    params = sc.param_arrays(lib.parameter_fields)
    names = lib.parameter_fields("load_aware")
    off = params["load_aware"].copy()
    on = off.copy()
    on[names.index("feedback_velocity")] = 2.0
    undamped, damped = (_swing_decay(lib, sc, params, v) for v in (off, on))
    assert undamped >= 0.04  # still swinging at 4-5 cm
    assert damped <= 1e-3


def test_swing_rate_feedback_damps_a_swing_under_ideal_tracking(lib):
    """The swing-rate term alone (k = 3 /s, washout 2 rad/s): the end-effectors accelerated
    along their cables' swing rate damp the pendulum (ideal-tracking damping ratio
    k / (2 sqrt(g/L)) = 0.34) while the washout returns them to the path, which the bar
    then follows more slowly; over the last second of 6 s it is off its desired position
    by at most a quarter of the undamped swing (measured 7.7 mm against 4.8 cm), and the
    sign flipped (k = -1 /s) makes it worse than none (18 cm)."""
    sc = load_scenario("scenarios/load_aware/paper.toml", ["payload.damping_n_s_m=0.0"])
    params = sc.param_arrays(lib.parameter_fields)
    names = lib.parameter_fields("load_aware")
    off = params["load_aware"].copy()

    def with_gain(k):
        vec = off.copy()
        vec[names.index("feedback_swing_rate")] = k
        vec[names.index("feedback_swing_washout")] = 2.0
        return vec

    undamped = _swing_decay(lib, sc, params, off)
    damped = _swing_decay(lib, sc, params, with_gain(3.0))
    flipped = _swing_decay(lib, sc, params, with_gain(-1.0))
    print(f"swing-rate feedback: {damped:.2e} m (none {undamped:.2e}, flipped {flipped:.2e})")
    assert undamped >= 0.04
    assert damped <= 0.25 * undamped
    assert flipped > undamped


def test_zero_feedback_gains_leave_the_correction_filter_at_rest(lib):
    """In the closed loop (swinging plant, 2 s, every step recorded) the correction filter
    stays exactly zero without feedback gains, and moves with them."""
    from runtime.analysis.flight import run_scenario

    for gain, moves in ((0.0, False), (0.3, True)):
        sc = load_scenario(
            "scenarios/load_aware/paper.toml",
            [f"load_aware.feedback_velocity_per_s={gain}", "simulation.record_every=1"],
        )
        res, _ = run_scenario(sc, lib, 2.0)
        lo, hi = lib.manifest["state"]["blocks"][sc.kind]["reference_filter"]
        filt = res.x[:, lo:hi]
        assert (np.abs(filt).max() > 1e-9) == moves


def test_corrected_reference_rates_follow_the_correction_filter(lib):
    """With feedback, ``v`` and ``a`` are the time derivatives of ``p`` and ``v`` along the
    trajectory and the filter's own rate (payload held): central differences, h = 1e-5, on
    the 3x trajectory with a non-zero correction state."""
    sc = load_scenario(
        "scenarios/load_aware/paper_3x.toml",
        [
            "load_aware.feedback_position_per_s2=1.3",
            "load_aware.feedback_velocity_per_s=0.7",
            "load_aware.feedback_swing_rate_per_s=2.5",
        ],  # fmt: skip
    )
    params = sc.param_arrays(lib.parameter_fields)
    fb = lib.function("load_aware_feedback")
    rng = np.random.default_rng(4)
    x = lib.function("payload_rest_state")(
        load_pose=sc.trajectory.evaluate([0.0])[0, :5], payload=params["payload"], world=[G]
    )["x_payload"]
    x[0:6] += rng.normal(scale=0.03, size=6)
    h = 1e-5
    for t in (1.1, 4.3, 8.7):
        filt = rng.normal(scale=0.02, size=fb.inputs[2].size)

        def at(s, f):
            return fb(
                load_ref=sc.trajectory.evaluate([s], derivatives=5)[0], x_payload=x, filter=f,
                load_aware=params["load_aware"], world=[G],
            )  # fmt: skip

        mid = at(t, filt)
        rate = mid["filter_rate"]
        lo, hi = at(t - h, filt - h * rate), at(t + h, filt + h * rate)
        for low, high in (("p_d", "v_d"), ("v_d", "a_d")):
            fd = (hi[low] - lo[low]) / (2 * h)
            assert np.abs(fd - mid[high]).max() <= 1e-6 * (1 + np.abs(mid[high]).max())
