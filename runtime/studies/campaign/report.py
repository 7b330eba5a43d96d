"""What a campaign measured.

The metrics' distributions, the criterion's outcome, the worst runs with the commands
that repeat them, and the figure.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from runtime.io.figures import save_figure
from runtime.studies.campaign.file import METRICS, Campaign


def summarize(
    campaign: Campaign, runs: dict[int, dict], n_new: int, elapsed: float, workers: int | None
) -> dict:
    """Distributions of the metrics and the worst runs."""
    dist = {}
    for name in METRICS:
        vals = np.array(
            [r["metrics"][name] for r in runs.values() if r["metrics"].get(name) is not None], float
        )
        if vals.size:
            levels = ("min", "p5", "median", "p95", "max")
            quantiles = np.percentile(vals, [0, 5, 50, 95, 100])
            dist[name] = {
                "n": int(vals.size),
                "mean": float(vals.mean()),
                "std": float(vals.std()),
                **{k: float(v) for k, v in zip(levels, quantiles, strict=True)},
            }
    worst = {}
    for name, larger_worse in METRICS.items():
        ranked = [r for r in runs.values() if r["metrics"].get(name) is not None]
        ranked.sort(key=lambda r: r["metrics"][name], reverse=larger_worse)
        worst[name] = [
            {
                "index": r["index"],
                "seed": r["seed"],
                "value": r["metrics"][name],
                "reproduce": reproduce_command(campaign, r["values"]),
            }
            for r in ranked[:3]
        ]
    statuses = {}
    criterion = {"passed": 0, "failed": 0, "failed_checks": {}, "not_applicable": {}}
    for r in runs.values():
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        if r.get("criterion_passed") is not None:
            criterion["passed" if r["criterion_passed"] else "failed"] += 1
        for key, ok in r.get("criterion_checks", {}).items():
            where = {False: "failed_checks", None: "not_applicable"}.get(ok)
            if where:
                criterion[where][key] = criterion[where].get(key, 0) + 1
    return {
        "campaign": campaign.name,
        "scenario": campaign.scenario,
        "runs": len(runs),
        "statuses": statuses,
        "criterion": criterion,
        "new_runs": n_new,
        "elapsed_s": elapsed,
        "runs_per_s": n_new / elapsed if elapsed > 0 else None,
        "workers": workers,
        "metrics": dist,
        "worst": worst,
    }


def reproduce_command(campaign: Campaign, values: dict) -> str:
    """The shell command that repeats one run of the campaign, quoted to paste as printed."""
    from runtime.io.provenance import command_line

    values = values | campaign.fixed_values()
    overrides = [f"{k}={toml_value(v)}" for k, v in values.items()]
    if campaign.record_every is not None:
        overrides.append(f"simulation.record_every={campaign.record_every}")
    return command_line("runtime.simulate", Path(campaign.scenario), overrides, campaign.duration_s)


def toml_value(v) -> str:
    """``v`` (a number, string or list of them) as TOML, for ``--set``: JSON but ``inf``."""
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return json.dumps(v)


def criterion_summary(campaign: Campaign, criterion: dict) -> str:
    """``18 passed, 2 failed (load_error_max_m 2)``, with where the bounds come from."""
    text = f"{criterion['passed']} passed, {criterion['failed']} failed"
    if criterion["failed_checks"]:
        text += " (" + ", ".join(f"{k} {n}" for k, n in criterion["failed_checks"].items()) + ")"
    if criterion.get("not_applicable"):
        na = ", ".join(f"{k} {n}" for k, n in criterion["not_applicable"].items())
        text += f"; not applicable: {na}"
    own = ", ".join(f"{k} = {toml_value(v)}" for k, v in campaign.criterion.items())
    where = f"the scenario's, with the campaign's {own}" if own else "the scenario's"
    return f"criterion ({where}): {text}"


def status_line(statuses: dict[str, int]) -> str:
    """``998 completed, 2 diverged``: the most frequent first."""
    ranked = sorted(statuses.items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{n} {status.replace('_', ' ')}" for status, n in ranked)


#: The criterion's bound on each metric it checks: metric -> (criterion key, its side).
BOUNDS = {
    "load_rms_m": ("load_rms_max_m", "max"),
    "load_max_m": ("load_error_max_m", "max"),
    "load_max_after_step_m": ("load_error_max_m", "max"),
    "recovery_time_s": ("recovery_time_max_s", "max"),
    "min_obstacle_distance_m": ("min_obstacle_distance_m", "min"),
    "estimates_max_abs": ("estimates_max_abs", "max"),
}


def distributions_figure(runs: dict[int, dict], limits: dict[str, float] | None = None):
    """Histograms of every metric, in whole runs, each with its criterion's bound.

    The bound (red) is drawn where it is finite: runs beyond it fail that check.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    limits = limits or {}
    names = [n for n in METRICS if any(r["metrics"].get(n) is not None for r in runs.values())]
    cols = 3
    rows = max(1, math.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(12, 3.2 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        vals = [r["metrics"][name] for r in runs.values() if r["metrics"].get(name) is not None]
        ax.hist(vals, bins=30, color="tab:blue", alpha=0.8)
        key, side = BOUNDS.get(name, (None, None))
        bound = limits.get(key) if key else None
        if bound is not None and math.isfinite(bound) and (side == "max" or bound > 0):
            ax.axvline(bound, color="tab:red", lw=1.5, label=f"{key} {bound:g}")
            ax.legend(fontsize=8)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel(name)
        ax.set_ylabel("runs")
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    fig.suptitle(f"{len(runs)} runs")
    fig.tight_layout()
    return fig


def plot_summary(runs: dict[int, dict], path: Path, limits: dict[str, float] | None = None):
    """``distributions.png``: the histograms with the criterion's bounds."""
    fig = distributions_figure(runs, limits)
    save_figure(fig, path, dpi=100, tight=False)
