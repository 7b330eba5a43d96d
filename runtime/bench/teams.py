"""(g) of the benchmark: teams of N agents, their loops and their cost per agent and step."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from runtime.analysis.flight import initial_state
from runtime.bench.bench_loop import bare_c_driver, interleaved, median
from runtime.core.library import ROOT, team_library
from runtime.scenario import read_scenario_data, scenario_from_data


def team_scenario(n: int, horizon: float):
    """The benchmark's team of ``n``: ``scenarios/team/six.toml`` with ``n`` agents.

    A bar (2), a triangle (3) or a 2 m x 1.2 m plate (4, 6, 8), 0.1 kg per agent, so each
    agent carries what it carries in the team scenarios; the load-aware references.
    """
    path = ROOT / "scenarios" / "team" / "six.toml"
    data = read_scenario_data(path)
    data["agents"]["count"] = n
    shapes = {2: {"kind": "bar", "length_m": 2.0}, 3: {"kind": "triangle", "side_m": 1.6}}
    payload = {k: v for k, v in data["payload"].items() if k not in ("kind", "size_m")}
    payload.update(shapes.get(n, {"kind": "plate", "size_m": [2.0, 1.2]}))
    payload["mass_kg"] = 0.1 * n
    data["payload"] = payload
    data["events"] = {"load_mass_after_kg": 0.15 * n, "load_mass_step_time_s": 40.0}
    return scenario_from_data(data, path, horizon)


def bench_teams(sizes: list[int], horizon: float, reps: int, work: Path) -> dict:
    """(g): the simulate loop and the bare C loop for each team size, interleaved."""
    out = {}
    for n in sizes:
        sc = team_scenario(n, horizon)
        lib = team_library(sc.kind, n)
        params = sc.param_arrays(lib.parameter_fields)
        x0 = initial_state(sc, lib, params)
        n_steps = int(round(horizon / sc.simulation.dt_s))
        driver, _ = bare_c_driver(lib, sc, params, x0, n_steps, work)
        print(f"(g): a team of {n}, {reps + 1} repetitions of {horizon:g} s ...", flush=True)
        ta, tb, res, xb = interleaved(sc, lib, horizon, driver, reps)
        row = {"agents": n, "horizon_s": horizon, "steps": n_steps}
        for name, times in (("simulate_loop", ta), ("bare_c_loop", tb)):
            med = median(times)
            row[name] = {
                "times_s": times,
                "median_s": med,
                "real_time_factor": horizon / med,
                "us_per_step_per_agent": 1e6 * med / n_steps / n,
            }
        row["final_state_max_diff"] = float(np.abs(xb - res.x[-1]).max())
        out[str(n)] = row
    first = out[str(sizes[0])]
    for row in out.values():
        for name in ("simulate_loop", "bare_c_loop"):
            cost, ref = row[name]["us_per_step_per_agent"], first[name]["us_per_step_per_agent"]
            row[name]["cost_per_agent_vs_first"] = cost / ref
    return out


def per_agent_vs_paper(teams: dict, rows: dict, n_steps: int, n_agents: int) -> None:
    """Each team's cost per agent and step against the paper scenario's loops of this run.

    The simulate loop against (a), the bare loop against (b).
    """
    for row in teams.values():
        for name, paper in (("simulate_loop", "a_simulate_loop"), ("bare_c_loop", "b_bare_c_loop")):
            per_agent = 1e6 * rows[paper]["median_s"] / n_steps / n_agents
            row[name]["cost_per_agent_vs_paper"] = row[name]["us_per_step_per_agent"] / per_agent
