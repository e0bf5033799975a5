"""A requirement on the residual oscillation: a tuned loop must not hunt.

With dry friction and integral action a loop can end in a limit cycle (the
joint sticks, the integrator winds up, the joint breaks away past the set
point and sticks again) instead of at rest. :class:`ResidualOscillation`
bounds what is left of the motion at the end of the verification's run, per
joint, in percent of the step; its exact check reads the run with
:func:`~controlarm.analysis.limit_cycle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..analysis._limit_cycle import limit_cycle
from ._requirement import CheckData, NLPSignals, PerJoint, Requirement, Row

__all__ = ["ResidualOscillation"]

_SUSTAINED = ("oscillating", "growing", "aperiodic")


@dataclass(frozen=True)
class ResidualOscillation(Requirement):
    """The residual oscillation of each joint at the end of the run, % of the step.

    Exact check: the verification's response (simulated exactly, with
    stick-slip friction, until it is at rest or up to the horizon cap) is
    read by :func:`~controlarm.analysis.limit_cycle` over its last
    ``tail`` fraction; a joint that oscillates in a sustained way (a limit
    cycle, a growing or an irregular motion) is charged its amplitude (half
    peak-to-peak), one that converges what is left of it over the tail's last
    third, one at rest nothing.

    NLP rows: over the last ``tail`` fraction of the tuning window, each
    joint's deviation from its value at the window's end stays within the
    limit (tightened by the NLP's margin), as squares so that the rows are
    smooth. The NLP's smooth friction (``tanh``) never sticks, so it has no
    stick-slip cycle to see: the rows ask for a response that has stopped
    moving by the end of the window, which is what keeps the integral action
    from winding a stuck joint up and down; the exact check is what decides.

    Parameters
    ----------
    limit : float or tuple of float
        Largest residual amplitude, % of the step, one value for every joint
        or one per joint (default 0.05).
    tail : float
        Fraction of the run (exact check) and of the tuning window (NLP rows)
        at their ends that is judged, in (0, 1) (default 0.3).

    Examples
    --------
    >>> from controlarm.tune import Requirements
    >>> from controlarm.tune._oscillation import ResidualOscillation
    >>> req = Requirements(extra=(ResidualOscillation(0.05),))
    >>> req.items()[-1].label
    'residual oscillation (%)'
    """

    limit: PerJoint = 0.05
    tail: float = 0.3
    name: ClassVar[str] = "residual oscillation"
    unit: ClassVar[str] = "%"
    positive: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (isinstance(self.tail, int | float) and 0 < self.tail < 1):
            raise ValueError(f"tail must be a fraction in (0, 1), got {self.tail!r}")

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        late = np.flatnonzero(s.grid >= s.grid[0] + (1 - self.tail) * (s.grid[-1] - s.grid[0]))
        band = s.keep * limit / 100
        deviation = s.progress[i, late] - s.progress[i, -1]
        return [Row(((deviation / band) ** 2).T - 1, self.name)]

    def value(self, data: CheckData, i: int) -> float:
        resp, lm = data.response, data.link(i)
        if resp is None or lm is None:
            return math.inf
        step = abs(lm.reference - lm.yinit)
        if not step > 0:
            return math.inf
        label = f"q[{i}]"
        if label not in list(resp.output_labels):
            raise ValueError(f"the response has no output {label!r} to check the oscillation of")
        t = np.asarray(resp.time, dtype=float)
        if t.size < 8:  # too short to judge: all of its motion counts
            q = np.asarray(resp.outputs)[list(resp.output_labels).index(label)]
            return 100.0 * 0.5 * float(np.ptp(q)) / step
        tail = max(self.tail, 8.0 / t.size)  # at least 8 samples
        cycle = limit_cycle(resp, signals=[label], tail=min(tail, 1.0), atol=1e-9 * step)
        status = cycle.status[0]
        if status == "rest":
            return 0.0
        moving = cycle.amplitude[0] if status in _SUSTAINED else cycle.residual[0]
        return 100.0 * moving / step
