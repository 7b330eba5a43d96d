"""``python -m runtime.simulate``: run a scenario end to end, write results, metrics, figures.

Writes into ``--out`` (default ``out/<scenario name>/``): ``result.npz`` (SI units, time
on axis 0, agents on axis 1), ``metrics.json`` and the PNG figures. Everything is first
written to a temporary folder that replaces the output folder only when complete.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from enum import StrEnum
from pathlib import Path

import numpy as np

from runtime.engine import ClosedLoop, RunResult
from runtime.library import ROOT, Library, LibraryError
from runtime.scenario import Scenario, ScenarioError, load_scenario

DEFAULT_SCENARIO = ROOT / "scenarios" / "paper.toml"
RECOVERY_BAND_M = 0.02


class Status(StrEnum):
    """How a run ended."""

    COMPLETED = "completed"
    DIVERGED = "diverged"


def initial_state(sc: Scenario, lib: Library, params: dict[str, np.ndarray]) -> np.ndarray:
    """Hover start of the scenario's agents (``runtime.initial``)."""
    from runtime.initial import hover_state

    return hover_state(
        lib,
        params["arm"],
        params["load"],
        sc.trajectory,
        [np.array(a.initial.eta_rad) for a in sc.agents],
        [a.initial.psi_rad for a in sc.agents],
        [a.initial.estimates() for a in sc.agents],
        [np.array(a.initial.offset_m) for a in sc.agents],
    )


def run_scenario(
    sc: Scenario, lib: Library, duration: float | None = None
) -> tuple[RunResult, float]:
    """Integrate the scenario; returns the result and the wall time of the integration [s]."""
    params = sc.param_arrays(lib.parameter_fields)
    loop = ClosedLoop(
        lib, sc.plant, params, sc.trajectory, sc.simulation.dt_s, [a.wind for a in sc.agents]
    )
    x0 = initial_state(sc, lib, params)
    start = time.perf_counter()
    res = loop.run(
        x0,
        sc.simulation.duration_s if duration is None else duration,
        sc.simulation.record_every,
        stats_every_step=sc.simulation.lyapunov_every_step,
    )
    return res, time.perf_counter() - start


def _err_stats(err: np.ndarray) -> dict:
    if err.size == 0:
        return {"rms_m": None, "max_m": None}
    return {"rms_m": float(np.sqrt(np.mean(err**2))), "max_m": float(err.max())}


def compute_metrics(sc: Scenario, res: RunResult, wall_s: float) -> dict:
    """The scenario's figures of merit (see README: metrics.json)."""
    s, t = res.signals, res.t
    err = np.linalg.norm(s["load_pos"] - s["load_pos_des"], axis=1)
    att_err = np.abs(s["load_att"] - s["load_att_des"])
    settled = t >= sc.simulation.settle_time_s
    m = {
        "scenario": sc.name,
        "plant": sc.plant,
        "status": (Status.DIVERGED if res.stopped_early else Status.COMPLETED).value,
        "simulated_s": res.stop_time,
        "steps": res.steps,
        "load_position_error": {
            "after_settle": _err_stats(err[settled]),
            "settle_time_s": sc.simulation.settle_time_s,
        },
        "load_attitude_error_max_rad": float(att_err[settled].max()) if settled.any() else None,
    }
    t_step = sc.events.load_mass_step_time_s
    if sc.plant == "paper" and t_step < res.stop_time:
        after = t >= t_step
        above = np.nonzero(after & (err >= RECOVERY_BAND_M))[0]
        m["load_position_error"]["after_mass_step"] = _err_stats(err[after])
        m["load_position_error"]["recovery_time_s"] = (
            0.0 if above.size == 0 else float(t[above[-1]] - t_step + (t[1] - t[0]))
        )
        m["load_position_error"]["recovery_band_m"] = RECOVERY_BAND_M
    dist = s["obstacle_distance"]
    active = s["obstacle_activation"] > 0
    m["obstacle"] = {
        "min_distance_m": [float(v) for v in dist.min(axis=0)],
        "safety_distance_m": sc.obstacle.safety_distance_m,
        "activation_radius_m": [a.controller.activation_radius_m for a in sc.agents],
        "task_active": [bool(v) for v in active.any(axis=0)],
        "time_active_s": [
            float(v) for v in active.sum(axis=0) * (t[1] - t[0] if t.size > 1 else 0)
        ],
        "min_distance_while_active_m": [
            float(dist[active[:, i], i].min()) if active[:, i].any() else None for i in range(2)
        ],
    }
    v, v_dot = s["V"], s["Vdot"]
    lyap = {
        "recorded": {
            "max_vdot": float(v_dot.max()),
            "max_vdot_over_1_plus_v": float((v_dot / (1 + v)).max()),
            "fraction_vdot_positive": float((v_dot > 0).mean()),
        }
    }
    if res.step_stats is not None:
        st = res.step_stats
        lyap["every_step"] = {
            "max_vdot": st["max_vdot"],
            "max_vdot_over_1_plus_v": st["max_vdot_ratio"],
            "fraction_steps_vdot_positive": st["positive_steps"] / max(st["steps"], 1),
            "steps": st["steps"],
        }
    lyap["residual_share_rms"] = {
        k: float(np.sqrt(np.mean(s[f"residual_{k}"] ** 2)))
        for k in ("lag", "disturbance_rate", "arm_coupling")
    }
    m["lyapunov"] = lyap
    est = s["estimates"]
    m["estimates"] = {
        "finite": bool(np.all(np.isfinite(est))),
        "max_abs": float(np.abs(est).max()),
    }
    m["thrust_range_n"] = [float(s["thrust"].min()), float(s["thrust"].max())]
    m["tension_z_min_n"] = float(s["tension"][..., 2].min()) if sc.plant == "paper" else None
    m["max_roll_pitch_rad"] = float(np.abs(s["uav_euler"][..., :2]).max())
    m["any_nan"] = bool(not np.all(np.isfinite(res.x)))
    m["wall_time_s"] = wall_s
    m["real_time_factor"] = res.stop_time / wall_s if wall_s > 0 else None
    return m


def result_arrays(sc: Scenario, res: RunResult, lib: Library) -> dict[str, np.ndarray]:
    """The arrays of ``result.npz``."""
    s = res.signals
    out = {"t": res.t, "state": res.x, "obstacle": np.array(sc.obstacle.position_m)}
    out.update({k: v for k, v in s.items()})
    out["thrust"] = s["thrust"]
    out["estimate_names"] = np.array(lib.manifest["state"]["estimate_names"])
    out["state_names"] = np.array(lib.manifest["state"]["agent"])
    return out


def write_outputs(
    out_dir: Path, sc: Scenario, res: RunResult, metrics: dict, lib: Library, plots: bool
):
    """Write everything to a temporary folder beside ``out_dir``, then swap it in."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        np.savez_compressed(tmp / "result.npz", **result_arrays(sc, res, lib))
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        if plots:
            from runtime.plots import make_figures

            make_figures(tmp, sc, res)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def summary(metrics: dict) -> str:
    """A short table of the main metrics."""
    lp = metrics["load_position_error"]
    rows = [
        ("status", metrics["status"]),
        ("simulated", f"{metrics['simulated_s']:.1f} s"),
        ("load error RMS / max (t >= settle)", _cm(lp["after_settle"])),
    ]
    if "after_mass_step" in lp:
        rows.append(("load error RMS / max after mass step", _cm(lp["after_mass_step"])))
        rows.append(("back within 2 cm after", f"{lp['recovery_time_s']:.2f} s"))
    ob = metrics["obstacle"]
    rows.append(
        ("min UAV-obstacle distance", " / ".join(f"{d:.3f} m" for d in ob["min_distance_m"]))
    )
    rows.append(("obstacle task active", " / ".join(str(a) for a in ob["task_active"])))
    ly = metrics["lyapunov"].get("every_step", metrics["lyapunov"]["recorded"])
    rows.append(("max V_dot / (1 + V)", f"{ly['max_vdot_over_1_plus_v']:.3e}"))
    rows.append(("real-time factor", f"{metrics['real_time_factor']:.1f}x"))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _cm(stats: dict) -> str:
    if stats["rms_m"] is None:
        return "n/a"
    return f"{100 * stats['rms_m']:.2f} cm / {100 * stats['max_m']:.2f} cm"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = _Parser(prog="python -m runtime.simulate", description=__doc__)
    parser.add_argument(
        "--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario TOML file"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default out/<name>/)"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument(
        "--duration", type=float, default=None, help="override the simulated time [s]"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value, e.g. agents.common.controller.obstacle_gain=0",
    )
    args = parser.parse_args(argv)
    try:
        sc = load_scenario(args.scenario, args.set)
        if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
            raise ScenarioError(
                f"--duration: must be a positive number of seconds, got {args.duration}"
            )
        lib = Library()
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out_dir = args.out or ROOT / "out" / sc.name
    res, wall = run_scenario(sc, lib, args.duration)
    metrics = compute_metrics(sc, res, wall)
    try:
        write_outputs(out_dir, sc, res, metrics, lib, plots=not args.no_plots)
    except OSError as exc:
        print(f"error: {out_dir}: cannot write output: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"scenario {sc.name} ({sc.path})")
    print(summary(metrics))
    print(f"results in {out_dir}/")
    if res.stopped_early:
        print(
            f"error: non-finite state at t = {res.stop_time:.3f} s; kept what was computed",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
