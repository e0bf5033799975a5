"""Spatial-vector algebra and Featherstone's recursions in CasADi SX.

Conventions are those of Featherstone, *Rigid Body Dynamics Algorithms*
(2008): a motion vector is ``(omega, v)``, a force vector ``(n, f)``, both
6-vectors in the coordinates of one body frame. A transform from frame
``a`` to frame ``b`` is held as the pair ``(E, r)``: ``E`` the rotation that
takes ``a`` coordinates to ``b`` coordinates and ``r`` the position of
``b``'s origin in ``a`` coordinates, so that

* motion:  ``X m  = (E w, E (v - r x w))``,
* force:   ``X* f = (E (n - r x f), E f)``,
* the transpose takes a force back: ``X^T f = (E' n + r x E' f, E' f)``.

A rigid body's spatial inertia is kept as ``(m, h, Io)``: mass, first moment
``h = m c`` (``c`` the centre of mass) and rotational inertia about the frame
origin, ``Io = Ic + m (c'c 1 - c c')``.

Only three recursions are written: RNEA (inverse dynamics), CRBA (the mass
matrix) and a forward kinematics pass; the forward dynamics solves
``M qdd = tau - h`` with a square-root-free Cholesky (``L D L'``) factorisation
written out in SX, which keeps the expression to about ``n^3 / 6`` products
instead of a symbolic inverse.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = [
    "Body",
    "Inertia",
    "Joint",
    "crba",
    "forward_kinematics",
    "point_mass",
    "rnea",
]


def skew(a: ca.SX) -> ca.SX:
    """The matrix ``[a]x`` with ``[a]x b = a x b``."""
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


def cross(a: ca.SX, b: ca.SX | ca.DM) -> ca.SX:
    """``a x b`` for 3-vectors, written out (no zero-filled matrix)."""
    return ca.vertcat(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def axis_rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rotation matrix by ``angle`` about the unit ``axis`` (Rodrigues).

    A numeric axis along a coordinate direction leaves the usual sparse
    rotation: CasADi drops the products with zero.
    """
    a = ca.DM(axis)
    c, s = ca.cos(angle), ca.sin(angle)
    return c * ca.DM.eye(3) + s * ca.DM(np.array(skew_np(axis))) + (1 - c) * (a @ a.T)


def skew_np(a: Sequence[float] | np.ndarray) -> np.ndarray:
    """``[a]x`` as a numpy array."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class Joint:
    """One moving joint of a serial chain, numeric.

    Attributes
    ----------
    kind : {"revolute", "prismatic"}
        Continuous joints are revolute here.
    axis : ndarray (3,)
        Unit axis in the joint (= child) frame.
    rotation, translation : ndarray (3, 3), (3,)
        Fixed pose of the joint frame in the parent body frame (URDF
        ``<origin>``).
    """

    kind: str
    axis: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray

    def transform(self, q: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(E, r)`` from the parent body frame to this joint's body frame."""
        Ro = ca.DM(self.rotation)
        R: ca.SX | ca.DM
        r: ca.SX | ca.DM
        if self.kind == "revolute":
            R = Ro @ axis_rotation(self.axis, q)
            r = ca.DM(self.translation)
        else:
            R = Ro
            r = ca.DM(self.translation) + Ro @ ca.DM(self.axis) * q
        return ca.SX(R.T), ca.SX(r)  # as CasADi converts a DM met by SX: same expressions

    def motion_subspace(self) -> ca.DM:
        """``S``: the body's spatial velocity per unit joint rate, (6,)."""
        a = ca.DM(self.axis)
        z = ca.DM.zeros(3)
        return ca.vertcat(a, z) if self.kind == "revolute" else ca.vertcat(z, a)


Inertia = tuple[ca.SX, ca.SX, ca.SX]
"""A spatial inertia ``(m, h, Io)``."""


@dataclass(frozen=True)
class Body:
    """Inertia of one body in its own frame, symbolic or numeric.

    ``m`` mass, ``c`` centre of mass (3), ``Ic`` rotational inertia about the
    centre of mass (3 x 3), all in the body frame.
    """

    m: ca.SX
    c: ca.SX
    Ic: ca.SX

    def spatial(self) -> Inertia:
        """``(m, h, Io)``: mass, first moment, rotational inertia about the origin."""
        c = self.c
        Io = self.Ic + self.m * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)
        return self.m, self.m * c, Io


def _mul_inertia(inertia: Inertia, v: ca.SX | ca.DM) -> ca.SX:
    """Spatial inertia times motion vector: ``(Io w + h x v, m v - h x w)``."""
    m, h, Io = inertia
    w, lin = v[:3], v[3:]
    return ca.vertcat(Io @ w + cross(h, lin), m * lin - cross(h, w))


def _motion(X: tuple[ca.SX, ca.SX], v: ca.SX) -> ca.SX:
    E, r = X
    w = v[:3]
    return ca.vertcat(E @ w, E @ (v[3:] - cross(r, w)))


def _force_back(X: tuple[ca.SX, ca.SX], f: ca.SX) -> ca.SX:
    """``X^T f``: a force in the child frame expressed in the parent frame."""
    E, r = X
    lin = E.T @ f[3:]
    return ca.vertcat(E.T @ f[:3] + cross(r, lin), lin)


def _crm(v: ca.SX, m: ca.SX) -> ca.SX:
    """Motion cross product ``v x m``."""
    w, lin = v[:3], v[3:]
    return ca.vertcat(cross(w, m[:3]), cross(w, m[3:]) + cross(lin, m[:3]))


def _crf(v: ca.SX, f: ca.SX) -> ca.SX:
    """Force cross product ``v x* f``."""
    w, lin = v[:3], v[3:]
    return ca.vertcat(cross(w, f[:3]) + cross(lin, f[3:]), cross(w, f[3:]))


def _transform_inertia(X: tuple[ca.SX, ca.SX], inertia: Inertia) -> Inertia:
    """``X^T I X``: a child's inertia expressed in the parent frame.

    With ``E`` taking parent to child coordinates and ``r`` the child origin in
    the parent: ``h' = E' h + m r``, ``Io' = E' Io E - [r]x [E' h]x - [E' h + m r]x [r]x``.
    """
    E, r = X
    m, h, Io = inertia
    Eh = E.T @ h
    hp = Eh + m * r
    Iop = E.T @ Io @ E - skew(r) @ skew(Eh) - skew(hp) @ skew(r)
    return m, hp, Iop


def add_inertia(a: Inertia, b: Inertia) -> Inertia:
    """The spatial inertia of two bodies rigidly joined, both in the same frame."""
    (ma, ha, Ia), (mb, hb, Ib) = a, b
    return ma + mb, ha + hb, Ia + Ib


def point_mass(m: ca.SX, p: ca.SX | ca.DM) -> Inertia:
    """Spatial inertia of a point mass ``m`` at ``p``."""
    p = ca.SX(p)
    return m, m * p, m * (ca.dot(p, p) * ca.SX.eye(3) - p @ p.T)


def rnea(
    joints: Sequence[Joint],
    inertias: Sequence[Inertia],
    q: ca.SX,
    qd: ca.SX,
    qdd: ca.SX,
    gravity: ca.SX | None,
) -> ca.SX:
    """Recursive Newton-Euler: joint forces of a serial chain, (n,).

    ``gravity`` is the gravity vector in base coordinates (e.g. ``(0, 0,
    -9.81)``), or None for none; it enters as a base acceleration ``-g``.
    """
    n = len(joints)
    a0 = ca.vertcat(ca.SX.zeros(3), -gravity) if gravity is not None else ca.SX.zeros(6)
    v = ca.SX.zeros(6)
    a = a0
    Xs, fs = [], []
    for i, (joint, inertia) in enumerate(zip(joints, inertias, strict=True)):
        X = joint.transform(q[i])
        S = joint.motion_subspace()
        vJ = S * qd[i]
        v = _motion(X, v) + vJ
        a = _motion(X, a) + S * qdd[i] + _crm(v, vJ)
        f = _mul_inertia(inertia, a) + _crf(v, _mul_inertia(inertia, v))
        Xs.append(X)
        fs.append(f)
    tau: dict[int, ca.SX] = {}  # from the tip back
    for i in range(n - 1, -1, -1):
        tau[i] = ca.dot(joints[i].motion_subspace(), fs[i])
        if i > 0:
            fs[i - 1] = fs[i - 1] + _force_back(Xs[i], fs[i])
    return ca.vertcat(*(tau[i] for i in range(n)))


def crba(joints: Sequence[Joint], inertias: Sequence[Inertia], q: ca.SX) -> ca.SX:
    """Composite-rigid-body algorithm: the joint-space inertia matrix, (n, n)."""
    n = len(joints)
    Xs = [joint.transform(q[i]) for i, joint in enumerate(joints)]
    Ic = list(inertias)
    for i in range(n - 1, 0, -1):
        Ic[i - 1] = add_inertia(Ic[i - 1], _transform_inertia(Xs[i], Ic[i]))
    M = ca.SX(n, n)
    for i in range(n):
        F = _mul_inertia(Ic[i], joints[i].motion_subspace())
        M[i, i] = ca.dot(joints[i].motion_subspace(), F)
        for j in range(i - 1, -1, -1):
            F = _force_back(Xs[j + 1], F)
            M[i, j] = M[j, i] = ca.dot(joints[j].motion_subspace(), F)
    return M


def forward_kinematics(joints: Sequence[Joint], q: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
    """World pose ``(R, p)`` of every body frame: axes and origin in base coordinates."""
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3)
    poses = []
    for i, joint in enumerate(joints):
        E, r = joint.transform(q[i])
        p = p + R @ r
        R = R @ E.T
        poses.append((R, p))
    return poses
