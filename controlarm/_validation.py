"""Input validation shared by every public factory.

Errors name the parameter, what was expected and what was received, and
unknown names get a close-match suggestion, as CasADi does.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping

import numpy as np

from ._typing import ArrayLike

__all__ = [
    "as_per_link",
    "check_finite",
    "did_you_mean",
    "reject_unknown",
]


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest choice, or ``""``."""
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def reject_unknown(kind: str, names: Iterable[str], known: Iterable[str]) -> None:
    """Raise ``ValueError`` naming the first unknown name and the known ones.

    Parameters
    ----------
    kind : str
        What the names are, e.g. ``"parameter key"``; used in the message.
    names : iterable of str
        Names received.
    known : iterable of str
        Names accepted.
    """
    known = list(known)
    for name in names:
        if name not in known:
            raise ValueError(
                f"unknown {kind} {name!r}{did_you_mean(name, known)}; "
                f"known: {', '.join(sorted(known)) or 'none'}"
            )


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise ``ValueError`` if it is NaN or infinite."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def as_per_link(
    name: str,
    value: ArrayLike,
    n: int | None = None,
    *,
    minimum: float | None = None,
    strict: bool = False,
    allow_scalar: bool = True,
) -> np.ndarray:
    """Convert a gain or parameter given per link into a float vector.

    Parameters
    ----------
    name : str
        Parameter name for messages.
    value : float or sequence of float
        One value per link, or one value for all links if ``allow_scalar``.
    n : int, optional
        Number of links expected; a scalar is broadcast to it.
    minimum : float, optional
        Lower bound on every entry.
    strict : bool
        If true the bound is strict (``> minimum``), else ``>= minimum``.
    allow_scalar : bool
        Whether a scalar is broadcast to ``n`` entries.

    Returns
    -------
    ndarray of shape (n,)
    """
    if value is None or isinstance(value, (Mapping, str)):
        raise ValueError(f"{name} must be a number or a sequence of numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number or a sequence of numbers, got {value!r}"
        ) from None
    if arr.ndim == 0:
        if not allow_scalar or n is None:
            raise ValueError(f"{name} must be a sequence with one entry per link, got {value!r}")
        arr = np.full(n, float(arr))
    elif arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise ValueError(f"{name} must have {n} entries (one per link), got {arr.size}")
    for i, v in enumerate(arr):
        if not math.isfinite(v):
            raise ValueError(f"{name}[{i}] (link {i + 1}) must be finite, got {v}")
        if minimum is not None and (v <= minimum if strict else v < minimum):
            rel = (
                "positive"
                if strict and minimum == 0
                else ("non-negative" if minimum == 0 else f"{'>' if strict else '>='} {minimum}")
            )
            raise ValueError(f"{name}[{i}] (link {i + 1}) must be {rel}, got {v}")
    return arr


def as_joint_values(label: str, value: object, n: int, *, allow_nan: bool = False) -> np.ndarray:
    """Per-joint numbers, one for every joint or one scalar for all, that may be infinite
    (no limit) and, with ``allow_nan``, NaN (unknown): converted to shape ``(n,)``; a
    ``ValueError`` names ``label`` and what was received."""
    if value is None or isinstance(value, (str, bytes)):
        raise ValueError(f"{label} must be a number or one number per joint, got {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{label} must be a number or one number per joint, got {value!r}"
        ) from None
    arr = np.full(n, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (n,):
        raise ValueError(f"{label} must have {n} entries (one per joint), got shape {arr.shape}")
    if not allow_nan and np.any(np.isnan(arr)):
        raise ValueError(f"{label} must be numbers, got {arr.tolist()}")
    return arr
