"""``python -m runtime.sil``: a packaged controller in C, flying the project's plant.

The program ``runtime/deploy/c/sil_main.c`` links a controller package and the plant of the
zero-order-hold loop from ``generated/libacm.so``: the paper's package
(``generated/package/paper``) on ``paper_plant_period`` for the paper's controller on the
quasi-static plant, the load-aware one (``generated/package/load_aware``) on
``swing_load_aware_plant_period`` for the load-aware controller on the swinging plant.
Every period it converts the state to each agent's measurement (and, load-aware, the
payload's as the swing feedback's sensor reads it, ``swing_load_aware_measurement``),
calls the reference generator and each agent's step, and runs the plant's RK4 steps with
the commands held. This module writes the program's input (the start state, parameters,
the trajectory and wind at every half step, the measurement noise), flies the same
scenario through the runtime's zero-order-hold loop, and compares the two. In double
precision both packages must give the same bits; the single-precision builds
(``-DACM_FLOAT``) report how far they stray.

    python -m runtime.sil [SCENARIO] [--duration S] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.analysis.flight import initial_state, measurement_noise
from runtime.core.engine import ClosedLoop
from runtime.core.library import GENERATED, ROOT, Library, LibraryError
from runtime.core.records import unpack
from runtime.core.wind import stacked
from runtime.deploy.package import AGENT_VECTORS
from runtime.io.cli import CommandParser
from runtime.scenario import Scenario, ScenarioError, load_scenario

DEFAULT_SCENARIO = ROOT / "scenarios" / "faults" / "zoh_200hz.toml"
#: Scenario kind -> the package it flies, the plant period and the program's sensor function.
PACKAGES = {
    "paper": ("paper", "paper_plant_period", None),
    "swing_load_aware": ("load_aware", "swing_load_aware_plant_period",
                         "swing_load_aware_measurement"),
}  # fmt: skip
PRECISIONS = ("double", "float")
MAGIC = 0x324D4341
# how the input file gives each input of a library function (sil_main.c)
FIXED, SET_HERE, HALF_STEPS, PER_PERIOD = range(4)
SET_BY_PROGRAM = ("x", "t", "dt", "thrust", "torque", "joint_torque")


def program(kind: str, precision: str) -> Path:
    """The built program for scenario kind ``kind`` in ``precision`` (``PRECISIONS``)."""
    package = PACKAGES[kind][0]
    stem = "sil" if package == "paper" else f"sil_{package}"
    return GENERATED / "build" / (stem if precision == "double" else f"{stem}_float")


class ProgramError(RuntimeError):
    """The software-in-the-loop program stopped with an error."""


@dataclass
class SilRun:
    """States after every controller period (periods, n_x) and the controller's timing."""

    x: np.ndarray
    step_s: float
    references_s: float


def build() -> None:
    """Build both programs (``make sil-build``; nothing to do when they are up to date)."""
    cmd = ["make", "-s", "--no-print-directory", "sil-build", f"PY={sys.executable}"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode:
        raise LibraryError("building the software-in-the-loop program failed:\n" + done.stderr)


def _check(sc: Scenario) -> None:
    if sc.kind not in PACKAGES or sc.simulation.controller != "zoh":
        raise ScenarioError(
            f"{sc.path}: simulation.controller: the software-in-the-loop run needs the paper's "
            "controller on the paper's plant or the load-aware one on the swinging plant, with "
            'simulation.controller = "zoh"'
        )


def _column(a: np.ndarray, shape: tuple[int, int], i: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=float).reshape(shape, order="F")
    return a[:, i] if i is not None else a.reshape(-1, order="F")


def _function_inputs(fn, params: dict, staged: dict) -> list[bytes]:
    """The blocks of ``fn``'s inputs: set by the program, staged, or fixed parameters."""
    out = [struct.pack("<i", len(fn.inputs))]
    for p in fn.inputs:
        if p.name in SET_BY_PROGRAM:
            out.append(struct.pack("<i", SET_HERE))
        elif p.name in staged:
            kind, values = staged[p.name]
            out.append(struct.pack("<i", kind) + values.astype("<f8").tobytes())
        else:
            values = _column(params[p.name], p.shape).astype("<f8")
            out.append(struct.pack("<i", FIXED) + values.tobytes())
    return out


def write_input(path: Path, sc: Scenario, lib: Library, n_periods: int) -> np.ndarray:
    """The program's input file for ``n_periods`` periods of ``sc``; returns the start state."""
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    sub, dt = int(lib.manifest["zoh_substeps"]), sc.simulation.dt_s
    _, plant_name, sensor_name = PACKAGES[sc.kind]
    plant = lib.function(plant_name)
    ports = {p.name: p for p in plant.inputs}
    n = len(sc.agents)
    t_half = np.arange(2 * sub * n_periods + 1) * (dt / 2)  # as ClosedLoop.fill_stages
    refs = np.zeros((ports["load_ref_stages"].shape[0], t_half.size), order="F")
    sc.trajectory.evaluate(t_half, out=refs.T)
    wind = np.zeros((ports["wind_stages"].shape[0], t_half.size), order="F")
    stacked([a.wind for a in sc.agents], t_half, rate=False, out=wind.T)
    noise = measurement_noise(sc, n_periods + 1, ports["noise"].size // n)
    noise = np.zeros((n_periods, ports["noise"].size)) if noise is None else noise[:n_periods]
    blocks = lib.manifest["state"]["blocks"].get(sc.kind, {})
    filt = blocks.get("reference_filter", [0, 0])
    lag = blocks.get("measurement_lag", [-1, -1])
    header = (MAGIC, n_periods, sub, x0.size, n, ports["noise"].size // n, filt[0],
              filt[1] - filt[0], lag[0])  # fmt: skip
    out = [struct.pack("<9i", *header), struct.pack("<d", dt)]
    out.append(np.asarray(x0, "<f8").tobytes())
    for i in range(n):
        for name in AGENT_VECTORS:
            port = next(p for p in lib.function("agent_controller").inputs if p.name == name)
            shape = ports[name].shape if name in ports else port.shape
            column = _column(params[name], shape, i if shape[1] == n and n > 1 else None)
            out.append(column.astype("<f8").tobytes())
        out.append(np.asarray(sc.agents[i].initial.estimates(), "<f8").tobytes())
    generator = "load" if sensor_name is None else "load_aware"
    out.append(np.asarray(params[generator], "<f8").reshape(-1).tobytes())
    staged = {"load_ref_stages": (HALF_STEPS, refs.T), "wind_stages": (HALF_STEPS, wind.T),
              "noise": (PER_PERIOD, noise)}  # fmt: skip
    out += _function_inputs(plant, params, staged)
    if sensor_name is not None:  # each cable's measurement error: the rows below q's
        rows = ports["noise"].size // n
        cable = noise.reshape(n_periods, n, rows)[:, :, rows - 6 :]
        sensor = lib.function(sensor_name)
        out += _function_inputs(sensor, params, {"cable_noise": (PER_PERIOD, cable)})
    path.write_bytes(b"".join(out))
    return x0


def run_program(
    precision: str, sc: Scenario, lib: Library, n_periods: int, yaw_jumps: bool = False
) -> SilRun:
    """Fly ``n_periods`` periods with the package built in ``precision`` (``PROGRAMS``).

    ``yaw_jumps``: each yaw reading is off by -2 pi, 0 or +2 pi in turn (a reading that
    wraps), which the package's unwrapping must absorb.
    """
    exe = program(sc.kind, precision)
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "input.bin", Path(tmp) / "states.bin"
        x0 = write_input(src, sc, lib, n_periods)
        done = subprocess.run(
            [str(exe), str(src), str(dst)] + (["yaw-jumps"] if yaw_jumps else []),
            capture_output=True,
            text=True,
        )
        if done.returncode:
            raise ProgramError(f"{exe.name} failed: {done.stderr.strip()}")
        x = np.fromfile(dst, dtype="<f8").reshape(n_periods, x0.size)
    timing = json.loads(done.stdout)
    return SilRun(np.vstack([x0, x]), timing["step_s"], timing["references_s"])


def run_runtime(sc: Scenario, lib: Library, n_periods: int) -> tuple[np.ndarray, ClosedLoop]:
    """The runtime's zero-order-hold run of ``sc``: its state at every period (periods + 1)."""
    params = sc.param_arrays(lib.parameter_fields)
    loop = ClosedLoop(
        lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, [a.wind for a in sc.agents], True
    )
    noise = measurement_noise(sc, n_periods + 1, loop.n_noise // len(sc.agents))
    duration = n_periods * loop.sub * sc.simulation.dt_s
    res = loop.run(initial_state(sc, lib, params), duration, record_every=loop.sub, noise=noise)
    return res.x, loop


def _load_error(loop: ClosedLoop, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    s = unpack(loop.layout, loop.records(t, x))
    return np.linalg.norm(s["load_pos"] - s["load_pos_des"], axis=-1)


def compare(sc: Scenario, lib: Library, duration: float | None = None) -> dict:
    """Both programs against the runtime's run; the figures ``make sil`` prints."""
    _check(sc)
    sub = int(lib.manifest["zoh_substeps"])
    horizon = sc.simulation.duration_s if duration is None else duration
    n_periods = int(round(horizon / sc.simulation.dt_s)) // sub
    x_runtime, loop = run_runtime(sc, lib, n_periods)
    runs = {p: run_program(p, sc, lib, n_periods) for p in PRECISIONS}
    t = np.arange(n_periods + 1) * sub * sc.simulation.dt_s
    sig = {p: unpack(loop.layout, loop.records(t, r.x)) for p, r in runs.items()}
    err = {p: np.linalg.norm(s["load_pos"] - s["load_pos_des"], axis=-1) for p, s in sig.items()}
    return {
        "package": PACKAGES[sc.kind][0],
        "periods": n_periods,
        "duration_s": n_periods * sub * sc.simulation.dt_s,
        "max_abs_difference_double": float(np.max(np.abs(runs["double"].x - x_runtime))),
        "identical_double": bool(np.array_equal(runs["double"].x, x_runtime)),
        "load_rms_m": {
            "runtime": float(np.sqrt(np.mean(_load_error(loop, t, x_runtime) ** 2))),
            **{p: float(np.sqrt(np.mean(e**2))) for p, e in err.items()},
        },
        "float_max_state_difference": float(np.max(np.abs(runs["float"].x - x_runtime))),
        "float_max_load_position_difference_m": float(
            np.max(np.linalg.norm(sig["float"]["load_pos"] - sig["double"]["load_pos"], axis=-1))
        ),
        "load_error_max_m": {p: float(e.max()) for p, e in err.items()},
        "step_s": {p: r.step_s for p, r in runs.items()},
        "references_s": {p: r.references_s for p, r in runs.items()},
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = CommandParser("python -m runtime.sil", __doc__)
    parser.add_argument("scenario", nargs="?", type=Path, default=DEFAULT_SCENARIO)
    parser.add_argument("--duration", type=float, default=None, metavar="S")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    try:
        sc = load_scenario(args.scenario, args.set, args.duration)
        lib = Library()
        build()
        out = compare(sc, lib)
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ProgramError as exc:  # the program stopped: a controller returned an error code
        print(f"error: {exc}", file=sys.stderr)
        return 1
    verdict = "bit-identical" if out["identical_double"] else "NOT bit-identical"
    rms = out["load_rms_m"]
    print(
        f"software in the loop, the {out['package']} package, {out['periods']} periods "
        f"({out['duration_s']:g} s) of {sc.path.name}:\n"
        f"  double: largest difference from the runtime's zero-order-hold run "
        f"{out['max_abs_difference_double']:.3g} ({verdict})\n"
        f"  load RMS: runtime {100 * rms['runtime']:.4f} cm, double {100 * rms['double']:.4f} cm, "
        f"float {100 * rms['float']:.4f} cm\n"
        f"  float:  largest state difference {out['float_max_state_difference']:.3g}, "
        f"load position {1e3 * out['float_max_load_position_difference_m']:.3g} mm\n"
        f"  largest load error: double {100 * out['load_error_max_m']['double']:.3g} cm, "
        f"float {100 * out['load_error_max_m']['float']:.3g} cm\n"
        f"  one agent's step: double {1e6 * out['step_s']['double']:.3g} us, "
        f"float {1e6 * out['step_s']['float']:.3g} us"
    )
    return 0 if out["identical_double"] else 1


if __name__ == "__main__":
    sys.exit(main())
