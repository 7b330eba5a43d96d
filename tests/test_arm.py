"""The arm (5): kinematics, Jacobians, M, C, G and energy, against independent references."""

import numpy as np

from runtime.params import ArmParams
from tests.reference import arm_points, central_difference

JAC_TOL = 1e-6  # central differences with h = 1e-6
SKEW_TOL = 1e-12


def random_eta(rng):
    return rng.uniform(-np.pi, np.pi, 3)


def test_forward_kinematics_matches_numpy(lib, vectors, rng):
    p = ArmParams()
    f = lib.function("arm_kinematics")
    for _ in range(100):
        eta = random_eta(rng)
        out = f(eta=eta, arm=vectors["arm"])
        joints, coms = arm_points(eta, p.link_length_m, p.com_fraction, p.mount_m)
        assert np.abs(out["ee"] - joints[3]).max() <= 1e-12
        for k in range(3):
            assert np.abs(out[f"com_{k + 1}"] - coms[k]).max() <= 1e-12


def test_zero_pose_hangs_straight_down(lib, vectors):
    out = lib.function("arm_kinematics")(eta=np.zeros(3), arm=vectors["arm"])
    assert np.allclose(out["ee"], [0, 0, -0.1 - 0.8], atol=1e-15)


def test_arm_jacobians_match_finite_differences(lib, vectors, rng):
    f = lib.function("arm_kinematics")
    for _ in range(20):
        eta = random_eta(rng)
        out = f(eta=eta, arm=vectors["arm"])
        for key in ("ee", "com_1", "com_2", "com_3"):
            fd = central_difference(lambda e, k=key: f(eta=e, arm=vectors["arm"])[k], eta)
            assert np.abs(out[f"{key}_jacobian"] - fd).max() <= JAC_TOL


def test_mass_matrix_spd_and_mdot_minus_2c_skew(lib, vectors, rng):
    f = lib.function("arm_dynamics")
    g_body = np.array([0.0, 0.0, 9.81])
    worst = 0.0
    for _ in range(500):
        eta, eta_dot = random_eta(rng), rng.normal(scale=2.0, size=3)
        out = f(eta=eta, eta_dot=eta_dot, arm=vectors["arm"], gravity_body=g_body)
        m = out["M"]
        assert np.abs(m - m.T).max() <= 1e-15
        assert np.linalg.eigvalsh(m).min() > 0
        n = out["M_dot"] - 2 * out["C"]
        worst = max(worst, np.abs(n + n.T).max())
    assert worst <= SKEW_TOL


def test_mdot_matches_finite_difference(lib, vectors, rng):
    f = lib.function("arm_dynamics")
    g_body = np.array([0.0, 0.0, 9.81])
    h = 1e-6
    for _ in range(20):
        eta, eta_dot = random_eta(rng), rng.normal(size=3)
        kw = {"eta_dot": eta_dot, "arm": vectors["arm"], "gravity_body": g_body}
        fd = (f(eta=eta + h * eta_dot, **kw)["M"] - f(eta=eta - h * eta_dot, **kw)["M"]) / (2 * h)
        assert np.abs(f(eta=eta, **kw)["M_dot"] - fd).max() <= JAC_TOL


def test_gravity_is_gradient_of_independent_potential(lib, vectors, rng):
    p = ArmParams()
    f = lib.function("arm_dynamics")
    g_body = np.array([0.3, -0.2, 9.7])

    def potential(eta):
        _, coms = arm_points(eta, p.link_length_m, p.com_fraction, p.mount_m)
        return np.array([sum(m * g_body @ c for m, c in zip(p.link_mass_kg, coms, strict=False))])

    for _ in range(20):
        eta = random_eta(rng)
        out = f(eta=eta, eta_dot=np.zeros(3), arm=vectors["arm"], gravity_body=g_body)
        assert np.abs(out["G"] - central_difference(potential, eta).ravel()).max() <= JAC_TOL
        assert abs(out["potential_energy"] - potential(eta)[0]) <= 1e-12


def test_unforced_arm_conserves_energy(lib, vectors):
    """RK4 (dt = 1e-4 s, 2 s) of the frictionless arm on a fixed base, tau = 0."""
    acc = lib.function("arm_joint_acceleration")
    dyn = lib.function("arm_dynamics")
    g_body = np.array([0.0, 0.0, 9.81])
    kw = {
        "tau": np.zeros(3),
        "force_ee_body": np.zeros(3),
        "arm": vectors["arm"],
        "gravity_body": g_body,
    }

    def rhs(x):
        return np.concatenate([x[3:], acc(eta=x[:3], eta_dot=x[3:], **kw)["eta_ddot"]])

    def energy(x):
        out = dyn(eta=x[:3], eta_dot=x[3:], arm=vectors["arm"], gravity_body=g_body)
        return out["kinetic_energy"][0] + out["potential_energy"][0]

    x = np.array([0.3, 1.0, -0.7, 0.5, -1.0, 2.0])
    e0 = energy(x)
    dt = 1e-4
    drift = 0.0
    for _ in range(20000):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * dt * k1)
        k3 = rhs(x + 0.5 * dt * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(energy(x) - e0))
    assert drift <= 1e-9 * (1 + abs(e0))


def test_newton_euler_torque_is_a_skew_factorisation_of_5(lib, vectors, rng):
    """The Slotine-Li model term: same M, same Coriolis vector, M_dot - 2 C_ne skew.

    References: ``arm_dynamics`` (Christoffel C, G as a gradient) and the end-effector
    Jacobian of ``arm_kinematics``; the Newton-Euler form shares no code with them.
    """
    ne, dyn, kin = (
        lib.function(n) for n in ("arm_reference_torque", "arm_dynamics", "arm_kinematics")
    )
    worst = {"tau": 0.0, "M": 0.0, "skew": 0.0}
    for _ in range(300):
        eta, eta_dot, eta_ddot = random_eta(rng), rng.normal(scale=2, size=3), rng.normal(size=3)
        g_body, f_ee = rng.normal(scale=5, size=3), rng.normal(size=3)
        d = dyn(eta=eta, eta_dot=eta_dot, arm=vectors["arm"], gravity_body=g_body)
        j_ee = kin(eta=eta, arm=vectors["arm"])["ee_jacobian"]
        # with the reference equal to the motion it is the torque (5) needs
        out = ne(
            eta=eta,
            eta_dot=eta_dot,
            eta_dot_ref=eta_dot,
            eta_ddot_ref=eta_ddot,
            arm=vectors["arm"],
            gravity_body=g_body,
            force_ee_body=f_ee,
        )
        want = d["M"] @ eta_ddot + d["C"] @ eta_dot + d["G"] - j_ee.T @ f_ee
        worst["tau"] = max(worst["tau"], np.abs(out["tau"] - want).max() / (1 + np.abs(want).max()))
        worst["M"] = max(worst["M"], np.abs(out["M"] - d["M"]).max())
        n = d["M_dot"] - 2 * out["C"]
        worst["skew"] = max(worst["skew"], np.abs(n + n.T).max())
        # C_ne differs from the Christoffel C only by a part that annihilates eta_dot
        assert np.abs((out["C"] - d["C"]) @ eta_dot).max() <= 1e-12
    assert worst["tau"] <= 1e-13
    assert worst["M"] <= 1e-14
    assert worst["skew"] <= SKEW_TOL
