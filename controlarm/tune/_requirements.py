"""What a tuned loop must do: one object per requirement, and the sugar that makes them.

Each requirement owns everything about itself: its name and unit, its limit
(one value, or one per joint), its rows in the tuning NLP (smooth, tightened
by the NLP's margin), its exact check on a response and the loop's
equilibrium, and its line on the response plot. :class:`Requirements` is
the sugar that expands into them (``Requirements(overshoot=2)`` holds an
:class:`Overshoot`); the NLP, the verification, the report and the plot
only ever loop over :meth:`Requirements.items`. The requirements on the step's shape
and its rest (:class:`Overshoot`, :class:`Undershoot`, :class:`RiseTime`,
:class:`Settling`, :class:`SteadyStateError`) are in :mod:`._step_requirements`,
re-exported here.

To add a requirement: subclass :class:`Requirement` (``name``, ``unit``, and
the hooks it needs: :meth:`~Requirement.rows` for the NLP,
:meth:`~Requirement.value` for the exact check, :meth:`~Requirement.envelope`
for the plot), then either give it a field of :class:`Requirements` (so
TOML files and ``--set requirements.<name>=`` reach it) or pass instances
as ``Requirements(extra=(...,))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from ._disturbance import DisturbanceRejection
from ._joint_limits import JointLimits, JointVelocity, arm_fields, joint_fields, joint_requirements
from ._margin_requirements import DiskMargin, GainMargin, LoopMargin, PhaseMargin, grid_count
from ._oscillation import ResidualOscillation
from ._requirement import (
    CheckData,
    NLPSignals,
    PerJoint,
    Requirement,
    Row,
    joint_values,
    limit_text,
    per_joint,
)
from ._step_requirements import Overshoot, RiseTime, Settling, SteadyStateError, Undershoot
from ._tracking import TrackingError

__all__ = [
    "AtRest",
    "CheckData",
    "DiskMargin",
    "DisturbanceRejection",
    "GainMargin",
    "LoopMargin",
    "NLPSignals",
    "Overshoot",
    "PeakVelocity",
    "PhaseMargin",
    "Requirement",
    "Requirements",
    "RiseTime",
    "Row",
    "Settling",
    "Stable",
    "SteadyStateError",
    "TorqueLimit",
    "TrackingError",
    "Undershoot",
]


@dataclass(frozen=True)
class Stable(Requirement):
    """The loop's equilibrium is locally exponentially stable: its slowest time constant
    at most the verification's cap (``solver.horizon_cap``). A sampled loop's NLP keeps
    its per-sample map's spectral radius below 1 at rest (see the NLP)."""

    name: ClassVar[str] = "slowest time constant"
    unit: ClassVar[str] = "s"
    per_link: ClassVar[bool] = False

    def loop_rows(self, s: NLPSignals) -> list[Row]:
        return [] if s.stability is None else [Row(s.stability, "sampled stability")]

    def loop_value(self, data: CheckData) -> tuple[float, float] | None:
        eq = data.equilibrium
        if eq is None:
            return None
        return (eq.time_constant if eq.stable else math.inf), eq.cap


@dataclass(frozen=True)
class AtRest(Requirement):
    """The loop reaches its equilibrium within the cap, and in the NLP the window ends
    within ``solver.terminal_tol`` of it (no response still moving at the end wins)."""

    name: ClassVar[str] = "converged to equilibrium"
    unit: ClassVar[str] = "s"
    per_link: ClassVar[bool] = False

    def loop_rows(self, s: NLPSignals) -> list[Row]:
        rows = []
        if s.rest_residual is not None:
            rows.append(Row(s.rest_residual, "equilibrium", equality=True, in_merit=False))
        rows.append(Row(s.terminal - s.terminal_tol**2, "terminal state", in_merit=False))
        return rows

    def loop_value(self, data: CheckData) -> tuple[float, float] | None:
        eq = data.equilibrium
        return None if eq is None else (eq.converged_at, eq.cap)


@dataclass(frozen=True)
class TorqueLimit(Requirement):
    """Largest joint torque. A controller that saturates at ``tau_max`` meets it by
    construction; for any other the NLP bounds the torque.

    Parameters
    ----------
    limit : float or tuple of float
        N m, one value for every joint or one per joint (default 100).
    """

    limit: PerJoint = 100.0
    name: ClassVar[str] = "peak torque"
    unit: ClassVar[str] = "N m"
    positive: ClassVar[bool] = True

    @property
    def key(self) -> str:
        return "tau_max"

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        if s.saturated:
            return []
        return [Row((s.torque[i, :] ** 2).T / limit**2 - 1, "torque")]

    def value(self, data: CheckData, i: int) -> float:
        return data.metric(i, "peak_torque")


@dataclass(frozen=True)
class PeakVelocity(Requirement):
    """Largest joint speed ``|qd|`` over the whole response.

    Parameters
    ----------
    limit : float or tuple of float
        rad/s (m/s for a prismatic joint), one value for every joint or one
        per joint.
    """

    limit: PerJoint = 1.0
    name: ClassVar[str] = "peak velocity"
    unit: ClassVar[str] = "rad/s"
    positive: ClassVar[bool] = True

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        return [Row(((s.velocity[i, :] / (s.keep * limit)) ** 2).T - 1, self.name)]

    def value(self, data: CheckData, i: int) -> float:
        resp = data.response
        if resp is None:
            return math.inf
        k = list(resp.output_labels).index(f"qd[{i}]")
        return float(np.max(np.abs(np.asarray(resp.outputs)[k])))


@dataclass(frozen=True)
class Requirements:
    """What the tuned loop must do, in the style of Simulink Design Optimization.

    Sugar for the requirement objects (:meth:`items`): every bound is one
    value for every joint or a tuple with one per joint (``None`` switches
    it off); percentages are of the step size, times in seconds from the
    step. Every problem also requires, for all time, a locally
    exponentially stable equilibrium that the loop reaches (:class:`Stable`,
    :class:`AtRest`).

    Parameters
    ----------
    overshoot : float, tuple of float or None
        Largest overshoot, % (default 2).
    undershoot : float, tuple of float or None
        Largest undershoot (motion against the step), % (default 2).
    rise_time : float, tuple of float or None
        The response must have reached 90 % of the step by this time.
    settling_time : float, tuple of float or None
        From this time on the response stays within ``settling_band`` of the
        reference. None (default): no fixed bound, but see
        :attr:`SettlingSearch.minimize_settling`.
    settling_band : float
        Half-width of the settling band, fraction of the step (default 0.02).
    tau_max : float or tuple of float
        Largest joint torque, N m (default 100), the word the controllers
        use for their limit. Every problem has one: without it the gains run
        to their bounds. A controller with a saturation block at this limit
        meets it by construction.
    steady_state_error : float, tuple of float or None
        Largest error at rest, % of the step (None, the default: no bound; a
        PID tuned without one may leave an offset inside the settling band
        and use little integral action).
    peak_velocity : float, tuple of float or None
        Largest joint speed over the whole response, rad/s (None: no bound).
    gain_margin : float, tuple of float or None
        Smallest gain margin of each joint's loop at every pose, dB, increase
        and decrease (:class:`GainMargin`; None, the default: no bound).
    phase_margin : float, tuple of float or None
        Smallest phase margin of each joint's loop at every pose, deg
        (:class:`PhaseMargin`; None: no bound).
    disk_margin : float, tuple of float or None
        Smallest balanced disk margin ``alpha`` of each joint's loop at every
        pose (:class:`DiskMargin`; None: no bound).
    residual_oscillation : float, tuple of float or None
        Largest oscillation left at the end of the verification's run, % of
        the step (:class:`~controlarm.tune.ResidualOscillation`: a loop with
        dry friction and integral action must not hunt; None: no bound).
    tracking_error : float, tuple of float or None
        Largest ``|q - q_ref|`` along the trajectory of each scenario that
        follows one (:attr:`~controlarm.tune.Scenario.reference`), rad (:class:`TrackingError`;
        None, the default: no bound).
    tracking_rms : float, tuple of float or None
        Largest RMS of that error up to the trajectory's end, rad (with
        ``tracking_error`` only; None: no bound).
    disturbance_peak : float, tuple of float or None
        Largest joint deviation from the held position, rad, in each scenario
        with a disturbance (:attr:`~controlarm.tune.Scenario.disturbance`;
        :class:`DisturbanceRejection`; None, the default: no bound).
    disturbance_recovery : float, tuple of float or None
        Time after the disturbance from which every joint stays within
        ``disturbance_band`` of the held position, s (with ``disturbance_peak``
        only; None: no bound).
    disturbance_band : float, tuple of float or None
        That band's half-width, rad (None: 10 % of ``disturbance_peak``).
    joint_limits : float, tuple of float, bool or None
        The margin, rad, inside each joint's range ``[joint_lower, joint_upper]``
        that the response keeps for all time (:class:`~controlarm.tune.JointLimits`;
        True: margin 0; None or False, the default: no bound; on for URDF arms).
    joint_lower, joint_upper : float, tuple of float or None
        That range, rad (``-inf``/``inf``: none); None: the arm's
        (:meth:`for_arm` fills them in, as the problem does).
    joint_velocity : float, tuple of float, bool or None
        The fraction of ``joint_velocity_limit`` that ``|qd|`` may reach for all
        time (:class:`~controlarm.tune.JointVelocity`; ``0.8``: 80 % of the URDF's
        velocity limit; True: 1; None or False: no bound). An absolute bound in
        rad/s is ``peak_velocity``.
    joint_velocity_limit : float, tuple of float or None
        Each joint's velocity limit, rad/s (``inf``: none); None: the arm's.
    margin_poses : int
        Poses per joint of the margins' NLP grid (default 5: 125 poses on a
        3-link arm); the exact check uses ``margin_check_poses``.
    margin_check_poses : int
        Poses per joint of the margins' exact check (default 9).
    extra : tuple of Requirement
        Further requirement objects, checked and tuned like these.

    Examples
    --------
    >>> from controlarm.tune import Requirements
    >>> [r.label for r in Requirements(overshoot=(1, 2, 5)).items()][2:5]
    ['overshoot (%)', 'undershoot (%)', 'settling time (s)']
    """

    overshoot: PerJoint | None = 2.0
    undershoot: PerJoint | None = 2.0
    rise_time: PerJoint | None = None
    settling_time: PerJoint | None = None
    settling_band: float = 0.02
    tau_max: PerJoint = 100.0
    steady_state_error: PerJoint | None = None
    peak_velocity: PerJoint | None = None
    gain_margin: PerJoint | None = None
    phase_margin: PerJoint | None = None
    disk_margin: PerJoint | None = None
    residual_oscillation: PerJoint | None = None
    tracking_error: PerJoint | None = None
    tracking_rms: PerJoint | None = None
    disturbance_peak: PerJoint | None = None
    disturbance_recovery: PerJoint | None = None
    disturbance_band: PerJoint | None = None
    joint_limits: PerJoint | None = None
    joint_lower: PerJoint | None = None
    joint_upper: PerJoint | None = None
    joint_velocity: PerJoint | None = None
    joint_velocity_limit: PerJoint | None = None
    margin_poses: int = 5
    margin_check_poses: int = 9
    extra: tuple[Requirement, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in (
            "overshoot",
            "undershoot",
            "rise_time",
            "settling_time",
            "steady_state_error",
            "peak_velocity",
            "gain_margin",
            "phase_margin",
            "disk_margin",
            "residual_oscillation",
            "tracking_error",
            "tracking_rms",
            "disturbance_peak",
            "disturbance_recovery",
            "disturbance_band",
        ):
            object.__setattr__(self, name, per_joint(name, getattr(self, name)))
        if self.disturbance_peak is None and self.disturbance_recovery is not None:
            raise ValueError(
                f"disturbance_recovery needs disturbance_peak too, got disturbance_recovery = "
                f"{self.disturbance_recovery!r} and disturbance_peak = None"
            )
        if self.tracking_rms is not None and self.tracking_error is None:
            raise ValueError(
                f"tracking_rms needs tracking_error (the largest error) too, got "
                f"tracking_rms = {self.tracking_rms!r} and tracking_error = None"
            )
        for name in ("margin_poses", "margin_check_poses"):
            object.__setattr__(self, name, grid_count(name, getattr(self, name)))
        band = per_joint("settling_band", self.settling_band)
        if not isinstance(band, float) or not 0 < band < 1:
            raise ValueError(f"settling_band must be in (0, 1), got {self.settling_band!r}")
        object.__setattr__(self, "settling_band", band)
        try:
            lims = per_joint("tau_max", self.tau_max, positive=True)
        except ValueError:
            lims = None
        if lims is None:
            raise ValueError(
                f"tau_max must be positive (every problem has one), one value or one per "
                f"joint, got {self.tau_max!r}"
            )
        object.__setattr__(self, "tau_max", lims)
        extra = tuple(self.extra)
        bad = [type(r).__name__ for r in extra if not isinstance(r, Requirement)]
        if bad:
            raise TypeError(f"extra must hold Requirement objects, got {bad}")
        object.__setattr__(self, "extra", extra)
        joint_fields(self)
        self.items()  # each requirement checks its own limit

    def items(self) -> tuple[Requirement, ...]:
        """The requirement objects, in the order of the NLP's rows and the check table."""
        out: list[Requirement] = [Stable(), AtRest()]
        if self.overshoot is not None:
            out.append(Overshoot(self.overshoot))
        if self.undershoot is not None:
            out.append(Undershoot(self.undershoot))
        if self.rise_time is not None:
            out.append(RiseTime(self.rise_time))
        out.append(Settling(self.settling_time, self.settling_band))
        if self.steady_state_error is not None:
            out.append(SteadyStateError(self.steady_state_error))
        out.append(TorqueLimit(self.tau_max))
        if self.peak_velocity is not None:
            out.append(PeakVelocity(self.peak_velocity))
        if self.residual_oscillation is not None:
            out.append(ResidualOscillation(self.residual_oscillation))
        if self.tracking_error is not None:
            out.append(TrackingError(self.tracking_error, rms=self.tracking_rms))
        if self.disturbance_peak is not None:
            out.append(
                DisturbanceRejection(
                    self.disturbance_peak, self.disturbance_recovery, self.disturbance_band
                )
            )
        out += joint_requirements(self)
        poses, check = self.margin_poses, self.margin_check_poses
        for cls, limit in self._margins().items():
            if limit is not None:
                out.append(cls(limit, poses=poses, check_poses=check))
        return (*out, *self.extra)

    def _margins(self) -> dict[type[LoopMargin], PerJoint | None]:
        return {
            GainMargin: self.gain_margin,
            PhaseMargin: self.phase_margin,
            DiskMargin: self.disk_margin,
        }

    def check_joints(self, n: int) -> None:
        """Raise ``ValueError`` unless every per-joint limit has ``n`` entries."""
        for r in self.items():
            if r.per_link:
                r.limits(n)

    def without(self, *kinds: type[Requirement]) -> Requirements:
        """These requirements less those of the given classes (the sugar's fields
        switched off, ``extra`` filtered)."""
        fields_ = {
            "overshoot": Overshoot,
            "undershoot": Undershoot,
            "rise_time": RiseTime,
            "settling_time": Settling,
            "steady_state_error": SteadyStateError,
            "peak_velocity": PeakVelocity,
            "gain_margin": GainMargin,
            "phase_margin": PhaseMargin,
            "disk_margin": DiskMargin,
            "residual_oscillation": ResidualOscillation,
            "tracking_error": TrackingError,
            "tracking_rms": TrackingError,
            "disturbance_peak": DisturbanceRejection,
            "disturbance_recovery": DisturbanceRejection,
            "disturbance_band": DisturbanceRejection,
            "joint_limits": JointLimits,
            "joint_velocity": JointVelocity,
        }
        changes: dict[str, Any] = {k: None for k, cls in fields_.items() if cls in kinds}
        changes["extra"] = tuple(r for r in self.extra if not isinstance(r, kinds))
        return replace(self, **changes)

    def for_arm(self, arm: Any) -> Requirements:
        """These requirements with the arm's joint limits where ``joint_limits`` is on
        and ``joint_lower`` or ``joint_upper`` is None, or ``joint_velocity`` is on and
        ``joint_velocity_limit`` is None (and the ``extra``
        :class:`~controlarm.tune.JointLimits`, :class:`~controlarm.tune.JointVelocity`
        without values of their own given the arm's); themselves when nothing is missing."""
        extra = tuple(
            r.for_arm(arm) if isinstance(r, JointLimits | JointVelocity) else r for r in self.extra
        )
        changes: dict[str, Any] = arm_fields(self, arm)
        if not changes and all(a is b for a, b in zip(extra, self.extra, strict=True)):
            return self
        return replace(self, **changes, extra=extra)

    def tau_limits(self, n: int) -> np.ndarray:
        """``tau_max`` per joint, shape (n,) (a scalar is every joint's)."""
        return joint_values("tau_max", self.tau_max, n)

    def envelopes(self, n: int) -> list[dict[str, float]]:
        """Each joint's :class:`~controlarm.metrics.StepEnvelope` fields."""
        out: list[dict[str, float]] = [{} for _ in range(n)]
        for r in self.items():
            for i in range(n):
                out[i].update(r.envelope(i, n))
        return out

    @property
    def tau_text(self) -> str:
        """The torque limit in words: ``"100 N m"``, ``"[150, 150, 28] N m"``."""
        return limit_text(self.tau_max, "N m")
