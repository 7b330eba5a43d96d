"""The benchmark's reference loop, and loops timed in turn against it.

A bare C loop over the generated step (compiled here), driven like ``runtime.benchmark``'s
simulate loop, so that the two are measured back to back.
"""

from __future__ import annotations

import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

from runtime.analysis.flight import measurement_noise, run_scenario
from runtime.core.library import ROOT
from runtime.core.wind import stacked

#: flags of the small driver of (b); the library it links is the one `make codegen` built

DRIVER_CFLAGS = ["-std=c99", "-O1"]


def median(xs):
    """The median of ``xs`` as a float."""
    return float(statistics.median(xs))


def step_name(sc, lib=None) -> str:
    """The step function the simulate loop integrates this scenario with (see engine).

    The exact-measurement step when there is no noise and ``lib`` has it (a team's has not).
    """
    quiet = measurement_noise(sc, 1) is None
    exact = f"{sc.kind}_noiseless_step"
    if quiet and (lib is None or exact in lib.function_names):
        return exact
    return f"{sc.kind}_step"


def step_inputs(lib, sc, params, n_steps):
    """Inputs of the scenario's step for ``n_steps`` steps: fixed by name, per-step arrays."""
    step = lib.function(step_name(sc, lib))
    rows = {p.name: p.shape[0] for p in step.inputs}
    dt = sc.simulation.dt_s
    ks = np.arange(n_steps)
    t_half = np.arange(2 * n_steps + 1) * dt / 2
    refs = sc.trajectory.evaluate(t_half, derivatives=rows["load_ref_stages"] // 5 - 1)
    winds, _ = stacked([a.wind for a in sc.agents], t_half)
    idx = np.stack([2 * ks, 2 * ks + 1, 2 * ks + 2], axis=1)
    per_step = {
        "t": (ks * dt)[:, None],
        "load_ref_stages": np.stack([refs[i].T.reshape(-1, order="F") for i in idx]),
        "wind_stages": np.stack([winds[i].T.reshape(-1, order="F") for i in idx]),
        "noise": np.zeros((n_steps, rows.get("noise", 0))),
    }
    fixed = {p.name: np.asarray(params[p.name], float) for p in step.inputs if p.name in params}
    fixed["dt"] = np.array([dt])
    return step, fixed, per_step


def bare_c_driver(lib, sc, params, x0, n_steps, work: Path):
    """(b): compile the driver and write its inputs; returns ``run(reps)`` and the build time.

    ``run(reps)`` runs the driver, which times ``reps`` repetitions in one process, and
    returns the times and the final state.
    """
    step, fixed, per_step = step_inputs(lib, sc, params, n_steps)
    names = [p.name for p in step.inputs]
    tag = step.name
    blob = work / f"{tag}_inputs.bin"
    with open(blob, "wb") as f:
        np.array([len(names)], np.int64).tofile(f)
        np.array([p.size for p in step.inputs], np.int64).tofile(f)
        np.array([1 if n in per_step else 0 for n in names], np.int64).tofile(f)
        np.array([n_steps], np.int64).tofile(f)
        for p in step.inputs:
            if p.name == "x":
                np.asarray(x0, float).tofile(f)
            elif p.name not in per_step:
                np.asfortranarray(fixed[p.name]).reshape(-1, order="F").astype(float).tofile(f)
        np.hstack([per_step[n] for n in names if n in per_step]).astype(float).tofile(f)
    exe = work / f"{tag}_loop"
    lib_dir = lib.directory
    start = time.perf_counter()
    subprocess.run(
        [
            "gcc",
            *DRIVER_CFLAGS,
            f"-DSTEP={step.name}",
            f"-DSTEP_WORK={step.name}_work",
            str(ROOT / "runtime" / "deploy" / "c" / "step_loop.c"),
            "-o",
            str(exe),
            f"-L{lib_dir}",
            "-lacm",
            f"-Wl,-rpath,{lib_dir}",
            "-lm",
        ],
        check=True,
    )
    build = time.perf_counter() - start

    def run(reps: int) -> tuple[list[float], np.ndarray]:
        final = work / f"{tag}_x_final.bin"
        out = subprocess.run(
            [str(exe), str(blob), str(final), str(reps)], check=True, capture_output=True, text=True
        )
        return [float(v) for v in out.stdout.split()], np.fromfile(final)

    return run, build


def interleaved(sc, lib, horizon: float, driver, reps: int) -> tuple[list, list, object, object]:
    """The simulate loop and the bare C loop in turn, one repetition of each per round.

    One round first is not counted (first-call costs: page faults, lazy binding, caches).
    Alternating keeps a slow spell of the machine from falling on one side of the ratio.
    """
    loop_times, bare_times, res, x_bare = [], [], None, None
    for rep in range(reps + 1):
        res, wall = run_scenario(sc, lib, horizon)
        times, x_bare = driver(1)
        if rep:
            loop_times.append(wall)
            bare_times += times
    return loop_times, bare_times, res, x_bare
