"""The gain search (python -m runtime.search) and what it builds on: reproducible
candidates, the second stage inside its bounds, the cost and constraints it reports, the
overlay it writes; scenario files with several bases; per-axis projection bounds."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from runtime.io.provenance import scenario_files
from runtime.scenario import (
    ScenarioError,
    flatten_keys,
    load_scenario,
    overrides_from_file,
    read_scenario_data,
)
from runtime.studies.campaign import draw_values
from runtime.studies.search import candidate_values, load_search, perturb

ROOT = Path(__file__).resolve().parent.parent
SEARCHES = sorted((ROOT / "scenarios" / "search").glob("*.toml"))


def _short_search(tmp_path: Path, runs=3, refine=2) -> Path:
    """A search over a 2 s swinging scenario: two gains, a choice, a constraint."""
    (tmp_path / "short.toml").write_text(
        f'base = "{ROOT / "scenarios" / "paper_swing.toml"}"\nname = "short"\n'
        "[simulation]\nduration_s = 2.0\nsettle_time_s = 1.0\n"
    )
    (tmp_path / "search.toml").write_text(
        'name = "short"\nruns = ' + str(runs) + "\nseed = 5\n"
        f"refine = {{ runs = {refine}, spread = 0.3 }}\n"
        '[[scenarios]]\nfile = "short.toml"\nweight = 2.0\n'
        '[[scenarios]]\nfile = "short.toml"\nweight = 0.0\nset = { "trajectory.pace" = 2.0 }\n'
        '[fixed]\n"agents.common.initial.inertia_hat_kg_m2" = [0.19, 0.19, 0.1]\n'
        'controller = "paper"\n'
        "[parameters]\n"
        '"agents.common.controller.c1" = { dist = "log_uniform", low = 0.5, high = 4.0, tie = true }\n'
        '"agents.common.controller.arm_kd" = { dist = "uniform", low = 0.5, high = 2.0 }\n'
        '"agents.common.controller.obstacle_above_main" = { dist = "choice", values = [false, true] }\n'
        "[objective]\nload_rms_m = 1.0\nswing_residual_rms_m = 0.5\n"
        "[constraints]\nslack_events_max = 0\n"
    )
    return tmp_path / "search.toml"


@pytest.mark.parametrize("path", SEARCHES, ids=lambda p: p.stem)
def test_shipped_searches_share_their_scenarios_budget_and_objective(path):
    """Every shipped search file is valid, and all fly the same cases (the paper's path at
    the same paces and durations, the same sampled-data case) with the same budget, seed,
    objective and weights: the comparison's fairness."""
    ref = load_search(SEARCHES[0])
    s = load_search(path)
    assert (s.runs, s.refine_runs, s.refine_spread, s.seed, s.objective) == (
        ref.runs, ref.refine_runs, ref.refine_spread, ref.seed, ref.objective,
    )  # fmt: skip
    assert [(w, own) for _, w, own in s.scenarios] == [(w, own) for _, w, own in ref.scenarios]
    for (mine, _, _), (theirs, _, _) in zip(s.scenarios, ref.scenarios, strict=True):
        a, b = load_scenario(mine), load_scenario(theirs)
        assert a.simulation.duration_s == b.simulation.duration_s
        assert np.array_equal(a.trajectory.times_s, b.trajectory.times_s)
        assert a.plant == b.plant == "swing"


def test_candidates_depend_on_the_seed_and_index_only(tmp_path):
    """Candidate i's draws are the same whatever else ran; candidate 0 is the scenario as
    written; tied keys draw one value for every element; a second-stage candidate stays
    inside its bounds and keeps a choice or re-draws it."""
    s = load_search(_short_search(tmp_path))
    c0 = candidate_values(s, 0)
    assert c0["agents.common.controller.c1"] == [1.0, 1.0, 1.0]
    a, b = candidate_values(s, 2), candidate_values(s, 2)
    assert a == b and a != candidate_values(s, 1)
    c1 = a["agents.common.controller.c1"]
    assert len(set(c1)) == 1 and 0.5 <= c1[0] <= 4.0
    assert a["agents.common.initial.inertia_hat_kg_m2"] == [0.19, 0.19, 0.1]
    base = read_scenario_data(Path(s.scenarios[0][0]))
    assert draw_values(s.parameters, base, [5, 2]) == {k: a[k] for k in s.parameters}
    for i in range(50):
        moved = perturb(s, a, [5, 100 + i])
        assert 0.5 <= moved["agents.common.controller.c1"][0] <= 4.0
        assert len(set(moved["agents.common.controller.c1"])) == 1
        assert 0.5 <= moved["agents.common.controller.arm_kd"] <= 2.0
        assert moved["agents.common.controller.obstacle_above_main"] in (False, True)


def test_search_runs_writes_its_ranking_and_an_overlay(tmp_path):
    """A whole search from the command line: every candidate flies both scenarios, the cost
    is the weighted sum of the objective's metrics (the zero-weight scenario a constraint
    only), best.toml holds the best candidate's values and reproduces its cost when they
    are applied to the scenario; --resume runs nothing twice."""
    path = _short_search(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "runtime.search", str(path), "--out", str(out), "--quiet",
           "--workers", "2"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert sorted(r["index"] for r in runs) == list(range(5))
    for r in runs:
        if r["feasible"]:
            m = r["scenarios"][0]["metrics"]
            want = 2.0 * (m["load_rms_m"] + 0.5 * m["swing_residual_rms_m"])
            assert abs(r["cost"] - want) <= 1e-12 * max(1.0, want)
    summary = json.loads((out / "summary.json").read_text())
    best = summary["best"]
    assert best["cost"] == min(r["cost"] for r in runs if r["feasible"])
    overlay = flatten_keys(tomllib.loads((out / "best.toml").read_text()))
    assert overlay == best["values"]  # every value, to the bit, top-level keys at top level
    assert overlay["controller"] == "paper"
    as_set = load_scenario(tmp_path / "short.toml", overrides_from_file(out / "best.toml"))
    assert as_set.agents[0].controller.arm_kd == best["values"]["agents.common.controller.arm_kd"]
    again = subprocess.run([*cmd, "--resume"], cwd=ROOT, capture_output=True, text=True,
                           timeout=600)  # fmt: skip
    assert again.returncode == 0
    assert len((out / "runs.jsonl").read_text().splitlines()) == 5


@pytest.mark.parametrize(
    "edit, needle",
    [
        (("runs = 3", "runs = 0"), "runs: expected at least 1"),
        (("low = 0.5, high = 4.0", "low = -1.0, high = 4.0"),
         "low: must be > 0 for a log-uniform draw"),
        (("load_rms_m = 1.0", "load_rmss_m = 1.0"), "objective.load_rmss_m: unknown metric"),
        (("slack_events_max = 0", "slack_max = 0"), "constraints.slack_max: expected one of"),
        (('"trajectory.pace" = 2.0', '"trajectory.speed" = 2.0'),
         "scenarios[1].set.trajectory.speed: not a key"),
        (("spread = 0.3", "spread = 3.0"), "refine.spread: expected a number in [0, 1]"),
    ],
)  # fmt: skip
def test_bad_search_files_get_one_line_and_exit_2(tmp_path, edit, needle):
    path = _short_search(tmp_path)
    path.write_text(path.read_text().replace(*edit))
    res = subprocess.run([sys.executable, "-m", "runtime.search", str(path), "--out",
                          str(tmp_path / "o")], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert res.returncode == 2
    assert needle in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not (tmp_path / "o").exists()


def test_a_scenario_extends_several_bases_in_order(tmp_path):
    """``base = [a, b]``: b's values over a's, the file's over both; every file is in the
    provenance; a gains file as overrides gives the same scenario."""
    (tmp_path / "gains.toml").write_text(
        "[agents.common.controller]\nc1 = [2.0, 2.0, 2.0]\narm_kd = 0.7\n"
    )
    (tmp_path / "more.toml").write_text("[agents.common.controller]\narm_kd = 0.9\n")
    paper = ROOT / "scenarios" / "paper.toml"
    (tmp_path / "s.toml").write_text(
        f'base = ["{paper}", "gains.toml", "more.toml"]\nname = "s"\n'
        "[agents.common.controller]\nc2 = [3.0, 3.0, 3.0]\n"
    )
    sc = load_scenario(tmp_path / "s.toml")
    ctl = sc.agents[0].controller
    assert ctl.c1 == (2.0, 2.0, 2.0) and ctl.arm_kd == 0.9 and ctl.c2 == (3.0, 3.0, 3.0)
    names = [p.name for p in scenario_files(tmp_path / "s.toml")]
    assert names == ["s.toml", "paper.toml", "gains.toml", "more.toml"]
    via = load_scenario(paper, overrides_from_file(tmp_path / "gains.toml"))
    assert via.agents[0].controller.c1 == (2.0, 2.0, 2.0)
    assert via.agents[0].controller.arm_kd == 0.7


def test_per_axis_projection_bounds_check_each_axis(tmp_path):
    """``inertia_axes_kg_m2`` bounds each inertia estimate on its own, and a start outside its
    axis's box, or a box with lower >= upper, is refused naming the key."""
    base = ROOT / "scenarios" / "load_aware" / "paper.toml"
    ok = ["agents.common.projection.enabled=true",
          "agents.common.projection.inertia_axes_kg_m2=[[0.1, 0.3], [0.03, 0.15], [0.002, 0.01]]",
          "agents.common.initial.inertia_hat_kg_m2=[0.19, 0.09, 0.005]"]  # fmt: skip
    sc = load_scenario(base, ok)
    boxes = sc.agents[0].projection.boxes()
    assert boxes[1:4] == [(0.1, 0.3), (0.03, 0.15), (0.002, 0.01)]
    with pytest.raises(ScenarioError, match=r"inertia_hat_kg_m2\[2\]: 0.05 is outside"):
        load_scenario(base, [*ok[:2], "agents.common.initial.inertia_hat_kg_m2=[0.19, 0.09, 0.05]"])
    with pytest.raises(ScenarioError, match=r"inertia_axes_kg_m2\[1\]: needs lower < upper"):
        load_scenario(base, [ok[0], "agents.common.projection.inertia_axes_kg_m2=[[0.1, 0.3], "
                             "[0.2, 0.15], [0.002, 0.01]]", ok[2]])  # fmt: skip
    assert np.isfinite(boxes[0][0])


@pytest.mark.parametrize("path", SEARCHES, ids=lambda p: p.stem)
def test_each_gains_file_names_the_search_that_produced_it(path):
    """scenarios/gains/<name>.toml records its search (the file and the first 16 hex digits
    of its sha256, as runtime.search writes them): an edited search file shows as a
    stale gains file until it is run again; the gains hold only keys the search set."""
    import hashlib

    gains = ROOT / "scenarios" / "gains" / f"{path.stem}.toml"
    text = gains.read_text()
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    assert f"python -m runtime.search scenarios/search/{path.name}, sha256 {digest}" in text
    search = load_search(path)
    allowed = set(search.parameters) | set(search.fixed)
    assert set(flatten_keys(tomllib.loads(text))) <= allowed
