"""The comparison's report: its Markdown tables and its figure (``runtime.compare``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.io.figures import save_figure

#: The tuned gain sets (partial scenario files, each beside the search that produced it in
#: scenarios/search/).

#: Controllers whose obstacle task can be switched off (the NSB's subtask).
NSB = (
    "paper",
    "paper_tilt",
    "paper_tuned",
    "load_aware",
    "load_aware_best",
    "paper_gradient",
    "load_aware_gradient",
)


@dataclass
class Row:
    """One run of the comparison: what was flown and its figures (None: not applicable)."""

    case: str
    controller: str
    metrics: dict | None
    note: str = ""
    t: np.ndarray | None = None
    load_error: np.ndarray | None = None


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


#: The controllers of the comparison, as its text lists them.
CONTROLLERS_TEXT = (
    "* `paper`: the paper's, as written (Table I);\n"
    "* `paper_tilt`: the same with its references (6) made tilt-aware, nothing else\n"
    '  (`controller = "load_aware"`, `load_aware.cable_lead = 0`,\n'
    "  `load_aware.tilt_feedforward = true`; Table I);\n"
    "* `paper_tuned`: the paper's controller as written with the gains of\n"
    "  `scenarios/gains/paper.toml`;\n"
    "* `load_aware`: the load-aware references (cables along the force that moves the\n"
    "  payload) on the paper's NSB and loops, Table I;\n"
    "* `load_aware_best`: the load-aware controller tuned by the random search,\n"
    "  `scenarios/gains/load_aware.toml` (tilt-aware references, swing feedback, the\n"
    "  joints' reactions cancelled, dead zones on the adaptive laws, estimates projected\n"
    "  into boxes);\n"
    "* `geometric`: the Lee-Sreenath-Kumar controller (`symbolic/geometric.py`) with the\n"
    "  gains of `scenarios/gains/geometric.toml`; it has no obstacle avoidance;\n"
    "* `paper_gradient`, `load_aware_gradient`, `geometric_gradient`: `paper_tuned`,\n"
    "  `load_aware_best` and `geometric` tuned further by the gradient of whole runs\n"
    "  (`python -m runtime.tune scenarios/tuning/<name>.toml`: the same scenarios, 1x, 2x\n"
    "  and 3x on the swinging plant and 1x sampled at 200 Hz with noise, objective,\n"
    "  penalties and budget for all three; `scenarios/gains/<name>_gradient.toml`);\n"
    "  `load_aware_gradient` is the configuration the load-aware scenario files ship\n"
    "  (`scenarios/load_aware/`).\n\n"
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
        f"{CONTROLLERS_TEXT}"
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
        "`load_aware_gradient` flies `scenarios/load_aware/faults/`: the same faults and\n"
        "criteria on the shipped configuration (for the mismatches, its estimates' start and\n"
        "boxes moved by the same 50 %); `load_aware_best` the same files with its own gains.\n\n"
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
            "the shipped load-aware configuration's own scenario of it (`scenarios/load_aware/`,\n"
            "its rate gains checked against each sample period there).\n"
            "Spectral radius: of the sampled loop linearised at the hover\n"
            "(`python -m runtime.sampling`; below 1: stable; 1.0000: the adaptive laws'\n"
            "directions of equilibria). Criterion: the paper's bounds.\n\n"
            f"{_table(sampled, cols, 'controller')}\n"
        )
    if measured:
        text += (
            "\n## What the swing feedback measures (`[load_measurement]`)\n\n"
            "`load_aware_gradient` on the swinging plant, the payload read by markers at the\n"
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
        "paper_gradient": "tab:gray",
        "load_aware_gradient": "tab:brown",
        "geometric_gradient": "tab:olive",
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
    save_figure(fig, path)
