"""The paper's planar arm written by hand: Newton's law for its point masses.

The held-out simulators of the tests and benchmarks (``HeldOutArm`` in
``tests/simulation/test_stickslip_held_out.py``, ``HandLoop`` in
``residual_oscillation_tuning.py``) take their dynamics from here, so that
there is one hand derivation to read and nothing of controlarm's model (no
Lagrangian, no automatic differentiation) in it. The reading of the paper is
DESIGN.md's: relative angles, ``q[0]`` from the horizontal, gravity along
``-y``, a point mass ``m_i`` at the end of link ``i``, the inertia ``J_i``
turning with the link's absolute angle. Plain floats throughout: a few
microseconds per call where NumPy takes tens, which is what makes an
event-located DOP853 run of 60 s affordable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

G = 9.81
"""Gravity, m/s^2, along -y."""


def mass_bias(
    lengths: Sequence[float],
    masses: Sequence[float],
    inertias: Sequence[float],
    q: Sequence[float],
    qd: Sequence[float],
) -> tuple[list[list[float]], list[float]]:
    """``M(q)`` and ``h = C(q, qd) qd + g(q)`` from the point masses' Jacobians, as lists.

    Point ``i`` is at ``sum_{k<=i} L_k (cos phi_k, sin phi_k)`` (``phi`` the
    absolute angles); column ``j`` of its Jacobian is ``dp_i/dq_j = sum_{k=j..i}
    L_k (-sin phi_k, cos phi_k)`` for ``j <= i``, and its acceleration is that
    Jacobian times ``qdd`` plus ``a_i = -sum_{k<=i} L_k omega_k^2 (cos phi_k, sin
    phi_k)``. Newton for the point masses and the links' rotation (``J_i`` turns
    with ``omega_i = qd_0 + ... + qd_i``): ``M = sum_i m_i (Jx_i Jx_i' + Jy_i
    Jy_i') + J_i 1 1'`` over the joints ``<= i``, ``h = sum_i m_i (Jx_i ax_i +
    Jy_i (ay_i + g))``.
    """
    n = len(lengths)
    phi = omega = 0.0
    cs, sn, w2 = [], [], []
    for k in range(n):
        phi += float(q[k])
        omega += float(qd[k])
        cs.append(lengths[k] * math.cos(phi))
        sn.append(lengths[k] * math.sin(phi))
        w2.append(omega * omega)
    M = [[0.0] * n for _ in range(n)]
    h = [0.0] * n
    ax = ay = 0.0
    for i in range(n):
        ax -= w2[i] * cs[i]
        ay -= w2[i] * sn[i]
        jx, jy = [0.0] * (i + 1), [0.0] * (i + 1)
        sx = sy = 0.0
        for j in range(i, -1, -1):  # suffix sums over k = j..i
            sx -= sn[j]
            sy += cs[j]
            jx[j], jy[j] = sx, sy
        for a in range(i + 1):
            h[a] += masses[i] * (jx[a] * ax + jy[a] * (ay + G))
            row = M[a]
            for b in range(i + 1):
                row[b] += masses[i] * (jx[a] * jx[b] + jy[a] * jy[b]) + inertias[i]
    return M, h


def solve_free(M: list[list[float]], rest: list[float], free: Sequence[int]) -> list[float]:
    """The accelerations ``qdd`` (n) with the joints not in ``free`` held at rest: the
    free joints' ``M_FF qdd_F = rest_F`` by Gaussian elimination (``M`` is positive
    definite: no pivoting), the held joints' ``qdd`` zero."""
    k = len(free)
    A = [[M[a][b] for b in free] + [rest[a]] for a in free]
    for c in range(k):
        for r in range(c + 1, k):
            f = A[r][c] / A[c][c]
            for cc in range(c, k + 1):
                A[r][cc] -= f * A[c][cc]
    sol = [0.0] * k
    for c in range(k - 1, -1, -1):
        sol[c] = (A[c][k] - sum(A[c][cc] * sol[cc] for cc in range(c + 1, k))) / A[c][c]
    qdd = [0.0] * len(rest)
    for c, a in enumerate(free):
        qdd[a] = sol[c]
    return qdd
