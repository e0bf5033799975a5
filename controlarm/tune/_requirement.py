"""The contract of a requirement: what its NLP rows and its exact check are written in.

:class:`Requirement` is the base class; :class:`NLPSignals` is what the NLP
gives a requirement's rows (one scenario's response, equilibrium and
parameters as CasADi expressions), :class:`CheckData` what the exact
verification gives its check, :class:`Row` what the rows are. The
requirements themselves are in :mod:`._requirements`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..analysis import loop_margins, pose_grid

if TYPE_CHECKING:
    import control as ct

    from ..analysis import LoopMargins
    from ..metrics import LinkMetrics, StepMetrics
    from ._equilibrium import Equilibrium

__all__ = [
    "CheckData",
    "NLPSignals",
    "PerJoint",
    "Requirement",
    "Row",
    "joint_values",
    "limit_text",
    "per_joint",
]

PerJoint = float | tuple[float, ...]
"""A limit for every joint, or one per joint."""


def _number(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or None, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return v


def per_joint(name: str, value: Any, *, positive: bool = False) -> PerJoint | None:
    """``value`` as a limit: None, one non-negative float, or a tuple of them (one per
    joint); ``positive`` refuses zeros. The message names ``name``."""
    if value is None:
        return None
    if np.ndim(value) == 0:
        values: list[Any] = [value]
    else:
        values = list(np.ravel(np.asarray(value, dtype=object)))
    if not values:
        raise ValueError(f"{name} must be one number or one per joint, got {value!r}")
    out = tuple(_number(name, v) for v in values)
    if positive and any(v <= 0 for v in out):
        raise ValueError(f"{name} must be positive, got {value!r}")
    return out[0] if np.ndim(value) == 0 else out


def joint_values(name: str, value: PerJoint, n: int) -> np.ndarray:
    """A limit for each of ``n`` joints, shape (n,) (one value is every joint's)."""
    arr = np.atleast_1d(np.asarray(value, float))
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise ValueError(f"requirements.{name} has {arr.size} entries for {n} joints")
    return arr


@dataclass(frozen=True, eq=False)
class Row:
    """Rows of the tuning NLP, each ``<= 0`` (``== 0`` with ``equality``).

    Parameters
    ----------
    values : casadi.MX
        A column of expressions in the decision variables.
    name : str
        What they mean (``"overshoot"``; the NLP adds the link and scenario).
    equality : bool
        ``== 0`` rather than ``<= 0``.
    in_merit : bool
        Whether the global first stage counts their violation.
    """

    values: Any
    name: str
    equality: bool = False
    in_merit: bool = True


@dataclass(frozen=True, eq=False)
class NLPSignals:
    """One scenario's signals inside the NLP, as the requirements' rows are written.

    Attributes
    ----------
    grid : ndarray (G,)
        The constraint times, s.
    progress : casadi.MX (n, G)
        Each joint's progress from its initial value (0) to the reference (1).
    rest : casadi.MX (n,)
        The progress of the loop's equilibrium under the final reference.
    torque : casadi.MX (n, G)
        Joint torques, N m.
    velocity : casadi.MX (n, N)
        Joint velocities, rad/s, at every integration step (not on the constraint
        grid): a stiff joint (a wrist's small inertia behind large gains) reaches
        its top speed within a few milliseconds of a step, between two constraint
        times. (A row on each interval's largest sample instead is not smooth:
        IPOPT then ran to its iteration limit on arm6.)
    margin : casadi.MX
        The NLP's margin parameter ``m``.
    settle : casadi.MX (1, G)
        Where the settling search's common bound is active (0/1 per time).
    settling_search : bool
        Whether the solver searches for the shortest settling time.
    saturated : bool
        The controller limits its own torque at ``tau_max``.
    terminal : casadi.MX (nx,)
        Each state's squared distance at the window's end from the
        equilibrium, relative to its scale.
    terminal_tol : float
        How close to rest the window must end (``solver.terminal_tol``).
    rest_residual : casadi.MX or None
        The loop's rate at its equilibrium variables (``solver.equilibrium
        = "variable"``), else None.
    stability : casadi.MX or None
        A sampled loop's stability rows at rest, else None.
    keep : casadi.MX
        ``1 - m``: envelope bounds are tightened to this fraction of themselves.
    params : casadi.MX or None
        The loop's parameter vector ``P`` in this scenario (the gains symbolic,
        the scenario's arm), laid out as the shooting's.
    linear : LinearisedLoop or None
        The loop linearised at rest at poses, symbolic in ``P``
        (:mod:`._linear_loop`), for the margin requirements' rows; None when
        no requirement needs it, or when another scenario of the same arm has
        those rows already.
    angles : casadi.MX (n, G) or None
        The joint angles, rad.
    trajectory : Reference or None
        The trajectory the scenario follows (:attr:`Scenario.reference
        <controlarm.tune.Scenario.reference>`), None for a step.
    disturbance : tuple of float or None
        The torque step at the joints of a scenario that holds its position
        (:attr:`Scenario.disturbance <controlarm.tune.Scenario.disturbance>`), N m,
        None otherwise.
    deviation : casadi.MX (n, G) or None
        With a disturbance: the joint angles minus the held ones (the loop's
        equilibrium before the disturbance), rad.
    rest_deviation : casadi.MX (n,) or None
        With a disturbance: the loop's equilibrium under it minus the held angles, rad.
    envelope : casadi.MX (n, N) or None
        The progress at every integration step, where the overshoot and undershoot
        rows read it (a large arm's NLP: a stiff wrist's dip lasts a few
        milliseconds, between two constraint times); None: they read
        :attr:`progress`, on the constraint grid (the paper's arm).
    """

    grid: np.ndarray
    progress: Any
    rest: Any
    torque: Any
    velocity: Any
    margin: Any
    settle: Any
    settling_search: bool
    saturated: bool
    terminal: Any
    terminal_tol: float
    rest_residual: Any = None
    stability: Any = None
    keep: Any = None
    params: Any = None
    linear: Any = None
    angles: Any = None
    trajectory: Any = None
    disturbance: Any = None
    deviation: Any = None
    rest_deviation: Any = None
    envelope: Any = None


@dataclass(frozen=True, eq=False)
class CheckData:
    """What the exact check of one scenario has.

    Attributes
    ----------
    metrics : StepMetrics or None
        Its step metrics over the whole run (None if the simulation failed).
    response : control.TimeResponseData or None
        The simulated response.
    equilibrium : Equilibrium or None
        The loop's equilibrium (None in the batch summaries, which check the
        envelopes only).
    arm : RigidArm or None
        The scenario's arm, for the requirements on the linearised loop (None
        in the batch summaries, and in the scenarios after the first of an arm).
    controller : control.InputOutputSystem or None
        The exact controller (placeholder gains: ``params`` holds the tuned ones).
    params : dict or None
        The tuned gains as the controller block's parameters (``"pd.kp"``).
    trajectory : Reference or None
        The trajectory the scenario follows, None for a step.
    disturbance : tuple of float or None
        The torque step of a scenario that holds its position, N m (None otherwise).
    held : ndarray (n,) or None
        With a disturbance: the joint angles the loop holds before it (its
        equilibrium under the constant reference), rad.
    """

    metrics: StepMetrics | None
    response: ct.TimeResponseData | None = None
    equilibrium: Equilibrium | None = None
    arm: Any = None
    controller: Any = None
    params: dict[str, Any] | None = None
    trajectory: Any = None
    disturbance: Any = None
    held: Any = None
    _memo: dict[Any, Any] = field(default_factory=dict, init=False, repr=False)

    def link(self, i: int) -> LinkMetrics | None:
        return None if self.metrics is None else self.metrics[i]

    def metric(self, i: int, attr: str) -> float:
        """A step metric of joint ``i`` (inf when the simulation failed)."""
        lm = self.link(i)
        return math.inf if lm is None else float(getattr(lm, attr))

    def margins(self, per_joint: int) -> tuple[LoopMargins, ...]:
        """:func:`~controlarm.loop_margins` of the tuned controller on the arm, at a
        :func:`~controlarm.pose_grid` of ``per_joint`` poses per joint (memoised: the
        margin requirements share it)."""
        if self.arm is None or self.controller is None:
            raise ValueError("loop_margins needs the check's arm and controller, got None")
        if per_joint not in self._memo:
            grid = pose_grid(self.arm, per_joint)
            self._memo[per_joint] = loop_margins(
                self.arm, self.controller, grid, params=self.params, multiloop=False
            )
        return self._memo[per_joint]


class Requirement:
    """One requirement: its NLP rows, its exact check, its plot line.

    Subclasses set ``name`` and ``unit`` (the check's label is ``"name
    (unit)"``, the NLP's rows are ``"name Link i"``) and ``limit`` (a field:
    one value or one per joint), and override the hooks they need. A
    loop-wide requirement (``per_link = False``) overrides
    :meth:`loop_rows` and :meth:`loop_value` instead. An ``at_least``
    requirement (a stability margin) holds where its value is at or above
    its limit, the others where it is at or below; a ``linearised`` one's
    rows use :attr:`NLPSignals.linear` (the NLP builds it only then). A
    ``step_only`` requirement (the step's shape: overshoot, rise, settling)
    has no rows and no check in a scenario that follows a trajectory or holds
    against a disturbance; one without ``with_disturbance`` (the error at rest,
    in % of a step) has none in a disturbance scenario (see :meth:`applies`).
    """

    name: ClassVar[str] = ""
    unit: ClassVar[str] = ""
    per_link: ClassVar[bool] = True
    optional: ClassVar[bool] = False  # its limit may be None
    at_least: ClassVar[bool] = False  # holds where value >= limit
    linearised: ClassVar[bool] = False  # its NLP rows need NLPSignals.linear
    step_only: ClassVar[bool] = False  # not in a scenario that follows a trajectory
    with_disturbance: ClassVar[bool] = True  # in a scenario that holds against a disturbance
    limit: Any = None

    def __post_init__(self) -> None:
        if not self.per_link:
            return
        value = per_joint(self.key, self.limit, positive=self.positive)
        if value is None and not self.optional:
            raise ValueError(f"{type(self).__name__} needs a limit, got None")
        object.__setattr__(self, "limit", value)

    positive: ClassVar[bool] = False  # a zero limit is refused

    def applies(self, trajectory: Any, disturbance: Any) -> bool:
        """Whether it has rows and a check in a scenario with this ``trajectory`` and
        ``disturbance`` (each None or not): a ``step_only`` requirement in a step only,
        one without ``with_disturbance`` not where a disturbance acts."""
        if self.step_only and (trajectory is not None or disturbance is not None):
            return False
        return disturbance is None or self.with_disturbance

    @property
    def label(self) -> str:
        """The check's name: ``"overshoot (%)"``."""
        return f"{self.name} ({self.unit})"

    def limits(self, n: int) -> np.ndarray:
        """The limit of each of ``n`` joints."""
        return joint_values(self.key, self.limit, n)

    @property
    def key(self) -> str:
        """Its name in :class:`Requirements` (and in messages)."""
        return self.name.replace(" ", "_")

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        """NLP rows of joint ``i`` (``<= 0`` where it holds)."""
        return []

    def loop_rows(self, s: NLPSignals) -> list[Row]:
        """NLP rows of the whole loop in one scenario."""
        return []

    def value(self, data: CheckData, i: int) -> float:
        """The exact value of joint ``i`` to compare with its limit."""
        raise NotImplementedError

    def loop_value(self, data: CheckData) -> tuple[float, float] | None:
        """(value, limit) of a loop-wide requirement, or None where it is not checked."""
        return None

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        """``(link, value, limit)`` rows of the exact check (link 0: the whole loop)."""
        if not self.per_link:
            got = self.loop_value(data)
            return [] if got is None else [(0, *got)]
        lims = self.limits(n)
        return [(i + 1, self.value(data, i), float(lims[i])) for i in range(n)]

    def labelled_checks(self, data: CheckData, n: int) -> list[tuple[str, int, float, float]]:
        """``(label, link, value, limit)`` rows of the exact check: :meth:`checks` under
        :attr:`label` (a requirement with two kinds of rows labels each); none where it
        does not :meth:`apply <applies>`."""
        if not self.applies(data.trajectory, data.disturbance):
            return []
        return [(self.label, *row) for row in self.checks(data, n)]

    def envelope(self, i: int, n: int) -> dict[str, float]:
        """The :class:`~controlarm.metrics.StepEnvelope` fields it draws for joint ``i``."""
        return {}


def limit_text(value: PerJoint, unit: str) -> str:
    """A limit in words: ``"100 N m"``, ``"[150, 150, 28] N m"``."""
    if isinstance(value, Sequence):
        return "[" + ", ".join(f"{v:g}" for v in value) + f"] {unit}"
    return f"{value:g} {unit}"
