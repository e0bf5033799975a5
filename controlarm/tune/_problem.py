"""What a tuning problem is: requirements, gain bounds, scenarios, solver settings.

All frozen values, so a problem can be written to and read from a TOML file
and compared; the command line maps its flags onto these fields one-to-one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .._validation import did_you_mean
from ..arm import ArmParams

__all__ = [
    "CONTROLLERS",
    "GAIN_KEYS",
    "Bounds",
    "Requirements",
    "Scenario",
    "SolverOptions",
    "TuningProblem",
]

CONTROLLERS = ("pd", "pid", "flc")
GAIN_KEYS = {"pd": ("kp", "kd"), "pid": ("kp", "ki", "kd"), "flc": ("kp", "kd", "ku")}
OBJECTIVES = ("itae", "iae", "ise")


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
    torque_limit : float
        Largest joint torque, N m (default 100). Every problem has one: without
        it the gains run to their bounds. A controller with a saturation
        block at this limit meets it by construction.
    """

    overshoot: float | None = 2.0
    undershoot: float | None = 2.0
    rise_time: float | None = None
    settling_time: float | None = None
    settling_band: float = 0.02
    torque_limit: float = 100.0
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
        lim = _positive_or_none("torque_limit", self.torque_limit)
        if lim is None or lim <= 0:
            raise ValueError(
                f"torque_limit must be positive (every problem has one), got {self.torque_limit!r}"
            )
        object.__setattr__(self, "settling_band", band)
        object.__setattr__(self, "torque_limit", lim)


@dataclass(frozen=True)
class Bounds:
    """Lower and upper bounds of each gain, the same for every link.

    The optimiser works on the logarithm of the gains, so bounds are
    positive.

    Parameters
    ----------
    kp : (float, float)
        Proportional gain (N m/rad for PD/PID, 1/rad for the fuzzy PD's input).
    ki : (float, float)
        Integral gain, N m/(rad s) (PID only).
    kd : (float, float)
        Derivative gain (N m s/rad for PD/PID, s/rad for the fuzzy PD's input).
    ku : (float, float)
        The fuzzy controller's output gain, N m.
    """

    kp: tuple[float, float] = (1.0, 3000.0)
    ki: tuple[float, float] = (0.1, 3000.0)
    kd: tuple[float, float] = (0.1, 500.0)
    ku: tuple[float, float] = (1.0, 500.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = (float(v) for v in getattr(self, f.name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise ValueError(
                    f"bounds.{f.name} must be (low, high) with 0 < low < high, "
                    f"got {getattr(self, f.name)!r}"
                )
            object.__setattr__(self, f.name, (lo, hi))


@dataclass(frozen=True)
class Scenario:
    """One step experiment: an arm, a step per link, a weight.

    Parameters
    ----------
    amplitude : tuple of float
        Step of each joint at t = 0, rad, from rest at ``initial``.
    initial : tuple of float
        Initial joint angles, rad.
    arm : ArmParams or None
        The arm in this scenario (None: the problem's arm), e.g. with a
        payload or a 10 % heavier link.
    weight : float
        Weight of this scenario's objective in a sum.
    name : str
    """

    amplitude: tuple[float, ...] = (1.0, 1.0, 1.0)
    initial: tuple[float, ...] = (0.0, 0.0, 0.0)
    arm: ArmParams | None = None
    weight: float = 1.0
    name: str = "step"

    def __post_init__(self) -> None:
        amp = tuple(float(a) for a in np.ravel(self.amplitude))
        init = tuple(float(a) for a in np.ravel(self.initial))
        if len(init) == 1 and len(amp) > 1:
            init = init * len(amp)
        if len(init) != len(amp):
            raise ValueError(
                f"scenario {self.name!r}: initial has {len(init)} entries, amplitude {len(amp)}"
            )
        if any(a == 0 or not math.isfinite(a) for a in amp):
            raise ValueError(
                f"scenario {self.name!r}: every step amplitude must be finite and non-zero, "
                f"got {amp}"
            )
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise ValueError(f"scenario {self.name!r}: weight must be positive, got {self.weight}")
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "initial", init)


@dataclass(frozen=True)
class SolverOptions:
    """How the NLP is built and solved.

    Parameters
    ----------
    duration : float
        Simulated time of each scenario, s (default 5).
    dt : float
        RK4 step of the shooting discretisation, s (default 1 ms).
    constraint_dt : float
        Spacing of the envelope constraints, s (default 10 ms).
    objective : {"itae", "iae", "ise"}
        Integral criterion of the joint errors, summed over links.
    effort_weight : float
        Weight of the integral of squared torque, 1/(N m)^2.
    robust : {"sum", "worst"}
        Combine scenarios by their weighted sum or the worst one.
    starts : int
        IPOPT runs from the best points of the global first stage (default
        1: on the default PD, PID and fuzzy problems a second start never
        did better and cost 10-25 s).
    samples : int
        Points of the global first stage (seeded Latin hypercube in log gains).
    seed : int
        Seed of the first stage.
    max_iter : int
        IPOPT iterations per run.
    minimize_settling : bool
        After the first solve, tighten a common settling-time bound while the
        problem stays feasible (bisection), to find the gains that settle the
        worst link soonest within the requirements.
    settling_iterations : int
        Bisection steps of that search.
    smooth : float, optional
        Smoothing width of saturation, anti-windup and clipping inside the
        NLP. Default (None): 0.1 N m for PD and PID; 1.0 for the fuzzy PD,
        whose clipped inputs span [-1, 1] and which IPOPT does not solve
        with the narrower width (every start stopped at the iteration limit).
    margin : float, optional
        Fraction by which envelope bounds are tightened inside the NLP; the
        exact verification uses the requirements themselves. Default (None):
        0.005 for PD and PID (a 2 % overshoot bound becomes 1.99 %), 0.02
        for the fuzzy PD, whose smoothed clipping differs more from the
        exact one. When the exact loop misses a requirement that the NLP
        met, the margin is widened (x3, up to 5 %) and the problem solved
        again from there, as long as that helps.
    codegen : bool or None
        Generated C for the NLP (None: where a compiler exists).
    """

    duration: float = 5.0
    dt: float = 0.001
    constraint_dt: float = 0.01
    objective: str = "itae"
    effort_weight: float = 1e-6
    robust: str = "sum"
    starts: int = 1
    samples: int = 64
    seed: int = 0
    max_iter: int = 80
    minimize_settling: bool = True
    settling_iterations: int = 4
    smooth: float | None = None
    margin: float | None = None
    codegen: bool | None = None

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"objective must be one of {OBJECTIVES}, got {self.objective!r}"
                f"{did_you_mean(str(self.objective), OBJECTIVES)}"
            )
        if self.robust not in ("sum", "worst"):
            raise ValueError(f"robust must be 'sum' or 'worst', got {self.robust!r}")
        for name in ("duration", "dt", "constraint_dt"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
        if self.dt > self.constraint_dt or self.constraint_dt > self.duration:
            raise ValueError(
                f"need dt <= constraint_dt <= duration, got {self.dt}, {self.constraint_dt}, "
                f"{self.duration}"
            )
        for name in ("starts", "samples", "max_iter", "settling_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= (0 if name == "settling_iterations" else 1)):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.margin is not None and not 0 <= self.margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {self.margin!r}")
        if self.smooth is not None and not self.smooth > 0:
            raise ValueError(f"smooth must be positive, got {self.smooth!r}")
        if not self.effort_weight >= 0:
            raise ValueError(f"effort_weight must be non-negative, got {self.effort_weight!r}")


@dataclass(frozen=True)
class TuningProblem:
    """A whole tuning problem: which controller, which arm, what is required.

    Parameters
    ----------
    controller : {"pd", "pid", "flc"}
    arm : ArmParams
        The nominal arm (default Table 2).
    requirements : Requirements
    bounds : Bounds
    scenarios : tuple of Scenario
        Default: unit steps on all links at t = 0 from rest at q = 0.
    solver : SolverOptions
    gravity_compensation : bool
        Add the arm's g(q) as feed-forward to the controller.
    anti_windup : str
        PID anti-windup at the torque limit (default ``"conditional"``).
    reference : {"step", "quintic"}
        Feed the controller the step itself, or a smooth quintic move to it
        over ``reference_time`` (the requirements still refer to the step).
    reference_time : float
        Duration of the quintic move, s.
    """

    controller: str = "pid"
    arm: ArmParams = field(default_factory=ArmParams.paper)
    requirements: Requirements = field(default_factory=Requirements)
    bounds: Bounds = field(default_factory=Bounds)
    scenarios: tuple[Scenario, ...] = (Scenario(),)
    solver: SolverOptions = field(default_factory=SolverOptions)
    gravity_compensation: bool = False
    anti_windup: str = "conditional"
    reference: str = "step"
    reference_time: float = 1.0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"controller must be one of {CONTROLLERS}, got {self.controller!r}"
                f"{did_you_mean(str(self.controller), CONTROLLERS)}"
            )
        if not isinstance(self.arm, ArmParams):
            raise TypeError(f"arm must be an ArmParams, got {type(self.arm).__name__}")
        scenarios = tuple(self.scenarios)
        if not scenarios:
            raise ValueError("scenarios must hold at least one scenario")
        n = self.arm.n_links
        fixed = []
        for sc in scenarios:
            if len(sc.amplitude) != n:
                if len(sc.amplitude) == 1:
                    sc = replace(sc, amplitude=sc.amplitude * n, initial=sc.initial[:1] * n)
                else:
                    raise ValueError(
                        f"scenario {sc.name!r} has {len(sc.amplitude)} amplitudes for {n} links"
                    )
            if sc.arm is not None and sc.arm.n_links != n:
                raise ValueError(f"scenario {sc.name!r}: its arm has a different link count")
            fixed.append(sc)
        object.__setattr__(self, "scenarios", tuple(fixed))
        if self.reference not in ("step", "quintic"):
            raise ValueError(f"reference must be 'step' or 'quintic', got {self.reference!r}")
        if not self.reference_time > 0:
            raise ValueError(f"reference_time must be positive, got {self.reference_time!r}")

    @property
    def gain_keys(self) -> tuple[str, ...]:
        return GAIN_KEYS[self.controller]

    @property
    def smooth(self) -> float:
        """The NLP's smoothing width: ``solver.smooth`` or the controller's default."""
        if self.solver.smooth is not None:
            return float(self.solver.smooth)
        return 1.0 if self.controller == "flc" else 0.1

    @property
    def margin(self) -> float:
        """The NLP's initial constraint margin: ``solver.margin`` or the controller's default."""
        if self.solver.margin is not None:
            return float(self.solver.margin)
        return 0.02 if self.controller == "flc" else 0.005

    def with_changes(self, changes: Mapping[str, Any]) -> TuningProblem:
        """Apply dotted overrides such as ``{"requirements.undershoot": 10}``."""
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        names = {f.name for f in fields(self)}
        for key, value in changes.items():
            head, _, rest = key.partition(".")
            if head not in names:
                raise ValueError(f"unknown setting {key!r}{did_you_mean(head, names)}")
            if rest:
                nested.setdefault(head, {})[rest] = value
            else:
                top[head] = value
        for head, sub in nested.items():
            obj = getattr(self, head)
            if not hasattr(obj, "__dataclass_fields__"):
                raise ValueError(f"setting {head!r} has no fields")
            known = {f.name for f in fields(obj) if f.init}
            for k in sub:
                if k not in known:
                    raise ValueError(f"unknown setting '{head}.{k}'{did_you_mean(k, known)}")
            top[head] = obj.replace(**sub) if isinstance(obj, ArmParams) else replace(obj, **sub)
        return replace(self, **top)


def as_gain_vector(
    gains: Mapping[str, Sequence[float]], keys: Sequence[str], n: int
) -> np.ndarray:
    """Stack per-link gains in the optimiser's order (key by key)."""
    return np.concatenate([np.broadcast_to(np.asarray(gains[k], float), (n,)) for k in keys])
