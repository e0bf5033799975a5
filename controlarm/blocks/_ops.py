"""Non-smooth operations written once, with an optional smooth approximation.

The exact forms are what simulation uses. Tuning needs derivatives, so the
optimiser works on smooth approximations of width ``smooth`` (0 = exact);
every tuned result is verified again with the exact forms.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["clip", "clip_c1", "smooth_abs", "smooth_max", "smooth_min", "step_gate"]


def smooth_max(a, b, smooth: float = 0.0):
    """``max(a, b)``; smooth: ``(a + b + sqrt((a - b)^2 + s^2)) / 2``."""
    if smooth <= 0:
        return ca.fmax(a, b)
    return 0.5 * (a + b + ca.sqrt((a - b) ** 2 + smooth**2))


def smooth_min(a, b, smooth: float = 0.0):
    """``min(a, b)``; smooth: ``(a + b - sqrt((a - b)^2 + s^2)) / 2``."""
    if smooth <= 0:
        return ca.fmin(a, b)
    return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + smooth**2))


def clip(x, lo, hi, smooth: float = 0.0):
    """Saturate ``x`` to ``[lo, hi]`` (elementwise)."""
    return smooth_min(smooth_max(x, lo, smooth), hi, smooth)


def clip_c1(x, lo, hi, smooth: float = 0.0):
    """Saturate ``x`` to ``[lo, hi]``; smooth: exact except within ``s`` of each corner,
    where a parabola joins the line and the limit (continuous slope).

    Unlike :func:`clip`'s smooth form, which is below the line everywhere (by 3.5 %
    of the range at the middle of ``[-1, 1]`` with ``s = 1``, with 69 % of its
    slope), this one is the line itself on ``[lo + s, hi - s]``: a loop that comes
    to rest inside the range has the same rest point and linearisation as the
    exact one. Needs ``2 s <= hi - lo``.
    """
    if smooth <= 0:
        return ca.fmin(ca.fmax(x, lo), hi)
    s = smooth
    low = ca.if_else(x > lo + s, x, ca.if_else(x < lo - s, lo, x + (x - lo - s) ** 2 / (4 * s)))
    return ca.if_else(
        low < hi - s, low, ca.if_else(low > hi + s, hi, low - (low - hi + s) ** 2 / (4 * s))
    )


def smooth_abs(x, smooth: float = 0.0):
    """``|x|``; smooth: ``sqrt(x^2 + s^2) - s``."""
    if smooth <= 0:
        return ca.fabs(x)
    return ca.sqrt(x**2 + smooth**2) - smooth


def step_gate(x, smooth: float = 0.0):
    """1 where ``x > 0`` else 0; smooth: ``(1 + tanh(x / s)) / 2``."""
    if smooth <= 0:
        return ca.if_else(x > 0, 1, 0)
    return 0.5 * (1 + ca.tanh(x / smooth))
