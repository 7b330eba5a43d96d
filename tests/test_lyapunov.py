"""The Lyapunov certificate: identities of (21)-(22) and the arm's V, and the matched run."""

import numpy as np
import pytest

from runtime.core.engine import ClosedLoop
from runtime.core.initial import hover_state
from runtime.core.records import unpack
from runtime.core.trajectory import Waypoints
from runtime.scenario.params import ProjectionParams, pack
from tests.random_model import (
    per_agent,
    random_arm,
    random_gains,
    random_load,
    random_truth,
    random_uav,
    vector,
)

IDENTITY_TOL = 1e-9  # relative error of V_dot + sum c e^2 = 0


def random_design_case(rng, lib, vectors):
    """A random closed-loop state, reference, unknowns, arms and unequal gains (design model).

    Returns ``(x, load_ref, params)`` with ``params`` the per-agent parameter matrices
    (``truth``, ``arm``, ``ctrl``) and the shared ``load``.
    """
    truths = [random_truth(rng) for _ in range(2)]
    arms = [random_arm(rng) for _ in range(2)]
    gains = [random_gains(rng) for _ in range(2)]
    params = {
        "truth": per_agent(lib, "truth", truths),
        "arm": per_agent(lib, "arm", arms),
        "ctrl": per_agent(lib, "ctrl", gains),
        "load": vector(lib, "load", random_load(rng)),
        "gains": gains,
    }
    x = np.zeros(92)
    for i in range(2):
        o = 46 * i
        x[o : o + 3] = rng.normal(size=3)
        x[o + 3 : o + 6] = rng.uniform(-0.5, 0.5, 3)
        x[o + 6 : o + 9] = rng.uniform(-1, 1, 3)
        x[o + 9 : o + 18] = rng.normal(scale=0.5, size=9)
        xc = x[o + 18 : o + 46]
        xc[0:7] = x[[o, o + 1, o + 2, o + 5, o + 6, o + 7, o + 8]] + rng.normal(scale=0.2, size=7)
        xc[7:11] = rng.normal(scale=0.2, size=4)
        xc[11] = truths[i].mass_kg * rng.uniform(0.7, 1.3)
        xc[12:15] = np.array(truths[i].inertia_kg_m2) * rng.uniform(0.7, 1.3, 3)
        xc[15:18] = rng.normal(scale=0.3, size=3)
        xc[18:24] = rng.normal(scale=0.3, size=6)
        xc[24:27] = rng.uniform(0.05, 0.2, 3)
        xc[27] = rng.uniform(0, 1)
    load_ref = rng.normal(scale=0.3, size=20)
    return x, load_ref, params


def design_record(lib, vectors, x, load_ref, params, wind=None, wind_rate=None):
    f = lib.function("design_record")
    out = f(
        noise=np.zeros((9, 2)),
        wind=np.zeros((3, 2)) if wind is None else wind,
        wind_rate=np.zeros((3, 2)) if wind_rate is None else wind_rate,
        x=x,
        load_ref=load_ref,
        arm=params["arm"],
        truth=params["truth"],
        arm_nominal=params["arm"],
        ctrl=params["ctrl"],
        load=params["load"],
        world=vectors["world"],
        obstacle=vectors["obstacle"],
    )
    return unpack(lib.manifest["records"]["design"], out["record"])


def nominal_rates(lib, vectors, x, load_ref, params, arm_nominal=None):
    """``-sum c_i e_i^2`` (22) and ``-K_D |s|^2`` per agent, from the errors written out here.

    The errors follow their definitions: ``e1 = zeta - zeta_d``, ``e2 = e1_dot + c1 e1``,
    ``e3 = phi - phi_d``, ``e4 = e3_dot + c3 e3`` (filter state as reference), likewise theta
    (c5, c6) and psi (c7, c8); ``s = eta_dot - eta_dot_d + Lambda (eta - eta_d)``. Only the NSB
    velocity ``q_dot_cd`` comes from the library (``agent_controller``).
    """
    refs = lib.function("ee_desired_trajectory")(load_ref=load_ref, load=params["load"])
    ctl = lib.function("agent_controller")
    arm_nominal = params["arm"] if arm_nominal is None else arm_nominal
    uav, arm = [], []
    for i in range(2):
        q, q_dot, xc = (
            x[46 * i : 46 * i + 9],
            x[46 * i + 9 : 46 * i + 18],
            x[46 * i + 18 : 46 * i + 46],
        )
        out = ctl(
            q=q, q_dot=q_dot, xc=xc,
            p_d=refs[f"p_{i + 1}"], v_d=refs[f"v_{i + 1}"], a_d=refs[f"a_{i + 1}"],
            arm_nominal=arm_nominal[:, i], ctrl=params["ctrl"][:, i],
            obstacle=vectors["obstacle"], world=vectors["world"],
        )  # fmt: skip
        q_dot_cd = out["q_dot_cd"]
        g = params["gains"][i]
        c1, c2, (c3, c4, c5, c6, c7, c8) = np.array(g.c1), np.array(g.c2), g.c_att
        e1 = q[0:3] - xc[0:3]
        e2 = q_dot[0:3] - q_dot_cd[0:3] + c1 * e1
        e3, e5, e7 = q[3] - xc[7], q[4] - xc[9], q[5] - xc[3]
        e4 = q_dot[3] - xc[8] + c3 * e3
        e6 = q_dot[4] - xc[10] + c5 * e5
        e8 = q_dot[5] - q_dot_cd[3] + c7 * e7
        uav.append(
            -(c1 @ e1**2 + c2 @ e2**2 + c3 * e3**2 + c4 * e4**2 + c5 * e5**2 + c6 * e6**2)
            - c7 * e7**2
            - c8 * e8**2
        )
        s = q_dot[6:9] - q_dot_cd[4:7] + g.arm_lambda * (q[6:9] - xc[4:7])
        arm.append(-g.arm_kd * s @ s)
    return np.array(uav), np.array(arm)


@pytest.mark.parametrize("part", ["uav", "arm"])
def test_design_model_vdot_plus_sum_c_e2_is_zero(lib, vectors, rng, part):
    """V_dot = -sum c_i e_i^2 (22) and V_dot = -s^T K_D s: 1000 random states each, random arms
    and unequal gains (every c_i, Lambda_NSB axis and rate different); the nominal rate is
    computed here from the errors' definitions, not by the library."""
    worst, worst_nominal = 0.0, 0.0
    for _ in range(1000):
        x, load_ref, params = random_design_case(rng, lib, vectors)
        # a constant wind is one more constant disturbance
        r = design_record(
            lib, vectors, x, load_ref, params, wind=rng.normal(scale=0.3, size=(3, 2))
        )
        v_dot, nominal = r[f"Vdot_{part}"], r[f"Vdot_nominal_{part}"]
        mine = nominal_rates(lib, vectors, x, load_ref, params)[0 if part == "uav" else 1]
        assert np.all(mine < 0)
        worst = max(worst, float(np.max(np.abs(v_dot - mine) / np.abs(mine))))
        worst_nominal = max(worst_nominal, float(np.max(np.abs(nominal - mine) / np.abs(mine))))
    assert worst <= IDENTITY_TOL
    assert worst_nominal <= IDENTITY_TOL
    print(f"worst relative error of the {part} identity: {worst:.2e}")


def random_paper_case(rng, lib, vectors):
    """A random state of the paper plant with random vehicles, arms, nominal arms and gains."""
    x, load_ref, params = random_design_case(rng, lib, vectors)
    load = random_load(rng)
    params["load"] = vector(lib, "load", load)
    params["uav"] = per_agent(lib, "uav", [random_uav(rng) for _ in range(2)])
    params["arm_nominal"] = per_agent(lib, "arm", [random_arm(rng) for _ in range(2)])
    # end-effectors near a bar's length apart keep the cable geometry (7)-(9) defined
    for i, side in ((0, -0.5), (1, 0.5)):
        o = 46 * i
        x[o : o + 3] = [side * load.length_m + rng.normal(scale=0.05), rng.normal(scale=0.05), 2.0]
        x[o + 3 : o + 6] = rng.uniform(-0.2, 0.2, 3)
        x[o + 6 : o + 9] = [0.0, 0.6, -1.2] + rng.normal(scale=0.1, size=3)
    return x, load_ref, params


def projected_ctrl(rng, lib, x, params) -> np.ndarray:
    """``params["ctrl"]`` with projection on: per agent and estimate group a box whose layer
    holds one of the state's estimates (so that the projection acts)."""
    fields = lib.parameter_fields("ctrl")
    groups = (("mass_kg", 1), ("inertia_kg_m2", 3), ("theta", 3), ("force_n", 3),
              ("torque_n_m", 3), ("link_mass_kg", 3), ("tip_load_n", 1))  # fmt: skip
    cols = []
    for i in range(2):
        est, boxes, k = x[46 * i + 29 : 46 * i + 46], {}, 0
        for group, n in groups:
            e = est[k : k + n]
            span = e.max() - e.min() + 0.1 * np.abs(e).max() + 1e-3
            # the lower bound just below the smallest estimate: it sits in the 10 % layer
            lo = e.min() - rng.uniform(0.0, 0.05) * span
            boxes[group] = (float(lo), float(lo + span * rng.uniform(1.2, 3.0)))
            k += n
        proj = ProjectionParams(enabled=True, layer_fraction=0.1, **boxes)
        cols.append(pack(fields, params["gains"][i].fields(proj), "ctrl"))
    return np.asfortranarray(np.column_stack(cols))


def test_paper_plant_residual_accounting_identity(lib, vectors, rng):
    """For the full plant, V_dot - nominal = lag + disturbance rate + arm coupling + projection.

    An accounting identity about the controller, not evidence about the plant: the design
    model's disturbances are *defined* as whatever the plant does beyond it
    (``F_dis = m zeta_ddot - R mu3 F + m g mu3``, ...), so the split holds for any plant.
    What it checks is the bookkeeping: every term of V_dot is attributed, none twice.
    Random vehicles, arms, nominal arms, unequal gains and cables.
    """
    f = lib.function("paper_record")
    ag = vectors["agents"]
    worst, n_finite, n_projected = 0.0, 0, 0
    for k in range(300):
        x, load_ref, params = random_paper_case(rng, lib, vectors)
        if k % 2:  # every other sample projects the estimates, each in a box it is near
            params["ctrl"] = projected_ctrl(rng, lib, x, params)
        out = f(
            x=x,
            load_ref=load_ref,
            wind=rng.normal(scale=0.3, size=(3, 2)),
            wind_rate=rng.normal(scale=1.0, size=(3, 2)),
            noise=rng.normal(scale=0.01, size=(9, 2)),
            uav=params["uav"],
            limits=ag["limits"],
            arm=params["arm"],
            arm_nominal=params["arm_nominal"],
            ctrl=params["ctrl"],
            load=params["load"],
            world=vectors["world"],
            obstacle=vectors["obstacle"],
        )
        r = unpack(lib.manifest["records"]["paper"], out["record"])
        names = ("lag", "disturbance_rate", "arm_coupling", "projection")
        parts = sum(r[f"residual_{n}"] for n in names)
        scale = sum(np.abs(r[f"residual_{n}"]) for n in names) + np.abs(r["Vdot_nominal"])
        assert np.all(np.isfinite(parts))
        n_finite += 1
        n_projected += int(np.sum(r["residual_projection"] != 0))
        worst = max(worst, float(np.max(np.abs(r["Vdot_residual"] - parts) / scale)))
    assert n_finite == 300
    assert n_projected >= 100  # of the 300 agent samples that project
    assert worst <= IDENTITY_TOL
    print(f"worst relative error of the residual attribution: {worst:.2e}")


def matched_loop(lib, vectors, rng, dt=1e-3, table=False, kind="design", ctrl=None):
    """The design closed loop with random arms, unknowns, unequal gains and cables, or with
    ``table`` the Table I values (the unknowns close to the initial estimates). ``kind``
    ``design_load_aware``: the load-aware references, for a random bar model; ``ctrl``
    replaces the controllers' parameter vectors."""
    ag = vectors["agents"]
    arms = ag["arm"] if table else per_agent(lib, "arm", [random_arm(rng) for _ in range(2)])
    load = vectors["load"] if table else vector(lib, "load", random_load(rng))
    params = {
        **ag,
        "arm": arms,
        "arm_nominal": arms,
        "load": load,
        "world": vectors["world"],
        "obstacle": vectors["obstacle"],
        "events": vectors["events"],
    }
    if not table:
        params["truth"] = per_agent(lib, "truth", [random_truth(rng) for _ in range(2)])
        params["ctrl"] = per_agent(lib, "ctrl", [random_gains(rng) for _ in range(2)])
    if ctrl is not None:
        params["ctrl"] = ctrl
    if kind == "design_load_aware":
        model = {"mass": rng.uniform(0.05, 0.4), "length": rng.uniform(1.6, 2.4)}
        model["radius"] = rng.uniform(0.005, 0.03)
        # no payload on the design model: the swing feedback's gains do not enter
        model.update(feedback_position=0.0, feedback_velocity=0.0, filter_omega=10.0)
        model.update(feedback_swing_rate=0.0, feedback_swing_washout=0.5)
        model["filter_damping"] = 0.8
        model.update(measurement_from_cables=0.0, measurement_delay=0.0)
        # tilt-aware references (the certificate must hold for them too), no swing feedback
        model.update(tilt_feedforward=1.0, swing_arm_share=0.0, correction_arm_share=0.0)
        model["cable_lead"] = rng.uniform(0.0, 1.0)  # any blend of the cables' lead
        model["swing_rate_measured_top"] = 0.0
        for i in (1, 2):
            model[f"cable_length_{i}"] = rng.uniform(0.4, 0.8)
            model[f"stiffness_{i}"] = rng.uniform(5e3, 3e4)
        params["load_aware"] = np.array([model[n] for n in lib.parameter_fields("load_aware")])
    # the load-aware references' velocity and acceleration follow the load's jerk and snap:
    # minimum-crackle segments, on which both are continuous
    profile = "minimum_crackle" if kind == "design_load_aware" else "minimum_jerk"
    traj = Waypoints(
        np.array([0.0, 4.0]), np.array([[0, 0, 1, 0, 0], [1.0, 0.5, 1.3, 0.3, 0.1]]), profile
    )
    loop = ClosedLoop(lib, kind, params, traj, dt)
    est = np.array([1.0, 3e-3, 3e-3, 4e-3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.08, 0.12, 0.1, 0.2])
    x0 = hover_state(
        lib,
        arms,
        load,
        traj,
        [np.array([0.0, -0.6, -0.3])] * 2,
        [0.0, 0.0],
        [est, est],
        offsets=[np.array([0.05, -0.05, 0.1]), np.array([-0.05, 0.05, -0.1])],
    )
    return loop, x0


def test_design_model_time_varying_wind_is_the_only_residual(lib, vectors, rng):
    """A changing wind makes V_dot - nominal = F~^T gamma^-1 F_dot / m, nothing else."""
    worst = 0.0
    for _ in range(200):
        x, load_ref, params = random_design_case(rng, lib, vectors)
        rate = rng.normal(size=(3, 2))
        r = design_record(
            lib, vectors, x, load_ref, params, wind=rng.normal(size=(3, 2)), wind_rate=rate
        )
        assert np.all(np.abs(r["residual_disturbance_rate"]) > 0)
        worst = max(
            worst,
            float(
                np.max(
                    np.abs(r["Vdot_residual"] - r["residual_disturbance_rate"])
                    / (np.abs(r["Vdot_nominal"]) + np.abs(r["Vdot_residual"]))
                )
            ),
        )
    assert worst <= IDENTITY_TOL


def test_matched_trajectory_with_load_aware_references(lib, vectors, rng):
    """The load-aware references (their rates from the payload's jerk, snap and crackle) on
    the design model, minimum-crackle waypoints: V_dot <= 1e-9 (1 + V) at every step, V
    non-increasing step to step and V_dot the nominal rate, as with (6) -- the Lyapunov
    argument holds for these references too. (On minimum-jerk waypoints V jumps at the
    last one, where the jerk and so the references' velocity jump: measured +1.2e-3; on
    minimum-snap ones, the snap and so their acceleration jumping, the RK4 step across it
    raised V by 2.6e-4.)"""
    loop, x0 = matched_loop(lib, vectors, rng, kind="design_load_aware")
    res = loop.run(x0, 5.0, record_every=1)
    assert not res.stopped_early
    v, v_dot = res.signals["V"], res.signals["Vdot"]
    assert np.all(v_dot <= 1e-9 * (1 + v))
    assert np.all(np.diff(v, axis=0) <= 1e-10 * (1 + v[:-1]))
    assert np.abs(v[-1] - v[0] - np.trapezoid(v_dot, dx=1e-3, axis=0)).max() <= 1e-5
    assert np.abs(v_dot - res.signals["Vdot_nominal"]).max() <= 1e-9 * (1 + np.abs(v_dot).max())


@pytest.mark.parametrize("table", [False, True], ids=["random", "table_I"])
def test_matched_trajectory_vdot_nonpositive_and_v_nonincreasing(lib, vectors, rng, table):
    """Along an integrated design-model trajectory: V_dot <= 1e-9 (1 + V) at every step.

    V_{k+1} - V_k <= 1e-10 (1 + V_k): RK4 at 1 kHz makes V non-increasing up to its local
    truncation error (measured below 1e-12 here).
    """
    loop, x0 = matched_loop(lib, vectors, rng, table=table)
    res = loop.run(x0, 5.0, record_every=1)
    assert not res.stopped_early
    v, v_dot = res.signals["V"], res.signals["Vdot"]
    assert v.shape == (5001, 2)
    assert np.all(v_dot <= 1e-9 * (1 + v))
    assert np.all(np.diff(v, axis=0) <= 1e-10 * (1 + v[:-1]))
    assert np.all(v[-1] < v[0] - 0.01)  # and it really decreases
    if table:  # near the estimates' values V is mostly tracking error: it falls by 10 %
        assert np.all(v[-1] < 0.9 * v[0])
    # V_dot is the rate of the V integrated here: the trapezoidal rule over 5000 steps of
    # 1 ms reproduces the change of V (its error, measured 3e-7, is bounded by 1e-5)
    assert np.abs(v[-1] - v[0] - np.trapezoid(v_dot, dx=1e-3, axis=0)).max() <= 1e-5
    # the design model has no residual: V_dot equals the nominal rate
    assert np.abs(v_dot - res.signals["Vdot_nominal"]).max() <= 1e-9 * (1 + np.abs(v_dot).max())


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        [
            'controller="load_aware"',
            'trajectory.profile="minimum_crackle"',
            "load_aware.feedback_velocity_per_s=1.0",
            "load_aware.feedback_swing_rate_per_s=2.0",
            "agents.common.projection.enabled=true",
            "agents.common.projection.link_mass_kg=[0.099, 0.2]",
        ],
        [
            'controller="load_aware"',
            'trajectory.profile="minimum_crackle"',
            "load_aware.feedback_velocity_per_s=1.0",
            "load_aware.feedback_swing_rate_per_s=2.0",
            'load_measurement.source="cables"',
            "load_measurement.delay_s=0.03",
            "load_measurement.direction_std_rad=0.004",
            "load_measurement.direction_rate_std_rad_s=0.02",
        ],
    ],
    ids=["paper", "load_aware_feedback_projection", "load_aware_cables_delay_noise"],
)
def test_swinging_plant_residual_accounting_identity(lib, overrides):
    """On the swinging plant, along 12 s of the paper scenario (the obstacle's approach, every
    step recorded), V_dot - nominal = lag + disturbance rate + arm coupling + projection to
    1e-9, with the paper's controller and with the load-aware references, their swing
    feedback and the projection acting (a link-mass box whose layer holds the estimate),
    and with the feedback reading noisy, late cable directions."""
    from pathlib import Path

    from runtime.analysis.flight import run_scenario
    from runtime.scenario import load_scenario

    path = Path(__file__).resolve().parent.parent / "scenarios" / "paper_swing.toml"
    sc = load_scenario(path, [*overrides, "simulation.record_every=1"])
    res, _ = run_scenario(sc, lib, 12.0)
    r = res.signals
    names = ("lag", "disturbance_rate", "arm_coupling", "projection")
    parts = sum(r[f"residual_{n}"] for n in names)
    scale = sum(np.abs(r[f"residual_{n}"]) for n in names) + np.abs(r["Vdot_nominal"])
    assert np.max(np.abs(r["Vdot_residual"] - parts) / scale) <= IDENTITY_TOL
    if "agents.common.projection.enabled=true" in overrides:
        assert r["residual_projection"].min() < 0
