"""The gradient of a run's cost with respect to every parameter vector, by a reverse sweep.

A gradient library (``python -m codegen --adjoint --kind paper``, built on first use by
``runtime.core.library.adjoint_library``) holds the family's gradient chunks
(``codegen/closed_loop/adjoint.py``). ``RunGradient.forward`` integrates the run chunk by
chunk, keeping each chunk's start state (its checkpoint), each cost term's sum and, within
``keep_mb``, each step's column (its end state and, for RK4, the points of its stages);
``RunGradient.backward`` sweeps back from the last chunk to the first: each reverse chunk
turns the adjoint of its last state into that of its first, adding its steps' cost and
collecting the parameters' gradients on the way; a chunk whose columns were not kept is
integrated again from its checkpoint first. Memory is the columns kept, one state per
chunk and one chunk's work, whatever the horizon.

``RunGradient.tangent`` is the forward alternative for a few directions in parameter space
(forward sensitivities): one pass of the tangent chunks carries the tangents of the state
along with it, ``RunGradient.directions`` directions at a time, and gives each term's
derivative along each direction; it keeps nothing of the run. Its cost grows with the
directions, the reverse sweep's does not: ``prefer_tangent`` picks by their number and
the measured costs.

The cost is ``J = sum_t a_t J_t`` with ``J_t = sum_k w_k l_t(x_k)`` over the run's steps
``k = 1 ... n`` (periods, with the zero-order hold): ``l_t`` the terms ``COST_TERMS``
(units in their names) at the state ending step ``k``, ``w_k`` the step's length [s], zero
for a step ending before ``settle_s``; so ``J_t / (T - settle_s)`` is the term's mean after
the settle time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.core.engine import ClosedLoop, _bind
from runtime.core.library import Library
from runtime.core.trajectory import Waypoints
from runtime.core.wind import WindParams

#: The families a gradient library is generated for (``codegen/closed_loop/adjoint.py``,
#: tested to be the same).
ADJOINT_KINDS = ("paper", "swing", "swing_load_aware", "swing_geometric")

#: The cost's per-step terms, in the order of the library's ``term_weights`` (tested to be
#: ``codegen.closed_loop.adjoint.COST_TERMS``).
COST_TERMS = (
    "load_error_m2",
    "swing_residual_m2",
    "effort_n2m2",
    "tilt_excess_rad2",
    "tension_deficit_n2",
    "clearance_deficit_m2",
)


@dataclass(frozen=True)
class CostLimits:
    """Where the cost's penalties start.

    Tilt past ``tilt_max_rad`` (roll or pitch), a cable's tension below ``tension_min_n``,
    an obstacle closer than ``clearance_min_m``.
    """

    tilt_max_rad: float = 0.5
    tension_min_n: float = 0.5
    clearance_min_m: float = 0.6

    def vector(self) -> np.ndarray:
        """The library's ``cost_limits`` input."""
        return np.array([self.tilt_max_rad, self.tension_min_n, self.clearance_min_m])


@dataclass
class Forward:
    """A run's forward pass.

    Each term's ``J_t`` by name, its steps, the chunk start states, each step's measurement
    error (padded to whole chunks; ``None`` for exact measurement on the noiseless chunks)
    and the chunks' columns kept for the backward pass (``None`` for a chunk integrated
    again there).
    """

    terms: dict[str, float]
    steps: int
    counted_s: float  # the steps' weights summed: the time after the settle time
    checkpoints: np.ndarray
    noise: np.ndarray | None
    columns: list[np.ndarray | None]


@dataclass
class Tangent:
    """A run's terms and their derivatives along directions in parameter space.

    ``terms``: each ``J_t`` by name; ``d_terms``: each term's derivative along each
    direction, by name, one entry per direction.
    """

    terms: dict[str, float]
    d_terms: dict[str, np.ndarray]
    steps: int
    counted_s: float


#: The measured costs, in runs of the same scenario by the main library (docs/performance.md,
#: the 60 s paper and load-aware runs, the ratios of the fastest of nine): a gradient (its
#: forward and reverse passes), and one tangent pass of a library's four directions.
GRADIENT_COST_RUNS, TANGENT_PASS_COST_RUNS = 4.8, 20.0


def prefer_tangent(n_directions: int, directions: int = 4) -> bool:
    """Whether forward sensitivities of ``n_directions`` cost less than the reverse sweep.

    ``directions``: a tangent pass's. By the measured costs they never do: one tangent
    pass costs four gradients.
    """
    passes = -(-n_directions // directions)
    return passes * TANGENT_PASS_COST_RUNS < GRADIENT_COST_RUNS


@dataclass
class Gradient:
    """A run's cost and its gradient.

    ``cost``: J; ``terms``: each ``J_t``; ``grads``: dJ/d(parameter vector) by input name,
    each shaped as the vector (one column per agent for a per-agent one), and ``x0``,
    dJ/d(start state); ``checkpoints``: the chunk start states kept; ``integrated_again``:
    the chunks the backward pass integrated again, past the memory kept.
    """

    cost: float
    terms: dict[str, float]
    grads: dict[str, np.ndarray]
    steps: int
    checkpoints: int
    integrated_again: int = 0


class RunGradient:
    """The cost of a run of family ``kind`` and its gradient, from the gradient library ``adj``.

    ``lib``: the main library (its chunk buffers' filling, as ``ClosedLoop``'s); ``zoh``:
    the controllers sampled with the zero-order hold; ``noise`` (steps, rows): each
    (controller) step's measurement error, as ``ClosedLoop.run`` takes it. ``keep_mb``: the
    memory for the forward pass's columns (each step's end state and, for RK4, its stages);
    the chunks past it keep their start state only and are integrated again backwards.
    """

    def __init__(
        self,
        adj: Library,
        lib: Library,
        kind: str,
        params: dict[str, np.ndarray],
        trajectory: Waypoints,
        dt: float,
        winds: list[WindParams] | None = None,
        zoh: bool = False,
        limits: CostLimits | None = None,
        settle_s: float = 0.0,
        keep_mb: float = 320.0,
    ):
        if adj.manifest.get("adjoint") != {"kind": kind}:
            raise ValueError(f"{adj.directory}: not the gradient library of {kind}")
        self.loop = ClosedLoop(lib, kind, params, trajectory, dt, winds, zoh=zoh)
        self.params, self.settle_s, self.keep_mb = params, float(settle_s), float(keep_mb)
        self.limits = (limits or CostLimits()).vector()
        # measured (noise an input), and exact for a continuous run that does not project
        # (the controllers sharing the plant's trigonometry, as the main library's loop)
        bases = {True: f"{kind}_zoh" if zoh else kind}
        if not zoh and not self.loop.projected:
            bases[False] = f"{kind}_noiseless"
        self._chunks = {noisy: (adj.function(f"{b}_grad_chunk"),
                                adj.function(f"{b}_grad_chunk_reverse"))
                        for noisy, b in bases.items()}  # fmt: skip
        self._tangents = {noisy: adj.function(f"{b}_grad_chunk_tangent")
                          for noisy, b in bases.items()}  # fmt: skip
        # the directions of one tangent pass (the library's ``dx0`` columns)
        self.directions = next(p for p in self._tangents[True].inputs if p.name == "dx0").shape[1]
        self.forward_fn, self.adjoint = self._chunks[True]
        self.k = self.forward_fn.inputs[1].shape[1]
        self.step_s = self.loop.sub * self.loop.dt  # a column's length
        self.wrt = [p.name.removeprefix("d_") for p in self.adjoint.outputs]
        self._noise = np.zeros((0, self.loop.n_noise))  # the run's, set by each pass

    def _weights(self, c: int, n_macro: int, out: np.ndarray) -> None:
        """Chunk ``c``'s start weights: each step's start ends the step before.

        That step's length, from the settle time to the run's end; 0 for the run's start.
        """
        ended = np.arange(c * self.k, (c + 1) * self.k)  # steps ended at each start
        counted = (ended >= 1) & (ended <= n_macro)
        counted &= ended * self.step_s >= self.settle_s - 1e-9 * self.step_s
        out[0, :] = np.where(counted, self.step_s, 0.0)

    def _inputs(self, fn) -> dict[str, np.ndarray]:
        staged = ("x0", "x", "t", "load_ref_half_steps", "wind_half_steps", "noise",
                  "start_weights")  # fmt: skip
        buf = {p.name: p.array() for p in fn.inputs if p.name in staged}
        buf["dt"] = np.array([self.loop.dt])
        buf["cost_limits"] = self.limits.copy()
        if fn is self.adjoint:
            buf["term_weights"] = np.zeros(len(COST_TERMS))
            buf["lam_end"] = np.zeros(fn.inputs[0].size)
        return buf

    def _chunk_inputs(self, buf: dict, c: int, n_macro: int) -> None:
        self.loop.fill_stages(buf, c * self.k, self.k, self._noise)
        self._weights(c, n_macro, buf["start_weights"])

    def forward(self, x0: np.ndarray, duration: float, noise: np.ndarray | None = None) -> Forward:
        """The run of ``duration`` s from ``x0``: each term's sum, and the checkpoints.

        The chunks reach past the run's end, so that its last state starts a step (its
        cost is that step's).
        """
        n_macro = int(round(duration / self.step_s))
        n_chunks = n_macro // self.k + 1
        padded, _ = self.loop.step_noise(noise, n_macro, n_chunks * self.k)
        if padded is None and False not in self._chunks:  # the measured step, zero error
            padded = np.zeros((n_chunks * self.k + 1, self.loop.n_noise))
        self._noise = padded
        self.forward_fn, self.adjoint = self._chunks[padded is not None]
        buf = self._inputs(self.forward_fn)
        out = [p.array() for p in self.forward_fn.outputs]
        call = _bind(self.forward_fn, buf, self.params, out)
        xs, sums = out
        keep = int(self.keep_mb * 2**20 // max(xs.nbytes, 1))
        checkpoints = np.zeros((n_chunks, x0.size))
        columns: list[np.ndarray | None] = []
        x, total, counted = np.asarray(x0, float), np.zeros(len(COST_TERMS)), 0.0
        for c in range(n_chunks):
            checkpoints[c] = x
            buf["x0"][:] = x
            self._chunk_inputs(buf, c, n_macro)
            call()
            total += sums
            counted += float(buf["start_weights"].sum())
            columns.append(xs.copy(order="F") if c < keep else None)
            x = xs[: x0.size, -1]
        terms = dict(zip(COST_TERMS, map(float, total), strict=True))
        return Forward(terms, n_macro, counted, checkpoints, padded, columns)

    def tangent(
        self,
        x0: np.ndarray,
        duration: float,
        directions: list[dict[str, np.ndarray]],
        noise: np.ndarray | None = None,
    ) -> Tangent:
        """The run's terms and their derivatives along ``directions`` (forward sensitivities).

        A direction: parameter vector name -> its tangent, shaped as the vector, and
        ``x0`` -> the start state's; a vector it does not name stays. One pass of the run
        per ``directions`` directions.
        """
        n_macro = int(round(duration / self.step_s))
        n_chunks = n_macro // self.k + 1
        padded, _ = self.loop.step_noise(noise, n_macro, n_chunks * self.k)
        if padded is None and False not in self._tangents:  # the measured step, zero error
            padded = np.zeros((n_chunks * self.k + 1, self.loop.n_noise))
        self._noise = padded
        fn = self._tangents[padded is not None]
        ports = {p.name: p for p in fn.inputs}
        m = self.directions
        unknown = sorted({n for d in directions for n in d} - set(self.wrt))
        if unknown:
            raise ValueError(f"unknown parameter vectors {unknown}; they are {self.wrt}")
        seeds = {p.name: p.array() for p in fn.inputs if p.name.startswith("d_")}
        buf = self._inputs(fn) | seeds | {"dx0": ports["dx0"].array()}
        out = [p.array() for p in fn.outputs]
        call = _bind(fn, buf, self.params, out)
        x_end, dx_end, sums, d_sums = out
        total, d_total = np.zeros(len(COST_TERMS)), np.zeros((len(COST_TERMS), len(directions)))
        counted = 0.0
        for first in range(0, max(len(directions), 1), m):
            block = directions[first : first + m]
            self._seed(buf, block, ports, m)
            x, dx = np.asarray(x0, float), buf["dx0"].copy()
            total[:], counted = 0.0, 0.0
            for c in range(n_chunks):
                buf["x0"][:], buf["dx0"][:] = x, dx
                self._chunk_inputs(buf, c, n_macro)
                call()
                total += sums
                d_total[:, first : first + len(block)] += d_sums.reshape(-1, m)[:, : len(block)]
                counted += float(buf["start_weights"].sum())
                x, dx = x_end.copy(), dx_end.reshape(buf["dx0"].shape).copy()
        terms = dict(zip(COST_TERMS, map(float, total), strict=True))
        d_terms = {t: d_total[i].copy() for i, t in enumerate(COST_TERMS)}
        return Tangent(terms, d_terms, n_macro, counted)

    @staticmethod
    def _seed(buf: dict, block: list[dict], ports: dict, m: int) -> None:
        """The tangent chunk's seeds: direction ``j`` in column block ``j`` of each input."""
        buf["dx0"][:] = 0.0
        for name in ports:
            if name.startswith("d_"):
                buf[name][:] = 0.0
        for j, direction in enumerate(block):
            for name, value in direction.items():
                key = "dx0" if name == "x0" else f"d_{name}"
                rows, cols = ports[key].shape[0], ports[key].shape[1] // m
                part = np.asarray(value, float).reshape((rows, cols), order="F")
                buf[key][:, j * cols : (j + 1) * cols] = part

    def backward(self, fwd: Forward, term_weights: dict[str, float]) -> Gradient:
        """The gradient of ``sum_t term_weights[t] J_t`` along the run ``fwd`` (its noise)."""
        unknown = sorted(set(term_weights) - set(COST_TERMS))
        if unknown:
            raise ValueError(f"unknown cost terms {unknown}; the terms are {list(COST_TERMS)}")
        self._noise = fwd.noise
        self.forward_fn, self.adjoint = self._chunks[fwd.noise is not None]
        abuf = self._inputs(self.adjoint)
        abuf["term_weights"][:] = [term_weights.get(t, 0.0) for t in COST_TERMS]
        outs = [p.array() for p in self.adjoint.outputs]
        backward = _bind(self.adjoint, abuf, self.params, outs)
        again = None  # the forward chunk, for the chunks whose columns were not kept
        # outputs: d_<name> for each of ``wrt`` (x0: the adjoint of the chunk's start)
        params = dict(zip(self.wrt, outs, strict=True))
        start = params.pop("x0")
        grads = {name: np.zeros(out.shape) for name, out in params.items()}
        for c in reversed(range(len(fwd.checkpoints))):
            abuf["x0"][:] = fwd.checkpoints[c]
            self._chunk_inputs(abuf, c, fwd.steps)
            if fwd.columns[c] is None:
                if again is None:
                    again = self._again(abuf)
                again()
            else:
                abuf["x"][:] = fwd.columns[c]
            backward()
            for name, out in params.items():
                grads[name] += out
            abuf["lam_end"][:] = start.reshape(-1)  # the previous chunk's end adjoint
        grads["x0"] = abuf["lam_end"].copy()
        cost = sum(abuf["term_weights"][i] * fwd.terms[t] for i, t in enumerate(COST_TERMS))
        n_again = sum(col is None for col in fwd.columns)
        return Gradient(float(cost), fwd.terms, grads, fwd.steps, len(fwd.checkpoints), n_again)

    def _again(self, abuf: dict):
        """The forward chunk bound to the backward pass's inputs, its columns into ``x``."""
        shared = {n: abuf[n] for n in abuf if n != "x"}
        return _bind(self.forward_fn, shared, self.params,
                     [abuf["x"], np.zeros(len(COST_TERMS))])  # fmt: skip

    def run(
        self,
        x0: np.ndarray,
        duration: float,
        term_weights: dict[str, float] | None = None,
        noise: np.ndarray | None = None,
    ) -> Gradient:
        """J of the run of ``duration`` s from ``x0`` and its gradient (module docstring).

        The load's position error alone unless ``term_weights`` says otherwise.
        """
        fwd = self.forward(x0, duration, noise)
        return self.backward(fwd, term_weights or {"load_error_m2": 1.0})
