"""Desired load trajectories: rest-to-rest segments through waypoints.

``minimum_jerk`` (the default): each segment uses ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``,
which starts and ends with zero velocity and acceleration, so the whole path is twice
continuously differentiable (the paper asks for "second-order differentiable"); its jerk
jumps at the waypoints, which the paper's controller does not see (its references need the
acceleration, the Lyapunov-rate record the jerk).

``minimum_crackle`` (beyond the paper): the ninth-degree
``s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9``, zero velocity,
acceleration, jerk and snap at both ends: four times continuously differentiable. The
load-aware references point the cables along the payload's acceleration, so their
velocity follows its jerk and their acceleration (which drives the loop) its snap: on
minimum-jerk waypoints both jump at every waypoint, on minimum-crackle ones they are
continuous, and only the references' jerk (read by the Lyapunov-rate record) jumps, with
the crackle. They read two more derivatives, snap and crackle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.core import layout

#: Derivatives of the pose that ``evaluate`` can give.
MAX_DERIVATIVES = 5
#: One pose: the load's position and attitude (the manifest's ``load_pose`` layout).
POSE = layout.size("load_pose")
#: Timing laws of a segment.
PROFILES = ("minimum_jerk", "minimum_crackle")


@dataclass(frozen=True)
class Waypoints:
    """Times [s] (increasing, first 0) and load poses ``[x, y, z, alpha, beta]`` [m, rad].

    ``profile``: the timing law of every segment (``PROFILES``, module docstring).
    """

    times_s: np.ndarray
    poses: np.ndarray
    profile: str = "minimum_jerk"

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {self.profile!r}")
        t = np.asarray(self.times_s, dtype=float)
        p = np.asarray(self.poses, dtype=float)
        if t.ndim != 1 or p.shape != (t.size, POSE):
            raise ValueError("waypoints need times (n,) and poses (n, 5)")
        if t.size < 1 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError("waypoint times must start at 0 and increase strictly")
        # read-only: one Waypoints is shared by the scenarios built from the same table
        t, p = t.copy(), p.copy()
        t.flags.writeable = p.flags.writeable = False
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "poses", p)
        # per number n of profiles (pose, rate, acceleration, ...) and segment, the (n, 5 n)
        # block-diagonal matrix that maps them to the reference entries
        deltas = np.diff(p, axis=0)
        blocks = {
            n: np.array([np.kron(np.eye(n), d) for d in deltas]).reshape(-1, n, POSE * n)
            for n in range(1, MAX_DERIVATIVES + 2)
        }
        object.__setattr__(self, "_blocks", blocks)

    @property
    def end_s(self) -> float:
        """Time of the last waypoint [s]; the load rests there afterwards."""
        return float(self.times_s[-1])

    def evaluate(self, t, out: np.ndarray | None = None, derivatives: int = 3) -> np.ndarray:
        """Pose and its first ``derivatives`` time derivatives at times ``t``.

        Returns an array (len(t), 5 (derivatives + 1)): pose, rate, acceleration, jerk, ...
        Writes into ``out`` when given (a view is fine, e.g. the transpose of a
        Fortran-ordered (rows, len(t)) buffer), whose width then sets ``derivatives``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if out is not None:
            derivatives = out.shape[1] // POSE - 1
        if not 0 <= derivatives <= MAX_DERIVATIVES:
            raise ValueError(f"derivatives must be 0 ... {MAX_DERIVATIVES}, got {derivatives}")
        out = np.zeros((t.size, POSE * (derivatives + 1))) if out is None else out
        times = self.times_s
        if times.size == 1:
            out[:, :POSE] = self.poses[0]
            out[:, POSE:] = 0.0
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
        n = out.shape[1] // POSE
        profiles = np.empty((tau.size, n))
        p = profiles.T
        # t < 0 clips to tau = 0 of the first segment, t past the end to tau = 1 of the last:
        # the rest poses, with zero rates. A derivative that is not zero at tau = 1 needs a
        # mask: the minimum-jerk jerk (60 there) and above, the minimum-crackle crackle.
        inside = tau < 1
        if self.profile == "minimum_jerk":
            p[0] = tau**3 * (10 - 15 * tau + 6 * tau**2)
            if n > 1:
                p[1] = 30 * tau**2 * (1 - tau) ** 2 / dur
            if n > 2:
                p[2] = 60 * tau * (1 - tau) * (1 - 2 * tau) / dur**2
            if n > 3:
                p[3] = np.where(inside, 60 * (1 - 6 * tau + 6 * tau**2) / dur**3, 0.0)
            if n > 4:
                p[4] = np.where(inside, 360 * (2 * tau - 1) / dur**4, 0.0)
            if n > 5:
                p[5] = np.where(inside, 720 / dur**5, 0.0)
        else:  # minimum_crackle, with w = tau (1 - tau)
            w = tau * (1 - tau)
            p[0] = tau**5 * (126 - 420 * tau + 540 * tau**2 - 315 * tau**3 + 70 * tau**4)
            if n > 1:
                p[1] = 630 * w**4 / dur
            if n > 2:
                p[2] = 2520 * w**3 * (1 - 2 * tau) / dur**2
            if n > 3:
                p[3] = 2520 * w**2 * (3 - 14 * w) / dur**3
            if n > 4:
                p[4] = 15120 * w * (1 - 7 * w) * (1 - 2 * tau) / dur**4
            if n > 5:
                p[5] = np.where(inside, 15120 * (1 - 20 * w + 70 * w**2) / dur**5, 0.0)
        start, delta = poses[seg], poses[seg + 1] - poses[seg]
        block = out[rows]
        if one:
            # one segment (the simulation's case): the profiles times the segment's block
            # matrix of ``delta`` in one product, whose other terms are exact zeros, so the
            # bits are those of the products below; then the start pose, column by column
            # (a strided 2-D add costs three times more, measured)
            np.matmul(profiles, self._blocks[n][seg], out=block)
            for j in range(POSE):
                column = block[:, j]
                column += start[j]
            return
        for k in range(n):
            np.multiply(p[k][:, None], delta, out=block[:, POSE * k : POSE * (k + 1)])
        block[:, :POSE] += start
