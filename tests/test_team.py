"""Teams: N aerial manipulators and any rigid payload (``symbolic/team.py``, ``runtime/scenario/team.py``).

Against what the team path does not contain: the paper's two-agent swinging plant (the same
bar through the team's code, to 1e-12), the statics of a rigid body at rest, the energy of
the undamped whole system, and MuJoCo built from the same scenario (``runtime/deploy/mujoco_model.py``).
"""

import copy

import casadi as ca
import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from runtime.analysis.flight import initial_state, run_scenario
from runtime.analysis.metrics import compute_metrics, evaluate_criterion
from runtime.core.library import team_library
from runtime.deploy.mujoco_model import apply_inputs, mjcf, set_state
from runtime.scenario import load_scenario, read_scenario_data, scenario_from_data
from symbolic import payload as payload_sym
from symbolic import team as team_sym

N_AGENT = 46
TRIANGLE = "scenarios/team/triangle3.toml"
BOX = "scenarios/team/box4.toml"


def as_team(path: str) -> dict:
    """The scenario's data with its bar flown as a team of two (``plant = "team"``)."""
    data = read_scenario_data(path)
    team = copy.deepcopy(data)
    load, bar = team.pop("load"), team.pop("payload", {})
    team["plant"] = "team"
    team["payload"] = {
        "kind": "bar",
        "mass_kg": load["mass_kg"],
        "length_m": load["length_m"],
        "radius_m": bar.get("radius_m", 0.01),
        "cable_length_m": load["cable_length_m"],
        "stiffness_n_m": [bar.get("stiffness_n_m", 1.5e4)],
        "damping_n_s_m": [bar.get("damping_n_s_m", 2.0)],
    }
    return data, team


@pytest.mark.parametrize(
    "path", ["scenarios/paper_swing.toml", "scenarios/load_aware/feedback_cables.toml"],
    ids=["paper", "load_aware_feedback_cables"],
)  # fmt: skip
def test_two_agents_through_the_team_path_are_the_swinging_plant(lib, path):
    """The paper's bar as a team of two (a ``bar`` payload, the rigid-body (6) or the
    load-aware references with the swing feedback from noisy, late cable readings): the
    same start, the same states and the same records as the swinging plant for 3 s with
    the mass step at 1.5 s, to 1e-12 relative (measured: the states the same to the bit,
    the records within 1e-14)."""
    data, team = as_team(path)
    for d in (data, team):
        d["events"] = {"load_mass_after_kg": 0.2, "load_mass_step_time_s": 1.5}
    swing, sc = scenario_from_data(data, path, 3.0), scenario_from_data(team, path, 3.0)
    assert sc.kind == swing.kind.replace("swing", "team")
    res_swing, _ = run_scenario(swing, lib)
    team_lib = team_library(sc.kind, 2)
    x0 = initial_state(sc, team_lib, sc.param_arrays(team_lib.parameter_fields))
    x0_swing = initial_state(swing, lib, swing.param_arrays(lib.parameter_fields))
    assert np.abs(x0 - x0_swing).max() <= 1e-12 * np.abs(x0_swing).max()
    res, _ = run_scenario(sc, team_lib)
    scale = 1 + np.abs(res_swing.x)
    worst = float((np.abs(res.x - res_swing.x) / scale).max())
    # every record both have but the swing, which a team measures from its end-effectors
    # (symbolic.team.swing) and the bar from its quasi-static pose (7)-(9)
    shared = [k for k in res.signals if k in res_swing.signals and k != "swing"]
    assert {"tension", "cable_tension", "ee_pos_des", "V", "attach_pos_read"} & set(shared)
    for k in shared:
        a, b = res.signals[k], res_swing.signals[k]
        worst = max(worst, float((np.abs(a - b) / (1 + np.abs(b))).max()))
    print(f"team of two against the swinging plant: largest relative difference {worst:.1e}")
    assert res.x.shape == res_swing.x.shape and worst <= 1e-12
    # and the run did move: the step and the swing are in it
    assert np.ptp(res.signals["cable_tension"]) > 0.1


def _rest(sc, lib):
    team_lib = team_library(sc.kind, sc.n_agents)
    params = sc.param_arrays(team_lib.parameter_fields)
    return team_lib, params, initial_state(sc, team_lib, params)


@pytest.mark.parametrize(
    "path, overrides",
    [
        (TRIANGLE, ["payload.com_offset_m=[0.1, -0.05, 0.0]", "payload.stiffness_n_m=[1e4, 2e4, 1.5e4]"]),
        (BOX, []),
    ],
    ids=["triangle_off_centre", "box_unequal_cables"],
)  # fmt: skip
def test_team_starts_at_the_statics_of_the_rigid_payload(lib, path, overrides):
    """At the start the cables' forces on the payload balance its weight and their moments
    about its centre of mass vanish (1e-6 N, 1e-6 N m), computed here from the recorded
    forces and SciPy's rotation of the attachment points; for three cables, whose vertical
    forces are then determined, each equals the statics' solution (1e-6 N). The payload's
    acceleration is zero (1e-6 m/s^2, rad/s^2)."""
    sc = load_scenario(path, overrides, 0.01)
    team_lib, params, x0 = _rest(sc, lib)
    res, _ = run_scenario(sc, team_lib)
    s = {k: v[0] for k, v in res.signals.items()}
    n = sc.n_agents
    xp = x0[n * N_AGENT : n * N_AGENT + 13]
    rot = Rotation.from_quat(np.roll(xp[6:10], -1)).as_matrix()
    arms = rot @ np.array(sc.team_payload.attach_m).T
    force = s["tension"].T  # (3, N): each cable's force on the payload (npz: (N, 3))
    weight = sc.team_payload.mass_kg * sc.world.gravity_m_s2
    assert np.abs(force.sum(axis=1) - [0, 0, weight]).max() <= 1e-6
    moment = sum(np.cross(arms[:, i], force[:, i]) for i in range(n))
    assert np.abs(moment).max() <= 1e-6
    assert np.abs(force[:2]).max() <= 1e-6  # vertical cables
    if n == 3:
        statics = np.linalg.solve(np.vstack([np.ones(3), arms[1], arms[0]]), [weight, 0, 0])
        assert np.abs(s["cable_tension"] - statics).max() <= 1e-6
        assert np.ptp(statics) > 0.05  # the off-centre mass shares the weight unequally
    rhs = team_lib.function(f"{sc.kind}_plant_rhs")
    fixed = {k: params[k] for k in rhs.input_names() if k in params}
    hover = np.array([(a.uav.mass_kg + sum(a.arm.link_mass_kg)) for a in sc.agents])
    kw = {
        "load_ref": sc.trajectory.evaluate([0.0], derivatives=5)[0], "wind": np.zeros((3, n)),
        "noise": np.zeros((rhs.inputs[3].shape[0], n)), "thrust": hover,
        "torque": np.zeros((3, n)), "joint_torque": np.zeros((3, n)), **fixed,
    }  # fmt: skip
    x_dot = rhs(x=x0, **kw)["x_dot"]
    assert np.abs(x_dot[n * N_AGENT + 3 : n * N_AGENT + 6]).max() <= 1e-6
    assert np.abs(x_dot[n * N_AGENT + 10 : n * N_AGENT + 13]).max() <= 1e-6


def _payload_energy(sc, y, ee, n):
    """Kinetic, gravitational and spring energy of the payload, from SciPy's rotation."""
    p = sc.team_payload
    xp = y[n * N_AGENT : n * N_AGENT + 13]
    rot = Rotation.from_quat(np.roll(xp[6:10] / np.linalg.norm(xp[6:10]), -1)).as_matrix()
    xx, yy, zz, xy, xz, yz = p.inertia_kg_m2
    j = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    w = xp[10:13]
    e = 0.5 * p.mass_kg * xp[3:6] @ xp[3:6] + 0.5 * w @ j @ w
    e += p.mass_kg * sc.world.gravity_m_s2 * xp[2]
    stretch = np.linalg.norm(ee - (xp[:3, None] + rot @ np.array(p.attach_m).T), axis=0)
    stretch -= np.array(p.cable_length_m)
    taut = stretch > 0
    return e + 0.5 * np.sum(np.array(p.stiffness_n_m) * np.maximum(stretch, 0) ** 2), taut


def test_team_of_three_conserves_energy_through_slack_and_taut(lib):
    """No thrust, no torques, undamped cables: three free-falling aerial manipulators with
    swinging arms and an off-centre triangle thrown so that its cables go slack and catch.
    The total energy (the agents' from the main library, the payload's and the springs'
    computed here) stays within 1e-5 J (RK4 at 0.1 ms over 0.5 s)."""
    sc = load_scenario(
        TRIANGLE,
        ["payload.damping_n_s_m=[0.0]", "payload.com_offset_m=[0.1, -0.05, 0.02]",
         "payload.inertia_products_kg_m2=[0.003, -0.0002, 0.0003]", "payload.thickness_m=0.1"],
    )  # fmt: skip
    team_lib, params, x = _rest(sc, lib)
    n = sc.n_agents
    rng = np.random.default_rng(5)
    for i in range(n):
        x[N_AGENT * i + 9 : N_AGENT * i + 18] = rng.normal(scale=[0.3] * 3 + [0.5] * 3 + [1.5] * 3)
    o = n * N_AGENT
    x[o + 3 : o + 6] = [0.1, -0.2, 0.8]
    x[o + 10 : o + 13] = [0.4, -0.3, 0.2]
    rhs = team_lib.function(f"{sc.kind}_plant_rhs")
    energy = lib.function("aerial_manipulator_energy")
    kin = lib.function("ee_kinematics")
    fixed = {k: params[k] for k in rhs.input_names() if k in params}
    kw = {
        "load_ref": sc.trajectory.evaluate([0.0], derivatives=5)[0], "wind": np.zeros((3, n)),
        "noise": np.zeros((rhs.inputs[3].shape[0], n)), "thrust": np.zeros(n),
        "torque": np.zeros((3, n)), "joint_torque": np.zeros((3, n)), **fixed,
    }  # fmt: skip

    def total(y):
        e, ee = 0.0, []
        for i in range(n):
            q, q_dot = y[N_AGENT * i : N_AGENT * i + 9], y[N_AGENT * i + 9 : N_AGENT * i + 18]
            out = energy(q=q, q_dot=q_dot, uav=params["uav"][:, i], arm=params["arm"][:, i],
                         world=params["world"])  # fmt: skip
            e += out["kinetic_energy"][0] + out["potential_energy"][0]
            ee.append(kin(q=q, arm=params["arm"][:, i])["ee"])
        pay, taut = _payload_energy(sc, y, np.column_stack(ee), n)
        return e + pay, taut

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
        switches += int(np.sum(now != taut))
        taut = now
    print(f"energy drift {drift:.1e} J of {e0:.1f} J over {switches} slack/taut switches")
    assert taut0.all() and switches >= 2
    assert drift <= 1e-5


def test_team_of_three_matches_mujoco_open_loop(lib):
    """1 s from the hanging start under the same thrust, body and joint torques, the triangle
    off-centre with products of inertia and undamped, unequal cables: the team's plant and
    MuJoCo's, both RK4 at 1 ms, within 1e-5 m (quadrotors, end-effectors, payload) and
    2e-5 rad (payload attitude), the bound of the two-agent swinging plant's test."""
    sc = load_scenario(
        TRIANGLE,
        ["payload.damping_n_s_m=[0.0]", "payload.com_offset_m=[0.08, -0.04, 0.01]",
         "payload.inertia_products_kg_m2=[0.003, -0.0002, 0.0003]", "payload.thickness_m=0.1",
         "payload.cable_length_m=[0.5, 0.6, 0.45]"],
    )  # fmt: skip
    team_lib, params, x0 = _rest(sc, lib)
    n, dt = sc.n_agents, 1e-3
    rhs = team_lib.function(f"{sc.kind}_plant_rhs")
    fixed = {k: params[k] for k in rhs.input_names() if k in params}
    share = np.array(sc.team_payload.mass_kg) / n
    weight = [(a.uav.mass_kg + sum(a.arm.link_mass_kg) + share) * 9.81 for a in sc.agents]

    def inputs(t):
        thrust = np.array([weight[0] * (1 + 0.02 * np.sin(3 * t)), weight[1] * (1 - 0.01 * t),
                           weight[2] * (1 + 0.01 * np.cos(2 * t))])  # fmt: skip
        torque = np.array([[0.02, -0.01, 0.005], [0.4 * np.cos(2 * t), 0.35, -0.3],
                           [0.003, -0.002, 0.001]])  # fmt: skip
        joint = np.array([[0.01, -0.02, 0.015], [-0.25, -0.22, -0.2],
                          [-0.05, -0.04 * np.cos(t), -0.03]])  # fmt: skip
        return thrust, np.asfortranarray(torque), np.asfortranarray(joint)

    base = {
        "load_ref": sc.trajectory.evaluate([0.0], derivatives=5)[0], "wind": np.zeros((3, n)),
        "noise": np.zeros((rhs.inputs[3].shape[0], n)), **fixed,
    }  # fmt: skip
    model = mujoco.MjModel.from_xml_string(mjcf(sc, dt))
    data = mujoco.MjData(model)
    set_state(model, data, x0, N_AGENT)
    kin = lib.function("ee_kinematics")
    x = x0.copy()
    worst = {"uav": 0.0, "ee": 0.0, "payload": 0.0, "attitude": 0.0}
    o = n * N_AGENT
    for k in range(int(round(1.0 / dt))):
        thrust, torque, joint = inputs(k * dt)
        kw = {**base, "thrust": thrust, "torque": torque, "joint_torque": joint}
        k1 = rhs(x=x, **kw)["x_dot"]
        k2 = rhs(x=x + 0.5 * dt * k1, **kw)["x_dot"]
        k3 = rhs(x=x + 0.5 * dt * k2, **kw)["x_dot"]
        k4 = rhs(x=x + dt * k3, **kw)["x_dot"]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        apply_inputs(model, data, thrust, torque, joint)
        mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)
        for i in range(n):
            q = x[N_AGENT * i : N_AGENT * i + 9]
            worst["uav"] = max(worst["uav"], np.abs(data.body(f"uav{i + 1}").xpos - q[:3]).max())
            ee = kin(q=q, arm=params["arm"][:, i])["ee"]
            worst["ee"] = max(worst["ee"], np.abs(data.site(f"ee{i + 1}").xpos - ee).max())
        xp = x[o : o + 13]
        worst["payload"] = max(worst["payload"], np.abs(data.body("bar").xpos - xp[:3]).max())
        r_ours = Rotation.from_quat(np.roll(xp[6:10], -1))
        r_mj = Rotation.from_quat(np.roll(data.body("bar").xquat, -1))
        worst["attitude"] = max(worst["attitude"], (r_ours.inv() * r_mj).magnitude())
    assert np.abs(x[o : o + 3] - x0[o : o + 3]).max() > 0.01  # the payload really moved
    print({k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst["uav"], worst["ee"], worst["payload"]) <= 1e-5
    assert worst["attitude"] <= 2e-5


@pytest.mark.parametrize("name", ["triangle3", "box4", "six"])
def test_team_scenarios_meet_their_criteria(lib, name):
    """Each team scenario flies its 60 s and passes its criterion (the paper's bounds)."""
    sc = load_scenario(f"scenarios/team/{name}.toml")
    team_lib = team_library(sc.kind, sc.n_agents)
    res, wall = run_scenario(sc, team_lib)
    m = compute_metrics(sc, res, wall, None, {}, team_lib.manifest["state"]["agent"])
    crit = evaluate_criterion(sc, m)
    print(name, m["load_position_error"]["after_settle"], m["obstacle"]["min_distance_m"])
    assert res.signals["uav_pos"].shape[1] == sc.n_agents
    assert crit["passed"], crit


def _model(rng, n):
    """A random payload of ``n`` cables (unequal lengths, points off the centre of mass)."""
    attach = rng.uniform(-1, 1, (3, n))
    return payload_sym.PayloadModel(
        ca.SX(0.4), ca.SX(np.diag([0.02, 0.03, 0.04])), ca.SX(attach),
        ca.SX(rng.uniform(0.4, 0.6, n)), ca.SX(np.full(n, 1.5e4)), ca.SX(np.zeros(n)),
    ), attach  # fmt: skip


def _polynomial_reference(rng, t, levels=4):
    """A cubic load pose in time and its exact derivatives, stacked as ``load_ref``."""
    c = rng.uniform(-0.5, 0.5, (4, 5))
    pose = [c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3, c[1] + 2 * c[2] * t + 3 * c[3] * t**2,
            2 * c[2] + 6 * c[3] * t, 6 * c[3], np.zeros(5), np.zeros(5)]  # fmt: skip
    return np.concatenate(pose[:levels]), c


def _pose_at(c, t):
    return c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3


def _rotation(alpha, beta):
    return Rotation.from_euler("ZY", [alpha, -beta]).as_matrix()  # Rz(alpha) Ry(-beta)


def test_vertical_references_are_the_rigid_body_6_and_its_rates(rng):
    """``e_i = p + Rz(a) Ry(-b) a_i + L_i e3`` (SciPy's rotation) and its velocity and
    acceleration equal central differences in time (1e-6 m/s, 1e-4 m/s^2) along a cubic pose."""
    for n in (3, 5):
        model, attach = _model(rng, n)
        ref = ca.SX.sym("ref", 20)
        fn = ca.Function("v", [ref], [ca.horzcat(*[ca.vertcat(r["p"], r["v"], r["a"])
                         for r in team_sym.vertical_references(ref, model)])])  # fmt: skip
        t, h = 0.7, 1e-4
        load_ref, c = _polynomial_reference(rng, t)
        out = np.array(fn(load_ref))
        lengths = np.array(ca.DM(model.cable_length)).ravel()

        def targets(tt, c=c, attach=attach, lengths=lengths):
            pose = _pose_at(c, tt)
            rot = _rotation(pose[3], pose[4])
            return pose[:3, None] + rot @ attach + lengths * np.array([[0], [0], [1]])

        assert np.abs(out[0:3] - targets(t)).max() <= 1e-12
        v_fd = (targets(t + h) - targets(t - h)) / (2 * h)
        a_fd = (targets(t + h) - 2 * targets(t) + targets(t - h)) / h**2
        assert np.abs(out[3:6] - v_fd).max() <= 1e-6
        assert np.abs(out[6:9] - a_fd).max() <= 1e-4


def test_centroid_offset_is_the_rotated_mean_point_and_its_rate(rng):
    """``R_d mean(a_i)`` and its rate against central differences (1e-7 m/s)."""
    model, attach = _model(rng, 4)
    ref = ca.SX.sym("ref", 30)
    fn = ca.Function("c", [ref], list(team_sym.centroid_offset(ref, model)))
    t, h = 0.3, 1e-5
    load_ref, c = _polynomial_reference(rng, t, levels=6)
    offset, rate = (np.array(v).ravel() for v in fn(load_ref))

    def want(tt):
        pose = _pose_at(c, tt)
        return _rotation(pose[3], pose[4]) @ attach.mean(axis=1)

    assert np.abs(offset - want(t)).max() <= 1e-12
    assert np.abs(rate - (want(t + h) - want(t - h)) / (2 * h)).max() <= 1e-7
    assert np.linalg.norm(offset) > 0.05  # the points are not centred: it matters


def test_team_swing_is_the_mean_offset_of_the_cables(rng):
    """``mean_i (a_i - e_i) + mean(L) e3`` at a random payload pose (SciPy), and zero
    horizontally for a payload hanging still on vertical cables."""
    model, attach = _model(rng, 3)
    x, ee = ca.SX.sym("x", 13), ca.SX.sym("ee", 3, 3)
    fn = ca.Function("s", [x, ee], [team_sym.swing(x, ee, model)])
    rot = Rotation.random(random_state=rng)
    xw, xx, yy, zz = np.roll(rot.as_quat(), 1)
    state = np.concatenate([[0.3, -0.2, 1.1], np.zeros(3), [xw, xx, yy, zz], np.zeros(3)])
    points = state[:3, None] + rot.as_matrix() @ attach
    ends = points + rng.normal(scale=0.3, size=(3, 3))
    lengths = np.array(ca.DM(model.cable_length)).ravel()
    want = (points - ends).mean(axis=1) + [0, 0, lengths.mean()]
    assert np.abs(np.array(fn(state, ends)).ravel() - want).max() <= 1e-12
    hanging = points + np.outer([0, 0, 1], lengths + 1e-4)
    got = np.array(fn(state, hanging)).ravel()
    assert np.abs(got[:2]).max() <= 1e-12 and abs(got[2] + 1e-4) <= 1e-12


def test_team_run_writes_its_figures_replay_and_csv(tmp_path):
    """``python -m runtime.simulate`` on the four-agent box: every figure (one line per
    agent), the browser replay and the CSV; the per-agent arrays of ``result.npz`` keep the
    agent axis with four entries; and the video's geometry draws the box's four points."""
    import subprocess
    import sys

    from runtime.core.library import Library
    from runtime.viz.animate import frames

    out = tmp_path / "box4"
    res = subprocess.run(
        [sys.executable, "-m", "runtime.simulate", "--scenario", BOX, "--duration", "2",
         "--out", str(out), "--replay", "--csv"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    names = {p.name for p in out.iterdir()}
    assert {"replay.html", "timeseries.csv", "fig4_paths_3d.png", "fig11_swing.png"} <= names
    assert {f"fig6_uav{i}_estimates.png" for i in range(1, 5)} <= names  # one per agent
    with np.load(out / "result.npz") as z:
        assert z["uav_pos"].shape[1:] == (4, 3) and z["cable_tension"].shape[1:] == (4,)
    f = frames(out, Library(), 5.0, 1.0)
    assert f["ends"].shape[1:] == (4, 3) and f["outline"].shape[1:] == (5, 3)
