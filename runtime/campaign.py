"""``python -m runtime.campaign CAMPAIGN.toml``: Monte Carlo over a scenario.

Each run draws the campaign's parameters from their distributions with its own seed
``SeedSequence([seed, index])``, so a run's draws do not depend on which worker ran it
or in which order. Runs execute on local processes (``--workers``, default: all cores)
or on a Dask cluster (``--scheduler ADDRESS``). Every finished run is appended at once
to ``runs.jsonl``; ``--resume`` skips the runs already there. The summary gives each
metric's distribution, the worst runs with the ``--set`` overrides that reproduce them,
and a figure of the distributions.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import multiprocessing
import os
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from runtime.cli import HelpFormatter, plain_help
from runtime.library import ROOT, Library, LibraryError, team_library
from runtime.scenario import (
    CriterionParams,
    ScenarioError,
    effective_value,
    read_scenario_data,
    scenario_from_data,
    set_value,
)

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "log_uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "scale_uniform": ("low", "high"),
    "scale_normal": ("mean", "std"),
    "choice": ("values",),
}
#: Optional key of every distribution: ``tie = true`` draws one value for every element of
#: a vector key (the same gain on every axis).
OPTIONAL = ("tie",)
CAMPAIGN_KEYS = (
    "name",
    "scenario",
    "runs",
    "seed",
    "duration_s",
    "record_every",
    "parameters",
    "criterion",
)
#: Metrics kept per run, and whether larger is worse (for the worst-run ranking).
METRICS = {
    "load_rms_m": True,
    "load_max_m": True,
    "load_max_after_step_m": True,
    "recovery_time_s": True,
    "min_obstacle_distance_m": False,
    "max_roll_pitch_rad": True,
    "thrust_max_n": True,
    "tension_z_min_n": False,
    "estimates_max_abs": True,
    "swing_rms_m": True,
    "swing_residual_rms_m": True,
    "slack_events": True,
    "min_cable_tension_n": False,
}


class CampaignError(ScenarioError):
    """A campaign file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Campaign:
    """A checked campaign file."""

    name: str
    path: str
    scenario: str
    runs: int
    seed: int
    duration_s: float | None
    record_every: int | None
    parameters: dict
    criterion: dict = field(default_factory=dict)
    """The campaign's own pass-criterion bounds over the scenario's (``[criterion]``)."""

    def fixed_values(self) -> dict:
        """The values every run sets besides its draws: ``{dotted key: value}``."""
        return {f"criterion.{k}": v for k, v in self.criterion.items()}


def _fail(path, key, msg):
    raise CampaignError(f"{path}: {key}: {msg}")


def load_campaign(path: Path) -> Campaign:
    """Read and check a campaign file (its scenario is checked too)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: malformed TOML: {exc}") from None
    for key in data:
        if key not in CAMPAIGN_KEYS:
            _fail(path, key, f"unknown key (expected one of {', '.join(CAMPAIGN_KEYS)})")
    for key in ("name", "scenario", "runs", "seed"):
        if key not in data:
            _fail(path, key, "missing required key")
    if not isinstance(data["runs"], int) or isinstance(data["runs"], bool) or data["runs"] < 1:
        _fail(path, "runs", f"expected a positive integer, got {data['runs']!r}")
    if not isinstance(data["seed"], int) or isinstance(data["seed"], bool) or data["seed"] < 0:
        _fail(path, "seed", f"expected a non-negative integer, got {data['seed']!r}")
    duration = data.get("duration_s")
    if duration is not None and (
        not isinstance(duration, int | float) or not math.isfinite(duration) or duration <= 0
    ):
        _fail(path, "duration_s", f"must be a positive number, got {duration!r}")
    rec = data.get("record_every")
    if rec is not None and (not isinstance(rec, int) or rec < 1):
        _fail(path, "record_every", f"expected a positive integer, got {rec!r}")
    scenario = (path.parent / data["scenario"]).resolve()
    base = read_scenario_data(scenario)
    scenario_from_data(copy.deepcopy(base), scenario)  # the base scenario must be valid
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        _fail(path, "parameters", "expected a table")
    for key, spec in params.items():
        where = f"parameters.{key}"
        if not isinstance(spec, dict) or "dist" not in spec:
            _fail(path, where, "expected a table with 'dist' and its parameters")
        kind = spec["dist"]
        if kind not in DISTRIBUTIONS:
            _fail(
                path, f"{where}.dist", f"expected one of {', '.join(DISTRIBUTIONS)}, got {kind!r}"
            )
        for arg in DISTRIBUTIONS[kind]:
            if arg not in spec:
                _fail(path, f"{where}.{arg}", f"missing for dist = {kind!r}")
        extra = set(spec) - {"dist", *DISTRIBUTIONS[kind], *OPTIONAL}
        if extra:
            _fail(path, f"{where}.{sorted(extra)[0]}", "unknown key")
        check_distribution(path, where, spec)
        if effective_value(base, key) is None:
            _fail(path, where, "not a key of the scenario (see runtime/params.py)")
    crit = data.get("criterion", {})
    if not isinstance(crit, dict):
        _fail(path, "criterion", "expected a table")
    known = [f.name for f in fields(CriterionParams)]
    for key, v in crit.items():
        if key not in known:
            _fail(path, f"criterion.{key}", f"unknown key (expected one of {', '.join(known)})")
        if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
            _fail(path, f"criterion.{key}", f"expected a number, got {v!r}")
    return Campaign(
        name=str(data["name"]),
        path=str(path),
        scenario=str(scenario),
        runs=int(data["runs"]),
        seed=int(data["seed"]),
        duration_s=None if duration is None else float(duration),
        record_every=rec,
        parameters=params,
        criterion={k: float(v) for k, v in crit.items()},
    )


def check_distribution(path, where: str, spec: dict) -> None:
    """The numbers of one distribution: ``low < high`` (both positive for ``log_uniform``)."""
    kind = spec["dist"]
    if "tie" in spec and not isinstance(spec["tie"], bool):
        _fail(path, f"{where}.tie", f"expected true or false, got {spec['tie']!r}")
    if kind == "choice":
        if not isinstance(spec["values"], list) or not spec["values"]:
            _fail(path, f"{where}.values", "expected a non-empty list")
        return
    a, b = (spec[k] for k in DISTRIBUTIONS[kind])
    for name, v in zip(DISTRIBUTIONS[kind], (a, b), strict=True):
        items = v if isinstance(v, list) else [v]  # one number, or one per element
        ok = bool(items) and all(
            not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x)
            for x in items
        )
        if not ok:
            _fail(path, f"{where}.{name}", f"expected a finite number or a list, got {v!r}")
    lo, hi = np.asarray(a, float), np.asarray(b, float)
    if kind in ("uniform", "log_uniform", "scale_uniform") and not np.all(lo < hi):
        _fail(path, f"{where}.high", f"must be > low ({a}), got {b}")
    if kind == "log_uniform" and not np.all(lo > 0):
        _fail(path, f"{where}.low", f"must be > 0 for a log-uniform draw, got {a}")
    if kind in ("normal", "scale_normal") and not np.all(hi >= 0):
        _fail(path, f"{where}.std", f"must be >= 0, got {b}")


def draw_values(parameters: dict, base: dict, seed: list[int]) -> dict:
    """Values of ``parameters`` (``{dotted key: distribution}``) drawn from ``seed``.

    Keys in sorted order, each from the same generator; ``tie``: one draw for every element
    of a vector key. Returns ``{dotted key: value}`` shaped as the scenario's value.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    out = {}
    for key in sorted(parameters):
        spec = parameters[key]
        kind = spec["dist"]
        current = effective_value(base, key)
        full = np.shape(current)
        shape = () if spec.get("tie", False) else full
        if kind == "uniform":
            v = rng.uniform(spec["low"], spec["high"], shape)
        elif kind == "log_uniform":
            v = np.exp(rng.uniform(np.log(spec["low"]), np.log(spec["high"]), shape))
        elif kind == "normal":
            v = rng.normal(spec["mean"], spec["std"], shape)
        elif kind == "scale_uniform":
            v = np.asarray(current, float) * rng.uniform(spec["low"], spec["high"])
        elif kind == "scale_normal":
            v = np.asarray(current, float) * rng.normal(spec["mean"], spec["std"])
        else:
            v = np.asarray(spec["values"])[rng.integers(len(spec["values"]))]
        if kind not in ("scale_uniform", "scale_normal"):
            v = np.broadcast_to(v, full)
        out[key] = np.asarray(v).tolist()
    return out


def draw(campaign: Campaign, base: dict, index: int) -> dict:
    """The parameter values of run ``index``: ``{dotted key: value}``, reproducible."""
    return draw_values(campaign.parameters, base, [campaign.seed, index])


_WORKER: dict = {}


def run_one(campaign: Campaign, index: int) -> dict:
    """Run ``index`` of the campaign; never raises for a bad draw or a diverged run."""
    values = draw(campaign, scenario_data(campaign.scenario), index)
    record = {"index": index, "seed": [campaign.seed, index], "values": values}
    return record | run_values(
        campaign.scenario,
        values | campaign.fixed_values(),
        campaign.duration_s,
        campaign.record_every,
    )


def scenario_data(path: str) -> dict:
    """A scenario file's data with its bases merged, parsed once per worker process."""
    if "base" not in _WORKER:
        _WORKER["base"] = {}
    if path not in _WORKER["base"]:
        _WORKER["base"][path] = read_scenario_data(Path(path))
    return _WORKER["base"][path]


def run_values(
    scenario: str, values: dict, duration_s: float | None, record_every: int | None
) -> dict:
    """Fly ``scenario`` with ``values`` (dotted key -> value); status and flat metrics.

    Never raises for bad values (status ``invalid``) or a diverged run.
    """
    from runtime.flight import fly

    if "lib" not in _WORKER:
        _WORKER["lib"] = Library()
        _WORKER["teams"] = {}
    data = copy.deepcopy(scenario_data(scenario))
    for key, v in values.items():
        set_value(data, key, v)
    if record_every is not None:
        set_value(data, "simulation.record_every", record_every)
    try:
        sc = scenario_from_data(data, Path(scenario))
        lib = _WORKER["lib"]
        if sc.team_size is not None:  # a team's own library, loaded once per worker
            key = (sc.kind, sc.team_size)
            if key not in _WORKER["teams"]:
                _WORKER["teams"][key] = team_library(*key)
            lib = _WORKER["teams"][key]
        run = fly(sc, lib, duration_s)
    except ScenarioError as exc:
        return {"status": "invalid", "error": str(exc), "metrics": {}}
    m, wall = run.metrics, run.wall_s
    lp = m["load_position_error"]
    flat = {
        "load_rms_m": lp["after_settle"]["rms_m"],
        "load_max_m": lp["after_settle"]["max_m"],
        "load_max_after_step_m": lp.get("after_mass_step", {}).get("max_m"),
        "recovery_time_s": lp.get("recovery_time_s"),
        "min_obstacle_distance_m": min(m["obstacle"]["min_distance_m"]),
        "max_roll_pitch_rad": m["max_roll_pitch_rad"],
        "thrust_max_n": m["thrust_range_n"][1],
        "tension_z_min_n": m["tension_z_min_n"],
        "estimates_max_abs": m["estimates"]["max_abs"],
    }
    swing = m.get("swing")
    flat.update(
        {
            "swing_rms_m": swing and swing["rms_after_settle_m"],
            "swing_residual_rms_m": swing and swing["residual_rms_after_settle_m"],
            "slack_events": swing and sum(swing["slack_events"]),
            "min_cable_tension_n": swing and min(swing["min_tension_n"]),
        }
    )
    flat = {k: (None if v is None or not np.isfinite(v) else float(v)) for k, v in flat.items()}
    return {
        "status": m["status"],
        "criterion_passed": m["criterion"]["passed"],
        "criterion_checks": m["criterion"]["checks"],
        "metrics": flat,
        "wall_time_s": wall,
    }


def read_runs(path: Path) -> dict[int, dict]:
    """Finished runs in ``runs.jsonl`` by index; a torn last line (a kill) is ignored."""
    runs = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            runs[int(rec["index"])] = rec
    return runs


def execute(campaign: Campaign, indices: list[int], workers: int, scheduler: str | None):
    """Yield run results as they finish, on Dask, local processes, or in this process."""
    if scheduler:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(scheduler, timeout="30s") as client:
            futures = client.map(run_one, [campaign] * len(indices), indices, pure=False)
            for fut in dask_completed(futures):
                yield fut.result()
        return
    if workers <= 1:
        for i in indices:
            yield run_one(campaign, i)
        return
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_one, campaign, i) for i in indices]
        for fut in as_completed(futures):
            yield fut.result()


def run_campaign(
    campaign: Campaign,
    out_dir: Path,
    workers: int,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict:
    """Run every missing run of the campaign into ``out_dir``; returns the summary."""
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    runs_path = out_dir / "runs.jsonl"
    done = read_runs(runs_path) if resume else {}
    if not resume and runs_path.exists():
        runs_path.unlink()
    if resume and runs_path.exists():  # rewrite without a torn last line before appending
        runs_path.write_text("".join(json.dumps(done[i]) + "\n" for i in sorted(done)))
    todo = [i for i in range(campaign.runs) if i not in done]
    failures = sum(1 for r in done.values() if r["status"] != "completed")
    sc = scenario_from_data(read_scenario_data(Path(campaign.scenario)), Path(campaign.scenario))
    if sc.team_size is not None:  # built here once if missing, not by each worker at once
        team_library(sc.kind, sc.team_size)
    start = time.perf_counter()
    bar = tqdm(
        total=campaign.runs,
        initial=len(done),
        unit="run",
        disable=not progress,
        desc=campaign.name,
        dynamic_ncols=True,
    )
    with open(runs_path, "a") as f:
        for rec in execute(campaign, todo, workers, scheduler):
            f.write(json.dumps(rec) + "\n")
            f.flush()
            done[rec["index"]] = rec
            failures += rec["status"] != "completed"
            bar.update(1)
            bar.set_postfix(failures=failures)
    bar.close()
    elapsed = time.perf_counter() - start
    summary = summarize(campaign, done, len(todo), elapsed, workers if not scheduler else None)
    summary["criterion"]["limits"] = criterion_limits(campaign)
    summary["provenance"] = campaign_provenance(campaign)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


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
            q = np.percentile(vals, [0, 5, 50, 95, 100])
            dist[name] = {
                "n": int(vals.size),
                "mean": float(vals.mean()),
                "std": float(vals.std()),
                "min": float(q[0]),
                "p5": float(q[1]),
                "median": float(q[2]),
                "p95": float(q[3]),
                "max": float(q[4]),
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


def campaign_provenance(campaign: Campaign) -> dict:
    """What produced the campaign: its file and hash, and its scenario's provenance."""
    import hashlib

    from runtime.provenance import provenance

    lib = _WORKER.get("lib") or Library()
    path = Path(campaign.path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    base = provenance(Path(campaign.scenario), [], campaign.duration_s, lib)
    base.pop("command")  # each run's own command is in "worst"
    return {"campaign": str(path), "campaign_sha256": digest, **base}


def reproduce_command(campaign: Campaign, values: dict) -> str:
    """The shell command that repeats one run of the campaign, quoted to paste as printed."""
    from runtime.provenance import command_line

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


def criterion_limits(campaign: Campaign) -> dict[str, float]:
    """Each run's criterion bounds: the scenario's ``[criterion]`` with the campaign's over it."""
    data = copy.deepcopy(scenario_data(campaign.scenario))
    for key, v in campaign.fixed_values().items():
        set_value(data, key, v)
    sc = scenario_from_data(data, Path(campaign.scenario))
    return {f.name: float(getattr(sc.criterion, f.name)) for f in fields(CriterionParams)}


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
    import matplotlib.pyplot as plt

    fig = distributions_figure(runs, limits)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def benchmark_campaign(n_runs: int, workers: int = 2, name: str = "robustness") -> dict:
    """Throughput of ``n_runs`` runs of 10 s of campaign ``name`` on local workers."""
    import tempfile

    camp = load_campaign(ROOT / "scenarios" / "campaigns" / f"{name}.toml")
    camp = Campaign(**{**camp.__dict__, "runs": n_runs, "duration_s": 10.0})
    with tempfile.TemporaryDirectory() as tmp:
        s = run_campaign(camp, Path(tmp), workers, progress=False)
    return {
        "campaign": name,
        "runs": n_runs,
        "duration_s": 10.0,
        "workers": workers,
        "elapsed_s": s["elapsed_s"],
        "runs_per_s": s["runs_per_s"],
    }


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = _Parser(
        prog="python -m runtime.campaign",
        description=plain_help(__doc__),
        formatter_class=HelpFormatter,
        epilog="exit codes: 0 done; 2 bad input (campaign file, its scenario, options, library)",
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
    parser.add_argument("--no-plots", action="store_true", help="skip the distributions figure")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        camp = load_campaign(args.campaign)
        if args.runs is not None:
            if args.runs < 1:
                raise CampaignError(f"--runs: expected a positive integer, got {args.runs}")
            camp = Campaign(**{**camp.__dict__, "runs": args.runs})
        if args.workers < 1:
            raise CampaignError(f"--workers: expected a positive integer, got {args.workers}")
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
    summary = run_campaign(camp, out, args.workers, args.scheduler, args.resume, not args.quiet)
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


if __name__ == "__main__":
    sys.exit(main())
