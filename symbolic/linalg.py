"""Small dense linear algebra written out for code generation.

CasADi's symbolic ``solve`` factorises by Householder QR (square roots and divisions in
every column, no use of symmetry). The inertia matrices here are symmetric positive
definite, so a square-root-free LDL^T factorisation does the same job in about a third of
the operations.
"""

from __future__ import annotations

import casadi as ca

SX = ca.SX


def gram(a: SX, weight: SX | None = None) -> SX:
    """``a^T diag(weight) a`` (or ``a^T a``), each entry below the diagonal formed once.

    CasADi's product computes entries ``(i, j)`` and ``(j, i)`` separately; here the upper
    triangle refers to the same expressions.
    """
    n = a.shape[1]
    weighted = a if weight is None else ca.diag(weight) @ a
    out = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i + 1):
            out[i, j] = ca.dot(a[:, i], weighted[:, j])
            out[j, i] = out[i, j]
    return out


def spd_solve(a: SX, b: SX) -> SX:
    """``a^-1 b`` for a symmetric positive definite ``a`` (n x n), by LDL^T.

    Only the lower triangle of ``a`` is read. No pivoting: positive definiteness makes
    every pivot ``d_j`` positive.
    """
    n = a.shape[0]
    low = [[None] * n for _ in range(n)]  # unit lower-triangular L
    d: list[SX] = []
    d_inv: list[SX] = []
    for j in range(n):
        dj = a[j, j]
        for k in range(j):
            dj -= low[j][k] * low[j][k] * d[k]
        d.append(dj)
        d_inv.append(1 / dj)
        for i in range(j + 1, n):
            lij = a[i, j]
            for k in range(j):
                lij -= low[i][k] * low[j][k] * d[k]
            low[i][j] = lij * d_inv[j]
    cols = []
    for c in range(b.shape[1]):
        z: list[SX] = []
        for i in range(n):  # L z = b
            zi = b[i, c]
            for k in range(i):
                zi -= low[i][k] * z[k]
            z.append(zi)
        x: list[SX] = [None] * n
        for i in reversed(range(n)):  # L^T x = D^-1 z
            xi = z[i] * d_inv[i]
            for k in range(i + 1, n):
                xi -= low[k][i] * x[k]
            x[i] = xi
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def symmetric_inverse_3x3(a: SX) -> tuple[SX, SX]:
    """Inverse and determinant of a symmetric 3x3 matrix (cofactors; lower triangle read).

    Six cofactors and one reciprocal, where the generic symbolic inverse forms nine
    cofactors and divides each by the determinant.
    """
    a00, a10, a20, a11, a21, a22 = a[0, 0], a[1, 0], a[2, 0], a[1, 1], a[2, 1], a[2, 2]
    c00 = a11 * a22 - a21 * a21
    c10 = a20 * a21 - a10 * a22
    c20 = a10 * a21 - a11 * a20
    c11 = a00 * a22 - a20 * a20
    c21 = a10 * a20 - a00 * a21
    c22 = a00 * a11 - a10 * a10
    det = a00 * c00 + a10 * c10 + a20 * c20
    cof = ca.vertcat(
        ca.horzcat(c00, c10, c20), ca.horzcat(c10, c11, c21), ca.horzcat(c20, c21, c22)
    )
    return cof * (1 / det), det
