"""The gradient of a run's cost with respect to every parameter vector, by a reverse sweep.

A gradient library (``python -m codegen --adjoint --kind paper``, built on first use by
``runtime.core.library.adjoint_library``) holds the family's exact-measurement chunk and its
adjoint chunk (``codegen/closed_loop/adjoint.py``). ``RunGradient.run`` integrates the run
chunk by chunk, keeping only each chunk's start state (its checkpoints), then sweeps back
from the last chunk to the first: each adjoint chunk integrates its chunk again from its
checkpoint, adds its steps' cost and turns the adjoint of its last state into that of its
first, collecting the parameters' gradients on the way. Memory is one state per chunk plus
one chunk's work, whatever the horizon. The cost is ``J = sum_k dt |p_load(t_k) - p_d(t_k)|^2``
[m^2 s] over the run's steps ``k = 1 ... n``: the load's position error squared, integrated.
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
ADJOINT_KINDS = ("paper", "swing")


@dataclass
class Gradient:
    """A run's cost and its gradient.

    ``cost``: J [m^2 s]; ``grads``: dJ/d(parameter vector) by input name, each shaped as the
    vector (one column per agent for a per-agent one), and ``x0``, dJ/d(start state);
    ``checkpoints``: the chunk start states kept.
    """

    cost: float
    grads: dict[str, np.ndarray]
    steps: int
    checkpoints: int


class RunGradient:
    """The cost of a run of family ``kind`` and its gradient, from the gradient library ``adj``.

    ``lib``: the main library (its chunk buffers' filling, as ``ClosedLoop``'s). The run is
    measured exactly (``<kind>_noiseless_*``) and flown continuously.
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
    ):
        if adj.manifest.get("adjoint") != {"kind": kind}:
            raise ValueError(f"{adj.directory}: not the gradient library of {kind}")
        self.loop = ClosedLoop(lib, kind, params, trajectory, dt, winds)
        if self.loop._projected:
            raise ValueError("the gradient is of a run measured exactly, without projection")
        self.dt, self.params = float(dt), params
        self.chunk = adj.function(f"{kind}_noiseless_chunk")
        self.adjoint = adj.function(f"{kind}_noiseless_adjoint_chunk")
        self.k = self.chunk.inputs[1].shape[1]
        self.wrt = [p.name.removeprefix("d_") for p in self.adjoint.outputs[1:]]

    def run(self, x0: np.ndarray, duration: float) -> Gradient:
        """J of the run of ``duration`` s from ``x0``, and its gradient (module docstring)."""
        n_steps = int(round(duration / self.dt))
        n_chunks = max(1, -(-n_steps // self.k))
        staged = ("t", "load_ref_half_steps", "wind_half_steps")
        buf = {p.name: p.array() for p in self.chunk.inputs if p.name in ("x0", *staged)}
        buf["dt"] = np.array([self.dt])
        xs = np.zeros((x0.size, self.k), order="F")
        forward = _bind(self.chunk, buf, self.params, [xs])
        checkpoints = np.zeros((n_chunks, x0.size))
        x = np.asarray(x0, float)
        for c in range(n_chunks):
            checkpoints[c] = x
            buf["x0"][:] = x
            self.loop._fill_stages(buf, c * self.k, self.k, None)
            forward()
            x = xs[:, -1]
        abuf = {**buf, "step_weights": np.zeros((1, self.k), order="F")}
        abuf["lam_end"] = np.zeros(x0.size)
        outs = [p.array() for p in self.adjoint.outputs]
        backward = _bind(self.adjoint, abuf, self.params, outs)
        # outputs: J, then d_<name> for each of ``wrt`` (x0: the adjoint of the chunk's start)
        params = dict(zip(self.wrt, outs[1:], strict=True))
        start = params.pop("x0")
        grads = {name: np.zeros(out.shape) for name, out in params.items()}
        cost = 0.0
        for c in reversed(range(n_chunks)):
            abuf["x0"][:] = checkpoints[c]
            self.loop._fill_stages(abuf, c * self.k, self.k, None)
            counted = min(self.k, n_steps - c * self.k)  # steps past the run weigh nothing
            abuf["step_weights"][:] = 0.0
            abuf["step_weights"][0, :counted] = self.dt
            backward()
            cost += float(outs[0].reshape(-1)[0])
            for name, out in params.items():
                grads[name] += out
            abuf["lam_end"][:] = start.reshape(-1)  # the previous chunk's end adjoint
        grads["x0"] = abuf["lam_end"].copy()
        return Gradient(cost, grads, n_steps, n_chunks)
