"""Dynamics of a serial planar arm derived from its Lagrangian with CasADi.

Nothing here is typed as a formula: forward kinematics gives positions, the
kinetic and potential energies follow, and automatic differentiation gives

* ``M(q)``, the Hessian of the kinetic energy in ``qd``;
* ``C(q, qd)``, from the Christoffel symbols of ``M``,
  ``C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i``,
  so that ``dM/dt - 2C`` is skew-symmetric;
* ``g(q)``, the gradient of the potential energy;

and the equations of motion ``M qdd + C qd + g + tau_f(qd) = tau``, with
``tau_f = B qd`` (``B`` the viscous friction) plus, for a model derived with
``dry=True``, the smooth Coulomb and Stribeck friction of
:mod:`._friction`. What the simulator compiles stays small as links are
added: ``C qd`` in the dynamics comes from derivatives of the kinetic energy
(``O(n^2)`` of them, not the ``n^3`` Christoffel terms) and the accelerations
from an LDL^T solve of ``M`` (:func:`solve_spd`). The physical parameters
are symbols too, so one compiled function serves every
:class:`~controlarm.ArmParams` of the same link count.
"""

from __future__ import annotations

import functools

import casadi as ca

from ._friction import dry_friction, dry_symbols
from ._model import ArmModel, finish_model
from ._motor import motor_symbols, reflected_inertia

__all__ = ["lagrange_model", "theta_symbols"]


def theta_symbols(n: int, dry: bool = False, motor: int = 0) -> dict[str, ca.SX]:
    """Symbols of the physical parameters, keyed as :meth:`ArmParams.as_vectors`
    (with ``dry``, the dry-friction parameters :data:`~._friction.DRY_KEYS`; then the
    motor parameters of ``motor``, :func:`~._motor.motor_level`)."""
    theta = {
        "m": ca.SX.sym("m", n),
        "L": ca.SX.sym("L", n),
        "J": ca.SX.sym("J", n),
        "b": ca.SX.sym("b", n),
        "payload": ca.SX.sym("payload", 1),
        "g": ca.SX.sym("g", 1),
    }
    theta = theta | dry_symbols(n) if dry else theta
    return theta | motor_symbols(n, motor)


def _kinematics(q: ca.SX, L: ca.SX) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
    """Joint-end positions (x, y) and absolute angles of each link."""
    n = q.numel()
    xs, ys, absang = [], [], []
    x = y = phi = ca.SX(0)
    for i in range(n):
        phi = phi + q[i]
        x = x + L[i] * ca.cos(phi)
        y = y + L[i] * ca.sin(phi)
        xs.append(x)
        ys.append(y)
        absang.append(phi)
    return ca.vertcat(*xs), ca.vertcat(*ys), absang


@functools.lru_cache(maxsize=16)
def lagrange_model(n: int, dry: bool = False, motor: int = 0) -> ArmModel:
    """Derive the dynamics of an ``n``-link planar arm from its Lagrangian.

    Parameters
    ----------
    n : int
        Number of links.
    dry : bool
        Whether the joints have dry friction: the parameters gain the
        :data:`~._friction.DRY_KEYS` and the dynamics their smooth friction
        torque. Without it (the default) the model is the viscous one.
    motor : int
        What the joints' motors add (:func:`~._motor.motor_level`): 0 (the
        default) nothing; 1 or 2 the parameters ``rotor_inertia`` and
        ``gear_ratio`` (2: and ``motor_max_torque``, ``motor_max_speed``,
        which the arm's block applies) and the rotors' reflected inertia,
        ``M = M_links + diag(N^2 J_m)`` and the kinetic energy
        ``1/2 N^2 J_m qd^2`` of each rotor.

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm import ArmParams
    >>> from controlarm.arm import lagrange_model
    >>> model = lagrange_model(3)
    >>> theta = np.concatenate(list(ArmParams.paper().as_vectors().values()))
    >>> M = np.array(model.mass_matrix([0, 0, 0], theta))
    >>> bool(np.all(np.linalg.eigvalsh(M) > 0))
    True
    """
    # derived once per link count: the model is symbolic in the parameters, and frozen
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    theta = theta_symbols(n, dry, motor)
    m, L, J = theta["m"], theta["L"], theta["J"]
    x, y, _ = _kinematics(q, L)
    masses = [m[i] for i in range(n)]
    masses[-1] = masses[-1] + theta["payload"]
    # velocities of the point masses: d/dt position = (d position / dq) qd
    vx = ca.jtimes(x, q, qd)
    vy = ca.jtimes(y, q, qd)
    kinetic = potential = omega = ca.SX(0)
    for i in range(n):
        omega = omega + qd[i]
        kinetic = kinetic + 0.5 * masses[i] * (vx[i] ** 2 + vy[i] ** 2) + 0.5 * J[i] * omega**2
        potential = potential + masses[i] * theta["g"] * y[i]
    M = M_links = ca.simplify(ca.hessian(kinetic, qd)[0])
    rotors = ca.SX(0)
    if motor:  # the rotors' reflected inertia: a constant diagonal, no Coriolis terms
        M = M_links + reflected_inertia(theta)
        rotors = 0.5 * ca.dot(theta["gear_ratio"] ** 2 * theta["rotor_inertia"], qd**2)
    # Christoffel symbols of the first kind: dM[:, :, i] = dM/dq_i
    dM = [ca.jacobian(M_links[:, j], q) for j in range(n)]  # dM[j][k, i] = d M_kj / d q_i
    C = ca.SX(n, n)
    for k in range(n):
        for j in range(n):
            c = ca.SX(0)
            for i in range(n):
                c = c + 0.5 * (dM[j][k, i] + dM[i][k, j] - dM[j][i, k]) * qd[i]
            C[k, j] = c
    g = ca.gradient(potential, q)
    # C qd for the dynamics straight from the Lagrangian, d/dt(dT/dqd) - M qdd - dT/dq:
    # equal to the Christoffel form's C @ qd, with an expression of O(n^2) derivatives
    # instead of O(n^3) (C itself is kept for coriolis_matrix and the audit)
    Cqd = ca.jtimes(ca.gradient(kinetic, qd), q, qd) - ca.gradient(kinetic, q)
    positions = ca.horzcat(x, y).T
    # dry friction rides in the bias and the inverse dynamics, beside the viscous b qd
    # that finish_model adds; without it both stay finish_model's defaults
    tau_dry = dry_friction(qd, theta) if dry else None
    return finish_model(
        n=n,
        kind="lagrange",
        q=q,
        qd=qd,
        theta=theta,
        M=M,
        Cqd=Cqd,
        g=g,
        C=C,
        energy=kinetic + potential if not motor else kinetic + rotors + potential,
        positions=positions,
        spd=True,
        bias=None if tau_dry is None else Cqd + g + tau_dry,
        inverse=None if tau_dry is None else (lambda qdd: M @ qdd + Cqd + g + tau_dry),
    )
