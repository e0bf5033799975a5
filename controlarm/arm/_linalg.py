"""Linear algebra written out in CasADi SX, shared by the arm models."""

from __future__ import annotations

import casadi as ca

__all__ = ["solve_spd"]


def solve_spd(M: ca.SX, b: ca.SX) -> ca.SX:
    """``M^-1 b`` for a symmetric positive definite ``M`` by an LDL^T factorisation.

    Written out in SX without pivoting (a positive definite matrix needs
    none): about ``n^3/6`` operations on the entries of ``M``, each used once,
    then two triangular solves. ``ca.solve`` of a symbolic matrix expands a
    QR factorisation with square roots instead, whose expression (and its
    Jacobian, which CVODES needs compiled) grows much faster with ``n``.
    """
    n = M.size1()
    L: list[list[ca.SX]] = [[] for _ in range(n)]  # row i holds L[i][j], j < i, in order of j
    D: list[ca.SX] = []
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d = d - L[j][k] ** 2 * D[k]
        D.append(d)
        for i in range(j + 1, n):
            v = M[i, j]
            for k in range(j):
                v = v - L[i][k] * L[j][k] * D[k]
            L[i].append(v / d)
    z: list[ca.SX] = []  # L z = b
    for i in range(n):
        v = b[i]
        for k in range(i):
            v = v - L[i][k] * z[k]
        z.append(v)
    x: dict[int, ca.SX] = {}  # D L^T x = z, from the last entry up
    for i in reversed(range(n)):
        v = z[i] / D[i]
        for k in range(i + 1, n):
            v = v - L[k][i] * x[k]
        x[i] = v
    return ca.vertcat(*(x[i] for i in range(n)))
