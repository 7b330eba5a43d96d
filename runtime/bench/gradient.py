"""(i) of the benchmark: the gradient of a whole run against the run itself.

For each family, its scenario flown over its whole duration by the main library's loop
(``ClosedLoop.run``, as ``python -m runtime.simulate`` flies it) and the gradient of the
run's cost with respect to every parameter vector at once (``RunGradient.run``: the forward
pass with the cost terms, then the reverse sweep), interleaved in one process, with the
forward sensitivities of one pass's directions (``RunGradient.tangent``, as many as
``RunGradient.directions``); and the peak memory of a fresh process that computes the
gradient alone.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from runtime.analysis.flight import initial_state, measurement_noise
from runtime.core.adjoint import RunGradient
from runtime.core.engine import ClosedLoop
from runtime.core.library import ROOT, Library, adjoint_library
from runtime.scenario import load_scenario

#: family -> scenario: the paper's controller as written, and the load-aware configuration
#: (projection and dead zones) on the swinging plant.
GRADIENT_SCENARIOS = {
    "paper": ROOT / "scenarios" / "paper.toml",
    "swing_load_aware": ROOT / "scenarios" / "load_aware" / "best.toml",
}
#: Every term weighted: the tuning's objective needs no fewer sweeps.
WEIGHTS = {"load_error_m2": 1.0, "swing_residual_m2": 1.0, "tilt_excess_rad2": 1.0}


def _setup(path, lib: Library):
    sc = load_scenario(path)
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    winds = [a.wind for a in sc.agents]
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, winds)
    rg = RunGradient(adjoint_library(sc.kind), lib, sc.kind, params, sc.trajectory,
                     sc.simulation.dt_s, winds, settle_s=sc.simulation.settle_time_s)  # fmt: skip
    n_macro = int(round(sc.simulation.duration_s / sc.simulation.dt_s)) + 1
    noise = measurement_noise(sc, n_macro, loop.n_noise // len(sc.agents))
    return sc, x0, loop, rg, noise


def bench_gradient(reps: int, lib: Library | None = None, duration_s: float | None = None) -> dict:
    """Per family: the run's and the gradient's times [s], their ratios, the peak memory.

    ``duration_s``: the runs' length instead of the scenarios' (their whole 60 s).
    """
    lib = lib or Library()
    out = {}
    for kind, path in GRADIENT_SCENARIOS.items():
        sc, x0, loop, rg, noise = _setup(path, lib)
        duration = sc.simulation.duration_s if duration_s is None else duration_s
        run_s, grad_s, tangent_s = [], [], []
        rng = np.random.default_rng(0)
        directions = [{"x0": 1e-3 * rng.standard_normal(x0.size)}
                      for _ in range(rg.directions)]  # fmt: skip
        for _ in range(reps):
            t = time.perf_counter()
            loop.run(x0, duration, sc.simulation.record_every, noise=noise)
            run_s.append(time.perf_counter() - t)
            t = time.perf_counter()
            g = rg.run(x0, duration, WEIGHTS, noise)
            grad_s.append(time.perf_counter() - t)
            t = time.perf_counter()
            rg.tangent(x0, duration, directions, noise)
            tangent_s.append(time.perf_counter() - t)
        n_params = sum(int(np.size(v)) for k, v in g.grads.items() if k != "x0")
        out[kind] = {
            "scenario": str(path.relative_to(ROOT)),
            "duration_s": duration,
            "run_s": run_s,
            "gradient_s": grad_s,
            "ratio": [b / a for a, b in zip(run_s, grad_s, strict=True)],
            "tangent_s": tangent_s,
            "tangent_directions": rg.directions,
            "tangent_ratio": [b / a for a, b in zip(run_s, tangent_s, strict=True)],
            "checkpoints": g.checkpoints,
            "parameters": n_params,
            "peak_memory_mb": gradient_peak_memory_mb(kind, duration),
        }
    return out


def gradient_peak_memory_mb(kind: str, duration_s: float) -> float:
    """Peak resident memory [MB] of a fresh process computing family ``kind``'s gradient."""
    code = (
        "import resource, sys; from runtime.bench.gradient import GRADIENT_SCENARIOS, WEIGHTS, "
        "_setup; from runtime.core.library import Library; "
        f"sc, x0, loop, rg, noise = _setup(GRADIENT_SCENARIOS[{kind!r}], Library()); "
        f"rg.run(x0, {duration_s!r}, WEIGHTS, noise); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True)  # fmt: skip
    return int(res.stderr.strip().splitlines()[-1]) / 1024


if __name__ == "__main__":
    import json

    print(json.dumps(bench_gradient(int(sys.argv[1]) if len(sys.argv) > 1 else 3), indent=1))
