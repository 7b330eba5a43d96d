"""What the swing feedback measures of the payload (``symbolic/load_measurement.py``).

Against what the code does not contain: the payload's attachment points from its state
through SciPy's rotations, the cable directions' rates from central differences along a
recorded swinging run, and the first-order lag's own equation checked by differencing its
recorded states. Every run is the 3x load-aware scenario with the swing feedback acting,
so that the payload swings and the cables move.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from runtime.analysis.flight import run_scenario
from runtime.scenario import load_scenario

SCENARIO = "scenarios/load_aware/paper_3x.toml"
FEEDBACK = [
    "load_aware.feedback_velocity_per_s=1.0",
    "load_aware.feedback_swing_rate_per_s=2.0",
    "load_aware.feedback_swing_washout_rad_s=4.0",
    "simulation.record_every=1",
]
DT = 1e-3


def _run(lib, extra, duration=2.5):
    sc = load_scenario(SCENARIO, [*FEEDBACK, *extra])
    res, _ = run_scenario(sc, lib, duration)
    return sc, sc.param_arrays(lib.parameter_fields), res


@pytest.fixture(scope="module")
def swinging(lib):
    """A recorded run (markers, no noise, no delay) and its parameters."""
    return _run(lib, [])


def _measure(lib, sc, params, x, noise=None):
    f = lib.function(f"{sc.kind}_measurement")
    shape = next(p.shape for p in f.inputs if p.name == "cable_noise")
    noise = np.zeros(shape) if noise is None else noise
    y = f(x=x, cable_noise=noise, **{k: params[k] for k in ("arm", "world", "load_aware")})["y"]
    y = np.asarray(y).reshape(shape[1], 6)  # per cable: position, velocity
    return y[:, :3], y[:, 3:]


def _attachments(lib, sc, x):
    """The bar's ends (attachment points) and their velocities, from SciPy's rotation."""
    lo, _ = lib.manifest["state"]["blocks"][sc.kind]["payload"]
    p, v, quat, omega = (
        x[lo : lo + 3],
        x[lo + 3 : lo + 6],
        x[lo + 6 : lo + 10],
        x[lo + 10 : lo + 13],
    )
    rot = Rotation.from_quat([quat[1], quat[2], quat[3], quat[0]]).as_matrix()
    half = 0.5 * sc.load.length_m
    ends = [np.array([-half, 0.0, 0.0]), np.array([half, 0.0, 0.0])]
    return (
        np.array([p + rot @ r for r in ends]),
        np.array([v + rot @ np.cross(omega, r) for r in ends]),
    )


def _end_effectors(lib, params, x):
    kin, n = lib.function("ee_kinematics"), len(lib.manifest["state"]["agent"])
    return np.array(
        [kin(q=x[n * i : n * i + 9], arm=params["arm"][:, i])["ee"] for i in range(2)]
    ).reshape(2, 3)


def test_markers_read_the_attachment_points_plus_their_errors(lib, swinging):
    """Markers: the bar's ends and their velocities (SciPy rotations), to 1e-12, mid-swing;
    a given error adds to them exactly."""
    sc, params, res = swinging
    rng = np.random.default_rng(3)
    for k in (400, 1300, 2400):
        x = res.x[k]
        pos, vel = _measure(lib, sc, params, x)
        ends, ends_vel = _attachments(lib, sc, x)
        assert np.abs(pos - ends).max() <= 1e-12
        assert np.abs(vel - ends_vel).max() <= 1e-12
        noise = rng.normal(scale=0.01, size=(6, 2))
        pos_n, vel_n = _measure(lib, sc, params, x, noise)
        assert np.abs(pos_n - pos - noise[:3].T).max() <= 1e-12
        assert np.abs(vel_n - vel - noise[3:].T).max() <= 1e-12


def test_cable_directions_rebuild_the_attachment_points(lib):
    """Cables, along the recorded run: each point lies along its true cable direction at
    the stretched length L + m g / (2 k) from the end-effector (1e-12), and its velocity is
    the end-effector's plus that length times the direction's rate, both taken by central
    differences over 1 ms (second-order error: measured 3e-7 m/s, bound 1e-5 m/s; the
    cables turn at 0.07-0.1 rad/s, so a wrong sign of the rate would miss by 0.07 m/s)."""
    sc, params, res = _run(lib, ['load_measurement.source="cables"'])
    names = lib.parameter_fields("load_aware")
    vec = params["load_aware"]
    length = np.array([vec[names.index(f"cable_length_{i}")] for i in (1, 2)])
    stiffness = np.array([vec[names.index(f"stiffness_{i}")] for i in (1, 2)])
    stretched = length + vec[names.index("mass")] * 9.81 / 2 / stiffness
    worst_rate = 0.0
    for k in (500, 1500, 2300):
        xs = res.x[k - 1 : k + 2]
        ee = [_end_effectors(lib, params, x) for x in xs]
        ends = [_attachments(lib, sc, x)[0] for x in xs]
        dirs = [
            (a - e) / np.linalg.norm(a - e, axis=1, keepdims=True)
            for a, e in zip(ends, ee, strict=True)
        ]
        pos, vel = _measure(lib, sc, params, xs[1])
        assert np.abs(pos - ee[1] - stretched[:, None] * dirs[1]).max() <= 1e-12
        ee_rate = (ee[2] - ee[0]) / (2 * DT)
        dir_rate = (dirs[2] - dirs[0]) / (2 * DT)
        expected = ee_rate + stretched[:, None] * dir_rate
        assert np.abs(vel - expected).max() <= 1e-5
        worst_rate = max(worst_rate, np.abs(dir_rate).max())
    assert worst_rate > 0.05  # the cables do move [rad/s]


def test_cable_direction_errors_rotate_the_direction_and_add_to_its_rate(lib, swinging):
    """A direction error of 2 mrad moves the measured point by the stretched length times
    the error's part normal to the cable (first order: within 1 %); a rate error adds that
    length times itself to the velocity, exactly."""
    sc, params, res = swinging
    cables = ['load_measurement.source="cables"']
    sc_c = load_scenario(SCENARIO, [*FEEDBACK, *cables])
    params_c = sc_c.param_arrays(lib.parameter_fields)
    x = res.x[1800]
    rng = np.random.default_rng(11)
    direction = rng.normal(scale=2e-3, size=(3, 2))
    rate = rng.normal(scale=0.05, size=(3, 2))
    base_pos, base_vel = _measure(lib, sc_c, params_c, x)
    pos, _ = _measure(lib, sc_c, params_c, x, np.vstack([direction, np.zeros((3, 2))]))
    _, vel = _measure(lib, sc_c, params_c, x, np.vstack([np.zeros((3, 2)), rate]))
    ee = _end_effectors(lib, params_c, x)
    for i in range(2):
        span = base_pos[i] - ee[i]
        q = span / np.linalg.norm(span)
        normal = direction[:, i] - q * (q @ direction[:, i])
        moved = pos[i] - base_pos[i]
        expected = np.linalg.norm(span) * normal
        assert np.linalg.norm(moved - expected) <= 0.01 * np.linalg.norm(expected)
        assert np.abs(vel[i] - base_vel[i] - np.linalg.norm(span) * rate[:, i]).max() <= 1e-12


def test_the_delay_is_a_first_order_lag_of_the_reading(lib):
    """With delay_s = 0.05 the lag states obey m' = (y - m) / tau along the run: central
    differences of the recorded states (1 ms) against the reading of the recorded states
    (bound 1e-4 of the rate's scale); they start at the reading and the feedback reads
    them (recorded, 1e-12); without a delay they never move and it reads the reading."""
    sc, params, res = _run(lib, ["load_measurement.delay_s=0.05"])
    lo, hi = lib.manifest["state"]["blocks"][sc.kind]["measurement_lag"]
    lag = res.x[:, lo:hi]
    pos0, vel0 = _measure(lib, sc, params, res.x[0])
    assert np.abs(lag[0] - np.hstack([pos0, vel0]).ravel()).max() <= 1e-12
    rates = []
    for k in range(200, 2400, 100):
        pos, vel = _measure(lib, sc, params, res.x[k])
        expected = (np.hstack([pos, vel]).ravel() - lag[k]) / 0.05
        fd = (lag[k + 1] - lag[k - 1]) / (2 * DT)
        rates.append((np.abs(fd - expected).max(), np.abs(expected).max()))
    err, scale = np.array(rates).T
    assert scale.max() > 0.1  # the reading does move away from its lag
    assert err.max() <= 1e-4 * scale.max()
    # the feedback reads the lag (recorded), not the reading itself
    read = np.concatenate([res.signals["attach_pos_read"], res.signals["attach_vel_read"]], 2)
    assert np.abs(read - lag.reshape(-1, 2, 6)).max() <= 1e-12  # (T, cable, [p, v])
    sc0, params0, still = _run(lib, [], duration=0.5)
    assert np.abs(still.x[:, lo:hi] - still.x[0, lo:hi]).max() == 0.0
    pos, vel = _measure(lib, sc0, params0, still.x[-1])
    assert np.abs(still.signals["attach_pos_read"][-1] - pos).max() <= 1e-12
    assert np.abs(still.signals["attach_vel_read"][-1] - vel).max() <= 1e-12


def test_feedback_from_noisy_late_cable_directions_meets_its_criterion(lib):
    """``scenarios/load_aware/feedback_cables.toml`` (60 s, the tuned controller): its
    criterion holds, and the feedback reading noisy, late cable directions still halves
    the residual swing of the same file without feedback (measured 0.13 against 0.50 cm
    RMS after the settle time)."""
    from runtime.analysis.metrics import apply_stop_conditions, compute_metrics

    path = "scenarios/load_aware/feedback_cables.toml"
    off = [f"load_aware.{k}=0.0" for k in ("feedback_velocity_per_s", "feedback_swing_rate_per_s",
                                           "feedback_position_per_s2")]  # fmt: skip
    swing = {}
    for label, extra in (("on", []), ("off", off)):
        sc = load_scenario(path, extra)
        res, wall = run_scenario(sc, lib)
        res, stop, flags = apply_stop_conditions(sc, res)
        m = compute_metrics(sc, res, wall, stop, flags, lib.manifest["state"]["agent"])
        assert m["status"] == "completed"
        assert m["criterion"]["passed"]
        swing[label] = m["swing"]["residual_rms_after_settle_m"]
    print(f"residual swing RMS with feedback {swing['on']:.4f} m, without {swing['off']:.4f} m")
    assert swing["on"] <= 0.5 * swing["off"]
