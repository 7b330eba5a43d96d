"""The swinging plant in the closed loop: its start, its scenarios, its outputs."""

import numpy as np
import pytest

from runtime.analysis.flight import initial_state, run_scenario
from runtime.analysis.metrics import compute_metrics
from runtime.core.engine import ClosedLoop
from runtime.scenario import ScenarioError, load_scenario

SWING = "scenarios/paper_swing.toml"
G = 9.81


def test_payload_starts_hanging_at_rest(lib):
    """At t = 0 the bar hangs in static equilibrium below the start pose: each cable carries
    half its weight along the vertical (1e-9 N) and the payload does not accelerate."""
    sc = load_scenario(SWING)
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    assert x0.size == 92 + 13
    loop = ClosedLoop(lib, "swing", params, sc.trajectory, sc.simulation.dt_s)
    s = loop.run(x0, 0.0).signals
    share = sc.load.mass_kg * G / 2
    assert np.abs(s["cable_tension"][0] - share).max() <= 1e-9
    assert np.abs(s["tension"][0][:, :2]).max() <= 1e-12  # vertical
    assert np.abs(s["swing"][0]).max() <= 1e-4  # below the quasi-static pose by the stretch
    assert (
        np.abs(
            s["load_pos"][0] - sc.trajectory.evaluate([0.0])[0, :3] + [0, 0, share / 1.5e4]
        ).max()
        <= 1e-12
    )
    rhs = lib.function("swing_noiseless_rhs")
    x_dot = rhs(
        x=x0, load_ref=sc.trajectory.evaluate([0.0])[0], wind=np.zeros((3, 2)),
        **{k: params[k] for k in rhs.input_names() if k in params},
    )["x_dot"]  # fmt: skip
    assert np.abs(x_dot[92 + 3 : 92 + 6]).max() <= 1e-9  # payload acceleration
    assert np.abs(x_dot[92 + 10 :]).max() <= 1e-9  # and angular acceleration


def test_pace_scales_times_duration_and_event():
    base, fast = load_scenario(SWING), load_scenario("scenarios/paper_swing_3x.toml")
    assert fast.simulation.duration_s == pytest.approx(base.simulation.duration_s / 3)
    assert fast.events.load_mass_step_time_s == pytest.approx(40.0 / 3)
    assert np.allclose(fast.trajectory.times_s, base.trajectory.times_s / 3)
    t = np.array([7.0, 21.0, 33.0])
    # the same poses three times sooner, three times faster
    assert np.allclose(fast.trajectory.evaluate(t / 3)[:, :5], base.trajectory.evaluate(t)[:, :5])
    assert np.allclose(
        fast.trajectory.evaluate(t / 3)[:, 5:10], 3 * base.trajectory.evaluate(t)[:, 5:10]
    )


@pytest.mark.parametrize("pace", ["0.0", "-2", '"fast"'])
def test_bad_pace_names_the_key(pace):
    with pytest.raises(ScenarioError, match=r"trajectory\.pace"):
        load_scenario(SWING, [f"trajectory.pace={pace}"])


def test_swing_run_reports_the_payload(lib):
    """A short swinging run: finite, cables taut, swing, tension and angle in the metrics."""
    sc = load_scenario(SWING)
    res, wall = run_scenario(sc, lib, duration=3.0)
    assert not res.stopped_early and np.isfinite(res.x).all()
    m = compute_metrics(sc, res, wall)
    sw = m["swing"]
    assert sw["slack_events"] == [0, 0] and min(sw["min_tension_n"]) > 0.3
    assert 0 < sw["max_m"] < 0.05 and max(sw["max_cable_angle_rad"]) < 0.2
    # the reported swing is the payload's position minus the quasi-static one
    s = res.signals
    assert np.abs(s["swing"] - (s["load_pos"] - s["load_pos_quasi_static"])).max() <= 1e-15


def test_mass_step_scales_the_payload_and_its_inertia(lib):
    """From the step on, the generated step integrates a payload of the new mass whose
    inertia tensor scaled with it: bit-equal to a step without the event on that payload."""
    sc = load_scenario(SWING)
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    x0[92 + 10 : 92 + 13] = [0.3, -0.4, 0.5]  # a spinning bar: the inertia matters
    step = lib.function("swing_step")
    dt, t = sc.simulation.dt_s, 41.0
    times = t + np.arange(3) * dt / 2
    args = {
        "x": x0, "t": [t], "dt": [dt], "noise": np.zeros(18),
        "load_ref_stages": np.asfortranarray(sc.trajectory.evaluate(times).T),
        "wind_stages": np.zeros((6, 3), order="F"),
    }  # fmt: skip
    fixed = {k: params[k] for k in step.input_names() if k in params}
    stepped = step(**args, **fixed)["x_next"]
    heavier = params["payload"].copy()
    ratio = sc.events.load_mass_after_kg / sc.load.mass_kg
    heavier[0:7] *= ratio  # the mass, then the six entries of the inertia tensor
    never = {**fixed, "payload": heavier, "events": np.array([0.0, np.inf])}
    assert np.array_equal(stepped, step(**args, **never)["x_next"])
    lighter = {**fixed, "events": np.array([0.0, np.inf])}
    assert not np.array_equal(stepped, step(**args, **lighter)["x_next"])


def test_whole_unforced_system_conserves_energy_through_slack_and_taut(lib):
    """No thrust, no torques, undamped cables: two free-falling aerial manipulators with
    swinging arms and the bar between them, thrown so that the cables go slack and catch
    again. The total energy of the four bodies of each agent, the bar and the cables' springs
    stays within 1e-5 J of its value (RK4 at 0.1 ms over 0.5 s, 12 switches; measured
    1.4e-6 J, of about 50 J): the cables' forces on the end-effectors and on the bar are
    equal and opposite, and a switch creates no energy."""
    sc = load_scenario(SWING, ["payload.damping_n_s_m=0.0"])
    params = sc.param_arrays(lib.parameter_fields)
    x = initial_state(sc, lib, params)
    rng = np.random.default_rng(3)
    for i in range(2):
        x[46 * i + 9 : 46 * i + 18] = rng.normal(scale=[0.3] * 3 + [0.5] * 3 + [1.5] * 3)
    x[92 + 3 : 92 + 6] = [0.1, -0.2, 0.8]  # the bar thrown up: its cables go slack
    rhs = lib.function("swing_plant_rhs")
    energy = lib.function("aerial_manipulator_energy")
    pay = lib.function("payload_dynamics")
    kin = lib.function("ee_kinematics")
    fixed = {k: params[k] for k in rhs.input_names() if k in params}
    kw = {
        "load_ref": sc.trajectory.evaluate([0.0])[0], "wind": np.zeros((3, 2)),
        "noise": np.zeros((9, 2)), "thrust": np.zeros(2), "torque": np.zeros((3, 2)),
        "joint_torque": np.zeros((3, 2)), **fixed,
    }  # fmt: skip

    def total(y):
        e, ee = 0.0, []
        for i in range(2):
            q, q_dot = y[46 * i : 46 * i + 9], y[46 * i + 9 : 46 * i + 18]
            out = energy(q=q, q_dot=q_dot, uav=params["uav"][:, i], arm=params["arm"][:, i],
                         world=params["world"])  # fmt: skip
            e += out["kinetic_energy"][0] + out["potential_energy"][0]
            ee.append(kin(q=q, arm=params["arm"][:, i])["ee"])
        out = pay(x_payload=y[92:], ee_pos=np.column_stack(ee), ee_vel=np.zeros((3, 2)),
                  payload=params["payload"], world=params["world"])  # fmt: skip
        taut = out["taut"].copy()
        return e + out["kinetic_energy"][0] + out["potential_energy"][0] + out["cable_energy"][
            0
        ], taut

    e0, taut0 = total(x)
    dt, drift, switches, taut = 1e-4, 0.0, 0, taut0
    for _ in range(5000):
        k1 = rhs(x=x, **kw)["x_dot"]
        k2 = rhs(x=x + 0.5 * dt * k1, **kw)["x_dot"]
        k3 = rhs(x=x + 0.5 * dt * k2, **kw)["x_dot"]
        k4 = rhs(x=x + dt * k3, **kw)["x_dot"]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        e, now = total(x)
        drift = max(drift, abs(e - e0))
        switches += int(np.abs(now - taut).sum())
        taut = now
    print(f"energy drift {drift:.1e} J of {e0:.1f} J over {switches} slack/taut switches")
    assert taut0.all() and switches >= 2
    assert drift <= 1e-5


def test_rk4_at_1khz_is_accurate_for_the_stiff_cables(lib):
    """The default cables (1.5e4 N/m, bounce at 548 rad/s) at the 3x pace for 5 s: the 1 ms
    run against a 0.25 ms one. Payload position within 1e-7 m (measured 4.1e-9 m), tensions
    within 1e-3 N (measured 1.2e-4 N of 0.5 N)."""
    out = {}
    for dt, every in ((1e-3, 10), (2.5e-4, 40)):
        sc = load_scenario(
            "scenarios/paper_swing_3x.toml",
            [f"simulation.dt_s={dt}", f"simulation.record_every={every}"],
        )
        res, _ = run_scenario(sc, lib, duration=5.0)
        assert not res.stopped_early
        out[dt] = res.signals
    coarse, fine = out[1e-3], out[2.5e-4]
    assert coarse["load_pos"].shape == fine["load_pos"].shape
    assert np.abs(coarse["load_pos"] - fine["load_pos"]).max() <= 1e-7
    assert np.abs(coarse["cable_tension"] - fine["cable_tension"]).max() <= 1e-3
    assert np.abs(coarse["swing"]).max() > 0.01  # and it did swing
