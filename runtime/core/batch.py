"""Several runs of one family in one loop: a batch library's chunks, each run recorded alone.

A batch library (``python -m codegen --kind paper --runs R``) integrates R runs side by
side, their agents in shared SIMD lanes; every run's states are bit-identical to the run
integrated alone (``tests/test_batch.py``). ``BatchLoop`` fills the batch chunk's inputs
from each run's trajectory, wind and noise, and hands each run's states to that run's own
``ClosedLoop`` for its records, so that each ``RunResult`` is the one ``ClosedLoop.run``
gives. A run whose state turns non-finite is cut there, as alone, while the others go on:
its lanes carry the NaN to the end and touch no other lane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.core.engine import ClosedLoop, RunResult, _bind
from runtime.core.library import Library
from runtime.core.records import unpack
from runtime.core.trajectory import Waypoints
from runtime.core.wind import WindParams, stacked

#: The families a batch library is generated for (``codegen/closed_loop/batch.py``, tested
#: to be the same).
BATCH_KINDS = ("paper", "swing")


@dataclass
class BatchRun:
    """One run of a batch: what ``ClosedLoop`` takes, its start and its noise."""

    params: dict[str, np.ndarray]
    trajectory: Waypoints
    winds: list[WindParams]
    x0: np.ndarray
    noise: np.ndarray | None = None
    """Measurement errors per step (n_steps, n_noise), or None."""


def _stack(arrays: list[np.ndarray]) -> np.ndarray:
    """The runs' parameter vectors side by side: one column per run, or per agent."""
    return np.asfortranarray(np.hstack([np.asarray(a, float).reshape(a.shape[0], -1)
                                        for a in arrays]))  # fmt: skip


class BatchLoop:
    """R runs of family ``kind`` in one loop of the batch library ``batch``.

    ``lib``: the main library (each run's records). The runs share the time step and the
    horizon; each has its own parameters, trajectory, wind, start and noise. With noise in
    every run (or projection in any), the measured-state functions; with none in any, the
    exact-measurement ones, as ``ClosedLoop`` chooses for one run. A mix is refused.
    """

    def __init__(self, batch: Library, lib: Library, kind: str, runs: list[BatchRun], dt: float):
        self.runs, self.dt, self.kind = runs, float(dt), kind
        r = len(runs)
        if batch.manifest.get("batch") != {"runs": r, "kind": kind}:
            raise ValueError(f"{batch.directory}: not the batch of {r} runs of {kind}")
        self.singles = [ClosedLoop(lib, kind, b.params, b.trajectory, dt, b.winds) for b in runs]
        self.lib, self.batch = lib, batch
        self.k = self.singles[0].k
        self.n_x = self.singles[0].n_x

    def run(self, duration: float, record_every: int = 1) -> list[RunResult]:
        """Integrate every run for ``duration`` s; each run's result as ``ClosedLoop.run``'s.

        A run's result ends at its first non-finite state (``first_non_finite`` set, as on
        the ``ClosedLoop`` of a run alone); the others are not affected.
        """
        n_macro = int(round(duration / self.dt))
        n_pad = -(-n_macro // self.k) * self.k
        pairs = zip(self.singles, self.runs, strict=True)
        padded = [single.step_noise(b.noise, n_macro, n_pad) for single, b in pairs]
        noisy = {flag for _, flag in padded}
        if len(noisy) != 1:
            raise ValueError("a batch's runs are all measured with errors, or all exactly")
        noisy = noisy.pop()
        name = f"{self.kind}_batch{len(self.runs)}" if noisy else (
            f"{self.kind}_noiseless_batch{len(self.runs)}")  # fmt: skip
        chunk = self.batch.function(f"{name}_chunk")
        if chunk.inputs[1].shape[1] != self.k:  # the noise is padded to the runs' chunks
            raise ValueError(f"{chunk.name}: {chunk.inputs[1].shape[1]} steps, not {self.k}")
        buf = {
            p.name: p.array()
            for p in chunk.inputs
            if p.name in ("x0", "t", "load_ref_half_steps", "wind_half_steps", "noise")
        }
        buf["dt"] = np.array([self.dt])
        params = {p.name: _stack([b.params[p.name] for b in self.runs])
                  for p in chunk.inputs if p.name not in buf}  # fmt: skip
        xs = np.zeros((self.n_x * len(self.runs), self.k), order="F")
        call = _bind(chunk, buf, params, [xs])
        rec_macro = record_every
        kept = [self._start(b.x0, n_macro, rec_macro) for b in self.runs]
        buf["x0"][:] = np.concatenate([b.x0 for b in self.runs])
        done = 0
        while done < n_macro:
            self._fill(buf, done, [p[0] for p in padded] if noisy else None)
            call()
            m = min(self.k, n_macro - done)
            for r, state in enumerate(kept):
                if not state["stopped"]:
                    self._keep(state, xs[self.n_x * r : self.n_x * (r + 1), :m], done, rec_macro)
            done += m
            buf["x0"][:] = xs[:, self.k - 1]
        return [self._result(s, st, p[0] if noisy else None, rec_macro)
                for s, st, p in zip(self.singles, kept, padded, strict=True)]  # fmt: skip

    def _start(self, x0: np.ndarray, n_macro: int, rec_macro: int) -> dict:
        xs = np.zeros((n_macro // rec_macro + 1, self.n_x))
        xs[0] = x0
        return {"xs": xs, "done": 0, "stopped": False, "first_non_finite": None}

    def _fill(self, buf: dict, first: int, noises: list | None) -> None:
        """The chunk's inputs of macro steps ``first ...``: each run's rows stacked."""
        k = self.k
        t_half = np.arange(2 * first, 2 * (first + k) + 1) * (self.dt / 2)
        buf["t"].reshape(-1)[:] = np.arange(first, first + k) * self.dt
        n_ref = buf["load_ref_half_steps"].shape[0] // len(self.runs)
        refs = buf["load_ref_half_steps"]
        done = {}  # a trajectory shared by runs (a campaign's) is evaluated once
        for r, b in enumerate(self.runs):
            rows = refs[n_ref * r : n_ref * (r + 1)]
            if id(b.trajectory) in done:
                rows[:] = done[id(b.trajectory)]
            else:
                b.trajectory.evaluate(t_half, out=rows.T)
                done[id(b.trajectory)] = rows
        winds = [w for b in self.runs for w in b.winds]
        stacked(winds, t_half, rate=False, out=buf["wind_half_steps"].T)
        if noises is not None:
            rows = np.hstack([n[first : first + k] for n in noises])
            buf["noise"].reshape(rows.shape[1], -1, order="F")[:] = rows.T

    def _keep(self, state: dict, block: np.ndarray, done: int, rec_macro: int) -> None:
        """A run's states after step ``done``: kept at its records, cut at a non-finite one."""
        finite = np.isfinite(block).all(axis=0)
        if not finite.all():
            bad = int(np.argmin(finite))
            state["first_non_finite"] = (done + bad + 1, int(np.argmin(np.isfinite(block[:, bad]))))
            state["stopped"] = True
            block = block[:, :bad]
        m = block.shape[1]
        first = -(done + 1) % rec_macro
        xs = state["xs"]
        xs[(done + 1 + first) // rec_macro : (done + m) // rec_macro + 1] = block[
            :, first::rec_macro
        ].T
        state["done"] = done + m

    def _result(self, single: ClosedLoop, state: dict, noise, rec_macro: int) -> RunResult:
        """The run's ``RunResult``: its recorded states through its own record function."""
        n_kept = state["done"] // rec_macro + 1
        t = np.arange(n_kept) * rec_macro * self.dt
        rows = np.arange(n_kept) * rec_macro
        xs = state["xs"][:n_kept]
        records = single.records(t, xs, None if noise is None else noise[rows])
        done = state["done"]
        res = RunResult(t, xs, unpack(single.layout, records), done, state["stopped"],
                        done * self.dt)  # fmt: skip
        res.first_non_finite = state["first_non_finite"]
        return res
