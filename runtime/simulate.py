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
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from runtime.cli import HelpFormatter, plain_help
from runtime.engine import RunResult
from runtime.flight import fly, scenario_library
from runtime.library import ROOT, Library, LibraryError
from runtime.metrics import VDOT_BOUND, criterion_line
from runtime.provenance import (
    OutputError,
    check_replaceable,
    default_folder,
    provenance,
    run_key,
)
from runtime.sampling import describe as describe_sampling
from runtime.sampling import spectral_radius
from runtime.scenario import Scenario, ScenarioError, load_scenario

DEFAULT_SCENARIO = ROOT / "scenarios" / "paper.toml"


def result_arrays(
    sc: Scenario, res: RunResult, lib: Library, metrics: dict | None = None
) -> dict[str, np.ndarray]:
    """The arrays of ``result.npz`` (docs/results.md); ``metrics``: its provenance."""
    metrics = metrics or {}
    s = res.signals
    out = {"t": res.t, "state": res.x, "obstacle": np.array(sc.obstacle.position_m)}
    out.update({k: v for k, v in s.items()})
    out["estimate_names"] = np.array(lib.manifest["state"]["estimate_names"])
    if "provenance" in metrics:
        out["provenance"] = np.array(json.dumps(metrics["provenance"]))
    out["state_names"] = np.array(lib.manifest["state"]["agent"])
    return out


def write_outputs(
    out_dir: Path,
    sc: Scenario,
    res: RunResult,
    metrics: dict,
    lib: Library,
    plots: bool,
    csv: bool = False,
    replay: bool = False,
):
    """Write every output to a temporary folder beside ``out_dir``, then move each file in.

    Files in ``out_dir`` that this run does not write (an animation, a replay, figures
    of an earlier run with plots) are kept, never deleted; their names are returned.
    ``metrics.json`` moves last, so a folder whose ``metrics.json`` is this run's holds
    this run's ``result.npz``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)  # the umask's mode, like any other tool
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        np.savez_compressed(tmp / "result.npz", **result_arrays(sc, res, lib, metrics))
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        if csv:
            from runtime.export import write_csv

            write_csv(tmp, lib)
        if replay:
            from runtime.replay import write_replay

            write_replay(tmp, lib if sc.team_size is None else Library())  # kinematics
        if plots:
            from runtime.plots import make_figures

            make_figures(tmp, sc, res, lib.manifest["state"]["estimate_names"])
        written = sorted(f.name for f in tmp.iterdir())
        for name in sorted(written, key=lambda n: n == "metrics.json"):
            os.replace(tmp / name, out_dir / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return sorted(f.name for f in out_dir.iterdir() if f.name not in written)


#: Exit codes of ``python -m runtime.simulate`` (README: Exit codes).
EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_CRITERION_FAILED = 0, 1, 2, 3


def _per_agent(values, fmt) -> str:
    return ", ".join(f"UAV{i} {fmt(v)}" for i, v in enumerate(values, start=1))


def _obstacle_words(inside_acted) -> str:
    inside, acted = inside_acted
    if acted:
        return "acted"
    return "inside R, gain 0" if inside else "never inside R"


def _lyapunov_words(ly: dict) -> str:
    """Which side of the bound the largest V_dot / (1 + V) is on, in words."""
    bound = f"{VDOT_BOUND:g}".replace("e-0", "e-")
    if ly["max_vdot_over_1_plus_v"] <= VDOT_BOUND:
        return f"at most {bound}: V never grew"
    return f"above {bound}: V grew somewhere along the run"


def summary(metrics: dict) -> str:
    """A short table of the main metrics, each agent's value named."""
    lp = metrics["load_position_error"]
    rows = [
        ("status", metrics["status"]),
        ("simulated", f"{metrics['simulated_s']:.1f} s"),
        (f"load error RMS / max (t >= {lp['settle_time_s']:g} s)", _cm(lp["after_settle"])),
    ]
    if "after_mass_step" in lp:
        rows.append(("load error RMS / max after mass step", _cm(lp["after_mass_step"])))
        rows.append(("back within 2 cm after", f"{lp['recovery_time_s']:.2f} s"))
    else:
        rows.append(("load-mass step", "not in this run"))
    ob = metrics["obstacle"]
    rows.append(
        ("min UAV-obstacle distance", _per_agent(ob["min_distance_m"], lambda d: f"{d:.3f} m"))
    )
    rows.append(
        (
            "obstacle task",
            _per_agent(
                zip(ob["inside_activation_radius"], ob["task_acted"], strict=True),
                _obstacle_words,
            ),
        )
    )
    if metrics["lyapunov"] is None:
        rows.append(("max V_dot / (1 + V)", "n/a (this controller has no Lyapunov function)"))
    else:
        ly = metrics["lyapunov"].get("every_step", metrics["lyapunov"]["recorded"])
        rows.append(
            (
                "max V_dot / (1 + V)",
                f"{ly['max_vdot_over_1_plus_v']:.3e}  ({_lyapunov_words(ly)}; certified on "
                "the design model only)",
            )
        )
    rows.append(("real-time factor", f"{metrics['real_time_factor']:.1f}x"))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def warnings(metrics: dict) -> list[str]:
    """One line per monitored failure that happened without stopping the run."""
    out = []
    for name, f in metrics["failures"].items():
        if f["first_time_s"] is not None and not f["stops_run"]:
            counts = _per_agent(f["samples"], lambda n: f"{n} samples")
            out.append(f"warning: {name} from t = {f['first_time_s']:.2f} s ({counts})")
    return out


def _shown(path: Path) -> str:
    """``path`` relative to the working folder when inside it (shorter to read and paste)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _cm(stats: dict) -> str:
    if stats["rms_m"] is None:
        return "n/a (the run ends before the settle time)"
    return f"{100 * stats['rms_m']:.2f} cm / {100 * stats['max_m']:.2f} cm"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def parser() -> argparse.ArgumentParser:
    """The command line (``--help``)."""
    p = _Parser(
        prog="python -m runtime.simulate",
        description=plain_help(__doc__),
        formatter_class=HelpFormatter,
        epilog=(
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
        kept = write_outputs(
            out_dir, sc, res, metrics, lib, not args.no_plots, csv=args.csv, replay=args.replay
        )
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


def check_writable(out_dir: Path) -> None:
    """Raise ScenarioError unless ``out_dir`` can be created and written."""
    parent = Path(out_dir).resolve().parent
    for up in [parent, *parent.parents]:  # the first existing ancestor must be a folder
        if up.exists():
            if not up.is_dir():
                raise ScenarioError(
                    f"{out_dir}: output folder cannot be made: {up} is not a folder"
                )
            break
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=parent, prefix=".write-test.", delete=True)
        probe.close()
    except OSError as exc:
        raise ScenarioError(
            f"{out_dir}: output folder cannot be written: {exc.strerror or exc}"
        ) from None
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise ScenarioError(f"{out_dir}: output path exists and is not a folder")


if __name__ == "__main__":
    sys.exit(main())
