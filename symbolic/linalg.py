"""Small dense linear algebra written out for code generation.

CasADi's symbolic ``solve`` factorises by Householder QR (square roots and divisions in
every column, no use of symmetry). The inertia matrices here are symmetric positive
definite, so a square-root-free LDL^T factorisation does the same job in about a third of
the operations.
"""

from __future__ import annotations

import casadi as ca

SX = ca.SX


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
