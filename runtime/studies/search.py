"""``python -m runtime.search SEARCH.toml``: a random search of gains over several scenarios.

A search file names the scenarios every candidate flies (with a weight each, and values
of their own under ``set``: the same file at another rate, say), the keys it
varies and their distributions (a campaign's: ``uniform``, ``log_uniform``, ``choice``,
...; ``tie = true`` draws one value for every element of a vector key), a budget of
``runs`` candidates and a ``seed``. Candidate 0 is the scenarios as written; candidate i
draws its values from ``SeedSequence([seed, i])``, so a search reproduces whatever the
workers or the order. An optional second stage, ``refine = { runs = N, spread = s }``,
then draws N candidates around the best feasible one of the first ``runs`` (a log-uniform
key times ``exp(s z)``, a uniform one plus ``s (high - low) z``, ``z`` standard normal, both
kept inside their bounds; a choice re-drawn with probability ``s``), from the same seeds.
Every candidate flies every scenario with the same values; its cost
is ``sum_s weight_s sum_k objective_k metric_k(s)`` over the ``[objective]`` table's
metrics (the campaign's flat metrics: ``load_rms_m``, ``swing_residual_rms_m``, ...);
a candidate that breaks a ``[constraints]`` bound in any scenario, or does not complete
one, is infeasible. Each candidate is appended to ``runs.jsonl`` as it finishes
(``--resume`` continues); ``summary.json`` ranks the feasible ones, and ``best.toml``
holds the best candidate's values as TOML tables to put in a scenario file that extends
the first scenario (the search file and its hash are recorded in both).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.core.library import ROOT, Library, LibraryError
from runtime.io.cli import CommandParser
from runtime.scenario import (
    ScenarioError,
    effective_value,
    flatten_keys,
    is_key,
    read_scenario_data,
    read_study_file,
    scenario_from_data,
    set_value,
)
from runtime.studies.campaign import (
    DISTRIBUTIONS,
    METRICS,
    OPTIONAL,
    check_distribution,
    draw_values,
    read_runs,
    run_values,
    scenario_data,
)
from runtime.studies.pool import worker_pool

SEARCH_KEYS = ("name", "description", "runs", "seed", "scenarios", "fixed", "parameters",
               "objective", "constraints", "record_every", "refine")  # fmt: skip
#: Constraints a candidate must meet in every scenario: the bound and how it applies.
CONSTRAINTS = {
    "slack_events_max": ("slack_events", "max"),
    "min_obstacle_distance_m": ("min_obstacle_distance_m", "min"),
    "max_roll_pitch_rad": ("max_roll_pitch_rad", "max"),
    "min_cable_tension_n": ("min_cable_tension_n", "min"),
}


class SearchError(ScenarioError):
    """A search file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Search:
    """A checked search file."""

    name: str
    path: str
    runs: int
    seed: int
    scenarios: list[tuple[str, float, dict]]
    fixed: dict
    parameters: dict
    objective: dict[str, float]
    constraints: dict[str, float]
    record_every: int | None
    refine_runs: int = 0
    refine_spread: float = 0.0

    @property
    def total(self) -> int:
        """Candidates of both stages."""
        return self.runs + self.refine_runs


def _fail(path, key, msg):
    raise SearchError(f"{path}: {key}: {msg}")


def _positive_int(path, key, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        _fail(path, key, f"expected a non-negative integer, got {value!r}")
    return value


def load_search(path: Path) -> Search:
    """Read and check a search file (its scenarios are checked too)."""
    path = Path(path)
    required = ("name", "runs", "seed", "scenarios", "parameters", "objective")
    data = read_study_file(path, "search file", SEARCH_KEYS, required, SearchError)
    runs = _positive_int(path, "runs", data["runs"])
    if runs < 1:
        _fail(path, "runs", "expected at least 1")
    seed = _positive_int(path, "seed", data["seed"])
    record_every = data.get("record_every")
    if record_every is not None and _positive_int(path, "record_every", record_every) < 1:
        _fail(path, "record_every", "expected a positive integer")
    scenarios = scenario_entries(path, data["scenarios"])
    fixed = flatten_keys(data.get("fixed", {}))
    datas = {file: read_scenario_data(Path(file)) for file, _, _ in scenarios}
    for key in fixed:
        for file, scenario in datas.items():
            if not is_key(scenario, key):
                _fail(path, f"fixed.{key}", f"not a key of {Path(file).name}")
    params = _parameters(path, data["parameters"], datas)
    objective, constraints = _objective(path, data["objective"], data.get("constraints", {}))
    refine = data.get("refine", {"runs": 0, "spread": 0.0})
    if not isinstance(refine, dict) or set(refine) != {"runs", "spread"}:
        _fail(path, "refine", "expected a table with runs and spread")
    refine_runs = _positive_int(path, "refine.runs", refine["runs"])
    spread = refine["spread"]
    if isinstance(spread, bool) or not isinstance(spread, int | float) or not 0 <= spread <= 1:
        _fail(path, "refine.spread", f"expected a number in [0, 1], got {spread!r}")
    overlap = sorted(set(fixed) & set(params))
    if overlap:
        _fail(path, f"fixed.{overlap[0]}", "also in [parameters]: a key is fixed or drawn")
    return Search(
        str(data["name"]), str(path), runs, seed, scenarios, fixed, dict(params),
        {k: float(v) for k, v in objective.items()},
        {k: float(v) for k, v in constraints.items()}, record_every, refine_runs, float(spread),
    )  # fmt: skip


def scenario_entries(path: Path, entries) -> list[tuple[str, float, dict]]:
    """The ``[[scenarios]]``: each file, weight and own overrides, each scenario checked."""
    scenarios = []
    if not isinstance(entries, list) or not entries:
        _fail(path, "scenarios", "expected a non-empty array of tables ([[scenarios]])")
    for i, entry in enumerate(entries):
        where = f"scenarios[{i}]"
        if not isinstance(entry, dict) or "file" not in entry:
            _fail(path, where, "expected a table with 'file' (and 'weight', 'set')")
        extra = set(entry) - {"file", "weight", "set"}
        if extra:
            _fail(path, f"{where}.{sorted(extra)[0]}", "unknown key (expected file, weight, set)")
        weight = entry.get("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, int | float) or weight < 0:
            _fail(path, f"{where}.weight", f"expected a number >= 0, got {weight!r}")
        file = (path.parent / entry["file"]).resolve()
        if not file.is_file():
            _fail(path, f"{where}.file", f"no such scenario file: {entry['file']}")
        own = flatten_keys(entry.get("set", {}))
        scenario = read_scenario_data(file)
        for key, value in own.items():
            if not is_key(scenario, key):
                _fail(path, f"{where}.set.{key}", f"not a key of {file.name}")
            set_value(scenario, key, value)
        scenario_from_data(scenario, file)  # each scenario must be valid, with its own values
        scenarios.append((str(file), float(weight), own))
    return scenarios


def _parameters(path: Path, params, datas: dict) -> dict:
    """The ``[parameters]``: each a distribution over a key every scenario has."""
    if not isinstance(params, dict) or not params:
        _fail(path, "parameters", "expected a non-empty table of distributions")
    for key, spec in params.items():
        where = f"parameters.{key}"
        if not isinstance(spec, dict) or spec.get("dist") not in DISTRIBUTIONS:
            _fail(path, where, f"expected a table with dist = one of {', '.join(DISTRIBUTIONS)}")
        missing = [a for a in DISTRIBUTIONS[spec["dist"]] if a not in spec]
        if missing:
            _fail(path, f"{where}.{missing[0]}", f"missing for dist = {spec['dist']!r}")
        extra = set(spec) - {"dist", *DISTRIBUTIONS[spec["dist"]], *OPTIONAL}
        if extra:
            _fail(path, f"{where}.{sorted(extra)[0]}", "unknown key")
        check_distribution(path, where, spec)
        for file, scenario in datas.items():
            if not is_key(scenario, key):
                _fail(path, where, f"not a key of {Path(file).name} (see docs/scenarios.md)")
    return params


def _objective(path: Path, objective, constraints) -> tuple[dict, dict]:
    """The ``[objective]`` metric weights and the ``[constraints]`` bounds, checked."""
    if not isinstance(objective, dict) or not objective:
        _fail(path, "objective", "expected a table of metric weights")
    for key, w in objective.items():
        if key not in METRICS:
            _fail(
                path, f"objective.{key}", f"unknown metric (expected one of {', '.join(METRICS)})"
            )
        if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w):
            _fail(path, f"objective.{key}", f"expected a number, got {w!r}")
    for key, bound in constraints.items():
        if key not in CONSTRAINTS:
            _fail(path, f"constraints.{key}", f"expected one of {', '.join(CONSTRAINTS)}")
        if isinstance(bound, bool) or not isinstance(bound, int | float):
            _fail(path, f"constraints.{key}", f"expected a number, got {bound!r}")
    return objective, constraints


def candidate_values(search: Search, index: int, around: dict | None = None) -> dict:
    """Candidate ``index``'s values (dotted key -> value), ``[fixed]`` included.

    Candidate 0 takes the drawn keys' values from the first scenario as written; a
    candidate of the second stage (``index >= runs``) perturbs ``around`` (``perturb``).
    """
    base = scenario_data(search.scenarios[0][0])
    if index == 0:
        drawn = {key: effective_value(base, key) for key in sorted(search.parameters)}
    elif index >= search.runs:
        drawn = perturb(search, around, [search.seed, index])
    else:
        drawn = draw_values(search.parameters, base, [search.seed, index])
    return {**search.fixed, **drawn}


def perturb(search: Search, values: dict, seed: list[int]) -> dict:
    """``values`` of the drawn keys moved at random by ``search.refine_spread`` (module doc)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    s = search.refine_spread
    out = {}
    for key in sorted(search.parameters):
        spec, v = search.parameters[key], np.asarray(values[key], dtype=object)
        kind = spec["dist"]
        if kind == "choice":
            pick = rng.random() < s
            choice = spec["values"][rng.integers(len(spec["values"]))]
            out[key] = choice if pick else values[key]
            continue
        x = np.asarray(values[key], float)
        shape = () if spec.get("tie", False) else x.shape
        lo, hi = (np.broadcast_to(np.asarray(spec[k], float), x.shape) for k in ("low", "high"))
        if kind == "log_uniform":
            x = x * np.exp(s * rng.standard_normal(shape))
        else:
            x = x + s * (hi - lo) * rng.standard_normal(shape)
        out[key] = np.clip(x, lo, hi).tolist() if v.shape else float(np.clip(x, lo, hi))
    return out


def evaluate(search: Search, index: int, around: dict | None = None) -> dict:
    """Fly every scenario with candidate ``index``'s values; its cost and feasibility."""
    values = candidate_values(search, index, around)
    per, cost, feasible, why = [], 0.0, True, []
    for file, weight, own in search.scenarios:
        rec = run_values(file, {**own, **values}, None, search.record_every)
        m = rec["metrics"]
        per.append({"scenario": file, "set": own, "status": rec["status"], "metrics": m})
        if rec["status"] != "completed":
            feasible = False
            why.append(f"{Path(file).name}: {rec['status']}")
            continue
        for key, w in search.objective.items():
            v = m.get(key)
            if v is None:
                feasible = False
                why.append(f"{Path(file).name}: no {key}")
            else:
                cost += weight * w * v
        for key, bound in search.constraints.items():
            metric, side = CONSTRAINTS[key]
            v = m.get(metric)
            bad = v is not None and (v > bound if side == "max" else v < bound)
            if bad:
                feasible = False
                why.append(f"{Path(file).name}: {metric} {v:.4g} ({side} {bound:g})")
    return {
        "index": index,
        "seed": [search.seed, index],
        "values": values,
        "cost": cost if feasible else None,
        "feasible": feasible,
        "infeasible_because": why,
        "scenarios": per,
    }


def _execute(search: Search, indices: list[int], workers: int, around: dict | None = None):
    if workers <= 1:
        for i in indices:
            yield evaluate(search, i, around)
        return
    with worker_pool(workers) as pool:
        futures = [pool.submit(evaluate, search, i, around) for i in indices]
        for fut in as_completed(futures):
            yield fut.result()


def stage_one_best(search: Search, runs: dict[int, dict]) -> dict | None:
    """The best feasible candidate of the first stage (lowest cost, then lowest index)."""
    first = [r for i, r in runs.items() if i < search.runs and r["feasible"]]
    return min(first, key=lambda r: (r["cost"], r["index"]), default=None)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back as the same double
    return json.dumps(v)


def overlay(values: dict) -> str:
    """The values as TOML tables (``[agents.common.controller]`` ``c1 = [...]``), exactly.

    The file flies the candidate to the bit. Top-level keys come first (after a table
    header a key would belong to that table).
    """
    tables: dict[str, list[str]] = {"": []}
    for key in sorted(values):
        table, _, leaf = key.rpartition(".")
        tables.setdefault(table, []).append(f"{leaf} = {_toml_value(values[key])}")
    parts = []
    for table, lines in tables.items():
        if not lines:
            continue
        parts.append((f"[{table}]\n" if table else "") + "\n".join(lines))
    return "\n\n".join(parts) + "\n"


def summarize(search: Search, runs: dict[int, dict], elapsed: float) -> dict:
    """The feasible candidates ranked by cost, the best one's metrics per scenario."""
    feasible = sorted((r for r in runs.values() if r["feasible"]), key=lambda r: r["cost"])
    return {
        "search": search.name,
        "file": search.path,
        "candidates": len(runs),
        "feasible": len(feasible),
        "elapsed_s": elapsed,
        "objective": search.objective,
        "constraints": search.constraints,
        "scenarios": [{"file": f, "weight": w, "set": own} for f, w, own in search.scenarios],
        "baseline": runs.get(0),
        "ranking": [
            {"index": r["index"], "cost": r["cost"], "values": r["values"]} for r in feasible[:10]
        ],
        "best": feasible[0] if feasible else None,
    }


def run_search(search: Search, out: Path, workers: int, resume: bool, progress: bool) -> dict:
    """Every missing candidate into ``out``; returns the summary."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    path = out / "runs.jsonl"
    done = read_runs(path) if resume else {}
    if resume and path.exists():
        path.write_text("".join(json.dumps(done[i]) + "\n" for i in sorted(done)))
    start = time.perf_counter()
    bar = tqdm(total=search.total, initial=len(done), unit="candidate", disable=not progress,
               desc=search.name, dynamic_ncols=True)  # fmt: skip
    with open(path, "a") as f:
        for stage in (range(search.runs), range(search.runs, search.total)):
            todo = [i for i in stage if i not in done]
            around = None
            if stage.start == search.runs:  # the second stage: around the first one's best
                best_one = stage_one_best(search, done)
                if best_one is None:
                    break
                around = best_one["values"]
            for rec in _execute(search, todo, workers, around):
                f.write(json.dumps(rec) + "\n")
                f.flush()
                done[rec["index"]] = rec
                best = min((r["cost"] for r in done.values() if r["feasible"]), default=None)
                bar.update(1)
                bar.set_postfix(best=f"{best:.4g}" if best is not None else "none")
    bar.close()
    return summarize(search, done, time.perf_counter() - start)


def _short(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    import hashlib

    parser = CommandParser(
        "python -m runtime.search",
        __doc__,
        "exit codes: 0 done; 1 no feasible candidate; 2 bad input",
    )
    parser.add_argument("search", type=Path, help="search TOML file")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="local worker processes (the machine's cores)")  # fmt: skip
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: out/search/<name>/)")  # fmt: skip
    parser.add_argument("--resume", action="store_true", help="continue a stopped search")
    parser.add_argument("--runs", type=int, default=None, help="candidates instead of the file's")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        search = load_search(args.search)
        if args.runs is not None:
            if args.runs < 1:
                raise SearchError(f"--runs: expected a positive integer, got {args.runs}")
            search = Search(**{**search.__dict__, "runs": args.runs})
        if args.workers < 1:
            raise SearchError(f"--workers: expected a positive integer, got {args.workers}")
        Library()
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out or ROOT / "out" / "search" / search.name
    if (out / "runs.jsonl").exists() and not args.resume:
        print(f"error: {out / 'runs.jsonl'} exists: pass --resume to continue it, or another "
              "--out", file=sys.stderr)  # fmt: skip
        return 2
    summary = run_search(search, out, args.workers, args.resume, not args.quiet)
    digest = hashlib.sha256(Path(search.path).read_bytes()).hexdigest()
    summary["search_sha256"] = digest
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    best = summary["best"]
    print(f"search {search.name}: {summary['candidates']} candidates, {summary['feasible']} "
          f"feasible, {summary['elapsed_s']:.0f} s")  # fmt: skip
    base = summary["baseline"]
    if base is not None:
        shown = (
            f"{base['cost']:.5g}"
            if base["feasible"]
            else "infeasible: " + "; ".join(base["infeasible_because"][:2])
        )
        print(f"  candidate 0 (the scenarios as written): {shown}")
    if best is None:
        print("no feasible candidate")
        return 1
    print(f"  best: candidate {best['index']}, cost {best['cost']:.5g}")
    for s in best["scenarios"]:
        shown = ", ".join(f"{k} {_short(s['metrics'].get(k))}" for k in search.objective)
        extra = f" ({len(s['set'])} values of its own)" if s["set"] else ""
        print(f"    {Path(s['scenario']).name}{extra}: {shown}")
    (out / "best.toml").write_text(best_header(search, summary, digest) + overlay(best["values"]))
    print(f"results in {out}/ (best.toml: the best values)")
    return 0


def _shown_path(path) -> str:
    path = Path(path)
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def best_header(search: Search, summary: dict, digest: str) -> str:
    """best.toml's comment: the search, the candidate, its cost and each scenario's figures."""
    best = summary["best"]
    lines = [
        f"The best of {summary['candidates']} candidates of the search {search.name!r}",
        f"(python -m runtime.search {_shown_path(search.path)}, sha256 {digest[:16]}):",
        f"candidate {best['index']}, cost {best['cost']:.5g}.",
    ]
    for s in best["scenarios"]:
        own = f" with {len(s['set'])} values of its own" if s["set"] else ""
        shown = ", ".join(f"{k} {_short(s['metrics'].get(k))}" for k in search.objective)
        lines.append(f"  {_shown_path(s['scenario'])}{own}: {shown}")
    lines.append("A partial scenario file: list it in a scenario's base after the scenario it")
    lines.append("extends. The values are exact: they fly the candidate to the bit.")
    return "".join(f"# {line}\n" for line in lines)


if __name__ == "__main__":
    sys.exit(main())
