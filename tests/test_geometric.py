"""The geometric baseline (Lee-Sreenath cascade): its parts against what they must satisfy,
and its closed loop on the swinging plant."""

import json
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from runtime.engine import ClosedLoop
from runtime.scenario import load_scenario
from runtime.simulate import initial_state
from symbolic import geometric as geo
from symbolic import load_aware as la
from symbolic.arm import ArmModel

ROOT = Path(__file__).resolve().parent.parent
SWING = ROOT / "scenarios" / "paper_swing.toml"


def _gains(rng) -> geo.GeometricGains:
    """Unequal gains: every loop a different frequency."""
    return geo.GeometricGains(*[float(v) for v in rng.uniform(0.3, 3.0, 9)])


def _bar(rng):
    mass, length = rng.uniform(0.05, 0.4), rng.uniform(1.5, 2.5)
    return la.bar_model(mass, length, ca.DM([0.5, 0.7]), ca.DM([1e4, 2e4]), 0.02)


def test_attitude_error_is_sin_angle_times_axis(rng):
    """e_R = vee(R_d^T R - R^T R_d) / 2 is sin(theta) k for R = R_d exp(theta k) (SciPy's
    rotations, 200 random pairs, 1e-12)."""
    r, rd = ca.SX.sym("r", 3, 3), ca.SX.sym("rd", 3, 3)
    f = ca.Function("e_r", [r, rd], [geo.attitude_error(r, rd)])
    for _ in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-3.0, 3.0)
        r_d = Rotation.random(random_state=rng.integers(1 << 31))
        rot = r_d * Rotation.from_rotvec(angle * axis)
        e = np.array(f(rot.as_matrix(), r_d.as_matrix())).ravel()
        assert np.allclose(e, np.sin(angle) * axis, atol=1e-12)


def test_payload_wrench_at_zero_error_is_the_feedforward_and_feedback_scales(rng):
    """On its desired motion the cables' forces sum to m (a_d + g e3) and their moment is
    the bar's transverse R (J w_d' + w x J w) (la.payload_wrench: Newton-Euler); a position
    error adds -m w_h^2 e horizontally and -(m + sum m_i) w_v^2 e vertically (50 cases)."""
    g = 9.81
    for _ in range(50):
        model = _bar(rng)
        gains = _gains(rng)
        ref = rng.normal(scale=0.4, size=20)
        ref[3:5] = rng.uniform(-0.5, 0.5, 2)
        rot_d = np.array(ca.DM(la.bar_rotation(ref[3], ref[4])))
        a, r = ca.SX.sym("a", 2), ca.SX.sym("ra", 2)
        acc = ca.SX.sym("aa", 2)
        w_fun = ca.Function("w", [a, r, acc], list(la.bar_angular_motion(a, r, acc)))
        omega_d, omega_dot_d = (np.array(v).ravel() for v in w_fun(ref[3:5], ref[8:10], ref[13:15]))
        masses = rng.uniform(0.8, 1.6, 2)

        sym = [ca.SX.sym(n, *sh) for n, sh in
               (("p", (3, 1)), ("v", (3, 1)), ("R", (3, 3)), ("w", (3, 1)), ("ref", (20, 1)))]  # fmt: skip
        meas = geo.PayloadMeasurement(*sym[:4])
        out = geo.cable_forces(meas, sym[4], model, gains, g, ca.DM.zeros(3), ca.DM(masses))
        f_forces = ca.Function("forces", sym, [out["forces"]])

        def forces(p, v, rot, omega, f_forces=f_forces, ref=ref):
            return np.array(f_forces(p, v, rot, omega, ref))

        t = forces(ref[0:3], ref[5:8], rot_d, omega_d)
        m = float(model.mass)
        assert np.allclose(t.sum(axis=1), m * (ref[10:13] + [0, 0, g]), atol=1e-12)
        f_ref, m_ref = la.payload_wrench(model, ca.DM(rot_d), ca.DM(omega_d),
                                         ca.DM(omega_dot_d), ca.DM(ref[10:13]), g)  # fmt: skip
        arms = rot_d @ np.array(ca.DM(model.attach))
        moment = sum(np.cross(arms[:, i], t[:, i]) for i in range(2))
        axis = rot_d[:, 0]  # the bar's axis: the moment about it cannot be applied
        m_ref = np.array(ca.evalf(m_ref)).ravel()
        transverse = m_ref - axis * (axis @ m_ref)
        assert np.allclose(moment, transverse, atol=1e-10)
        e = rng.normal(scale=0.1, size=3)
        dt = forces(ref[0:3] + e, ref[5:8], rot_d, omega_d).sum(axis=1) - t.sum(axis=1)
        w_h, w_v = gains.payload_omega, gains.payload_vertical_omega
        moved = np.array([m, m, m + masses.sum()])
        assert np.allclose(dt, -moved * np.array([w_h, w_h, w_v]) ** 2 * e, atol=1e-12)


def test_vehicle_force_sets_the_tension_and_the_cable_acceleration(rng):
    """The thrust vector u of the cable-direction loop, put into the constrained dynamics of a
    point-mass vehicle on a rigid cable (m x'' = u - m g e3 - t n, |x - x_att| = l, solved
    here with NumPy for x'' and t): the tension is n^T T_i and the cable's tangential
    acceleration is the commanded -k_q (n - n_d) - k_w n' (100 random cases, 1e-9)."""
    g = 9.81
    arm = ArmModel(ca.DM([0.1, 0.12, 0.09]), ca.DM([0.4, 0.2, 0.25]), ca.DM([0.5, 0.4, 0.6]),
                   ca.DM([0.01, 0.012, 0.008] * 3), ca.DM([0.01, 0.0, -0.1]))  # fmt: skip
    for _ in range(100):
        gains = _gains(rng)
        uav_mass = rng.uniform(0.7, 1.2)
        mass = uav_mass + 0.31
        length = rng.uniform(0.4, 0.8)
        n = rng.normal(size=3) + [0, 0, 3]
        n /= np.linalg.norm(n)
        n_dot = np.cross(rng.normal(scale=0.5, size=3), n)  # tangent
        force = rng.normal(scale=0.2, size=3) + [0, 0, 0.6]
        a_att = rng.normal(scale=0.5, size=3)
        q = np.concatenate([rng.normal(size=3), rng.uniform(-0.2, 0.2, 3), [0.0, -0.6, -0.3]])
        out = geo.agent_controller(
            ca.DM(q), ca.DM(rng.normal(size=9)), ca.DM(np.r_[np.zeros(24), 0.1, 0.1, 0.1, 0.5]),
            ca.DM(length * n), ca.DM(length * n_dot), ca.DM(np.zeros(3)), ca.DM(force),
            ca.DM(a_att), uav_mass, ca.DM([3e-3, 3e-3, 5e-3]), arm,
            ca.DM([0.0, 0.0, -0.6, -0.3]), (1.0, 1.0, ca.DM.ones(4)), gains, g,
            ca.DM(np.zeros(3)),
        )  # fmt: skip
        u = np.array(ca.evalf(out["u"])).ravel()
        # unknowns x'' (3) and t: m x'' + t n = u - m g e3 and n . x'' = n . a_att - l |n'|^2
        lhs = np.zeros((4, 4))
        lhs[:3, :3] = mass * np.eye(3)
        lhs[:3, 3] = n
        lhs[3, :3] = n
        rhs = np.r_[u - mass * g * np.array([0, 0, 1]), n @ a_att - length * n_dot @ n_dot]
        sol = np.linalg.solve(lhs, rhs)
        accel, tension = sol[:3], sol[3]
        n_ddot = (accel - a_att) / length
        wq, zq = gains.cable_omega, gains.cable_damping
        n_d = force / np.linalg.norm(force)
        commanded = -(wq**2) * (n - n_d) - 2 * zq * wq * n_dot
        tangent = np.eye(3) - np.outer(n, n)
        assert abs(tension - n @ force) <= 1e-9 * (1 + abs(tension))
        assert np.allclose(tangent @ n_ddot, tangent @ commanded, atol=1e-9)


def test_swing_is_damped_at_hover(lib):
    """A 0.1 m/s kick of the payload along the bar at hover: the cable loops damp the swing
    (4.4 rad/s pendulum) to a fifth of its first peak within 4 s (measured 0.12), at least
    twice as fast as the paper's controller under the same kick (measured 0.34): the loop,
    not only the plant, damps it."""
    peaks = {}
    for controller in ("geometric", "paper"):
        sc = load_scenario(SWING, [f'controller="{controller}"'])
        params = sc.param_arrays(lib.parameter_fields)
        loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s,
                          [a.wind for a in sc.agents], False)  # fmt: skip
        x0 = initial_state(sc, lib, params)
        names = lib.manifest["state"]["agent"]
        x0[2 * len(names) + 3] = 0.1  # payload velocity, x: along the bar
        res = loop.run(x0, 4.9, 10)
        swing = np.abs(res.signals["swing"][:, 0])
        first = swing[res.t < 1.0].max()
        late = swing[res.t > 4.0].max()
        peaks[controller] = (first, late)
    first, late = peaks["geometric"]
    assert first > 5e-3 and late < 0.2 * first, peaks
    assert late / first < 0.5 * peaks["paper"][1] / peaks["paper"][0], peaks


def test_geometric_run_records_no_lyapunov_function(tmp_path):
    """The baseline flies the paper's swinging scenario to the end; its metrics say it has no
    Lyapunov function (no V in the results), and the summary says so."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "runtime.simulate", "--scenario", str(SWING), "--out",
           str(out), "--no-plots", "--set", 'controller="geometric"', "--duration", "20"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    # it completes, and fails the criterion: no obstacle avoidance, r is crossed (exit 3)
    assert res.returncode == 3, res.stderr
    assert "criterion: FAIL (min_obstacle_distance_m)" in res.stdout
    assert "no Lyapunov function" in res.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "completed" and m["lyapunov"] is None and m["controller"] == "geometric"
    r = np.load(out / "result.npz")
    assert "V" not in r and np.all(np.isfinite(r["state"]))
    assert m["load_position_error"]["after_settle"]["max_m"] < 0.5
