"""What a run measured: its status, the monitors and stop conditions, its metrics, the criterion.

``compute_metrics`` turns a run (``runtime.core.engine.RunResult``) of a scenario into the figures
of ``metrics.json`` (README: metrics.json); ``evaluate_criterion`` checks a scenario's pass
criterion against them; ``apply_stop_conditions`` cuts a run at its first listed failure.
"""

from __future__ import annotations

import math
from enum import StrEnum

import numpy as np

from runtime.core.engine import RunResult
from runtime.scenario import Scenario

RECOVERY_BAND_M = 0.02


class Status(StrEnum):
    """How a run ended (``metrics.json``: ``status``)."""

    COMPLETED = "completed"
    DIVERGED = "diverged"
    TILT = "tilt_exceeded"
    SINGULAR = "singular_jacobian"
    SLACK_CABLE = "slack_cable"
    SAFETY = "safety_violation"
    SATURATION = "saturated"


MONITOR_STATUS = {
    "tilt": Status.TILT,
    "singular": Status.SINGULAR,
    "slack_cable": Status.SLACK_CABLE,
    "safety_distance": Status.SAFETY,
    "saturation": Status.SATURATION,
}


def monitors(sc: Scenario, res: RunResult) -> dict[str, np.ndarray]:
    """Per recorded sample and agent, whether each monitored failure holds (T, N) bools."""
    s = res.signals
    lim = [a.limits for a in sc.agents]
    tilt = np.abs(s["uav_euler"][..., :2]).max(axis=-1) > sc.monitor.tilt_limit_rad
    sat = np.zeros_like(tilt)
    for i, li in enumerate(lim):
        sat[:, i] = (
            (s["thrust_cmd"][:, i] > li.thrust_max_n)
            | (s["thrust_cmd"][:, i] < 0)
            | (np.abs(s["torque_cmd"][:, i]) > np.array(li.torque_max_n_m)).any(axis=-1)
            | (np.abs(s["joint_torque_cmd"][:, i]) > np.array(li.joint_torque_max_n_m)).any(axis=-1)
        )
    if sc.plant == "paper":
        slack = ~(s["tension"][..., 2] > 0) | ~(np.abs(s["splay_cos"]) < 1)
    elif sc.plant in ("swing", "team"):
        slack = ~(s["cable_taut"] > 0)
    else:
        slack = np.zeros_like(tilt)
    return {
        "tilt": tilt,
        "singular": s["nsb_damping"] > 0,
        "slack_cable": slack,
        "safety_distance": s["obstacle_distance"] < sc.obstacle.safety_distance_m,
        "saturation": sat,
    }


def apply_stop_conditions(sc: Scenario, res: RunResult) -> tuple[RunResult, Status | None, dict]:
    """Cut the run at the first sample where a ``monitor.stop_on`` failure holds."""
    flags = monitors(sc, res)
    first = None
    for name in sc.monitor.stop_on:
        hits = np.nonzero(flags[name].any(axis=1))[0]
        if hits.size and (first is None or hits[0] < first[0]):
            first = (int(hits[0]), name)
    if first is None:
        return res, None, flags
    k = first[0] + 1
    cut = RunResult(
        res.t[:k],
        res.x[:k],
        {n: v[:k] for n, v in res.signals.items()},
        res.steps,
        res.stopped_early,
        float(res.t[k - 1]),
        res.step_stats,
    )
    cut.first_non_finite = getattr(res, "first_non_finite", None)
    return cut, MONITOR_STATUS[first[1]], {n: v[:k] for n, v in flags.items()}


def _err_stats(err: np.ndarray) -> dict:
    if err.size == 0:
        return {"rms_m": None, "max_m": None}
    return {"rms_m": float(np.sqrt(np.mean(err**2))), "max_m": float(err.max())}


def _finite_or_none(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_none(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def non_finite_report(
    sc: Scenario, res: RunResult, state_names: list[str], payload_names: list[str] | None = None
) -> dict | None:
    """When, where and what first became non-finite, or None.

    ``state_names``, ``payload_names``: one agent's and the payload's state entries (the
    manifest's ``state.agent`` and ``state.payload``).
    """
    nf = getattr(res, "first_non_finite", None)
    if nf is None:
        return None
    step, index = nf
    agent, local = divmod(index, len(state_names))
    dt = sc.simulation.dt_s * (5 if sc.simulation.controller == "zoh" else 1)
    if agent >= len(sc.agents):  # beyond the agents: the swinging payload's state
        local = index - len(sc.agents) * len(state_names)
        names = payload_names or []
        what = names[local] if local < len(names) else f"state[{index}]"
        return {"time_s": step * dt, "agent": None, "quantity": f"payload {what}"}
    return {"time_s": step * dt, "agent": agent + 1, "quantity": state_names[local]}


def compute_metrics(
    sc: Scenario,
    res: RunResult,
    wall_s: float,
    stop: Status | None = None,
    flags: dict | None = None,
    state_names: list[str] | None = None,
    payload_names: list[str] | None = None,
) -> dict:
    """The scenario's figures of merit (docs/results.md: metrics.json)."""
    m = _metrics(sc, res, wall_s, stop, flags if flags is not None else monitors(sc, res))
    if state_names is not None:
        m["non_finite"] = non_finite_report(sc, res, state_names, payload_names)
    m["criterion"] = evaluate_criterion(sc, m)
    return _finite_or_none(m)


def evaluate_criterion(sc: Scenario, m: dict) -> dict:
    """The scenario's pass criterion against the metrics."""
    c = sc.criterion
    lp = m["load_position_error"]["after_settle"]
    est = m["estimates"]
    # None: not applicable (a run that ends before the settle time has no settled error)
    checks = {
        "completed": m["status"] == Status.COMPLETED.value,
        "load_error_max_m": None if lp["max_m"] is None else lp["max_m"] <= c.load_error_max_m,
        "load_rms_max_m": None if lp["rms_m"] is None else lp["rms_m"] <= c.load_rms_max_m,
        "min_obstacle_distance_m": min(m["obstacle"]["min_distance_m"])
        >= c.min_obstacle_distance_m,
        "estimates_max_abs": est["finite"] and est["max_abs"] <= c.estimates_max_abs,
        "recovery_time_max_s": _recovery_check(m, c.recovery_time_max_s),
    }
    limits = {
        "load_error_max_m": c.load_error_max_m,
        "load_rms_max_m": c.load_rms_max_m,
        "min_obstacle_distance_m": c.min_obstacle_distance_m,
        "estimates_max_abs": c.estimates_max_abs,
        "recovery_time_max_s": c.recovery_time_max_s,
    }
    passed = all(ok is not False for ok in checks.values())
    return {"passed": passed, "checks": checks, "limits": limits}


def _recovery_check(m: dict, bound_s: float) -> bool | None:
    """Back within the band in time after the load-mass step.

    None where the run cannot tell: no step in the run, or it ends outside the band
    before the bound's time has passed.
    """
    lp = m["load_position_error"]
    if "recovery_time_s" not in lp:
        return None if math.isfinite(bound_s) else True
    if lp["recovery_time_s"] <= bound_s and not lp["outside_band_at_end"]:
        return True
    return False if lp["time_after_step_s"] > bound_s else None


def criterion_line(crit: dict) -> str:
    """``PASS``, ``FAIL (keys)``, with the checks that do not apply named."""
    failed = [k for k, ok in crit["checks"].items() if ok is False]
    na = [k for k, ok in crit["checks"].items() if ok is None]
    text = "PASS" if crit["passed"] else f"FAIL ({', '.join(failed)})"
    if na:
        text += f"; not applicable: {', '.join(na)} (not in this run: {_why_na(na)})"
    return text


def _why_na(keys: list[str]) -> str:
    reasons = []
    if {"load_error_max_m", "load_rms_max_m"} & set(keys):
        reasons.append("it ends before the settle time")
    if "recovery_time_max_s" in keys:
        reasons.append("no load-mass step, or too short a time after it")
    return "; ".join(reasons)


def _metrics(sc: Scenario, res: RunResult, wall_s: float, stop: Status | None, flags: dict) -> dict:
    s, t = res.signals, res.t
    err = np.linalg.norm(s["load_pos"] - s["load_pos_des"], axis=1)
    att_err = np.abs(s["load_att"] - s["load_att_des"])
    settled = t >= sc.simulation.settle_time_s
    m = {
        "scenario": sc.name,
        "plant": sc.plant,
        "controller": sc.controller,
        "status": (Status.DIVERGED if res.stopped_early else (stop or Status.COMPLETED)).value,
        "simulated_s": res.stop_time,
        "steps": res.steps,
        "load_position_error": {
            "after_settle": _err_stats(err[settled]),
            "settle_time_s": sc.simulation.settle_time_s,
        },
        "load_attitude_error_max_rad": float(att_err[settled].max()) if settled.any() else None,
    }
    t_step = sc.events.load_mass_step_time_s
    if sc.plant in ("paper", "swing", "team") and t_step < res.stop_time:
        after = t >= t_step
        above = np.nonzero(after & (err >= RECOVERY_BAND_M))[0]
        m["load_position_error"]["after_mass_step"] = _err_stats(err[after])
        m["load_position_error"]["recovery_time_s"] = (
            0.0 if above.size == 0 else float(t[above[-1]] - t_step + (t[1] - t[0]))
        )
        m["load_position_error"]["recovery_band_m"] = RECOVERY_BAND_M
        m["load_position_error"]["outside_band_at_end"] = bool(err[-1] >= RECOVERY_BAND_M)
        m["load_position_error"]["time_after_step_s"] = float(t[-1] - t_step)
    dist = s["obstacle_distance"]
    active = s["obstacle_activation"] > 0
    m["obstacle"] = {
        "min_distance_m": [float(v) for v in dist.min(axis=0)],
        "safety_distance_m": sc.obstacle.safety_distance_m,
        "activation_radius_m": [a.controller.activation_radius_m for a in sc.agents],
        # inside R (the activation h > 0) says where the vehicle went; the task acted only
        # where its gain is not zero as well (obstacle_gain = 0: never)
        "inside_activation_radius": [bool(v) for v in active.any(axis=0)],
        "task_acted": [
            bool(active[:, i].any() and a.controller.obstacle_gain != 0)
            for i, a in enumerate(sc.agents)
        ],
        "time_active_s": [
            float(v) for v in active.sum(axis=0) * (t[1] - t[0] if t.size > 1 else 0)
        ],
        "min_distance_while_active_m": [
            float(dist[active[:, i], i].min()) if active[:, i].any() else None
            for i in range(dist.shape[1])
        ],
    }
    m["lyapunov"] = _lyapunov_metrics(s, res) if "V" in s else None
    est = s["estimates"]
    m["estimates"] = {
        "finite": bool(np.all(np.isfinite(est))),
        "max_abs": float(np.abs(est).max()),
    }
    m["thrust_range_n"] = [float(s["thrust"].min()), float(s["thrust"].max())]
    m["tension_z_min_n"] = float(s["tension"][..., 2].min()) if sc.plant != "design" else None
    if sc.plant in ("swing", "team"):
        m["swing"] = swing_metrics(s, t, sc.simulation.settle_time_s)
    m["max_roll_pitch_rad"] = float(np.abs(s["uav_euler"][..., :2]).max())
    dt_rec = float(t[1] - t[0]) if t.size > 1 else 0.0
    m["failures"] = {
        name: {
            "samples": [int(v) for v in f.sum(axis=0)],
            "time_s": [float(v) * dt_rec for v in f.sum(axis=0)],
            "first_time_s": float(t[np.argmax(f.any(axis=1))]) if f.any() else None,
            "stops_run": name in sc.monitor.stop_on,
        }
        for name, f in flags.items()
    }
    m["any_nan"] = bool(not np.all(np.isfinite(res.x)))
    m["wall_time_s"] = wall_s
    m["real_time_factor"] = res.stop_time / wall_s if wall_s > 0 else None
    return m


#: ``V_dot / (1 + V)`` at most this along a run: V did not grow (the round-off of the
#: design model's identity V_dot = -e'Ke is far below it; tests/test_lyapunov.py).
VDOT_BOUND = 1e-9


def _lyapunov_metrics(s: dict, res: RunResult) -> dict:
    """V_dot along the run: recorded samples, every step if asked, the residual's terms."""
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
        k: _rms(s[f"residual_{k}"])
        for k in ("lag", "disturbance_rate", "arm_coupling", "projection")
    }
    return lyap


def _rms(v: np.ndarray) -> float:
    """Root mean square, scaled first: a diverged run's 1e200 gives its size, not inf."""
    peak = float(np.max(np.abs(v))) if v.size else 0.0
    if not np.isfinite(peak) or peak == 0.0:
        return peak
    return peak * float(np.sqrt(np.mean((v / peak) ** 2)))


def swing_metrics(s: dict, t: np.ndarray, settle_s: float) -> dict:
    """The swinging payload's figures: swing, slack, tension, cable angles.

    The swing is the payload's position minus the quasi-static position (7)-(9) of the same
    end-effectors (a team's: ``symbolic.team.swing``); the residual swing its attachment
    points' offset from where the controller's references mean them to hang from the same
    end-effectors (the record ``swing_residual``: the same for the paper's references, the
    planned cable lead taken away for the load-aware ones); a slack event is a cable going
    from taut to slack between two records.
    """
    swing = np.linalg.norm(s["swing"], axis=1)
    residual = np.linalg.norm(s["swing_residual"], axis=1)
    settled = t >= settle_s

    def rms(v):
        return float(np.sqrt(np.mean(v[settled] ** 2))) if settled.any() else None

    taut = s["cable_taut"] > 0
    events = [int(v) for v in (taut[:-1] & ~taut[1:]).sum(axis=0)]
    return {
        "rms_m": float(np.sqrt(np.mean(swing**2))),
        "max_m": float(swing.max()),
        "rms_after_settle_m": rms(swing),
        "residual_rms_after_settle_m": rms(residual),
        "residual_max_after_settle_m": float(residual[settled].max()) if settled.any() else None,
        "slack_events": events,
        "slack_samples": [int(v) for v in (~taut).sum(axis=0)],
        "min_tension_n": [float(v) for v in s["cable_tension"].min(axis=0)],
        "max_tension_n": [float(v) for v in s["cable_tension"].max(axis=0)],
        "max_cable_angle_rad": [float(v) for v in s["cable_angle"].max(axis=0)],
    }
