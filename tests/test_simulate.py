"""``python -m runtime.simulate`` end to end: the paper and matched scenarios, files, figures."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.viz.plots import FIGURES, SWING_FIGURE

ROOT = Path(__file__).resolve().parent.parent
R_SAFETY = 0.6


def simulate(out: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "runtime.simulate", "--out", str(out), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    res = simulate(out, "--no-plots")
    assert res.returncode == 0, res.stderr
    return out, np.load(out / "result.npz"), json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def matched_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("matched")
    res = simulate(out, "--scenario", "scenarios/matched.toml", "--no-plots")
    assert res.returncode == 0, res.stderr
    return out, np.load(out / "result.npz"), json.loads((out / "metrics.json").read_text())


def test_result_arrays_have_the_documented_shapes(paper_run):
    _, r, _ = paper_run
    n_t = r["t"].size
    assert r["t"][0] == 0.0 and abs(r["t"][-1] - 60.0) < 1e-9
    shapes = {
        "load_pos": (n_t, 3),
        "load_pos_des": (n_t, 3),
        "load_att": (n_t, 2),
        "load_att_des": (n_t, 2),
        "uav_pos": (n_t, 2, 3),
        "uav_pos_des": (n_t, 2, 3),
        "uav_euler": (n_t, 2, 3),
        "ee_pos": (n_t, 2, 3),
        "ee_pos_des": (n_t, 2, 3),
        "eta": (n_t, 2, 3),
        "eta_des": (n_t, 2, 3),
        "thrust": (n_t, 2),
        "tension": (n_t, 2, 3),
        "obstacle": (3,),
        "obstacle_distance": (n_t, 2),
        "V": (n_t, 2),
        "Vdot": (n_t, 2),
        "Vdot_nominal": (n_t, 2),
        "Vdot_residual": (n_t, 2),
        "estimates": (n_t, 2, 17),
        "estimates_true": (n_t, 2, 17),
        "estimate_names": (17,),
    }
    for name, shape in shapes.items():
        assert r[name].shape == shape, name
    assert list(r["estimate_names"][:2]) == ["m_hat", "Ix_hat"]


def test_paper_scenario_meets_the_acceptance_bounds(paper_run):
    _, r, m = paper_run
    t = r["t"]
    err = np.linalg.norm(r["load_pos"] - r["load_pos_des"], axis=1)
    assert m["status"] == "completed" and not m["any_nan"]
    assert np.all(np.isfinite(r["state"]))
    # load position RMS error <= 1 cm over t >= 5 s
    assert np.sqrt(np.mean(err[t >= 5.0] ** 2)) <= 0.01
    # peak error after the mass step <= 6 cm, back under 2 cm within 3 s
    after = t >= 40.0
    assert err[after].max() <= 0.06
    late = after & (t >= 43.0)
    assert err[late].max() < 0.02
    # the mass step really happened: the tension doubles
    assert r["tension"][t < 40.0][:, :, 2].max() < 0.5 < r["tension"][after][:, :, 2].min()
    # obstacle: the task is active at least once and the distance never below r
    assert (r["obstacle_activation"] > 0).any()
    assert r["obstacle_distance"].min() >= R_SAFETY
    # the scenario file's claim: without the subtask the UAV would come within 0.45 m
    assert m["obstacle"]["inside_activation_radius"] == [False, True]
    assert m["obstacle"]["task_acted"] == [False, True]
    # estimates bounded
    assert np.abs(r["estimates"]).max() < 100
    # metrics.json agrees with result.npz
    assert (
        abs(
            m["load_position_error"]["after_settle"]["rms_m"] - np.sqrt(np.mean(err[t >= 5.0] ** 2))
        )
        < 1e-12
    )
    assert m["load_position_error"]["recovery_time_s"] <= 3.0
    # the scenario file's own criterion states the same bounds
    assert m["criterion"]["passed"] and m["criterion"]["limits"]["load_rms_max_m"] == 0.01


def test_paper_run_residual_accounting_identity(paper_run):
    """Along the run, V_dot - nominal = lag + disturbance rate + arm coupling.

    An accounting identity about the controller (the disturbances are defined from the
    plant), not evidence about the plant: it holds for a wrong plant too.
    """
    _, r, _ = paper_run
    parts = r["residual_lag"] + r["residual_disturbance_rate"] + r["residual_arm_coupling"]
    scale = 1 + np.abs(r["Vdot"]) + np.abs(r["Vdot_nominal"])
    assert np.max(np.abs(r["Vdot_residual"] - parts) / scale) <= 1e-9
    assert np.all(r["residual_projection"] == 0)  # the paper's laws: nothing projected
    assert np.all(r["Vdot_nominal"] <= 0)


def test_paper_run_cables_pull_never_push(paper_run):
    """Along the whole paper run each end-effector is pulled towards its cable's end on the bar,
    and the cables keep their length to 1e-5 m (measured 1e-7 m: they hang nearly vertically;
    (7)-(8) are exact only for vertical cables or a level bar)."""
    from runtime.scenario.params import LoadParams
    from tests.test_balance import assert_cables_pull

    _, r, _ = paper_run
    assert_cables_pull(r, LoadParams(), length_tol=1e-5)


def test_without_the_subtask_the_uav_enters_the_safety_distance(tmp_path):
    res = simulate(
        tmp_path / "o",
        "--no-plots",
        "--duration",
        "30",
        "--set",
        "agents.common.controller.obstacle_gain=0",
    )
    # the run completes and fails its criterion (the safety distance): exit code 3
    assert res.returncode == 3, res.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert min(m["obstacle"]["min_distance_m"]) < R_SAFETY
    assert m["criterion"]["checks"]["min_obstacle_distance_m"] is False


def test_matched_scenario_vdot_nonpositive_at_every_step(matched_run):
    _, r, m = matched_run
    every = m["lyapunov"]["every_step"]
    assert every["steps"] == 60001
    assert every["max_vdot_over_1_plus_v"] <= 1e-9
    assert np.all(r["Vdot"] <= 1e-9 * (1 + r["V"]))
    assert np.all(np.diff(r["V"], axis=0) <= 1e-10 * (1 + r["V"][:-1]))


@pytest.mark.parametrize(
    "scenario",
    [
        "scenarios/paper.toml",
        "scenarios/matched.toml",
        "scenarios/paper_swing.toml",
        "scenarios/load_aware/paper.toml",  # the swinging plant too
    ],
)
def test_short_run_writes_every_figure(tmp_path, scenario):
    res = simulate(tmp_path / "f", "--scenario", scenario, "--duration", "3")
    assert res.returncode == 0, res.stderr
    swinging = "swing" in scenario or "load_aware" in scenario
    for name in FIGURES + ((SWING_FIGURE,) if swinging else ()):
        data = (tmp_path / "f" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
    assert "results in" in res.stdout
    # nothing half-written is left beside the output folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


def test_unknown_flag_is_one_line_exit_2(tmp_path):
    res = simulate(tmp_path / "x", "--frobnicate")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "--frobnicate" in res.stderr


def test_missing_scenario_is_one_line_exit_2(tmp_path):
    res = simulate(tmp_path / "x", "--scenario", "scenarios/nope.toml")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and "nope.toml" in res.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("which", ["paper", "matched"])
def test_the_committed_metrics_are_a_fresh_runs(paper_run, matched_run, which):
    """docs/figures/<which>_metrics.json (what the README's table quotes) equals a fresh
    run's metrics in every figure but the timings and the provenance (1e-12 relative)."""
    _, _, m = paper_run if which == "paper" else matched_run
    committed = json.loads((ROOT / "docs" / "figures" / f"{which}_metrics.json").read_text())
    skip = {"wall_time_s", "real_time_factor", "provenance"}

    def flat(d, prefix=""):
        for k, v in d.items():
            if k in skip:
                continue
            if isinstance(v, dict):
                yield from flat(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    fresh, old = dict(flat(m)), dict(flat(committed))
    assert fresh.keys() == old.keys()
    for k, v in fresh.items():
        if isinstance(v, float):
            assert v == pytest.approx(old[k], rel=1e-12, abs=1e-15), k
        else:
            assert v == old[k], k
