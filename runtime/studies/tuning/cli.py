"""``python -m runtime.tune TUNING.toml``: gains tuned by the exact gradient of whole runs.

A tuning file (``scenarios/tuning/``) names the scenarios every point flies (a weight
each, values of their own under ``set``), held-out scenarios flown only before and after,
the tuned keys with their bounds (``scale = "log"`` or ``"linear"``, ``tie``), the
objective's figures (``load_rms_m``, ``swing_residual_rms_m``, ``effort_rms_n_m``: RMS
values after the settle time) and penalties for limits (``tilt_max_rad``,
``tension_min_n``, ``clearance_min_m``: a weight times the mean squared excess), the
optimiser (``lbfgsb`` or ``ipopt``) and its iterations. The gradient of each scenario's
objective is a reverse sweep over the whole run in C (``runtime.core.adjoint``).

Writes into ``out/tune/<name>/``: ``evaluations.jsonl`` (every point evaluated, as it
finishes; ``--resume`` continues a stopped run from it), ``tuned.toml`` (the tuned values
as a partial scenario file, with the tuning's fixed keys), ``report.json`` and
``report.md`` (the objective per iteration, each scenario's and each held-out one's
metrics before and after, flown by the main library) and ``report.png``.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

from runtime.core.library import ROOT, Library, LibraryError
from runtime.io.cli import CommandParser
from runtime.scenario import ScenarioError
from runtime.studies.campaign.runs import run_values
from runtime.studies.search import overlay
from runtime.studies.tuning.file import Tuning, load_tuning
from runtime.studies.tuning.run import tune

#: The flown metrics the report compares before and after.
REPORTED = (
    "load_rms_m",
    "swing_residual_rms_m",
    "load_max_m",
    "max_roll_pitch_rad",
    "min_cable_tension_n",
    "min_obstacle_distance_m",
    "slack_events",
)


def _shown(path) -> str:
    path = Path(path)
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def flown(tuning: Tuning, values: dict) -> list[dict]:
    """Every scenario and held-out scenario flown with ``values``: status and metrics."""
    rows = []
    for group, entries in (("tuned", tuning.scenarios), ("held out", tuning.held_out)):
        for file, weight, own in entries:
            rec = run_values(file, {**own, **tuning.fixed, **values}, None, None)
            rows.append(
                {
                    "scenario": _shown(file),
                    "set": own,
                    "group": group,
                    "weight": weight,
                    "status": rec["status"],
                    "metrics": {k: rec["metrics"].get(k) for k in REPORTED},
                }
            )
    return rows


def _cell(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def markdown(tuning: Tuning, result: dict, before: list[dict], after: list[dict]) -> str:
    """The report: objective per iteration, the metrics before and after."""
    lines = [
        f"# Tuning {tuning.name}",
        "",
        f"`python -m runtime.tune {_shown(tuning.path)}`: {tuning.optimizer}, "
        f"{result['iterations']} iterations, {result['evaluations']} evaluations, "
        f"{result['elapsed_s']:.0f} s ({result['message']}).",
        "",
        f"Objective: {result['start']['value']:.6g} as written, "
        f"{result['tuned']['value']:.6g} tuned.",
        "",
        "| iteration | objective | evaluations | elapsed [s] |",
        "| --- | --- | --- | --- |",
    ]
    for h in result["history"]:
        lines.append(
            f"| {h['iteration']} | {_cell(h['value'])} | {h['evaluations']} | "
            f"{h['elapsed_s']:.1f} |"
        )
    lines += [
        "",
        "| scenario | group | status | " + " | ".join(REPORTED) + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in REPORTED) + " |",
    ]
    for b, a in zip(before, after, strict=True):
        own = f" ({len(b['set'])} values of its own)" if b["set"] else ""
        cells = [f"{_cell(b['metrics'][k])} → {_cell(a['metrics'][k])}" for k in REPORTED]
        lines.append(
            f"| {b['scenario']}{own} | {b['group']} | {b['status']} → {a['status']} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines) + "\n"


def figure(result: dict, before: list[dict], after: list[dict], path: Path) -> None:
    """The objective per iteration and each scenario's load RMS before and after."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    its = [0] + [h["iteration"] for h in result["history"]]
    vals = [result["start"]["value"]] + [h["value"] for h in result["history"]]
    ax1.semilogy(its, [np.nan if v is None else v for v in vals], "o-", ms=3)
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("objective")
    ax1.grid(True, alpha=0.3)
    names = [Path(b["scenario"]).stem + ("*" if b["group"] == "held out" else "") for b in before]
    x = np.arange(len(names))
    for shift, rows, label in ((-0.2, before, "as written"), (0.2, after, "tuned")):
        ax2.bar(x + shift, [r["metrics"]["load_rms_m"] or np.nan for r in rows], 0.4, label=label)
    ax2.set_xticks(x, names, rotation=30, ha="right", fontsize=7)
    ax2.set_ylabel("load RMS after settle [m]")
    ax2.legend(fontsize=8)
    ax2.set_title("* held out", fontsize=8, loc="right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def header(tuning: Tuning, result: dict, digest: str) -> str:
    """tuned.toml's comment: the tuning, its objective before and after."""
    lines = [
        f"The values tuned by {_shown(tuning.path)} (sha256 {digest[:16]}):",
        f"python -m runtime.tune, {tuning.optimizer}, {result['iterations']} iterations;",
        f"objective {result['start']['value']:.6g} as written, {result['tuned']['value']:.6g} "
        "tuned.",
        "A partial scenario file: list it in a scenario's base after the scenario it extends.",
    ]
    return "".join(f"# {line}\n" for line in lines)


def write_results(tuning: Tuning, result: dict, out: Path) -> tuple[list[dict], list[dict]]:
    """The scenarios flown before and after; ``report.*`` and ``tuned.toml`` into ``out``."""
    start_values = tuning.decode(tuning.start())
    before, after = flown(tuning, start_values), flown(tuning, result["tuned"]["values"])
    digest = hashlib.sha256(Path(tuning.path).read_bytes()).hexdigest()
    kept = ("iterations", "evaluations", "replayed", "message", "elapsed_s", "history")
    report = {
        "tuning": tuning.name,
        "file": _shown(tuning.path),
        "sha256": digest,
        "optimizer": tuning.optimizer,
        **{k: result[k] for k in kept},
        "objective_start": result["start"]["value"],
        "objective_tuned": result["tuned"]["value"],
        "values_start": start_values,
        "values_tuned": result["tuned"]["values"],
        "before": before,
        "after": after,
    }
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    (out / "report.md").write_text(markdown(tuning, result, before, after))
    figure(result, before, after, out / "report.png")
    (out / "tuned.toml").write_text(
        header(tuning, result, digest) + overlay({**tuning.fixed, **result["tuned"]["values"]})
    )
    return before, after


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = CommandParser(
        "python -m runtime.tune",
        __doc__,
        "exit codes: 0 tuned; 1 the start cannot be flown; 2 bad input",
    )
    parser.add_argument("tuning", type=Path, help="tuning TOML file")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: out/tune/<name>/)"
    )
    parser.add_argument("--resume", action="store_true", help="continue a stopped tuning")
    parser.add_argument(
        "--iterations", type=int, default=None, help="iterations instead of the file's"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (one scenario each; the machine's cores)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        if args.iterations is not None and args.iterations < 1:
            raise ScenarioError(f"--iterations: expected a positive integer, got {args.iterations}")
        if args.workers < 1:
            raise ScenarioError(f"--workers: expected a positive integer, got {args.workers}")
        tuning = load_tuning(args.tuning)
        Library()
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out or ROOT / "out" / "tune" / tuning.name
    if (out / "evaluations.jsonl").exists() and not args.resume:
        print(
            f"error: {out / 'evaluations.jsonl'} exists: pass --resume to continue it, or "
            "another --out",
            file=sys.stderr,
        )
        return 2
    try:
        result = tune(tuning, out, args.workers, args.resume, not args.quiet, args.iterations)
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    before, after = write_results(tuning, result, out)
    print(
        f"tuning {tuning.name}: objective {result['start']['value']:.6g} -> "
        f"{result['tuned']['value']:.6g} in {result['iterations']} iterations, "
        f"{result['elapsed_s']:.0f} s"
    )
    for b, a in zip(before, after, strict=True):
        print(
            f"  {Path(b['scenario']).name} ({b['group']}): load_rms_m "
            f"{_cell(b['metrics']['load_rms_m'])} -> {_cell(a['metrics']['load_rms_m'])}"
        )
    print(f"results in {_shown(out)}/ (tuned.toml: the tuned values)")
    return 0
