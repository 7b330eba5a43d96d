"""The command line of ``python -m runtime.campaign``."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from runtime.core.library import ROOT, Library, LibraryError
from runtime.io.cli import CommandParser
from runtime.scenario import (
    ScenarioError,
)
from runtime.studies.campaign.execute import read_runs, run_campaign
from runtime.studies.campaign.file import METRICS, Campaign, CampaignError, load_campaign
from runtime.studies.campaign.report import criterion_summary, plot_summary, status_line


def parser() -> CommandParser:
    """The command line (``--help``)."""
    parser = CommandParser(
        "python -m runtime.campaign",
        __doc__,
        "exit codes: 0 done; 2 bad input (campaign file, its scenario, options, library)",
    )
    parser.add_argument("campaign", type=Path, help="campaign TOML file")
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="local worker processes (the machine's cores)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (tcp://host:port); default: local processes",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: out/campaign/<name>/)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue a stopped campaign in its folder"
    )
    parser.add_argument(
        "--runs", type=int, default=None, help="number of runs instead of the file's runs"
    )
    parser.add_argument(
        "--batch",
        type=int,
        default=1,
        metavar="R",
        help="fly R runs at once in one loop, their agents in shared SIMD lanes, where they "
        "share a structure (the paper and swinging families; 2 to 8; 1: each alone). Each "
        "run's record is the one it has alone, but its wall time",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the distributions figure")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    args = parser().parse_args(argv)
    try:
        camp = load_campaign(args.campaign)
        if args.runs is not None:
            if args.runs < 1:
                raise CampaignError(f"--runs: expected a positive integer, got {args.runs}")
            camp = Campaign(**{**camp.__dict__, "runs": args.runs})
        if args.workers < 1:
            raise CampaignError(f"--workers: expected a positive integer, got {args.workers}")
        if not 1 <= args.batch <= 8:
            raise CampaignError(f"--batch: expected 1 to 8 runs, got {args.batch}")
        Library()
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out or ROOT / "out" / "campaign" / camp.name
    if (out / "runs.jsonl").exists() and not args.resume:
        print(
            f"error: {out / 'runs.jsonl'} exists: pass --resume to continue it, or another --out",
            file=sys.stderr,
        )
        return 2
    summary = run_campaign(
        camp, out, args.workers, args.scheduler, args.resume, not args.quiet, args.batch
    )
    if not args.no_plots:
        plot_summary(read_runs(out / "runs.jsonl"), out / "distributions.png",
                     summary["criterion"].get("limits"))  # fmt: skip
    print(
        f"campaign {camp.name}: {summary['runs']} runs ({status_line(summary['statuses'])}), "
        f"{summary['runs_per_s'] or 0:.1f} runs/s"
    )
    print(f"  {criterion_summary(camp, summary['criterion'])}")
    print(f"  {'metric':<26} {'min':>10} {'median':>10} {'p95':>10} {'max':>10}  worst run")
    for name, d in summary["metrics"].items():
        worst = summary["worst"][name][0]
        side = "largest" if METRICS[name] else "smallest"
        print(
            f"  {name:<26} {d['min']:>10.4g} {d['median']:>10.4g} {d['p95']:>10.4g} "
            f"{d['max']:>10.4g}  #{worst['index']} ({side}: {worst['value']:.4g})"
        )
    print("reproduce the worst run of each metric with the command in summary.json (worst)")
    print(f"results in {out}/")
    return 0
