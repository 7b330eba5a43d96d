"""Physical balance of the paper closed loop: who carries what, who pulls whom, and where.

On seeded random vehicles (anisotropic inertias, centres of mass off mid-link, unequal links,
a mount off the axes) carrying a random bar on cables of unequal lengths:

* at hover each thrust equals the weight its vehicle carries (body, arm, half the bar);
* after the load-mass step it rises by half the added weight;
* each end-effector is pulled towards its cable's attachment on the bar, never pushed;
* the closed-loop right-hand side is the multibody (Lagrangian form, an independent
  derivation) driven by the controller and pulled at the end-effector by its own cable.
"""

import numpy as np
import pytest

from runtime.analysis.flight import run_scenario
from runtime.core.library import Library
from runtime.scenario import PayloadTable, load_scenario
from tests.random_model import per_agent, random_arm, random_gains, random_load, random_uav, vector
from tests.reference import ArmPoE, rotation

G = 9.81
SCENARIO = "scenarios/paper.toml"
#: Steady hover: thrust within this of the weight carried [N] (measured: below 3e-6 N).
THRUST_TOL_N = 1e-4


def toml(value) -> str:
    """A number or (nested) sequence as a TOML value."""
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml(v) for v in value) + "]"
    return repr(float(value))


def physical_overrides(uavs, arms, load) -> list[str]:
    """``--set`` lines giving each agent its vehicle and arm, and the scenario its bar; the
    initial estimates start at the nominal values (as in the paper scenario)."""
    out = [
        f"load.mass_kg={load.mass_kg}",
        f"load.length_m={load.length_m}",
        f"load.cable_length_m={toml(load.cable_length_m)}",
    ]
    for i, (uav, arm) in enumerate(zip(uavs, arms, strict=True), start=1):
        p = f"agents.{i}."
        out += [f"{p}uav.mass_kg={uav.mass_kg}", f"{p}uav.inertia_kg_m2={toml(uav.inertia_kg_m2)}"]
        for key in (
            "link_mass_kg",
            "link_length_m",
            "com_fraction",
            "link_inertia_kg_m2",
            "mount_m",
        ):
            out.append(f"{p}arm.{key}={toml(getattr(arm, key))}")
        share = load.mass_kg * G / 2
        out += [
            f"{p}initial.m_hat_kg={uav.mass_kg + sum(arm.link_mass_kg)}",
            f"{p}initial.force_hat_n=[0.0, 0.0, {-share}]",
            f"{p}initial.link_mass_hat_kg={toml(arm.link_mass_kg)}",
            f"{p}initial.tip_load_hat_n={share}",
        ]
    return out


@pytest.fixture(scope="module", params=["paper", "swing"])
def hover(request):
    """50 s hovering a random bar (tilted 0.3 rad in yaw, 0.1 in pitch), its mass doubled at
    25 s, on the quasi-static load or swinging on its cables. Returns the run, the
    parameters it was drawn with and the plant."""
    rng = np.random.default_rng(20261215)
    uavs, arms, load = (
        [random_uav(rng) for _ in range(2)],
        [random_arm(rng) for _ in range(2)],
        random_load(rng),
    )
    pose = [0.0, 0.0, 1.0, 0.3, 0.1]
    overrides = [
        "trajectory.times_s=[0.0, 50.0]",
        f"trajectory.poses=[{toml(pose)}, {toml(pose)}]",
        "simulation.duration_s=50.0",
        "events.load_mass_step_time_s=25.0",
        f"events.load_mass_after_kg={2 * load.mass_kg}",
        *physical_overrides(uavs, arms, load),
        f'plant="{request.param}"',
    ]
    sc = load_scenario(SCENARIO, overrides)
    res, _ = run_scenario(sc, Library())
    assert not res.stopped_early
    return res, uavs, arms, load, request.param


@pytest.mark.parametrize(
    "window, mass_factor",
    [((20.0, 25.0), 1.0), ((45.0, 50.0), 2.0)],
    ids=["before_step", "after_step"],
)
def test_hover_thrust_carries_body_arm_and_half_the_bar(hover, window, mass_factor):
    """F_i = (m_uav + sum m_k + m_L / 2) g at rest, on either plant: the thrust is the only
    upward force, the cable pulls down with half the bar's weight (a bar with its centre of mass mid-way between
    its two attachment points, on vertical cables). After the step: half the added weight more."""
    res, uavs, arms, load, plant = hover
    t, s = res.t, res.signals
    during = (t >= window[0]) & (t < window[1])
    m_load = mass_factor * load.mass_kg
    for i in range(2):
        carried = (uavs[i].mass_kg + sum(arms[i].link_mass_kg) + m_load / 2) * G
        thrust, tension_z = s["thrust"][during, i], s["tension"][during, i, 2]
        if plant == "paper":
            assert np.abs(thrust - carried).max() <= THRUST_TOL_N
            # and the cable's share is half the bar, whatever the cables' lengths
            assert np.abs(tension_z - m_load * G / 2).max() <= 1e-12
        else:
            # the bar still swings by 0.1 mm (its pendulum modes are damped only through the
            # agents), so the balance holds on average over the window (measured 9e-6 N)
            # and within 1e-3 N at every sample (measured 3.7e-4 N)
            assert abs(thrust.mean() - carried) <= THRUST_TOL_N
            assert np.abs(thrust - carried).max() <= 1e-3
            assert abs(tension_z.mean() - m_load * G / 2) <= THRUST_TOL_N
    # the step itself: each thrust rises by half the added weight
    before = s["thrust"][(t >= 20.0) & (t < 25.0)].mean(axis=0)
    after = s["thrust"][(t >= 45.0) & (t < 50.0)].mean(axis=0)
    assert np.abs(after - before - load.mass_kg * G / 2).max() <= 2 * THRUST_TOL_N


def attachment_points(signals, load):
    """The bar's two ends from the recorded pose: ``centre -+ L/2 d(alpha, beta)``."""
    alpha, beta = signals["load_att"][:, 0], signals["load_att"][:, 1]
    d = np.stack([np.cos(beta) * np.cos(alpha), np.cos(beta) * np.sin(alpha), np.sin(beta)], axis=1)
    half = 0.5 * load.length_m * d
    return [signals["load_pos"] - half, signals["load_pos"] + half]


def assert_cables_pull(signals, load, length_tol, stiffness=None):
    """Every recorded cable force on an end-effector points along its cable, to the bar, and
    each cable spans its length to within ``length_tol`` [m]; with ``stiffness`` [N/m] its
    length stretched by Hooke's law, ``L + |T| / k``."""
    attach = attachment_points(signals, load)
    for i in range(2):
        f = signals["cable_force_ee"][:, i]
        to_bar = attach[i] - signals["ee_pos"][:, i]
        cos = np.sum(f * to_bar, axis=1) / (
            np.linalg.norm(f, axis=1) * np.linalg.norm(to_bar, axis=1)
        )
        assert np.all(cos >= 1 - 1e-9), cos.min()
        length = load.cable_length_m[i]
        if stiffness is not None:
            length = length + np.linalg.norm(f, axis=1) / stiffness
        assert np.abs(np.linalg.norm(to_bar, axis=1) - length).max() <= length_tol


def test_cables_pull_the_end_effectors_towards_the_bar(hover):
    """At hover the cables hang vertically: their length holds to 1e-4 m (measured 2e-6 m on
    the quasi-static plant; the swinging plant's cables, up to 0.26 mm longer, stretch as
    Hooke's law says at the default 1.5e4 N/m)."""
    res, _, _, load, plant = hover
    stiffness = PayloadTable().stiffness_n_m if plant == "swing" else None
    assert_cables_pull(res.signals, load, length_tol=1e-4, stiffness=stiffness)


def _random_paper_state(rng, load, uavs, arms) -> np.ndarray:
    """Two agents near the bar's ends, moving, with estimates near their true values."""
    x = np.zeros(92)
    for i, side in ((0, -0.5), (1, 0.5)):
        o = 46 * i
        x[o : o + 3] = [side * load.length_m + rng.normal(scale=0.05), rng.normal(scale=0.05), 2.0]
        x[o + 3 : o + 6] = rng.uniform(-0.2, 0.2, 3)
        x[o + 6 : o + 9] = [0.0, -0.6, -0.3] + rng.normal(scale=0.1, size=3)
        x[o + 9 : o + 18] = rng.normal(scale=0.3, size=9)
        x[o + 18 : o + 25] = x[[o, o + 1, o + 2, o + 5, o + 6, o + 7, o + 8]] + rng.normal(
            scale=0.05, size=7
        )
        x[o + 29 : o + 33] = [uavs[i].mass_kg + sum(arms[i].link_mass_kg), *uavs[i].inertia_kg_m2]
        x[o + 42 : o + 46] = [*arms[i].link_mass_kg, load.mass_kg * G / 2]
    return x


def test_closed_loop_is_the_multibody_pulled_by_its_cable(lib, vectors, rng):
    """``paper_rhs`` per agent: q_ddot equals the Euler-angle Lagrangian (not the Hamel form the
    loop uses) under the controller's commands, the agent's wind, and a force at the
    end-effector of magnitude m_L g / 2 vertically, pointing from the end-effector to its
    attachment point; the controller state moves at the controller's rate."""
    rhs = lib.function("paper_rhs")
    dyn = lib.function("aerial_manipulator_dynamics")
    ctl = lib.function("agent_controller")
    refs_f = lib.function("ee_desired_trajectory")
    back = lib.function("load_from_ee")
    worst = 0.0
    for _ in range(20):
        uavs, arms, load = (
            [random_uav(rng) for _ in range(2)],
            [random_arm(rng) for _ in range(2)],
            random_load(rng),
        )
        p = {
            "uav": per_agent(lib, "uav", uavs),
            "arm": per_agent(lib, "arm", arms),
            "arm_nominal": per_agent(lib, "arm", [random_arm(rng) for _ in range(2)]),
            "ctrl": per_agent(lib, "ctrl", [random_gains(rng) for _ in range(2)]),
            "load": vector(lib, "load", load),
            "limits": vectors["agents"]["limits"],
            "world": vectors["world"],
            "obstacle": vectors["obstacle"],
        }
        x = _random_paper_state(rng, load, uavs, arms)
        load_ref = np.concatenate([[0.0, 0.0, 1.5, 0.1, 0.05], rng.normal(scale=0.1, size=15)])
        wind, noise = rng.normal(scale=0.3, size=(3, 2)), rng.normal(scale=0.01, size=(9, 2))
        x_dot = rhs(x=x, load_ref=load_ref, wind=wind, noise=noise, **p)["x_dot"]
        refs = refs_f(load_ref=load_ref, load=p["load"])
        ee = []
        for i in range(2):
            q = x[46 * i : 46 * i + 9]
            ee.append(q[:3] + rotation(q[3:6]) @ ArmPoE(arms[i]).points(q[6:])[0][3])
        ends = back(ee_1=ee[0], ee_2=ee[1], load=p["load"], world=vectors["world"])
        for i in range(2):
            o = 46 * i
            q, q_dot, xc = x[o : o + 9], x[o + 9 : o + 18], x[o + 18 : o + 46]
            c = ctl(
                q=q + noise[:, i], q_dot=q_dot, xc=xc,
                p_d=refs[f"p_{i + 1}"], v_d=refs[f"v_{i + 1}"], a_d=refs[f"a_{i + 1}"],
                arm_nominal=p["arm_nominal"][:, i], ctrl=p["ctrl"][:, i],
                obstacle=vectors["obstacle"], world=vectors["world"],
            )  # fmt: skip
            to_bar = ends[f"attach_{i + 1}"] - ee[i]
            pull = load.mass_kg * G / 2 * to_bar / -to_bar[2]
            lim = vectors["agents"]["limits"][:, i]
            want = dyn(
                q=q, q_dot=q_dot,
                thrust=np.clip(c["thrust"], 0, lim[0]),
                torque=np.clip(c["torque"], -lim[1:4], lim[1:4]),
                joint_torque=np.clip(c["joint_torque"], -lim[4:7], lim[4:7]),
                force_ee=pull, force_uav=wind[:, i],
                uav=p["uav"][:, i], arm=p["arm"][:, i], world=vectors["world"],
            )["q_ddot"]  # fmt: skip
            assert np.array_equal(x_dot[o : o + 9], q_dot)
            worst = max(
                worst, np.abs(x_dot[o + 9 : o + 18] - want).max() / (1 + np.abs(want).max())
            )
            assert np.abs(x_dot[o + 18 : o + 46] - c["xc_dot"]).max() <= 1e-12 * (
                1 + np.abs(c["xc_dot"]).max()
            )
    assert worst <= 1e-10


def test_joint_limit_task_engages_in_the_closed_loop(lib):
    """The paper loop with agent 1's eta3 starting 0.05 rad inside its upper margin (limit
    -0.25 rad, margin 0.2 rad), where its rest posture also is: the task engages and the joint
    moves away from the limit; without the task it stays by the limit."""
    base = [
        "agents.1.controller.joint_upper_rad=[3.0, 1.5, -0.25]",
        "agents.1.controller.rest_eta_rad=[0.0, -0.6, -0.3]",
        "agents.1.initial.eta_rad=[0.0, -0.6, -0.3]",
    ]
    runs = {}
    for gain in (2.0, 0.0):
        sc = load_scenario(SCENARIO, [*base, f"agents.1.controller.joint_gain={gain}"])
        res, _ = run_scenario(sc, lib, duration=8.0)
        assert not res.stopped_early
        runs[gain] = res.signals
    s = runs[2.0]
    assert s["joint_activation"][0, 0, 2] > 0.4  # engaged from the first sample
    eta3 = s["eta"][:, 0, 2]
    assert eta3.max() <= -0.3 + 1e-3  # never towards the limit (beyond joint tracking error)
    assert eta3[-1] <= -0.37  # and 0.12 rad clear of it by 8 s (measured -0.40)
    assert np.abs(runs[0.0]["eta"][:, 0, 2] + 0.3).max() <= 0.02  # without the task: it stays
