"""The identification regressor (rigid body, viscous and dry friction, offsets) and its
weighted least-squares estimate.

Per joint ``i`` the torque is ``tau_i = Y_base,i(q, qd, qdd) pi_base + F_c,i s(qd_i) +
o_i``: the rigid-body and viscous base parameters of
:func:`controlarm.arm.base_parameters`, then a Coulomb level ``F_c,i`` per joint
(column ``s(qd_i)``, ``sign`` or the arm's smooth ``tanh(qd_i / eps_i)``) and a
constant torque offset ``o_i``. With a Stribeck velocity ``v_s``, the dry
friction ``(F_c + (F_s - F_c) e) s`` with ``e = exp(-(qd / v_s)^2)`` is linear
in ``(F_c, F_s)``: the columns ``(1 - e) s`` and ``e s``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..arm import BaseParameters, PlanarArm, RigidArm, UrdfArm, base_parameters, planar_arm
from ..arm._friction import DEFAULT_SMOOTHING_VELOCITY, dry_friction
from ..arm._motor import INERTIA_KEYS, LIMIT_KEYS

__all__ = ["Columns", "LeastSquares", "columns", "rigid_part", "weighted_least_squares"]


def rigid_part(arm: RigidArm) -> RigidArm:
    """The arm without dry friction (same geometry, masses, viscous friction): the one
    :func:`controlarm.arm.regressor` takes."""
    if not arm.has_dry_friction:
        return arm
    if isinstance(arm, PlanarArm):
        params = arm.arm_params.replace(coulomb=0.0, static=None)
        return planar_arm(params, name=arm.name, model=arm.model.kind)
    if isinstance(arm, UrdfArm):
        values = arm.theta_values()
        kept = {k: values[k] for k in ("b", *INERTIA_KEYS, *LIMIT_KEYS) if k in values}
        plain = UrdfArm(arm.chain, values["g"], arm.payload, arm.name, friction=kept)
        kept = {k: v for k, v in values.items() if k in plain.theta_values()}
        return plain._with_values(kept, arm.name)  # the arm's values, not the chain's
    raise TypeError(f"arm must be a PlanarArm or a UrdfArm, got {type(arm).__name__}")


@dataclass(frozen=True, eq=False)
class Columns:
    """What the identification regressor is made of.

    Attributes
    ----------
    base : BaseParameters
        The rigid-body and viscous base parameters.
    names : tuple of str
        Base names, then ``joint{i}.coulomb`` (and ``joint{i}.static``), ``joint{i}.offset``.
    form : str
        ``"exact"`` (``sign``) or ``"smooth"`` (``tanh(qd / eps)``).
    smoothing : ndarray (n,)
        ``eps`` of the smooth form.
    stribeck : ndarray (n,) or None
        The Stribeck velocity, or None (no static level: ``F_s = F_c``).
    """

    base: BaseParameters
    names: tuple[str, ...]
    form: str
    smoothing: np.ndarray
    stribeck: np.ndarray | None

    @property
    def n(self) -> int:
        return self.base.n_links

    @property
    def rotor(self) -> np.ndarray:
        """The joints (0-based) whose rotor inertia is a base parameter of its own; empty
        without rotor inertia. The others' (grouped with a link's inertia) is not
        identifiable apart from it."""
        n = self.n
        if len(self.base.parameter_names) == 11 * n:
            return np.zeros(0, dtype=int)
        return np.flatnonzero(np.isin(11 * n + np.arange(n), self.base.independent))

    @property
    def has_rotor(self) -> bool:
        """Whether the full parameters have the rotor inertias."""
        return len(self.base.parameter_names) == 12 * self.n

    @property
    def n_dry(self) -> int:
        """Dry-friction columns per joint: 1 (Coulomb) or 2 (Coulomb, static)."""
        return 1 if self.stribeck is None else 2

    def with_stribeck(self, stribeck: np.ndarray | None) -> Columns:
        """The same columns with another Stribeck velocity."""
        return columns(self.base, self.form, self.smoothing, stribeck)

    def matrix(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """``W`` (N, n, p): ``tau[k] = W[k] @ theta``."""
        Yb = self.base.regressor(q, qd, qdd)
        N, n = q.shape
        vs = np.ones(n) if self.stribeck is None else self.stribeck
        fn = _dry_columns(n, self.form, self.stribeck is not None).map(N)
        dry = np.array(fn(qd.T, np.tile(vs[:, None], N), np.tile(self.smoothing[:, None], N)))
        dry = dry.reshape(n, N, -1).transpose(1, 0, 2)
        return np.concatenate([Yb, dry, np.broadcast_to(np.eye(n), (N, n, n))], axis=2)


@functools.lru_cache(maxsize=16)
def _dry_columns(n: int, form: str, stribeck: bool) -> ca.Function:
    """``(qd, v_s, eps) -> d tau_dry / d (F_c, F_s)`` (n x 2n), or ``d / d F_c`` with ``F_s =
    F_c`` (n x n), of the arm's own friction law (:func:`~controlarm.arm._friction.dry_friction`,
    linear in the levels): the columns are its derivatives, not a second copy of it."""
    qd, fc, fs, vs, eps = (ca.SX.sym(k, n) for k in ("qd", "fc", "fs", "vs", "eps"))
    values = {"coulomb": fc, "static": fs if stribeck else fc, "stribeck_velocity": vs}
    tau = dry_friction(qd, values | {"smoothing_velocity": eps}, form=form)
    J = ca.jacobian(tau, ca.vertcat(fc, fs) if stribeck else fc)
    return ca.Function("dry_columns", [qd, vs, eps], [ca.densify(J)])


def columns(
    base: BaseParameters | RigidArm,
    form: str = "exact",
    smoothing: np.ndarray | None = None,
    stribeck: np.ndarray | None = None,
    rotor_inertia: bool | None = None,
) -> Columns:
    """The identification columns of an arm (or its base parameters); ``rotor_inertia`` as
    :func:`~controlarm.arm.base_parameters` takes it (for an arm)."""
    if not isinstance(base, BaseParameters):
        base = base_parameters(rigid_part(base), rotor_inertia=rotor_inertia)
    n = base.n_links
    eps = np.full(n, DEFAULT_SMOOTHING_VELOCITY) if smoothing is None else smoothing
    joints = [f"joint{i + 1}" for i in range(n)]
    dry = [f"{j}.coulomb" for j in joints]
    if stribeck is not None:
        dry += [f"{j}.static" for j in joints]
    names = (*base.names, *dry, *(f"{j}.offset" for j in joints))
    return Columns(base, names, form, np.asarray(eps, float), stribeck)


@dataclass(frozen=True, eq=False)
class LeastSquares:
    """A weighted least-squares estimate ``theta`` with its covariance.

    Attributes
    ----------
    theta, std : ndarray (p,)
    covariance : ndarray (p, p)
        ``(W' S^-1 W)^-1``, ``S`` the per-joint residual variance.
    information : ndarray (p, p)
        ``W' S^-1 W``.
    sigma : ndarray (n,)
        Per-joint residual standard deviation of the ordinary fit (the weights' source).
    rms : ndarray (n,)
        Per-joint RMS of the weighted fit's residual.
    condition : float
        Condition number of the weighted regressor with unit-norm columns.
    """

    theta: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    information: np.ndarray
    sigma: np.ndarray
    rms: np.ndarray
    condition: float


def _solve(A: np.ndarray, y: np.ndarray, names: tuple[str, ...]) -> tuple[np.ndarray, float]:
    """``argmin |A x - y|`` by SVD on unit-norm columns; ``ValueError`` naming the worst
    excited parameter when ``A`` is (numerically) rank deficient."""
    norms = np.linalg.norm(A, axis=0)
    zero = norms == 0
    if np.any(zero):
        raise ValueError(
            f"the data do not excite {names[int(np.argmax(zero))]}: its regressor column is "
            "zero (the joint never moves, or never at that velocity)"
        )
    Q, R = np.linalg.qr(A / norms)  # then the SVD of the small R: U = Q U_R
    U, s, Vt = np.linalg.svd(R)
    condition = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    if condition > 1e10:
        worst = int(np.argmax(np.abs(Vt[-1])))
        raise ValueError(
            f"the data do not excite every base parameter: the regressor's condition number "
            f"is {condition:.3g} (> 1e10), worst {names[worst]}; use a richer trajectory"
        )
    x = (Vt.T @ ((U.T @ (Q.T @ y)) / s)) / norms
    return x, condition


def weighted_least_squares(
    W: np.ndarray, tau: np.ndarray, names: tuple[str, ...], correlation: float = 1.0
) -> LeastSquares:
    """Ordinary, then weighted least squares (weights ``1 / sigma_j^2`` per joint).

    Parameters
    ----------
    W : ndarray (N, n, p)
    tau : ndarray (N, n)
    names : tuple of str
        The parameters' names (for messages).
    correlation : float
        Factor on the covariance for residuals correlated over that many samples
        (filtered data: :func:`~controlarm.identify._filter.correlation_factor`).
    """
    N, n, p = W.shape
    if N * n <= p:
        raise ValueError(
            f"the log must have more than {p // n + 1} samples ({p} parameters), got {N}"
        )
    A, y = W.reshape(N * n, p), tau.reshape(N * n)
    x0, _ = _solve(A, y, names)
    res = (y - A @ x0).reshape(N, n)
    dof = max(N * n - p, 1) / (N * n)
    scale = np.mean(tau**2, axis=0) + 1e-300
    sigma2 = np.maximum(np.sum(res**2, axis=0) / (N * dof), 1e-24 * scale)
    w = 1.0 / np.sqrt(sigma2)
    Aw = (W * w[None, :, None]).reshape(N * n, p)
    yw = (tau * w).reshape(N * n)
    theta, condition = _solve(Aw, yw, names)
    information = Aw.T @ Aw / correlation
    covariance = np.linalg.pinv(information, hermitian=True)
    rms = np.sqrt(np.mean((tau - W @ theta) ** 2, axis=0))
    return LeastSquares(
        theta=theta,
        std=np.sqrt(np.maximum(np.diag(covariance), 0.0)),
        covariance=covariance,
        information=information,
        sigma=np.sqrt(sigma2),
        rms=rms,
        condition=condition,
    )
