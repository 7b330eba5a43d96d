"""The runtime's own numbers, recomputed from their written definitions (docs/results.md).

A short run on the swinging plant gives the shapes; its signals are then replaced by ones
made so that plausible wrong definitions give other numbers: the error is large before the
settle time, leaves the recovery band twice after the mass step (the recovery time is the
last exit, not the first), the peak and the RMS disagree with the bounds, a cable goes slack
and stays slack, the yaw is large while roll and pitch are small, the tension's horizontal
part is negative. Then the metrics and the criterion are checked against each definition.
"""

import dataclasses

import numpy as np
import pytest

from runtime.analysis.flight import measurement_noise, run_scenario
from runtime.analysis.metrics import RECOVERY_BAND_M, compute_metrics
from runtime.scenario import load_scenario

SETTLE, STEP, END = 5.0, 8.0, 14.0


def crafted_run(lib, tail_m: float = 0.002):
    """The run and its hand-made signals; ``tail_m``: the error after 11 s."""
    sc = load_scenario("scenarios/paper_swing.toml", [f"events.load_mass_step_time_s={STEP}"])
    res, _ = run_scenario(sc, lib, END)
    t, s = res.t, res.signals
    err = np.select(
        [t < SETTLE, t < STEP, t < 9.0, t < 10.0, t < 11.0],
        [0.10, 0.004, 0.05, 0.01, 0.03],
        tail_m,
    )
    direction = np.array([0.6, 0.0, 0.8])
    s["load_pos"] = s["load_pos_des"] + err[:, None] * direction
    s["load_att"] = s["load_att_des"] + np.where(t < SETTLE, 0.3, 0.01)[:, None]
    n_t, n = t.size, s["obstacle_distance"].shape[1]
    s["obstacle_distance"] = np.stack([1.5 + np.sin(t), 0.9 + 0.4 * np.cos(t / 3)], 1)[:, :n]
    active = np.zeros((n_t, n))
    active[(t >= 6.0) & (t < 7.0), 1] = 0.5
    s["obstacle_activation"] = active
    tension = np.zeros((n_t, n, 3))
    tension[..., 0] = -5.0
    tension[..., 2] = 0.3 + 0.1 * np.arange(n)[None, :] + 0.01 * np.sin(t)[:, None] ** 2
    s["tension"] = tension
    euler = np.zeros((n_t, n, 3))
    euler[..., 0] = 0.05 * np.sin(t)[:, None]
    euler[..., 1] = -0.04
    euler[..., 2] = 1.0
    s["uav_euler"] = euler
    s["swing"] = np.c_[np.where(t < SETTLE, 0.2, 0.01), np.zeros(n_t), np.zeros(n_t)]
    s["swing_residual"] = np.c_[np.zeros(n_t), np.where(t < SETTLE, 0.1, 0.003), np.zeros(n_t)]
    taut = np.ones((n_t, n))
    taut[t >= 12.0, 0] = 0.0
    s["cable_taut"] = taut
    return sc, res, err


@pytest.fixture(scope="module")
def crafted(lib):
    sc, res, err = crafted_run(lib)
    sc.criterion = dataclasses.replace(sc.criterion, load_error_max_m=0.04, load_rms_max_m=0.04,
                                       recovery_time_max_s=3.5)  # fmt: skip
    return sc, res, err, compute_metrics(sc, res, 1.0)


def test_position_error_windows_and_statistics(crafted):
    """RMS and max over t >= settle time; over t >= the mass step; RMS is a root mean square."""
    sc, res, err, m = crafted
    t = res.t
    lp = m["load_position_error"]
    settled, after = err[t >= SETTLE], err[t >= STEP]
    assert lp["after_settle"]["rms_m"] == pytest.approx(np.sqrt(np.mean(settled**2)), rel=1e-12)
    assert lp["after_settle"]["max_m"] == pytest.approx(0.05, rel=1e-12)
    assert lp["after_mass_step"]["rms_m"] == pytest.approx(np.sqrt(np.mean(after**2)), rel=1e-12)
    assert m["load_attitude_error_max_rad"] == pytest.approx(0.01, rel=1e-9)


def test_recovery_is_the_last_exit_from_the_band(crafted):
    """The error leaves the 2 cm band at 9 s and again at 11 s: the recovery time is from the
    step to the end of the last sample outside the band, 3 s."""
    sc, res, err, m = crafted
    t = res.t
    dt = t[1] - t[0]
    outside = np.nonzero((t >= STEP) & (err >= RECOVERY_BAND_M))[0]
    assert m["load_position_error"]["recovery_time_s"] == pytest.approx(t[outside[-1]] + dt - STEP)
    assert m["load_position_error"]["recovery_time_s"] == pytest.approx(3.0, abs=1e-9)
    assert m["load_position_error"]["outside_band_at_end"] is False


def test_obstacle_tension_attitude_and_swing_figures(crafted):
    """Per agent: the smallest distance, the time the obstacle task is active; the smallest
    vertical tension; the largest roll or pitch (not yaw); the swing's RMS after the settle
    time, its residual's, and slack events counted taut to slack."""
    sc, res, err, m = crafted
    s, t = res.signals, res.t
    assert m["obstacle"]["min_distance_m"] == pytest.approx(list(s["obstacle_distance"].min(0)))
    assert m["obstacle"]["time_active_s"] == pytest.approx([0.0, 1.0], abs=1e-9)
    assert m["obstacle"]["inside_activation_radius"] == [False, True]
    assert m["tension_z_min_n"] == pytest.approx(0.3, rel=1e-12)
    assert m["max_roll_pitch_rad"] == pytest.approx(np.abs(s["uav_euler"][..., :2]).max())
    assert m["max_roll_pitch_rad"] < 0.06
    sw = m["swing"]
    assert sw["rms_after_settle_m"] == pytest.approx(0.01, rel=1e-12)
    assert sw["residual_rms_after_settle_m"] == pytest.approx(0.003, rel=1e-12)
    assert sw["slack_events"] == [1, 0]
    assert sw["slack_samples"] == [int((t >= 12.0).sum()), 0]


def test_the_criterion_checks_each_bound_against_its_own_metric(crafted, lib):
    """The peak (5 cm) fails a 4 cm bound though the RMS passes it; recovered in 3 s passes
    3.5 s. A run that ends outside the band 6 s after the step: with a 7 s bound the
    recovery cannot be told yet (not applicable), with 5 s it failed."""
    sc, res, err, m = crafted
    checks = m["criterion"]["checks"]
    assert m["load_position_error"]["after_settle"]["rms_m"] < 0.04
    assert checks["load_error_max_m"] is False and checks["load_rms_max_m"] is True
    assert checks["recovery_time_max_s"] is True
    sc2, res2, _ = crafted_run(lib, tail_m=0.03)
    for bound, want in ((7.0, None), (5.0, False)):
        sc2.criterion = dataclasses.replace(sc2.criterion, recovery_time_max_s=bound)
        m2 = compute_metrics(sc2, res2, 1.0)
        assert m2["load_position_error"]["outside_band_at_end"] is True
        assert m2["criterion"]["checks"]["recovery_time_max_s"] is want, bound


def test_measurement_noise_has_each_channels_standard_deviation():
    """Per agent: positions, attitude angles, joints (three each) with their own standard
    deviations and seeds, in that order."""
    sc = load_scenario(
        "scenarios/paper.toml",
        ["agents.1.noise.position_std_m=0.001", "agents.1.noise.angle_std_rad=0.002",
         "agents.1.noise.joint_std_rad=0.003", "agents.2.noise.position_std_m=0.004",
         "agents.1.noise.seed=5", "agents.2.noise.seed=6"],
    )  # fmt: skip
    noise = measurement_noise(sc, 40000)
    assert noise.shape == (40000, 18)
    want = np.repeat([0.001, 0.002, 0.003, 0.004, 0.0, 0.0], 3)
    np.testing.assert_allclose(noise.std(axis=0), want, rtol=0.03)
    assert abs(np.corrcoef(noise[:, 0], noise[:, 9])[0, 1]) < 0.03  # own seeds


@pytest.mark.parametrize("path", ["scenarios/paper_swing.toml", "scenarios/team/triangle3.toml"])
def test_the_drawn_attachment_points_are_the_cables_lower_ends(path, lib):
    """``load_points`` (the figures', video's and replay's payload) from the recorded pose:
    each cable from its end-effector to its point is the cable's length plus its recorded
    stretch (the plant's own), to 1e-9 m, on the bar and on a team's triangle, over 12 s
    (the transport turns the payload: its quaternion's z part reaches 0.06)."""
    from runtime.analysis.flight import scenario_library
    from runtime.core.geometry import load_points

    sc = load_scenario(path, ["load.cable_length_m=[0.45, 0.6]"] if "swing" in path else [])
    library = scenario_library(sc)
    res, _ = run_scenario(sc, library, 12.0)
    s = res.signals
    assert np.abs(s["payload_quat"][:, 1:]).max() > 0.01
    ends = load_points(sc, s)
    lengths = np.array(sc.team_payload.cable_length_m if sc.plant == "team"
                       else sc.payload.params(sc.load).cable_length_m)  # fmt: skip
    span = np.linalg.norm(s["ee_pos"] - ends, axis=2)
    np.testing.assert_allclose(span - lengths, s["cable_stretch"], atol=1e-9)


def test_campaign_scale_draws_multiply_the_value_by_one_factor():
    """``scale_uniform``: every element of a vector key times the same factor, uniform in
    [low, high] over the runs' seeds."""
    from runtime.scenario import read_scenario_data
    from runtime.studies.campaign import draw_values

    base = read_scenario_data(__import__("pathlib").Path("scenarios/paper.toml"))
    spec = {"agents.common.uav.inertia_kg_m2": {"dist": "scale_uniform", "low": 0.8, "high": 1.2}}
    current = np.array(base["agents"]["common"]["uav"]["inertia_kg_m2"], float)
    factors = []
    for i in range(400):
        v = np.array(draw_values(spec, base, [7, i])["agents.common.uav.inertia_kg_m2"])
        ratio = v / current
        assert np.ptp(ratio) < 1e-12
        factors.append(ratio[0])
    assert 0.8 <= min(factors) < 0.82 and 1.18 < max(factors) <= 1.2
    assert np.mean(factors) == pytest.approx(1.0, abs=0.02)


def test_fly_returns_a_run_labelled_by_the_manifest(lib):
    """``fly`` (what every command flies through): the same metrics as the pieces called in
    turn, its labels the manifest's, a signal by name, an unknown name refused with the
    names it has; a team scenario on its own library."""
    from runtime.analysis.flight import fly
    from runtime.analysis.metrics import apply_stop_conditions

    sc = load_scenario("scenarios/paper_swing.toml")
    run = fly(sc, lib, 3.0)
    res, _ = run_scenario(sc, lib, 3.0)
    res, stop, flags = apply_stop_conditions(sc, res)
    want = compute_metrics(sc, res, run.wall_s, stop, flags, lib.manifest["state"]["agent"])
    skip = {"wall_time_s", "real_time_factor"}
    assert {k: v for k, v in run.metrics.items() if k not in skip} == {
        k: v for k, v in want.items() if k not in skip
    }
    assert run.state_names == lib.manifest["state"]["agent"]
    assert run.estimate_names == lib.manifest["state"]["estimate_names"]
    np.testing.assert_array_equal(run["load_pos"], res.signals["load_pos"])
    with pytest.raises(KeyError, match="'loadpos' is not a recorded signal.*load_pos"):
        run["loadpos"]
    team = fly(load_scenario("scenarios/team/triangle3.toml"), duration_s=1.0)
    assert team.library is not lib and team["uav_pos"].shape[1] == 3


def test_a_run_writes_itself(lib, tmp_path):
    """``Run.write``: result.npz holds the run's signals and labels, metrics.json its
    metrics; a file of the folder the run does not write is kept and named."""
    import json

    from runtime.analysis.flight import fly

    run = fly(load_scenario("scenarios/paper.toml"), lib, 0.5)
    (tmp_path / "notes.txt").write_text("mine")
    kept = run.write(tmp_path, [lambda folder: (folder / "extra.txt").write_text("x")])
    assert kept == ["notes.txt"] and (tmp_path / "notes.txt").read_text() == "mine"
    data = np.load(tmp_path / "result.npz")
    np.testing.assert_array_equal(data["load_pos"], run["load_pos"])
    np.testing.assert_array_equal(data["t"], run.t)
    assert list(data["state_names"]) == run.state_names
    assert list(data["estimate_names"]) == run.estimate_names
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert (
        metrics["load_position_error"] == json.loads(json.dumps(run.metrics))["load_position_error"]
    )
    assert (tmp_path / "extra.txt").read_text() == "x"


def test_a_non_finite_payload_state_is_named_from_the_manifest(lib):
    """The first non-finite entry past the agents' blocks is the payload's, named by the
    manifest's ``state.payload`` (index 92 + 7: ``qx``); an agent's by ``state.agent``."""
    from runtime.analysis.metrics import non_finite_report

    sc = load_scenario("scenarios/paper_swing.toml")
    res, _ = run_scenario(sc, lib, 0.5)
    st = lib.manifest["state"]
    n_agent = len(st["agent"])
    res.first_non_finite = (40, 2 * n_agent + 7)
    nf = non_finite_report(sc, res, st["agent"], st["payload"])
    assert nf == {"time_s": pytest.approx(0.04), "agent": None, "quantity": "payload qx"}
    res.first_non_finite = (10, n_agent + st["agent"].index("eta2"))
    nf = non_finite_report(sc, res, st["agent"], st["payload"])
    assert nf["agent"] == 2 and nf["quantity"] == "eta2"
