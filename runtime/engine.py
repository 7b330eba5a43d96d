"""The closed-loop integrator: chunks of RK4 steps in the generated C, recorded in batches.

Python runs once per chunk of ``chunk_steps`` steps (1000 by default): it copies the next
reference and wind samples into bound buffers, calls the C chunk, and hands every
``record_every``-th state to the generated record function, which also runs in C over a
whole batch. No Python runs per step.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from runtime.library import Function, Library
from runtime.records import unpack
from runtime.trajectory import Waypoints
from runtime.wind import WindParams, stacked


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


def _bind(fn: Function, buffers: dict[str, np.ndarray], params: dict[str, np.ndarray], out: list):
    """Bind ``fn``'s inputs by name: per-call buffers first, then fixed parameters."""
    ins = []
    for port in fn.inputs:
        if port.name in buffers:
            ins.append(buffers[port.name])
        else:
            ins.append(
                np.asfortranarray(np.asarray(params[port.name], dtype=float)).reshape(
                    port.shape, order="F"
                )
            )
            if port.shape[1] == 1:
                ins[-1] = ins[-1].reshape(-1)
    return fn.bind(ins, out)


class ClosedLoop:
    """Integrate the ``paper`` or ``design`` closed loop with fixed-step RK4 in C.

    ``zoh=True`` samples the controllers every ``manifest['zoh_substeps']`` steps and holds
    their inputs in between (``paper_zoh_chunk``); otherwise they run continuously.
    ``noise`` (n_steps, 18) is the measurement error of each (macro) step, held over it.
    """

    def __init__(
        self,
        lib: Library,
        kind: str,
        params: dict[str, np.ndarray],
        trajectory: Waypoints,
        dt: float,
        winds: list[WindParams] | None = None,
        zoh: bool = False,
    ):
        self.lib, self.kind, self.dt, self.trajectory = lib, kind, float(dt), trajectory
        self.winds = winds or [WindParams(), WindParams()]
        self.sub = int(lib.manifest["zoh_substeps"]) if zoh else 1
        name = f"{kind}_zoh" if zoh else kind
        record = lib.function(f"{kind}_record_chunk")
        self.layout = lib.manifest["records"][kind]
        self.k_rec = record.inputs[1].shape[1]
        self._loops = {True: self._bind_loop(lib, name, zoh, params)}
        # exact measurement: the noiseless functions share work between plant and controller
        exact = f"{kind}_noiseless"
        quiet = not zoh and f"{exact}_chunk" in lib.function_names
        self._loops[False] = (
            self._bind_loop(lib, exact, zoh, params) if quiet else self._loops[True]
        )
        self.k = self._loops[True]["k"]
        n_x = self.n_x
        kr = self.k_rec
        self._r = {
            "x": np.zeros((n_x, kr), order="F"),
            "load_ref": np.zeros((20, kr), order="F"),
            "t": np.zeros((1, kr), order="F"),
            "wind": np.zeros((6, kr), order="F"),
            "wind_rate": np.zeros((6, kr), order="F"),
            "noise": np.zeros((18, kr), order="F"),
        }
        self._rout = np.zeros((record.outputs[0].shape[0], kr), order="F")
        self._record_call = _bind(record, self._r, params, [self._rout])

    def _bind_loop(self, lib: Library, name: str, zoh: bool, params: dict) -> dict:
        """Buffers bound to a chunk function and to its single step (for a last partial chunk)."""
        chunk = lib.function(f"{name}_chunk")
        step = lib.function(f"{name}_period" if zoh else f"{name}_step")
        k = chunk.inputs[1].shape[1]  # macro steps per chunk
        n_x = self.n_x = chunk.inputs[0].size
        n_stage = 2 * self.sub + 1
        dt_buf = np.array([self.dt])
        c = {
            "x0": np.zeros(n_x),
            "t": np.zeros((1, k), order="F"),
            "dt": dt_buf,
            "load_ref_stages": np.zeros((20, n_stage * k), order="F"),
            "wind_stages": np.zeros((6, n_stage * k), order="F"),
            "noise": np.zeros((18, k), order="F"),
        }
        xs = np.zeros((n_x, k), order="F")
        st = {
            "x": np.zeros(n_x),
            "t": np.zeros(1),
            "dt": dt_buf,
            "load_ref_stages": np.zeros((20, n_stage), order="F"),
            "wind_stages": np.zeros((6, n_stage), order="F"),
            "noise": np.zeros(18),
        }
        x_next = np.zeros(n_x)
        return {
            "k": k,
            "c": c,
            "xs": xs,
            "chunk": _bind(chunk, c, params, [xs]),
            "s": st,
            "x_next": x_next,
            "step": _bind(step, st, params, [x_next]),
        }

    def _records(self, t: np.ndarray, x: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Record rows for states ``x`` (T, n_x) at times ``t``, in batches."""
        out = np.zeros((t.size, self._rout.shape[0]))
        refs = self.trajectory.evaluate(t)
        wind, rate = stacked(self.winds, t)
        noise = np.zeros((t.size, 18)) if noise is None else noise
        r, kr = self._r, self.k_rec
        for start in range(0, t.size, kr):
            n = min(kr, t.size - start)
            sl = slice(start, start + n)
            r["x"][:, :n] = x[sl].T
            r["load_ref"][:, :n] = refs[sl].T
            r["t"][0, :n] = t[sl]
            r["wind"][:, :n] = wind[sl].T
            r["wind_rate"][:, :n] = rate[sl].T
            r["noise"][:, :n] = noise[sl].T
            if n < kr:  # pad a last partial batch with copies; their rows are dropped
                for buf in r.values():
                    buf[:, n:] = buf[:, n - 1 : n]
            self._record_call()
            out[sl] = self._rout[:, :n].T
        return out

    def run(
        self,
        x0: np.ndarray,
        duration: float,
        record_every: int = 1,
        stats_every_step: bool = False,
        noise: np.ndarray | None = None,
    ) -> RunResult:
        """Integrate from ``x0`` for ``duration`` seconds; record every ``record_every`` steps.

        ``record_every`` counts integration steps and must be a multiple of the controller
        sample (1, or ``zoh_substeps``). With ``stats_every_step`` the record function also
        runs over every state (in C, a batch at a time) and ``step_stats`` holds the worst
        ``V_dot``, ``V_dot / (1 + V)`` and the count of steps with ``V_dot > 0``.
        A non-finite state stops the run at the first step that produced it, keeping the
        states before it.
        """
        sub = self.sub
        if record_every % sub:
            raise ValueError(f"record_every = {record_every} is not a multiple of {sub}")
        n_steps = int(round(duration / self.dt))
        n_steps -= n_steps % sub
        n_macro = n_steps // sub
        noise = np.zeros((n_macro, 18)) if noise is None else np.asarray(noise, float)[:n_macro]
        t_half = np.arange(2 * n_steps + 1) * (self.dt / 2)
        half = self.trajectory.evaluate(t_half)
        wind_half, _ = stacked(self.winds, t_half, rate=False)
        rec_macro = record_every // sub
        n_rec = n_macro // rec_macro + 1
        xs = np.zeros((n_rec, self.n_x))
        xs[0] = x0
        x = np.array(x0, dtype=float)
        done, stopped = 0, False
        self.first_non_finite = None
        k = self.k
        stats = {"max_vdot": -np.inf, "max_vdot_ratio": -np.inf, "positive_steps": 0, "steps": 0}
        if stats_every_step:
            self._accumulate(stats, np.zeros(1), x[None, :], noise[:1])
        n_stage = 2 * sub + 1
        # each macro step's stage samples, as views: (n_macro, 20 or 6, n_stage)
        if n_macro:
            ref_windows = sliding_window_view(half, n_stage, axis=0)[:: 2 * sub]
            wind_windows = sliding_window_view(wind_half, n_stage, axis=0)[:: 2 * sub]
        loop = self._loops[bool(np.any(noise))]
        t_rec = np.arange(n_rec) * record_every * self.dt
        noise_rec = (
            noise[np.minimum(np.arange(n_rec) * rec_macro, n_macro - 1)]
            if n_macro
            else np.zeros((n_rec, 18))
        )
        # Records in full batches on a second thread while the next chunk integrates: both
        # are C calls, which release the GIL. Not with stats_every_step, which shares buffers.
        pool = None if stats_every_step else ThreadPoolExecutor(max_workers=1)
        batches: list[tuple[int, Future]] = []
        submitted = 0
        try:
            while done < n_macro:
                m = min(k, n_macro - done)
                # A last partial chunk runs as a whole chunk whose extra steps repeat the last
                # inputs and are dropped, unless it is short: one Python call per step costs
                # about 13 us, a whole chunk about 4.5 ms (measured), so singles below k / 4.
                whole = m >= k // 4
                if not whole:
                    m = 1
                width = k if whole else 1
                rows = np.minimum(np.arange(done, done + width), done + m - 1)
                buf = loop["c"] if whole else loop["s"]
                buf["x0" if whole else "x"][:] = x
                buf["t"].reshape(-1)[:] = rows * sub * self.dt
                # column j * n_stage + s of a stage buffer is half-step 2 sub (done + j) + s
                buf["load_ref_stages"].reshape((20, n_stage, width), order="F")[...] = (
                    ref_windows[rows].transpose(1, 2, 0)
                    if m < width
                    else ref_windows[done : done + m].transpose(1, 2, 0)
                )
                buf["wind_stages"].reshape((6, n_stage, width), order="F")[...] = (
                    wind_windows[rows].transpose(1, 2, 0)
                    if m < width
                    else wind_windows[done : done + m].transpose(1, 2, 0)
                )
                buf["noise"].reshape(18, -1, order="F")[:, :] = noise[rows].T
                if whole:
                    loop["chunk"]()
                    block = loop["xs"][:, :m]
                else:
                    loop["step"]()
                    block = loop["x_next"][:, None]
                # NaN and inf persist in the state once there (each component integrates its own
                # rate), so the last column tells whether the chunk needs scanning
                finite = None if np.isfinite(block[:, -1]).all() else np.isfinite(block).all(axis=0)
                if finite is not None and not finite.all():
                    bad = int(np.argmin(finite))
                    self.first_non_finite = (
                        done + bad + 1,
                        int(np.argmin(np.isfinite(block[:, bad]))),
                    )
                    block = block[:, :bad]
                    m = bad
                    stopped = True
                steps = done + 1 + np.arange(m)
                if stats_every_step and m:
                    self._accumulate(
                        stats, steps * sub * self.dt, block.T, noise[np.minimum(steps, n_macro - 1)]
                    )
                keep = steps % rec_macro == 0
                xs[steps[keep] // rec_macro] = block[:, keep].T
                if m:
                    x = block[:, m - 1].copy()
                done += m
                if pool is not None:
                    filled = done // rec_macro + 1  # rows of xs written so far
                    upto = submitted + (filled - submitted) // self.k_rec * self.k_rec
                    if upto > submitted:
                        rows = slice(submitted, upto)
                        job = pool.submit(self._records, t_rec[rows], xs[rows], noise_rec[rows])
                        batches.append((submitted, job))
                        submitted = upto
                if stopped:
                    break
        except BaseException:  # an interrupt: drop the queued records, do not wait
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
            raise
        n_kept = done // rec_macro + 1
        xs, t = xs[:n_kept], t_rec[:n_kept]
        if pool is None:
            rows = self._records(t, xs, noise_rec[:n_kept])
        else:
            with pool:
                if submitted < n_kept:
                    rest = slice(submitted, n_kept)
                    batches.append(
                        (submitted, pool.submit(self._records, t[rest], xs[rest], noise_rec[rest]))
                    )
                rows = np.zeros((n_kept, self._rout.shape[0]))
                for start, job in batches:
                    part = job.result()
                    rows[start : start + part.shape[0]] = part
        signals = unpack(self.layout, rows)
        return RunResult(
            t,
            xs,
            signals,
            done * sub,
            stopped,
            done * sub * self.dt,
            stats if stats_every_step else None,
        )

    def _accumulate(self, stats: dict, t: np.ndarray, x: np.ndarray, noise: np.ndarray) -> None:
        sig = unpack(self.layout, self._records(t, x, noise))
        v, v_dot = sig["V"], sig["Vdot"]
        stats["max_vdot"] = max(stats["max_vdot"], float(v_dot.max()))
        stats["max_vdot_ratio"] = max(stats["max_vdot_ratio"], float((v_dot / (1 + v)).max()))
        stats["positive_steps"] += int((v_dot > 0).any(axis=1).sum())
        stats["steps"] += int(v.shape[0])
