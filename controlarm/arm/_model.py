"""The symbolic form every arm model takes: :class:`ArmModel`, made by :func:`finish_model`.

A model derivation (the planar Lagrangian, the printed equations, the
rigid-body recursions over a :class:`~controlarm.arm.SerialChain`) ends with
its core expressions in ``q``, ``qd`` and the physical parameters;
:func:`finish_model` turns them into the CasADi functions that the arm's
block and its numeric methods (:class:`~controlarm.arm.RigidArm`) evaluate.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from ._linalg import solve_spd

__all__ = ["ArmModel", "finish_model"]


@dataclass(frozen=True, eq=False)
class ArmModel:
    """Symbolic dynamics of an n-link arm as CasADi functions.

    Every function takes the physical parameter vector ``theta`` last: the
    model's parameters stacked in the order of its derivation (for the planar
    arm ``m``, ``L``, ``J``, ``b`` per link, then ``payload`` and ``g``; see
    :meth:`ArmParams.as_vectors`; for a chain see :func:`~controlarm.urdf_arm`).

    Attributes
    ----------
    n : int
        Number of links.
    kind : str
        ``"lagrange"`` (derived), ``"paper"`` (the printed equations) or
        ``"urdf"`` (the rigid-body recursions over a chain).
    mass_matrix : Function ``(q, theta) -> M`` (n x n)
    coriolis_matrix : Function ``(q, qd, theta) -> C`` (n x n), or None when the
        model only defines the product ``C qd``.
    coriolis_vector : Function ``(q, qd, theta) -> C qd`` (n)
    gravity : Function ``(q, theta) -> g`` (n)
    forward_dynamics : Function ``(q, qd, tau, theta) -> qdd`` (n), a linear solve
    inverse_dynamics : Function ``(q, qd, qdd, theta) -> tau`` (n)
    energy : Function ``(q, qd, theta) -> E``, kinetic plus potential
    joint_positions : Function ``(q, theta) -> P``, the end of each link
        (2 x n for the planar arm)
    tip_jacobian : Function ``(q, theta) -> J``, the tip's (2 x n for the planar arm)
    numeric : dict
        What the numeric methods keep per function (:mod:`~controlarm.arm._numeric`).
    """

    n: int
    kind: str
    mass_matrix: ca.Function
    coriolis_matrix: ca.Function | None
    coriolis_vector: ca.Function
    gravity: ca.Function
    forward_dynamics: ca.Function
    inverse_dynamics: ca.Function
    energy: ca.Function
    joint_positions: ca.Function
    tip_jacobian: ca.Function
    numeric: dict[int, Any] = field(default_factory=dict, repr=False, compare=False)
    """The numeric methods' state of each function, shared by the model's arms
    (:mod:`~controlarm.arm._numeric`; a cache, not a value of the model)."""

    def __getstate__(self) -> dict[str, Any]:
        # the cache holds bound buffers and loaded libraries: a copy starts without it
        return {**self.__dict__, "numeric": {}}


def finish_model(
    *,
    n: int,
    kind: str,
    q: ca.SX,
    qd: ca.SX,
    theta: Mapping[str, ca.SX],
    M: ca.SX,
    Cqd: ca.SX,
    g: ca.SX,
    C: ca.SX | None,
    energy: ca.SX,
    positions: ca.SX,
    spd: bool = False,
    bias: ca.SX | None = None,
    inverse: Callable[[ca.SX], ca.SX] | None = None,
    jacobian: ca.SX | None = None,
) -> ArmModel:
    """Wrap a model's core expressions into the functions of an :class:`ArmModel`.

    Parameters
    ----------
    n : int
        Number of links.
    kind : str
        The model's kind (:attr:`ArmModel.kind`).
    q, qd : casadi.SX (n,)
        Joint positions and velocities.
    theta : dict of str to casadi.SX
        The physical parameter symbols by key, stacked in this order into the
        functions' last argument; ``theta["b"]`` is the viscous friction.
    M : casadi.SX (n, n)
        Inertia matrix.
    Cqd : casadi.SX (n,)
        Coriolis and centrifugal torques ``C(q, qd) qd``.
    g : casadi.SX (n,)
        Gravity torques.
    C : casadi.SX (n, n) or None
        The Coriolis matrix, or None when the model defines only ``C qd``.
    energy : casadi.SX
        Kinetic plus potential energy.
    positions : casadi.SX
        Positions of the link ends (or joint origins), one column each; the
        last column is the tip.
    spd : bool
        ``M`` is positive definite (the derived and the chain models): the
        forward dynamics solve by :func:`~controlarm.arm._linalg.solve_spd`;
        otherwise (the printed model, whose ``M`` is indefinite) by CasADi's
        general symbolic solve.
    bias : casadi.SX (n,), optional
        ``C qd + g`` in one expression (default their sum).
    inverse : callable, optional
        ``inverse(qdd)``: the torque without the friction (default
        ``M qdd + C qd + g``).
    jacobian : casadi.SX, optional
        The tip's Jacobian (default ``d positions[:, n - 1] / dq``).

    Returns
    -------
    ArmModel
    """
    th = ca.vertcat(*theta.values())
    tau = ca.SX.sym("tau", n)
    qdd = ca.SX.sym("qdd", n)
    friction = theta["b"] * qd
    rhs = tau - Cqd - g - friction if bias is None else tau - bias - friction
    acc = solve_spd(M, rhs) if spd else ca.solve(M, rhs)
    torque = M @ qdd + Cqd + g if inverse is None else inverse(qdd)
    jac = ca.jacobian(positions[:, n - 1], q) if jacobian is None else jacobian
    fn = ca.Function
    return ArmModel(
        n=n,
        kind=kind,
        mass_matrix=fn("M", [q, th], [M], ["q", "theta"], ["M"]),
        coriolis_matrix=None
        if C is None
        else fn("C", [q, qd, th], [C], ["q", "qd", "theta"], ["C"]),
        coriolis_vector=fn("Cqd", [q, qd, th], [Cqd], ["q", "qd", "theta"], ["Cqd"]),
        gravity=fn("g", [q, th], [g], ["q", "theta"], ["g"]),
        forward_dynamics=fn("fd", [q, qd, tau, th], [acc], ["q", "qd", "tau", "theta"], ["qdd"]),
        inverse_dynamics=fn(
            "id",
            [q, qd, qdd, th],
            [torque + friction],
            ["q", "qd", "qdd", "theta"],
            ["tau"],
        ),
        energy=fn("E", [q, qd, th], [energy], ["q", "qd", "theta"], ["E"]),
        joint_positions=fn("P", [q, th], [positions], ["q", "theta"], ["P"]),
        tip_jacobian=fn("Jtip", [q, th], [jac], ["q", "theta"], ["J"]),
    )
