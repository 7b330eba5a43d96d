"""The closed-loop integrator: chunks of RK4 steps in the generated C, recorded in batches.

Python runs once per chunk of ``chunk_steps`` steps (1000 by default), never per step. The
main thread sets the chunk's initial state and calls the C chunk; a second thread, while
that chunk integrates, samples the reference and wind at every half step of the next chunk
into the other of two bound input buffers, and records the states of the chunks done
(every ``record_every``-th state, the generated record function over a batch of 100 in one
C call, reading its inputs and writing its rows in place). With one core the work is the
same, only serial.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from runtime.core.library import Function, Library
from runtime.core.records import unpack
from runtime.core.trajectory import Waypoints
from runtime.core.wind import WindParams, stacked

#: Inputs of the record function given per recorded sample (the rest are parameters).
RECORD_SAMPLES = ("x", "t", "load_ref", "wind", "wind_rate", "noise")


@dataclass
class RunResult:
    """Output of :meth:`ClosedLoop.run`."""

    t: np.ndarray
    """Recorded times [s] (T,)."""
    x: np.ndarray
    """Recorded states (T, n_x)."""
    signals: dict[str, np.ndarray]
    """Recorded signals by name (``runtime.core.records.unpack``)."""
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


#: Input buffers of the chunks: one is filled while the chunk integrates from the other.
_INPUT_SETS = 2


def _done_now(fn, *args) -> Future:
    """``fn(*args)`` run here, as a finished Future (the loop without the second thread)."""
    job = Future()
    job.set_result(fn(*args))
    return job


def _keep_recorded(xs: np.ndarray, block: np.ndarray, done: int, rec_macro: int) -> None:
    """Copy the recorded columns of ``block`` (the states after step ``done``) into ``xs``."""
    m = block.shape[1]
    first = -(done + 1) % rec_macro  # first column of this block that is recorded
    xs[(done + 1 + first) // rec_macro : (done + m) // rec_macro + 1] = block[:, first::rec_macro].T


class ClosedLoop:
    """Integrate the ``paper`` or ``design`` closed loop with fixed-step RK4 in C.

    ``zoh=True`` samples the controllers every ``manifest['zoh_substeps']`` steps and holds
    their inputs in between (``paper_zoh_chunk``); otherwise they run continuously.
    ``noise`` (n_steps, n_noise) is the measurement error of each (macro) step, held over it.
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
        # measurement errors per step (both agents'), the record function's noise rows
        self.n_noise = next(p.shape[0] for p in record.inputs if p.name == "noise")
        # derivatives of the load pose the functions read (3, or 5 for the load-aware ones)
        self.n_derivatives = (
            next(p.shape[0] for p in record.inputs if p.name == "load_ref") // 5 - 1
        )
        self.layout = lib.manifest["records"][kind]
        self.k_rec = record.inputs[1].shape[1]
        self._loops = {True: self._bind_loop(lib, name, zoh, params)}
        # the noiseless functions are generated without parameter projection (the paper's
        # laws: its fast path); a run that projects takes the measured-state ones
        fields = lib.parameter_fields("ctrl")
        self.projected = bool(np.any(np.asarray(params["ctrl"])[fields.index("projection")]))
        # exact measurement: the noiseless functions share work between plant and controller
        exact = f"{kind}_noiseless"
        quiet = not zoh and f"{exact}_chunk" in lib.function_names
        self._loops[False] = (
            self._bind_loop(lib, exact, zoh, params) if quiet else self._loops[True]
        )
        self.k = self._loops[True]["k"]
        # bound to placeholders; each batch points it at rows of the run's arrays
        placeholders = {p.name: p.array() for p in record.inputs if p.name in RECORD_SAMPLES}
        self._n_record = record.outputs[0].shape[0]
        self._record_call = _bind(record, placeholders, params, [record.outputs[0].array()])

    def _bind_loop(self, lib: Library, name: str, zoh: bool, params: dict) -> dict:
        """Buffers bound to a chunk function and to its single step (for a last partial chunk)."""
        chunk = lib.function(f"{name}_chunk")
        step = lib.function(f"{name}_period" if zoh else f"{name}_step")
        k = chunk.inputs[1].shape[1]  # macro steps per chunk
        n_x = self.n_x = chunk.inputs[0].size
        dt_buf = np.array([self.dt])
        # the chunk's stage inputs: the samples at each of its 2 sub k half steps and the end;
        # two sets, so that one is filled while the chunk integrates from the other. Shapes
        # are the ports' (the manifest's).
        per_chunk = ("x0", "t", "load_ref_half_steps", "wind_half_steps", "noise")
        sets = [
            {p.name: p.array() for p in chunk.inputs if p.name in per_chunk} | {"dt": dt_buf}
            for _ in range(_INPUT_SETS)
        ]
        xs = np.zeros((n_x, k), order="F")
        per_step = ("x", "t", "load_ref_stages", "wind_stages", "noise")
        st = {p.name: p.array() for p in step.inputs if p.name in per_step} | {"dt": dt_buf}
        x_next = np.zeros(n_x)
        return {
            "k": k,
            "sets": sets,
            "xs": xs,
            "chunks": [_bind(chunk, c, params, [xs]) for c in sets],
            "s": st,
            "x_next": x_next,
            "step": _bind(step, st, params, [x_next]),
        }

    def fill_stages(
        self, buf: dict[str, np.ndarray], first: int, n: int, noise: np.ndarray | None
    ) -> None:
        """Inputs of ``n`` macro steps from macro step ``first`` into a chunk's or step's buffers.

        The trajectory and wind at the steps' half steps go straight into the Fortran (rows,
        half steps) buffers through their transposes; ``noise`` is the run's padded noise.
        """
        hs = 2 * self.sub
        t_half = np.arange(hs * first, hs * (first + n) + 1) * (self.dt / 2)
        stages = "load_ref_half_steps" if "load_ref_half_steps" in buf else "load_ref_stages"
        winds = "wind_half_steps" if stages == "load_ref_half_steps" else "wind_stages"
        buf["t"].reshape(-1)[:] = np.arange(first, first + n) * self.sub * self.dt
        self.trajectory.evaluate(t_half, out=buf[stages].T)
        stacked(self.winds, t_half, rate=False, out=buf[winds].T)
        if noise is not None:
            buf["noise"].reshape(noise.shape[1], -1, order="F")[:] = noise[first : first + n].T

    def _record_inputs(
        self, t: np.ndarray, refs: np.ndarray, noise: np.ndarray | None, n_pad: int
    ) -> dict[str, np.ndarray]:
        """The record function's per-sample inputs at times ``t`` but the state, (n_pad, rows).

        Rows in C order, so a batch of rows is the Fortran (rows, batch) matrix the function
        reads; rows past ``t.size`` repeat the last sample (a padded last batch, dropped).
        """
        wind, rate = stacked(self.winds, t)
        noise = np.zeros((t.size, self.n_noise)) if noise is None else noise
        out = {}
        samples = {"t": t[:, None], "load_ref": refs, "wind": wind, "wind_rate": rate}
        samples["noise"] = noise
        for name, a in samples.items():
            out[name] = np.empty((n_pad, a.shape[1]))
            out[name][: t.size] = a
            out[name][t.size :] = a[-1]
        return out

    def _record_batch(self, ins: dict[str, np.ndarray], out: np.ndarray, start: int) -> None:
        """Rows ``start ... start + k_rec`` of ``out`` from the same rows of ``ins``: one C call."""
        rows = slice(start, start + self.k_rec)
        call = self._record_call
        for name, a in ins.items():
            call.point(name, a[rows].T)
        call.point("record", out[rows].T)
        call()

    def records(
        self,
        t: np.ndarray,
        x: np.ndarray,
        noise: np.ndarray | None = None,
        refs: np.ndarray | None = None,
    ) -> np.ndarray:
        """Record rows (T, n_record) for states ``x`` (T, n_x) at times ``t``, in batches."""
        kr = self.k_rec
        n_pad = max(-(-t.size // kr) * kr, kr)
        refs = self.trajectory.evaluate(t, derivatives=self.n_derivatives) if refs is None else refs
        ins = self._record_inputs(t, refs, noise, n_pad)
        ins["x"] = np.empty((n_pad, x.shape[1]))
        ins["x"][: t.size] = x
        ins["x"][t.size :] = x[-1]
        out = np.zeros((n_pad, self._n_record))
        for start in range(0, t.size, kr):
            self._record_batch(ins, out, start)
        return out[: t.size]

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
        n_macro = int(round(duration / self.dt)) // sub  # controller samples
        # a last partial chunk runs as a whole chunk whose extra steps are dropped: its inputs
        # are the trajectory's samples past the end and the last step's noise, held (which is
        # also the noise recorded with the final state)
        noise, noisy = self.step_noise(noise, n_macro, -(-n_macro // self.k) * self.k)
        rec_macro, kr = record_every // sub, self.k_rec
        t_rec, rec_in, rows = self._record_buffers(record_every, n_macro, noise if noisy else None)
        xs = rec_in["x"]
        xs[0] = x0
        x = np.array(x0, dtype=float)
        done, stopped = 0, False
        self.first_non_finite = None
        stats = {"max_vdot": -np.inf, "max_vdot_ratio": -np.inf, "positive_steps": 0, "steps": 0}
        if stats_every_step:
            self._accumulate(stats, t_rec[:1], x[None, :], rec_in["noise"][:1])
        loop = self._loops[noisy]
        n_noise = noise if noisy else None
        # A second thread fills the next chunk's inputs and records the last chunk's states
        # while the current chunk integrates: C calls and large numpy loops release the GIL.
        # Not with stats_every_step, whose records run in between the chunks.
        pool = None if stats_every_step else ThreadPoolExecutor(max_workers=1)
        later = _done_now if pool is None else pool.submit

        jobs: list[Future] = []
        submitted = 0
        n_chunks, fills = self._first_fills(loop, later, n_macro, n_noise)
        try:
            while done < n_macro:
                block = self._advance(loop, fills, later, done, n_macro, n_chunks, x, n_noise)
                block, stopped = self._cut_non_finite(block, done)
                m = block.shape[1]
                steps = done + 1 + np.arange(m)
                if stats_every_step and m:
                    noise_m = noise[steps] if noisy else np.zeros((m, self.n_noise))
                    self._accumulate(stats, steps * sub * self.dt, block.T, noise_m)
                _keep_recorded(xs, block, done, rec_macro)
                if m:
                    x = block[:, m - 1].copy()
                done += m
                if pool is not None:
                    filled = done // rec_macro + 1  # rows of xs written so far
                    while submitted + kr <= filled:
                        jobs.append(pool.submit(self._record_batch, rec_in, rows, submitted))
                        submitted += kr
                if stopped:
                    break
        except BaseException:  # an interrupt: drop the queued work, do not wait
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
            raise
        n_kept = done // rec_macro + 1
        xs[n_kept:] = xs[n_kept - 1]  # a padded last batch repeats the last state
        self._last_records(pool, rec_in, rows, range(submitted, n_kept, kr), fills + jobs)
        xs, t, rows = xs[:n_kept], t_rec[:n_kept], rows[:n_kept]
        stats = stats if stats_every_step else None
        return RunResult(
            t, xs, unpack(self.layout, rows), done * sub, stopped, done * sub * self.dt, stats
        )

    def _first_fills(self, loop, later, n_macro: int, n_noise) -> tuple[int, list[Future]]:
        """The number of whole chunks, and the first two chunks' inputs being filled.

        The first chunk's inputs here (the loop waits for them), the second's on the thread.
        A remainder of at least a quarter chunk runs as one more (padded) chunk.
        """
        k = self.k
        n_chunks = -(-n_macro // k) if n_macro % k == 0 or n_macro % k >= k // 4 else n_macro // k
        fills = [
            (later if j else _done_now)(self.fill_stages, loop["sets"][j], j * k, k, n_noise)
            for j in range(min(2, n_chunks))
        ]
        return n_chunks, fills

    def _record_buffers(self, record_every: int, n_macro: int, noise: np.ndarray | None):
        """The recorded samples' times, the record function's input buffers and its rows.

        The record function reads its batches straight from these arrays (``x`` included,
        which the loop fills), padded to whole batches.
        """
        rec_macro = record_every // self.sub
        n_rec = n_macro // rec_macro + 1
        n_rec_pad = -(-n_rec // self.k_rec) * self.k_rec
        t_rec = np.arange(n_rec) * record_every * self.dt
        rec_rows = np.arange(n_rec) * rec_macro  # macro step of each record
        rec_in = self._record_inputs(
            t_rec,
            self.trajectory.evaluate(t_rec, derivatives=self.n_derivatives),
            None if noise is None else noise[rec_rows],
            n_rec_pad,
        )
        rec_in["x"] = np.zeros((n_rec_pad, self.n_x))
        return t_rec, rec_in, np.zeros((n_rec_pad, self._n_record))

    def step_noise(self, noise, n_macro: int, n_pad: int) -> tuple[np.ndarray | None, bool]:
        """Each controller sample's measurement error, padded to whole chunks; noisy or not.

        A last partial chunk's extra steps hold the last error (also the one recorded with
        the final state). Exact measurement through the functions that project counts as
        noisy with zero error.
        """
        given = None if noise is None else np.asarray(noise, float)[:n_macro]
        noisy = given is not None and n_macro > 0 and bool(np.any(given))
        if noisy:
            noise = np.zeros((n_pad + 1, self.n_noise))
            noise[: given.shape[0]] = given
            noise[given.shape[0] :] = given[-1]
        elif self.projected:
            noise, noisy = np.zeros((n_pad + 1, self.n_noise)), True
        return noise, noisy

    def _advance(self, loop, fills, later, done, n_macro, n_chunks, x, n_noise) -> np.ndarray:
        """The states after the next chunk (or single step) from ``x``, one column per step.

        A short remainder runs step by step: one Python call per step costs about 13 us, a
        whole chunk about 4.5 ms (measured), so singles below k / 4.
        """
        k = self.k
        j = done // k
        if j >= n_chunks:
            self.fill_stages(loop["s"], done, 1, n_noise)
            loop["s"]["x"][:] = x
            loop["step"]()
            return loop["x_next"][:, None]
        fills[j].result()  # this chunk's inputs are ready
        c = loop["sets"][j % 2]
        c["x0"][:] = x
        loop["chunks"][j % 2]()
        if j + 2 < n_chunks:  # the buffers just read now take chunk j + 2
            fills.append(later(self.fill_stages, c, (j + 2) * k, k, n_noise))
        return loop["xs"][:, : min(k, n_macro - done)]

    def _cut_non_finite(self, block: np.ndarray, done: int) -> tuple[np.ndarray, bool]:
        """``block`` up to its first non-finite state (noted in ``first_non_finite``).

        NaN and inf persist in the state once there (each component integrates its own
        rate), so the last column tells whether the block needs scanning.
        """
        if np.isfinite(block[:, -1]).all():
            return block, False
        finite = np.isfinite(block).all(axis=0)
        if finite.all():
            return block, False
        bad = int(np.argmin(finite))
        self.first_non_finite = (done + bad + 1, int(np.argmin(np.isfinite(block[:, bad]))))
        return block[:, :bad], True

    def _last_records(self, pool, rec_in, rows, starts, jobs) -> None:
        """The record batches not yet submitted, then every job waited for."""
        if pool is None:
            for start in starts:
                self._record_batch(rec_in, rows, start)
            return
        with pool:
            jobs = jobs + [pool.submit(self._record_batch, rec_in, rows, start) for start in starts]
            for job in jobs:
                job.result()  # re-raises an error of the second thread

    def _accumulate(
        self,
        stats: dict,
        t: np.ndarray,
        x: np.ndarray,
        noise: np.ndarray,
        refs: np.ndarray | None = None,
    ) -> None:
        sig = unpack(self.layout, self.records(t, x, noise, refs))
        v, v_dot = sig["V"], sig["Vdot"]
        stats["max_vdot"] = max(stats["max_vdot"], float(v_dot.max()))
        stats["max_vdot_ratio"] = max(stats["max_vdot_ratio"], float((v_dot / (1 + v)).max()))
        stats["positive_steps"] += int((v_dot > 0).any(axis=1).sum())
        stats["steps"] += int(v.shape[0])
