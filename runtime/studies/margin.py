"""``python -m runtime.margin SCENARIO KEY LOW HIGH``: a failure margin by bisection.

Finds the value of one scenario number (``KEY``, a dotted path that may index lists:
``agents.2.wind.gusts[0].peak_n[1]``; ``--all-elements`` sets every element of a list)
at which the scenario's ``[criterion]`` switches between pass and fail, assuming one
switch between ``LOW`` and ``HIGH``. Prints the largest passing and smallest failing
values found (or the reverse, whichever way round the switch goes).
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

from runtime.core.library import Library, LibraryError
from runtime.io.cli import CommandParser
from runtime.scenario import ScenarioError, read_scenario_data, scenario_from_data, set_value


def passes(
    path: Path, key: str, value: float, all_elements: bool, lib: Library | None = None
) -> tuple[bool, dict]:
    """Whether the scenario with ``key = value`` meets its criterion, and its metrics.

    ``lib``: the library to fly it with; by default the scenario's own (a team's library
    for a team scenario).
    """
    from runtime.analysis.flight import fly

    data = copy.deepcopy(read_scenario_data(path))
    set_value(data, key, value, all_elements)
    sc = scenario_from_data(data, path)
    m = fly(sc, lib).metrics
    return m["criterion"]["passed"], m


def bisect(
    path: Path,
    key: str,
    low: float,
    high: float,
    iterations: int,
    all_elements: bool,
    lib: Library | None = None,
    log=print,
) -> dict:
    """Bisection between ``low`` and ``high``; returns the bracket and the metrics at its ends."""
    p_low, m_low = passes(path, key, low, all_elements, lib)
    p_high, m_high = passes(path, key, high, all_elements, lib)
    verdict = {True: "pass", False: "fail"}
    log(f"  {key} = {low:g}: {verdict[p_low]};  {high:g}: {verdict[p_high]}")
    if p_low == p_high:
        return {"key": key, "switch": None, "low": low, "high": high, "passes": p_low}
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        p_mid, m_mid = passes(path, key, mid, all_elements, lib)
        log(f"  {key} = {mid:g}: {verdict[p_mid]}")
        if p_mid == p_low:
            low, m_low = mid, m_mid
        else:
            high, m_high = mid, m_mid
    good, bad = (low, high) if p_low else (high, low)
    return {
        "key": key,
        "last_pass": good,
        "first_fail": bad,
        "criterion_at_fail": (m_high if p_low else m_low)["criterion"]["checks"],
    }


def _log(msg: str) -> None:
    print(msg, file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = CommandParser(
        "python -m runtime.margin",
        __doc__,
        "exit codes: 0 done; 2 bad input (scenario, key, library)",
    )
    parser.add_argument("scenario", type=Path, help="scenario TOML file")
    parser.add_argument("key", help="dotted key of the number to vary, e.g. load.mass_kg")
    parser.add_argument("low", type=float, help="one end of the search interval")
    parser.add_argument("high", type=float, help="the other end")
    parser.add_argument(
        "--iterations", type=int, default=6, help="bisection steps (each one full run)"
    )
    parser.add_argument("--all-elements", action="store_true", help="set every element of a list")
    args = parser.parse_args(argv)
    try:
        Library()  # refuses a missing or stale library before any run
        out = bisect(
            args.scenario,
            args.key,
            args.low,
            args.high,
            args.iterations,
            args.all_elements,
            None,
            _log,
        )
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
