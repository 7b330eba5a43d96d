"""The arm (5): kinematics, Jacobians, M, C, G and energy, against independent references.

Every test draws seeded random arms (``tests.random_model``: unequal links, centres of mass
off mid-link, anisotropic link inertias, a mount off the axes). The geometry reference is a
product of exponentials (``tests.reference.ArmPoE``), not a mirror of ``symbolic/arm.py``.
"""

import numpy as np
import pytest

from tests.random_model import random_arm, vector
from tests.reference import ArmPoE, central_difference, exp_rotation

JAC_TOL = 1e-6  # central differences with h = 1e-6
GEOMETRY_TOL = 1e-12  # two exact computations of the same point / matrix
SKEW_TOL = 1e-12


def random_eta(rng):
    return rng.uniform(-np.pi, np.pi, 3)


@pytest.fixture
def arms(lib, rng):
    """Five random arms: ``(ArmParams, packed vector, ArmPoE)``."""
    out = []
    for _ in range(5):
        a = random_arm(rng)
        out.append((a, vector(lib, "arm", a), ArmPoE(a)))
    return out


def test_forward_kinematics_matches_product_of_exponentials(lib, arms, rng):
    f = lib.function("arm_kinematics")
    for _, v, poe in arms:
        for _ in range(40):
            eta = random_eta(rng)
            out = f(eta=eta, arm=v)
            joints, coms = poe.points(eta)
            assert np.abs(out["ee"] - joints[3]).max() <= GEOMETRY_TOL
            for k in range(3):
                assert np.abs(out[f"com_{k + 1}"] - coms[k]).max() <= GEOMETRY_TOL


def test_documented_poses_by_hand(lib, arms):
    """The docstring's geometry at poses worked out by hand (no rotation code at all)."""
    f = lib.function("arm_kinematics")
    for a, v, _ in arms:
        m, (l1, l2, l3), fr = np.array(a.mount_m), a.link_length_m, a.com_fraction
        # eta = 0: every link hangs straight down from the mount
        out = f(eta=np.zeros(3), arm=v)
        assert np.abs(out["ee"] - (m - [0, 0, l1 + l2 + l3])).max() <= GEOMETRY_TOL
        assert np.abs(out["com_1"] - (m - [0, 0, fr[0] * l1])).max() <= GEOMETRY_TOL
        # eta2 = +pi/2: links 2 and 3 swing towards -x
        out = f(eta=np.array([0.0, np.pi / 2, 0.0]), arm=v)
        assert np.abs(out["ee"] - (m + [-(l2 + l3), 0, -l1])).max() <= GEOMETRY_TOL
        assert np.abs(out["com_3"] - (m + [-(l2 + fr[2] * l3), 0, -l1])).max() <= GEOMETRY_TOL
        # then eta1 = +pi/2 turns that about z: -x becomes -y
        out = f(eta=np.array([np.pi / 2, np.pi / 2, 0.0]), arm=v)
        assert np.abs(out["ee"] - (m + [0, -(l2 + l3), -l1])).max() <= GEOMETRY_TOL
        # eta3 = -pi/2 with eta2 = 0: link 3 alone points along +x
        out = f(eta=np.array([0.0, 0.0, -np.pi / 2]), arm=v)
        assert np.abs(out["ee"] - (m + [l3, 0, -(l1 + l2)])).max() <= GEOMETRY_TOL


def test_arm_jacobians_are_the_geometric_jacobians(lib, arms, rng):
    """Generated Jacobians = ``w_j x (p - q_j)`` of the moved joint axes; and = differences."""
    f = lib.function("arm_kinematics")
    for _, v, poe in arms:
        for _ in range(10):
            eta = random_eta(rng)
            out = f(eta=eta, arm=v)
            joints, coms = poe.points(eta)
            want = {"ee": poe.jacobian(eta, joints[3], 2)}
            want.update({f"com_{k + 1}": poe.jacobian(eta, coms[k], k) for k in range(3)})
            for key, jac in want.items():
                assert np.abs(out[f"{key}_jacobian"] - jac).max() <= GEOMETRY_TOL, key
                fd = central_difference(lambda e, k=key, v=v: f(eta=e, arm=v)[k], eta)
                assert np.abs(out[f"{key}_jacobian"] - fd).max() <= JAC_TOL, key


def test_mass_matrix_matches_independent_links(lib, arms, rng):
    """M(eta) = sum m Jv^T Jv + Jw^T R I R^T Jw from the product-of-exponentials geometry:
    catches a link inertia left unrotated, a centre of mass from the wrong end, a wrong axis."""
    f = lib.function("arm_dynamics")
    ne = lib.function("arm_reference_torque")
    for _, v, poe in arms:
        for _ in range(20):
            eta = random_eta(rng)
            kw = {"eta_dot": np.zeros(3), "arm": v, "gravity_body": np.zeros(3)}
            want = poe.mass_matrix(eta)
            assert np.abs(f(eta=eta, **kw)["M"] - want).max() <= GEOMETRY_TOL
            m_ne = ne(
                eta=eta,
                eta_dot_ref=np.zeros(3),
                eta_ddot_ref=np.zeros(3),
                force_ee_body=np.zeros(3),
                **kw,
            )["M"]
            assert np.abs(m_ne - want).max() <= GEOMETRY_TOL


def test_kinetic_energy_from_link_velocities(lib, arms, rng):
    """T = sum 1/2 m |v_c|^2 + 1/2 w^T I w with v_c and w from differences of the independent
    positions and rotations along the motion (w from R_dot R^T)."""
    f = lib.function("arm_dynamics")
    h = 1e-6
    for a, v, poe in arms:
        for _ in range(10):
            eta, eta_dot = random_eta(rng), rng.normal(scale=2.0, size=3)
            want = 0.0
            for k in range(3):
                c_p = poe.points(eta + h * eta_dot)[1][k]
                c_m = poe.points(eta - h * eta_dot)[1][k]
                vel = (c_p - c_m) / (2 * h)
                rot = poe.link_rotation(eta, k)
                r_dot = (
                    poe.link_rotation(eta + h * eta_dot, k)
                    - poe.link_rotation(eta - h * eta_dot, k)
                ) / (2 * h)
                w_hat = r_dot @ rot.T
                w = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
                inertia = rot @ np.diag(a.link_inertia_kg_m2[k]) @ rot.T
                want += 0.5 * a.link_mass_kg[k] * vel @ vel + 0.5 * w @ inertia @ w
            out = f(eta=eta, eta_dot=eta_dot, arm=v, gravity_body=np.zeros(3))
            assert abs(out["kinetic_energy"][0] - want) <= 1e-8 * (1 + want)


def test_mass_matrix_spd_and_mdot_minus_2c_skew(lib, arms, rng):
    f = lib.function("arm_dynamics")
    worst = 0.0
    for _, v, _ in arms:
        for _ in range(100):
            eta, eta_dot = random_eta(rng), rng.normal(scale=2.0, size=3)
            g_body = rng.normal(scale=5.0, size=3)
            out = f(eta=eta, eta_dot=eta_dot, arm=v, gravity_body=g_body)
            m = out["M"]
            assert np.abs(m - m.T).max() <= 1e-15
            assert np.linalg.eigvalsh(m).min() > 0
            n = out["M_dot"] - 2 * out["C"]
            worst = max(worst, np.abs(n + n.T).max())
    assert worst <= SKEW_TOL


def test_mdot_matches_finite_difference(lib, arms, rng):
    f = lib.function("arm_dynamics")
    h = 1e-6
    for _, v, _ in arms:
        for _ in range(5):
            eta, eta_dot = random_eta(rng), rng.normal(size=3)
            kw = {"eta_dot": eta_dot, "arm": v, "gravity_body": np.zeros(3)}
            fd = (f(eta=eta + h * eta_dot, **kw)["M"] - f(eta=eta - h * eta_dot, **kw)["M"]) / (
                2 * h
            )
            assert np.abs(f(eta=eta, **kw)["M_dot"] - fd).max() <= JAC_TOL


def test_gravity_is_gradient_of_independent_potential(lib, arms, rng):
    f = lib.function("arm_dynamics")
    for a, v, poe in arms:
        g_body = rng.normal(scale=5.0, size=3)

        def potential(eta, a=a, poe=poe, g_body=g_body):
            coms = poe.points(eta)[1]
            return np.array(
                [sum(m * g_body @ c for m, c in zip(a.link_mass_kg, coms, strict=True))]
            )

        for _ in range(5):
            eta = random_eta(rng)
            out = f(eta=eta, eta_dot=np.zeros(3), arm=v, gravity_body=g_body)
            assert np.abs(out["G"] - central_difference(potential, eta).ravel()).max() <= JAC_TOL
            assert abs(out["potential_energy"][0] - potential(eta)[0]) <= 1e-12


def test_end_effector_force_acts_at_the_end_effector(lib, arms, rng):
    """The joint torques of (5)'s ``J_m^T T_L``: a force at the end-effector point, checked by
    its virtual work on the independent geometry (``f . dp`` for a small joint motion)."""
    acc = lib.function("arm_joint_acceleration")
    dyn = lib.function("arm_dynamics")
    for _, v, poe in arms:
        eta, eta_dot = random_eta(rng), rng.normal(size=3)
        f_body = rng.normal(size=3)
        kw = {
            "eta": eta,
            "eta_dot": eta_dot,
            "tau": np.zeros(3),
            "arm": v,
            "gravity_body": np.zeros(3),
        }
        with_force = acc(force_ee_body=f_body, **kw)["eta_ddot"]
        without = acc(force_ee_body=np.zeros(3), **kw)["eta_ddot"]
        m = dyn(eta=eta, eta_dot=eta_dot, arm=v, gravity_body=np.zeros(3))["M"]
        torque = m @ (with_force - without)
        joints, _ = poe.points(eta)
        assert np.abs(torque - poe.jacobian(eta, joints[3], 2).T @ f_body).max() <= 1e-10


def test_unforced_arm_conserves_energy(lib, rng):
    """RK4 (dt = 1e-4 s, 2 s) of the frictionless random arm on a fixed, tilted base."""
    a = random_arm(rng)
    v = vector(lib, "arm", a)
    acc = lib.function("arm_joint_acceleration")
    dyn = lib.function("arm_dynamics")
    g_body = exp_rotation([1.0, 0.3, 0.0], 0.4) @ np.array([0.0, 0.0, 9.81])
    kw = {"tau": np.zeros(3), "force_ee_body": np.zeros(3), "arm": v, "gravity_body": g_body}

    def rhs(x):
        return np.concatenate([x[3:], acc(eta=x[:3], eta_dot=x[3:], **kw)["eta_ddot"]])

    def energy(x):
        out = dyn(eta=x[:3], eta_dot=x[3:], arm=v, gravity_body=g_body)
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


def test_newton_euler_torque_is_a_skew_factorisation_of_5(lib, arms, rng):
    """The Slotine-Li model term: same M, same Coriolis vector, M_dot - 2 C_ne skew.

    References: ``arm_dynamics`` (Christoffel C, G as a gradient) and the end-effector
    Jacobian of ``arm_kinematics``; the Newton-Euler form shares no code with them.
    """
    ne, dyn, kin = (
        lib.function(n) for n in ("arm_reference_torque", "arm_dynamics", "arm_kinematics")
    )
    worst = {"tau": 0.0, "M": 0.0, "skew": 0.0}
    for _, v, _ in arms:
        for _ in range(60):
            eta, eta_dot = random_eta(rng), rng.normal(scale=2, size=3)
            eta_ddot = rng.normal(size=3)
            g_body, f_ee = rng.normal(scale=5, size=3), rng.normal(size=3)
            d = dyn(eta=eta, eta_dot=eta_dot, arm=v, gravity_body=g_body)
            j_ee = kin(eta=eta, arm=v)["ee_jacobian"]
            # with the reference equal to the motion it is the torque (5) needs
            out = ne(
                eta=eta,
                eta_dot=eta_dot,
                eta_dot_ref=eta_dot,
                eta_ddot_ref=eta_ddot,
                arm=v,
                gravity_body=g_body,
                force_ee_body=f_ee,
            )
            want = d["M"] @ eta_ddot + d["C"] @ eta_dot + d["G"] - j_ee.T @ f_ee
            worst["tau"] = max(
                worst["tau"], np.abs(out["tau"] - want).max() / (1 + np.abs(want).max())
            )
            worst["M"] = max(worst["M"], np.abs(out["M"] - d["M"]).max())
            n = d["M_dot"] - 2 * out["C"]
            worst["skew"] = max(worst["skew"], np.abs(n + n.T).max())
            # C_ne differs from the Christoffel C only by a part that annihilates eta_dot
            assert np.abs((out["C"] - d["C"]) @ eta_dot).max() <= 1e-12
    assert worst["tau"] <= 1e-13
    assert worst["M"] <= 1e-14
    assert worst["skew"] <= SKEW_TOL
