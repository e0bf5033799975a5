r"""Stability margins as requirements: :class:`GainMargin`, :class:`PhaseMargin`,
:class:`DiskMargin`, each joint's loop at every pose of a grid over the workspace.

The loop is :func:`~controlarm.loop_margins`': joint ``i``'s loop ``L_i`` broken at its
torque input, the other loops closed, the arm and the controller linearised exactly at
rest at the pose. ``S_i = 1 / (1 + L_i)`` is the input sensitivity's diagonal entry
(see :mod:`._linear_loop`), symbolic in the gains.

**NLP rows.** Per pose of the NLP's grid and joint, one row ``<= 0``:

- :class:`PhaseMargin` ``(deg)`` and :class:`GainMargin` ``(dB)``: the margins
  themselves, read off ``S_i`` on a frequency grid (default
  :data:`~._margin_rows.CROSSING_OMEGA`, 16 per decade) at each crossing, located
  between the grid's nodes by cubic interpolation: at every gain crossover
  ``|L_i| = 1`` the angle from -1 is at least the phase margin, at every phase
  crossover (``L_i`` on the negative real axis, ``w = 0`` included) ``|ln |L_i||``
  is at least the gain margin's; the row is the largest shortfall over the
  crossings (rad; for the gain its fraction of the limit), smooth
  (:mod:`._margin_rows`). The limit is widened by the NLP's margin ``m``
  (``limit / (1 - m)``) like the envelope bounds.
- :class:`DiskMargin` ``(alpha)``: ``|S_i - 1/2| <= 1 / alpha`` on the grid (default
  41 frequencies, 8 per decade), the balanced disk margin's own definition
  (``|S - T| / 2 = |S - 1/2|``; Seiler, Packard and Gahinet 2020): the loop
  tolerates gain factors in ``[(2 - a)/(2 + a), (2 + a)/(2 - a)]`` together with
  phase changes up to ``2 atan(a / 2)``. Per pose and joint the log-sum-exp
  ``(1/b) log sum_w exp(b x_w)`` (``b`` = 100) of ``x_w = |S_i - 1/2|^2 alpha^2 - 1``,
  an upper bound of ``max_w x_w`` (by at most ``log(W) / b``).

Earlier the phase and gain margins had disk rows too (``|S_i| <= 1 / (2 sin(PM/2))``;
the disk margin ``2 (G - 1) / (G + 1)``): sufficient, but on ``pid_quintic`` much
stricter than the margins, since a disk also keeps away the points inside the unit
circle near -1 past the crossover (docs/margins.rst). The rows hold where the loop
is stable at the pose (they do not bound its poles), on the grids: the exact check
has the last word.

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
from ._margin_rows import CROSSING_OMEGA, crossing_function, crossing_row
from ._requirement import CheckData, NLPSignals, PerJoint, Requirement, Row

__all__ = ["DiskMargin", "GainMargin", "LoopMargin", "PhaseMargin", "grid_count"]

_SHARPNESS = 100.0  # b of the disk rows' log-sum-exp over the frequency grid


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
        The NLP's frequency grid, rad/s (increasing; default 41 points from 0.1 to
        1e4 for the disk margin, 81 for the phase and gain margins).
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
        positive = omega[1:] if omega.size and omega[0] == 0 else omega  # w = 0 may lead
        if positive.size < 4 or not np.all(np.isfinite(positive) & (positive > 0)):
            raise ValueError(f"omega must be positive finite frequencies, got {self.omega!r}")
        if not np.all(np.diff(omega) > 0):
            raise ValueError(
                f"omega must be at least 4 increasing frequencies, got {self.omega!r}"
            )
        object.__setattr__(self, "omega", tuple(float(w) for w in omega))
        for v in np.atleast_1d(self.limit):
            self._check_limit(float(v))

    def _check_limit(self, limit: float) -> None:
        """Refuse a limit out of range (by the requirement's name)."""

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        lin = s.linear
        if lin is None:  # another scenario of the same arm has them
            return []
        poses = lin.held_poses(self.poses)
        if poses.shape[0] == 0:
            return []
        re, im = lin.sensitivity(s.params, poses, self.omega)
        W, K = len(self.omega), poses.shape[0]
        keep = 1.0 if s.keep is None else s.keep
        rows = self._pose_rows(ca.reshape(re[i, :], W, K), ca.reshape(im[i, :], W, K), limit, keep)
        return [Row(rows.T, self.name)]

    def _pose_rows(self, re: Any, im: Any, limit: float, keep: Any) -> Any:
        """``(1, K)`` rows from ``Re S_i``, ``Im S_i`` (``W x K``: a column per pose)."""
        raise NotImplementedError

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
    omega: tuple[float, ...] = CROSSING_OMEGA
    name: ClassVar[str] = "gain margin"
    unit: ClassVar[str] = "dB"

    def _pose_rows(self, re: Any, im: Any, limit: float, keep: Any) -> Any:
        fn = crossing_function(self.omega, "gain").map(re.shape[1], "serial")
        return fn(re, im, limit * math.log(10) / 20 / keep)

    def row_value(self, sensitivity: np.ndarray, limit: float) -> float:
        """The row of one loop from its ``S(j w)`` on :attr:`omega`, in numbers (``<= 0``
        where every phase crossover has ``|dB| >= limit``)."""
        return crossing_row(sensitivity, self.omega, "gain", limit)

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
    ``4 / ((s + 1)^2 (0.1 s + 1))`` has a phase margin of 50.75 deg, though its
    Nyquist curve passes within 0.59 of -1 past the crossover (``|S|`` peaks at 1.68:
    the disk ``|S| <= 1 / (2 sin(22.5 deg)) = 1.307`` would refuse it for 45 deg):

    >>> import control as ct
    >>> from controlarm.tune import PhaseMargin
    >>> L = ct.tf([4.0], [0.1, 1.2, 2.1, 1.0])
    >>> round(float(ct.stability_margins(L)[1]), 2)
    50.75
    >>> req = PhaseMargin(45)
    >>> S = ct.frequency_response(ct.feedback(1, L), req.omega).complex.ravel()
    >>> req.row_value(S, 45.0) < req.row_value(S, 50.5) < 0 < req.row_value(S, 51.0)
    True
    """

    limit: PerJoint = 45.0
    omega: tuple[float, ...] = CROSSING_OMEGA
    name: ClassVar[str] = "phase margin"
    unit: ClassVar[str] = "deg"

    def _check_limit(self, limit: float) -> None:
        if not 0 < limit < 90:
            raise ValueError(f"phase_margin must be in (0, 90) degrees, got {limit!r}")

    def _pose_rows(self, re: Any, im: Any, limit: float, keep: Any) -> Any:
        fn = crossing_function(self.omega, "phase").map(re.shape[1], "serial")
        return fn(re, im, math.radians(limit) / keep)

    def row_value(self, sensitivity: np.ndarray, limit: float) -> float:
        """The row of one loop from its ``S(j w)`` on :attr:`omega`, in numbers (rad:
        ``<= 0`` where every gain crossover is at least ``limit`` deg from -1)."""
        return crossing_row(sensitivity, self.omega, "phase", limit)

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
    >>> DiskMargin(0.5).label
    'disk margin (alpha)'
    """

    limit: PerJoint = 0.5
    name: ClassVar[str] = "disk margin"
    unit: ClassVar[str] = "alpha"

    def _check_limit(self, limit: float) -> None:
        if not 0 < limit < 2:
            raise ValueError(f"disk_margin must be in (0, 2), got {limit!r}")

    def _pose_rows(self, re: Any, im: Any, limit: float, keep: Any) -> Any:
        W, K = re.shape
        x = ((re - 0.5) ** 2 + im**2) * limit**2 - 1.0  # |S - 1/2| <= 1 / alpha
        return _log_sum_exp(W).map(K, "serial")(x)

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
