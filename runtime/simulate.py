"""``python -m runtime.simulate``: run a scenario end to end, write results, metrics, figures.

Writes into ``--out``: ``result.npz`` (SI units, time on axis 0, agents on axis 1;
docs/results.md), ``metrics.json`` (with the run's provenance) and the PNG figures.
Everything is first written to a temporary folder, then each file is moved into the
output folder (``metrics.json`` last); files it does not write are kept. The default
folder is out/<scenario name>/, or out/<name>-<run key>/ for a run with --set or
--duration; a folder that holds another run's results is refused without --force.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from runtime.analysis.flight import fly, scenario_library
from runtime.analysis.metrics import criterion_line
from runtime.core.engine import RunResult
from runtime.core.library import Library, LibraryError
from runtime.io.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_RUN_FAILED, CommandParser
from runtime.io.provenance import (
    OutputError,
    check_replaceable,
    default_folder,
    provenance,
    run_key,
)
from runtime.io.results import check_writable
from runtime.io.summary import summary, warnings
from runtime.scenario import DEFAULT_SCENARIO, Scenario, ScenarioError, load_scenario
from runtime.studies.sampling import describe as describe_sampling
from runtime.studies.sampling import spectral_radius

#: Exit code of ``python -m runtime.simulate`` beside the shared ones (README: Exit codes).
EXIT_CRITERION_FAILED = 3


def _shown(path: Path) -> str:
    """``path`` relative to the working folder when inside it (shorter to read and paste)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def parser() -> argparse.ArgumentParser:
    """The command line (``--help``)."""
    p = CommandParser(
        "python -m runtime.simulate",
        __doc__,
        (
            "exit codes:\n"
            "  0  the run completed and met its scenario's criterion\n"
            "  1  the run failed: diverged, non-finite, or stopped by a monitor\n"
            "  2  bad input: scenario, command line, library or output folder\n"
            "  3  the run completed but failed its scenario's criterion"
        ),
    )
    p.add_argument(
        "scenario_file",
        type=Path,
        nargs="?",
        metavar="SCENARIO",
        help="scenario TOML file, as with --scenario",
    )
    p.add_argument(
        "--scenario",
        type=Path,
        default=None,
        help="scenario TOML file (default: scenarios/paper.toml)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: out/<name>/, or out/<name>-<run key>/ with --set or "
        "--duration)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into an output folder that holds another run's results (the files "
        "this run writes are replaced, every other file is kept)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument(
        "--csv", action="store_true", help="also write the time series as timeseries.csv"
    )
    p.add_argument(
        "--replay",
        action="store_true",
        help="also write replay.html, the run in 3-D in a browser (python -m runtime.replay)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time [s] instead of the scenario's simulation.duration_s",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value (repeatable); VALUE in TOML syntax or a plain word, "
        "e.g. --set plant=design --set agents.common.controller.obstacle_gain=0",
    )
    return p


def _writers(args, sc: Scenario, res: RunResult, lib: Library) -> list:
    """The optional files of a run, as ``Run.write`` calls them with its folder."""
    writers = []
    if args.csv:
        from runtime.io.export import write_csv

        writers.append(lambda folder: write_csv(folder, lib))
    if args.replay:
        from runtime.viz.replay import write_replay

        kinematics = lib if sc.team_size is None else Library()  # a team's arms: the paper's
        writers.append(lambda folder: write_replay(folder, kinematics))
    if not args.no_plots:
        from runtime.viz.plots import make_figures

        names = lib.manifest["state"]["estimate_names"]
        writers.append(lambda folder: make_figures(folder, sc, res, names))
    return writers


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = parser()
    args = p.parse_args(argv)
    if args.scenario_file and args.scenario and args.scenario_file != args.scenario:
        p.error(f"two scenarios given: {args.scenario_file} and --scenario {args.scenario}")
    args.scenario = args.scenario_file or args.scenario or DEFAULT_SCENARIO
    try:
        sc = load_scenario(args.scenario, args.set, args.duration)
        lib = scenario_library(sc)
        out_dir = args.out or default_folder(sc.name, sc.path, args.set, args.duration)
        key = run_key(sc.path, args.set, args.duration)
        check_writable(out_dir)
        check_replaceable(out_dir, key, args.force)
    except (ScenarioError, LibraryError, OutputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for line in sc.warnings:
        print(f"warning: {_shown(sc.path)}: {line}", file=sys.stderr, flush=True)
    print(f"running {sc.name} ({_shown(sc.path)}), {sc.simulation.duration_s:g} s ...", flush=True)
    try:
        run = fly(sc, lib)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    res, stop, metrics = run.result, run.stop, run.metrics
    if sc.simulation.controller == "zoh":  # the gains against the sample period
        metrics["sampling"] = spectral_radius(sc, lib)
    metrics["provenance"] = provenance(sc.path, args.set, args.duration, lib)
    try:
        kept = run.write(out_dir, _writers(args, sc, res, lib))
    except OSError as exc:
        print(f"error: {out_dir}: cannot write output: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(summary(metrics))
    if "sampling" in metrics:
        print(f"  {describe_sampling(metrics['sampling'])}")
    crit = metrics["criterion"]
    print(f"  criterion: {criterion_line(crit)}", flush=True)  # before the warnings (stderr)
    for line in warnings(metrics):
        print(line, file=sys.stderr)
    code = EXIT_OK if crit["passed"] else EXIT_CRITERION_FAILED
    nf = metrics["non_finite"]
    if nf is not None:
        print(
            f"error: non-finite state at t = {nf['time_s']:.3f} s: "
            + (f"UAV{nf['agent']}, " if nf["agent"] else "")
            + f"{nf['quantity']} first; kept what was computed before it",
            file=sys.stderr,
        )
        code = EXIT_RUN_FAILED
    elif stop is not None:
        print(f"error: stopped at t = {res.stop_time:.2f} s: {stop.value}", file=sys.stderr)
        code = EXIT_RUN_FAILED
    elif res.stopped_early:
        code = EXIT_RUN_FAILED
    print(f"results in {_shown(out_dir)}/", flush=True)
    if kept:
        print(f"  kept, not rewritten by this run: {', '.join(kept)}", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
