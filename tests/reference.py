"""Independent numpy implementations used as references in the tests.

Written from the geometry described in the docs, without CasADi or the symbolic package.
"""

from __future__ import annotations

import numpy as np


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation(euler):
    """Paper (1), entry by entry, with entry (1,2) read as -s_psi c_phi + c_psi s_theta s_phi."""
    phi, th, psi = euler
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(th),
        np.sin(th),
        np.cos(psi),
        np.sin(psi),
    )
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, cp * st * cf + sp * sf],
            [ct * sp, cf * cp + sp * st * sf, -sf * cp + sp * st * cf],
            [-st, sf * ct, cf * ct],
        ]
    )


def arm_points(eta, lengths, com_fraction, mount):
    """Joint positions, link CoMs and end-effector in the body frame (symbolic/arm.py geometry)."""
    down = np.array([0.0, 0.0, -1.0])
    r1 = rz(eta[0])
    r2 = r1 @ ry(eta[1])
    r3 = r2 @ ry(eta[2])
    p0 = np.asarray(mount, dtype=float)
    p1 = p0 + r1 @ down * lengths[0]
    p2 = p1 + r2 @ down * lengths[1]
    p3 = p2 + r3 @ down * lengths[2]
    joints = [p0, p1, p2, p3]
    coms = [joints[k] + com_fraction[k] * (joints[k + 1] - joints[k]) for k in range(3)]
    return joints, coms


def central_difference(fun, x, h=1e-6):
    """Jacobian of ``fun`` at ``x`` by central differences (columns = inputs)."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(fun(x))
    jac = np.zeros((f0.size, x.size))
    for i in range(x.size):
        d = np.zeros_like(x)
        d[i] = h
        jac[:, i] = (np.asarray(fun(x + d)).ravel() - np.asarray(fun(x - d)).ravel()) / (2 * h)
    return jac
