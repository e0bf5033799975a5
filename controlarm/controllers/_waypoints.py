"""Joint-space trajectories through waypoints: quintic or trapezoidal-velocity segments.

:func:`waypoints` returns a :class:`~controlarm.Reference` like :func:`step`,
:func:`ramp` and :func:`quintic`, so :func:`~controlarm.simulate`
(through :meth:`Reference.inputs_for`), :meth:`Reference.system` and the tuner
take it unchanged. The arm comes to rest at every waypoint: each segment is a
rest-to-rest move, which makes the waypoints, the peak velocities and the peak
accelerations exact and known in closed form.

The CasADi expression is a sum of one windowed piece per segment (each piece
is zero before its segment and its full displacement after it), so its size
grows linearly with the number of waypoints.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._typing import ArrayLike, PerLink
from .._validation import as_per_link, check_finite, did_you_mean
from ._references import Reference

__all__ = ["KINDS", "waypoint_expressions", "waypoints"]

#: the :attr:`Reference.kind` of each profile
KINDS = {"quintic": "quintic_waypoints", "trapezoidal": "trapezoidal_waypoints"}

#: relative slack when given times are checked against the limits (rounding only)
RTOL = 1e-9

# peak |s'| and |s''| of s = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1]
_QUINTIC_PEAK_V = 15 / 8
_QUINTIC_PEAK_A = 10 / math.sqrt(3)


def waypoints(
    q_list: ArrayLike,
    *,
    times: ArrayLike | None = None,
    v_max: PerLink | None = None,
    a_max: PerLink | None = None,
    profile: str = "quintic",
    start_time: float | None = None,
) -> Reference:
    """A joint-space move through waypoints, at rest at each, holding at the last.

    Segment ``i`` goes from ``q_list[i]`` at ``times[i]`` to ``q_list[i + 1]``
    at ``times[i + 1]``; every joint starts and ends the segment together (all
    joints are synchronised to the slowest) and at rest. Before ``times[0]`` the
    reference holds ``q_list[0]``, after ``times[-1]`` it holds ``q_list[-1]``.

    ``profile="quintic"``: ``q = q_i + d s(tau)``, ``d = q_{i+1} - q_i``,
    ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``tau = (t - t_i) / T``: a straight
    line in joint space, position C2 (velocity and acceleration zero at every
    waypoint). Peaks per joint: ``|qd| = 15/8 |d| / T``,
    ``|qdd| = 10/sqrt(3) |d| / T^2``.

    ``profile="trapezoidal"``: per joint, constant acceleration ``+a`` for
    ``t_a``, cruise at ``v = a t_a``, constant deceleration for ``t_a``
    (``|d| = a t_a (T - t_a)``); a triangle (``t_a = T / 2``) when the segment
    is too short to reach the cruise velocity. Position C1; the acceleration
    jumps. Each joint takes the profile of lowest acceleration whose velocity
    stays within ``v_max`` (``t_a = min(T/2, T - |d| / v_max)``, with ``t_a``
    no shorter than ``a_max`` allows); at the minimum time of a joint this is
    its only feasible profile, full acceleration then full velocity.

    Without ``times``, each segment takes the shortest duration that meets
    ``v_max`` and ``a_max`` for every joint: for quintic
    ``max(15/8 |d| / v_max, sqrt(10/sqrt(3) |d| / a_max))``; for trapezoidal
    ``|d| / v_max + v_max / a_max``, or ``2 sqrt(|d| / a_max)`` (triangle)
    when ``|d| <= v_max^2 / a_max``. With both ``times`` and limits, the times
    are checked against the limits (to a relative 1e-9).

    Parameters
    ----------
    q_list : array_like, shape (k, n)
        ``k >= 2`` waypoints of ``n`` joint angles, rad. For one link pass a
        column, ``[[0.0], [1.0]]``.
    times : array_like, shape (k,), optional
        The time of each waypoint, s, strictly increasing. If omitted, the
        durations come from ``v_max`` and ``a_max``.
    v_max : float or sequence, optional
        Velocity limit per joint, rad/s (> 0). None: no limit.
    a_max : float or sequence, optional
        Acceleration limit per joint, rad/s^2 (> 0). None: no limit. A
        trapezoidal profile without ``times`` needs it.
    profile : {"quintic", "trapezoidal"}
        The shape of every segment.
    start_time : float, optional
        The time of the first waypoint when ``times`` is omitted (default 0).

    Returns
    -------
    Reference
        Of kind ``"quintic_waypoints"`` or ``"trapezoidal_waypoints"``;
        ``dict(ref.values)`` holds ``"times"`` (k), ``"waypoints"`` (k n,
        row by row) and, for trapezoidal, ``"accel_time"`` (``t_a``,
        (k - 1) n, row by row).

    Raises
    ------
    ValueError
        On a bad shape, a value that is not finite, times that do not
        increase, a limit that is not positive, or times too short for the
        limits (the message names the segment and the joint).

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.controllers import waypoints
    >>> ref = waypoints([[0.0, 0.0], [1.0, -0.5], [0.5, 0.5]], v_max=1.0, a_max=2.0,
    ...                 profile="trapezoidal")
    >>> np.round(dict(ref.values)["times"], 3).tolist()
    [0.0, 1.5, 3.0]
    >>> ref([0.0, 1.5, 10.0]).round(12).tolist()
    [[0.0, 1.0, 0.5], [0.0, -0.5, 0.5]]
    """
    q = _as_waypoints(q_list)
    k, n = q.shape
    if not isinstance(profile, str) or profile not in KINDS:
        raise ValueError(
            f"profile must be 'quintic' or 'trapezoidal', got {profile!r}"
            f"{did_you_mean(str(profile), KINDS)}"
        )
    v = _limit("v_max", v_max, n)
    a = _limit("a_max", a_max, n)
    d = np.diff(q, axis=0)
    t_min = _min_times(profile, d, v, a)
    if times is None:
        start = 0.0 if start_time is None else check_finite("start_time", start_time)
        tk = _planned_times(profile, t_min, v, a, start)
    else:
        if start_time is not None:
            raise ValueError(
                f"start_time is times[0] when times are given; got start_time = {start_time}"
            )
        tk = _as_times(times, k)
        _check_times(tk, d, t_min, v, a)
    values: dict[str, np.ndarray] = {"times": tk, "waypoints": q.ravel()}
    if profile == "trapezoidal":
        values["accel_time"] = _accel_times(d, np.diff(tk), v, a).ravel()
    return Reference(
        KINDS[profile],
        n,
        tuple((key, tuple(float(x) for x in val)) for key, val in values.items()),
    )


def _as_waypoints(q_list: ArrayLike) -> np.ndarray:
    """``q_list`` as a float array of shape (k, n), k >= 2, every entry finite."""
    try:
        q = np.asarray(q_list, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"q_list must be an array of shape (k, n) of numbers, got {q_list!r}"
        ) from None
    if q.ndim != 2 or q.shape[0] < 2 or q.shape[1] < 1:
        hint = "; for one link pass a column, [[q0], [q1], ...]" if q.ndim == 1 else ""
        raise ValueError(
            f"q_list must have shape (k, n) with k >= 2 waypoints of n >= 1 joints, "
            f"got shape {q.shape}{hint}"
        )
    for (i, j), x in np.ndenumerate(q):
        if not math.isfinite(x):
            raise ValueError(
                f"q_list[{i}][{j}] (waypoint {i}, link {j + 1}) must be finite, got {x}"
            )
    return q


def _as_times(times: ArrayLike, k: int) -> np.ndarray:
    """``times`` as a float array of k finite, strictly increasing entries."""
    try:
        tk = np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"times must be a sequence of {k} numbers, got {times!r}") from None
    if tk.shape != (k,):
        raise ValueError(
            f"times must have shape ({k},), one time per waypoint, got shape {tk.shape}"
        )
    for i, x in enumerate(tk):
        check_finite(f"times[{i}]", x)
    for i in range(1, k):
        if not tk[i] > tk[i - 1]:
            raise ValueError(
                f"times must increase strictly, got times[{i}] = {tk[i]} "
                f"after times[{i - 1}] = {tk[i - 1]}"
            )
    return tk


def _limit(name: str, value: PerLink | None, n: int) -> np.ndarray:
    """A per-joint limit, strictly positive; ``inf`` for every joint if None."""
    if value is None:
        return np.full(n, math.inf)
    return as_per_link(name, value, n, minimum=0, strict=True)


def _min_times(profile: str, d: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The shortest duration of each segment (rows) for each joint (columns), s.

    Zero where a joint does not move or has no limit that binds.
    """
    dist = np.abs(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        if profile == "quintic":
            return np.maximum(_QUINTIC_PEAK_V * dist / v, np.sqrt(_QUINTIC_PEAK_A * dist / a))
        triangle = 2 * np.sqrt(dist / a)
        cruise = dist / v + np.where(np.isinf(a), 0.0, v / a)
        reaches = dist > np.where(np.isinf(a), 0.0, v**2 / a)  # v_max is reached
        return np.where(reaches, cruise, triangle)


def _planned_times(
    profile: str, t_min: np.ndarray, v: np.ndarray, a: np.ndarray, start: float
) -> np.ndarray:
    """Waypoint times from the minimum durations, the first at ``start``."""
    if np.all(np.isinf(v)) and np.all(np.isinf(a)):
        raise ValueError("give times, or v_max and/or a_max to compute them; got none of them")
    if profile == "trapezoidal" and np.all(np.isinf(a)):
        raise ValueError(
            "profile='trapezoidal' without times needs a_max: with v_max alone "
            "the shortest move has an infinite acceleration"
        )
    durations = t_min.max(axis=1)
    for i, T in enumerate(durations):
        if not T > 0:
            raise ValueError(
                f"segment {i}: q_list[{i}] and q_list[{i + 1}] are equal, so it takes "
                "no time; give times to hold there"
            )
    return start + np.concatenate([[0.0], np.cumsum(durations)])


def _check_times(
    tk: np.ndarray, d: np.ndarray, t_min: np.ndarray, v: np.ndarray, a: np.ndarray
) -> None:
    """Raise naming the first segment and joint whose given duration breaks a limit."""
    T = np.diff(tk)
    short = T[:, None] < t_min * (1 - RTOL)
    if not short.any():
        return
    i, j = (int(x) for x in np.argwhere(short)[0])
    limits = ", ".join(
        f"{name}[{j}] = {lim[j]:g}"
        for name, lim in (("v_max", v), ("a_max", a))
        if math.isfinite(lim[j])
    )
    raise ValueError(
        f"segment {i} (times[{i}] = {tk[i]:g} to times[{i + 1}] = {tk[i + 1]:g}), "
        f"joint {j} (link {j + 1}): moving {abs(d[i, j]):g} rad within {limits} needs at "
        f"least {t_min[i, j]:.6g} s, the times give {T[i]:.6g} s"
    )


def _accel_times(d: np.ndarray, T: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``t_a`` of each segment and joint: the lowest acceleration within ``v_max``.

    ``t_a = min(T/2, T - |d| / v_max)``, raised to the shortest ``t_a`` that
    ``a_max`` allows (``t_a (T - t_a) = |d| / a_max``, solved without
    cancellation) if rounding took it below.
    """
    dist = np.abs(d)
    Tb = np.broadcast_to(T[:, None], d.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.minimum(Tb / 2, Tb - dist / v)
        area = np.where(np.isinf(a), 0.0, dist / a)  # t_a (T - t_a) at full acceleration
        disc = np.sqrt(np.maximum(Tb**2 - 4 * area, 0.0))
        lowest = np.where(area > 0, 2 * area / (Tb + disc), 0.0)
    ta = np.maximum(ta, np.minimum(lowest, Tb / 2))
    if np.any(ta <= 0):
        i, j = (int(x) for x in np.argwhere(ta <= 0)[0])
        raise ValueError(
            f"segment {i}, joint {j} (link {j + 1}): moving {dist[i, j]:g} rad in "
            f"{T[i]:g} s at v_max[{j}] = {v[j]:g} needs an infinite acceleration; "
            f"give a_max, or more than {dist[i, j] / v[j]:g} s"
        )
    return ta


def waypoint_expressions(ref: Reference, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``q_ref``, ``qd_ref``, ``qdd_ref`` of a waypoint reference as expressions of ``t``.

    Called by :meth:`Reference.expressions` for the kinds in :data:`KINDS`.

    Parameters
    ----------
    ref : Reference
        A reference made by :func:`waypoints`.
    t : casadi.SX
        Time, a scalar symbol.

    Returns
    -------
    tuple of casadi.SX
        Position, velocity and acceleration, each of shape (n, 1).
    """
    values = dict(ref.values)
    tk = np.array(values["times"])
    q = np.array(values["waypoints"]).reshape(tk.size, ref.n)
    pieces = _quintic_piece if ref.kind == KINDS["quintic"] else _trapezoid_piece
    accel_time = np.array(values.get("accel_time", np.zeros(q.size - ref.n)))
    accel_time = accel_time.reshape(tk.size - 1, ref.n)
    pos, vel, acc = ca.SX(ca.DM(q[0])), ca.SX.zeros(ref.n), ca.SX.zeros(ref.n)
    for i in range(tk.size - 1):
        p, v, a = pieces(t, tk[i], tk[i + 1] - tk[i], q[i + 1] - q[i], accel_time[i])
        pos, vel, acc = pos + p, vel + v, acc + a
    return pos, vel, acc


def _quintic_piece(
    t: ca.SX, t0: float, T: float, d: np.ndarray, _ta: np.ndarray
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Segment ``[t0, t0 + T]``: 0 before, ``d`` after, ``d s(tau)`` inside."""
    tau = ca.fmin(ca.fmax((t - t0) / T, 0), 1)  # s' and s'' vanish at 0 and 1 exactly
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    D = ca.DM(d)
    return D * s, D * ds, D * dds


def _trapezoid_piece(
    t: ca.SX, t0: float, T: float, d: np.ndarray, ta: np.ndarray
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Segment ``[t0, t0 + T]`` with acceleration phases ``ta`` per joint.

    With ``u`` the time into the segment (clipped to ``[0, T]``),
    ``u1 = min(u, ta)`` and ``w = min(T - u, ta)``: velocity
    ``acc (u1 + w - ta)``; position ``acc u1 (u - u1 / 2)`` until the
    deceleration starts, then ``d - acc w^2 / 2`` (exactly ``d`` at the end).
    """
    acc = ca.DM(d / (ta * (T - ta)))
    D, TA = ca.DM(d), ca.DM(ta)
    r = t - t0
    u = ca.fmin(ca.fmax(r, 0), T)
    u1 = ca.fmin(u, TA)
    w = ca.fmin(T - u, TA)
    decelerating = w < TA
    pos = ca.if_else(decelerating, D - acc * w**2 / 2, acc * u1 * (u - u1 / 2))
    vel = acc * (u1 + w - TA)
    phase = (r > 0) * (r < TA) - (r > T - TA) * (r < T)
    return pos, vel, acc * phase
