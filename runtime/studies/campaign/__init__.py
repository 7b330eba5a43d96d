"""``python -m runtime.campaign CAMPAIGN.toml``: Monte Carlo over a scenario.

Each run draws the campaign's parameters from their distributions with its own seed
``SeedSequence([seed, index])``, so a run's draws do not depend on which worker ran it
or in which order. Runs execute on local processes (``--workers``, default: all cores)
or on a Dask cluster (``--scheduler ADDRESS``). Every finished run is appended at once
to ``runs.jsonl``; ``--resume`` skips the runs already there. The summary gives each
metric's distribution, the worst runs with the ``--set`` overrides that reproduce them,
and a figure of the distributions.
"""

from runtime.studies.campaign.cli import main
from runtime.studies.campaign.execute import (
    benchmark_campaign,
    campaign_provenance,
    criterion_limits,
    execute,
    read_runs,
    run_campaign,
)
from runtime.studies.campaign.file import (
    CAMPAIGN_KEYS,
    DISTRIBUTIONS,
    METRICS,
    OPTIONAL,
    Campaign,
    CampaignError,
    check_distribution,
    draw,
    draw_values,
    load_campaign,
)
from runtime.studies.campaign.report import (
    BOUNDS,
    criterion_summary,
    distributions_figure,
    plot_summary,
    reproduce_command,
    status_line,
    summarize,
    toml_value,
)
from runtime.studies.campaign.runs import _WORKER, run_one, run_values, scenario_data

__all__ = [
    "BOUNDS",
    "CAMPAIGN_KEYS",
    "Campaign",
    "CampaignError",
    "DISTRIBUTIONS",
    "METRICS",
    "OPTIONAL",
    "_WORKER",
    "benchmark_campaign",
    "campaign_provenance",
    "check_distribution",
    "criterion_limits",
    "criterion_summary",
    "distributions_figure",
    "draw",
    "draw_values",
    "execute",
    "load_campaign",
    "main",
    "plot_summary",
    "read_runs",
    "reproduce_command",
    "run_campaign",
    "run_one",
    "run_values",
    "scenario_data",
    "status_line",
    "summarize",
    "toml_value",
]
