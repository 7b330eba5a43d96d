"""A campaign's runs in batches: those that share a structure fly together in one loop.

``run_batch`` draws its runs, builds each scenario and checks its start (a bad draw is an
``invalid`` run, alone), groups the rest by what a batch must share (``batch_key``), and
flies each group ``batch`` at a time in one loop of the family's batch library (a last
smaller group padded with its last run, whose copies are dropped). A run that cannot fly in
a batch flies alone. Each run's record is the one it has flown alone, but its wall time:
the batch's, shared out (``runtime.analysis.flight.fly_batch``).
"""

from __future__ import annotations

from runtime.analysis.flight import batch_key, fly, fly_batch
from runtime.core.library import batch_library
from runtime.scenario import ScenarioError
from runtime.scenario.start import check_start
from runtime.studies.campaign.file import Campaign, draw
from runtime.studies.campaign.runs import (
    _WORKER,
    drawn_scenario,
    run_summary,
    scenario_data,
    worker_library,
)


def run_batch(campaign: Campaign, indices: list[int], batch: int) -> list[dict]:
    """Runs ``indices`` of the campaign, ``batch`` at a time in one loop where they can."""
    records, groups = [], {}
    for index in indices:
        values = draw(campaign, scenario_data(campaign.scenario), index)
        head = {"index": index, "seed": [campaign.seed, index], "values": values}
        try:
            sc = drawn_scenario(
                campaign.scenario, values | campaign.fixed_values(), campaign.record_every
            )
            check_start(sc)
        except ScenarioError as exc:
            records.append(head | {"status": "invalid", "error": str(exc), "metrics": {}})
            continue
        key = batch_key(sc, campaign.duration_s) if sc.team_size is None else None
        groups.setdefault(key, []).append((head, sc))
    for key, members in groups.items():
        if key is None:  # not a batch's: alone
            for head, sc in members:
                records.append(head | run_summary(fly(sc, worker_library(sc), campaign.duration_s)))
            continue
        lanes = _batch_library(key[0], batch)
        for start in range(0, len(members), batch):
            part = members[start : start + batch]
            scenarios = [sc for _, sc in part]
            scenarios += [scenarios[-1]] * (batch - len(scenarios))
            runs = fly_batch(scenarios, lanes, worker_library(scenarios[0]), campaign.duration_s)
            flown = zip(part, runs[: len(part)], strict=True)
            records += [head | run_summary(run) for (head, _), run in flown]
    return sorted(records, key=lambda r: r["index"])


def _batch_library(kind: str, batch: int):
    """The batch library, loaded once per worker."""
    libs = _WORKER.setdefault("batches", {})
    if (kind, batch) not in libs:
        libs[(kind, batch)] = batch_library(kind, batch)
    return libs[(kind, batch)]
