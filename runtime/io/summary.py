"""A run's metrics as the few lines ``python -m runtime.simulate`` prints."""

from __future__ import annotations

from runtime.analysis.metrics import VDOT_BOUND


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


def _cm(stats: dict) -> str:
    if stats["rms_m"] is None:
        return "n/a (the run ends before the settle time)"
    return f"{100 * stats['rms_m']:.2f} cm / {100 * stats['max_m']:.2f} cm"
