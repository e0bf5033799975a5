"""The physically consistent fit: full parameters close, in the torques, to the WLS estimate.

With ``theta_hat`` the weighted least-squares estimate of the base parameters
and ``H = W' S^-1 W`` its information matrix, the fit minimises

.. math::

    \\tfrac12 (\\theta(x) - \\hat\\theta)' H (\\theta(x) - \\hat\\theta) / h
    + \\tfrac{\\lambda}{2} \\lVert N' (\\pi(x) - \\pi_0) \\rVert^2 / s^2

(``h = trace(H) / p``), which is the weighted least squares on the torques
up to a constant, over full parameters ``x`` that are physical by
construction or by bounds, solved with CasADi/IPOPT:

* the planar arm: per link the mass ``m > 0`` (bound ``>= 1e-9`` of the prior
  mass) and the inertia ``J >= 0`` (its link's ten parameters are linear in
  them: ``(m, m L, 0, 0, J/2, 0, 0, J/2 + m L^2, 0, J + m L^2)``, a consistent
  body for every ``m > 0``, ``J >= 0``); every parameter of this structure is
  identifiable, so ``lambda = 0`` by default;
* a chain: per link the pseudo-inertia ``P = [[S, h], [h', m]]`` (``S = tr(I_o)/2
  1 - I_o``) as ``U U'`` with ``U`` upper triangular with an exponential
  diagonal, the log-Cholesky parametrisation of Rucker and Wensing (2022):
  ``P`` is positive definite (a density exists, masses positive, the
  triangle inequalities hold) for every ``x``. Torques do not determine every
  combination of a chain's parameters: ``lambda = 1e-6`` by default holds
  the undetermined ones near the prior ``pi_0``: ``N`` is an orthonormal basis
  of the null space of the base mapping (the combinations torques do not
  see; the penalty leaves the identified ones alone wherever a consistent
  body fits them exactly), ``s^2`` the mean square of ``pi_0``. Where the
  exact fit lies at the edge of consistency (a pseudo-inertia near
  singular), the penalty biases the torque fit, by about 1e-5 of the
  torques with ``lambda = 1e-6`` on a 6-joint arm (``lambda = 0``: exact);
* per joint the viscous and dry friction ``>= 0`` (bounds) and the offset (free);
* the rotor inertias ``J_m >= 0`` of the joints where it is a base parameter of
  its own; where it groups with a link's inertia (the first joint's, about a
  fixed axis), it is held at the prior's value and the link takes the group.

``theta(x)`` are the base parameters of ``x``; ``pi(x)`` the arm's ten
parameters per link (payload included) and viscous friction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from ..arm import PlanarArm, RigidArm, UrdfArm, parameter_vector
from ._estimate import Columns

__all__ = ["Fit", "consistent_fit"]


@dataclass(frozen=True, eq=False)
class Fit:
    """The consistent fit's solution."""

    x: np.ndarray
    pi: np.ndarray
    theta: np.ndarray
    jacobian: np.ndarray
    success: bool
    message: str
    iterations: int
    x_sym: ca.SX
    body_sym: ca.SX
    rotor: np.ndarray
    jm_prior: np.ndarray | None


def _planar_links(arm: PlanarArm, x: ca.SX) -> tuple[ca.SX, np.ndarray]:
    """The bodies' ``pi`` (10 n) of masses and inertias ``x = (m_1, J_1, ..., m_n, J_n)``
    (without the payload); the prior x."""
    p = arm.arm_params
    links = []
    for i, L in enumerate(p.lengths):
        m, J = x[2 * i], x[2 * i + 1]
        links.append(ca.vertcat(m, m * L, 0, 0, J / 2, 0, 0, J / 2 + m * L**2, 0, J + m * L**2))
    x0 = np.ravel(np.column_stack([p.masses, p.inertias]))
    return ca.vertcat(*links), x0


def pseudo_inertia(link: np.ndarray) -> np.ndarray:
    """The 4 x 4 pseudo-inertia of one link's ten parameters."""
    m, h = link[0], link[1:4]
    Io = np.array(
        [[link[4], link[5], link[6]], [link[5], link[7], link[8]], [link[6], link[8], link[9]]]
    )
    S = 0.5 * np.trace(Io) * np.eye(3) - Io
    return np.block([[S, h[:, None]], [h[None, :], np.array([[m]])]])


def _log_cholesky_link(x: ca.SX) -> ca.SX:
    """One link's ten parameters from its log-Cholesky ``x`` (10): ``P = U U'``."""
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = (x[k] for k in range(10))
    U = ca.exp(a) * ca.vertcat(
        ca.horzcat(ca.exp(d1), s12, s13, t1),
        ca.horzcat(0, ca.exp(d2), s23, t2),
        ca.horzcat(0, 0, ca.exp(d3), t3),
        ca.horzcat(0, 0, 0, 1),
    )
    P = U @ U.T
    S, h, m = P[:3, :3], P[:3, 3], P[3, 3]
    Io = ca.trace(S) * ca.SX.eye(3) - S
    return ca.vertcat(m, h, Io[0, 0], Io[0, 1], Io[0, 2], Io[1, 1], Io[1, 2], Io[2, 2])


def _log_cholesky_start(link: np.ndarray) -> np.ndarray:
    """The log-Cholesky coordinates of a link (made positive definite if it is not)."""
    P = pseudo_inertia(link)
    floor = 1e-6 * max(np.trace(P), 1e-9)
    w, V = np.linalg.eigh(P)
    P = (V * np.maximum(w, floor)) @ V.T
    flip = np.eye(4)[::-1]
    U = flip @ np.linalg.cholesky(flip @ P @ flip) @ flip  # upper: P = U U'
    a = np.log(U[3, 3])
    U = U / U[3, 3]
    d = np.log(np.diag(U)[:3])
    return np.array([a, *d, U[0, 1], U[1, 2], U[0, 2], U[0, 3], U[1, 3], U[2, 3]])


def _chain_links(arm: UrdfArm, x: ca.SX) -> tuple[ca.SX, np.ndarray]:
    """The bodies' ``pi`` (10 n) of the log-Cholesky coordinates ``x`` (10 n); the prior x."""
    n = arm.n_links
    prior = parameter_vector(_without_payload(arm))[: 10 * n]
    links = [_log_cholesky_link(x[10 * i : 10 * i + 10]) for i in range(n)]
    x0 = np.concatenate([_log_cholesky_start(prior[10 * i : 10 * i + 10]) for i in range(n)])
    return ca.vertcat(*links), x0


def _without_payload(arm: RigidArm) -> RigidArm:
    return arm.scaled(payload=-arm.payload) if arm.payload else arm


def _payload(arm: RigidArm) -> np.ndarray:
    """The payload's part of ``pi`` (10 n): the prior's payload, kept as it is (a point
    mass at the tip, added to the last link as :func:`~controlarm.arm.parameter_vector`
    adds it)."""
    n = arm.n_links
    return (parameter_vector(arm) - parameter_vector(_without_payload(arm)))[: 10 * n]


def _polish(x: ca.SX, residual: ca.SX, x0: np.ndarray, lbx: np.ndarray) -> np.ndarray:
    """Gauss-Newton steps from IPOPT's solution (which stops at its tolerance) with an
    active set: a coordinate a step would take below its bound is held at the bound. A
    step is kept only if it lowers ``|residual|``."""
    fn = ca.Function("gn", [x], [residual, ca.jacobian(residual, x)])
    low = np.where(np.isfinite(lbx), lbx, -np.inf)
    xs = np.maximum(x0, low)
    r, J = (np.array(v) for v in fn(xs))
    cost = float(r.ravel() @ r.ravel())
    for _ in range(8):
        free = np.ones(xs.size, bool)
        trial = xs
        for _ in range(xs.size):
            step = np.zeros_like(xs)
            step[free] = -np.linalg.lstsq(J[:, free], r.ravel(), rcond=1e-13)[0]
            trial = xs + step
            below = trial < low
            if not np.any(below):
                break
            free &= ~below
            xs = np.where(below, low, xs)
        rt, Jt = (np.array(v) for v in fn(trial))
        new = float(rt.ravel() @ rt.ravel())
        if not new < cost:
            break
        xs, r, J, cost = trial, rt, Jt, new
    return xs


def _variables(
    arm: RigidArm, cols: Columns, prior: np.ndarray, k: int
) -> tuple[ca.SX, ca.SX, ca.SX, np.ndarray]:
    """The fit's ``x`` (layout: :func:`consistent_fit`), the bodies' ``pi`` of its first
    ``k``, the full ``pi`` and the start ``x0``: a rotor grouped with a link's inertia
    is held at the prior's value, not a variable."""
    n, free = arm.n_links, cols.rotor
    x = ca.SX.sym("x", k + n + free.size + (1 + cols.n_dry) * n)
    links, x0_links = (_planar_links if isinstance(arm, PlanarArm) else _chain_links)(arm, x[:k])
    parts = [links + ca.DM(_payload(arm)), x[k : k + n]]
    if cols.has_rotor:
        jm = [ca.SX(float(v)) for v in prior[11 * n :]]
        for j, i in enumerate(free):
            jm[i] = x[k + n + j]
        parts.append(ca.vertcat(*jm))
    dry0 = np.zeros(cols.n_dry * n)
    x0 = np.concatenate(
        [x0_links, prior[10 * n : 11 * n], prior[11 * n + free], dry0, np.zeros(n)]
    )
    return x, links, ca.vertcat(*parts), x0


def consistent_fit(
    arm: RigidArm,
    cols: Columns,
    theta_hat: np.ndarray,
    information: np.ndarray,
    regularization: float | None,
    tol: float = 1e-12,
) -> Fit:
    """Solve the consistent fit (module docstring) with IPOPT from the prior ``arm``.

    Returns
    -------
    Fit
        ``x``: planar ``(m, J)`` per link or log-Cholesky per link, then ``b``,
        the identifiable rotor inertias (``rotor``: their joints), the
        dry levels and offsets per joint (``n_dry`` levels per joint, joint-major
        within a kind); ``pi`` the arm's ten parameters per link and ``b``;
        ``theta`` the base parameters of ``x``; ``jacobian`` ``d theta / d x``.
    """
    n = arm.n_links
    planar = isinstance(arm, PlanarArm)
    k = 2 * n if planar else 10 * n
    free = cols.rotor
    r = free.size
    prior = parameter_vector(arm, rotor_inertia=cols.has_rotor)
    x, links, pi, x0 = _variables(arm, cols, prior, k)
    theta = ca.vertcat(ca.mtimes(ca.DM(cols.base.mapping), pi), x[k + n + r :])
    e = theta - ca.DM(theta_hat)
    H = information / (np.trace(information) / information.shape[0])
    objective = 0.5 * ca.dot(e, ca.mtimes(ca.DM(H), e))
    lam = (0.0 if planar else 1e-6) if regularization is None else float(regularization)
    if lam:
        null = ca.DM(scipy.linalg.null_space(cols.base.mapping).T)
        unseen = ca.mtimes(null, pi - ca.DM(prior)) / np.sqrt(np.mean(prior**2) + 1e-300)
        objective += 0.5 * lam * ca.sumsqr(unseen)
    lbx = np.full(x.shape[0], -np.inf)
    if planar:
        masses = np.asarray(arm.arm_params.masses)
        lbx[0:k:2], lbx[1:k:2] = 1e-9 * masses, 0.0
    lbx[k : k + n + r + cols.n_dry * n] = 0.0
    x0 = np.maximum(x0, np.where(np.isfinite(lbx), lbx, -np.inf))
    options: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": 1e-9,
        "ipopt.max_iter": 3000,
        "ipopt.sb": "yes",
    }
    solver = ca.nlpsol("consistent_fit", "ipopt", {"x": x, "f": objective}, options)
    sol = solver(x0=x0, lbx=lbx, ubx=np.inf)
    stats = solver.stats()
    residual = ca.vertcat(ca.mtimes(ca.DM(np.linalg.cholesky(H + 1e-300 * np.eye(len(H))).T), e))
    if lam:
        residual = ca.vertcat(residual, np.sqrt(lam) * unseen)
    xs = _polish(x, residual, np.array(sol["x"]).ravel(), lbx)
    fn = ca.Function("fit", [x], [pi, theta, ca.jacobian(theta, x)])
    pis, thetas, J = (np.array(v) for v in fn(xs))
    return Fit(
        x=xs,
        pi=pis.ravel(),
        theta=thetas.ravel(),
        jacobian=J,
        success=bool(stats["success"]),
        message=str(stats["return_status"]),
        iterations=int(stats["iter_count"]),
        x_sym=x,
        body_sym=links,
        rotor=free,
        jm_prior=prior[11 * n :] if cols.has_rotor else None,
    )
