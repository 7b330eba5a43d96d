"""The closed-loop integrator: chunks of RK4 steps in the generated C, recorded in batches.

Python runs once per chunk of ``chunk_steps`` steps (100 by default): it copies the next
reference samples into a bound buffer, calls the C chunk, and hands every
``record_every``-th state to the generated record function, which also runs in C over a
whole batch. No Python runs per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.library import Library
from runtime.records import unpack
from runtime.trajectory import Waypoints


@dataclass
class RunResult:
    """Output of :meth:`ClosedLoop.run`."""

    t: np.ndarray
    """Recorded times [s] (T,)."""
    x: np.ndarray
    """Recorded states (T, n_x)."""
    signals: dict[str, np.ndarray]
    """Recorded signals by name (``runtime.records.unpack``)."""
    steps: int
    """Integration steps taken."""
    stopped_early: bool
    """True when a non-finite state stopped the run."""
    stop_time: float
    """Time the run ended [s]."""
    step_stats: dict | None = None
    """Lyapunov statistics over every integration step, when asked for."""


class ClosedLoop:
    """Integrate the ``paper`` or ``design`` closed loop with fixed-step RK4 in C."""

    def __init__(
        self,
        lib: Library,
        kind: str,
        params: dict[str, np.ndarray],
        trajectory: Waypoints,
        dt: float,
    ):
        self.lib, self.kind, self.dt, self.trajectory = lib, kind, float(dt), trajectory
        self.k = int(lib.manifest["chunk_steps"])
        self.layout = lib.manifest["records"][kind]
        self.chunk = lib.function(f"{kind}_chunk")
        self.step = lib.function(f"{kind}_step")
        self.record_chunk = lib.function(f"{kind}_record_chunk")
        n_x = self.chunk.inputs[0].size
        self.n_x = n_x
        self._x0 = np.zeros(n_x)
        self._t = np.zeros((1, self.k), order="F")
        self._dt = np.array([self.dt])
        self._refs = np.zeros((20, 3 * self.k), order="F")
        self._xs = np.zeros((n_x, self.k), order="F")
        fixed = [
            np.asfortranarray(np.asarray(params[p.name], dtype=float))
            for p in self.chunk.inputs[4:]
        ]
        self._fixed = fixed
        self._chunk_call = self.chunk.bind(
            [self._x0, self._t, self._dt, self._refs, *fixed], [self._xs]
        )
        # single steps for a horizon that is not a whole number of chunks
        self._x1 = np.zeros(n_x)
        self._t1 = np.zeros(1)
        self._refs1 = np.zeros((20, 3), order="F")
        self._x1_next = np.zeros(n_x)
        self._step_call = self.step.bind(
            [self._x1, self._t1, self._dt, self._refs1, *fixed], [self._x1_next]
        )
        rec_fixed = [
            np.asfortranarray(np.asarray(params[p.name], dtype=float))
            for p in self.record_chunk.inputs[3:]
        ]
        self._rx = np.zeros((n_x, self.k), order="F")
        self._rref = np.zeros((20, self.k), order="F")
        self._rt = np.zeros((1, self.k), order="F")
        n_rec = self.record_chunk.outputs[0].shape[0]
        self._rout = np.zeros((n_rec, self.k), order="F")
        self._record_call = self.record_chunk.bind(
            [self._rx, self._rref, self._rt, *rec_fixed], [self._rout]
        )

    def _records(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Record rows for states ``x`` (T, n_x) at times ``t``, in batches of ``k``."""
        out = np.zeros((t.size, self._rout.shape[0]))
        refs = self.trajectory.evaluate(t)
        for start in range(0, t.size, self.k):
            n = min(self.k, t.size - start)
            self._rx[:, :n] = x[start : start + n].T
            self._rref[:, :n] = refs[start : start + n].T
            self._rt[0, :n] = t[start : start + n]
            if n < self.k:  # pad a last partial batch with copies; their rows are dropped
                self._rx[:, n:] = self._rx[:, n - 1 : n]
                self._rref[:, n:] = self._rref[:, n - 1 : n]
                self._rt[0, n:] = self._rt[0, n - 1]
            self._record_call()
            out[start : start + n] = self._rout[:, :n].T
        return out

    def run(
        self, x0: np.ndarray, duration: float, record_every: int = 1, stats_every_step: bool = False
    ) -> RunResult:
        """Integrate from ``x0`` for ``duration`` seconds; record every ``record_every`` steps.

        With ``stats_every_step`` the record function also runs over every state of every
        chunk (in C, a chunk at a time) and ``step_stats`` holds the worst ``V_dot``,
        ``V_dot / (1 + V)`` and the count of steps with ``V_dot > 0``.
        Stops at the first chunk that produces a non-finite state, keeping what was
        computed before it.
        """
        n_steps = int(round(duration / self.dt))
        half = self.trajectory.evaluate(np.arange(2 * n_steps + 1) * (self.dt / 2))
        n_rec = n_steps // record_every + 1
        xs = np.zeros((n_rec, self.n_x))
        xs[0] = x0
        x = np.array(x0, dtype=float)
        done, stopped = 0, False
        k = self.k
        stats = {"max_vdot": -np.inf, "max_vdot_ratio": -np.inf, "positive_steps": 0, "steps": 0}
        if stats_every_step:
            self._accumulate(stats, np.zeros(1), x[None, :])
        while done < n_steps:
            if n_steps - done >= k:
                ks = done + np.arange(k)
                self._x0[:] = x
                self._t[0, :] = ks * self.dt
                idx = np.stack([2 * ks, 2 * ks + 1, 2 * ks + 2], axis=1).ravel()
                self._refs[:, :] = half[idx].T
                self._chunk_call()
                block = self._xs
                m = k
            else:
                self._x1[:] = x
                self._t1[0] = done * self.dt
                self._refs1[:, :] = half[[2 * done, 2 * done + 1, 2 * done + 2]].T
                self._step_call()
                block = self._x1_next[:, None]
                m = 1
            if not np.all(np.isfinite(block)):
                stopped = True
                break
            if stats_every_step:
                self._accumulate(stats, (done + 1 + np.arange(m)) * self.dt, block.T)
            steps = done + 1 + np.arange(m)
            keep = steps % record_every == 0
            xs[steps[keep] // record_every] = block[:, keep].T
            x = block[:, m - 1].copy()
            done += m
        n_kept = done // record_every + 1
        xs = xs[:n_kept]
        t = np.arange(n_kept) * record_every * self.dt
        signals = unpack(self.layout, self._records(t, xs))
        return RunResult(
            t, xs, signals, done, stopped, done * self.dt, stats if stats_every_step else None
        )

    def _accumulate(self, stats: dict, t: np.ndarray, x: np.ndarray) -> None:
        sig = unpack(self.layout, self._records(t, x))
        v, v_dot = sig["V"], sig["Vdot"]
        stats["max_vdot"] = max(stats["max_vdot"], float(v_dot.max()))
        stats["max_vdot_ratio"] = max(stats["max_vdot_ratio"], float((v_dot / (1 + v)).max()))
        stats["positive_steps"] += int((v_dot > 0).any(axis=1).sum())
        stats["steps"] += int(v.shape[0])
