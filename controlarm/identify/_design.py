"""``excitation``: a Fourier excitation optimised for the identification regressor's condition.

The trajectory is :mod:`~controlarm.identify._excitation`'s finite Fourier
series per joint (period ``T``, ``H`` harmonics; coefficients ``a``, ``b``
and the centre ``q0``): positions, velocities and accelerations at the
design grid ``t_j = j T / M`` are linear in the coefficients. The NLP, built
in CasADi and solved by IPOPT (limited-memory Hessian):

* **objective**: with ``W`` the identification regressor stacked at the grid
  (the base regressor of :func:`~controlarm.arm.base_parameters`, and, with
  ``friction=True``, a Coulomb column ``tanh(qd_i / 0.05)`` and an offset
  column per joint, as :func:`~controlarm.identify.identify` fits them) and
  ``G = W'W``, minimise ``f = sum_j log G_jj - log det G``: minus the log of the
  determinant of the regressor's correlation matrix ``C = D G D`` (``D =
  diag(G)^-1/2``, unit-norm columns). ``C`` has the trace ``p``, so ``f >= 0``
  with equality exactly when every singular value of the normalised
  regressor is 1 (condition number 1); ``f`` is smooth (the log-det by a
  Cholesky factorisation written in CasADi) where the condition number is
  not, and it grows as ``-log`` of every small singular value;
* **constraints** at the grid: joint positions within ``[q_min, q_max]``,
  ``|qd| <= qd_max``, ``|qdd| <= qdd_max`` (linear) and, where ``tau_max`` is
  finite, ``|tau| <= tau_max`` with ``tau`` the prior arm's inverse dynamics
  (nonlinear); **at rest** at ``t = 0`` (``qd = qdd = 0``: ``sum_k a_ik = 0``,
  ``sum_k k b_ik = 0``), hence at the end of every period, optionally from a
  given ``start`` position.

The start is a random series (seeded) made to start at rest and scaled into
the limits. The result reports the true condition number (unit-norm
columns, ``sign(qd)`` for the Coulomb column, as
:attr:`~controlarm.identify.IdentificationResult.condition` without the
weights) of the start and of the solution on a grid ten times finer than
the design's, and the limits checked there.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._typing import ArmLike, PerLink
from .._validation import as_per_link, check_finite
from ..arm import RigidArm, as_arm, base_parameters
from ._estimate import columns, rigid_part
from ._excitation import FourierReference

__all__ = ["Excitation", "excitation"]

DESIGN_SMOOTHING = 0.05
"""``eps`` of the Coulomb column ``tanh(qd / eps)`` inside the optimiser, rad/s."""

_DEFAULTS = {"q": math.pi, "qd": 2.0, "qdd": 10.0}
CHECK_FINER = 4
"""The limits hold on a grid this many times finer than the objective's."""
LIMIT_MARGIN = 2e-3
"""The NLP's position, velocity and acceleration limits are this share inside the given ones."""
KS_SHARPNESS = 300.0
"""``rho`` of the smooth maximum of each limit's use (:func:`_peak`)."""


@dataclass(frozen=True)
class Excitation(FourierReference):
    """An optimised excitation: a :class:`FourierReference` with its design's story.

    Made by :func:`excitation`; it is the reference (``inputs_for``,
    ``system``, ``evaluate``, ``write_csv``) and carries the figures.

    Parameters
    ----------
    kind, n, values
        As :class:`FourierReference` (``kind = "fourier"``).
    condition : float
        Condition number of the normalised identification regressor of the
        solution (module docstring), on the check grid.
    start_condition : float
        The same for the random start (made to start at rest, within the limits).
    objective, start_objective : float
        The surrogate ``f`` at the solution and at the start.
    success : bool
        The limits hold on the check grid (to 1e-6 of each limit) and IPOPT
        solved (or found an acceptable point, or stopped at its iteration
        limit at a point better than the start: the surrogate is a figure of
        merit, its exact minimum is not the goal).
    message : str
        IPOPT's return status.
    iterations : int
    seconds : float
        Wall time of the design, building the NLP included.
    margins : tuple of (str, tuple of float)
        Per joint the largest ``|qd| / qd_max``, ``|qdd| / qdd_max``,
        ``|tau| / tau_max`` (``nan`` without that limit) and position use of its
        range, on the check grid: ``<= 1`` within the limits.
    """

    condition: float = math.nan
    start_condition: float = math.nan
    objective: float = math.nan
    start_objective: float = math.nan
    success: bool = False
    message: str = ""
    iterations: int = 0
    seconds: float = 0.0
    margins: tuple[tuple[str, tuple[float, ...]], ...] = ()


def _basis(T: float, H: int, timepts: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(S, C)`` per derivative order: ``q_i(t) = q0_i + S[0] a_i + C[0] b_i`` (M, H)."""
    k = np.arange(1, H + 1)
    w = 2 * np.pi / T
    arg = np.outer(timepts, k * w)
    s, c = np.sin(arg), np.cos(arg)
    return s / (k * w), -c / (k * w), c, s, -(k * w) * s, (k * w) * c


def _trajectory(x: Any, n: int, H: int, basis: tuple[np.ndarray, ...]) -> list[Any]:
    """``q, qd, qdd`` (each n x M) of the coefficients ``x = (a, b, q0)``, joint-major."""
    a = ca.reshape(x[: n * H], H, n).T  # n x H
    b = ca.reshape(x[n * H : 2 * n * H], H, n).T
    q0 = x[2 * n * H :]
    out = []
    for order in range(3):
        S, C = (ca.DM(m.T) for m in basis[2 * order : 2 * order + 2])  # H x M
        v = ca.mtimes(a, S) + ca.mtimes(b, C)
        out.append(v + ca.repmat(q0, 1, S.shape[1]) if order == 0 else v)
    return out


@functools.lru_cache(maxsize=8)
def _logdet_gap(p: int) -> ca.Function:
    """``G -> sum log G_jj - log det G`` (>= 0) by a Cholesky factorisation in SX."""
    G = ca.SX.sym("G", p, p)
    L = ca.SX(p, p)
    gap = ca.SX(0)
    for j in range(p):
        v = G[j:, j] - ca.mtimes(L[j:, :j], L[j, :j].T) if j else G[j:, j]
        d = ca.sqrt(v[0])
        L[j:, j] = v / d
        gap += ca.log(G[j, j]) - 2 * ca.log(d)
    return ca.Function("logdet_gap", [G], [gap])


def _gram(base: Any, n: int, friction: bool, M: int) -> ca.Function:
    """``(q, qd, qdd) (n x M each) -> sum_j W_j' W_j``, the design's regressor."""
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    W = base.function(q, qd, qdd)
    if friction:
        W = ca.horzcat(W, ca.diag(ca.tanh(qd / DESIGN_SMOOTHING)), ca.SX.eye(n))
    one = ca.Function("gram", [q, qd, qdd], [ca.mtimes(W.T, W)])
    return one.map("gram_map", "serial", M, [], [0])


def _limits(arm: RigidArm, options: dict[str, Any]) -> dict[str, np.ndarray]:
    """Each limit per joint: the argument, else the arm's, else the default (module doc)."""
    n = arm.n_links
    out = {}
    for key, own in (
        ("q_min", arm.lower),
        ("q_max", arm.upper),
        ("qd_max", arm.velocity_limit),
        ("qdd_max", np.full(n, np.inf)),
        ("tau_max", arm.effort_limit),
    ):
        given = options[key]
        value = np.asarray(own, float) if given is None else as_per_link(key, given, n)
        if key == "tau_max":
            out[key] = value
            continue
        fallback = {"q_min": -_DEFAULTS["q"], "q_max": _DEFAULTS["q"]}.get(key)
        fallback = _DEFAULTS[key[:-4]] if fallback is None else fallback
        out[key] = np.where(np.isfinite(value), value, fallback)
    for key in ("qd_max", "qdd_max", "tau_max"):
        if not np.all(out[key] > 0):
            raise ValueError(f"{key} must be positive, got {out[key].tolist()}")
    if not np.all(out["q_min"] < out["q_max"]):
        raise ValueError(
            f"q_min must be below q_max, got {out['q_min'].tolist()} and {out['q_max'].tolist()}"
        )
    return out


def _start(
    n: int, H: int, T: float, lim: dict[str, np.ndarray], start: np.ndarray | None, seed: int
) -> np.ndarray:
    """A random series at rest at ``t = 0``, scaled into the limits (half of each)."""
    rng = np.random.default_rng(seed)
    k = np.arange(1, H + 1)
    w = 2 * np.pi / T
    a, b = rng.uniform(-1, 1, (2, n, H)) / k
    a -= a.mean(axis=1, keepdims=True)  # sum_k a_k = 0: qd(0) = 0
    b -= np.outer(b @ k, k) / (k @ k)  # sum_k k b_k = 0: qdd(0) = 0
    centre = 0.5 * (lim["q_min"] + lim["q_max"]) if start is None else start
    room = np.minimum(centre - lim["q_min"], lim["q_max"] - centre)
    peaks = {  # bounds on |q - q0|, |qd|, |qdd| per joint
        "q": np.sum(np.hypot(a, b) / (k * w), axis=1) / np.maximum(room, 1e-9),
        "qd": np.sum(np.hypot(a, b), axis=1) / lim["qd_max"],
        "qdd": np.sum(np.hypot(a, b) * k * w, axis=1) / lim["qdd_max"],
    }
    scale = 0.5 / np.max(np.stack(list(peaks.values())), axis=0)
    a, b = a * scale[:, None], b * scale[:, None]
    q0 = centre + (b / (k * w)).sum(axis=1)  # q(0) = q0 - sum b / (k w) = centre
    return np.concatenate([a.ravel(), b.ravel(), q0])


def _condition(A: np.ndarray) -> float:
    """Condition number of a stacked regressor ``A`` with unit-norm columns."""
    A = A / np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def _check_arguments(period: float, harmonics: int, samples: int | None, seed: int) -> float:
    T = check_finite("period", period)
    if T <= 0:
        raise ValueError(f"period must be positive (s), got {period!r}")
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 1:
        raise ValueError(f"harmonics must be a positive integer, got {harmonics!r}")
    if samples is not None and (
        isinstance(samples, bool) or not isinstance(samples, int) or samples < 4 * harmonics
    ):
        raise ValueError(
            f"samples must be an integer >= {4 * harmonics} (4 per harmonic), got {samples!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    return T


def _rest_rows(n: int, H: int, T: float, start: np.ndarray | None) -> np.ndarray:
    """``R x = 0`` (``= start`` in the last ``n`` rows when given): at rest at ``t = 0``."""
    k, w, eye = np.arange(1, H + 1), 2 * np.pi / T, np.eye(n)
    rows = [np.hstack([np.kron(eye, np.ones(H)), np.zeros((n, n * H + n))])]  # sum a = 0
    rows.append(np.hstack([np.zeros((n, n * H)), np.kron(eye, k), np.zeros((n, n))]))
    if start is not None:  # q(0) = q0 - sum b / (k w)
        rows.append(np.hstack([np.zeros((n, n * H)), np.kron(eye, -1 / (k * w)), eye]))
    return np.vstack(rows)


def _peak(v: Any, scale: np.ndarray) -> Any:
    """The Kreisselmeier-Steinhauser bound on ``max_j |v_ij| / scale_i`` per row ``i``: at
    least the maximum, at most ``log(2 M) / KS_SHARPNESS`` above it."""
    u = ca.horzcat(v, -v) / ca.repmat(ca.DM(scale), 1, 2 * v.shape[1])
    rows = [ca.logsumexp(KS_SHARPNESS * u[i, :].T) for i in range(u.shape[0])]  # stable
    return ca.vertcat(*rows) / KS_SHARPNESS


def _peaks(
    arm: RigidArm, nx: int, sizes: tuple[int, float, int], lim: dict[str, np.ndarray]
) -> ca.Function:
    """``x ->`` the bound (:func:`_peak`) on each limit's use per joint on ``M`` points:
    position, velocity, acceleration, then the torques where limited. Its Jacobian by
    reverse mode (a few rows, many columns; forward mode made it 80 ms a call)."""
    H, T, M = sizes
    n = arm.n_links
    x = ca.MX.sym("x", nx)
    q, qd, qdd = _trajectory(x, n, H, _basis(T, H, np.arange(M) * T / M))
    centre, half = 0.5 * (lim["q_max"] + lim["q_min"]), 0.5 * (lim["q_max"] - lim["q_min"])
    rows = [_peak(q - ca.repmat(ca.DM(centre), 1, M), half)]
    rows += [_peak(qd, lim["qd_max"]), _peak(qdd, lim["qdd_max"])]
    limited = np.flatnonzero(np.isfinite(lim["tau_max"]))
    if limited.size:
        fn = arm.model.inverse_dynamics.map(M)
        tau = fn(q, qd, qdd, ca.repmat(ca.DM(arm.theta), 1, M))[limited.tolist(), :]
        rows.append(_peak(tau, lim["tau_max"][limited]))
    options = {"ad_weight": 1.0, "ad_weight_sp": 1.0}
    return ca.Function("peaks", [x], [ca.vertcat(*rows)], options)


def _nlp(
    arm: RigidArm,
    base: Any,
    sizes: tuple[int, float, int],
    lim: dict[str, np.ndarray],
    start: np.ndarray | None,
    friction: bool,
) -> tuple[dict[str, Any], np.ndarray, np.ndarray, ca.Function]:
    """The NLP ``{x, f, g}``, the bounds of ``g`` and the objective's function: at rest,
    then per joint the bound on each limit's use (:func:`_peak`) on the check grid."""
    H, T, M = sizes
    n = arm.n_links
    x = ca.MX.sym("x", 2 * n * H + n)
    q, qd, qdd = _trajectory(x, n, H, _basis(T, H, np.arange(M) * T / M))
    p = base.rank + (2 * n if friction else 0)
    f = _logdet_gap(p)(_gram(base, n, friction, M)(q, qd, qdd))
    rest = _rest_rows(n, H, T, start)
    g = [ca.mtimes(ca.DM(rest), x), _peaks(arm, x.shape[0], (H, T, CHECK_FINER * M), lim)(x)]
    lbg = [np.zeros(rest.shape[0]) if start is None else np.r_[np.zeros(2 * n), start]]
    ubg = [lbg[0], np.full(g[1].shape[0], 1 - LIMIT_MARGIN)]
    lbg.append(np.full(ubg[1].size, -np.inf))
    nlp = {"x": x, "f": f, "g": ca.vertcat(*g)}
    return nlp, np.concatenate(lbg), np.concatenate(ubg), ca.Function("f", [x], [f])


def _margins(
    arm: RigidArm, ref: FourierReference, lim: dict[str, np.ndarray], timepts: np.ndarray
) -> tuple[tuple[tuple[str, tuple[float, ...]], ...], np.ndarray, np.ndarray, np.ndarray]:
    """Each limit's use per joint on the check grid (``<= 1``: within), and ``q, qd, qdd``."""
    q, qd, qdd = (v.T for v in ref.evaluate(timepts))
    centre, half = 0.5 * (lim["q_max"] + lim["q_min"]), 0.5 * (lim["q_max"] - lim["q_min"])
    tau = arm.inverse_dynamics(q, qd, qdd)
    use = {
        "q": np.max(np.abs(q - centre), axis=0) / half,
        "qd": np.max(np.abs(qd), axis=0) / lim["qd_max"],
        "qdd": np.max(np.abs(qdd), axis=0) / lim["qdd_max"],
        "tau": np.where(
            np.isfinite(lim["tau_max"]), np.max(np.abs(tau), axis=0) / lim["tau_max"], np.nan
        ),
    }
    margins = tuple((key, tuple(float(v) for v in values)) for key, values in use.items())
    return margins, q, qd, qdd


def excitation(
    arm: ArmLike,
    *,
    period: float = 10.0,
    harmonics: int = 5,
    q_min: PerLink | None = None,
    q_max: PerLink | None = None,
    qd_max: PerLink | None = None,
    qdd_max: PerLink | None = None,
    tau_max: PerLink | None = None,
    start: PerLink | None = None,
    friction: bool = True,
    rotor_inertia: bool | None = None,
    samples: int | None = None,
    seed: int = 0,
    max_iter: int = 300,
) -> Excitation:
    """An excitation trajectory optimised for identification (module docstring).

    Parameters
    ----------
    arm : RigidArm or ArmParams
        The prior arm: its base parameters, its torques and its limits.
    period : float
        Period ``T`` of the series, s (> 0); a log of whole periods has no leakage.
    harmonics : int
        Number of harmonics ``H``: frequencies ``k / T``, ``k = 1..H``.
    q_min, q_max : float or sequence, optional
        Position range per joint, rad (default the arm's, ``[-pi, pi]`` where it has none).
    qd_max, qdd_max : float or sequence, optional
        Velocity and acceleration bounds per joint (default the arm's velocity
        limit, else 2 rad/s; 10 rad/s^2).
    tau_max : float or sequence, optional
        Torque bound per joint, N m, on the prior's inverse dynamics (default
        the arm's effort limit; ``inf``: none).
    start : float or sequence, optional
        The position at ``t = 0`` (and at the end of each period); default free.
    friction : bool
        Whether the design's regressor has the Coulomb and offset columns that
        :func:`~controlarm.identify.identify` fits (default True).
    rotor_inertia : bool, optional
        Whether it has the rotor inertias (:func:`~controlarm.arm.base_parameters`).
    samples : int, optional
        Design grid points over a period, ``M`` (default ``max(20 H, 3 p / n)``).
    seed : int
        Seed of the random start.
    max_iter : int
        IPOPT's iteration limit.

    Returns
    -------
    Excitation
        The reference (a :class:`FourierReference`) with the condition numbers,
        IPOPT's status and the limit margins.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.identify import excitation
    >>> exc = excitation(controlarm.planar_arm(), period=4.0, harmonics=3, max_iter=30)
    >>> bool(exc.condition < exc.start_condition)
    True
    """
    t0 = time.perf_counter()
    arm = as_arm(arm)
    n = arm.n_links
    T = _check_arguments(period, harmonics, samples, seed)
    options = {"q_min": q_min, "q_max": q_max, "qd_max": qd_max, "qdd_max": qdd_max}
    lim = _limits(arm, options | {"tau_max": tau_max})
    q_start = None if start is None else as_per_link("start", start, n)
    base = base_parameters(rigid_part(arm), rotor_inertia=rotor_inertia)
    p = base.rank + (2 * n if friction else 0)
    M = samples if samples is not None else max(20 * harmonics, math.ceil(3 * p / n))
    x0 = _start(n, harmonics, T, lim, q_start, seed)
    nlp, lbg, ubg, objective = _nlp(arm, base, (harmonics, T, M), lim, q_start, friction)
    xs, stats = _solve(nlp, lbg, ubg, x0, max_iter)
    return _result(arm, base, lim, (x0, xs), (T, harmonics, M), objective, stats, friction, t0)


def _solve(
    nlp: dict[str, Any], lbg: np.ndarray, ubg: np.ndarray, x0: np.ndarray, max_iter: int
) -> tuple[np.ndarray, dict[str, Any]]:
    """IPOPT with a limited-memory Hessian, quiet; the solution and the solver's stats."""
    options: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": 1e-6,
        "ipopt.acceptable_tol": 1e-3,
        "ipopt.acceptable_obj_change_tol": 1e-3,
        "ipopt.acceptable_iter": 5,
    }
    solver = ca.nlpsol("excitation", "ipopt", nlp, options)
    sol = solver(x0=x0, lbg=lbg, ubg=ubg)
    return np.array(sol["x"], dtype=float).ravel(), dict(solver.stats())


def _reference(x: np.ndarray, n: int, H: int, T: float) -> FourierReference:
    values: dict[str, Any] = {
        "period": (T,),
        "q0": x[2 * n * H :],
        "a": x[: n * H],
        "b": x[n * H : 2 * n * H],
    }
    items = tuple((key, tuple(float(v) for v in np.ravel(a))) for key, a in values.items())
    return FourierReference("fourier", n, items)


def _result(
    arm: RigidArm,
    base: Any,
    lim: dict[str, np.ndarray],
    xs: tuple[np.ndarray, np.ndarray],
    sizes: tuple[float, int, int],
    objective: ca.Function,
    stats: dict[str, Any],
    friction: bool,
    t0: float,
) -> Excitation:
    """The design's result: condition numbers and margins on a grid ten times finer."""
    T, H, M = sizes
    n = arm.n_links
    cols = columns(base, "exact") if friction else None
    timepts = np.arange(10 * M) * T / (10 * M)
    conds = []
    for x in xs:
        ref = _reference(x, n, H, T)
        margins, q, qd, qdd = _margins(arm, ref, lim, timepts)
        if cols is None:
            conds.append(_condition(base.regressor(q, qd, qdd, stacked=True)))
        else:
            conds.append(_condition(cols.matrix(q, qd, qdd).reshape(q.size, -1)))
    within = all(not np.any(np.asarray(use) > 1 + 1e-6) for _, use in margins)
    status = str(stats["return_status"])
    solved = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") or (
        status in ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded")
        and float(objective(xs[1])) < float(objective(xs[0]))
    )
    ok = solved and within
    return Excitation(
        ref.kind,
        n,
        ref.values,
        condition=conds[1],
        start_condition=conds[0],
        objective=float(objective(xs[1])),
        start_objective=float(objective(xs[0])),
        success=ok,
        message=status,
        iterations=int(stats["iter_count"]),
        seconds=time.perf_counter() - t0,
        margins=margins,
    )
