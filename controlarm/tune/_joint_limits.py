r"""Joint limits as requirements: :class:`JointLimits` (the position range) and
:class:`JointVelocity` (the speed limit), by default the arm's own (a URDF's ``<limit
lower upper velocity>``, :class:`~controlarm.ArmParams`' ``q_min``, ``q_max``,
``qd_max``).

**JointLimits.** Joint ``i`` stays within ``[lo_i, hi_i] = [lower_i + margin_i,
upper_i - margin_i]`` for all time. NLP rows, on the constraint grid ``t_k``, tightened
by the NLP's margin ``m`` (``keep = 1 - m``) towards the start ``q_i(0)`` (so that the
start itself always remains allowed): the range shrinks to ``[q0 - keep (q0 - lo),
q0 + keep (hi - q0)]``, of centre ``c`` and half-width ``h = keep (hi - lo) / 2``, and
the row is the square ``((q_i(t_k) - c) / h)^2 - 1 <= 0`` (one smooth row per time, as
:class:`~controlarm.tune.TrackingError`'s). A joint limited at one end only has the
linear row ``(q - q0) / (hi - q0) - keep <= 0`` (or its mirror); a joint without limits
(continuous) has no rows. Exact check: the clearance, the smallest distance of ``q_i``
to ``lower_i`` or ``upper_i`` over the verification's whole run, at least ``margin_i``
(``joint limit clearance (rad)``; negative where the response left its range).

**JointVelocity.** ``|qd_i| <= v_i = fraction limit_i`` for all time. NLP rows
``(qd_i(t_j) / (keep v_i))^2 - 1 <= 0`` at every integration step ``t_j``, not only on
the constraint grid: a stiff joint (a wrist's small inertia behind large gains) reaches
its top speed a few milliseconds into a step, between two constraint times (arm6's
wrist 2 at 3.8 ms: 3.454 rad/s, where the 10 ms grid saw 3.04). Exact check
``max_t |qd_i|`` over the
verification's run (``joint velocity (rad/s)``); no rows and no check where ``v_i`` is
infinite (the URDF gives no velocity limit).

Both check the verification's samples (its output grid, 1 ms by default): an extremum
between two samples is found to within ``|qdd| dt^2 / 8`` (``|dddq| dt^2 / 8``).

With ``lower``, ``upper`` (``limit``) None the requirement takes the arm's values:
:meth:`JointLimits.for_arm`, :meth:`JointVelocity.for_arm` and
:meth:`Requirements.for_arm <controlarm.tune.Requirements.for_arm>` fill them in, and a
requirement still without them refuses to make rows or checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import casadi as ca
import numpy as np

from ._requirement import (
    CheckData,
    NLPSignals,
    PerJoint,
    Requirement,
    Row,
    joint_values,
    per_joint,
)

if TYPE_CHECKING:
    from .._typing import ArmLike

__all__ = [
    "JointLimits",
    "JointVelocity",
    "arm_fields",
    "bound_values",
    "joint_fields",
    "joint_requirements",
]


def bound_values(name: str, value: Any, *, positive: bool = False) -> PerJoint | None:
    """``value`` as a per-joint bound that may be infinite (no limit): None, one float or
    a tuple of them; NaN refused, and with ``positive`` anything <= 0. The message names
    ``name``."""
    if value is None:
        return None
    flat = [value] if np.ndim(value) == 0 else list(np.ravel(np.asarray(value, dtype=object)))
    if not flat or isinstance(value, bool):
        raise ValueError(f"{name} must be one number or one per joint, got {value!r}")
    out = []
    for v in flat:
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number or None, got {value!r}") from None
        if math.isnan(x) or (positive and not x > 0):
            words = "positive (inf: no limit)" if positive else "a number (+-inf: no limit)"
            raise ValueError(f"{name} must be {words}, got {value!r}")
        out.append(x)
    return out[0] if np.ndim(value) == 0 else tuple(out)


def _switch(name: str, value: Any, on: float, *, positive: bool) -> PerJoint | None:
    """A requirement's sugar field: None or False (off), True (on at ``on``), or limits."""
    if value is None or value is False:
        return None
    if value is True:
        return on
    return per_joint(name, value, positive=positive)


def _entry(value: Any, i: int) -> float:
    """Joint ``i``'s entry of one value for every joint or one per joint."""
    return float(value) if np.ndim(value) == 0 else float(value[i])


def _signal(response: Any, label: str) -> np.ndarray:
    """One signal of a response, from its outputs or else its states."""
    for labels, kind in ((response.output_labels, "outputs"), (response.state_labels, "states")):
        labels = list(labels or ())
        if label in labels:  # the states only when needed: a summary's response may have none
            values = np.asarray(getattr(response, kind), float)
            return values.reshape(len(labels), -1)[labels.index(label)]
    raise ValueError(
        f"the response has no signal {label!r} (outputs {list(response.output_labels)})"
    )


@dataclass(frozen=True, init=False)
class JointLimits(Requirement):
    """Every joint's angle stays within its range, ``margin`` inside it, for all time.

    See :mod:`controlarm.tune._joint_limits` for the NLP rows and the exact check.

    Parameters
    ----------
    margin : float or tuple of float
        How far inside the range the joint must stay, rad (m for a prismatic joint),
        one for every joint or one per joint (default 0: up to the stops).
    lower, upper : float, tuple of float or None
        The range, rad (``-inf``/``inf``: no limit at that end); None: the arm's
        (``RigidArm.lower``/``upper``, filled in by :meth:`for_arm`).

    Examples
    --------
    >>> from controlarm.tune import JointLimits
    >>> req = JointLimits(0.05, lower=(-1.0, -2.0), upper=(1.0, float("inf")))
    >>> req.label, req.margin, req.ranges(2)[1].tolist()
    ('joint limit clearance (rad)', 0.05, [1.0, inf])
    """

    limit: PerJoint
    lower: PerJoint | None
    upper: PerJoint | None
    name: ClassVar[str] = "joint limit clearance"
    unit: ClassVar[str] = "rad"
    at_least: ClassVar[bool] = True

    def __init__(
        self,
        margin: PerJoint = 0.0,
        lower: PerJoint | None = None,
        upper: PerJoint | None = None,
    ) -> None:
        object.__setattr__(self, "limit", margin)
        object.__setattr__(self, "lower", bound_values("joint_lower", lower))
        object.__setattr__(self, "upper", bound_values("joint_upper", upper))
        self.__post_init__()
        if self.lower is not None and self.upper is not None:
            lo, hi = np.atleast_1d(self.lower), np.atleast_1d(self.upper)
            if lo.size == hi.size or 1 in (lo.size, hi.size):
                self._check_ranges(*np.broadcast_arrays(lo, hi))

    @property
    def key(self) -> str:
        return "joint_limits"

    @property
    def margin(self) -> PerJoint:
        """How far inside its range each joint must stay, rad."""
        return self.limit

    def for_arm(self, arm: ArmLike) -> JointLimits:
        """This requirement with the arm's range where ``lower`` or ``upper`` is None."""
        from ..arm import as_arm

        if self.lower is not None and self.upper is not None:
            return self
        own = as_arm(arm)
        lower = self.lower if self.lower is not None else tuple(map(float, own.lower))
        upper = self.upper if self.upper is not None else tuple(map(float, own.upper))
        return JointLimits(self.limit, lower=lower, upper=upper)

    def ranges(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` of each of ``n`` joints, shape (n,) each."""
        if self.lower is None or self.upper is None:
            raise ValueError(
                "JointLimits has no range: give lower= and upper=, or take the arm's with "
                "JointLimits.for_arm(arm) (Requirements.for_arm(arm) for "
                "requirements.joint_limits)"
            )
        lo, hi = (
            joint_values("joint_lower", self.lower, n),
            joint_values("joint_upper", self.upper, n),
        )
        self._check_ranges(lo, hi)
        return lo, hi

    def _check_ranges(self, lo: np.ndarray, hi: np.ndarray) -> None:
        margin = np.broadcast_to(np.atleast_1d(np.asarray(self.limit, float)), lo.shape)
        for i, (a, b, m) in enumerate(zip(lo, hi, margin, strict=False)):
            if not a < b:
                raise ValueError(
                    f"joint_lower must be below joint_upper, got {a:g} >= {b:g} at joint {i + 1}"
                )
            if math.isfinite(b - a) and not 2 * m < b - a:
                raise ValueError(
                    f"joint_limits margin must be under half the range, got {m:g} for joint "
                    f"{i + 1}'s [{a:g}, {b:g}]"
                )

    def limits(self, n: int) -> np.ndarray:
        self.ranges(n)  # every bound has n entries, each range wider than its margins
        return joint_values(self.key, self.limit, n)

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        lo, hi = self.ranges(s.angles.shape[0])
        a, b = lo[i] + limit, hi[i] - limit
        if not (math.isfinite(a) or math.isfinite(b)):
            return []  # a continuous joint
        q, q0 = s.angles[i, :], s.angles[i, 0]
        if math.isfinite(a) and math.isfinite(b):
            centre = q0 + s.keep * ((a - q0) + (b - q0)) / 2
            half = s.keep * (b - a) / 2
            return [Row((((q - centre) / half) ** 2).T - 1, self.name)]
        # one end: up to the fraction keep of the room from the start to it
        end, side = (b, 1.0) if math.isfinite(b) else (a, -1.0)
        scale = ca.fmax(ca.fabs(end - q0), 1e-6)
        return [Row((side * (q - q0 - s.keep * (end - q0)) / scale).T, self.name)]

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        lo, hi = self.ranges(n)
        margin = self.limits(n)
        return [
            (i + 1, self.value(data, i), float(margin[i]))
            for i in range(n)
            if math.isfinite(lo[i]) or math.isfinite(hi[i])
        ]

    def value(self, data: CheckData, i: int) -> float:
        """The smallest distance of joint ``i`` to its stops over the run (-inf: no run)."""
        if data.response is None:
            return -math.inf
        if self.lower is None or self.upper is None:
            self.ranges(i + 1)  # raises: no range
        q = _signal(data.response, f"q[{i}]")
        lo, hi = _entry(self.lower, i), _entry(self.upper, i)
        return float(np.min(np.minimum(q - lo, hi - q)))


@dataclass(frozen=True, init=False)
class JointVelocity(Requirement):
    """Every joint's speed stays below its limit, ``|qd_i| <= fraction limit_i``, for
    all time.

    See :mod:`controlarm.tune._joint_limits` for the NLP rows and the exact check.

    Parameters
    ----------
    limit : float, tuple of float or None
        The velocity limit of each joint, rad/s (m/s for a prismatic joint; ``inf``:
        none), one for every joint or one per joint; None: the arm's
        (``RigidArm.velocity_limit``, a URDF's ``<limit velocity>``, filled in by
        :meth:`for_arm`).
    fraction : float or tuple of float
        The share of the limit the response may use (default 1), one for every joint or
        one per joint.

    Examples
    --------
    >>> from controlarm.tune import JointVelocity
    >>> req = JointVelocity((2.0, float("inf")), fraction=0.8)
    >>> req.label, req.limits(2).tolist()
    ('joint velocity (rad/s)', [1.6, inf])
    """

    limit: PerJoint | None
    fraction: PerJoint
    name: ClassVar[str] = "joint velocity"
    unit: ClassVar[str] = "rad/s"

    def __init__(self, limit: PerJoint | None = None, fraction: PerJoint = 1.0) -> None:
        object.__setattr__(
            self, "limit", bound_values("joint_velocity_limit", limit, positive=True)
        )
        got = per_joint("joint_velocity", fraction, positive=True)
        if got is None:
            raise ValueError(f"joint_velocity (the fraction) must be positive, got {fraction!r}")
        object.__setattr__(self, "fraction", got)

    def for_arm(self, arm: ArmLike) -> JointVelocity:
        """This requirement with the arm's velocity limits where ``limit`` is None."""
        from ..arm import as_arm

        if self.limit is not None:
            return self
        return JointVelocity(_arm_values(as_arm(arm), "velocity_limit"), self.fraction)

    def limits(self, n: int) -> np.ndarray:
        """Each of ``n`` joints' speed limit, ``fraction limit``, rad/s (inf: none)."""
        if self.limit is None:
            raise ValueError(
                "JointVelocity has no limit: give limit=, or take the arm's with "
                "JointVelocity.for_arm(arm) (Requirements.for_arm(arm) for "
                "requirements.joint_velocity)"
            )
        base = joint_values("joint_velocity_limit", self.limit, n)
        return base * joint_values("joint_velocity", self.fraction, n)

    def rows(self, s: NLPSignals, i: int, limit: float) -> list[Row]:
        if not math.isfinite(limit):
            return []
        if s.velocity is None:
            raise ValueError("requirements.joint_velocity: the loop has no qd outputs to bound")
        return [Row(((s.velocity[i, :] / (s.keep * limit)) ** 2).T - 1, self.name)]

    def checks(self, data: CheckData, n: int) -> list[tuple[int, float, float]]:
        lims = self.limits(n)
        return [(i + 1, self.value(data, i), float(v)) for i, v in enumerate(lims) if v < math.inf]

    def value(self, data: CheckData, i: int) -> float:
        """The largest ``|qd_i|`` over the run (inf: no run)."""
        if data.response is None:
            return math.inf
        return float(np.max(np.abs(_signal(data.response, f"qd[{i}]"))))


def joint_fields(req: Any) -> None:
    """Check and normalise the joint-limit fields of a :class:`Requirements` in place
    (``joint_limits``, ``joint_lower``, ``joint_upper``, ``joint_velocity``,
    ``joint_velocity_limit``): True switches a requirement on at its default (margin 0,
    fraction 1), False or None off."""
    values = {
        "joint_limits": _switch("joint_limits", req.joint_limits, 0.0, positive=False),
        "joint_velocity": _switch("joint_velocity", req.joint_velocity, 1.0, positive=True),
        "joint_lower": bound_values("joint_lower", req.joint_lower),
        "joint_upper": bound_values("joint_upper", req.joint_upper),
        "joint_velocity_limit": bound_values(
            "joint_velocity_limit", req.joint_velocity_limit, positive=True
        ),
    }
    for name, value in values.items():
        object.__setattr__(req, name, value)


def joint_requirements(req: Any) -> list[Requirement]:
    """The requirement objects of a :class:`Requirements`' joint-limit fields."""
    out: list[Requirement] = []
    if req.joint_limits is not None:
        out.append(JointLimits(req.joint_limits, req.joint_lower, req.joint_upper))
    if req.joint_velocity is not None:
        out.append(JointVelocity(req.joint_velocity_limit, req.joint_velocity))
    return out


def arm_fields(req: Any, arm: ArmLike) -> dict[str, PerJoint]:
    """The values from the arm of a :class:`Requirements`' joint-limit fields that are
    None while their requirement is on (``joint_lower``, ``joint_upper`` with
    ``joint_limits``; ``joint_velocity_limit`` with ``joint_velocity``)."""
    from ..arm import as_arm

    wanted = {
        "joint_lower": ("joint_limits", "lower"),
        "joint_upper": ("joint_limits", "upper"),
        "joint_velocity_limit": ("joint_velocity", "velocity_limit"),
    }
    missing = [
        (k, attr)
        for k, (on, attr) in wanted.items()
        if getattr(req, on) is not None and getattr(req, k) is None
    ]
    if not missing:
        return {}
    own = as_arm(arm)
    return {k: _arm_values(own, attr) for k, attr in missing}


def _arm_values(arm: Any, attr: str) -> tuple[float, ...]:
    """An arm's joint limits by attribute; a velocity limit of 0 or less (a URDF's
    ``velocity="0"``: unspecified) is no limit (inf)."""
    values = np.asarray(getattr(arm, attr), float)
    if attr == "velocity_limit":
        values = np.where(values > 0, values, math.inf)
    return tuple(float(v) for v in values)
