"""The swinging plant against MuJoCo, built from the same scenario (``runtime/deploy/mujoco_model.py``).

Kinematics first (end-effector and attachment points, 1e-12), then the response to the same
inputs, open loop from rest, both integrated by RK4 (at 1 ms and at 0.25 ms: the difference
is the integrators' and shrinks as dt^4), then the paper's controllers flying both engines.
"""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from runtime.analysis.flight import initial_state
from runtime.deploy.mujoco_model import apply_inputs, mjcf, set_cable_dampers, set_state
from runtime.scenario import load_scenario

SWING = "scenarios/paper_swing.toml"
N_AGENT = 46
# undamped cables: MuJoCo's tendon damping would also act while a cable is slack
UNDAMPED = ["payload.damping_n_s_m=0.0"]


@pytest.fixture(scope="module")
def setup(lib):
    sc = load_scenario(SWING, UNDAMPED)
    params = sc.param_arrays(lib.parameter_fields)
    model = mujoco.MjModel.from_xml_string(mjcf(sc, sc.simulation.dt_s))
    return sc, params, model


def random_state(rng, x0):
    """The start state moved a little in every coordinate, rates included."""
    x = x0.copy()
    for i in range(2):
        o = N_AGENT * i
        x[o : o + 9] += rng.normal(scale=[0.05] * 3 + [0.2] * 3 + [0.5] * 3)
        x[o + 9 : o + 18] = rng.normal(scale=0.5, size=9)
    p = slice(2 * N_AGENT, 2 * N_AGENT + 13)
    x[p][0:3] += rng.normal(scale=0.05, size=3)
    x[p][3:6] = rng.normal(scale=0.3, size=3)
    x[p][6:10] = np.roll(Rotation.random(random_state=rng).as_quat(), 1)
    x[p][10:13] = rng.normal(scale=0.5, size=3)
    return x


def test_kinematics_match_mujoco(lib, setup, rng):
    """End-effectors (the cables' upper ends) and attachment points at random states."""
    sc, params, model = setup
    data = mujoco.MjData(model)
    kin, pay = lib.function("ee_kinematics"), lib.function("payload_dynamics")
    x0 = initial_state(sc, lib, params)
    for _ in range(20):
        x = random_state(rng, x0)
        set_state(model, data, x, N_AGENT)
        ee = [
            kin(q=x[N_AGENT * i : N_AGENT * i + 9], arm=params["arm"][:, i])["ee"] for i in range(2)
        ]
        out = pay(
            x_payload=x[2 * N_AGENT :], ee_pos=np.column_stack(ee), ee_vel=np.zeros((3, 2)),
            payload=params["payload"], world=params["world"],
        )  # fmt: skip
        for i in range(2):
            assert np.abs(data.site(f"ee{i + 1}").xpos - ee[i]).max() <= 1e-12
            assert np.abs(data.site(f"a{i + 1}").xpos - out["attach_pos"][:, i]).max() <= 1e-12
            # the tendon is the chord from the end-effector to its attachment point
            chord = np.linalg.norm(ee[i] - out["attach_pos"][:, i])
            assert abs(data.ten_length[i] - chord) <= 1e-12


def test_cable_dampers_give_the_projects_pull_only_cables(lib, rng):
    """With the cables damped (2 N s/m), MuJoCo's bar, its tendons' dead-band springs plus
    the damper motors set by ``set_cable_dampers``, accelerates as the project's payload
    (``payload_dynamics``) at random states, taut and slack, the end-effectors moving:
    within 1e-9 relative. Without the dampers the two differ by the damping force."""
    sc = load_scenario(SWING)
    assert min(sc.payload.params(sc.load).damping_n_s_m) > 0
    params = sc.param_arrays(lib.parameter_fields)
    kin, pay = lib.function("ee_kinematics"), lib.function("payload_dynamics")
    damped = mujoco.MjModel.from_xml_string(mjcf(sc, 1e-3, cable_dampers=True))
    bare = mujoco.MjModel.from_xml_string(mjcf(sc, 1e-3))
    x0 = initial_state(sc, lib, params)
    slack = taut = 0
    for trial in range(30):
        x = random_state(rng, x0)
        if trial % 3 == 0:  # the bar lifted towards the end-effectors: a cable or both slack
            x[2 * N_AGENT + 2] += rng.uniform(0.1, 0.5)
        ee, ee_vel = [], []
        for i in range(2):
            q, q_dot = x[N_AGENT * i : N_AGENT * i + 9], x[N_AGENT * i + 9 : N_AGENT * i + 18]
            k = kin(q=q, arm=params["arm"][:, i])
            ee.append(np.ravel(k["ee"]))
            ee_vel.append(np.ravel(k["J"] @ q_dot))
        out = pay(x_payload=x[2 * N_AGENT :], ee_pos=np.column_stack(ee),
                  ee_vel=np.column_stack(ee_vel), payload=params["payload"],
                  world=params["world"])  # fmt: skip
        want = np.r_[np.ravel(out["x_dot"])[3:6], np.ravel(out["x_dot"])[10:13]]
        got = {}
        for name, model in (("damped", damped), ("bare", bare)):
            data = mujoco.MjData(model)
            set_state(model, data, x, N_AGENT)  # mj_forward: the tendons' lengths and rates
            if name == "damped":
                set_cable_dampers(model, data, sc)
                mujoco.mj_forward(model, data)
            d = model.jnt_dofadr[model.body_jntadr[model.body("bar").id]]
            got[name] = data.qacc[d : d + 6].copy()
        taut_now = np.ravel(out["taut"]) > 0
        slack += int((~taut_now).any())
        taut += int(taut_now.any())
        scale = 1 + np.abs(want).max()
        assert np.abs(got["damped"] - want).max() <= 1e-9 * scale
        if taut_now.any() and np.abs(np.ravel(out["tension"])).max() > 0:
            assert np.abs(got["bare"] - want).max() > 1e-6 * scale  # the dampers matter
    assert slack and taut  # both cases were met
    # a cable just taut and shortening fast: spring plus damper never push (pull-only)
    data = mujoco.MjData(damped)
    p = sc.payload.params(sc.load)
    k, c, length = p.stiffness_n_m[0], p.damping_n_s_m[0], p.cable_length_m[0]
    for stretch, rate in [(1e-4, -5.0), (1e-4, 5.0), (-1e-3, 3.0), (2e-3, -0.1)]:
        data.ten_length[0], data.ten_velocity[0] = length + stretch, rate
        set_cable_dampers(damped, data, sc)
        tension = k * max(stretch, 0.0) - data.ctrl[14]  # the spring's pull, the damper's
        assert tension == pytest.approx(max(0.0, k * stretch + c * rate) if stretch > 0 else 0)


def project_rk4(lib, sc, params, x, inputs, n, dt):
    """The swinging plant (``swing_plant_rhs``) under held inputs, RK4, states per step."""
    rhs = lib.function("swing_plant_rhs")
    fixed = {k: params[k] for k in rhs.input_names() if k in params}
    ref = sc.trajectory.evaluate([0.0])[0]
    states = [x]
    for k in range(n):
        thrust, torque, joint_torque = inputs(k * dt)
        kw = {"load_ref": ref, "wind": np.zeros((3, 2)), "noise": np.zeros((9, 2)), "thrust": thrust,
              "torque": torque, "joint_torque": joint_torque, **fixed}  # fmt: skip

        def f(y, kw=kw):
            return rhs(x=y, **kw)["x_dot"]

        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(x)
    return np.array(states)


@pytest.mark.parametrize("dt, bound", [(1e-3, 1e-5), (2.5e-4, 1e-7)], ids=["1ms", "0.25ms"])
def test_open_loop_response_matches_mujoco(lib, setup, dt, bound):
    """1 s from the hanging start under the same thrust, body torques and joint torques (about
    hover, with slow oscillations). The two engines integrate the same equations in different
    coordinates (Euler angles here, quaternions in MuJoCo) with the same RK4 step, so they
    differ by RK4's truncation error, which shrinks as dt^4: measured on the payload
    4.8e-6 m at 1 ms, 3.6e-7 m at 0.5 ms, 1.3e-8 m at 0.25 ms. Bounds: ``bound`` [m] for the
    quadrotors, end-effectors and payload, twice it [rad] for the payload's attitude."""
    sc, params, _ = setup
    model = mujoco.MjModel.from_xml_string(mjcf(sc, dt))
    data = mujoco.MjData(model)
    n = int(round(1.0 / dt))
    x0 = initial_state(sc, lib, params)
    weight = [
        (a.uav.mass_kg + sum(a.arm.link_mass_kg) + sc.load.mass_kg / 2) * sc.world.gravity_m_s2
        for a in sc.agents
    ]

    def inputs(t):
        thrust = np.array([weight[0] * (1 + 0.02 * np.sin(3 * t)), weight[1] * (1 - 0.01 * t)])
        torque = np.array([[0.02, -0.01], [0.4 * np.cos(2 * t), 0.35], [0.003, -0.002]])
        joint_torque = np.array([[0.01, -0.02], [-0.25, -0.22], [-0.05, -0.04 * np.cos(t)]])
        return thrust, np.asfortranarray(torque), np.asfortranarray(joint_torque)

    ours = project_rk4(lib, sc, params, x0, inputs, n, dt)
    set_state(model, data, x0, N_AGENT)
    kin = lib.function("ee_kinematics")
    worst = {"uav": 0.0, "ee": 0.0, "payload": 0.0, "attitude": 0.0}
    for k in range(n):
        apply_inputs(model, data, *inputs(k * dt))
        mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)
        x = ours[k + 1]
        for i in range(2):
            q = x[N_AGENT * i : N_AGENT * i + 9]
            worst["uav"] = max(worst["uav"], np.abs(data.body(f"uav{i + 1}").xpos - q[:3]).max())
            ee = kin(q=q, arm=params["arm"][:, i])["ee"]
            worst["ee"] = max(worst["ee"], np.abs(data.site(f"ee{i + 1}").xpos - ee).max())
        xp = x[2 * N_AGENT :]
        worst["payload"] = max(worst["payload"], np.abs(data.body("bar").xpos - xp[:3]).max())
        r_ours = Rotation.from_quat(np.roll(xp[6:10], -1))
        r_mj = Rotation.from_quat(np.roll(data.body("bar").xquat, -1))
        worst["attitude"] = max(worst["attitude"], (r_ours.inv() * r_mj).magnitude())
    # the run really moved: the payload swung and the quadrotors tilted
    assert (
        np.abs(ours[-1, 2 * N_AGENT : 2 * N_AGENT + 3] - x0[2 * N_AGENT : 2 * N_AGENT + 3]).max()
        > 0.01
    )
    print({k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst["uav"], worst["ee"], worst["payload"]) <= bound
    assert worst["attitude"] <= 2 * bound


def measure_mujoco(model, data) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each agent's ``(q, q_dot)`` in the project's coordinates from MuJoCo's state: ZYX Euler
    angles from the body quaternion, their rates ``T(Phi) omega_B`` from the body rates."""
    out = []
    for i in range(2):
        b = model.body(f"uav{i + 1}").id
        j, d = model.jnt_qposadr[model.body_jntadr[b]], model.jnt_dofadr[model.body_jntadr[b]]
        psi, theta, phi = Rotation.from_quat(np.roll(data.qpos[j + 3 : j + 7], -1)).as_euler("ZYX")
        t = np.array(
            [
                [1, np.sin(phi) * np.tan(theta), np.cos(phi) * np.tan(theta)],
                [0, np.cos(phi), -np.sin(phi)],
                [0, np.sin(phi) / np.cos(theta), np.cos(phi) / np.cos(theta)],
            ]
        )
        eta = [data.qpos[model.jnt_qposadr[model.joint(f"eta{k}_{i + 1}").id]] for k in (1, 2, 3)]
        eta_dot = [
            data.qvel[model.jnt_dofadr[model.joint(f"eta{k}_{i + 1}").id]] for k in (1, 2, 3)
        ]
        q = np.concatenate([data.qpos[j : j + 3], [phi, theta, psi], eta])
        q_dot = np.concatenate([data.qvel[d : d + 3], t @ data.qvel[d + 3 : d + 6], eta_dot])
        out.append((q, q_dot))
    return out


def test_closed_loop_flight_matches_mujoco(lib):
    """The paper's controllers (the generated ``agent_controller``, sampled every 1 ms, inputs
    held over the step, states by forward Euler, the same on both sides) fly the 3x-pace
    scenario's first 3 s, the hover and the start of the transport, once on the project's
    swinging plant and once on MuJoCo's. Each controller sees only its own engine's state, so
    a difference would feed back. Payload and quadrotors within 1e-8 m (measured 1.0e-10 m and
    2.3e-11 m: the slow, smooth controlled motion keeps RK4's truncation difference far below
    the open-loop test's, and the feedback does not amplify it)."""
    sc = load_scenario("scenarios/paper_swing_3x.toml", UNDAMPED)
    params = sc.param_arrays(lib.parameter_fields)
    dt, n = sc.simulation.dt_s, 3000
    model = mujoco.MjModel.from_xml_string(mjcf(sc, dt))
    data = mujoco.MjData(model)
    ctl, refs_f = lib.function("agent_controller"), lib.function("ee_desired_trajectory")
    rhs = lib.function("swing_plant_rhs")
    fixed = {k: params[k] for k in rhs.input_names() if k in params}
    x = initial_state(sc, lib, params)
    set_state(model, data, x, N_AGENT)
    xc_mj = [x[N_AGENT * i + 18 : N_AGENT * (i + 1)].copy() for i in range(2)]

    def control(measured, xcs, t):
        refs = refs_f(load_ref=sc.trajectory.evaluate([t])[0], load=params["load"])
        cmd = {"thrust": np.zeros(2), "torque": np.zeros((3, 2), order="F"),
               "joint_torque": np.zeros((3, 2), order="F")}  # fmt: skip
        rates = []
        for i, (q, q_dot) in enumerate(measured):
            out = ctl(
                q=q, q_dot=q_dot, xc=xcs[i],
                p_d=refs[f"p_{i + 1}"], v_d=refs[f"v_{i + 1}"], a_d=refs[f"a_{i + 1}"],
                arm_nominal=params["arm_nominal"][:, i], ctrl=params["ctrl"][:, i],
                obstacle=params["obstacle"], world=params["world"],
            )  # fmt: skip
            cmd["thrust"][i] = out["thrust"][0]
            cmd["torque"][:, i], cmd["joint_torque"][:, i] = out["torque"], out["joint_torque"]
            rates.append(out["xc_dot"])
        return cmd, rates

    worst = {"payload": 0.0, "uav": 0.0}
    for k in range(n):
        t = k * dt
        # the project's plant
        ours = [
            (x[N_AGENT * i : N_AGENT * i + 9], x[N_AGENT * i + 9 : N_AGENT * i + 18])
            for i in range(2)
        ]
        cmd, rates = control(ours, [x[N_AGENT * i + 18 : N_AGENT * (i + 1)] for i in range(2)], t)
        kw = {"load_ref": sc.trajectory.evaluate([t])[0], "wind": np.zeros((3, 2)),
              "noise": np.zeros((9, 2)), **cmd, **fixed}  # fmt: skip
        k1 = rhs(x=x, **kw)["x_dot"]
        k2 = rhs(x=x + 0.5 * dt * k1, **kw)["x_dot"]
        k3 = rhs(x=x + 0.5 * dt * k2, **kw)["x_dot"]
        k4 = rhs(x=x + dt * k3, **kw)["x_dot"]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        for i in range(2):
            x[N_AGENT * i + 18 : N_AGENT * (i + 1)] += dt * rates[i]
        # MuJoCo's, with its own copy of the controller states
        cmd_mj, rates_mj = control(measure_mujoco(model, data), xc_mj, t)
        apply_inputs(model, data, cmd_mj["thrust"], cmd_mj["torque"], cmd_mj["joint_torque"])
        mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)
        for i in range(2):
            xc_mj[i] = xc_mj[i] + dt * rates_mj[i]
            worst["uav"] = max(
                worst["uav"],
                np.abs(data.body(f"uav{i + 1}").xpos - x[N_AGENT * i : N_AGENT * i + 3]).max(),
            )
        worst["payload"] = max(
            worst["payload"], np.abs(data.body("bar").xpos - x[2 * N_AGENT : 2 * N_AGENT + 3]).max()
        )
    moved = np.linalg.norm(
        x[2 * N_AGENT : 2 * N_AGENT + 3]
        - initial_state(sc, lib, params)[2 * N_AGENT : 2 * N_AGENT + 3]
    )
    print({k: f"{v:.1e}" for k, v in worst.items()}, f"payload moved {moved:.3f} m")
    assert moved > 0.05  # the transport had begun
    assert worst["payload"] <= 1e-8 and worst["uav"] <= 1e-8
