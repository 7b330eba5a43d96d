"""``python -m runtime.compare``: the controllers side by side, same scenarios, same seeds.

Every controller flies the paper's scenario on the quasi-static plant and on the swinging
one at 1x, 2x and 3x pace (with its obstacle handling, then without), every fault
scenario, and the sampled-data cases; all on minimum-crackle waypoints (the load-aware
references need them, the others fly the same trajectory). Writes
``docs/comparison.md`` (the tables) and ``docs/figures/comparison.png`` (load error over
time), or into ``--out``. Runs in this process, one after the other.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from runtime.analysis.flight import fly as fly_run
from runtime.core.library import ROOT, Library, LibraryError
from runtime.io.cli import CommandParser
from runtime.scenario import (
    ZOH_KINDS,
    ScenarioError,
    effective_value,
    load_scenario,
    overrides_from_file,
    read_scenario_data,
)
from runtime.scenario.team import PAPER_AGENTS
from runtime.studies.compare_report import NSB, Row, figure, markdown
from runtime.studies.sampling import spectral_radius

#: The tuned gain sets (partial scenario files, each beside the search that produced it in
#: scenarios/search/).
GAINS = ROOT / "scenarios" / "gains"
#: Controller name -> the scenario overrides that select it, and its gains file (None: the
#: scenario's own gains, Table I's).
CONTROLLERS: dict[str, tuple[list[str], Path | None]] = {
    "paper": ([], None),
    # the paper's references (6) made tilt-aware, nothing else changed: Table I gains
    "paper_tilt": (
        [
            'controller="load_aware"',
            "load_aware.cable_lead=0.0",
            "load_aware.tilt_feedforward=true",
        ],
        None,
    ),
    "paper_tuned": ([], GAINS / "paper.toml"),
    # the load-aware references alone: the paper's loops and Table I gains
    "load_aware": (['controller="load_aware"'], None),
    # the load-aware controller as tuned (scenarios/gains/load_aware.toml)
    "load_aware_best": (['controller="load_aware"'], GAINS / "load_aware.toml"),
    "geometric": (['controller="geometric"'], GAINS / "geometric.toml"),
    # each of the three tuned by the gradient of whole runs from its search's best
    # (python -m runtime.tune scenarios/tuning/<name>.toml: the same scenarios and budget)
    "paper_gradient": ([], GAINS / "paper_gradient.toml"),
    "load_aware_gradient": (['controller="load_aware"'], GAINS / "load_aware_gradient.toml"),
    "geometric_gradient": (['controller="geometric"'], GAINS / "geometric_gradient.toml"),
}
#: The override that switches off the obstacle task of the NSB's controllers (``NSB``).
NO_OBSTACLE = "agents.common.controller.obstacle_gain=0"
#: The sampled-data cases: label -> (controller rate [Hz], RK4 step [s], noise [m, rad],
#: the shipped scenario of the case for the tuned load-aware controller).
SAMPLED = {
    "100 Hz, 1 mm / 1 mrad": (100, 0.002, 0.001, "zoh_100hz_noise.toml"),
    "200 Hz, 1 mm / 1 mrad": (200, 0.001, 0.001, "zoh_200hz_noise.toml"),
    "500 Hz, 1 mm / 1 mrad": (500, 0.0004, 0.001, "zoh_500hz_noise.toml"),
    "200 Hz, 3 mm / 3 mrad": (200, 0.001, 0.003, "zoh_200hz_noise3.toml"),
}
#: The tuned load-aware controller's sampled-data scenarios (its rate gains checked
#: against each sample period there), flown as a row of their own.
SAMPLED_SCENARIOS = ROOT / "scenarios" / "load_aware"


def controller_overrides(name: str) -> list[str]:
    """The overrides that select controller ``name``: its own, then its gains file's."""
    own, gains = CONTROLLERS[name]
    return [*own, *([] if gains is None else overrides_from_file(gains))]


def noise_overrides(std: float, agents: int = PAPER_AGENTS) -> list[str]:
    """Measurement noise of ``std`` [m, rad] on every agent's positions, angles and joints."""
    out = []
    for i in range(1, agents + 1):
        out += [f"agents.{i}.noise.{k}={std}" for k in ("position_std_m", "angle_std_rad")]
        out += [f"agents.{i}.noise.joint_std_rad={std}", f"agents.{i}.noise.seed={i}"]
    return out


#: The swing feedback's measurement (``[load_measurement]``): label -> overrides, flown by
#: the shipped configuration (``SHIPPED``) on the swinging plant.
MEASUREMENTS = {
    "markers, exact": [],
    "markers, 20 ms": ["load_measurement.delay_s=0.02"],
    "markers, 50 ms": ["load_measurement.delay_s=0.05"],
    "markers, 100 ms": ["load_measurement.delay_s=0.1"],
    "markers, noise 5 mm, 2 cm/s": [
        "load_measurement.position_std_m=0.005",
        "load_measurement.velocity_std_m_s=0.02",
    ],
    "cables, exact": ['load_measurement.source="cables"'],
    "cables, 20 ms, noise 2 mrad, 0.02 rad/s": [
        'load_measurement.source="cables"',
        "load_measurement.delay_s=0.02",
        "load_measurement.direction_std_rad=0.002",
        "load_measurement.direction_rate_std_rad_s=0.02",
    ],
}
MEASUREMENT_PACES = (1.0, 3.0)
#: Plant label -> base scenario.
PLANTS = {
    "quasi-static": ROOT / "scenarios" / "paper.toml",
    "swinging": ROOT / "scenarios" / "paper_swing.toml",
}
PACES = (1.0, 2.0, 3.0)
FAULTS = sorted((ROOT / "scenarios" / "faults").glob("*.toml"))
#: The load-aware configuration the shipped load-aware scenarios fly
#: (``scenarios/load_aware/``: its fault, sampled-data and measurement files).
SHIPPED = "load_aware_gradient"
#: Controllers that fly their own version of each fault scenario (the same fault and
#: criterion on the shipped configuration, its estimates' boxes moved with the fault's
#: mismatch): the file of the same name in this folder, with the controller's gains laid
#: over the shipped ones (``fault_overrides``).
OWN_FAULTS = {
    "load_aware_best": ROOT / "scenarios" / "load_aware" / "faults",
    SHIPPED: ROOT / "scenarios" / "load_aware" / "faults",
}


def fault_overrides(name: str, fault: Path) -> list[str]:
    """Overrides that make the shipped configuration's ``fault`` file fly ``name``'s gains.

    The values of ``name``'s gains file that differ from the shipped one's, and, for a key
    only the shipped one sets, the value the fault scenario takes without it (its own or
    the default): the faults' own boxes and start values come after the gains and stay.
    """
    if name == SHIPPED:
        return []
    mine = dict(o.split("=", 1) for o in overrides_from_file(CONTROLLERS[name][1]))
    shipped = dict(o.split("=", 1) for o in overrides_from_file(CONTROLLERS[SHIPPED][1]))
    out = [f"{k}={v}" for k, v in mine.items() if shipped.get(k) != v]
    plain = read_scenario_data(ROOT / "scenarios" / "faults" / fault.name)
    inherited = {k: effective_value(plain, k) for k in shipped if k not in mine}
    out += [f"{k}={json.dumps(v)}" for k, v in inherited.items() if v is not None]
    return out


#: The trajectory every controller flies.
PROFILE = 'trajectory.profile="minimum_crackle"'


def fly(path: Path, overrides: list[str], lib: Library) -> tuple[dict, np.ndarray, np.ndarray]:
    """Run one scenario; its metrics, the recorded times and the load position error [m]."""
    sc = load_scenario(path, overrides)
    run = fly_run(sc, lib)
    res, m = run.result, run.metrics
    err = np.linalg.norm(res.signals["load_pos"] - res.signals["load_pos_des"], axis=1)
    # each cable's top (its end-effector) against where the references place it
    settled = res.t >= sc.simulation.settle_time_s
    top = np.linalg.norm(res.signals["ee_pos"] - res.signals["ee_pos_des"], axis=-1)
    m["cable_top_rms_after_settle_m"] = (
        float(np.sqrt(np.mean(top[settled] ** 2))) if settled.any() else None
    )
    return m, res.t, err


def _supported(path: Path, controller: str) -> str:
    """Why ``controller`` cannot fly the scenario at ``path`` ("" if it can).

    A sampled scenario whose plant has no zero-order-hold loop of the controller's family
    (the manifest's ``<family>_zoh_chunk``, ``runtime.scenario.ZOH_KINDS``).
    """
    data = read_scenario_data(path)
    if data.get("simulation", {}).get("controller", "continuous") != "zoh":
        return ""
    plant = data.get("plant", "paper")
    family = next(
        (o.split("=", 1)[1].strip('"') for o in CONTROLLERS[controller][0]
         if o.startswith("controller=")),
        data.get("controller", "paper"),
    )  # fmt: skip
    if (plant if family == "paper" else f"{plant}_{family}") in ZOH_KINDS:
        return ""
    if plant == "paper":
        return "the quasi-static plant's zero-order-hold loop runs the paper's controller"
    return f"the {plant} plant has no zero-order-hold loop of the {family} controller"


def run_all(lib: Library, controllers: list[str], paces, faults, log) -> list[Row]:
    """Every case for every controller, in order; ``log`` gets one line per run.

    The paper's scenario on both plants at each pace, every controller with its own obstacle
    handling (the NSB's task; none for the geometric baseline), then all of them with none
    (``"... no obstacle task"``); then the fault scenarios.
    """
    cases = [
        (f"{plant} {pace:g}x", path, [f"trajectory.pace={pace}"], False)
        for plant, path in PLANTS.items()
        for pace in paces
    ]
    cases += [
        (f"{plant} {pace:g}x, no obstacle task", path, [f"trajectory.pace={pace}"], True)
        for plant, path in PLANTS.items()
        for pace in paces
    ]
    cases += [(f"fault {p.stem}", p, [], False) for p in faults]
    rows = []
    total = len(cases) * len(controllers)
    for case, path, extra, bare in cases:
        for ctl in controllers:
            why = _supported(path, ctl)
            if why:
                rows.append(Row(case, ctl, None, why))
                continue
            start = time.perf_counter()
            off = [NO_OBSTACLE] if bare and ctl in NSB else []
            overrides = [PROFILE, *controller_overrides(ctl), *extra, *off]
            flown, own = path, OWN_FAULTS.get(ctl)
            if case.startswith("fault") and own is not None and (own / path.name).exists():
                flown = own / path.name
                overrides = fault_overrides(ctl, path)
            m, t, err = fly(flown, overrides, lib)
            rows.append(Row(case, ctl, m, t=t, load_error=err))
            log(
                f"[{len(rows)}/{total}] {case:<34} {ctl:<16} {m['status']:<10} "
                f"{time.perf_counter() - start:5.1f} s"
            )
    return rows


def run_measurements(lib: Library, paces, log) -> list[Row]:
    """The shipped configuration on the swinging plant with each of ``MEASUREMENTS``."""
    rows = []
    total = len(paces) * len(MEASUREMENTS)
    for pace in paces:
        for label, extra in MEASUREMENTS.items():
            start = time.perf_counter()
            shipped = controller_overrides(SHIPPED)
            overrides = [PROFILE, *shipped, f"trajectory.pace={pace}"]
            m, t, err = fly(PLANTS["swinging"], [*overrides, *extra], lib)
            rows.append(Row(f"swinging {pace:g}x", label, m, t=t, load_error=err))
            log(
                f"[{len(rows)}/{total}] measurement {pace:g}x {label:<40} {m['status']:<10} "
                f"{time.perf_counter() - start:5.1f} s"
            )
    return rows


def run_sampled(lib: Library, controllers, log) -> list[Row]:
    """Each controller sampled at each rate of ``SAMPLED``, its inputs held (swinging plant).

    The 60 s paper scenario, seeded noise on every agent's measured positions, angles and
    joints; the scenario's criterion (the paper's bounds).
    """
    rows = []
    shipped = SHIPPED in controllers
    total = len(SAMPLED) * (len(controllers) + shipped)
    for label, (_, dt, std, scenario) in SAMPLED.items():
        runs = []
        for ctl in controllers:
            sampled = ['simulation.controller="zoh"', f"simulation.dt_s={dt}"]
            overrides = [PROFILE, *controller_overrides(ctl), *sampled, *noise_overrides(std)]
            runs.append((ctl, PLANTS["swinging"], overrides))
        if shipped:
            runs.append((f"{SHIPPED}, {scenario}", SAMPLED_SCENARIOS / scenario, []))
        for ctl, path, overrides in runs:
            start = time.perf_counter()
            m, t, err = fly(path, overrides, lib)
            m["sampling"] = spectral_radius(load_scenario(path, overrides), lib)
            rows.append(Row(label, ctl, m, t=t, load_error=err))
            log(
                f"[{len(rows)}/{total}] sampled {label:<24} {ctl:<16} {m['status']:<10} "
                f"{time.perf_counter() - start:5.1f} s"
            )
    return rows


def parser() -> argparse.ArgumentParser:
    """The command line (``--help``)."""
    p = CommandParser(
        "python -m runtime.compare",
        "Fly every controller over the paper's scenario (quasi-static and swinging plant, "
        "1x/2x/3x pace, with and without the obstacle task), the fault scenarios and the "
        "sampled-data cases; write a Markdown table and a figure.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=ROOT / "out" / "compare",
        help="folder for comparison.md and figures/comparison.png (default: out/compare/; "
        "make docs-compare writes docs/)",
    )
    p.add_argument(
        "--controllers",
        nargs="+",
        default=list(CONTROLLERS),
        choices=list(CONTROLLERS),
        help=f"controllers to compare, of {', '.join(CONTROLLERS)} (default: all)",
    )
    p.add_argument(
        "--no-faults", action="store_true", help="skip the fault scenarios (default: fly them)"
    )
    p.add_argument(
        "--no-measurements",
        action="store_true",
        help="skip the swing feedback's measurement table (default: fly it)",
    )
    p.add_argument(
        "--no-sampled",
        action="store_true",
        help="skip the sampled-data table (default: fly it)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    args = parser().parse_args(argv)
    try:
        lib = Library()
        rows = run_all(lib, args.controllers, PACES, [] if args.no_faults else FAULTS, print)
        measured = [] if args.no_measurements else run_measurements(lib, MEASUREMENT_PACES, print)
        sampled = [] if args.no_sampled else run_sampled(lib, args.controllers, print)
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    (args.out / "figures").mkdir(parents=True, exist_ok=True)
    figure(rows, args.out / "figures" / "comparison.png")
    (args.out / "comparison.md").write_text(markdown(rows, measured, sampled))
    print(f"tables in {args.out / 'comparison.md'}, figure in {args.out / 'figures'}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
