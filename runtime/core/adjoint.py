"""The gradient of a run's cost with respect to every parameter vector, by a reverse sweep.

A gradient library (``python -m codegen --adjoint --kind paper``, built on first use by
``runtime.core.library.adjoint_library``) holds the family's measured-state chunks and their
adjoints (``codegen/closed_loop/adjoint.py``). ``RunGradient.forward`` integrates the run
chunk by chunk, keeping only each chunk's start state (its checkpoints) and each cost term's
sum; ``RunGradient.backward`` sweeps back from the last chunk to the first: each adjoint
chunk integrates its chunk again from its checkpoint, adds its steps' cost and turns the
adjoint of its last state into that of its first, collecting the parameters' gradients on
the way. Memory is one state per chunk plus one chunk's work, whatever the horizon.

The cost is ``J = sum_t a_t J_t`` with ``J_t = sum_k w_k l_t(x_k)`` over the run's steps
``k = 1 ... n`` (periods, with the zero-order hold): ``l_t`` the terms ``COST_TERMS``
(units in their names), ``w_k`` the step's length [s], zero for a step ending before
``settle_s``; so ``J_t / (T - settle_s)`` is the term's mean after the settle time.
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

    Each term's ``J_t`` by name, its steps, the chunk start states and each step's
    measurement error (padded to whole chunks).
    """

    terms: dict[str, float]
    steps: int
    counted_s: float  # the steps' weights summed: the time after the settle time
    checkpoints: np.ndarray
    noise: np.ndarray


@dataclass
class Gradient:
    """A run's cost and its gradient.

    ``cost``: J; ``terms``: each ``J_t``; ``grads``: dJ/d(parameter vector) by input name,
    each shaped as the vector (one column per agent for a per-agent one), and ``x0``,
    dJ/d(start state); ``checkpoints``: the chunk start states kept.
    """

    cost: float
    terms: dict[str, float]
    grads: dict[str, np.ndarray]
    steps: int
    checkpoints: int


class RunGradient:
    """The cost of a run of family ``kind`` and its gradient, from the gradient library ``adj``.

    ``lib``: the main library (its chunk buffers' filling, as ``ClosedLoop``'s); ``zoh``:
    the controllers sampled with the zero-order hold; ``noise`` (steps, rows): each
    (controller) step's measurement error, as ``ClosedLoop.run`` takes it.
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
    ):
        if adj.manifest.get("adjoint") != {"kind": kind}:
            raise ValueError(f"{adj.directory}: not the gradient library of {kind}")
        self.loop = ClosedLoop(lib, kind, params, trajectory, dt, winds, zoh=zoh)
        name = f"{kind}_zoh_chunk" if zoh else f"{kind}_chunk"
        self.params, self.settle_s = params, float(settle_s)
        self.limits = (limits or CostLimits()).vector()
        self.forward_fn = adj.function(f"{name}_terms")
        self.adjoint = adj.function(f"{name}_adjoint")
        self.k = self.forward_fn.inputs[1].shape[1]
        self.step_s = self.loop.sub * self.loop.dt  # a column's length
        self.wrt = [p.name.removeprefix("d_") for p in self.adjoint.outputs]
        self._noise = np.zeros((0, self.loop.n_noise))  # the run's, set by each pass

    def _weights(self, c: int, n_macro: int, out: np.ndarray) -> None:
        """Chunk ``c``'s step weights: a step's length from the settle time to the run's end."""
        ends = (np.arange(c * self.k, (c + 1) * self.k) + 1) * self.step_s
        counted = (ends >= self.settle_s - 1e-9 * self.step_s) & (
            np.arange(c * self.k, (c + 1) * self.k) < n_macro
        )
        out[0, :] = np.where(counted, self.step_s, 0.0)

    def _inputs(self, with_adjoint: bool) -> dict[str, np.ndarray]:
        fn = self.adjoint if with_adjoint else self.forward_fn
        staged = (
            "x0",
            "t",
            "load_ref_half_steps",
            "wind_half_steps",
            "noise",
            "noise_end",
            "step_weights",
        )
        buf = {p.name: p.array() for p in fn.inputs if p.name in staged}
        buf["dt"] = np.array([self.loop.dt])
        buf["cost_limits"] = self.limits.copy()
        if with_adjoint:
            buf["term_weights"] = np.zeros(len(COST_TERMS))
            buf["lam_end"] = np.zeros(fn.inputs[0].size)
        return buf

    def _chunk_inputs(self, buf: dict, c: int, n_macro: int) -> None:
        self.loop.fill_stages(buf, c * self.k, self.k, self._noise)
        buf["noise_end"][:] = self._noise[(c + 1) * self.k]  # the step after the chunk's
        self._weights(c, n_macro, buf["step_weights"])

    def forward(self, x0: np.ndarray, duration: float, noise: np.ndarray | None = None) -> Forward:
        """The run of ``duration`` s from ``x0``: each term's sum, and the checkpoints."""
        n_macro = int(round(duration / self.step_s))
        n_chunks = max(1, -(-n_macro // self.k))
        padded, _ = self.loop.step_noise(noise, n_macro, n_chunks * self.k)
        if padded is None:  # exact measurement: the measured-state chunk with zero error
            padded = np.zeros((n_chunks * self.k + 1, self.loop.n_noise))
        self._noise = padded
        buf = self._inputs(False)
        xs = np.zeros((x0.size, self.k), order="F")
        sums = np.zeros(len(COST_TERMS))
        call = _bind(self.forward_fn, buf, self.params, [xs, sums])
        checkpoints = np.zeros((n_chunks, x0.size))
        x, total, counted = np.asarray(x0, float), np.zeros(len(COST_TERMS)), 0.0
        for c in range(n_chunks):
            checkpoints[c] = x
            buf["x0"][:] = x
            self._chunk_inputs(buf, c, n_macro)
            call()
            total += sums
            counted += float(buf["step_weights"].sum())
            x = xs[:, -1]
        terms = dict(zip(COST_TERMS, map(float, total), strict=True))
        return Forward(terms, n_macro, counted, checkpoints, padded)

    def backward(self, fwd: Forward, term_weights: dict[str, float]) -> Gradient:
        """The gradient of ``sum_t term_weights[t] J_t`` along the run ``fwd`` (its noise)."""
        unknown = sorted(set(term_weights) - set(COST_TERMS))
        if unknown:
            raise ValueError(f"unknown cost terms {unknown}; the terms are {list(COST_TERMS)}")
        self._noise = fwd.noise
        abuf = self._inputs(True)
        abuf["term_weights"][:] = [term_weights.get(t, 0.0) for t in COST_TERMS]
        outs = [p.array() for p in self.adjoint.outputs]
        backward = _bind(self.adjoint, abuf, self.params, outs)
        # outputs: d_<name> for each of ``wrt`` (x0: the adjoint of the chunk's start)
        params = dict(zip(self.wrt, outs, strict=True))
        start = params.pop("x0")
        grads = {name: np.zeros(out.shape) for name, out in params.items()}
        for c in reversed(range(len(fwd.checkpoints))):
            abuf["x0"][:] = fwd.checkpoints[c]
            self._chunk_inputs(abuf, c, fwd.steps)
            backward()
            for name, out in params.items():
                grads[name] += out
            abuf["lam_end"][:] = start.reshape(-1)  # the previous chunk's end adjoint
        grads["x0"] = abuf["lam_end"].copy()
        cost = sum(abuf["term_weights"][i] * fwd.terms[t] for i, t in enumerate(COST_TERMS))
        return Gradient(float(cost), fwd.terms, grads, fwd.steps, len(fwd.checkpoints))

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
