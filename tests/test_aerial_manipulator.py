"""The coupled quadrotor + arm (3)/(5): J of (13)/(15), energy, and Newton-Euler (12) identities.

Every test runs over seeded random vehicles (``tests.random_model``: anisotropic body and
link inertias, unequal links, centres of mass off mid-link, a mount off the axes).
"""

import numpy as np
import pytest

from tests.random_model import random_arm, random_uav, vector
from tests.reference import ArmPoE, central_difference, rotation

JAC_TOL = 1e-6


@pytest.fixture
def vehicles(lib, rng):
    """Four random aerial manipulators: dicts with the dataclasses and packed vectors."""
    out = []
    for _ in range(4):
        uav, arm = random_uav(rng), random_arm(rng)
        out.append(
            {
                "uav_params": uav,
                "arm_params": arm,
                "poe": ArmPoE(arm),
                "uav": vector(lib, "uav", uav),
                "arm": vector(lib, "arm", arm),
            }
        )
    return out


def random_q(rng):
    return np.concatenate(
        [
            rng.normal(size=3),
            rng.uniform(-0.6, 0.6, 2),
            rng.uniform(-np.pi, np.pi, 1),
            rng.uniform(-2, 2, 3),
        ]
    )


def test_ee_position_and_jacobian_split(lib, vehicles, rng):
    f = lib.function("ee_kinematics")
    for veh in vehicles:
        for _ in range(15):
            q = random_q(rng)
            out = f(q=q, arm=veh["arm"])
            joints, _ = veh["poe"].points(q[6:])
            assert np.abs(out["ee"] - (q[:3] + rotation(q[3:6]) @ joints[3])).max() <= 1e-12
            fd = central_difference(lambda x, v=veh: f(q=x, arm=v["arm"])["ee"], q)
            assert np.abs(out["J"] - fd).max() <= JAC_TOL
            assert np.array_equal(out["Jc"], out["J"][:, [0, 1, 2, 5, 6, 7, 8]])
            assert np.array_equal(out["Ju"], out["J"][:, [3, 4]])
            # the UAV position columns are the identity, so Jc Jc^T >= I (never singular)
            assert np.abs(out["Jc"][:, :3] - np.eye(3)).max() <= 1e-15
            assert np.linalg.eigvalsh(out["Jc"] @ out["Jc"].T).min() >= 1 - 1e-12


def inputs(veh, vectors, rng):
    return {
        "thrust": np.array([rng.uniform(5, 15)]),
        "torque": rng.normal(scale=0.1, size=3),
        "joint_torque": rng.normal(scale=0.2, size=3),
        "force_ee": rng.normal(scale=0.5, size=3),
        "force_uav": rng.normal(scale=0.5, size=3),
        "uav": veh["uav"],
        "arm": veh["arm"],
        "world": vectors["world"],
    }


def w_mat(e):
    """Body rates from Euler rates (ZYX), written from omega_B = R^T R_dot."""
    sp, cp, st, ct = np.sin(e[0]), np.cos(e[0]), np.sin(e[1]), np.cos(e[1])
    return np.array([[1, 0, -st], [0, cp, sp * ct], [0, -sp, cp * ct]])


def test_mass_matrix_blocks(lib, vehicles, vectors, rng):
    """Translational block = total mass * I; joint block = the fixed-base arm's M(eta)."""
    energy = lib.function("aerial_manipulator_energy")
    arm_dyn = lib.function("arm_dynamics")
    for veh in vehicles:
        m_total = veh["uav_params"].mass_kg + sum(veh["arm_params"].link_mass_kg)
        for _ in range(5):
            q = random_q(rng)
            m = energy(
                q=q, q_dot=np.zeros(9), uav=veh["uav"], arm=veh["arm"], world=vectors["world"]
            )["M"]
            assert np.abs(m - m.T).max() <= 1e-14
            assert np.linalg.eigvalsh(m).min() > 0
            assert np.abs(m[:3, :3] - m_total * np.eye(3)).max() <= 1e-14
            m_arm = arm_dyn(
                eta=q[6:], eta_dot=np.zeros(3), arm=veh["arm"], gravity_body=np.zeros(3)
            )["M"]
            assert np.abs(m[6:, 6:] - m_arm).max() <= 1e-14


def test_energy_of_independent_bodies(lib, vehicles, vectors, rng):
    """T and U of the four bodies from the product-of-exponentials geometry, the paper's R and
    differences along the motion: link velocities from positions, rates from R_dot R^T."""
    energy = lib.function("aerial_manipulator_energy")
    g, h = 9.81, 1e-6
    for veh in vehicles:
        uav, arm, poe = veh["uav_params"], veh["arm_params"], veh["poe"]
        for _ in range(5):
            q, q_dot = random_q(rng), rng.normal(size=9)

            def world(x, k, poe=poe):
                """World position of link k's centre of mass and world-from-link rotation."""
                rot = rotation(x[3:6])
                return x[:3] + rot @ poe.points(x[6:])[1][k], rot @ poe.link_rotation(x[6:], k)

            def rate(r_p, r_m, r):
                w_hat = (r_p - r_m) / (2 * h) @ r.T
                return np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])  # world frame

            rot = rotation(q[3:6])
            w_uav = rate(rotation(q[3:6] + h * q_dot[3:6]), rotation(q[3:6] - h * q_dot[3:6]), rot)
            j_world = rot @ np.diag(uav.inertia_kg_m2) @ rot.T
            t = 0.5 * uav.mass_kg * q_dot[:3] @ q_dot[:3] + 0.5 * w_uav @ j_world @ w_uav
            u = uav.mass_kg * g * q[2]
            for k in range(3):
                (p_p, r_p), (p_m, r_m) = world(q + h * q_dot, k), world(q - h * q_dot, k)
                p, r = world(q, k)
                v, w = (p_p - p_m) / (2 * h), rate(r_p, r_m, r)
                inertia = r @ np.diag(arm.link_inertia_kg_m2[k]) @ r.T
                t += 0.5 * arm.link_mass_kg[k] * v @ v + 0.5 * w @ inertia @ w
                u += arm.link_mass_kg[k] * g * p[2]
            out = energy(q=q, q_dot=q_dot, uav=veh["uav"], arm=veh["arm"], world=vectors["world"])
            assert abs(out["kinetic_energy"][0] - t) <= 1e-8 * (1 + t)
            assert abs(out["potential_energy"][0] - u) <= 1e-12 * (1 + abs(u))
            assert abs(0.5 * q_dot @ out["M"] @ q_dot - out["kinetic_energy"][0]) <= 1e-12 * (1 + t)


def test_newton_euler_identity(lib, vehicles, vectors, rng):
    """Lagrangian accelerations satisfy the quadrotor's Newton-Euler equations (3) with (11)-(12).

    m_q zeta_ddot = R F e3 - m_q g e3 + F_mani + F_Load and
    J omega_dot + omega x J omega = tau + R^T (tau_mani + (p_ee - zeta) x F_Load).
    """
    dyn = lib.function("aerial_manipulator_dynamics")
    react = lib.function("arm_reaction")
    g = 9.81
    h = 1e-6
    for veh in vehicles:
        uav = veh["uav_params"]
        inertia = np.diag(uav.inertia_kg_m2)
        for _ in range(8):
            q, q_dot = random_q(rng), rng.normal(scale=0.5, size=9)
            u = inputs(veh, vectors, rng)
            q_ddot = dyn(q=q, q_dot=q_dot, **u)["q_ddot"]
            r = react(q=q, q_dot=q_dot, q_ddot=q_ddot, arm=veh["arm"], world=vectors["world"])
            rot = rotation(q[3:6])
            lhs = uav.mass_kg * q_ddot[:3]
            rhs = (
                rot @ [0, 0, u["thrust"][0]]
                - uav.mass_kg * g * np.array([0, 0, 1])
                + r["force_mani"]
                + u["force_ee"]
                + u["force_uav"]
            )
            assert np.abs(lhs - rhs).max() <= 1e-10
            # omega_dot = W Phi_ddot + (dW/dt) Phi_dot, dW/dt by central difference
            e, e_dot = q[3:6], q_dot[3:6]
            w_dot = (w_mat(e + h * e_dot) - w_mat(e - h * e_dot)) / (2 * h)
            omega = w_mat(e) @ e_dot
            omega_dot = w_mat(e) @ q_ddot[3:6] + w_dot @ e_dot
            # the end-effector from the independent geometry: where the cable force acts
            ee = q[:3] + rot @ veh["poe"].points(q[6:])[0][3]
            tau_load = np.cross(ee - q[:3], u["force_ee"])
            lhs = inertia @ omega_dot + np.cross(omega, inertia @ omega)
            rhs = u["torque"] + rot.T @ (r["torque_mani"] + tau_load)
            assert np.abs(lhs - rhs).max() <= 1e-6


def test_hamel_form_equals_the_lagrangian(lib, vehicles, vectors, rng):
    """Two derivations of the multibody: body quasi-velocities (used by the closed loop) and
    the Euler-angle Lagrangian, at |roll|, |pitch| <= 0.6 rad (away from the Euler singularity,
    where the conversion between the two loses digits)."""
    dyn = lib.function("aerial_manipulator_dynamics")
    worst = 0.0
    for veh in vehicles:
        for _ in range(75):
            q, q_dot = random_q(rng), rng.normal(size=9)
            out = dyn(q=q, q_dot=q_dot, **inputs(veh, vectors, rng))
            worst = max(
                worst,
                np.abs(out["q_ddot"] - out["q_ddot_hamel"]).max()
                / (1 + np.abs(out["q_ddot"]).max()),
            )
    assert worst <= 1e-10


def test_unforced_aerial_manipulator_conserves_energy(lib, vectors, rng):
    """No thrust, torque or cable: free fall with a swinging arm conserves T + U (RK4, 1 s).

    A random vehicle (anisotropic inertias, off-centre links): the gyroscopic and coupling
    terms that vanish for symmetric bodies all act.
    """
    veh = {"uav": vector(lib, "uav", random_uav(rng)), "arm": vector(lib, "arm", random_arm(rng))}
    dyn = lib.function("aerial_manipulator_dynamics")
    energy = lib.function("aerial_manipulator_energy")
    kw = {
        "thrust": np.zeros(1),
        "torque": np.zeros(3),
        "joint_torque": np.zeros(3),
        "force_ee": np.zeros(3),
        "force_uav": np.zeros(3),
        "uav": veh["uav"],
        "arm": veh["arm"],
        "world": vectors["world"],
    }

    def rhs(x):
        return np.concatenate([x[9:], dyn(q=x[:9], q_dot=x[9:], **kw)["q_ddot"]])

    def total(x):
        out = energy(q=x[:9], q_dot=x[9:], uav=veh["uav"], arm=veh["arm"], world=vectors["world"])
        return out["kinetic_energy"][0] + out["potential_energy"][0]

    x = np.concatenate(
        [[0, 0, 5, 0.1, -0.2, 0.3, 0.2, 0.8, -1.0], [0.1, 0, 0, 0.5, -0.3, 0.2, 1.0, -0.5, 0.8]]
    )
    e0 = total(x)
    dt = 2e-4
    drift = 0.0
    for _ in range(5000):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * dt * k1)
        k3 = rhs(x + 0.5 * dt * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(total(x) - e0))
    assert drift <= 1e-8 * (1 + abs(e0))


def test_quadrotor_decoupled_model(lib, rng):
    """(4) against the equations written out in numpy (anisotropic random inertia)."""
    f = lib.function("quadrotor_dynamics")
    uav = random_uav(rng)
    ix, iy, iz = uav.inertia_kg_m2
    for _ in range(50):
        e, er = rng.uniform(-1, 1, 3), rng.normal(size=3)
        thrust, torque, fe, te, m = (
            rng.uniform(5, 15),
            rng.normal(size=3),
            rng.normal(size=3),
            rng.normal(size=3),
            1.3,
        )
        out = f(
            euler=e,
            euler_rate=er,
            thrust=[thrust],
            torque=torque,
            force_ext=fe,
            torque_ext=te,
            mass=[m],
            uav=vector(lib, "uav", uav),
            world=np.array([9.81]),
        )
        cf, sf, ct, st, cp, sp = (
            np.cos(e[0]),
            np.sin(e[0]),
            np.cos(e[1]),
            np.sin(e[1]),
            np.cos(e[2]),
            np.sin(e[2]),
        )
        acc = np.array(
            [
                (cp * st * cf + sp * sf) * thrust / m + fe[0] / m,
                (-sf * cp + sp * st * cf) * thrust / m + fe[1] / m,
                -9.81 + cf * ct * thrust / m + fe[2] / m,
            ]
        )
        ang = np.array(
            [
                (iy - iz) / ix * er[1] * er[2] + (torque[0] + te[0]) / ix,
                (iz - ix) / iy * er[0] * er[2] + (torque[1] + te[1]) / iy,
                (ix - iy) / iz * er[0] * er[1] + (torque[2] + te[2]) / iz,
            ]
        )
        assert np.abs(out["zeta_ddot"] - acc).max() <= 1e-12
        assert np.abs(out["euler_ddot"] - ang).max() <= 1e-9
