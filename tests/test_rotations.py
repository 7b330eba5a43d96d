"""R(Phi) of (1) and T(Phi) of (2) against independent numpy references."""

import numpy as np
import pytest

from tests.reference import rotation, rx, ry, rz

TOL = 1e-12


def random_euler(rng, n):
    # roll/pitch inside the model's bound (-pi/2, pi/2), yaw in (-pi, pi)
    return np.column_stack(
        [rng.uniform(-1.4, 1.4, n), rng.uniform(-1.4, 1.4, n), rng.uniform(-np.pi, np.pi, n)]
    )


def test_rotation_orthogonal_det_one_and_zyx_product(lib, rng):
    f = lib.function("rotation_matrix")
    for euler in random_euler(rng, 200):
        r = f(euler=euler)["R"]
        assert np.abs(r.T @ r - np.eye(3)).max() <= TOL
        assert abs(np.linalg.det(r) - 1) <= TOL
        assert np.abs(r - rz(euler[2]) @ ry(euler[1]) @ rx(euler[0])).max() <= TOL
        assert np.abs(r - rotation(euler)).max() <= TOL


def test_T_maps_body_rates_to_euler_rates(lib, rng):
    """omega_B from a central difference of R along Phi_dot; then T omega_B = Phi_dot (2)."""
    rot = lib.function("rotation_matrix")
    tmat = lib.function("euler_rate_matrix")
    h = 1e-6
    for euler in random_euler(rng, 50):
        rate = rng.normal(size=3)
        r = rot(euler=euler)["R"]
        r_dot = (rot(euler=euler + h * rate)["R"] - rot(euler=euler - h * rate)["R"]) / (2 * h)
        w = r.T @ r_dot  # skew(omega_B)
        omega_b = np.array([w[2, 1], w[0, 2], w[1, 0]])
        t = tmat(euler=euler)["T"]
        assert np.abs(t @ omega_b - rate).max() <= 1e-6 * (
            1 + np.abs(rate).max() / np.cos(euler[1]) ** 2
        )


@pytest.mark.parametrize("theta", [0.0, 0.5, -1.2])
def test_T_is_identity_at_level_attitude_only(lib, theta):
    """Assumption 1 (T = I) holds exactly at phi = theta = 0 and not elsewhere."""
    t = lib.function("euler_rate_matrix")(euler=np.array([0.0, theta, 0.3]))["T"]
    assert (np.abs(t - np.eye(3)).max() <= TOL) == (theta == 0.0)
