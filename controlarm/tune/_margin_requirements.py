r"""Stability margins as requirements: :class:`GainMargin`, :class:`PhaseMargin`,
:class:`DiskMargin`, each joint's loop at every pose of a grid over the workspace.

The loop is :func:`~controlarm.loop_margins`': joint ``i``'s loop ``L_i`` broken at its
torque input, the other loops closed, the arm and the controller linearised exactly at
rest at the pose. ``S_i = 1 / (1 + L_i)`` is the input sensitivity's diagonal entry
(see :mod:`._linear_loop`), symbolic in the gains.

**NLP rows (sufficient conditions).** Each margin becomes "``S_i(j w)`` stays inside a
disk ``|S_i - c| <= r``" on a frequency grid at each pose of the NLP's grid:

- :class:`PhaseMargin` ``(deg)``, up to 50 deg: ``|S_i| <= Ms = 1 / (2 sin(PM / 2))``.
  ``|S_i| <= Ms`` is ``|1 + L_i| >= 1 / Ms``: the Nyquist curve keeps a distance
  ``1 / Ms`` from -1; where it crosses the unit circle (``|L| = 1``, at angle
  ``phi`` from -1) that distance is ``2 sin(|phi| / 2)``, so every crossover has
  ``|phi| >= 2 asin(1 / (2 Ms)) = PM``. Above 50 deg (``Ms`` nears 1, which
  ``|S(inf)| = 1`` reaches) it uses the disk below with ``alpha = 2 tan(PM / 2)``.
- :class:`DiskMargin` ``(alpha)``: ``|S_i - 1/2| <= 1 / alpha``, the balanced disk
  margin's own definition (``|S - T| / 2 = |S - 1/2|``; Seiler, Packard and Gahinet
  2020): the loop tolerates gain factors in ``[(2 - a)/(2 + a), (2 + a)/(2 - a)]``
  together with phase changes up to ``2 atan(a / 2)``.
- :class:`GainMargin` ``(dB)``: that disk with ``alpha = 2 (G - 1) / (G + 1)``,
  ``G = 10^(dB / 20)``: the disk margin guarantees gain factors in ``[1/G, G]``,
  a gain increase and a gain decrease of ``dB`` (a disk ``|S| <= Ms`` bounds the
  decrease only by ``1 + 1/Ms``, never 6 dB; where gravity pulls a link away from
  its pose the loop has a gain-decrease margin, which python-control reports).

On the grid of ``W`` frequencies, per pose and joint, one row: the log-sum-exp
``(1/b) log sum_w exp(b x_w)`` (``b`` = 100) of ``x_w = |S_i - c|^2 / r^2 - 1``,
an upper bound of ``max_w x_w`` (by at most ``log(W) / b``), so the row ``<= 0``
implies every ``x_w <= 0``. Sufficient on the grids and where the loop is stable at
the pose (a disk bound cannot see a pole in the right half-plane, and the NLP
does not bound each pose's poles): the exact check has the last word.

**Exact check.** :func:`~controlarm.loop_margins` of the tuned exact controller on
a finer grid (``check_poses`` per joint, default 9): per joint the worst over the
poses the controller holds, ``control.stability_margins``' gain margin (its
magnitude: the smaller of the increase and decrease, dB), phase margin (deg) and
the balanced disk margin, 0 where the loop is unstable at a pose. These are
``>=`` requirements (:attr:`~controlarm.tune.Requirement.at_least`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from ._linear_loop import DEFAULT_OMEGA
from ._requirement import CheckData, NLPSignals, PerJoint, Requirement, Row

__all__ = ["DiskMargin", "GainMargin", "LoopMargin", "PhaseMargin", "grid_count"]

_SHARPNESS = 100.0  # b of the log-sum-exp over the frequency grid
_PM_CIRCLE = 50.0  # up to this phase margin (deg) the rows use |S| <= Ms


def grid_count(name: str, value: Any) -> int:
    """``value`` as a number of poses per joint (a positive int); the message names ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be a positive integer (poses per joint), got {value!r}")
    return int(value)


@dataclass(frozen=True)
class LoopMargin(Requirement):
    """A stability margin of each joint's loop at every pose (the base of the three).

    Parameters
    ----------
    limit : float or tuple of float
        The smallest margin allowed, one for every joint or one per joint.
    poses : int
        Poses per joint of the NLP's grid (:func:`~controlarm.pose_grid`), default 5.
    check_poses : int
        Poses per joint of the exact check's grid, default 9.
    omega : tuple of float
        The NLP's frequency grid, rad/s (default 41 points from 0.1 to 1e4).
    """

    limit: PerJoint = 1.0
    poses: int = 5
    check_poses: int = 9
    omega: tuple[float, ...] = DEFAULT_OMEGA
    at_least: ClassVar[bool] = True
    positive: ClassVar[bool] = True
    linearised: ClassVar[bool] = True  # its rows need the NLP's linearised loops

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "poses", grid_count(f"{self.key} poses", self.poses))
        object.__setattr__(
            self, "check_poses", grid_count(f"{self.key} check_poses", self.check_poses)
        )
        omega = np.asarray(self.omega, dtype=float).ravel()
        if omega.size == 0 or not np.all(np.isfinite(omega) & (omega > 0)):
            raise ValueError(f"omega must be positive finite frequencies, got {self.omega!r}")
        object.__setattr__(self, "omega", tuple(float(w) for w in omega))
        for v in np.atleast_1d(self.limit):
            self._disk(float(v))  # each limit checked

    def _disk(self, limit: float) -> tuple[float, float]:
        """``(c, r)``: the NLP keeps ``|S_i - c| <= r`` (see the module's docstring)."""
        raise NotImplementedError

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        lin = s.linear
        if lin is None:  # another scenario of the same arm has them
            return []
        poses = lin.held_poses(self.poses)
        if poses.shape[0] == 0:
            return []
        re, im = lin.sensitivity(s.params, poses, self.omega)
        c, r = self._disk(limit)
        x = ((re[i, :] - c) ** 2 + im[i, :] ** 2) / r**2 - 1.0
        W, K = len(self.omega), poses.shape[0]
        peak = _log_sum_exp(W).map(K, "serial")(ca.reshape(x, W, K))
        return [Row(peak.T, self.name)]

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        if data.arm is None or data.controller is None:
            return []  # the batch summaries: no linearisation there
        return super().checks(data, n)

    def value(self, data: CheckData, i: int) -> float:
        records = [r for r in data.margins(self.check_poses) if r.joint == i and r.held]
        if not records:
            return math.nan
        return min(self._margin(r) if r.stable else 0.0 for r in records)

    def _margin(self, record: Any) -> float:
        raise NotImplementedError


@dataclass(frozen=True)
class GainMargin(LoopMargin):
    """Each joint loop's gain margin at every pose, dB (increase and decrease).

    Parameters
    ----------
    limit : float or tuple of float
        dB, one for every joint or one per joint (6 dB: the loop gain may
        double or halve).
    poses, check_poses, omega
        See :class:`LoopMargin`.

    Examples
    --------
    >>> from controlarm.tune import GainMargin
    >>> GainMargin(6).label, GainMargin(6).at_least
    ('gain margin (dB)', True)
    """

    limit: PerJoint = 6.0
    name: ClassVar[str] = "gain margin"
    unit: ClassVar[str] = "dB"

    def _disk(self, limit: float) -> tuple[float, float]:
        G = 10 ** (limit / 20)
        return 0.5, (G + 1) / (2 * (G - 1))

    def _margin(self, record: Any) -> float:
        return abs(float(record.gain_margin))


@dataclass(frozen=True)
class PhaseMargin(LoopMargin):
    """Each joint loop's phase margin at every pose, degrees.

    Parameters
    ----------
    limit : float or tuple of float
        Degrees, in (0, 90), one for every joint or one per joint.
    poses, check_poses, omega
        See :class:`LoopMargin`.

    Examples
    --------
    >>> from controlarm.tune import PhaseMargin
    >>> c, r = PhaseMargin(45)._disk(45.0)  # |S| <= Ms = 1 / (2 sin(22.5 deg))
    >>> c, round(r, 3)
    (0.0, 1.307)
    """

    limit: PerJoint = 45.0
    name: ClassVar[str] = "phase margin"
    unit: ClassVar[str] = "deg"

    def _disk(self, limit: float) -> tuple[float, float]:
        if not 0 < limit < 90:
            raise ValueError(f"phase_margin must be in (0, 90) degrees, got {limit!r}")
        half = math.radians(limit) / 2
        if limit <= _PM_CIRCLE:
            return 0.0, 1.0 / (2 * math.sin(half))
        return 0.5, 1.0 / (2 * math.tan(half))

    def _margin(self, record: Any) -> float:
        return float(record.phase_margin)


@dataclass(frozen=True)
class DiskMargin(LoopMargin):
    """Each joint loop's balanced disk margin ``alpha`` at every pose.

    Parameters
    ----------
    limit : float or tuple of float
        ``alpha`` in (0, 2), one for every joint or one per joint.
    poses, check_poses, omega
        See :class:`LoopMargin`.

    Examples
    --------
    >>> from controlarm.tune import DiskMargin
    >>> DiskMargin(0.5)._disk(0.5)
    (0.5, 2.0)
    """

    limit: PerJoint = 0.5
    name: ClassVar[str] = "disk margin"
    unit: ClassVar[str] = "alpha"

    def _disk(self, limit: float) -> tuple[float, float]:
        if not 0 < limit < 2:
            raise ValueError(f"disk_margin must be in (0, 2), got {limit!r}")
        return 0.5, 1.0 / limit

    def _margin(self, record: Any) -> float:
        return float(record.disk_margin)


@functools.lru_cache(maxsize=8)
def _log_sum_exp(W: int) -> ca.Function:
    """``x (W, 1) -> (1/b) log sum exp(b x)``, shifted by ``max x`` (its derivative is
    the softmax either way)."""
    x = ca.SX.sym("x", W)
    top = ca.mmax(x)
    out = top + ca.log(ca.sum1(ca.exp(_SHARPNESS * (x - top)))) / _SHARPNESS
    return ca.Function("log_sum_exp", [x], [out])
