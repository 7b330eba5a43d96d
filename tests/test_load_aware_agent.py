"""The load-aware agent's additions to the paper's controller, each against what it must do:
tilt-aware references, the collocated swing-damping path, the joints' reactions, the dead
zones, the residual swing, the zero-order hold of the load-aware family, and the sampled
loop's stability check against CasADi's exact Jacobian."""

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from codegen import closed_loop as ccl
from runtime.analysis.flight import initial_state
from runtime.core.engine import ClosedLoop
from runtime.core.library import Library
from runtime.core.wind import stacked
from runtime.scenario import load_scenario
from runtime.studies.sampling import hover_scenario, period_jacobian, settled_hover, spectral_radius
from symbolic import aerial_manipulator as am
from symbolic import closed_loop as scl
from symbolic import load_aware as la
from symbolic import nsb
from symbolic.arm import ArmModel
from symbolic.controller import dead_zone_rates

G = 9.81
LA = "scenarios/load_aware/paper.toml"


@pytest.fixture(scope="module")
def lib():
    return Library()


def _arm(rng) -> ArmModel:
    """Unequal links, centres off mid-link, an off-centre mount."""
    return ArmModel(
        ca.DM(rng.uniform(0.08, 0.15, 3)), ca.DM([0.38, 0.22, 0.17]), ca.DM([0.45, 0.55, 0.6]),
        ca.DM(rng.uniform(0.005, 0.03, 9)), ca.DM([0.01, -0.02, -0.1]),
    )  # fmt: skip


def _bar(rng):
    return la.bar_model(rng.uniform(0.05, 0.3), rng.uniform(1.5, 2.5), ca.DM([0.5, 0.7]),
                        ca.DM([1e4, 2e4]), 0.02)  # fmt: skip


def test_tilt_offsets_put_the_tilted_vehicles_end_effector_on_its_target(rng):
    """A vehicle placed where (16) puts it level on the tilt-aware reference, ``p' - Rz r_b``,
    tilted to the attitude whose body z is along its attachment point's desired acceleration
    plus gravity (SciPy's rotations: the ZYX angles of that thrust direction at the rest
    yaw), has its end-effector on the load-aware target (30 random references and two
    vehicles with unequal rest yaws and end-effector offsets, 1e-12 m)."""
    model = _bar(rng)
    ref = ca.SX.sym("ref", 30)
    ee_body = ca.DM(np.column_stack([[0.27, 0.01, -0.79], [0.22, -0.03, -0.71]]))
    yaw = ca.DM([0.1, -0.25])
    tilt = la.TiltModel(1.0, ee_body, yaw)
    levels = [ref[5 * k : 5 * k + 5] for k in range(6)]
    targets = la.bar_ee_references(levels, model, G)["targets"]
    refs = la.feedforward_trajectory(ref, model, G, tilt)
    accel = la.attachment_accelerations(levels, model)
    f = ca.Function("f", [ref], [*targets, *[r["p"] for r in refs], *accel])
    for _ in range(30):
        r = rng.normal(scale=0.5, size=30)
        r[3:5] = rng.uniform(-0.5, 0.5, 2)
        out = [np.array(v).ravel() for v in f(r)]
        for i in range(2):
            target, p_level, a = out[i], out[2 + i], out[4 + i]
            b3 = (a + [0, 0, G]) / np.linalg.norm(a + [0, 0, G])
            # the ZYX attitude with body z along b3 at yaw psi
            rz = Rotation.from_euler("z", float(yaw[i]))
            local = rz.inv().apply(b3)  # b3 in the yawed frame: Ry(theta) Rx(phi) e3
            theta = np.arctan2(local[0], local[2])
            phi = np.arcsin(-local[1])
            rot = Rotation.from_euler("ZYX", [float(yaw[i]), theta, phi]).as_matrix()
            vehicle = p_level - rz.as_matrix() @ np.array(ee_body[:, i]).ravel()
            ee = vehicle + rot @ np.array(ee_body[:, i]).ravel()
            assert np.allclose(rot @ [0, 0, 1], b3, atol=1e-12)
            assert np.allclose(ee, target, atol=1e-12)


def test_cables_without_lead_hang_vertically_as_the_papers_references(rng):
    """``lead = 0``: every cable vertical, each end-effector straight above its attachment
    point by the cable's length plus its stretch under its share of the weight (the bar's
    lever rule: half each, whatever the bar's attitude and acceleration), as (6); the
    forces of ``lead = 0.3`` are the blend 0.3 / 0.7 of the leading and the still ones
    (20 random references, a bar of unequal cables and stiffnesses, 1e-12)."""
    model = _bar(rng)
    ref = ca.SX.sym("ref", 30)
    levels = [ref[5 * k : 5 * k + 5] for k in range(3)]
    still = la.bar_ee_references(levels, model, G, 0.0)
    lead = la.bar_ee_references(levels, model, G)
    part = la.bar_ee_references(levels, model, G, 0.3)
    rot = la.bar_rotation(levels[0][3], levels[0][4])
    f = ca.Function("f", [ref], [*still["targets"], still["forces"], lead["forces"],
                                 part["forces"], rot @ model.attach])  # fmt: skip
    mass = float(model.mass)
    for _ in range(20):
        r = rng.normal(scale=0.5, size=30)
        r[3:5] = rng.uniform(-0.5, 0.5, 2)
        e1, e2, f_still, f_lead, f_part, arms = (np.array(v) for v in f(r))
        assert np.abs(f_lead[0:2]).max() > 1e-3  # the leading cables are not vertical
        for i, e in enumerate((e1, e2)):
            share = mass * G / 2
            reach = float(model.cable_length[i]) + share / float(model.stiffness[i])
            want = r[0:3] + arms[:, i] + reach * np.array([0.0, 0.0, 1.0])
            assert np.allclose(e.ravel(), want, rtol=0, atol=1e-12)
            assert np.allclose(f_still[:, i], [0.0, 0.0, share], rtol=0, atol=1e-12)
        assert np.allclose(f_part, 0.3 * f_lead + 0.7 * f_still, rtol=0, atol=1e-12)


def test_tilt_aware_reference_rates_match_differences_along_the_3x_trajectory(lib):
    """The tilt-aware references' velocity and acceleration are the exact rates of their
    position along the load reference (central differences, h = 1e-5 s, relative 1e-6)."""
    rng = np.random.default_rng(11)
    model = _bar(rng)
    ref = ca.SX.sym("ref", 30)
    tilt = la.TiltModel(1.0, ca.DM(np.column_stack([[0.27, 0, -0.79]] * 2)), ca.DM([0.0, 0.2]))
    refs = la.feedforward_trajectory(ref, model, G, tilt)
    f = ca.Function("f", [ref], [r[k] for r in refs for k in ("p", "v", "a")])
    sc = load_scenario("scenarios/load_aware/paper_3x.toml")
    h = 1e-5
    for t in (2.2, 4.9, 9.3, 15.1):
        at, lo, hi = (
            [np.array(v).ravel() for v in f(sc.trajectory.evaluate([s], derivatives=5)[0])]
            for s in (t, t - h, t + h)
        )
        for i in range(2):
            for low, high in ((0, 1), (1, 2)):
                fd = (hi[3 * i + low] - lo[3 * i + low]) / (2 * h)
                want = at[3 * i + high]
                assert np.abs(fd - want).max() <= 1e-6 * (1 + np.abs(want).max())


def test_collocated_path_keeps_the_main_task_and_leaves_the_vehicle_still(rng):
    """With a part ``v_arm`` of the reference velocity on the collocated path, the NSB still
    meets its main task exactly (``Jc q_dot = v_d + Lambda e`` at zero subtasks) and the
    vehicle's horizontal rates and yaw do not take any of ``v_arm`` (random arms, poses,
    references; 1e-10)."""
    for _ in range(20):
        arm = _arm(rng)
        q_c, p_d, v_d, v_arm = (ca.SX.sym(n, k) for n, k in
                                (("q", 7), ("p", 3), ("v", 3), ("va", 3)))  # fmt: skip
        gains = nsb.NsbGains(
            ca.DM(rng.uniform(0.5, 2, 3)), ca.DM([50.0, 50, 0]), 0.0, 0.9, 0.2, 0.0, 0.0,
            ca.DM([-3.0] * 3), ca.DM([3.0] * 3), 0.2, 0.0, ca.DM([0, -0.6, -0.3, 0]), 0.0,
            0.05, 0.5,
        )  # fmt: skip
        with_arm = nsb.nsb_velocity(q_c, p_d, v_d, arm, gains, v_arm, 0.01)
        without = nsb.nsb_velocity(q_c, p_d, v_d - v_arm, arm, gains)
        jc = with_arm["Jc"]
        f = ca.Function("f", [q_c, p_d, v_d, v_arm],
                        [jc @ with_arm["q_dot_cd"], with_arm["e_main"],
                         with_arm["q_dot_cd"] - without["q_dot_cd"]])  # fmt: skip
        q = np.r_[rng.normal(size=3), rng.uniform(-1, 1), 0.2, -0.6, -0.4]
        args = [q, rng.normal(size=3), rng.normal(size=3), rng.normal(scale=0.2, size=3)]
        task, e, extra = (np.array(v).ravel() for v in f(*args))
        gain = np.array(gains.main_gain).ravel()
        assert np.allclose(task, args[2] + gain * e, atol=1e-10)
        assert np.allclose(extra[[0, 1, 3]], 0.0, atol=1e-10)  # x, y, yaw: none of v_arm


def test_joint_reactions_are_added_to_the_body_torque(lib, rng):
    """``joint_reaction = 1`` adds ``(-sin eta1 tau2, cos eta1 tau2, tau1)`` to the commanded
    body torque and nothing else changes (the paper's agent as the reference, random
    states)."""
    from codegen.controller import agent_function

    with_ext = agent_function("la_agent", ("thrust", "torque", "joint_torque"), True)
    paper = agent_function("p_agent", ("thrust", "torque", "joint_torque"))
    sc = load_scenario(LA, ["agents.common.controller.joint_reaction=true"])
    params = sc.param_arrays(lib.parameter_fields)
    for _ in range(10):
        args = {
            "q": np.r_[rng.normal(size=3), rng.uniform(-0.2, 0.2, 3), rng.uniform(-1, 1, 3)],
            "q_dot": rng.normal(scale=0.3, size=9),
            "xc": np.r_[rng.normal(size=11), 1.2, 0.19, 0.09, 0.005, np.zeros(9), 0.1, 0.1,
                        0.1, 0.5],
            "p_d": rng.normal(size=3), "v_d": rng.normal(size=3), "a_d": rng.normal(size=3),
            "arm_nominal": params["arm_nominal"][:, 0], "ctrl": params["ctrl"][:, 0],
            "obstacle": params["obstacle"], "world": params["world"],
        }  # fmt: skip
        a = with_ext(**args, arm_v_d=np.zeros(3), arm_a_d=np.zeros(3))
        b = paper(**args)
        tau = np.array(b["joint_torque"]).ravel()
        eta1 = args["q"][6]
        want = np.array(b["torque"]).ravel() + [-np.sin(eta1) * tau[1], np.cos(eta1) * tau[1],
                                                 tau[0]]  # fmt: skip
        assert np.allclose(np.array(a["torque"]).ravel(), want, atol=1e-12)
        assert np.allclose(np.array(a["joint_torque"]).ravel(), tau, atol=1e-12)
        assert abs(float(a["thrust"]) - float(b["thrust"])) <= 1e-12


def test_dead_zones_switch_each_group_off_inside_its_zone(rng):
    """Each group's rates are zero while its error is inside its zone, whole beyond twice it,
    and the zones act per group (position, each attitude axis, the arm)."""
    rate = ca.SX.sym("rate", 17)
    e2, e_att, s, zone = (ca.SX.sym(n, k) for n, k in (("e2", 3), ("ea", 3), ("s", 3), ("z", 3)))
    f = ca.Function("f", [rate, e2, e_att, s, zone], [dead_zone_rates(rate, e2, e_att, s, zone)])
    r = rng.normal(size=17)
    d = np.array([0.01, 0.05, 0.03])
    e2v = np.array([0.004, 0.003, 0.0])  # inside the position zone
    ea = np.array([0.2, 0.01, 0.07])  # x beyond 2d, y inside, z between
    sv = np.array([0.1, 0.0, 0.0])  # beyond
    out = np.array(f(r, e2v, ea, sv, d)).ravel()
    pos = [0, 7, 8, 9]
    assert np.all(out[pos] == 0)
    for axis, factor in ((0, 1.0), (1, 0.0)):
        group = [1 + axis, 4 + axis, 10 + axis]
        assert np.allclose(out[group], factor * r[group], atol=0)
    z_group = [3, 6, 12]
    w = (0.07 - 0.05) / 0.05
    smooth = w**3 * (w * (6 * w - 15) + 10)
    assert np.allclose(out[z_group], smooth * r[z_group], rtol=1e-12)
    assert np.allclose(out[13:], r[13:], atol=0)
    # no zones: the laws as they are
    assert np.allclose(np.array(f(r, e2v, ea, sv, np.zeros(3))).ravel(), r, atol=0)


def test_residual_swing_is_the_offset_from_the_planned_cables(rng):
    """The attachment points the references mean to hang from given end-effectors: each at
    its cable's stretched length along the planned force (an independent reach from the
    desired wrench's split, by NumPy), so a payload placed exactly there has no residual
    swing, and one moved by d has d."""
    model = _bar(rng)
    ref = ca.SX.sym("ref", 30)
    ee = ca.SX.sym("ee", 3, 2)
    levels = [ref[5 * k : 5 * k + 5] for k in range(3)]
    forces = la.bar_ee_references(levels, model, G)["forces"]
    f = ca.Function("f", [ref, ee], [la.intended_attachments(ref, model, G, ee), forces])
    for _ in range(10):
        r = rng.normal(scale=0.4, size=30)
        e = rng.normal(size=(3, 2))
        points, t = (np.array(v) for v in f(r, e))
        for i in range(2):
            length = float(model.cable_length[i]) + np.linalg.norm(t[:, i]) / float(
                model.stiffness[i]
            )
            want = e[:, i] - length * t[:, i] / np.linalg.norm(t[:, i])
            assert np.allclose(points[:, i], want, atol=1e-12)


def test_load_aware_zero_order_hold_chunks_equal_their_periods(lib):
    """The load-aware family's zero-order-hold chunk equals its period called period by
    period (noise, swing feedback, the correction filter advanced by forward Euler),
    and within a period the filter stays still while the measurement's lag moves."""
    sc = load_scenario(LA, [
        'simulation.controller="zoh"', "load_aware.feedback_swing_rate_per_s=2.0",
        "load_aware.feedback_velocity_per_s=1.0", "load_measurement.delay_s=0.02",
        "load_aware.tilt_feedforward=true", "load_aware.swing_arm_share=1.0",
    ])  # fmt: skip
    params = sc.param_arrays(lib.parameter_fields)
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, zoh=True)
    x0 = initial_state(sc, lib, params)
    period = lib.function(f"{sc.kind}_zoh_period")
    n_noise = next(p for p in period.inputs if p.name == "noise").size
    n = 220  # one chunk of 200 periods and 20 single ones
    noise = np.random.default_rng(3).normal(scale=1e-3, size=(n, n_noise))
    res = loop.run(x0, n * 5 * sc.simulation.dt_s, record_every=5, noise=noise)
    dt, sub = sc.simulation.dt_s, loop.sub
    x = x0
    for k in range(n):
        t = (k * sub + np.arange(2 * sub + 1) / 2) * dt
        args = {
            "x": x, "t": [k * sub * dt], "dt": [dt],
            "load_ref_stages": np.asfortranarray(sc.trajectory.evaluate(t, derivatives=5).T),
            "wind_stages": np.asfortranarray(stacked([a.wind for a in sc.agents], t)[0].T),
            "noise": noise[k],
        }  # fmt: skip
        args.update({p: params[p] for p in period.input_names() if p in params})
        x_before, x = x, period(**args)["x_next"].ravel()
        if k == 150:  # a moving period: the filter by forward Euler, the lag with the plant
            ctl = lib.function(f"{sc.kind}_controllers")
            c_args = {"x": x_before, "load_ref": args["load_ref_stages"][:, 0],
                      "wind": np.zeros((3, 2), order="F"),
                      "noise": np.asfortranarray(noise[k].reshape(-1, 2, order="F"))}  # fmt: skip
            c_args.update({p: params[p] for p in ctl.input_names() if p in params})
            rate = ctl(**c_args)["filter_rate"].ravel()
            blocks = lib.manifest["state"]["blocks"][sc.kind]
            f0, f1 = blocks["reference_filter"]
            assert np.abs(rate).max() > 1e-6
            assert np.allclose(x[f0:f1], x_before[f0:f1] + sub * dt * rate, rtol=0, atol=1e-14)
            l0, l1 = blocks["measurement_lag"]
            assert np.abs(x[l0:l1] - x_before[l0:l1]).max() > 0  # the sensor's lag moved
    assert np.abs(res.x[-1] - x).max() <= 1e-12


def test_sampling_check_matches_casadis_jacobian_of_the_period(lib):
    """The runtime's central-difference Jacobian of the zero-order-hold period at the hover
    (generated C) equals CasADi's exact one (automatic differentiation of the same period
    expression) to 1e-6 of its largest entry (measured 7e-10); at 100 Hz with
    the joints' reactions left to the estimates the loop is unstable (the relative yaw /
    joint-1 mode at -1, its sign alternating each sample), with them cancelled stable."""
    overrides = ['simulation.controller="zoh"', "simulation.dt_s=0.002",
                 "agents.common.initial.inertia_hat_kg_m2=[0.19, 0.19, 0.1]"]  # fmt: skip
    sc = load_scenario(LA, overrides)
    x = settled_hover(sc, lib, 20.0)
    jac, fixed = period_jacobian(sc, lib, x)
    plant = ccl.Plant(sc.kind)
    ex = plant.build(with_lyapunov=False)
    period = next(f for f in ccl.zoh_functions(plant, ex) if f.name().endswith("zoh_period"))
    params = hover_scenario(sc).param_arrays(lib.parameter_fields)
    ref = np.zeros(plant.load_ref.shape[0])
    ref[:5] = sc.trajectory.poses[0]
    args = {"x": x, "t": 0.0, "dt": sc.simulation.dt_s,
            "load_ref_stages": np.tile(ref[:, None], (1, 2 * lib.manifest["zoh_substeps"] + 1)),
            "wind_stages": np.zeros((6, 2 * lib.manifest["zoh_substeps"] + 1)),
            "noise": np.zeros(period.size1_in(period.index_in("noise"))),
            "events": [sc.events.load_mass_after_kg, np.inf]}  # fmt: skip
    args.update({k: np.asarray(params[k], float) for k in plant.inputs})
    out = period(**args)
    exact = np.asarray(period.jacobian()(**args, out_x_next=out["x_next"])["jac_x_next_x"])
    assert np.abs(jac - exact).max() <= 1e-6 * np.abs(exact).max()
    assert fixed <= 1e-3  # near a fixed point after 20 s of hover (measured 7.9e-5 per period)
    check = spectral_radius(sc, lib, 20.0)
    assert check["radius"] > 1.5 and check["modes"][0]["angle_rad"] > 3.1
    assert any(s.startswith(("eta1_dot", "psi_dot")) for s in check["modes"][0]["states"])
    stable = spectral_radius(
        load_scenario(LA, [*overrides, "agents.common.controller.joint_reaction=true"]), lib, 20.0
    )
    assert stable["radius"] < 1.0


def test_geometric_and_load_aware_families_read_five_derivatives(lib):
    """The load-aware references and the baseline's feedforward need the payload's pose and
    five derivatives (30 entries); the paper's (6) its pose and three (20)."""
    sizes = {
        f["name"]: f["inputs"][1]["shape"][0]
        for f in lib.manifest["functions"]
        if f["name"].endswith("_rhs") and f["inputs"][1]["name"] == "load_ref"
    }
    assert sizes["swing_load_aware_rhs"] == 30 and sizes["swing_geometric_rhs"] == 30
    assert sizes["paper_rhs"] == 20 and sizes["swing_rhs"] == 20


def test_the_swing_feedbacks_cable_top_is_the_level_vehicles_end_effector(rng):
    """The swing feedback's measured cable top (``Plant.level_ee_velocity``) is the velocity
    of the end-effector the NSB (16) models, the vehicle level, at the measured coordinates
    (state plus each agent's measurement error): against a central difference of that
    end-effector along the state's own rates (random states, noise and nominal arms)."""
    plant = ccl.Plant("swing_load_aware")
    arm_sym = plant.inputs["arm_nominal"]
    f = ca.Function("v", [plant.x, plant.agent_noise, arm_sym], [plant.level_ee_velocity()])
    qs, a = ca.SX.sym("q_c", 7), ca.SX.sym("arm", arm_sym.shape[0])
    from codegen.unpack import arm_model

    pos = ca.Function("p", [qs, a], [am.ee_position(nsb.nsb_coordinates(qs), arm_model(a))])
    n_agent = scl.N_AGENT
    for _ in range(5):
        x = np.zeros(plant.x.shape[0])
        arms = np.column_stack([np.r_[rng.uniform(0.08, 0.15, 3), [0.38, 0.22, 0.17],
                                      rng.uniform(0.4, 0.6, 3), rng.uniform(0.005, 0.03, 9),
                                      [0.01, -0.02, -0.1]] for _ in range(2)])  # fmt: skip
        noise = rng.normal(scale=0.01, size=(9, 2))
        for i in range(2):
            x[n_agent * i : n_agent * i + 18] = rng.normal(scale=0.3, size=18)
        got = np.array(f(x, noise, arms))
        h = 1e-6
        for i in range(2):
            q, q_dot = x[n_agent * i : n_agent * i + 9], x[n_agent * i + 9 : n_agent * i + 18]
            qc = (q + noise[:, i])[am.CONTROLLED]
            qd = q_dot[am.CONTROLLED]
            fd = np.array(pos(qc + h * qd, arms[:, i])) - np.array(pos(qc - h * qd, arms[:, i]))
            assert np.allclose(got[:, i], fd.ravel() / (2 * h), atol=1e-8)


def test_swing_rate_against_the_measured_top_sees_no_swing_when_the_top_moves_along():
    """With ``measured_top = 1`` the swing rate is the attachment point's velocity less the
    measured end-effector's (plus the feedforward tilt's rate): when each measured top moves
    exactly with its attachment point there is no swing to damp, and the damping filter
    only washes out (d'' = -w_s^2 d - 2 w_s d'); against the reference's top it sees one."""
    rng = np.random.default_rng(5)
    model = _bar(rng)
    ref = ca.SX.sym("ref", 30)
    filt = ca.SX.sym("filter", 24)
    attach_vel = ca.SX.sym("av", 3, 2)
    zero = ca.DM.zeros(3)
    out = {}
    for top in (0.0, 1.0):
        gains = la.FeedbackGains(0.0, 0.0, 2.5, 1.5, 10.0, 0.8, 0.0, 0.0, top)
        tilt = la.TiltModel(0.0, ca.DM.zeros(3, 2), ca.DM.zeros(2))
        _, rate = la.feedback_references(ref, model, G, zero, zero, filt, gains, attach_vel,
                                         tilt, attach_vel)  # fmt: skip
        out[top] = ca.Function("r", [ref, filt, attach_vel], [rate])
    r = rng.normal(scale=0.3, size=30)
    f = rng.normal(scale=0.01, size=24)
    av = rng.normal(scale=0.2, size=(3, 2))
    for i in range(2):
        d, d_dot = f[12 * i + 6 : 12 * i + 9], f[12 * i + 9 : 12 * i + 12]
        washout = -(1.5**2) * d - 2 * 1.5 * d_dot
        got = np.array(out[1.0](r, f, av)).ravel()[12 * i + 9 : 12 * i + 12]
        assert np.allclose(got, washout, atol=1e-12)
        other = np.array(out[0.0](r, f, av)).ravel()[12 * i + 9 : 12 * i + 12]
        assert np.abs(other - washout).max() > 1e-3
