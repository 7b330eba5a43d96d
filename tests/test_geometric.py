"""The geometric baseline (Lee-Sreenath cascade): its parts against what they must satisfy,
and its closed loop on the swinging plant."""

import json
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from runtime.analysis.flight import initial_state
from runtime.core.engine import ClosedLoop
from runtime.scenario import load_scenario, overrides_from_file
from symbolic import geometric as geo
from symbolic import load_aware as la
from symbolic.arm import ArmModel

ROOT = Path(__file__).resolve().parent.parent
SWING = ROOT / "scenarios" / "paper_swing.toml"
GEOMETRIC_GAINS = ROOT / "scenarios" / "gains" / "geometric.toml"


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


def test_direction_loop_sets_the_tension_and_the_cable_angular_acceleration(rng):
    """Lee-Sreenath-Kumar's thrust vector u, put into the constrained dynamics of a point-mass
    cable top on a rigid cable from an attachment point moving with a_att
    (m x'' = u - m g e3 + t q, |x_att - x| = l, solved here with NumPy for x'' and t): the
    tension is -q . T_d and the cable's angular acceleration w' = q x q'' is their closed loop
    -k_q e_q - k_w e_w - (q . w_d) q_d' - q^2 w_d' with e_q = q_d x q, e_w = w + q^2 w_d
    (100 random cases: directions, rates, desired motion, gains; 1e-9)."""
    g = 9.81
    for _ in range(100):
        mass, length = rng.uniform(0.9, 1.5), rng.uniform(0.4, 0.8)
        q = rng.normal(size=3) - [0, 0, 3]
        q /= np.linalg.norm(q)
        q_dot = np.cross(rng.normal(scale=0.5, size=3), q)  # tangent
        q_d = rng.normal(size=3) - [0, 0, 3]
        q_d /= np.linalg.norm(q_d)
        q_d_dot = np.cross(rng.normal(scale=0.4, size=3), q_d)
        # q_d'' of a unit vector: its normal part is -|q_d'|^2 q_d
        q_d_ddot = np.cross(rng.normal(scale=0.3, size=3), q_d) - (q_d_dot @ q_d_dot) * q_d
        force = -rng.uniform(0.3, 1.2) * q_d + rng.normal(scale=0.05, size=3)
        a_att = rng.normal(scale=0.5, size=3)
        k_q, k_w = rng.uniform(1.0, 9.0), rng.uniform(1.0, 6.0)
        u = np.array(
            ca.evalf(
                geo.direction_thrust(
                    ca.DM(q),
                    ca.DM(q_dot),
                    ca.DM(q_d),
                    ca.DM(q_d_dot),
                    ca.DM(q_d_ddot),
                    ca.DM(force),
                    ca.DM(a_att),
                    mass,
                    length,
                    k_q,
                    k_w,
                    g,
                )  # fmt: skip
            )
        ).ravel()
        # unknowns x'' (3) and t: m x'' - t q = u - m g e3 and q . x'' = q . a_att + l |q'|^2
        lhs = np.zeros((4, 4))
        lhs[:3, :3] = mass * np.eye(3)
        lhs[:3, 3] = -q
        lhs[3, :3] = q
        rhs = np.r_[u - mass * g * np.array([0, 0, 1]), q @ a_att + length * q_dot @ q_dot]
        sol = np.linalg.solve(lhs, rhs)
        accel, tension = sol[:3], sol[3]
        q_ddot = (a_att - accel) / length
        w, w_d = np.cross(q, q_dot), np.cross(q_d, q_d_dot)
        w_d_dot = np.cross(q_d, q_d_ddot)
        e_q = np.cross(q_d, q)
        e_w = w + np.cross(q, np.cross(q, w_d))
        want = -k_q * e_q - k_w * e_w - (q @ w_d) * q_d_dot - np.cross(q, np.cross(q, w_d_dot))
        assert abs(tension + q @ force) <= 1e-9 * (1 + abs(tension))
        # w' is normal to q: the loop's part normal to q
        assert np.allclose(np.cross(q, q_ddot), want - q * (q @ want), atol=1e-9)


def test_arm_inverse_kinematics_reaches_its_targets(rng):
    """The analytic inverse kinematics puts the forward kinematics (symbolic/arm.py) on the
    target to 1e-12 m for 200 reachable targets of an arm with unequal links and an
    off-centre mount, and returns the rest posture for the rest posture's end-effector."""
    arm = ArmModel(ca.DM([0.1, 0.12, 0.09]), ca.DM([0.4, 0.23, 0.17]), ca.DM([0.5, 0.4, 0.6]),
                   ca.DM([0.01, 0.012, 0.008] * 3), ca.DM([0.01, -0.02, -0.1]))  # fmt: skip
    from symbolic import arm as arm_mod

    t = ca.SX.sym("t", 3)
    ik = ca.Function("ik", [t], [geo.arm_inverse_kinematics(t, arm)])
    e = ca.SX.sym("e", 3)
    fk = ca.Function("fk", [e], [arm_mod.ee_position_body(e, arm)])
    rest = np.array([0.0, -0.6, -0.3])
    assert np.allclose(np.array(ik(fk(rest))).ravel(), rest, atol=1e-12)
    for _ in range(200):
        eta = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-1.2, 1.2), rng.uniform(-2.0, -0.2)])
        target = np.array(fk(eta)).ravel()
        got = np.array(fk(ik(target))).ravel()
        assert np.allclose(got, target, atol=1e-12)


def test_feedforward_rates_are_the_derivatives_of_the_directions(rng):
    """The desired cable directions' rates and the feedforward attitude's body rate from
    geometric.feedforward equal central differences along the 3x trajectory (h = 1e-5 s,
    five times in its legs; relative 1e-6), and each direction is the desired force's,
    reversed and normalised."""
    sc = load_scenario(ROOT / "scenarios" / "load_aware" / "paper_3x.toml")
    model = _bar(rng)
    ref = ca.SX.sym("ref", 30)
    out = geo.feedforward(ref, model, ca.DM([1.2, 1.3]), ca.DM([0.0, 0.1]), 9.81)
    keys = ("q", "q_dot", "q_ddot", "force", "rotation", "omega")
    f = ca.Function("ff", [ref], [ca.vec(out[i][k]) for i in range(2) for k in keys])
    h = 1e-5
    for t in rng.uniform(2.0, 18.0, 5):
        at = [np.array(v).ravel() for v in f(sc.trajectory.evaluate([t], derivatives=5)[0])]
        lo = [np.array(v).ravel() for v in f(sc.trajectory.evaluate([t - h], derivatives=5)[0])]
        hi = [np.array(v).ravel() for v in f(sc.trajectory.evaluate([t + h], derivatives=5)[0])]
        for i in range(2):
            q, q_dot, q_ddot, force, rot, omega = at[6 * i : 6 * i + 6]
            for low, high in ((0, 1), (1, 2)):
                fd = (hi[6 * i + low] - lo[6 * i + low]) / (2 * h)
                assert np.abs(fd - at[6 * i + high]).max() <= 1e-6 * (1 + np.abs(fd).max())
            assert np.allclose(q, -force / np.linalg.norm(force), atol=1e-14)
            r_lo, r_hi = (v[6 * i + 4].reshape(3, 3, order="F") for v in (lo, hi))
            r = rot.reshape(3, 3, order="F")
            skew = r.T @ (r_hi - r_lo) / (2 * h)  # R^T R' = [omega]x
            fd_omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
            assert np.abs(fd_omega - omega).max() <= 1e-6 * (1 + np.abs(omega).max())


def test_swing_is_damped_at_hover(lib):
    """A 0.1 m/s kick of the payload along the bar at hover: the baseline with its default
    gains damps the swing (4.4 rad/s pendulum) to a fifth of its first peak within 4 s
    (measured 0.012), at least twice as fast as the paper's controller under the same kick
    (measured 0.34): the loop, not only the plant, damps it. With its tuned gains
    (scenarios/gains/geometric.toml, tuned for tracking) it still damps faster than the
    paper's controller (measured 0.19)."""
    peaks = {}
    for name, overrides in (("geometric", ['controller="geometric"']),
                            ("tuned", overrides_from_file(GEOMETRIC_GAINS)),
                            ("paper", [])):  # fmt: skip
        sc = load_scenario(SWING, overrides)
        assert sc.controller == ("paper" if name == "paper" else "geometric")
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
        peaks[name] = (first, late)
    first, late = peaks["geometric"]
    assert first > 5e-3 and late < 0.2 * first, peaks
    assert late / first < 0.5 * peaks["paper"][1] / peaks["paper"][0], peaks
    first, late = peaks["tuned"]
    assert first > 5e-3 and late < 0.2 * first, peaks
    assert late / first < peaks["paper"][1] / peaks["paper"][0], peaks


def test_geometric_run_records_no_lyapunov_function(tmp_path):
    """The baseline (its tuned gains) flies 20 s of the paper's swinging scenario; its
    metrics say it has no Lyapunov function (no V in the results), and the summary says so;
    it tracks the load within 1 cm (measured 0.16 cm at most after 5 s)."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "runtime.simulate", "--scenario", str(SWING), "--out",
           str(out), "--no-plots", "--duration", "20"]  # fmt: skip
    for value in overrides_from_file(GEOMETRIC_GAINS):
        cmd += ["--set", value]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    # it completes, and fails the criterion: no obstacle avoidance, r is crossed (exit 3)
    assert res.returncode == 3, res.stderr
    assert "criterion: FAIL (min_obstacle_distance_m)" in res.stdout
    assert "no Lyapunov function" in res.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "completed" and m["lyapunov"] is None and m["controller"] == "geometric"
    r = np.load(out / "result.npz")
    assert "V" not in r and np.all(np.isfinite(r["state"]))
    assert m["load_position_error"]["after_settle"]["max_m"] < 0.01
