"""The load reference: minimum-jerk waypoints, their derivatives and the rest at the end."""

import dataclasses

import numpy as np
import pytest

from runtime.core.trajectory import PROFILES, Waypoints

TRAJ = Waypoints(
    np.array([0.0, 5.0, 20.0, 35.0]),
    np.array(
        [
            [0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.5, 0.1, 0.0],
            [3.0, 1.0, 1.5, 0.5, 0.2],
            [6.0, 1.0, 1.0, 0.5, 0.0],
        ]
    ),
)


@pytest.fixture(params=PROFILES)
def traj(request):
    return dataclasses.replace(TRAJ, profile=request.param)


def test_derivatives_match_central_differences(traj):
    """Rate, acceleration, jerk, snap and crackle against differences of the level below
    (h = 1e-5); the first three derivatives are the default's, to the bit."""
    t = np.linspace(0.1, 34.9, 400)
    t = t[np.min(np.abs(t[:, None] - TRAJ.times_s[None, :]), axis=1) > 1e-3]  # off the knots
    h = 1e-5
    hi, lo, mid = (traj.evaluate(s, derivatives=5) for s in (t + h, t - h, t))
    assert np.array_equal(mid[:, :20], traj.evaluate(t))
    for k in range(5):
        fd = (hi[:, 5 * k : 5 * k + 5] - lo[:, 5 * k : 5 * k + 5]) / (2 * h)
        scale = 1 + np.abs(mid[:, 5 * k + 5 : 5 * k + 10]).max()
        assert np.abs(fd - mid[:, 5 * k + 5 : 5 * k + 10]).max() <= 1e-5 * scale


def test_waypoints_are_hit_at_rest_and_held_after_the_end(traj):
    out = traj.evaluate(np.concatenate([TRAJ.times_s, [40.0, 100.0]]), derivatives=5)
    assert np.abs(out[:4, 0:5] - TRAJ.poses).max() <= 1e-12
    assert np.abs(out[:, 5:15]).max() <= 1e-12  # velocity and acceleration vanish there
    assert np.all(out[4:, 0:5] == TRAJ.poses[-1]) and np.all(out[4:, 5:] == 0)


def test_sorted_and_unsorted_times_give_the_same_values(traj):
    """The sorted fast path (segment by segment) equals the general per-sample path."""
    t = np.linspace(-1.0, 40.0, 4001)
    perm = np.random.default_rng(5).permutation(t.size)
    for n in (0, 3, 5):
        assert np.array_equal(
            traj.evaluate(t, derivatives=n)[perm], traj.evaluate(t[perm], derivatives=n)
        )


def test_minimum_crackle_jerk_and_snap_are_continuous_at_the_waypoints():
    """Across each interior waypoint (1e-4 s either side): the minimum-jerk jerk and snap
    jump (by 60 delta / T^3 and 360 delta / T^4 on each side); the minimum-crackle ones
    change by less than 1 % of that (they vanish at the waypoint and grow with the crackle)."""
    eps = 1e-4
    smooth_traj = dataclasses.replace(TRAJ, profile="minimum_crackle")
    for t in TRAJ.times_s[1:-1]:
        for cols in (slice(15, 20), slice(20, 25)):
            jump = np.subtract(*TRAJ.evaluate([t + eps, t - eps], derivatives=4)[:, cols])
            smooth = np.subtract(*smooth_traj.evaluate([t + eps, t - eps], derivatives=4)[:, cols])
            assert np.abs(jump).max() > 1e-3
            assert np.abs(smooth).max() <= 1e-2 * np.abs(jump).max()


def test_a_table_is_built_once_and_its_waypoints_cannot_be_written():
    """The scenario reader keeps the Waypoints of a trajectory table it has built (a
    campaign's runs share one); a table that differs in its pace or its profile is its own."""
    from pathlib import Path

    from runtime.scenario.read import _trajectory

    table = {"times_s": [0.0, 2.0, 5.0], "poses": [[0, 0, 1, 0, 0], [1, 0, 1, 0, 0.1],
                                                   [1, 2, 1.5, 0.1, 0]]}  # fmt: skip
    file = Path("trajectory.toml")
    first, pace = _trajectory(file, table)
    assert _trajectory(file, dict(table))[0] is first and pace == 1.0
    fast, pace = _trajectory(file, table | {"pace": 2.0})
    assert pace == 2.0 and fast.end_s == first.end_s / 2
    smooth, _ = _trajectory(file, table | {"profile": "minimum_crackle"})
    assert smooth.profile == "minimum_crackle" and first.profile == "minimum_jerk"
    for array in (first.times_s, first.poses):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
