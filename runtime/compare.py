"""``python -m runtime.compare``: the controllers side by side, same scenarios, same seeds.

Every controller flies the paper's scenario on the quasi-static plant and on the swinging
one at 1x, 2x and 3x pace, then every fault scenario; all on minimum-crackle waypoints
(the load-aware references need them, the others fly the same trajectory). Writes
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
from runtime.library import ROOT, Library, LibraryError
from runtime.scenario import ScenarioError, load_scenario
from runtime.simulate import apply_stop_conditions, compute_metrics, run_scenario

#: Controller name -> the scenario overrides that select it.
CONTROLLERS = {
    "paper": [],
    "load_aware": ['controller="load_aware"'],
    # with the swing feedback (docs/model.md): the measured payload's velocity, each
    # cable's swing rate
    "load_aware_fb": [
        'controller="load_aware"',
        "load_aware.feedback_velocity_per_s=1.0",
        "load_aware.feedback_swing_rate_per_s=2.0",
        "load_aware.feedback_swing_washout_rad_s=4.0",
    ],
    "geometric": ['controller="geometric"'],
}
#: The swing feedback's measurement (``[load_measurement]``): label -> overrides, flown by
#: ``load_aware_fb`` on the swinging plant.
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
    res, wall = run_scenario(sc, lib)
    res, stop, flags = apply_stop_conditions(sc, res)
    m = compute_metrics(sc, res, wall, stop, flags, lib.manifest["state"]["agent"])
    err = np.linalg.norm(res.signals["load_pos"] - res.signals["load_pos_des"], axis=1)
    return m, res.t, err


def _supported(path: Path, controller: str) -> str:
    """Why ``controller`` cannot fly the scenario at ``path`` ("" if it can)."""
    if controller != "paper" and "zoh" in path.stem:
        return "the zero-order-hold loop runs the paper's controller only"
    return ""


def _flies(path: Path, controller: str) -> bool:
    """Whether the case is in the comparison at all.

    The swing feedback needs the swinging payload's state: ``load_aware_fb`` flies the
    swinging plant only.
    """
    return controller != "load_aware_fb" or "swing" in path.stem


def run_all(lib: Library, controllers: list[str], paces, faults, log) -> list[Row]:
    """Every case for every controller, in order; ``log`` gets one line per run."""
    cases = [
        (f"{plant} {pace:g}x", path, [f"trajectory.pace={pace}"])
        for plant, path in PLANTS.items()
        for pace in paces
    ]
    cases += [(f"fault {p.stem}", p, []) for p in faults]
    rows = []
    total = sum(_flies(path, c) for _, path, _ in cases for c in controllers)
    for case, path, extra in cases:
        for ctl in [c for c in controllers if _flies(path, c)]:
            why = _supported(path, ctl)
            if why:
                rows.append(Row(case, ctl, None, why))
                continue
            start = time.perf_counter()
            m, t, err = fly(path, [PROFILE, *CONTROLLERS[ctl], *extra], lib)
            rows.append(Row(case, ctl, m, t=t, load_error=err))
            log(
                f"[{len(rows)}/{total}] {case:<22} {ctl:<11} {m['status']:<10} "
                f"{time.perf_counter() - start:5.1f} s"
            )
    return rows


def run_measurements(lib: Library, paces, log) -> list[Row]:
    """``load_aware_fb`` on the swinging plant with each measurement of ``MEASUREMENTS``."""
    rows = []
    total = len(paces) * len(MEASUREMENTS)
    for pace in paces:
        for label, extra in MEASUREMENTS.items():
            start = time.perf_counter()
            overrides = [PROFILE, *CONTROLLERS["load_aware_fb"], f"trajectory.pace={pace}"]
            m, t, err = fly(PLANTS["swinging"], [*overrides, *extra], lib)
            rows.append(Row(f"swinging {pace:g}x", label, m, t=t, load_error=err))
            log(
                f"[{len(rows)}/{total}] measurement {pace:g}x {label:<40} {m['status']:<10} "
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
    else:
        tension, slack, swing_rms = m["tension_z_min_n"], "-", "-"
    return {
        "status": m["status"],
        "load RMS [cm]": _cm(lp["after_settle"]["rms_m"]),
        "peak after step [cm]": _cm(lp.get("after_mass_step", {}).get("max_m")),
        "swing RMS [cm]": swing_rms,
        "min tension [N]": "n/a" if tension is None else f"{tension:.3f}",
        "slack events": slack,
        "closest [m]": f"{min(m['obstacle']['min_distance_m']):.3f}",
        "criterion": "PASS" if m["criterion"]["passed"] else "FAIL",
    }


def _columns(with_criterion: bool) -> list[str]:
    cols = ["status", "load RMS [cm]", "peak after step [cm]", "swing RMS [cm]",
            "min tension [N]", "slack events", "closest [m]"]  # fmt: skip
    return cols + ["criterion"] if with_criterion else cols


def markdown(rows: list[Row], measured: list[Row] | None = None) -> str:
    """The comparison tables as Markdown; ``measured``: the measurement table's rows."""

    def table(selected, with_criterion, second="controller"):
        cols = _columns(with_criterion)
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

    pace_rows = [r for r in rows if not r.case.startswith("fault")]
    fault_rows = [r for r in rows if r.case.startswith("fault")]
    return (
        "# Controller comparison\n\n"
        "Generated by `make compare` (`python -m runtime.compare`); do not edit by hand.\n"
        "Every controller flies the same scenario files with the same seeds, on minimum-crackle\n"
        "waypoints (the same waypoints and times as the scenario files). Controllers: `paper`\n"
        "(the paper's, unchanged), `load_aware` (its NSB and loops fed references that lead\n"
        "the payload, no swing feedback), `load_aware_fb` (the same with the swing feedback:\n"
        "`feedback_velocity_per_s = 1`, `feedback_swing_rate_per_s = 2`,\n"
        "`feedback_swing_washout_rad_s = 4`; swinging plant only), `geometric` (the\n"
        "Lee-Sreenath cascade with the arms\n"
        "held at rest, `symbolic/geometric.py`; it has no obstacle avoidance). Load RMS: the\n"
        "load position error after the settle time (5 s at 1x); peak after step: the largest\n"
        "error after the load-mass step; swing RMS: the payload's distance from the\n"
        "quasi-static pose of the same end-effectors after the settle time; min tension: the\n"
        "smallest cable tension (quasi-static plant: its vertical part); closest: the smallest\n"
        "UAV-obstacle distance (r = 0.6 m); criterion: the scenario file's own.\n\n"
        "## The paper's scenario at 1x, 2x, 3x pace\n\n"
        f"{table(pace_rows, False)}\n\n"
        "## Fault scenarios (scenarios/faults/, quasi-static plant)\n\n"
        f"{table(fault_rows, True)}\n\n"
        "![load error over time](figures/comparison.png)\n"
        + (
            "\n## What the swing feedback measures (`[load_measurement]`)\n\n"
            "`load_aware_fb` on the swinging plant, the payload read by markers at the\n"
            "attachment points or from the cables' directions (docs/model.md), late by a\n"
            "first-order lag of the given time constant, with Gaussian errors per step\n"
            "(seed 0).\n\n"
            f"{table(measured, False, 'measurement')}\n"
            if measured
            else ""
        )
    )


def figure(rows: list[Row], path: Path) -> None:
    """Load position error over time: a panel per plant and pace, a line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pace_rows = [r for r in rows if r.metrics is not None and not r.case.startswith("fault")]
    cases = list(dict.fromkeys(r.case for r in pace_rows))
    plants = list(dict.fromkeys(c.rsplit(" ", 1)[0] for c in cases))
    paces = list(dict.fromkeys(c.rsplit(" ", 1)[1] for c in cases))
    fig, axes = plt.subplots(
        len(plants), len(paces), figsize=(4 * len(paces), 3 * len(plants)), squeeze=False
    )
    colors = {
        "paper": "tab:blue",
        "load_aware": "tab:orange",
        "load_aware_fb": "tab:red",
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


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m runtime.compare",
        formatter_class=HelpFormatter,
        description=(
            "Fly every controller over the paper's scenario (quasi-static and swinging plant, "
            "1x/2x/3x pace) and the fault scenarios; write a Markdown table and a figure."
        ),
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "docs",
        help="folder for comparison.md and figures/comparison.png (default: docs/)",
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=list(CONTROLLERS),
        choices=list(CONTROLLERS),
        help=f"controllers to compare, of {', '.join(CONTROLLERS)} (default: all)",
    )
    parser.add_argument(
        "--no-faults", action="store_true", help="skip the fault scenarios (default: fly them)"
    )
    parser.add_argument(
        "--no-measurements",
        action="store_true",
        help="skip the swing feedback's measurement table (default: fly it)",
    )
    args = parser.parse_args(argv)
    try:
        lib = Library()
        rows = run_all(lib, args.controllers, PACES, [] if args.no_faults else FAULTS, print)
        measured = [] if args.no_measurements else run_measurements(lib, MEASUREMENT_PACES, print)
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    (args.out / "figures").mkdir(parents=True, exist_ok=True)
    figure(rows, args.out / "figures" / "comparison.png")
    (args.out / "comparison.md").write_text(markdown(rows, measured))
    print(f"tables in {args.out / 'comparison.md'}, figure in {args.out / 'figures'}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
