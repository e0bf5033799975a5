"""The requirements on a step's shape and its rest: :class:`Overshoot`,
:class:`Undershoot`, :class:`RiseTime`, :class:`Settling` and
:class:`SteadyStateError`, measured in fractions of the step (``progress``: 0 at the
start, 1 at the target).

Their NLP rows read the normalised progress on the constraint grid (the overshoot's
and undershoot's at every integration step on a large arm: ``NLPSignals.envelope``)
and at the loop's rest; their exact checks read the step metrics of the
verification's run. The first four are the step's shape (``step_only``: a
trajectory or a disturbance scenario has none of them).
:class:`~controlarm.tune.Requirements` is the sugar that makes them (see
:mod:`._requirements`, which re-exports them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._requirement import CheckData, NLPSignals, PerJoint, Requirement, Row, joint_values

__all__ = ["Overshoot", "RiseTime", "Settling", "SteadyStateError", "Undershoot"]


def _envelope(s: NLPSignals) -> Any:
    """The progress the envelope rows bound: at every step where the NLP has it."""
    return s.progress if s.envelope is None else s.envelope


@dataclass(frozen=True)
class Overshoot(Requirement):
    """Largest overshoot, % of the step, over the whole response and at rest.

    Parameters
    ----------
    limit : float or tuple of float
        One value for every joint, or one per joint (default 2).
    """

    limit: PerJoint = 2.0
    name: ClassVar[str] = "overshoot"
    unit: ClassVar[str] = "%"
    step_only: ClassVar[bool] = True

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        top = 1 + s.keep * limit / 100
        return [Row(_envelope(s)[i, :].T - top, self.name), Row(s.rest[i] - top, self.name)]

    def value(self, data: CheckData, i: int) -> float:
        return data.metric(i, "overshoot")

    def envelope(self, i: int, n: int) -> dict[str, float]:
        return {"overshoot": float(self.limits(n)[i])}


@dataclass(frozen=True)
class Undershoot(Requirement):
    """Largest undershoot (motion against the step), % of the step.

    Parameters
    ----------
    limit : float or tuple of float
        One value for every joint, or one per joint (default 2).
    """

    limit: PerJoint = 2.0
    name: ClassVar[str] = "undershoot"
    unit: ClassVar[str] = "%"
    step_only: ClassVar[bool] = True

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        return [Row(-_envelope(s)[i, :].T - s.keep * limit / 100, self.name)]

    def value(self, data: CheckData, i: int) -> float:
        return data.metric(i, "undershoot")

    def envelope(self, i: int, n: int) -> dict[str, float]:
        return {"undershoot": float(self.limits(n)[i])}


@dataclass(frozen=True)
class RiseTime(Requirement):
    """The response has reached 90 % of the step by this time.

    Parameters
    ----------
    limit : float or tuple of float
        Time from the step, s, one for every joint or one per joint.
    """

    limit: PerJoint = 1.0
    name: ClassVar[str] = "rise to 90 %"
    unit: ClassVar[str] = "s"
    step_only: ClassVar[bool] = True

    @property
    def key(self) -> str:
        return "rise_time"

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        late = np.flatnonzero(s.grid >= limit)
        return [Row(0.9 + 0.1 * s.margin - s.progress[i, late].T, "rise time")]

    def value(self, data: CheckData, i: int) -> float:
        return data.metric(i, "rise_start_time") + data.metric(i, "rise_time")

    def envelope(self, i: int, n: int) -> dict[str, float]:
        return {"rise_time": float(self.limits(n)[i])}


@dataclass(frozen=True)
class Settling(Requirement):
    """The response settles into a band around the reference and stays there.

    Parameters
    ----------
    limit : float, tuple of float or None
        From this time on (s, per joint or one for all) the response stays
        within ``band`` of the reference. None: no fixed bound, but the NLP
        has the rows that the settling search (``solver.minimize_settling``)
        activates from a common time.
    band : float
        Half-width of the band, fraction of the step (default 0.02).
    """

    limit: PerJoint | None = None
    band: float = 0.02
    name: ClassVar[str] = "settling time"
    unit: ClassVar[str] = "s"
    optional: ClassVar[bool] = True
    step_only: ClassVar[bool] = True

    def limits(self, n: int) -> np.ndarray:
        if self.limit is None:
            return np.full(n, math.nan)
        return joint_values(self.key, self.limit, n)

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        if not (s.settling_search or self.limit is not None):
            return []
        band = s.keep * self.band
        # a settling time exists only if the response settles: for all time, its
        # equilibrium is inside the band
        rows = [Row(_within(s.rest[i], band), "equilibrium in band")]
        fixed = np.zeros(s.grid.size) if math.isnan(limit) else (s.grid >= limit).astype(float)
        active = _fmax(s.settle, fixed)
        rows.append(Row((active * (s.progress[i, :] - 1 - band)).T, "settling"))
        rows.append(Row((active * (1 - band - s.progress[i, :])).T, "settling"))
        return rows

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        return [] if self.limit is None else super().checks(data, n)

    def labelled_checks(self, data: CheckData, n: int) -> list[tuple[str, int, float, float]]:
        """Without a fixed bound, that each joint settles at all: its error at rest (the
        equilibrium's, for all time) within the band, ``"at rest in band (%)"``."""
        if self.limit is not None or not self.applies(data.trajectory, data.disturbance):
            return super().labelled_checks(data, n)
        return [(_IN_BAND, i + 1, _rest_error(data, i), 100 * self.band) for i in range(n)]

    def value(self, data: CheckData, i: int) -> float:
        return data.metric(i, "settling_time")

    def envelope(self, i: int, n: int) -> dict[str, float]:
        out = {"settling_threshold": self.band}
        if self.limit is not None:
            out["settling_time"] = float(self.limits(n)[i])
        return out


@dataclass(frozen=True)
class SteadyStateError(Requirement):
    """Largest error at rest, % of the step: the equilibrium's, for all time (without
    one, the response's final value).

    Parameters
    ----------
    limit : float or tuple of float
        One value for every joint, or one per joint (default 0.1).
    """

    limit: PerJoint = 0.1
    name: ClassVar[str] = "steady-state error"
    unit: ClassVar[str] = "%"
    with_disturbance: ClassVar[bool] = False  # a disturbance's offset: its recovery band

    @property
    def key(self) -> str:
        return "steady_state_error"

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        return [Row(_within(s.rest[i], s.keep * limit / 100), self.name)]

    def value(self, data: CheckData, i: int) -> float:
        return _rest_error(data, i)


_IN_BAND = "at rest in band (%)"
"""The label of :class:`Settling`'s check without a fixed bound."""


def _rest_error(data: CheckData, i: int) -> float:
    """Joint ``i``'s error at rest, % of the step: the equilibrium's (inf where none was
    reached), else the response's final value's."""
    eq = data.equilibrium
    if eq is not None:
        return eq.error_percent[i] if eq.found and eq.converged else math.inf
    lm = data.link(i)
    if lm is None:
        return math.inf
    return 100.0 * abs(lm.steady_state_error) / abs(lm.reference - lm.yinit)


def _within(x: Any, half_width: Any) -> Any:
    """Two rows: ``x`` within ``half_width`` of 1."""
    import casadi as ca

    return ca.vertcat(x - 1 - half_width, 1 - half_width - x)


def _fmax(a: Any, b: np.ndarray) -> Any:
    import casadi as ca

    return ca.fmax(a, ca.DM(b).T)
