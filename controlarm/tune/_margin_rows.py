r"""The NLP's phase- and gain-margin rows: the margins themselves, read off the
frequency grid at the crossings, smooth in the loop's parameters.

A joint loop ``L`` has phase margin ``PM >= phi`` (``control.stability_margins``'
definition, every crossover on the side python-control measures) when at every
gain crossover, ``|L(jw)| = 1``, the angle ``psi`` between ``-L`` and the positive
real axis (``-L / |L| = exp(j psi)``) has ``|psi| >= phi``; it has gain margin
``|GM| >= G`` dB (the check takes the margin's size: increase or decrease) when at
every phase crossover, ``L`` on the negative real axis (``psi = 0``, ``w = 0``
included), ``|ln |L|| >= g = G ln(10) / 20``. A disk around -1 asks for more: it
also keeps away the points inside the unit circle near -1, past the crossover.

From ``S = 1 / (1 + L)`` on a log-spaced grid ``u_k = ln w_k`` this module takes,
per node, ``a = ln |L|`` and ``(c, s) = (cos psi, sin psi)``, and per grid interval
``[u_k, u_{k+1}]`` the cubic through the four nearest nodes of each (Lagrange, in
the interval's own coordinate ``t``, 0 at ``u_k`` and 1 at ``u_{k+1}``). The
crossing is the root of that cubic (of ``a`` for a gain crossover, of ``s`` for a
phase crossover): three Newton steps from the chord's root, damped where the
cubic is flat (the chord's root taken into (-1, 2) and each step into +-0.5 by a
``tanh``: ``t`` stays bounded, the roots unchanged). At the root the other
cubics give the crossing's value, each ``<= 0`` where the margin holds:

- gain crossover: ``v = (cos psi - cos phi) / sin phi`` with ``cos psi`` from the
  interpolated ``(c, s)`` normalised (near the limit ``v ~ phi - |psi|``, rad);
- phase crossover: ``v = (1 - (a / g)^2) / 2`` (near the limit ``v ~ 1 - |a| / g``,
  the shortfall relative to the limit), and at ``w = 0`` (the grid's first node,
  as in :data:`CROSSING_OMEGA`) the same where ``L(0)`` is on the negative real
  axis (``c > 0.9`` there: a PD held up against gravity; a PID's ``S(0) = 0``, ``L``
  infinite, has ``c = 0``).

Each interval's entry is ``v + 0.05 ln W``, ``W`` how much its root is a crossing:
within the interval (``t`` in ``[-0.2, 1.2]``, logistic edges of width 0.04: a
crossing at a node counts in both of its intervals), the cubic's residual there
small (``exp(-(p(t) / 0.01)^2)``: a dip of ``|L|`` that turns back short of 1, or
a resonance the cubic cannot follow, is no crossing), and for a phase crossover
``c > 0`` (the negative, not the positive, real axis; logistic, width 0.02). A
weight of ``e^-20`` takes 1 off an entry, while a genuine crossing loses less than
``1e-3``. The joint's row at a pose is the log-sum-exp ``(1/b) ln sum e^{b x}``
(``b`` = 200) of the entries and of -3: the largest entry, a little above it where
two crossings count (by at most ``ln 2 / b``), -3 where the loop has no crossing
(an infinite margin). Every ingredient is smooth; where a crossing appears or
vanishes (a tangency) its entry falls away with the residual's weight.

The interpolation's error is of order ``h^4`` in the grid step ``h``: with the
default 16 points per decade (:data:`CROSSING_OMEGA`) it was 0.2 deg or less on
``pid_quintic``'s 375 loops at 5 x 5 x 5 poses with a phase margin below 60 deg,
against up to 16 deg at 8 per decade. Crossings below the grid's first or above
its last frequency are not seen (except the phase crossover at ``w = 0``), nor is
one inside a resonance too sharp for the cubics (its residual's weight takes it out:
on ``pid_quintic``, phase crossovers at 2.5-3 rad/s where ``|L|`` is 35-45 dB). The
rows do not bound the closed loop's poles: the exact check does.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

__all__ = ["CROSSING_OMEGA", "crossing_function", "crossing_row"]

CROSSING_OMEGA = (0.0, *(float(w) for w in np.geomspace(0.1, 1e4, 81)))
"""The phase- and gain-margin rows' frequency grid, rad/s: ``w = 0``, then 81 points,
16 per decade, from 0.1 to 1e4."""

_SHARPNESS = 200.0  # b of the log-sum-exp over the crossings
_WEIGHT = 0.05  # an entry is v + 0.05 ln W: a weight of e^-20 takes 1 (rad, ln) off it
_NO_CROSSING = -3.0  # the row of a loop without any crossing on the grid
_EDGE, _EDGE_WIDTH = 0.2, 0.04  # a root counts for t in [-0.2, 1.2], logistic edges
_RESIDUAL = 0.01  # the cubic's residual at a genuine root is far below this
_NEWTON = 3  # Newton steps from the chord's root
_DAMP = 1e-3  # Newton's step p p' / (p'^2 + damp^2)
_TINY = 1e-30
_NEGATIVE_AXIS = 0.02  # the logistic width of c > 0 at a phase crossover


def _log_sigmoid(x: ca.SX) -> ca.SX:
    """``ln(1 / (1 + e^-x))`` without overflow."""
    return ca.fmin(x, 0) - ca.log1p(ca.exp(-ca.fabs(x)))


def _clamp(t: ca.SX) -> ca.SX:
    """``t`` smoothly into (-1, 2), monotonic (the chord's root, before Newton)."""
    return 0.5 + 1.5 * ca.tanh((t - 0.5) / 1.5)


def _step(dt: ca.SX) -> ca.SX:
    """A Newton step smoothly within +-0.5 (its zeros, the roots, unchanged)."""
    return 0.5 * ca.tanh(dt / 0.5)


def _root(coef: ca.SX, y: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The interval's root of the cubic of ``y`` (see the module's docstring) and the
    cubic's residual there. ``y[1], y[2]`` are the interval's ends (see :func:`_stencils`)."""
    d = y[1] - y[2]
    t = _clamp(y[1] * d / (d**2 + _DAMP**2))
    for _ in range(_NEWTON):
        p, dp = _cubic(coef, y, t)
        t = t - _step(p * dp / (dp**2 + _DAMP**2))
    return t, _cubic(coef, y, t)[0]


def _stencils(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per interval ``k`` of the grid ``u``, the nodes of its cubic ((4, K-1) indices:
    ``k-1 .. k+2``, shifted inside the grid at its ends, ordered so that the second and
    third are the interval's ends) and the cubic's coefficients ((16, K-1): entry ``4 m
    + i`` is the weight of node ``i`` in the coefficient of ``t^m``)."""
    nodes, coefs = [], []
    for k in range(u.size - 1):
        j = min(max(k - 1, 0), u.size - 4)
        stencil = list(range(j, j + 4))
        rest = [i for i in stencil if i not in (k, k + 1)]
        order = [rest[0], k, k + 1, rest[1]]
        t = (u[order] - u[k]) / (u[k + 1] - u[k])
        nodes.append(order)
        coefs.append(np.linalg.inv(np.vander(t, 4, increasing=True)).ravel())
    return np.array(nodes).T, np.array(coefs).T


def _cubic(coef: ca.SX, y: ca.SX, t: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The cubic through the stencil's values ``y`` (4,) at ``t``, and its slope
    (``coef`` as :func:`_stencils` gives it)."""
    c = [ca.dot(coef[4 * m : 4 * m + 4], y) for m in range(4)]
    p = c[0] + t * (c[1] + t * (c[2] + t * c[3]))
    dp = c[1] + t * (2 * c[2] + t * 3 * c[3])
    return p, dp


@functools.lru_cache(maxsize=4)
def _interval_function(kind: str) -> ca.Function:
    """``(a, c, s) at the stencil (4, 1) each, coef (16, 1), limit -> entry``: the
    interval's crossing value plus ``_WEIGHT ln W`` (see the module's docstring)."""
    ya, yc, ys = ca.SX.sym("a", 4), ca.SX.sym("c", 4), ca.SX.sym("s", 4)
    coef, lim = ca.SX.sym("coef", 16), ca.SX.sym("limit")
    t, res = _root(coef, ya if kind == "phase" else ys)
    cc = _cubic(coef, yc, t)[0]
    if kind == "phase":  # |L| = 1: a = 0
        ss = _cubic(coef, ys, t)[0]
        cos_psi = cc / ca.sqrt(cc**2 + ss**2 + _TINY)
        entry = (cos_psi - ca.cos(lim)) / ca.sin(lim) + _WEIGHT * _inside(t, res)
    else:  # L on the negative real axis: s = 0, c > 0
        entry = _gain_value(_cubic(coef, ya, t)[0], lim)
        entry += _WEIGHT * (_inside(t, res) + _log_sigmoid(cc / _NEGATIVE_AXIS))
    return ca.Function(f"{kind}_crossing", [ya, yc, ys, coef, lim], [entry])


@functools.lru_cache(maxsize=1)
def _polar_function() -> ca.Function:
    """``(Re S, Im S) -> (a, c, s)`` at one frequency (:func:`_polar`)."""
    re, im = ca.SX.sym("re"), ca.SX.sym("im")
    return ca.Function("loop_polar", [re, im], list(_polar(re, im)))


@functools.lru_cache(maxsize=1)
def _dc_function() -> ca.Function:
    """``(a, c, limit) -> entry`` of the phase crossover at ``w = 0``."""
    a, c, lim = ca.SX.sym("a"), ca.SX.sym("c"), ca.SX.sym("limit")
    entry = _gain_value(a, lim) + _WEIGHT * _log_sigmoid((c - 0.9) / 0.02)
    return ca.Function("dc_crossing", [a, c, lim], [entry])


@functools.lru_cache(maxsize=16)
def crossing_function(omega: tuple[float, ...], kind: str) -> ca.Function:
    """``(Re S, Im S) (W, 1), limit -> row``: one joint's phase-margin (``kind =
    "phase"``, ``limit`` the margin in rad) or gain-margin (``"gain"``, ``limit`` its
    ``ln``) row at one pose (see the module's docstring), ``<= 0`` where the margin
    holds at every crossing on the grid ``omega`` (rad/s, increasing, at least 4
    positive ones after an optional ``w = 0``, which gives the phase crossover there;
    without it the first node stands for ``w = 0``). Built of small functions mapped
    over the frequencies and the intervals, so that its code stays small."""
    if kind not in ("phase", "gain"):
        raise ValueError(f"kind must be 'phase' or 'gain', got {kind!r}")
    w = np.asarray(omega, dtype=float)
    dc = int(w.size > 0 and w[0] == 0.0)  # the index of the first positive frequency
    if w.size - dc < 4 or not np.all(np.diff(w) > 0):
        raise ValueError(f"omega must be at least 4 increasing frequencies, got {omega!r}")
    nodes, coef = _stencils(np.log(w[dc:]))
    n_int = nodes.shape[1]
    re, im, lim = ca.MX.sym("re", w.size), ca.MX.sym("im", w.size), ca.MX.sym("limit")
    a, c, s = (v.T for v in _polar_function().map(w.size, "serial")(re.T, im.T))
    flat = list((nodes + dc).T.ravel())  # interval by interval, the stencil's 4 nodes
    st = [ca.reshape(v[flat], 4, n_int) for v in (a, c, s)]
    entries = _interval_function(kind).map(n_int, "serial")(*st, ca.DM(coef), lim)
    if kind == "gain":  # w = 0, where L is real: on its negative axis if c there is near 1
        entries = ca.horzcat(entries, _dc_function()(a[0], c[0], lim))
    x = ca.vertcat(entries.T, _NO_CROSSING)
    top = ca.mmax(x)
    row = top + ca.log(ca.sum1(ca.exp(_SHARPNESS * (x - top)))) / _SHARPNESS
    return ca.Function(f"{kind}_margin_row", [re, im, lim], [row])


def _polar(re: ca.SX, im: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``a = ln |L|`` and ``(c, s) = -L / |L|`` from ``S = re + j im``: ``L = N / |S|^2``
    with ``N = (1 - S) conj(S) = (re - |S|^2) - j im``."""
    S2 = re**2 + im**2
    Nr, Ni = re - S2, -im
    N2 = Nr**2 + Ni**2
    a = 0.5 * ca.log(N2 + _TINY) - ca.log(S2 + _TINY)
    rn = ca.sqrt(N2 + _TINY)
    return a, -Nr / rn, -Ni / rn


def _inside(t: ca.SX, res: ca.SX) -> ca.SX:
    """The log-weight of a root: within the interval (with its edges), the residual small."""
    inside = _log_sigmoid((t + _EDGE) / _EDGE_WIDTH) + _log_sigmoid((1 + _EDGE - t) / _EDGE_WIDTH)
    return inside - (res / _RESIDUAL) ** 2


def _gain_value(a: ca.SX, g: ca.SX) -> ca.SX:
    """``(1 - (a / g)^2) / 2`` (``~ 1 - |a| / g``) at a phase crossover, ``a = ln |L|``."""
    return 0.5 * (1 - (a / g) ** 2)


def crossing_row(
    sensitivity: np.ndarray, omega: tuple[float, ...], kind: str, limit: float
) -> float:
    """The row of :func:`crossing_function` in numbers: ``sensitivity`` is ``S(j w)``
    (complex, one per frequency of ``omega``), ``limit`` the margin in deg (``kind =
    "phase"``) or dB (``"gain"``).

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from controlarm.tune._margin_rows import CROSSING_OMEGA, crossing_row
    >>> L = ct.tf([6.0], [0.1, 1.2, 2.1, 1.0])  # 6 / ((s + 1)^2 (0.1 s + 1))
    >>> round(float(20 * np.log10(ct.stability_margins(L)[0])), 2)  # dB
    12.11
    >>> S = ct.frequency_response(ct.feedback(1, L), CROSSING_OMEGA).complex.ravel()
    >>> [crossing_row(S, CROSSING_OMEGA, "gain", g) < 0 for g in (6.0, 12.0, 12.2)]
    [True, True, False]
    """
    S = np.asarray(sensitivity, dtype=complex).ravel()
    if S.size != len(omega):
        raise ValueError(f"sensitivity must have {len(omega)} values, got {S.size}")
    if kind == "phase":
        lim = math.radians(limit)
    elif kind == "gain":
        lim = limit * math.log(10) / 20
    else:
        raise ValueError(f"kind must be 'phase' or 'gain', got {kind!r}")
    fn = crossing_function(tuple(float(w) for w in omega), kind)
    return float(fn(S.real, S.imag, lim))
