"""The measurement options shared by step metrics, comparisons and envelopes, checked."""

from __future__ import annotations

from typing import Literal

from .._validation import did_you_mean

Band = Literal["reference", "final"]
_BANDS = ("reference", "final")


def _check_band(band: str) -> Band:
    if band not in _BANDS:
        raise ValueError(
            f"band must be 'reference' or 'final', got {band!r}{did_you_mean(str(band), _BANDS)}"
        )
    return band  # type: ignore[return-value]  # a str, but checked against _BANDS above


def _check_threshold(value: float) -> float:
    value = float(value)
    if not 0.0 < value < 1.0:
        raise ValueError(f"settling_threshold must be in (0, 1), got {value}")
    return value


def _check_rise_limits(limits: tuple[float, float]) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in limits)
    except (TypeError, ValueError):
        raise ValueError(f"rise_limits must be two numbers (low, high), got {limits!r}") from None
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"rise_limits must satisfy 0 <= low < high <= 1, got {limits!r}")
    return lo, hi
