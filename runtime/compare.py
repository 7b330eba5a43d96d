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
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.cli import HelpFormatter
from runtime.flight import fly as fly_run
from runtime.library import ROOT, Library, LibraryError
from runtime.sampling import spectral_radius
from runtime.scenario import (
    ZOH_KINDS,
    ScenarioError,
    load_scenario,
    overrides_from_file,
    read_scenario_data,
)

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
}
#: Controllers whose obstacle task can be switched off (the NSB's subtask).
NSB = ("paper", "paper_tilt", "paper_tuned", "load_aware", "load_aware_best")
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


def noise_overrides(std: float, agents: int = 2) -> list[str]:
    """Measurement noise of ``std`` [m, rad] on every agent's positions, angles and joints."""
    out = []
    for i in range(1, agents + 1):
        out += [f"agents.{i}.noise.{k}={std}" for k in ("position_std_m", "angle_std_rad")]
        out += [f"agents.{i}.noise.joint_std_rad={std}", f"agents.{i}.noise.seed={i}"]
    return out


#: The swing feedback's measurement (``[load_measurement]``): label -> overrides, flown by
#: ``load_aware_best`` on the swinging plant.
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
#: Controllers that fly their own version of each fault scenario (the same fault and
#: criterion on the tuned configuration, its estimates' boxes moved with the fault's
#: mismatch): the file of the same name in this folder.
OWN_FAULTS = {"load_aware_best": ROOT / "scenarios" / "load_aware" / "faults"}
#: The trajectory every controller flies.
PROFILE = 'trajectory.profile="minimum_crackle"'


@dataclass
class Row:
    """One run of the comparison: what was flown and its figures (None: not applicable)."""

    case: str
    controller: str
    metrics: dict | None
    note: str = ""
    t: np.ndarray | None = None
    load_error: np.ndarray | None = None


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
                flown, overrides = own / path.name, []
            m, t, err = fly(flown, overrides, lib)
            rows.append(Row(case, ctl, m, t=t, load_error=err))
            log(
                f"[{len(rows)}/{total}] {case:<34} {ctl:<16} {m['status']:<10} "
                f"{time.perf_counter() - start:5.1f} s"
            )
    return rows


def run_measurements(lib: Library, paces, log) -> list[Row]:
    """``load_aware_best`` on the swinging plant with each measurement of ``MEASUREMENTS``."""
    rows = []
    total = len(paces) * len(MEASUREMENTS)
    for pace in paces:
        for label, extra in MEASUREMENTS.items():
            start = time.perf_counter()
            best = controller_overrides("load_aware_best")
            overrides = [PROFILE, *best, f"trajectory.pace={pace}"]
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
    shipped = "load_aware_best" in controllers
    total = len(SAMPLED) * (len(controllers) + shipped)
    for label, (_, dt, std, scenario) in SAMPLED.items():
        runs = []
        for ctl in controllers:
            sampled = ['simulation.controller="zoh"', f"simulation.dt_s={dt}"]
            overrides = [PROFILE, *controller_overrides(ctl), *sampled, *noise_overrides(std)]
            runs.append((ctl, PLANTS["swinging"], overrides))
        if shipped:
            runs.append((f"load_aware_best, {scenario}", SAMPLED_SCENARIOS / scenario, []))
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


def _cm(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:.2f}"


def _figures(m: dict) -> dict[str, str]:
    """The table's columns of one run."""
    lp = m["load_position_error"]
    swing = m.get("swing")
    if swing is not None:
        tension = min(swing["min_tension_n"])
        slack = str(sum(swing["slack_events"]))
        swing_rms = _cm(swing["rms_after_settle_m"])
        residual = _cm(swing["residual_rms_after_settle_m"])
    else:
        tension, slack, swing_rms, residual = m["tension_z_min_n"], "-", "-", "-"
    sampling = m.get("sampling")
    return {
        "status": m["status"],
        "load RMS [cm]": _cm(lp["after_settle"]["rms_m"]),
        "peak after step [cm]": _cm(lp.get("after_mass_step", {}).get("max_m")),
        "residual swing RMS [cm]": residual,
        "swing RMS [cm]": swing_rms,
        "min tension [N]": "n/a" if tension is None else f"{tension:.3f}",
        "slack events": slack,
        "closest [m]": f"{min(m['obstacle']['min_distance_m']):.3f}",
        "criterion": "PASS" if m["criterion"]["passed"] else "FAIL",
        "spectral radius": "n/a" if sampling is None else f"{sampling['radius']:.4f}",
    }


def _columns(with_criterion: bool) -> list[str]:
    cols = ["status", "load RMS [cm]", "peak after step [cm]", "residual swing RMS [cm]",
            "swing RMS [cm]", "min tension [N]", "slack events", "closest [m]"]  # fmt: skip
    return cols + ["criterion"] if with_criterion else cols


def _table(selected: list[Row], cols: list[str], second: str = "controller") -> str:
    lines = [
        f"| case | {second} | " + " | ".join(cols) + " |",
        "| --- | --- | " + " | ".join("---" for _ in cols) + " |",
    ]
    for r in selected:
        if r.metrics is None:
            cells = [f"n/a: {r.note}"] + ["n/a"] * (len(cols) - 1)
        else:
            figures = _figures(r.metrics)
            cells = [figures[c] for c in cols]
        lines.append(f"| {r.case} | {r.controller} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _why_geometric(rows: list[Row]) -> str:
    """Where the geometric baseline's load error comes from, measured.

    At 3x without the obstacle task, against the tuned load-aware controller ("" without
    both runs).
    """
    case = "swinging 3x, no obstacle task"
    by = {r.controller: r.metrics for r in rows if r.case == case and r.metrics is not None}
    if not {"geometric", "load_aware_best"} <= set(by):
        return ""
    top = {k: _cm(by[k]["cable_top_rms_after_settle_m"]) for k in ("geometric", "load_aware_best")}
    resid = {k: _cm(by[k]["swing"]["residual_rms_after_settle_m"]) for k in top}
    return (
        "Where the geometric baseline's load error comes from (swinging 3x, no obstacle\n"
        f"task): its cables' tops are {top['geometric']} cm RMS from where its references place\n"
        f"them (`load_aware_best`: {top['load_aware_best']} cm), while its cables hang as\n"
        f"planned from where the tops are (residual swing {resid['geometric']} cm;\n"
        f"`load_aware_best` {resid['load_aware_best']} cm): the payload follows the tops, and\n"
        "the cascade places them only through the payload's wrench loop and the cable-direction\n"
        'loop, where the NSB tracks each top as a reference (docs/model.md, "The geometric\n'
        'baseline").\n\n'
    )


def markdown(
    rows: list[Row], measured: list[Row] | None = None, sampled: list[Row] | None = None
) -> str:
    """The comparison tables as Markdown; ``measured``, ``sampled``: their tables' rows."""
    own = [r for r in rows if not r.case.startswith("fault") and "no obstacle" not in r.case]
    bare = [r for r in rows if "no obstacle" in r.case]
    fault_rows = [r for r in rows if r.case.startswith("fault")]
    text = (
        "# Controller comparison\n\n"
        "Generated by `python -m runtime.compare` (`make docs-compare`); do not edit by hand.\n"
        "Every controller flies the same scenario files with the same seeds, on minimum-crackle\n"
        "waypoints (the same waypoints and times as the scenario files). Controllers:\n\n"
        "* `paper`: the paper's, as written (Table I);\n"
        "* `paper_tilt`: the same with its references (6) made tilt-aware, nothing else\n"
        '  (`controller = "load_aware"`, `load_aware.cable_lead = 0`,\n'
        "  `load_aware.tilt_feedforward = true`; Table I);\n"
        "* `paper_tuned`: the paper's controller as written with the gains of\n"
        "  `scenarios/gains/paper.toml`;\n"
        "* `load_aware`: the load-aware references (cables along the force that moves the\n"
        "  payload) on the paper's NSB and loops, Table I;\n"
        "* `load_aware_best`: the tuned load-aware controller, `scenarios/gains/load_aware.toml`\n"
        "  (tilt-aware references, swing feedback, the joints' reactions cancelled, dead zones\n"
        "  on the adaptive laws, estimates projected into boxes);\n"
        "* `geometric`: the Lee-Sreenath-Kumar controller (`symbolic/geometric.py`) with the\n"
        "  gains of `scenarios/gains/geometric.toml`; it has no obstacle avoidance.\n\n"
        "Each tuned set is the best of the same random search (`scenarios/search/`: 300\n"
        "candidates, then 100 around the best; the same scenarios, objective and budget;\n"
        'docs/model.md, "Tuning"). Load RMS: the load position error after the settle time\n'
        "(5 s); peak after step: the largest error after the load-mass step; residual swing:\n"
        "the attachment points' offset from where the controller's references mean them to\n"
        "hang from the actual end-effectors (for the paper's references, vertical cables: the\n"
        "swing); swing: the payload's distance from the quasi-static pose of the same\n"
        "end-effectors; min tension: the smallest cable tension (quasi-static plant: its\n"
        "vertical part); closest: the smallest UAV-obstacle distance (r = 0.6 m); criterion:\n"
        "the scenario file's own.\n\n"
        "## The paper's scenario at 1x, 2x, 3x pace\n\n"
        "Each controller with its own obstacle handling (the NSB's task; the geometric\n"
        "baseline has none):\n\n"
        f"{_table(own, _columns(False))}\n\n"
        "Every controller with none (the NSB's obstacle task off): the same handling for all.\n\n"
        f"{_table(bare, _columns(False))}\n\n"
        f"{_why_geometric(bare)}"
        "## Fault scenarios (scenarios/faults/, quasi-static plant)\n\n"
        "`load_aware_best` flies `scenarios/load_aware/faults/`: the same faults and criteria\n"
        "on the tuned configuration (for the mismatches, its estimates' start and boxes moved\n"
        "by the same 50 %).\n\n"
        f"{_table(fault_rows, _columns(True))}\n\n"
        "![load error over time](figures/comparison.png)\n"
    )
    if sampled:
        cols = ["status", "load RMS [cm]", "peak after step [cm]", "residual swing RMS [cm]",
                "slack events", "closest [m]", "spectral radius", "criterion"]  # fmt: skip
        text += (
            "\n## Sampled data (zero-order hold, swinging plant, 60 s)\n\n"
            "Each controller computes its inputs every sample from a measurement with seeded\n"
            "Gaussian errors on the positions, attitude angles and joints, holds them, and\n"
            "advances its states by forward Euler; the plant's RK4 step is a fifth of the\n"
            "sample. Every controller flies its gains as tuned; the last row of each case is\n"
            "the tuned load-aware controller's own scenario of it (`scenarios/load_aware/`:\n"
            "at 100 Hz its command filter at 20 rad/s, checked against the sample period).\n"
            "Spectral radius: of the sampled loop linearised at the hover\n"
            "(`python -m runtime.sampling`; below 1: stable; 1.0000: the adaptive laws'\n"
            "directions of equilibria). Criterion: the paper's bounds.\n\n"
            f"{_table(sampled, cols, 'controller')}\n"
        )
    if measured:
        text += (
            "\n## What the swing feedback measures (`[load_measurement]`)\n\n"
            "`load_aware_best` on the swinging plant, the payload read by markers at the\n"
            "attachment points or from the cables' directions (docs/model.md), late by a\n"
            "first-order lag of the given time constant, with Gaussian errors per step\n"
            "(seed 0).\n\n"
            f"{_table(measured, _columns(False), 'measurement')}\n"
        )
    return text


def figure(rows: list[Row], path: Path) -> None:
    """Load position error over time: a panel per plant and pace, a line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pace_rows = [
        r for r in rows
        if r.metrics is not None and not r.case.startswith("fault") and "no obstacle" not in r.case
    ]  # fmt: skip
    cases = list(dict.fromkeys(r.case for r in pace_rows))
    plants = list(dict.fromkeys(c.rsplit(" ", 1)[0] for c in cases))
    paces = list(dict.fromkeys(c.rsplit(" ", 1)[1] for c in cases))
    fig, axes = plt.subplots(
        len(plants), len(paces), figsize=(4 * len(paces), 3 * len(plants)), squeeze=False
    )
    colors = {
        "paper": "tab:blue",
        "paper_tilt": "tab:purple",
        "paper_tuned": "tab:cyan",
        "load_aware": "tab:orange",
        "load_aware_best": "tab:red",
        "geometric": "tab:green",
    }
    for r in pace_rows:
        plant, pace = r.case.rsplit(" ", 1)
        ax = axes[plants.index(plant), paces.index(pace)]
        ax.semilogy(r.t, np.maximum(r.load_error, 1e-5), lw=0.8,
                    color=colors.get(r.controller), label=r.controller)  # fmt: skip
        ax.set_title(f"{plant} plant, {pace} pace", fontsize=9)
    for ax in axes.flat:
        ax.set_xlabel("t [s]")
        ax.set_ylabel("load position error [m]")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Load position error |p_L - p_L,d| of each controller (same scenarios)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parser() -> argparse.ArgumentParser:
    """The command line (``--help``)."""
    p = argparse.ArgumentParser(
        prog="python -m runtime.compare",
        formatter_class=HelpFormatter,
        description=(
            "Fly every controller over the paper's scenario (quasi-static and swinging plant, "
            "1x/2x/3x pace, with and without the obstacle task), the fault scenarios and the "
            "sampled-data cases; write a Markdown table and a figure."
        ),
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
