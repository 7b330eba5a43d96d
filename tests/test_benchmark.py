"""The benchmark runs end to end on a short horizon, and its bare C loop reproduces the
simulate loop's trajectory (no assertion on time: speed is measured, not tested)."""

import json
import os
import subprocess
import sys
from pathlib import Path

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
    # (h): the package's step timed in the software-in-the-loop program, both precisions
    package = report["package"]
    assert package["agent_steps_per_repetition"] == 24000
    for precision in ("double", "float"):
        assert len(package[precision]["step_us"]) == 1
        assert package[precision]["median_step_us"] > 0
