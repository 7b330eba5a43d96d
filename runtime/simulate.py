"""``python -m runtime.simulate``: run a scenario end to end, write results, metrics, figures.

Writes into ``--out``: ``result.npz`` (SI units, time on axis 0, agents on axis 1;
docs/results.md), ``metrics.json`` (with the run's provenance) and the PNG figures.
Everything is first written to a temporary folder that replaces the output folder only
when complete. The default folder is out/<scenario name>/, or out/<name>-<run key>/ for a
run with --set or --duration; a folder that holds another run's results is never
replaced without --force.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from runtime import team as team_mod
from runtime.cli import HelpFormatter, plain_help
from runtime.engine import ClosedLoop, RunResult
from runtime.initial import hover_state
from runtime.library import ROOT, Library, LibraryError, team_library
from runtime.metrics import (
    VDOT_BOUND,
    apply_stop_conditions,
    compute_metrics,
    criterion_line,
)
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


def scenario_library(sc: Scenario) -> Library:
    """The library that flies ``sc``: the main one, or its team's (built on first use)."""
    return Library() if sc.team_size is None else team_library(sc.kind, sc.team_size)


def initial_state(sc: Scenario, lib: Library, params: dict[str, np.ndarray]) -> np.ndarray:
    """Hover start of the scenario's agents (``runtime.initial``), checked.

    Raises ScenarioError when the arms cannot hold the bar on taut cables there (the
    arccos of (7)-(8) out of its domain, or a slack cable) or a quadrotor starts closer
    to the obstacle than the safety distance.
    """
    if sc.plant == "team":
        x0 = _team_start(sc, params)
    else:
        x0 = _paper_start(sc, lib, params)
    return _start_tail(sc, lib, x0, params)


#: Closest two quadrotors of a team may start [m] (centre to centre).
MIN_UAV_GAP_M = 0.5


def _team_start(sc: Scenario, params: dict[str, np.ndarray]) -> np.ndarray:
    """A team's agents and payload at rest (``runtime.team.rest_state``), checked.

    Each cable must be taut at the start (an initial offset may not slacken it, nor
    stretch it beyond ten times its share of the weight) and no two quadrotors closer
    than ``MIN_UAV_GAP_M``. The kinematics come from the main library (a team's has only
    its loop).
    """
    model, f = Library(), sc.path
    pose = sc.trajectory.evaluate([0.0])[0, :5]
    payload = sc.team_payload
    try:
        x_payload, rest_ee = team_mod.rest_state(payload, pose, sc.world.gravity_m_s2)
    except team_mod.PayloadError as exc:
        raise ScenarioError(f"{f}: payload.{exc.key}: {exc.msg}") from None
    x0 = hover_state(
        model, params["arm"], None, sc.trajectory,
        [np.array(a.initial.eta_rad) for a in sc.agents],
        [a.initial.psi_rad for a in sc.agents],
        [a.initial.estimates() for a in sc.agents],
        [np.array(a.initial.offset_m) for a in sc.agents],
        ee_targets=rest_ee,
    )  # fmt: skip
    kin, n_agent = model.function("ee_kinematics"), len(model.manifest["state"]["agent"])
    n = sc.n_agents
    ee = np.column_stack(
        [kin(q=x0[n_agent * i : n_agent * i + 9], arm=params["arm"][:, i])["ee"] for i in range(n)]
    )
    points = (
        x_payload[:3, None] + team_mod.rotation(pose[3], pose[4]) @ np.array(payload.attach_m).T
    )
    length = np.array(payload.cable_length_m)
    stretch = np.linalg.norm(ee - points, axis=0) - length
    rest = np.linalg.norm(rest_ee - points, axis=0) - length
    for i in range(n):
        key = f"agents.{i + 1}.initial.offset_m"
        if stretch[i] <= 0:
            raise ScenarioError(
                f"{f}: {key}: cable {i + 1} starts slack ({stretch[i] * 1e3:.1f} mm)"
            )
        if stretch[i] > 10 * rest[i]:
            raise ScenarioError(
                f"{f}: {key}: cable {i + 1} starts stretched by {stretch[i] * 1e3:.2f} mm, "
                f"{stretch[i] / rest[i]:.0f} times its stretch under its share of the weight"
            )
    uav = np.column_stack([x0[n_agent * i : n_agent * i + 3] for i in range(n)])
    for i in range(n):
        for j in range(i):
            gap = float(np.linalg.norm(uav[:, i] - uav[:, j]))
            if gap < MIN_UAV_GAP_M:
                raise ScenarioError(
                    f"{f}: payload.attach_m: UAV{j + 1} and UAV{i + 1} start {gap:.2f} m apart "
                    f"(less than {MIN_UAV_GAP_M} m): spread the attachment points"
                )
    return np.concatenate([x0, x_payload])


def _paper_start(sc: Scenario, lib: Library, params: dict[str, np.ndarray]) -> np.ndarray:
    """The paper's two agents hovering (and the bar at rest below them on ``swing``)."""
    x0 = hover_state(
        lib,
        params["arm"],
        params["load"],
        sc.trajectory,
        [np.array(a.initial.eta_rad) for a in sc.agents],
        [a.initial.psi_rad for a in sc.agents],
        [a.initial.estimates() for a in sc.agents],
        [np.array(a.initial.offset_m) for a in sc.agents],
    )
    kin, n_agent = lib.function("ee_kinematics"), len(lib.manifest["state"]["agent"])
    ee = [
        kin(q=x0[n_agent * i : n_agent * i + 9], arm=params["arm"][:, i])["ee"]
        for i in range(len(sc.agents))
    ]
    load = lib.function("load_from_ee")(
        ee_1=ee[0], ee_2=ee[1], load=params["load"], world=params["world"]
    )
    f = sc.path
    gap = float(np.linalg.norm(ee[0] - ee[1]))
    if sc.plant != "design":
        if not np.all(np.abs(load["splay_cos"]) < 1):
            raise ScenarioError(
                f"{f}: load.cable_length_m: the end-effectors start {gap:.3f} m apart; cables of "
                f"{sc.load.cable_length_m} m cannot hold a {sc.load.length_m} m bar there "
                "(the arccos of (7)-(8) leaves its domain)"
            )
        for i, t in enumerate((load["tension_1"], load["tension_2"]), start=1):
            if not (np.isfinite(t).all() and t[2] > 0):
                raise ScenarioError(f"{f}: agents.{i}.initial.offset_m: cable {i} starts slack")
    if sc.plant == "swing":  # the payload hangs at rest below the start pose
        rest = lib.function("payload_rest_state")(
            load_pose=sc.trajectory.evaluate([0.0])[0, :5],
            payload=params["payload"],
            world=params["world"],
        )["x_payload"]
        x0 = np.concatenate([x0, rest])
    return x0


def _start_tail(
    sc: Scenario, lib: Library, x0: np.ndarray, params: dict[str, np.ndarray]
) -> np.ndarray:
    """The states after the payload's, and the check of the start against the obstacle."""
    f, n_agent = sc.path, len(lib.manifest["state"]["agent"])
    # states past the payload's (the load-aware references' correction filter) start at rest,
    # the payload measurement's lag (last) at the exact reading
    n_x = lib.function(f"{sc.kind}_step").inputs[0].size
    x0 = np.concatenate([x0, np.zeros(n_x - x0.size)])
    if f"{sc.kind}_measurement" in lib.function_names:
        measure = lib.function(f"{sc.kind}_measurement")
        quiet = np.zeros(next(p.shape for p in measure.inputs if p.name == "cable_noise"))
        y = measure(
            x=x0, cable_noise=quiet, **{k: params[k] for k in ("arm", "world", "load_aware")}
        )["y"]
        x0[n_x - y.size :] = y.ravel()
    if sc.controller == "geometric":  # where the NSB reference was: the payload-error integral
        names = lib.manifest["state"]["agent"]
        for i in range(len(sc.agents)):
            for n in ("x_d", "y_d", "z_d"):
                x0[len(names) * i + names.index(n)] = 0.0
    o = np.array(sc.obstacle.position_m)
    w = np.array([1.0, 1.0, 1.0 if sc.obstacle.shape == "point" else 0.0])
    for i in range(len(sc.agents)):
        d = float(np.sqrt(np.sum(w * (x0[n_agent * i : n_agent * i + 3] - o) ** 2)))
        if d < sc.obstacle.safety_distance_m:
            raise ScenarioError(
                f"{f}: obstacle.position_m: UAV{i + 1} starts {d:.3f} m from the obstacle, inside "
                f"the safety distance r = {sc.obstacle.safety_distance_m} m"
            )
    return x0


def measurement_noise(sc: Scenario, n_steps: int, rows: int = 9) -> np.ndarray | None:
    """Seeded per-step measurement errors (n_steps, rows * agents), or None without noise.

    Each agent's block of ``rows`` is its own nine (``[agents.*.noise]``) then, where the
    family measures the payload (``rows`` > 9), its cable's six (``[load_measurement]``).
    """
    cable_std = sc.load_measurement.stds()
    if all(
        a.noise.position_std_m == a.noise.angle_std_rad == a.noise.joint_std_rad == 0
        for a in sc.agents
    ) and (rows == 9 or not cable_std.any()):
        return None
    n_cable = rows - 9
    cable = np.random.default_rng(sc.load_measurement.seed).standard_normal(
        (n_steps, n_cable * len(sc.agents))
    )
    cols = []
    for i, a in enumerate(sc.agents):
        n = a.noise
        std = np.repeat([n.position_std_m, n.angle_std_rad, n.joint_std_rad], 3)
        cols.append(np.random.default_rng(n.seed).standard_normal((n_steps, 9)) * std)
        cols.append(cable[:, n_cable * i : n_cable * (i + 1)] * cable_std[:n_cable])
    return np.hstack(cols)


def run_scenario(
    sc: Scenario, lib: Library, duration: float | None = None
) -> tuple[RunResult, float]:
    """Integrate the scenario; returns the result and the wall time of the integration [s]."""
    params = sc.param_arrays(lib.parameter_fields)
    zoh = sc.simulation.controller == "zoh"
    loop = ClosedLoop(
        lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, [a.wind for a in sc.agents], zoh
    )
    x0 = initial_state(sc, lib, params)
    horizon = sc.simulation.duration_s if duration is None else duration
    n_macro = int(round(horizon / sc.simulation.dt_s)) // loop.sub + 1
    noise = measurement_noise(sc, n_macro, loop.n_noise // len(sc.agents))
    start = time.perf_counter()
    res = loop.run(
        x0,
        horizon,
        sc.simulation.record_every,
        stats_every_step=sc.simulation.lyapunov_every_step,
        noise=noise,
    )
    wall = time.perf_counter() - start
    res.first_non_finite = loop.first_non_finite
    return res, wall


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

            make_figures(tmp, sc, res)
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
        res, wall = run_scenario(sc, lib)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    res, stop, flags = apply_stop_conditions(sc, res)
    metrics = compute_metrics(sc, res, wall, stop, flags, lib.manifest["state"]["agent"])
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
