"""Flying a campaign's runs: in this process, on local processes or on Dask.

Each run is appended to ``runs.jsonl`` as it finishes (``run_campaign``).
"""

from __future__ import annotations

import copy
import json
import time
from concurrent.futures import as_completed
from dataclasses import fields
from pathlib import Path

from runtime.analysis.flight import batch_key
from runtime.core.library import ROOT, Library, batch_library, team_library
from runtime.scenario import (
    CriterionParams,
    read_scenario_data,
    scenario_from_data,
    set_value,
)
from runtime.studies.campaign.batch import run_batch
from runtime.studies.campaign.file import Campaign, load_campaign
from runtime.studies.campaign.report import summarize
from runtime.studies.campaign.runs import _WORKER, run_one, scenario_data
from runtime.studies.pool import worker_pool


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


def execute(
    campaign: Campaign, indices: list[int], workers: int, scheduler: str | None, batch: int = 1
):
    """Yield run results as they finish, on Dask, local processes, or in this process.

    ``batch`` > 1: the unit of work is ``batch`` runs, flown in one loop where they share a
    structure (``runtime.studies.campaign.batch.run_batch``).
    """
    if batch > 1:
        units = [indices[k : k + batch] for k in range(0, len(indices), batch)]
        work, args = run_batch, [(campaign, u, batch) for u in units]
    else:
        work, args = run_one, [(campaign, i) for i in indices]
    many = batch > 1
    if scheduler:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(scheduler, timeout="30s") as client:
            futures = client.map(work, *zip(*args, strict=True), pure=False)
            for fut in dask_completed(futures):
                yield from (fut.result() if many else [fut.result()])
        return
    if workers <= 1:
        for a in args:
            yield from (work(*a) if many else [work(*a)])
        return
    with worker_pool(workers) as pool:
        futures = [pool.submit(work, *a) for a in args]
        for fut in as_completed(futures):
            yield from (fut.result() if many else [fut.result()])


def run_campaign(
    campaign: Campaign,
    out_dir: Path,
    workers: int,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    batch: int = 1,
) -> dict:
    """Run every missing run of the campaign into ``out_dir``; returns the summary.

    ``batch``: runs flown together in one loop where they share a structure (1: alone).
    """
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
    if batch > 1 and batch_key(sc) is not None:
        batch_library(sc.kind, batch)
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
        for rec in execute(campaign, todo, workers, scheduler, batch):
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


def criterion_limits(campaign: Campaign) -> dict[str, float]:
    """Each run's criterion bounds: the scenario's ``[criterion]`` with the campaign's over it."""
    data = copy.deepcopy(scenario_data(campaign.scenario))
    for key, v in campaign.fixed_values().items():
        set_value(data, key, v)
    sc = scenario_from_data(data, Path(campaign.scenario))
    return {f.name: float(getattr(sc.criterion, f.name)) for f in fields(CriterionParams)}


def benchmark_campaign(
    n_runs: int, workers: int = 2, name: str = "robustness", batch: int = 1
) -> dict:
    """Throughput of ``n_runs`` runs of 10 s of campaign ``name`` on local workers."""
    import tempfile

    camp = load_campaign(ROOT / "scenarios" / "campaigns" / f"{name}.toml")
    camp = Campaign(**{**camp.__dict__, "runs": n_runs, "duration_s": 10.0})
    with tempfile.TemporaryDirectory() as tmp:
        s = run_campaign(camp, Path(tmp), workers, progress=False, batch=batch)
    return {
        "campaign": name,
        "batch": batch,
        "runs": n_runs,
        "duration_s": 10.0,
        "workers": workers,
        "elapsed_s": s["elapsed_s"],
        "runs_per_s": s["runs_per_s"],
    }


def campaign_provenance(campaign: Campaign) -> dict:
    """What produced the campaign: its file and hash, and its scenario's provenance."""
    import hashlib

    from runtime.io.provenance import provenance

    lib = _WORKER.get("lib") or Library()
    path = Path(campaign.path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    base = provenance(Path(campaign.scenario), [], campaign.duration_s, lib)
    base.pop("command")  # each run's own command is in "worst"
    return {"campaign": str(path), "campaign_sha256": digest, **base}
