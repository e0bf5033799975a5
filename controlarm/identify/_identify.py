"""``identify``: an arm model from a log, by weighted least squares then a consistent fit.

1. The log is checked (:func:`~controlarm.identify.as_data`; every joint
   must move, no torque may saturate). Where ``qd`` or ``qdd`` are missing
   they are estimated by zero-phase filtering and differentiation, and the
   torques and regressor are filtered alike (:mod:`controlarm.identify._filter`;
   the covariance then accounts for the residuals' correlation).
2. Weighted least squares on the base parameters (rigid body and viscous,
   :func:`~controlarm.arm.base_parameters`, plus a Coulomb level and an
   offset per joint, :mod:`controlarm.identify._estimate`): ordinary least
   squares, then weights ``1 / sigma_j^2`` from each joint's residual
   variance; covariance ``(W' S^-1 W)^-1``.
3. A physically consistent fit of the full parameters (positive masses,
   positive definite pseudo-inertias, non-negative friction) closest in the
   torques to that estimate, by CasADi/IPOPT
   (:mod:`controlarm.identify._consistent`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._typing import ArmLike, ArrayLike
from ..arm import RigidArm, as_arm, base_parameters, parameter_names
from . import _filter
from ._arms import identified_arm, physical
from ._consistent import consistent_fit
from ._data import IdentificationData, LogLike, as_data
from ._estimate import Columns, columns, rigid_part, weighted_least_squares

__all__ = ["IdentificationResult", "identify"]

_FORMS = ("exact", "smooth")


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """What :func:`identify` found.

    Attributes
    ----------
    success : bool
        Whether the consistent fit converged (IPOPT's ``Solve_Succeeded``).
    message : str
        IPOPT's return status.
    iterations : int
        IPOPT's iterations.
    arm : RigidArm
        The identified arm: the prior's kind, geometry, gravity and payload
        with the identified masses, inertias and friction.
    base_names : tuple of str
        The base parameters (rigid body and viscous, grouped as
        :func:`~controlarm.arm.base_parameters` names them), then per joint
        ``joint{i}.coulomb`` (``joint{i}.static``) and ``joint{i}.offset``.
    base_values, base_std : ndarray (p,)
        The weighted least-squares estimate and its standard deviations.
    base_covariance : ndarray (p, p)
    consistent_base : ndarray (p,)
        The base parameters of the consistent fit.
    parameter_names : tuple of str
        The full parameters: :func:`~controlarm.arm.parameter_names` (ten per
        link, payload included, then viscous ``b``, then the rotor inertias
        when identified), then the dry levels and offsets as in ``base_names``.
    full_values : ndarray
        The consistent fit's full parameters, in that order.
    parameters, std : dict of str to ndarray
        Physical values by key and their standard deviations (``nan`` where the
        torques do not determine them): the planar arm's ``masses``,
        ``inertias``, ``friction``, ``coulomb``, ``static``, ``offset``; a
        chain's ``mass``, ``com``, ``inertia`` per link and the same friction;
        ``rotor_inertia`` when identified (``nan`` std: held at the prior's).
    rms : ndarray (n,)
        RMS of the torque residual of the identified model per joint, N m.
    rms_least_squares : ndarray (n,)
        The same for the weighted least-squares estimate.
    noise : ndarray (n,)
        Residual standard deviation of the ordinary fit per joint (the weights' source).
    condition : float
        Condition number of the weighted base regressor (unit-norm columns).
    cutoff : float or None
        The filter's cut-off, Hz, when ``qd``/``qdd`` were estimated.
    samples : int
        Samples used (after the filter's edges).
    sha256 : str
        The data's hash (:class:`~controlarm.identify.IdentificationData`).
    stribeck_velocity : ndarray (n,) or None
        The Stribeck velocity used (given or searched), or None (``static = coulomb``).
    seconds : float
        Wall time.
    columns : Columns
        The identification regressor's make-up (base parameters, the friction
        columns' form and Stribeck velocity): :meth:`predict` evaluates it.
    """

    success: bool
    message: str
    iterations: int
    arm: RigidArm
    base_names: tuple[str, ...]
    base_values: np.ndarray
    base_std: np.ndarray
    base_covariance: np.ndarray
    consistent_base: np.ndarray
    parameter_names: tuple[str, ...]
    full_values: np.ndarray
    parameters: dict[str, np.ndarray]
    std: dict[str, np.ndarray]
    rms: np.ndarray
    rms_least_squares: np.ndarray
    noise: np.ndarray
    condition: float
    cutoff: float | None
    samples: int
    sha256: str
    stribeck_velocity: np.ndarray | None
    seconds: float
    columns: Columns = field(repr=False)

    def predict(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """Torques of the identified model (friction as identified, offsets included).

        Parameters
        ----------
        q, qd, qdd : array_like (N, n)

        Returns
        -------
        ndarray (N, n)
        """
        arrays = [np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd)]
        return self.columns.matrix(*arrays) @ self.consistent_base

    def validation_rms(self, data: LogLike) -> np.ndarray:
        """RMS per joint of the measured torques minus the identified model's, on a log.

        Where the log has no ``qd``/``qdd`` they are estimated and the torques
        and regressor filtered as :func:`identify` does, with this result's
        cut-off (or, if it had none, one from the log's bandwidth).

        Parameters
        ----------
        data : IdentificationData, mapping, DataFrame, str or path
            A log of the same arm (another trajectory: a validation log).

        Returns
        -------
        ndarray (n,)
            N m; compare with :attr:`noise` (filtered logs: the noise within the
            cut-off).
        """
        d = as_data(data, n=self.columns.n)
        cutoff = None if d.qd is not None and d.qdd is not None else self.cutoff
        W, tau, _ = _signals(d, self.columns, cutoff)
        return np.sqrt(np.mean((tau - W @ self.consistent_base) ** 2, axis=0))


def _check_motion(d: IdentificationData) -> None:
    """A joint that never moves, or torques flat at their extreme (saturated)."""
    for j in range(d.n_joints):
        span = float(np.ptp(d.q[:, j]))
        if span <= 1e-6 * max(1.0, float(np.max(np.abs(d.q[:, j])))):
            raise ValueError(
                f"q[{j}] never moves (range {span:g} over {d.n_samples} samples): every joint "
                "must move to identify its parameters"
            )
        tau = d.tau[:, j]
        for extreme in (np.max(tau), np.min(tau)):
            flat = int(np.sum(np.abs(tau - extreme) <= 1e-9 * max(abs(extreme), 1e-12)))
            if extreme != 0 and flat >= max(5, math.ceil(0.01 * d.n_samples)):
                raise ValueError(
                    f"tau[{j}] saturates: {flat} of {d.n_samples} samples at {extreme:g} "
                    "(flat at its extreme); leave those samples out or lower the excitation"
                )


def _signals(
    d: IdentificationData, cols: Columns, cutoff: float | None
) -> tuple[np.ndarray, np.ndarray, float | None]:
    """``W`` (N, n, p) and ``tau`` (N, n), filtered in parallel where ``qd``/``qdd`` are
    estimated (see :mod:`controlarm.identify._filter`); the cut-off used."""
    if d.qd is not None and d.qdd is not None:
        if cutoff is not None:
            raise ValueError(
                f"cutoff applies when qd or qdd are estimated; both given, got {cutoff!r}"
            )
        return cols.matrix(d.q, d.qd, d.qdd), d.tau, None
    q, qd, qdd, fc, fs = _filter.derivatives(d.t, d.q, cutoff)
    if d.qd is not None:
        qd = d.qd
        qdd = np.gradient(_filter.lowpass(d.qd, fc, fs), d.t, axis=0, edge_order=2)
    W = _filter.lowpass(cols.matrix(q, qd, qdd), fc, fs)
    tau = _filter.lowpass(d.tau, fc, fs)
    k = _filter.edge(fc, fs)
    if d.n_samples - 2 * k < d.n_samples // 2:
        raise ValueError(
            f"the log is too short for its filter: {d.n_samples} samples, {k} at each end "
            f"settle the {fc:g} Hz cut-off; give a longer log or a higher cutoff"
        )
    return W[k:-k], tau[k:-k], fc


def _stribeck_search(cols: Columns, d: IdentificationData, cutoff: float | None) -> Columns:
    """A common Stribeck velocity by golden-section search on ``log10 v_s`` in [-3, 0]
    (25 steps): the one whose least-squares residual, relative to each joint's torque,
    is least."""

    def cost(u: float) -> float:
        c = cols.with_stribeck(np.full(cols.n, 10.0**u))
        W, tau, _ = _signals(d, c, cutoff)
        ls = weighted_least_squares(W, tau, c.names)
        return float(np.sum(ls.rms**2 / np.mean(tau**2, axis=0)))

    a, b = -3.0, 0.0
    r = (math.sqrt(5) - 1) / 2
    c1, c2 = b - r * (b - a), a + r * (b - a)
    f1, f2 = cost(c1), cost(c2)
    for _ in range(25):
        if f1 < f2:
            b, c2, f2 = c2, c1, f1
            c1 = b - r * (b - a)
            f1 = cost(c1)
        else:
            a, c1, f1 = c1, c2, f2
            c2 = a + r * (b - a)
            f2 = cost(c2)
    return cols.with_stribeck(np.full(cols.n, 10.0 ** (0.5 * (a + b))))


def _options(friction: str, stribeck_velocity: Any, n: int) -> np.ndarray | str | None:
    if friction not in _FORMS:
        raise ValueError(f"friction must be one of {_FORMS}, got {friction!r}")
    if stribeck_velocity is None or (
        isinstance(stribeck_velocity, str) and stribeck_velocity == "search"
    ):
        return stribeck_velocity
    try:
        vs = np.array(stribeck_velocity, dtype=float) * np.ones(n)
    except (TypeError, ValueError):
        vs = np.array([np.nan])
    if vs.shape != (n,) or not np.all(np.isfinite(vs) & (vs > 0)):
        raise ValueError(
            f"stribeck_velocity must be None, 'search' or {n} positive numbers (rad/s), "
            f"got {stribeck_velocity!r}"
        )
    return vs


def identify(
    arm: ArmLike,
    data: LogLike,
    *,
    cutoff: float | None = None,
    friction: str = "exact",
    stribeck_velocity: ArrayLike | str | None = None,
    rotor_inertia: bool | None = None,
    regularization: float | None = None,
) -> IdentificationResult:
    """Identify an arm's masses, inertias and friction from a log.

    Checks, filtering where ``qd``/``qdd`` are missing, weighted least squares,
    the consistent fit: see :mod:`controlarm.identify._identify`.

    Parameters
    ----------
    arm : RigidArm or ArmParams
        The prior: its geometry, gravity and payload are kept, its masses,
        inertias and friction are the starting point.
    data : IdentificationData, mapping, DataFrame, str or path
        The log: ``t`` (N,), ``q`` and ``tau`` (or ``current`` and
        ``torque_constant``) (N, n), optionally ``qd`` and ``qdd``.
    cutoff : float, optional
        The filter's cut-off, Hz, when ``qd``/``qdd`` are estimated (default
        from the data's bandwidth).
    friction : {"exact", "smooth"}
        Coulomb's column: ``sign(qd)`` (a real arm's sliding friction) or the
        arm model's ``tanh(qd / eps)`` (data from its smooth form).
    stribeck_velocity : float, sequence, "search" or None
        None (default): no Stribeck effect, ``static = coulomb``. A value per
        joint (rad/s): the static level is identified with it. ``"search"``:
        one common value found by a golden-section search.
    rotor_inertia : bool, optional
        Whether to identify the rotor inertia ``J_m`` per joint (the arm's
        ``rotor_inertia``, column ``N^2 qdd``; default None: when the prior
        has rotor inertia). Where a rotor groups with a link's inertia (the
        first joint's, about a fixed axis) the pair is not separable: the
        rotor is held at the prior's value and the link takes the group.
    regularization : float, optional
        Weight holding what torques do not determine at the prior: default 0
        for the planar arm (all identifiable), ``1e-6`` for a chain (see
        :mod:`controlarm.identify._consistent`).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ValueError
        For bad data, naming the field and the value (too few samples, a joint
        that never moves, saturated torques, NaN, time not increasing, shapes
        that disagree), or data that do not excite every base parameter.

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> from controlarm.identify import identify
    >>> true = controlarm.planar_arm(controlarm.ArmParams.paper().replace(masses=(1.2, 0.9, 0.7)))
    >>> t = np.linspace(0, 4, 400)[:, None]
    >>> w1, w2 = np.array([1.1, 1.7, 2.3]), np.array([2.9, 3.7, 0.7])
    >>> q = np.sin(w1 * t) + np.sin(w2 * t)
    >>> qd = w1 * np.cos(w1 * t) + w2 * np.cos(w2 * t)
    >>> qdd = -(w1**2) * np.sin(w1 * t) - w2**2 * np.sin(w2 * t)
    >>> tau = true.inverse_dynamics(q, qd, qdd)
    >>> log = {"t": t[:, 0], "q": q, "qd": qd, "qdd": qdd, "tau": tau}
    >>> result = identify(controlarm.planar_arm(), log)
    >>> np.round(result.arm.arm_params.masses, 6).tolist()
    [1.2, 0.9, 0.7]
    """
    start = time.perf_counter()
    arm = as_arm(arm)
    d = as_data(data, n=arm.n_links)
    _check_motion(d)
    vs = _options(friction, stribeck_velocity, arm.n_links)
    eps = arm.theta_values().get("smoothing_velocity")
    cols = columns(
        base_parameters(rigid_part(arm), rotor_inertia=rotor_inertia),
        friction,
        eps,
        None if isinstance(vs, str) else vs,
    )
    if isinstance(vs, str):
        cols = _stribeck_search(cols, d, cutoff)
    W, tau, fc = _signals(d, cols, cutoff)
    return _result(arm, d, cols, (W, tau, fc), regularization, start)


def _result(
    arm: RigidArm,
    d: IdentificationData,
    cols: Columns,
    signals: tuple[np.ndarray, np.ndarray, float | None],
    regularization: float | None,
    start: float,
) -> IdentificationResult:
    """The estimate, the consistent fit from it, and the result."""
    W, tau, fc = signals
    p = len(cols.names)
    if W.shape[0] * arm.n_links < 2 * p:
        raise ValueError(
            f"too few samples: {W.shape[0]} used, at least {math.ceil(2 * p / arm.n_links)} "
            f"needed ({p} parameters)"
        )
    factor = 1.0 if fc is None else _filter.correlation_factor(fc, _filter.sampling_rate(d.t))
    ls = weighted_least_squares(W, tau, cols.names, factor)
    fit = consistent_fit(arm, cols, ls.theta, ls.information, regularization)
    values, stds = physical(arm, fit, ls.information, cols.n_dry)
    names = parameter_names(arm, rotor_inertia=cols.has_rotor) + cols.names[cols.base.rank :]
    return IdentificationResult(
        success=fit.success,
        message=fit.message,
        iterations=fit.iterations,
        arm=identified_arm(arm, values, cols.stribeck),
        base_names=cols.names,
        base_values=ls.theta,
        base_std=ls.std,
        base_covariance=ls.covariance,
        consistent_base=fit.theta,
        parameter_names=names,
        full_values=np.concatenate([fit.pi, fit.x[fit.x.size - (1 + cols.n_dry) * arm.n_links :]]),
        parameters=values,
        std=stds,
        rms=np.sqrt(np.mean((tau - W @ fit.theta) ** 2, axis=0)),
        rms_least_squares=ls.rms,
        noise=ls.sigma,
        condition=ls.condition,
        cutoff=fc,
        samples=int(W.shape[0]),
        sha256=d.sha256,
        stribeck_velocity=cols.stribeck,
        seconds=time.perf_counter() - start,
        columns=cols,
    )
