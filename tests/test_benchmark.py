"""The benchmark runs end to end on a short horizon, and its bare C loop reproduces the
simulate loop's trajectory (no assertion on time: speed is measured, not tested)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_benchmark_short_run(tmp_path):
    out = tmp_path / "bench.json"
    cmd = [
        sys.executable,
        "-m",
        "runtime.benchmark",
        "--reps",
        "1",
        "--horizon",
        "0.5",
        "--slow-horizon",
        "0.02",
        "--team-sizes",
        "2,3",
        "--team-horizon",
        "0.2",
        "--no-build",
        "--out",
        str(out),
    ]
    scratch = tmp_path / "tmp"  # the benchmark's temporary folder: empty again afterwards
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr
    assert list(scratch.iterdir()) == []
    report = json.loads(out.read_text())
    rows = report["rows"]
    assert set(rows) == {
        "a_simulate_loop",
        "b_bare_c_loop",
        "c_casadi_interpreter",
        "d_solve_ivp_rk45",
        "e_swing_simulate_loop",
        "f_swing_bare_c_loop",
    }
    for r in rows.values():
        assert r["median_s"] > 0 and r["real_time_factor"] > 0
    # the same generated step from C and through the runtime: the same trajectory
    assert rows["b_bare_c_loop"]["final_state_max_diff_vs_a"] <= 1e-12
    assert rows["f_swing_bare_c_loop"]["final_state_max_diff_vs_e"] <= 1e-12
    # (the build's timing, codegen then compile into a scratch folder, is left to make
    # bench: it would double this test's 2-minute share of make test)
    assert report["codegen_s"] is None and report["peak_memory_mb_full_run"] > 0
    # (g): the same team step from C and through the runtime, the cost per agent relative
    # to the first size
    teams = report["teams"]
    assert set(teams) == {"2", "3"}
    for row in teams.values():
        assert row["final_state_max_diff"] <= 1e-12
        assert row["bare_c_loop"]["us_per_step_per_agent"] > 0
    assert teams["2"]["bare_c_loop"]["cost_per_agent_vs_first"] == 1.0
    # against the paper loops of the same run: (b)'s time per step and agent
    steps = round(rows["b_bare_c_loop"]["horizon_s"] / report["dt_s"])
    paper = 1e6 * rows["b_bare_c_loop"]["median_s"] / steps / 2
    b3 = teams["3"]["bare_c_loop"]
    assert b3["cost_per_agent_vs_paper"] == pytest.approx(b3["us_per_step_per_agent"] / paper)
    # (i): the gradient of each family's run against the run, over the same horizon
    for kind in ("paper", "swing_load_aware"):
        g = report["gradient"][kind]
        assert g["duration_s"] == 0.5 and g["checkpoints"] == 1 and g["parameters"] > 300
        assert g["ratio"][0] == pytest.approx(g["gradient_s"][0] / g["run_s"][0])
        assert g["peak_memory_mb"] > 0
    # (h): the package's step timed in the software-in-the-loop program, both precisions
    package = report["package"]
    assert package["agent_steps_per_repetition"] == 24000
    for precision in ("double", "float"):
        assert len(package[precision]["step_us"]) == 1
        assert package[precision]["median_step_us"] > 0
    # the machine it ran on, and the report compared with itself: every quotient 1
    machine = report["machine"]
    assert machine["cores"] == os.cpu_count() and machine["cpu_model"]
    assert machine["date"].count("-") == 2 and "sse2" in machine["vector_flags"]
    again = subprocess.run(
        [sys.executable, "-m", "runtime.benchmark", "--compare", str(out), "--against", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    table = [line.split() for line in again.stdout.splitlines() if line.startswith("  ")][1:]
    assert {row[-1] for row in table} == {"1.000"} and len(table) == 4 + 2  # (a)-(e), teams


def _report(bare_s: float, loop_s: float, team_bare_s: float, team_loop_s: float) -> dict:
    """A report of the benchmark's shape: each loop's median time over a 10 s horizon."""

    def row(median_s):
        return {"horizon_s": 10.0, "median_s": median_s}

    return {
        "machine": {"cpu_model": "test CPU", "cores": 2, "date": "2026-01-01"},
        "rows": {
            "a_simulate_loop": row(loop_s),
            "b_bare_c_loop": row(bare_s),
            "e_swing_simulate_loop": row(2 * loop_s),
            "f_swing_bare_c_loop": row(2 * bare_s),
        },
        "teams": {"4": {"simulate_loop": row(team_loop_s), "bare_c_loop": row(team_bare_s)}},
    }


def test_a_slower_machine_cancels_and_a_slower_project_shows():
    """The comparison divides each loop by its own bare loop: a machine twice as slow
    (every time doubled) changes nothing; a project loop 25 % slower around the same bare
    loop shows as 0.8."""
    from runtime.bench.history import compare

    old = _report(bare_s=0.1, loop_s=0.125, team_bare_s=0.2, team_loop_s=0.4)
    slow_machine = _report(bare_s=0.2, loop_s=0.25, team_bare_s=0.4, team_loop_s=0.8)
    by_loop = {r["loop"]: r for r in compare(old, slow_machine)}
    assert set(by_loop) == {"a_simulate_loop", "e_swing_simulate_loop", "teams N = 4"}
    for r in by_loop.values():
        assert abs(r["change"] - 1.0) < 1e-12
    assert abs(by_loop["a_simulate_loop"]["old"] - 0.8) < 1e-12
    assert abs(by_loop["teams N = 4"]["old"] - 0.5) < 1e-12
    slow_project = _report(bare_s=0.1, loop_s=0.125 / 0.8, team_bare_s=0.2, team_loop_s=0.4)
    by_loop = {r["loop"]: r for r in compare(old, slow_project)}
    assert abs(by_loop["a_simulate_loop"]["change"] - 0.8) < 1e-12
    assert abs(by_loop["e_swing_simulate_loop"]["change"] - 0.8) < 1e-12
    assert abs(by_loop["teams N = 4"]["change"] - 1.0) < 1e-12


def test_a_bad_report_is_one_line_and_exit_2(tmp_path):
    from runtime.bench.benchmark import main

    bad = tmp_path / "old.json"
    bad.write_text('{"rows": ')
    for args, needle in (
        (["--compare", str(bad), "--against", str(bad)], f"{bad}: not JSON"),
        (["--compare", str(tmp_path / "none.json")], "none.json: cannot read"),
    ):
        res = subprocess.run(
            [sys.executable, "-m", "runtime.benchmark", *args],
            cwd=ROOT, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert res.returncode == 2 and needle in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    bad.write_text('{"scenario": "x"}')
    assert main(["--compare", str(bad), "--against", str(bad)]) == 2
