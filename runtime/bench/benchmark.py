"""``python -m runtime.benchmark`` (``make bench``): the closed loop's speed, four ways.

On the paper scenario, in one process, the median of ``--reps`` repetitions of

(a) the project's simulate loop (chunks of RK4 steps in C, records included);
(b) a bare C loop over the same generated step (``runtime/deploy/c/step_loop.c``, compiled here);
(c) the same step evaluated by CasADi's interpreter, called from Python per step;
(d) ``scipy.integrate.solve_ivp`` (RK45) over the generated right-hand side;
(e), (f): (a) and (b) on the swinging plant (``--swing-scenario``);
(g): (a) and (b) for teams of N agents (``--team-sizes``, ``teams.team_scenario``), a plate or
     a triangle of the same load per agent, and the cost per agent and step;
(h): one agent's step of the controller package (``generated/package/paper``) in double
     and in single precision, timed in C inside the software-in-the-loop program
     (``runtime/deploy/sil.py``) over the zero-order-hold paper run, 24 000 steps per repetition;

(a) and (b), like (e) and (f), run in turn, one repetition each, after one of each that is
not counted, so that a slow spell of the machine does not fall on one side of their ratio;

plus the time of ``codegen`` and of compiling its output, the peak memory of a full run,
and, with ``--campaign-runs``, the throughput of a campaign. (c) and (d) run a shorter
horizon (``--slow-horizon``); every speed is reported as a real-time factor. This is a
benchmark, not a test: nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from runtime.analysis.flight import initial_state
from runtime.bench.bench_loop import bare_c_driver, interleaved, median, step_inputs, step_name
from runtime.bench.gradient import bench_gradient
from runtime.bench.history import ReportError, comparison_lines, machine, read_report
from runtime.bench.teams import bench_teams, per_agent_vs_paper
from runtime.core.library import GENERATED, ROOT, Library
from runtime.core.wind import stacked
from runtime.io.cli import CommandParser
from runtime.scenario import DEFAULT_SCENARIO, load_scenario


#: flags of the small driver of (b); the library it links is the one `make codegen` built
def bench_interpreter(sc, params, x0, n_steps, reps) -> list[float]:
    """(c): the step as a ``casadi.Function`` (CasADi's virtual machine), one call per step."""
    import casadi as ca  # only the benchmark's row (c) runs CasADi's virtual machine

    lib = Library()
    files = lib.manifest["interpreted"]
    if step_name(sc) not in files:
        raise SystemExit(f"error: (c) needs one of the serialized steps {sorted(files)}")
    step = ca.Function.deserialize((GENERATED / files[step_name(sc)]).read_text())
    _, fixed, per_step = step_inputs(lib, sc, params, n_steps)
    fixed_dm = {k: ca.DM(np.asfortranarray(v)) for k, v in fixed.items()}
    times = []
    for _ in range(reps):
        x = ca.DM(x0)
        start = time.perf_counter()
        for k in range(n_steps):
            args = dict(fixed_dm)
            args["t"] = per_step["t"][k, 0]
            for name in ("load_ref_stages", "wind_stages"):
                args[name] = ca.DM(per_step[name][k].reshape(-1, 3, order="F"))
            if "noise" in step.name_in():
                args["noise"] = ca.DM(per_step["noise"][k])
            args["x"] = x
            x = step.call(args)["x_next"]
        times.append(time.perf_counter() - start)
    return times


def bench_solve_ivp(lib, sc, params, x0, horizon, reps) -> tuple[list[float], int]:
    """(d): adaptive RK45 over the generated right-hand side (bound once, called from SciPy)."""
    from scipy.integrate import solve_ivp

    rhs = lib.function(f"{sc.kind}_rhs")
    buf = {p.name: p.array() for p in rhs.inputs if p.name in ("x", "load_ref", "wind", "noise")}
    ins = [
        buf[p.name] if p.name in buf else np.asfortranarray(np.asarray(params[p.name], float))
        for p in rhs.inputs
    ]
    ins = [a.reshape(-1) if p.shape[1] == 1 else a for p, a in zip(rhs.inputs, ins, strict=True)]
    out = np.zeros(x0.size)
    call = rhs.bind(ins, [out])
    winds = [a.wind for a in sc.agents]
    # the load-mass event is outside this horizon; the base load vector applies

    def f(t, x):
        buf["x"][:] = x
        sc.trajectory.evaluate([t], out=buf["load_ref"][None, :])
        buf["wind"][:, :] = stacked(winds, [t])[0].reshape(3, -1, order="F")
        call()
        return out.copy()

    times, nfev = [], 0
    for _ in range(reps):
        start = time.perf_counter()
        sol = solve_ivp(f, (0.0, horizon), x0, method="RK45", rtol=1e-6, atol=1e-9)
        times.append(time.perf_counter() - start)
        nfev = int(sol.nfev)
    return times, nfev


def bench_package(reps: int) -> dict:
    """(h): seconds per agent step of the package, double and float in turn, ``reps`` each."""
    from runtime.deploy import sil

    lib = Library()
    sil.build()
    sc = load_scenario(sil.DEFAULT_SCENARIO)
    sub = int(lib.manifest["zoh_substeps"])
    n_periods = int(round(sc.simulation.duration_s / sc.simulation.dt_s)) // sub
    times: dict[str, list[float]] = {"double": [], "float": []}
    for _ in range(reps):
        for precision in times:
            times[precision].append(sil.run_program(precision, sc, lib, n_periods).step_s)
    return {
        p: {"step_us": [1e6 * t for t in ts], "median_step_us": 1e6 * median(ts)}
        for p, ts in times.items()
    } | {"agent_steps_per_repetition": len(sc.agents) * n_periods}


def library_cflags() -> str:
    """Compiler and flags that built ``generated/libacm.so`` (the Makefile's stamp)."""
    stamp = ROOT / "generated" / "build" / ".flags"
    return stamp.read_text().strip() if stamp.exists() else "unknown"


def bench_codegen(work: Path) -> tuple[float, float]:
    """Time of ``python -m codegen`` into a fresh folder, and of compiling it (2 jobs)."""
    out = work / "gen"
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "codegen", "--out", str(out)],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    t_gen = time.perf_counter() - start
    start = time.perf_counter()
    # the same rule and flags as `make codegen`, into the scratch folder
    subprocess.run(
        ["make", "--no-print-directory", "-s", "-j2", "lib", f"GEN={out}"],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    return t_gen, time.perf_counter() - start


def peak_memory_mb(scenario: Path) -> float:
    """Peak resident memory [MB] of a full simulate run (no plots), in a fresh process.

    The run's outputs go to a temporary folder removed afterwards.
    """
    with tempfile.TemporaryDirectory(prefix="acm-bench-") as out:
        code = (
            "import resource, sys; from runtime.simulate import main; "
            f"main(['--scenario', {str(scenario)!r}, '--no-plots', '--out', {out!r}]); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)"
        )
        res = subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
        )
    return int(res.stderr.strip().splitlines()[-1]) / 1024


def parser() -> argparse.ArgumentParser:
    """The command line (``--help``)."""
    parser = CommandParser("python -m runtime.benchmark", __doc__)
    parser.add_argument(
        "--scenario",
        type=Path,
        default=DEFAULT_SCENARIO,
        help="scenario of (a)-(d) (default: scenarios/paper.toml)",
    )
    parser.add_argument("--reps", type=int, default=5, help="repetitions of each loop")
    parser.add_argument(
        "--horizon",
        type=float,
        default=None,
        help="simulated s for (a), (b), (e), (f) (default: the scenario's duration)",
    )
    parser.add_argument(
        "--slow-horizon", type=float, default=1.0, help="simulated s for (c) and (d)"
    )
    parser.add_argument(
        "--campaign-runs",
        type=int,
        default=0,
        help="also time a campaign of N runs of 10 s on 2 workers (0: none)",
    )
    parser.add_argument(
        "--campaign-batch",
        type=int,
        default=4,
        metavar="R",
        help="with --campaign-runs, also the campaign with R runs a loop (campaign --batch; "
        "1: not)",
    )
    parser.add_argument(
        "--swing-scenario",
        type=Path,
        default=ROOT / "scenarios" / "paper_swing.toml",
        help="scenario of (e), (f): the swinging plant (default: scenarios/paper_swing.toml)",
    )
    parser.add_argument(
        "--team-sizes",
        default="2,3,4,6,8",
        help="(g): team sizes, comma-separated ('' for none; a missing library is built)",
    )
    parser.add_argument("--team-horizon", type=float, default=10.0, help="(g): simulated s per run")
    parser.add_argument(
        "--team-campaign-runs",
        type=int,
        default=0,
        help="also time a campaign of N runs of 10 s of the four-agent box (0: none)",
    )
    parser.add_argument(
        "--no-build",
        action="store_true",
        help="do not time codegen and compile (about 90 s here; reported as null)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "out" / "benchmark.json",
        help="report file, JSON (default: out/benchmark.json)",
    )
    parser.add_argument(
        "--compare",
        type=Path,
        default=None,
        metavar="OLD.json",
        help="after the run, each loop's speed against its bare loop here and in OLD.json",
    )
    parser.add_argument(
        "--against",
        type=Path,
        default=None,
        metavar="NEW.json",
        help="with --compare: compare OLD.json with this report instead of running",
    )
    return parser


def _loops(args, lib: Library, sc, params, x0, horizon: float, n_steps: int):
    """(a)-(h) timed: the rows of (a)-(f), the teams, the package, codegen and compile."""
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if args.no_build:
            t_gen = t_cc = None
        else:
            print("timing codegen and compile into a scratch folder (about 90 s) ...", flush=True)
            t_gen, t_cc = bench_codegen(work)
        driver, _ = bare_c_driver(lib, sc, params, x0, n_steps, work)
        print(f"(a), (b): {args.reps + 1} repetitions of {horizon:g} s each ...", flush=True)
        ta, tb, res, xb = interleaved(sc, lib, horizon, driver, args.reps)
        rows["a_simulate_loop"] = {"horizon_s": horizon, "times_s": ta}
        rows["b_bare_c_loop"] = {"horizon_s": horizon, "times_s": tb}
        rows["b_bare_c_loop"]["final_state_max_diff_vs_a"] = (
            float(np.abs(xb - res.x[-1]).max())
            if (n_steps % sc.simulation.record_every == 0)
            else None
        )
        n_slow = int(round(args.slow_horizon / sc.simulation.dt_s))
        slow = args.slow_horizon
        print(f"(c), (d): CasADi's interpreter, solve_ivp over {slow:g} s ...", flush=True)
        tc = bench_interpreter(sc, params, x0, n_slow, args.reps)
        rows["c_casadi_interpreter"] = {"horizon_s": args.slow_horizon, "times_s": tc}
        td, nfev = bench_solve_ivp(lib, sc, params, x0, args.slow_horizon, args.reps)
        rows["d_solve_ivp_rk45"] = {
            "horizon_s": args.slow_horizon,
            "times_s": td,
            "rhs_evaluations": nfev,
        }
        # (e), (f): the swinging plant, the same two ways as (a), (b)
        swing = load_scenario(args.swing_scenario)
        sp = swing.param_arrays(lib.parameter_fields)
        sx0 = initial_state(swing, lib, sp)
        s_horizon = swing.simulation.duration_s if args.horizon is None else args.horizon
        s_steps = int(round(s_horizon / swing.simulation.dt_s))
        s_driver, _ = bare_c_driver(lib, swing, sp, sx0, s_steps, work)
        print("(e), (f): the swinging plant ...", flush=True)
        te, tf, sres, xf = interleaved(swing, lib, s_horizon, s_driver, args.reps)
        rows["e_swing_simulate_loop"] = {"horizon_s": s_horizon, "times_s": te}
        rows["f_swing_bare_c_loop"] = {
            "horizon_s": s_horizon,
            "times_s": tf,
            "final_state_max_diff_vs_e": float(np.abs(xf - sres.x[-1]).max())
            if s_steps % swing.simulation.record_every == 0
            else None,
        }
        sizes = [int(v) for v in args.team_sizes.split(",") if v.strip()]
        teams = bench_teams(sizes, args.team_horizon, args.reps, work) if sizes else {}
        print("(h): the controller package's step, double and float ...", flush=True)
        package = bench_package(args.reps)
    return rows, teams, package, t_gen, t_cc


def _ratios(rows: dict) -> None:
    """Medians, real-time factors and each loop's speed against its bare loop, in place."""
    for r in rows.values():
        r["median_s"] = median(r["times_s"])
        r["real_time_factor"] = r["horizon_s"] / r["median_s"]
    base = rows["b_bare_c_loop"]["real_time_factor"]
    for r in rows.values():
        r["speed_vs_bare_c"] = r["real_time_factor"] / base
    swing_base = rows["f_swing_bare_c_loop"]["real_time_factor"]
    for name in ("e_swing_simulate_loop", "f_swing_bare_c_loop"):
        rows[name]["speed_vs_own_bare_c"] = rows[name]["real_time_factor"] / swing_base
    # the ratio of each repetition to the bare loop's run right after it
    for loop, bare in (
        ("a_simulate_loop", "b_bare_c_loop"),
        ("e_swing_simulate_loop", "f_swing_bare_c_loop"),
    ):
        pairs = zip(rows[loop]["times_s"], rows[bare]["times_s"], strict=True)
        rows[loop]["speed_vs_bare_c_per_repetition"] = [b / a for a, b in pairs]


def _print_report(report: dict, rows: dict, args, sc) -> None:
    """The terminal's summary of a report."""
    t_gen, teams, package = report["codegen_s"], report["teams"], report["package"]
    t_cc = report["compile_s"]
    sizes = [int(n) for n in teams]
    print(
        f"benchmark on {sc.path.name} ({step_name(sc)}): dt = {sc.simulation.dt_s} s, "
        f"median of {args.reps}"
    )
    print(f"  {'loop':<26}{'horizon':>9}{'median':>11}{'x real time':>13}{'vs (b)/(f)':>12}")
    for name, r in rows.items():
        ratio = r.get("speed_vs_own_bare_c", r["speed_vs_bare_c"])
        print(
            f"  {name:<26}{r['horizon_s']:>8.1f}s{r['median_s']:>10.3f}s"
            f"{r['real_time_factor']:>12.1f}x{ratio:>12.3f}"
        )
    if t_gen is None:
        print("  codegen, compile: not timed (--no-build)")
    else:
        print(f"  codegen {t_gen:.1f} s, compile {t_cc:.1f} s (2 jobs, {library_cflags()})")
    print(f"  peak memory of a full run: {report['peak_memory_mb_full_run']:.0f} MB")
    for name in ("campaign", "campaign_batch"):
        if name in report:
            c = report[name]
            print(
                f"  {name}: {c['runs']} runs of {c['duration_s']} s on {c['workers']} workers, "
                f"{c['batch']} a loop: {c['runs_per_s']:.1f} runs/s, "
                f"{c['vs_two_single_loops']:.2f} of two single-run loops"
            )
    if teams:
        print(
            f"  (g) teams, {args.team_horizon:g} s: x real time (loop, bare), us per step and agent"
        )
        for n, row in teams.items():
            a, b = row["simulate_loop"], row["bare_c_loop"]
            print(
                f"    N = {n}: {a['real_time_factor']:7.1f}x {b['real_time_factor']:7.1f}x   "
                f"{a['us_per_step_per_agent']:6.2f} {b['us_per_step_per_agent']:6.2f}   "
                f"(vs N = {sizes[0]}: {a['cost_per_agent_vs_first']:.2f}, "
                f"{b['cost_per_agent_vs_first']:.2f}; vs the paper loop: "
                f"{a['cost_per_agent_vs_paper']:.2f}, {b['cost_per_agent_vs_paper']:.2f})"
            )
    print(
        f"  (h) package step, one agent: double {package['double']['median_step_us']:.3f} us, "
        f"float {package['float']['median_step_us']:.3f} us"
    )
    if "team_campaign" in report:
        c = report["team_campaign"]
        print(f"  team campaign (box of 4): {c['runs']} runs: {c['runs_per_s']:.1f} runs/s")


def _print_gradient(gradient: dict) -> None:
    """(i): each family's gradient and forward sensitivities against its run."""
    for kind, g in gradient.items():
        print(f"(i) gradient of {g['duration_s']:g} s of {kind} over {g['parameters']} "
              f"parameters: {min(g['gradient_s']):.2f}-{max(g['gradient_s']):.2f} s, "
              f"{min(g['ratio']):.1f}-{max(g['ratio']):.1f}x the run, "
              f"peak {g['peak_memory_mb']:.0f} MB; forward sensitivities of "
              f"{g['tangent_directions']} directions {min(g['tangent_ratio']):.1f}-"
              f"{max(g['tangent_ratio']):.1f}x the run")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    p = parser()
    args = p.parse_args(argv)
    if args.against is not None and args.compare is None:
        p.error("--against needs --compare OLD.json")
    try:
        old = read_report(args.compare) if args.compare else None
        if args.against is not None:
            new = read_report(args.against)
            print("\n".join(comparison_lines(old, new, args.compare, args.against)))
            return 0
    except ReportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    # first, before this process grows: a forked child's peak RSS counts the parent's pages
    print("measuring the peak memory of a full run ...", flush=True)
    memory_mb = peak_memory_mb(args.scenario)
    lib = Library()
    sc = load_scenario(args.scenario)
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    horizon = sc.simulation.duration_s if args.horizon is None else args.horizon
    n_steps = int(round(horizon / sc.simulation.dt_s))
    rows, teams, package, t_gen, t_cc = _loops(args, lib, sc, params, x0, horizon, n_steps)
    _ratios(rows)
    per_agent_vs_paper(teams, rows, n_steps, len(sc.agents))
    report = {
        "machine": machine(),
        "scenario": str(sc.path),
        "swing_scenario": str(args.swing_scenario),
        "step_function": step_name(sc),
        "dt_s": sc.simulation.dt_s,
        "repetitions": args.reps,
        "cpu_count": os.cpu_count(),
        "cflags": library_cflags(),
        "codegen_s": t_gen,
        "compile_s": t_cc,
        "rows": rows,
        "peak_memory_mb_full_run": memory_mb,
        "teams": teams,
        "package": package,
    }
    print("(i): the gradient of a whole run against the run ...", flush=True)
    report["gradient"] = bench_gradient(args.reps, lib, args.horizon)
    if args.campaign_runs:
        from runtime.studies.campaign import benchmark_campaign

        print(f"campaign: {args.campaign_runs} runs of 10 s on 2 workers ...", flush=True)
        report["campaign"] = benchmark_campaign(args.campaign_runs)
        if args.campaign_batch > 1:
            print(f"campaign: the same, {args.campaign_batch} runs a loop ...", flush=True)
            report["campaign_batch"] = benchmark_campaign(
                args.campaign_runs, batch=args.campaign_batch
            )
        # against two single-run loops on the two workers: runs/s x 10 s / (2 x (a)'s speed)
        single = rows["a_simulate_loop"]["real_time_factor"]
        for name in ("campaign", "campaign_batch"):
            if name in report:
                c = report[name]
                c["vs_two_single_loops"] = c["runs_per_s"] * c["duration_s"] / (2 * single)
    if args.team_campaign_runs:
        from runtime.studies.campaign import benchmark_campaign

        runs = args.team_campaign_runs
        print(f"campaign: {runs} runs of 10 s of the four-agent box on 2 workers ...", flush=True)
        report["team_campaign"] = benchmark_campaign(runs, name="team_box4")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    _print_report(report, rows, args, sc)
    _print_gradient(report["gradient"])
    print(f"written to {args.out}")
    if old is not None:
        print("\n".join(comparison_lines(old, report, args.compare, args.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
