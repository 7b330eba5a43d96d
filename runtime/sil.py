"""``python -m runtime.sil``: the packaged controller in C, flying the project's plant.

The program ``runtime/c/sil_main.c`` links the controller package
(``generated/package/paper``) and the plant of the zero-order-hold loop
(``paper_plant_period`` in ``generated/libacm.so``): every period it converts the state to
each agent's measurement, calls the reference generator and each agent's step, and runs the
plant's RK4 steps with the commands held. This module writes the program's input (the start
state, parameters, the trajectory and wind at every half step, the measurement noise),
flies the same scenario through the runtime's zero-order-hold loop, and compares the two.
In double precision they must be the same bits; the single-precision build (``-DACM_FLOAT``)
reports how far it strays.

    python -m runtime.sil [SCENARIO] [--duration S] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.cli import HelpFormatter, plain_help
from runtime.engine import ClosedLoop
from runtime.library import GENERATED, ROOT, Library, LibraryError
from runtime.package import AGENT_VECTORS
from runtime.records import unpack
from runtime.scenario import Scenario, ScenarioError, load_scenario
from runtime.simulate import initial_state, measurement_noise
from runtime.wind import stacked

DEFAULT_SCENARIO = ROOT / "scenarios" / "faults" / "zoh_200hz.toml"
PROGRAMS = {"double": GENERATED / "build" / "sil", "float": GENERATED / "build" / "sil_float"}
MAGIC = 0x314D4341
# how the input file gives each input of paper_plant_period (sil_main.c)
FIXED, SET_HERE, HALF_STEPS, PER_PERIOD = range(4)
SET_BY_PROGRAM = ("x", "t", "dt", "thrust", "torque", "joint_torque")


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
    if sc.plant != "paper" or sc.controller != "paper" or sc.simulation.controller != "zoh":
        raise ScenarioError(
            f"{sc.path}: simulation.controller: the software-in-the-loop run needs the paper "
            'plant and controller with simulation.controller = "zoh"'
        )


def _column(a: np.ndarray, shape: tuple[int, int], i: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=float).reshape(shape, order="F")
    return a[:, i] if i is not None else a.reshape(-1, order="F")


def write_input(path: Path, sc: Scenario, lib: Library, n_periods: int) -> np.ndarray:
    """The program's input file for ``n_periods`` periods of ``sc``; returns the start state."""
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    sub, dt = int(lib.manifest["zoh_substeps"]), sc.simulation.dt_s
    plant = lib.function("paper_plant_period")
    ports = {p.name: p for p in plant.inputs}
    n = len(sc.agents)
    t_half = np.arange(2 * sub * n_periods + 1) * (dt / 2)  # as ClosedLoop._fill_stages
    refs = np.zeros((ports["load_ref_stages"].shape[0], t_half.size), order="F")
    sc.trajectory.evaluate(t_half, out=refs.T)
    wind = np.zeros((ports["wind_stages"].shape[0], t_half.size), order="F")
    stacked([a.wind for a in sc.agents], t_half, rate=False, out=wind.T)
    noise = measurement_noise(sc, n_periods + 1)
    noise = np.zeros((n_periods, ports["noise"].size)) if noise is None else noise[:n_periods]
    out = [struct.pack("<5i", MAGIC, n_periods, sub, x0.size, n), struct.pack("<d", dt)]
    out.append(np.asarray(x0, "<f8").tobytes())
    for i in range(n):
        for name in AGENT_VECTORS:
            port = next(p for p in lib.function("agent_controller").inputs if p.name == name)
            shape = ports[name].shape if name in ports else port.shape
            column = _column(params[name], shape, i if shape[1] == n and n > 1 else None)
            out.append(column.astype("<f8").tobytes())
        out.append(np.asarray(sc.agents[i].initial.estimates(), "<f8").tobytes())
    out.append(np.asarray(params["load"], "<f8").reshape(-1).tobytes())
    out.append(struct.pack("<i", len(plant.inputs)))
    for p in plant.inputs:
        if p.name in SET_BY_PROGRAM:
            out.append(struct.pack("<i", SET_HERE))
        elif p.name == "load_ref_stages":
            out.append(struct.pack("<i", HALF_STEPS) + refs.T.astype("<f8").tobytes())
        elif p.name == "wind_stages":
            out.append(struct.pack("<i", HALF_STEPS) + wind.T.astype("<f8").tobytes())
        elif p.name == "noise":
            out.append(struct.pack("<i", PER_PERIOD) + noise.astype("<f8").tobytes())
        else:
            values = _column(params[p.name], p.shape).astype("<f8")
            out.append(struct.pack("<i", FIXED) + values.tobytes())
    path.write_bytes(b"".join(out))
    return x0


def run_program(
    precision: str, sc: Scenario, lib: Library, n_periods: int, yaw_jumps: bool = False
) -> SilRun:
    """Fly ``n_periods`` periods with the package built in ``precision`` (``PROGRAMS``).

    ``yaw_jumps``: each yaw reading is off by -2 pi, 0 or +2 pi in turn (a reading that
    wraps), which the package's unwrapping must absorb.
    """
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "input.bin", Path(tmp) / "states.bin"
        x0 = write_input(src, sc, lib, n_periods)
        done = subprocess.run(
            [str(PROGRAMS[precision]), str(src), str(dst)] + (["yaw-jumps"] if yaw_jumps else []),
            capture_output=True,
            text=True,
        )
        if done.returncode:
            raise RuntimeError(f"{PROGRAMS[precision].name} failed: {done.stderr.strip()}")
        x = np.fromfile(dst, dtype="<f8").reshape(n_periods, x0.size)
    timing = json.loads(done.stdout)
    return SilRun(np.vstack([x0, x]), timing["step_s"], timing["references_s"])


def run_runtime(sc: Scenario, lib: Library, n_periods: int) -> tuple[np.ndarray, ClosedLoop]:
    """The runtime's zero-order-hold run of ``sc``: its state at every period (periods + 1)."""
    params = sc.param_arrays(lib.parameter_fields)
    loop = ClosedLoop(
        lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, [a.wind for a in sc.agents], True
    )
    noise = measurement_noise(sc, n_periods + 1)
    duration = n_periods * loop.sub * sc.simulation.dt_s
    res = loop.run(initial_state(sc, lib, params), duration, record_every=loop.sub, noise=noise)
    return res.x, loop


def compare(sc: Scenario, lib: Library, duration: float | None = None) -> dict:
    """Both programs against the runtime's run; the figures ``make sil`` prints."""
    _check(sc)
    sub = int(lib.manifest["zoh_substeps"])
    horizon = sc.simulation.duration_s if duration is None else duration
    n_periods = int(round(horizon / sc.simulation.dt_s)) // sub
    x_runtime, loop = run_runtime(sc, lib, n_periods)
    runs = {p: run_program(p, sc, lib, n_periods) for p in PROGRAMS}
    t = np.arange(n_periods + 1) * sub * sc.simulation.dt_s
    sig = {p: unpack(loop.layout, loop.records(t, r.x)) for p, r in runs.items()}
    err = {p: np.linalg.norm(s["load_pos"] - s["load_pos_des"], axis=-1) for p, s in sig.items()}
    return {
        "periods": n_periods,
        "duration_s": n_periods * sub * sc.simulation.dt_s,
        "max_abs_difference_double": float(np.max(np.abs(runs["double"].x - x_runtime))),
        "identical_double": bool(np.array_equal(runs["double"].x, x_runtime)),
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
    parser = argparse.ArgumentParser(
        prog="python -m runtime.sil", description=plain_help(__doc__), formatter_class=HelpFormatter
    )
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
    print(
        f"software in the loop, {out['periods']} periods ({out['duration_s']:g} s) of "
        f"{sc.path.name}:\n"
        f"  double: largest difference from the runtime's zero-order-hold run "
        f"{out['max_abs_difference_double']:.3g}"
        f" ({'bit-identical' if out['identical_double'] else 'NOT bit-identical'})\n"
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
