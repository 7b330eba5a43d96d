"""A tuning's campaign draws: seeded runs of a campaign as scenarios of the objective.

``[[draws]]`` names a campaign file (``scenarios/campaigns/``) and how many of its runs the
objective flies (its first ``runs``, each drawn from ``[seed, index]`` exactly as the
campaign draws it), their weight, and how they count: ``measure = "mean"`` adds each
draw's objective with ``weight / runs``; ``"worst"`` adds ``weight`` times the mean of the
worst ``fraction`` of them at each point (a conditional value at risk; its gradient is
the mean of those draws' gradients, so it is piecewise smooth where their order changes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.studies.campaign.file import draw as campaign_draw
from runtime.studies.campaign.file import load_campaign
from runtime.studies.campaign.runs import scenario_data

DRAW_KEYS = ("campaign", "runs", "weight", "measure", "fraction")
MEASURES = ("mean", "worst")


@dataclass(frozen=True)
class Tail:
    """The worst ``count`` of the scenarios ``indices``, their mean weighted by ``weight``."""

    indices: tuple[int, ...]
    weight: float
    count: int


def read_draws(path: Path, entries, first: int, fail) -> tuple[list, list[Tail]]:
    """The ``[[draws]]`` of tuning file ``path`` as scenarios and tails.

    ``first``: the index the first drawn scenario takes among the tuning's scenarios;
    ``fail(path, key, message)`` reports a bad entry. Returns the scenarios (file, weight,
    own values) and the ``"worst"`` entries' ``Tail``.
    """
    if not isinstance(entries, list) or not entries:
        fail(path, "draws", "expected a non-empty array of tables ([[draws]])")
    scenarios, tails = [], []
    for i, entry in enumerate(entries):
        where = f"draws[{i}]"
        if not isinstance(entry, dict) or "campaign" not in entry:
            fail(path, where, "expected a table with 'campaign' (and 'runs', 'weight', 'measure')")
        extra = sorted(set(entry) - set(DRAW_KEYS))
        if extra:
            fail(path, f"{where}.{extra[0]}", f"unknown key (expected {', '.join(DRAW_KEYS)})")
        file = (path.parent / str(entry["campaign"])).resolve()
        if not file.is_file():
            fail(path, f"{where}.campaign", f"no such campaign file: {entry['campaign']}")
        campaign = load_campaign(file)
        runs = entry.get("runs", campaign.runs)
        if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= campaign.runs:
            fail(path, f"{where}.runs", f"expected an integer in 1..{campaign.runs}, got {runs!r}")
        weight = entry.get("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not weight >= 0:
            fail(path, f"{where}.weight", f"expected a number >= 0, got {weight!r}")
        measure = entry.get("measure", "mean")
        if measure not in MEASURES:
            expected = ", ".join(MEASURES)
            fail(path, f"{where}.measure", f"expected one of {expected}, got {measure!r}")
        fraction = entry.get("fraction", 0.25)
        if measure != "worst" and "fraction" in entry:
            fail(path, f"{where}.fraction", 'only with measure = "worst"')
        if (
            isinstance(fraction, bool)
            or not isinstance(fraction, int | float)
            or not (0 < fraction <= 1)
        ):
            fail(path, f"{where}.fraction", f"expected a number in (0, 1], got {fraction!r}")
        fixed = campaign.fixed_values()
        if campaign.duration_s is not None:
            fixed["simulation.duration_s"] = campaign.duration_s
        base = scenario_data(campaign.scenario)
        share = float(weight) / runs if measure == "mean" else 0.0
        start = first + len(scenarios)
        for run in range(runs):
            own = {**fixed, **campaign_draw(campaign, base, run)}
            scenarios.append((campaign.scenario, share, own))
        if measure == "worst":
            count = max(1, math.ceil(fraction * runs))
            tails.append(Tail(tuple(range(start, start + runs)), float(weight), count))
    return scenarios, tails


def tails_value(tails: list[Tail], per: list[dict], n_vars: int) -> tuple[float, np.ndarray]:
    """The tails' part of the objective and its gradient from each scenario's result."""
    value, grad = 0.0, np.zeros(n_vars)
    for tail in tails:
        worst = sorted(tail.indices, key=lambda i: per[i]["value"], reverse=True)[: tail.count]
        value += tail.weight * float(np.mean([per[i]["value"] for i in worst]))
        grad += tail.weight * np.mean([np.asarray(per[i]["gradient"]) for i in worst], axis=0)
    return value, grad
