"""Independent numpy implementations used as references in the tests.

Written from the geometry described in the docs, without CasADi or the symbolic package.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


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


def exp_rotation(axis, angle):
    """Rotation by ``angle`` about the unit ``axis`` (SciPy's rotation vectors, not our code)."""
    return Rotation.from_rotvec(np.asarray(axis, dtype=float) * angle).as_matrix()


class ArmPoE:
    """The arm as the docs describe it, as a product of exponentials in the body frame.

    Independent of ``symbolic/arm.py``: instead of chaining link rotations and link vectors,
    every point is carried from its place at ``eta = 0`` (all links hanging along -z from the
    mount) by the screw motions of the joints before it, ``g_k = exp(xi_1 eta_1) ...
    exp(xi_k eta_k)``, each a rotation about a fixed axis through a fixed point of the zero
    pose: joint 1 about z through the mount, joints 2 and 3 about y through their joints.
    Jacobians are geometric (``w_j x (p - q_j)`` with the moved axes), not differentiated.
    """

    def __init__(self, arm):
        down = np.array([0.0, 0.0, -1.0])
        lengths = np.asarray(arm.link_length_m, dtype=float)
        mount = np.asarray(arm.mount_m, dtype=float)
        self.joints0 = [mount + down * lengths[:k].sum() for k in range(4)]  # joint 1..3, ee
        self.axes0 = [np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([0, 1.0, 0])]
        self.coms0 = [self.joints0[k] + down * arm.com_fraction[k] * lengths[k] for k in range(3)]
        self.masses = np.asarray(arm.link_mass_kg, dtype=float)
        self.inertias = [np.diag(d) for d in arm.link_inertia_kg_m2]

    def motions(self, eta):
        """``[(R, t)]`` of ``g_0 = id, g_1, g_2, g_3`` (``x -> R x + t``)."""
        out = [(np.eye(3), np.zeros(3))]
        for k in range(3):
            rk = exp_rotation(self.axes0[k], eta[k])
            tk = self.joints0[k] - rk @ self.joints0[k]  # rotation about the joint's point
            r, t = out[-1]
            out.append((r @ rk, r @ tk + t))
        return out

    def points(self, eta):
        """``(joints (4), coms (3))`` in the body frame; the last joint is the end-effector."""
        g = self.motions(eta)
        # joint k + 1 sits at the end of link k and moves with joints 1..k; link k's
        # centre of mass moves with joints 1..k + 1
        joints = [g[k][0] @ p + g[k][1] for k, p in enumerate(self.joints0)]
        coms = [g[k + 1][0] @ c + g[k + 1][1] for k, c in enumerate(self.coms0)]
        return joints, coms

    def link_rotation(self, eta, k):
        """Body-from-link rotation of link ``k`` (0, 1, 2)."""
        return self.motions(eta)[k + 1][0]

    def jacobian(self, eta, point, k):
        """Geometric 3x3 Jacobian of a body-frame ``point`` moving with link ``k``."""
        g = self.motions(eta)
        jac = np.zeros((3, 3))
        for j in range(k + 1):
            r, t = g[j]
            axis, through = r @ self.axes0[j], r @ self.joints0[j] + t
            jac[:, j] = np.cross(axis, point - through)
        return jac

    def angular_jacobian(self, eta, k):
        """``omega_link_k = Jw eta_dot`` in the body frame."""
        g = self.motions(eta)
        jac = np.zeros((3, 3))
        for j in range(k + 1):
            jac[:, j] = g[j][0] @ self.axes0[j]
        return jac

    def mass_matrix(self, eta):
        """``sum m Jv^T Jv + Jw^T R I R^T Jw`` over the links."""
        _, coms = self.points(eta)
        m = np.zeros((3, 3))
        for k in range(3):
            jv, jw = self.jacobian(eta, coms[k], k), self.angular_jacobian(eta, k)
            rot = self.link_rotation(eta, k)
            m += self.masses[k] * jv.T @ jv + jw.T @ rot @ self.inertias[k] @ rot.T @ jw
        return m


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
