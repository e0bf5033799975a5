"""The paper's equations (3)-(17) exactly as printed, for audit only.

This is *not* a valid mechanical model: with Table 2 values its inertia
matrix is indefinite at ``q = 0`` (eigenvalues about -0.215, 0.818 and
8.897) and its Coriolis terms are inconsistent with it. It is kept, typos
included, so that the published model can be audited and compared; never
use it for control design. The angles ``theta_i`` of the print are ``q[i-1]``.

Kept as printed, among others: ``a13`` and ``a31`` without ``J3``; the
factor 4 in ``4 L2 L3 cos(theta3)`` and the factors 2 in ``2 L3^2``; the
last term of ``b1`` and ``b2`` (``- 2 L2 L3 (...) sin(theta3)``) without
``m3``. The gravity vector (15)-(17) is correct and equals the derived one.
The energy of this variant is ``1/2 qd' M qd`` plus the potential whose
gradient is (15)-(17).
"""

from __future__ import annotations

import functools

import casadi as ca

from ._lagrange import _kinematics, theta_symbols
from ._model import ArmModel, finish_model

__all__ = ["paper_model"]


def _mass_matrix(q: ca.SX, theta: dict[str, ca.SX]) -> ca.SX:
    """The printed inertia matrix, eqs. (3)-(11)."""
    m1, m2, m3 = (theta["m"][i] for i in range(3))
    L1, L2, L3 = (theta["L"][i] for i in range(3))
    J1, J2, J3 = (theta["J"][i] for i in range(3))
    t2, t3 = q[1], q[2]
    c2, c3, c23 = ca.cos(t2), ca.cos(t3), ca.cos(t2 + t3)

    a11 = (
        m1 * L1**2
        + m2 * (L1**2 + 2 * L1 * L2 * c2 + L2**2)
        + m3 * (L1**2 + 2 * L1 * L2 * c2 + L1 * L3 * c23 + L2**2 + 4 * L2 * L3 * c3 + 2 * L3**2)
        + J1
        + J2
        + J3
    )  # (3)
    a12 = (
        m2 * (L1 * L2 * c2 + L2**2)
        + m3 * (2 * L1 * L2 * c2 + L1 * L3 * c23 + L2**2 + 4 * L2 * L3 * c3 + 2 * L3**2)
        + J2
        + J3
    )  # (4)
    a13 = m3 * (L1 * L3 * c23 + 2 * L2 * L3 * c3 + 2 * L3**2)  # (5)
    a21 = (
        m2 * (L1 * L2 * c2 + L2**2)
        + m3 * (2 * L1 * L2 * c2 + L1 * L3 * c23 + L2**2 + 4 * L2 * L3 * c3 + 2 * L3**2)
        + J2
        + J3
    )  # (6)
    a22 = m2 * L2**2 + m3 * (L2**2 + 4 * L2 * L3 * c3 + 2 * L3**2) + J2 + J3  # (7)
    a23 = m3 * (2 * L2 * L3 * c3 + 2 * L3**2) + J3  # (8)
    a31 = m3 * (L1 * L3 * c23 + 2 * L2 * L3 * c3 + 2 * L3**2)  # (9)
    a32 = m3 * (2 * L2 * L3 * c3 + 2 * L3**2) + J3  # (10)
    a33 = 2 * m3 * L3**2 + J3  # (11)
    return ca.vertcat(
        ca.horzcat(a11, a12, a13), ca.horzcat(a21, a22, a23), ca.horzcat(a31, a32, a33)
    )


def _coriolis_vector(q: ca.SX, qd: ca.SX, theta: dict[str, ca.SX]) -> ca.SX:
    """The printed Coriolis and centrifugal terms ``C(q, qd) qd``, eqs. (12)-(14)."""
    m2, m3 = theta["m"][1], theta["m"][2]
    L1, L2, L3 = (theta["L"][i] for i in range(3))
    t2, t3 = q[1], q[2]
    d1, d2, d3 = (qd[i] for i in range(3))
    s2, s3, s23 = ca.sin(t2), ca.sin(t3), ca.sin(t2 + t3)

    b1 = (
        -m2 * L1 * L2 * (2 * d1 * d2 + d2**2) * s2
        - m3 * L1 * L2 * (2 * d1 * d2 + d2**2) * s2
        - m3 * L1 * L3 * (2 * d1 * d2 + d2**2 + 2 * d2 * d3 + 2 * d1 * d3 + d3**2) * s23
        - 2 * L2 * L3 * (2 * d1 * d3 + 2 * d2 * d3 + d3**2) * s3
    )  # (12)
    b2 = (
        -m2 * L1 * L2 * (d1 * d2) * s2
        - m3 * L1 * L2 * (d1 * d2) * s2
        - m3 * L1 * L3 * (d1 * d2 + d2 * d3) * s23
        - 2 * L2 * L3 * (2 * d1 * d3 + 2 * d2 * d3 + d3**2) * s3
        + m2 * L1 * L2 * (d1**2 + d1 * d2) * s2
        + m3 * L1 * L2 * (d1**2 + d1 * d2) * s2
        + m3 * L1 * L3 * (d1**2 + d1 * d2 + d1 * d3) * s23
    )  # (13)
    b3 = (
        -m3 * L1 * L3 * (d1 * d2 + d1 * d3) * s23
        - 2 * m3 * L2 * L3 * (d1 * d3 + d2 * d3) * s3
        + m3 * L1 * L3 * (d1**2 + d1 * d2 + d1 * d3) * s23
        + 2 * m3 * L2 * L3 * (d1**2 + 2 * d1 * d2 + d1 * d3 + d2**2 + d2 * d3) * s3
    )  # (14)
    return ca.vertcat(b1, b2, b3)


def _gravity(q: ca.SX, theta: dict[str, ca.SX]) -> ca.SX:
    """The gravity vector, eqs. (15)-(17) (correct as printed)."""
    m1, m2, m3 = (theta["m"][i] for i in range(3))
    L1, L2, L3 = (theta["L"][i] for i in range(3))
    g0 = theta["g"]
    t1, t2, t3 = (q[i] for i in range(3))
    k1, k12, k123 = ca.cos(t1), ca.cos(t1 + t2), ca.cos(t1 + t2 + t3)
    g1 = (
        m1 * L1 * g0 * k1
        + m2 * g0 * (L1 * k1 + L2 * k12)
        + m3 * g0 * (L1 * k1 + L2 * k12 + L3 * k123)
    )  # (15)
    g2 = m2 * g0 * (L2 * k12) + m3 * g0 * (L2 * k12 + L3 * k123)  # (16)
    g3 = m3 * L3 * g0 * k123  # (17)
    return ca.vertcat(g1, g2, g3)


@functools.lru_cache(maxsize=1)
def paper_model() -> ArmModel:
    """Return the printed 3-link model (eqs. 3-17) as an :class:`ArmModel`."""
    n = 3
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    theta = theta_symbols(n)
    M = _mass_matrix(q, theta)
    m = theta["m"]
    x, y, _ = _kinematics(q, theta["L"])
    potential = theta["g"] * (m[0] * y[0] + m[1] * y[1] + m[2] * y[2])
    energy = 0.5 * ca.dot(qd, M @ qd) + potential
    positions = ca.horzcat(x, y).T
    return finish_model(
        n=n,
        kind="paper",
        q=q,
        qd=qd,
        theta=theta,
        M=M,
        Cqd=_coriolis_vector(q, qd, theta),
        g=_gravity(q, theta),
        C=None,
        energy=energy,
        positions=positions,
    )
