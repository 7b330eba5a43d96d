"""Desired load trajectories: rest-to-rest minimum-jerk segments through waypoints.

Each segment uses ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, which starts and ends
with zero velocity and acceleration, so the whole path is twice continuously
differentiable (the paper asks for "second-order differentiable"); its jerk is
piecewise continuous, which the Lyapunov-rate record needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Waypoints:
    """Times [s] (increasing, first 0) and load poses ``[x, y, z, alpha, beta]`` [m, rad]."""

    times_s: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        t = np.asarray(self.times_s, dtype=float)
        p = np.asarray(self.poses, dtype=float)
        if t.ndim != 1 or p.shape != (t.size, 5):
            raise ValueError("waypoints need times (n,) and poses (n, 5)")
        if t.size < 1 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError("waypoint times must start at 0 and increase strictly")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "poses", p)
        # per segment, the (4, 20) block-diagonal matrix that maps the four profiles (pose,
        # rate, acceleration, jerk) to the 20 reference entries
        blocks = np.array([np.kron(np.eye(4), d) for d in np.diff(p, axis=0)])
        object.__setattr__(self, "_blocks", blocks.reshape(-1, 4, 20))

    @property
    def end_s(self) -> float:
        """Time of the last waypoint [s]; the load rests there afterwards."""
        return float(self.times_s[-1])

    def evaluate(self, t, out: np.ndarray | None = None) -> np.ndarray:
        """Pose and its first three derivatives at times ``t``: array (len(t), 20).

        Writes into ``out`` (len(t), 20) when given (a view is fine, e.g. the transpose of
        a Fortran-ordered (20, len(t)) buffer) and returns it.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, 20)) if out is None else out
        times = self.times_s
        if times.size == 1:
            out[:, 0:5] = self.poses[0]
            out[:, 5:] = 0.0
            return out
        if t.size > 1 and np.all(t[1:] >= t[:-1]):
            # sorted times (the simulation's case): segment by segment on contiguous runs,
            # without gathering the waypoints per sample; segment i >= 1 starts at the first
            # t >= times[i] (the first takes earlier times, the last later ones)
            bounds = np.concatenate([[0], np.searchsorted(t, times[1:-1], side="left"), [t.size]])
            for i in range(times.size - 1):
                if bounds[i + 1] > bounds[i]:
                    self._fill(out, t, i, slice(bounds[i], bounds[i + 1]))
        else:
            seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
            self._fill(out, t, seg, slice(None))
        return out

    def _fill(self, out: np.ndarray, t: np.ndarray, seg, rows: slice) -> None:
        """Rows ``rows`` of ``evaluate``'s output on segment ``seg`` (an index, or per row)."""
        times, poses = self.times_s, self.poses
        t = t[rows]
        one = np.isscalar(seg) or np.ndim(seg) == 0
        seg = seg if one else seg[rows]
        t0 = times[seg]
        dur = times[seg + 1] - t0
        tau = np.clip((t - t0) / dur, 0.0, 1.0)
        profiles = np.empty((tau.size, 4))
        s, ds, dds, ddds = profiles.T
        s[:] = tau**3 * (10 - 15 * tau + 6 * tau**2)
        ds[:] = 30 * tau**2 * (1 - tau) ** 2 / dur
        dds[:] = 60 * tau * (1 - tau) * (1 - 2 * tau) / dur**2
        # t < 0 clips to tau = 0 of the first segment, t past the end to tau = 1 of the last:
        # the rest poses, with zero rates. Only the jerk needs a mask (it is 60 at tau = 1).
        ddds[:] = np.where(tau < 1, 60 * (1 - 6 * tau + 6 * tau**2) / dur**3, 0.0)
        start, delta = poses[seg], poses[seg + 1] - poses[seg]
        block = out[rows]
        if one:
            # one segment (the simulation's case): the profiles times the segment's block
            # matrix of ``delta`` in one product, whose other terms are exact zeros, so the
            # bits are those of the products below; then the start pose, column by column
            # (a strided 2-D add costs three times more, measured)
            np.matmul(profiles, self._blocks[seg], out=block)
            for j in range(5):
                column = block[:, j]
                column += start[j]
            return
        np.multiply(s[:, None], delta, out=block[:, 0:5])
        block[:, 0:5] += start
        np.multiply(ds[:, None], delta, out=block[:, 5:10])
        np.multiply(dds[:, None], delta, out=block[:, 10:15])
        np.multiply(ddds[:, None], delta, out=block[:, 15:20])
