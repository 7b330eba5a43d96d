"""Fault scenarios meet the criterion stated in their files; failures are caught and explained."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
FAULTS = sorted((ROOT / "scenarios" / "faults").glob("*.toml"))
#: the same faults flown by the load-aware controller (all but the zero-order hold, which
#: runs the paper's controller only)
LOAD_AWARE_FAULTS = sorted((ROOT / "scenarios" / "load_aware" / "faults").glob("*.toml"))


def simulate(out: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "runtime.simulate", "--out", str(out), "--no-plots", *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(
    "scenario",
    FAULTS + LOAD_AWARE_FAULTS,
    ids=[f.stem for f in FAULTS] + [f"load_aware-{f.stem}" for f in LOAD_AWARE_FAULTS],
)
def test_fault_scenario_meets_its_criterion(tmp_path, scenario):
    res = simulate(tmp_path / "o", "--scenario", str(scenario))
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["criterion"]["passed"], m["criterion"]
    assert "criterion: PASS" in res.stdout
    r = np.load(tmp_path / "o" / "result.npz")
    assert np.all(np.isfinite(r["state"]))


def test_faults_cover_the_listed_kinds():
    assert {f.stem for f in LOAD_AWARE_FAULTS} == {f.stem for f in FAULTS} - {"zoh_200hz"}
    names = {f.stem for f in FAULTS}
    assert {
        "mismatch_plus50",
        "mismatch_minus50",
        "load_x3",
        "wind",
        "noise",
        "saturation",
        "zoh_200hz",
    } <= names


def test_arm_that_cannot_hold_its_load_is_reported_not_hidden(tmp_path):
    """Joint torques capped at 0.3 N m (below the 0.5 N m margin): the run diverges; the
    CLI stops at the first non-finite step, says when, which agent and what, keeps the data."""
    res = simulate(
        tmp_path / "o",
        "--scenario",
        "scenarios/faults/saturation.toml",
        "--set",
        "agents.common.limits.joint_torque_max_n_m=[0.3, 0.3, 0.3]",
    )
    assert res.returncode == 1
    assert "Traceback" not in res.stderr
    line = [s for s in res.stderr.splitlines() if s.startswith("error:")][0]
    assert "non-finite state at t = " in line and re.search(r": UAV[12], ", line)
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["status"] == "diverged"
    nf = m["non_finite"]
    assert 5.0 < nf["time_s"] < 60.0 and nf["agent"] in (1, 2) and nf["quantity"]
    r = np.load(tmp_path / "o" / "result.npz")
    assert np.all(np.isfinite(r["state"])) and r["t"][-1] <= nf["time_s"]
    assert m["failures"]["saturation"]["first_time_s"] is not None  # seen before it diverged


def test_stop_condition_ends_the_run_at_the_violation(tmp_path):
    res = simulate(
        tmp_path / "o",
        "--set",
        "agents.common.limits.thrust_max_n=12.9",  # above the 12.76 N the references need
        "--set",
        'monitor.stop_on=["saturation"]',
    )
    assert res.returncode == 1 and "stopped at t = " in res.stderr and "saturated" in res.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["status"] == "saturated"
    t_stop = m["simulated_s"]
    assert 40.0 <= t_stop < 41.0  # the transient after the mass step asks for more than 12.9 N
    r = np.load(tmp_path / "o" / "result.npz")
    assert r["t"][-1] == pytest.approx(t_stop)


def test_warning_only_when_not_a_stop_condition(tmp_path):
    res = simulate(
        tmp_path / "o", "--set", "agents.common.limits.thrust_max_n=12.9", "--duration", "45"
    )
    assert res.returncode == 3  # completed, but the load error fails the criterion
    assert "warning: saturation from t = 40." in res.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["status"] == "completed" and m["failures"]["saturation"]["samples"][0] > 0


def test_same_seed_reruns_are_bit_identical(tmp_path):
    for name in ("a", "b"):
        assert (
            simulate(
                tmp_path / name, "--scenario", "scenarios/faults/noise.toml", "--duration", "5"
            ).returncode
            == 0
        )
    ra, rb = np.load(tmp_path / "a" / "result.npz"), np.load(tmp_path / "b" / "result.npz")
    assert ra.files == rb.files
    for k in ra.files:
        assert np.array_equal(ra[k], rb[k]), k
    other = simulate(
        tmp_path / "c",
        "--scenario",
        "scenarios/faults/noise.toml",
        "--duration",
        "5",
        "--set",
        "agents.1.noise.seed=99",
    )
    assert other.returncode == 0
    assert not np.array_equal(np.load(tmp_path / "c" / "result.npz")["state"], ra["state"])


def test_margin_key_syntax_sets_nested_list_values():
    from runtime.scenario import set_value

    data = {
        "agents": {"2": {"wind": {"gusts": [{"peak_n": [0.0, 1.0, 0.0]}]}}},
        "limits": {"j": [1, 2, 3]},
    }
    set_value(data, "agents.2.wind.gusts[0].peak_n[1]", 0.4)
    assert data["agents"]["2"]["wind"]["gusts"][0]["peak_n"] == [0.0, 0.4, 0.0]
    set_value(data, "limits.j", 0.5, all_elements=True)
    assert data["limits"]["j"] == [0.5, 0.5, 0.5]
    with pytest.raises(ValueError, match="index 3 does not exist"):
        set_value(data, "limits.j[3]", 1.0)
