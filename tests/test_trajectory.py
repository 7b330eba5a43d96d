"""The load reference: minimum-jerk waypoints, their derivatives and the rest at the end."""

import numpy as np

from runtime.trajectory import Waypoints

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


def test_derivatives_match_central_differences():
    """Velocity, acceleration and jerk against differences of the level below (h = 1e-5)."""
    t = np.linspace(0.1, 34.9, 400)
    t = t[np.min(np.abs(t[:, None] - TRAJ.times_s[None, :]), axis=1) > 1e-3]  # off the knots
    h = 1e-5
    hi, lo, mid = TRAJ.evaluate(t + h), TRAJ.evaluate(t - h), TRAJ.evaluate(t)
    for k in range(3):
        fd = (hi[:, 5 * k : 5 * k + 5] - lo[:, 5 * k : 5 * k + 5]) / (2 * h)
        scale = 1 + np.abs(mid[:, 5 * k + 5 : 5 * k + 10]).max()
        assert np.abs(fd - mid[:, 5 * k + 5 : 5 * k + 10]).max() <= 1e-5 * scale


def test_waypoints_are_hit_at_rest_and_held_after_the_end():
    out = TRAJ.evaluate(np.concatenate([TRAJ.times_s, [40.0, 100.0]]))
    assert np.abs(out[:4, 0:5] - TRAJ.poses).max() <= 1e-12
    assert np.abs(out[:, 5:15]).max() <= 1e-12  # velocity and acceleration vanish there
    assert np.all(out[4:, 0:5] == TRAJ.poses[-1]) and np.all(out[4:, 5:] == 0)


def test_sorted_and_unsorted_times_give_the_same_values():
    """The sorted fast path (segment by segment) equals the general per-sample path."""
    t = np.linspace(-1.0, 40.0, 4001)
    perm = np.random.default_rng(5).permutation(t.size)
    assert np.array_equal(TRAJ.evaluate(t)[perm], TRAJ.evaluate(t[perm]))
