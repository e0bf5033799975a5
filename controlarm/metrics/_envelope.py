"""Step-response requirements as an envelope (Simulink "Check Step Response Characteristics")."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._options import _check_threshold


@dataclass(frozen=True)
class EnvelopeSegment:
    """One horizontal piece of a step-response envelope.

    Attributes
    ----------
    start, end : float
        Absolute times of the piece.
    value : float
        Level of the bound, in signal units.
    kind : {"overshoot", "undershoot", "rise", "settling"}
        Which requirement the piece comes from.
    side : {"upper", "lower"}
        Whether the response must stay below (upper) or above (lower) it,
        for a positive step; the sides swap for a negative step.
    """

    start: float
    end: float
    value: float
    kind: str
    side: str


@dataclass(frozen=True, kw_only=True)
class StepEnvelope:
    """Step-response requirements drawn as an envelope, as Simulink Design Optimization does.

    In progress units (0 at ``yinit``, 1 at the reference), for times ``t``
    from the step: the upper bound is ``1 + overshoot / 100`` until
    ``settling_time`` and ``1 + settling_threshold`` after it; the lower
    bound is ``-undershoot / 100`` until ``rise_time``, ``rise_level`` until
    ``settling_time`` and ``1 - settling_threshold`` after it.  A
    requirement left as None draws no piece.

    Parameters
    ----------
    overshoot : float, optional
        Maximum overshoot, percent of the step.
    undershoot : float, optional
        Maximum undershoot, percent of the step.
    rise_time : float, optional
        Time (s, from the step) by which the response reaches ``rise_level``.
    settling_time : float, optional
        Time (s, from the step) after which it stays within
        ``settling_threshold`` of the reference.
    settling_threshold : float
        Half-width of the settling band, fraction of the step (default 0.02).
    rise_level : float
        Fraction of the step reached at ``rise_time`` (default 0.9).

    Examples
    --------
    >>> from controlarm.metrics import StepEnvelope
    >>> env = StepEnvelope(overshoot=5.0, settling_time=1.0)
    >>> [(s.kind, s.value) for s in env.segments(0.0, 2.0, 0.0, 3.0)]
    [('overshoot', 2.1), ('settling', 2.04), ('settling', 1.96)]
    """

    overshoot: float | None = None
    undershoot: float | None = None
    rise_time: float | None = None
    settling_time: float | None = None
    settling_threshold: float = 0.02
    rise_level: float = 0.9

    def __post_init__(self) -> None:
        for name in ("overshoot", "undershoot", "rise_time", "settling_time"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number or None, got {value!r}")
        _check_threshold(self.settling_threshold)
        if not 0.0 < self.rise_level <= 1.0:
            raise ValueError(f"rise_level must be in (0, 1], got {self.rise_level}")
        if (
            self.rise_time is not None
            and self.settling_time is not None
            and self.rise_time > self.settling_time
        ):
            raise ValueError(
                f"rise_time ({self.rise_time}) must not exceed settling_time "
                f"({self.settling_time})"
            )

    def segments(
        self, yinit: float, reference: float, step_time: float, end_time: float
    ) -> tuple[EnvelopeSegment, ...]:
        """Return the envelope as horizontal pieces, in signal units and absolute time.

        Parameters
        ----------
        yinit, reference : float
            Initial value and reference of the step.
        step_time : float
            Absolute time of the step.
        end_time : float
            Absolute time where the envelope ends (the end of the plot).
        """
        step = reference - yinit
        ts = step_time + (self.settling_time if self.settling_time is not None else math.inf)
        ts = min(ts, end_time)
        out = []

        def add(t0: float, t1: float, level: float, kind: str, side: str) -> None:
            if t1 > t0:
                out.append(EnvelopeSegment(t0, t1, yinit + level * step, kind, side))

        if self.overshoot is not None:
            add(step_time, ts, 1.0 + self.overshoot / 100.0, "overshoot", "upper")
        if self.settling_time is not None:
            add(ts, end_time, 1.0 + self.settling_threshold, "settling", "upper")
        if self.undershoot is not None:
            tr = step_time + (self.rise_time if self.rise_time is not None else math.inf)
            add(step_time, min(tr, ts), -self.undershoot / 100.0, "undershoot", "lower")
        if self.rise_time is not None:
            add(min(step_time + self.rise_time, ts), ts, self.rise_level, "rise", "lower")
        if self.settling_time is not None:
            add(ts, end_time, 1.0 - self.settling_threshold, "settling", "lower")
        return tuple(out)
