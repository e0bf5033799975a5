"""What a tuned loop must do: the requirements of a tuning problem."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Requirements"]


def _positive_or_none(name: str, value: Any) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or None, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return v


@dataclass(frozen=True)
class Requirements:
    """Step-response requirements, as envelopes in the style of Simulink Design Optimization.

    Every bound applies to every link (``None`` switches it off); percentages
    are of the step size, times in seconds from the step.

    Parameters
    ----------
    overshoot : float or None
        Largest overshoot, % (default 2).
    undershoot : float or None
        Largest undershoot (motion against the step), % (default 2).
    rise_time : float or None
        The response must have reached 90 % of the step by this time.
    settling_time : float or None
        From this time on the response stays within ``settling_band`` of the
        reference. None (default): no fixed bound, but see
        :attr:`SolverOptions.minimize_settling`.
    settling_band : float
        Half-width of the settling band, fraction of the step (default 0.02).
    steady_state_error : float or None
        Largest error at the end of the run, % of the step (None, the
        default: no bound; a PID tuned without one may leave an offset inside
        the settling band and use little integral action).
    tau_max : float or tuple of float
        Largest joint torque, N m (default 100), one value or one per joint,
        the word the controllers use for their limit. Every problem has one:
        without it the gains run to their bounds. A controller with a
        saturation block at this limit meets it by construction.
    """

    overshoot: float | None = 2.0
    undershoot: float | None = 2.0
    rise_time: float | None = None
    settling_time: float | None = None
    settling_band: float = 0.02
    tau_max: float | tuple[float, ...] = 100.0
    steady_state_error: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "overshoot",
            "undershoot",
            "rise_time",
            "settling_time",
            "steady_state_error",
        ):
            object.__setattr__(self, name, _positive_or_none(name, getattr(self, name)))
        band = _positive_or_none("settling_band", self.settling_band)
        if band is None or not 0 < band < 1:
            raise ValueError(f"settling_band must be in (0, 1), got {self.settling_band!r}")
        values = np.ravel(np.asarray(self.tau_max, dtype=object))
        lims = [_positive_or_none("tau_max", v) for v in values]
        if not lims or any(v is None or v <= 0 for v in lims):
            raise ValueError(
                f"tau_max must be positive (every problem has one), one value or one per "
                f"joint, got {self.tau_max!r}"
            )
        object.__setattr__(self, "settling_band", band)
        object.__setattr__(self, "tau_max", lims[0] if np.ndim(self.tau_max) == 0 else tuple(lims))

    def tau_limits(self, n: int) -> np.ndarray:
        """``tau_max`` per joint, shape (n,) (a scalar is every joint's)."""
        if isinstance(self.tau_max, tuple):
            return np.array(self.tau_max, float)
        return np.full(n, float(self.tau_max))

    @property
    def tau_text(self) -> str:
        """The torque limit in words: ``"100 N m"``, ``"[150, 150, 28] N m"``."""
        if isinstance(self.tau_max, tuple):
            return "[" + ", ".join(f"{v:g}" for v in self.tau_max) + "] N m"
        return f"{self.tau_max:g} N m"
