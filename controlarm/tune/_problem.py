"""What a tuning problem is: requirements, gain bounds, scenarios, solver settings.

All frozen values, so a problem can be written to and read from a TOML file
(:meth:`TuningProblem.from_toml`) and compared; the command line maps its
flags onto these fields one-to-one.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import InitVar, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._typing import Gains
from .._validation import did_you_mean
from ..arm import ArmParams, UrdfArm, planar_arm, urdf_arm
from ..blocks import CasadiIOSystem
from ..controllers import ControllerIOSystem
from ..controllers._discrete import check_dt
from ._gains import GainCoding
from ._kinds import CONTROLLERS, KINDS, ControllerKind, renamed_kind_message

__all__ = [
    "Bounds",
    "Requirements",
    "Scenario",
    "SolverOptions",
    "TuningProblem",
]

OBJECTIVES = ("itae", "iae", "ise")
ANTI_WINDUP = ("none", "conditional", "back-calculation")  # as the pid factory takes
DERIVATIVE = ("measurement", "error")  # as the pd and pid factories take
RENAMED = {"torque_limit": "tau_max"}
"""Settings renamed for one word per thing across the API: old -> new."""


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
    torque_limit : None
        The old name of ``tau_max``; giving it is an error that says so.
    """

    overshoot: float | None = 2.0
    undershoot: float | None = 2.0
    rise_time: float | None = None
    settling_time: float | None = None
    settling_band: float = 0.02
    tau_max: float | tuple[float, ...] = 100.0
    steady_state_error: float | None = None
    torque_limit: InitVar[None] = None

    def __post_init__(self, torque_limit: None) -> None:
        if torque_limit is not None:
            raise TypeError("Requirements: torque_limit is now called tau_max")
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


@dataclass(frozen=True)
class Bounds:
    """Lower and upper bounds of each gain, the same for every link.

    The optimiser works on the logarithm of the gains, so bounds are
    positive.

    Parameters
    ----------
    kp : (float, float)
        Proportional gain, N m/rad. For the fuzzy PD, the proportional gain of
        its linear region, ``ku kp s1`` (``s1`` the FIS's slope at the
        origin, 1/2 for the paper's): its ``kp`` (1/rad) follows from ``ku``.
    ki : (float, float)
        Integral gain, N m/(rad s) (PID only).
    kd : (float, float)
        Derivative gain, N m s/rad; for the fuzzy PD, ``ku kd s2`` likewise.
    ku : (float, float)
        The fuzzy controller's output gain, N m.
    integral_time : (float, float) or None
        The PID kind's integral time ``T_i = kp / ki``, s (default 0.01 to
        2): the tuner searches ``kp`` and ``T_i`` (the PID's standard form)
        and ``ki = kp / T_i``, so that the integral acts within about the
        settling time; a PID whose ``T_i`` is hours is a PD whose integrator
        drifts. With it the ``ki`` bounds are not used; None searches ``ki``
        within ``ki`` instead.
    """

    kp: tuple[float, float] = (1.0, 3000.0)
    ki: tuple[float, float] = (0.1, 3000.0)
    kd: tuple[float, float] = (0.1, 500.0)
    ku: tuple[float, float] = (1.0, 500.0)
    integral_time: tuple[float, float] | None = (0.01, 2.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            if getattr(self, f.name) is None and f.name == "integral_time":
                continue
            lo, hi = (float(v) for v in getattr(self, f.name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise ValueError(
                    f"bounds.{f.name} must be (low, high) with 0 < low < high, "
                    f"got {getattr(self, f.name)!r}"
                )
            object.__setattr__(self, f.name, (lo, hi))

    def of(self, key: str) -> tuple[float, float]:
        """The (low, high) bounds of gain ``key``."""
        names = [f.name for f in fields(self)]
        if key not in names:
            raise ValueError(
                f"no bounds for gain {key!r}: Bounds has {names}{did_you_mean(key, names)}"
            )
        return getattr(self, key)


@dataclass(frozen=True)
class ArmVariant:
    """A URDF arm with other physical parameters: the same block, other values.

    A scenario of a URDF problem (a heavier or lighter arm, a payload) and a
    Monte Carlo draw keep the arm's kinematics and change its block
    parameters (``m``, ``c``, ``I``, ``b``, ``payload``, ``g``; see
    :func:`~controlarm.urdf_arm`).

    Parameters
    ----------
    arm : UrdfArm
    values : tuple of (str, tuple of float)
        The parameters that differ, by key without the block name.
    name : str
    """

    arm: UrdfArm
    values: tuple[tuple[str, tuple[float, ...]], ...] = ()
    name: str = "variant"

    @classmethod
    def of(cls, arm: UrdfArm, values: Mapping[str, Any], name: str = "variant") -> ArmVariant:
        """The variant with ``values`` (arrays by key) in place of the arm's own."""
        items = tuple((k, tuple(float(x) for x in np.ravel(v))) for k, v in values.items())
        return cls(arm, items, name)

    @classmethod
    def scaled(
        cls, arm: UrdfArm, factor: float, payload: float = 0.0, name: str = "variant"
    ) -> ArmVariant:
        """Every link's mass and inertia times ``factor`` and ``payload`` kg more at the tip."""
        th = arm.theta_values()
        vals = {"m": th["m"] * factor, "I": th["I"] * factor, "payload": th["payload"] + payload}
        return cls.of(arm, vals, name)

    @property
    def n_links(self) -> int:
        return self.arm.n_links


def _is_urdf(arm: Any) -> bool:
    return isinstance(arm, UrdfArm | ArmVariant)


def arm_system(arm: ArmParams | UrdfArm | ArmVariant) -> Any:
    """The arm block of a problem's or a scenario's arm (named ``"arm"``)."""
    if isinstance(arm, ArmParams):
        return planar_arm(arm)
    return arm.arm if isinstance(arm, ArmVariant) else arm


def arm_values(arm: ArmParams | UrdfArm | ArmVariant) -> dict[str, np.ndarray]:
    """The arm block's parameter values, keyed ``"arm.<key>"``."""
    if isinstance(arm, ArmParams):
        return {f"arm.{k}": np.asarray(v, float) for k, v in arm.as_vectors().items()}
    base = arm.arm if isinstance(arm, ArmVariant) else arm
    vals = {f"arm.{k}": v for k, v in base.theta_values().items()}
    if isinstance(arm, ArmVariant):
        vals.update({f"arm.{k}": np.array(v) for k, v in arm.values})
    return vals


def urdf_step(arm: UrdfArm) -> Scenario:
    """The default step of a URDF arm, within its joint limits: from 0 (or the middle of
    the range where 0 is outside it) by ``min(0.5, range / 4)`` per joint, upwards unless
    that leaves the range."""
    lo, hi = np.asarray(arm.lower, float), np.asarray(arm.upper, float)
    finite = np.isfinite(lo) & np.isfinite(hi)  # continuous joints have no range
    mid = np.where(finite, 0.5 * (np.where(finite, lo, 0) + np.where(finite, hi, 0)), 0.0)
    q0 = np.where((lo <= 0) & (hi >= 0), 0.0, mid)
    span = np.where(finite, 0.25 * np.where(finite, hi - lo, 0.0), 0.5)
    amp = np.minimum(0.5, span)
    amp = np.where(q0 + amp <= hi, amp, -amp)
    return Scenario(amplitude=tuple(amp), initial=tuple(q0), name="step")


@dataclass(frozen=True)
class Scenario:
    """One step experiment: an arm, a step per link, a weight.

    Parameters
    ----------
    amplitude : tuple of float
        Step of each joint at t = 0, rad, from rest at ``initial``.
    initial : tuple of float
        Initial joint angles, rad.
    arm : ArmParams, ArmVariant or None
        The arm in this scenario (None: the problem's arm; an
        :class:`ArmVariant` of a URDF problem's arm), e.g. with a
        payload or a 10 % heavier link.
    weight : float
        Weight of this scenario's objective in a sum.
    name : str
    """

    amplitude: tuple[float, ...] = (1.0, 1.0, 1.0)
    initial: tuple[float, ...] = (0.0, 0.0, 0.0)
    arm: ArmParams | ArmVariant | None = None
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
    max_iter : int, optional
        IPOPT iterations per run. Default (None): 80; 150 for the fuzzy PD,
        whose first solve took 138 iterations from the default start.
    minimize_settling : bool
        After the first solve, tighten a common settling-time bound while the
        problem stays feasible (bisection), to find the gains that settle the
        worst link soonest within the requirements.
    settling_iterations : int
        Solves of that search (fewer when a step gains less than 0.5 %).
    smooth : float, optional
        Smoothing width of saturation, anti-windup and clipping inside the
        NLP. Default (None): 0.1 N m for PD and PID; 1.0 for the fuzzy PD
        (its input clipping, which spans [-1, 1], smoothed only within 0.5
        of the range's ends, so that near rest the NLP's loop is the exact
        one; see :func:`~controlarm.fuzzy_pd`).
    margin : float, optional
        Fraction by which envelope bounds are tightened inside the NLP; the
        exact verification uses the requirements themselves. Default (None):
        0.005 for PD and PID (a 2 % overshoot bound becomes 1.99 %), 0.02
        for the fuzzy PD, whose smoothed clipping differs more from the
        exact one (with 0.005 its exact loop missed a requirement and the
        margin widened to 4.5 %). When the exact loop misses a requirement
        that the NLP met, the margin is widened (x3, up to 5 %) and the
        problem solved again from there, as long as that helps.
    codegen : bool or None
        Generated C for the NLP (None: where a compiler exists).
    terminal_tol : float
        Inside the NLP, for all time: the loop's equilibrium under the final
        reference is a variable (``f(x_eq) = 0``), the requirements apply
        to it, and every state at the end of the window must be within this
        fraction of its scale of it (default 1e-2; 1e-3 left IPOPT at its
        iteration limit on the default PD, with 80 and 250 iterations), so
        that IPOPT cannot win with a response still moving when the window
        ends.
    equilibrium : {"newton", "variable"}
        How the NLP knows each scenario's equilibrium: ``"newton"``
        (default), four Newton steps on the exact Jacobian from the state at
        the end of the window, unrolled in the expression graph (no extra
        variables); ``"variable"``, decision variables tied to the gains by
        equality constraints ``f(x_eq) = 0``, which IPOPT solved worse (see
        the tuning page).
    horizon_cap : float
        Verification for all time: each scenario is simulated until its
        state is within ``convergence_tol`` of the loop's equilibrium, for at
        most this long, s (default 60); a loop not converged by then fails.
    convergence_tol : float
        How close to the equilibrium counts as there: every state within
        this fraction of its scale (the largest step, or the equilibrium
        value where larger), default 1e-4.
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
    max_iter: int | None = None
    minimize_settling: bool = True
    settling_iterations: int = 4
    smooth: float | None = None
    margin: float | None = None
    codegen: bool | None = None
    terminal_tol: float = 1e-2
    equilibrium: str = "newton"
    horizon_cap: float = 60.0
    convergence_tol: float = 1e-4

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"objective must be one of {OBJECTIVES}, got {self.objective!r}"
                f"{did_you_mean(str(self.objective), OBJECTIVES)}"
            )
        if self.robust not in ("sum", "worst"):
            raise ValueError(f"robust must be 'sum' or 'worst', got {self.robust!r}")
        for name in ("duration", "dt", "constraint_dt", "horizon_cap"):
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
            if name == "max_iter" and v is None:
                continue
            if not (isinstance(v, int) and v >= (0 if name == "settling_iterations" else 1)):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.horizon_cap < self.duration:
            raise ValueError(
                f"horizon_cap must be at least duration, got {self.horizon_cap} < {self.duration}"
            )
        if self.equilibrium not in ("newton", "variable"):
            raise ValueError(
                f"equilibrium must be 'newton' or 'variable', got {self.equilibrium!r}"
            )
        if not 0 < self.terminal_tol < 0.5:
            raise ValueError(f"terminal_tol must be in (0, 0.5), got {self.terminal_tol!r}")
        if not 0 < self.convergence_tol < 0.01:
            raise ValueError(f"convergence_tol must be in (0, 0.01), got {self.convergence_tol!r}")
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
    controller : {"pd", "pid", "fuzzy_pd"} or ControllerIOSystem
        A controller kind the tuner builds (:data:`~controlarm.tune.KINDS`,
        named after the factories; the old ``"flc"`` is an error naming
        ``"fuzzy_pd"``),
        or any controller system (e.g. ``controlarm.pid(..., tau_max=100)``)
        whose parameters ``tunable`` are tuned; its other parameters stay as
        they are.
    arm : ArmParams or UrdfArm
        The nominal arm (default Table 2), or a serial arm read from URDF
        (:func:`~controlarm.urdf_arm`; see :meth:`for_urdf` for its defaults:
        a step within the joint limits, the URDF's effort limits as
        ``tau_max``).
    requirements : Requirements
    bounds : Bounds
    scenarios : tuple of Scenario
        Default: unit steps on all links at t = 0 from rest at q = 0.
    solver : SolverOptions
    gravity_compensation : bool
        Add the arm's g(q) as feed-forward to the controller (kinds only).
    anti_windup : str
        PID anti-windup at the torque limit (default ``"conditional"``;
        kinds only).
    reference : {"step", "quintic"}
        Feed the controller the step itself, or a smooth quintic move to it
        over ``reference_time`` (the requirements still refer to the step).
    reference_time : float
        Duration of the quintic move, s.
    derivative : {"measurement", "error"}
        Where the PD and PID kinds take their derivative: ``-kd qd`` on the
        measurement (default; no kick on a step), or ``kd s / (T_f s + 1)``
        on the error (``T_f`` = 10 ms), which a PID needs to track a moving
        reference without lag (kinds pd and pid only).
    sample_time : float, optional
        Sample time of the controller, s (None, the default: continuous
        time). The kinds are built with ``dt=sample_time`` (forward-Euler
        integrator, the torque held between samples) for tuning and
        verification alike.
    tunable : tuple of str, optional
        The controller parameters to tune (keys without the block name, one
        value per link, each with bounds in ``bounds``). Default: the kind's
        gains; required with a controller system.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune import TuningProblem
    >>> TuningProblem(controller="pd").gain_keys
    ('kp', 'kd')
    >>> own = controlarm.pid(100.0, 1.0, 20.0, n=3, tau_max=100.0, anti_windup="conditional")
    >>> TuningProblem(controller=own, tunable=("kp", "kd")).gain_keys
    ('kp', 'kd')
    """

    controller: str | CasadiIOSystem = "pid"
    arm: ArmParams | UrdfArm = field(default_factory=ArmParams.paper)
    requirements: Requirements = field(default_factory=Requirements)
    bounds: Bounds = field(default_factory=Bounds)
    scenarios: tuple[Scenario, ...] = (Scenario(),)
    solver: SolverOptions = field(default_factory=SolverOptions)
    gravity_compensation: bool = False
    anti_windup: str = "conditional"
    reference: str = "step"
    reference_time: float = 1.0
    derivative: str = "measurement"
    sample_time: float | None = None
    tunable: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.arm, ArmParams | UrdfArm):
            raise TypeError(
                f"arm must be an ArmParams or a UrdfArm (controlarm.urdf_arm), got "
                f"{type(self.arm).__name__}"
            )
        if isinstance(self.arm, UrdfArm) and self.arm.name != "arm":
            raise ValueError(
                f"the URDF arm must be named 'arm' (its parameters are 'arm.m', ...), got "
                f"{self.arm.name!r}"
            )
        n = self.arm.n_links
        if len(self.requirements.tau_limits(n)) != n:
            raise ValueError(
                f"requirements.tau_max has {len(self.requirements.tau_max)} entries for {n} joints"
            )
        if isinstance(self.controller, CasadiIOSystem):
            self._check_system(n)
        elif (renamed := renamed_kind_message(self.controller)) is not None:
            raise ValueError(renamed)
        elif self.controller not in CONTROLLERS:
            raise ValueError(
                f"controller must be one of {CONTROLLERS} or a controller system, got "
                f"{self.controller!r}{did_you_mean(str(self.controller), CONTROLLERS)}"
            )
        elif self.tunable is not None:
            kind = KINDS[self.controller]
            bad = [k for k in self.tunable if k not in kind.gains]
            if bad or not self.tunable:
                raise ValueError(
                    f"tunable must name gains of {self.controller!r} {kind.gains}, "
                    f"got {tuple(self.tunable)!r}"
                )
        if self.tunable is not None:
            object.__setattr__(self, "tunable", tuple(self.tunable))
        for key in self.gain_keys:
            self.bounds.of(key)
        scenarios = tuple(self.scenarios)
        if isinstance(self.arm, UrdfArm) and scenarios == (Scenario(),):
            scenarios = (urdf_step(self.arm),)  # the default step, within the joint limits
        if not scenarios:
            raise ValueError("scenarios must hold at least one scenario")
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
            if sc.arm is not None and _is_urdf(sc.arm) != _is_urdf(self.arm):
                raise ValueError(
                    f"scenario {sc.name!r}: a URDF problem's scenarios take an ArmVariant of "
                    "its arm, a planar problem's an ArmParams"
                )
            fixed.append(sc)
        object.__setattr__(self, "scenarios", tuple(fixed))
        if self.reference not in ("step", "quintic"):
            raise ValueError(f"reference must be 'step' or 'quintic', got {self.reference!r}")
        if self.anti_windup not in ANTI_WINDUP:
            raise ValueError(
                f"anti_windup must be one of {ANTI_WINDUP}, got {self.anti_windup!r}"
                f"{did_you_mean(str(self.anti_windup), ANTI_WINDUP)}"
            )
        if self.gravity_compensation and self.kind is KINDS["fuzzy_pd"]:
            raise ValueError(
                "gravity_compensation=True is for the pd and pid kinds; the fuzzy PD takes "
                "no feed-forward (its output gain ku is sized for gravity)"
            )
        if not self.reference_time > 0:
            raise ValueError(f"reference_time must be positive, got {self.reference_time!r}")
        if self.derivative not in DERIVATIVE:
            raise ValueError(
                f"derivative must be one of {DERIVATIVE}, got {self.derivative!r}"
                f"{did_you_mean(str(self.derivative), DERIVATIVE)}"
            )
        if self.derivative != "measurement" and self.kind is KINDS["fuzzy_pd"]:
            raise ValueError(
                "derivative='error' is for the pd and pid kinds; the fuzzy PD's inputs are "
                "the error and the joint velocity"
            )
        if self.sample_time is not None:
            try:
                dt = check_dt(self.sample_time)
            except ValueError:
                raise ValueError(
                    "sample_time (the controller's sample time, s) must be a positive finite "
                    f"number or None, got {self.sample_time!r}"
                ) from None
            object.__setattr__(self, "sample_time", dt)

    def _check_system(self, n: int) -> None:
        sys = self.controller
        if not self.tunable:
            raise ValueError(
                f"a controller system needs tunable=(names of its gains); {sys.name!r} has "
                f"parameters {sorted(k.split('.', 1)[1] for k in sys.params)}"
            )
        for key in self.tunable:
            full = f"{sys.name}.{key}"
            if full not in sys.params:
                known = sorted(k.split(".", 1)[1] for k in sys.params)
                raise ValueError(
                    f"tunable {key!r} is not a parameter of {sys.name!r} "
                    f"(it has {known}){did_you_mean(key, known)}"
                )
            if np.size(sys.params[full]) != n:
                raise ValueError(
                    f"tunable {key!r} of {sys.name!r} has {np.size(sys.params[full])} "
                    f"entries, the arm {n} links"
                )

    @classmethod
    def for_urdf(
        cls, arm: str | Path | UrdfArm, *, tip_link: str | None = None, **fields_: Any
    ) -> TuningProblem:
        """A problem on a URDF arm with the defaults of its file.

        ``arm`` is a :class:`~controlarm.UrdfArm` or a URDF path (read with
        :func:`~controlarm.urdf_arm`, up to ``tip_link`` where the tree
        branches). Unless given: the scenario is
        :func:`urdf_step` (a step within the joint limits), and
        ``requirements.tau_max`` is the URDF's effort limit of each joint
        (100 N m where the URDF gives none). Other fields as the constructor.

        Examples
        --------
        >>> from controlarm.tune import TuningProblem
        >>> from controlarm.arm import sample_urdf
        >>> p = TuningProblem.for_urdf(sample_urdf("arm6"), controller="pd")
        >>> p.requirements.tau_max
        (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
        """
        if not isinstance(arm, UrdfArm):
            arm = urdf_arm(arm, name="arm", tip_link=tip_link)
        effort = np.asarray(arm.effort_limit, float)
        limits = tuple(float(v) if np.isfinite(v) and v > 0 else 100.0 for v in effort)
        req = fields_.pop("requirements", None)
        if req is None:
            req = Requirements(tau_max=limits)
        fields_.setdefault("scenarios", (urdf_step(arm),))
        return cls(arm=arm, requirements=req, **fields_)

    def robust(self, variation: float) -> TuningProblem:
        """This problem tuned for arms within ``+-variation`` of its own.

        Each scenario is joined by the two corners of the box: every link's
        mass, length and inertia ``1 + variation`` times the nominal with a
        payload of ``variation`` times the last mass (heavy), and ``1 -
        variation`` times without one (light); the scenarios are combined by
        the worst one (``solver.robust = "worst"``). The Monte Carlo check
        stays independent of these scenarios (random arms, its own seed).

        Examples
        --------
        >>> from controlarm.tune import TuningProblem
        >>> [sc.name for sc in TuningProblem(controller="pd").robust(0.1).scenarios]
        ['step', 'step, heavy +10%', 'step, light -10%']
        """
        v = float(variation)
        if not (math.isfinite(v) and 0 < v < 0.5):
            raise ValueError(f"robust variation must be in (0, 0.5), got {variation!r}")
        added = []
        for sc in self.scenarios:
            base = sc.arm or self.arm
            if _is_urdf(base):  # masses and inertias (the URDF fixes the geometry)
                urdf = base.arm if isinstance(base, ArmVariant) else base
                last = float(urdf.theta_values()["m"][-1])
                for name, f, payload in (
                    (f"heavy +{100 * v:g}%", 1 + v, v * last),
                    (f"light -{100 * v:g}%", 1 - v, 0.0),
                ):
                    arm = ArmVariant.scaled(urdf, f, payload, name)
                    added.append(replace(sc, arm=arm, name=f"{sc.name}, {name}"))
                continue
            for name, f, payload in (
                (f"heavy +{100 * v:g}%", 1 + v, v * base.masses[-1]),
                (f"light -{100 * v:g}%", 1 - v, 0.0),
            ):
                arm = base.replace(
                    masses=[m * f for m in base.masses],
                    lengths=[x * f for x in base.lengths],
                    inertias=[x * f for x in base.inertias],
                    payload=base.payload + payload,
                )
                added.append(replace(sc, arm=arm, name=f"{sc.name}, {name}"))
        return replace(
            self,
            scenarios=(*self.scenarios, *added),
            solver=replace(self.solver, robust="worst"),
        )

    @property
    def kind(self) -> ControllerKind | None:
        """The registry entry of the controller kind (None for a controller system)."""
        return KINDS.get(self.controller) if isinstance(self.controller, str) else None

    @property
    def name(self) -> str:
        """The controller's name in results: the kind (``"pid_quintic"`` when it tracks the
        quintic move, ``"pd_gc"`` with gravity compensation), or the system's name."""
        if self.kind is None:
            return self.controller.name
        return self.controller + "".join(suffix for suffix, _ in self._variant())

    @property
    def label(self) -> str:
        """The controller's name in reports (PD, PID, FLC, ``PID, quintic move 1.5 s``, or
        the system's name)."""
        if self.kind is None:
            return self.controller.name
        return ", ".join([self.kind.label, *(words for _, words in self._variant())])

    def _variant(self) -> list[tuple[str, str]]:
        """How this problem's structure differs from its kind's default: (suffix, words)."""
        out = []
        if self.gravity_compensation:
            out.append(("_gc", "gravity compensation"))
        if self.reference == "quintic":
            out.append(("_quintic", f"quintic move {self.reference_time:g} s"))
        if self.sample_time is not None:
            ms = f"{1e3 * self.sample_time:g}"
            out.append((f"_{ms}ms", f"sampled at {ms} ms"))
        return out

    @property
    def gain_keys(self) -> tuple[str, ...]:
        """The tuned parameters, in the optimiser's order."""
        if self.tunable is not None:
            return self.tunable
        return self.kind.gains

    def coding(self) -> GainCoding:
        """How the gains map to the optimiser's vector (the PID kind's ``ki`` as its
        integral time ``kp / ki`` within ``bounds.integral_time``, when both are tuned;
        the fuzzy PD's ``kp`` and ``kd`` as its linear-region gains ``ku kp s``, with
        ``s`` the FIS's slope at the origin, within ``bounds.kp`` and ``bounds.kd``)."""
        keys = self.gain_keys
        bounds = {k: self.bounds.of(k) for k in keys}
        ratios = {}
        if (
            self.kind is not None
            and self.controller == "pid"
            and self.bounds.integral_time is not None
            and {"kp", "ki"} <= set(keys)
        ):
            ratios = {"ki": "kp"}
            bounds["ki"] = self.bounds.integral_time
        products = self.kind.products() if self.kind is not None else {}
        scales = {k: v for k, v in products.items() if k in keys and v[0] in keys}
        coding = GainCoding.from_bounds(keys, self.arm.n_links, bounds, ratios, scales)
        fixed = {k: v for k, v in products.items() if k in keys and v[0] not in keys}
        if not fixed:
            return coding
        # the other factor is not tuned: the product's bounds are per-link bounds of the key
        n = coding.n
        lo, hi = coding.lower.copy(), coding.upper.copy()
        for k, (by, factor) in fixed.items():
            j = keys.index(k)
            other = np.asarray(self._untuned(by), float)
            lo[j * n : (j + 1) * n] -= np.log(factor * other)
            hi[j * n : (j + 1) * n] -= np.log(factor * other)
        return replace(coding, lower=lo, upper=hi)

    def controller_for(
        self, gains: Gains | None = None, smooth: float = 0.0
    ) -> ControllerIOSystem:
        """The controller with ``gains`` (default: placeholders, the middle of the
        bounds), exact or with its non-smooth parts smoothed (width ``smooth``).

        A kind's gains that ``tunable`` leaves out keep their baseline value
        (Table 3's, the fuzzy PD's default ``ku``), or the geometric middle of
        their bounds where there is none. The NLP and the verification pass
        the tuned gains as block parameters (``"<name>.kp"``), so one
        controller serves every candidate.
        """
        if self.kind is None:
            sys = self.controller
            return sys.smoothed(smooth) if smooth and hasattr(sys, "smoothed") else sys
        g = self.coding().middle() if gains is None else dict(gains)
        for k in self.kind.gains:
            if k not in g:
                g[k] = self._untuned(k)
        return self.kind.build(self, g, smooth)

    def _untuned(self, key: str) -> tuple[float, ...]:
        """A kind's gain that ``tunable`` leaves out: its baseline value, or the
        geometric middle of its bounds where there is none."""
        lo, hi = self.bounds.of(key)
        n = self.arm.n_links
        return tuple(self.kind.baseline(self.arm).get(key, (math.sqrt(lo * hi),) * n))

    def baseline_gains(self) -> dict[str, tuple[float, ...]]:
        """The gains the tuned ones are compared with: Table 3's for a kind on the
        paper's 3-link arm, the controller system's own values otherwise."""
        if self.kind is not None:
            return self.kind.baseline(self.arm)
        sys = self.controller
        return {
            k: tuple(float(v) for v in np.ravel(sys.params[f"{sys.name}.{k}"]))
            for k in self.gain_keys
        }

    @property
    def smooth(self) -> float:
        """The NLP's smoothing width: ``solver.smooth`` or the controller's default."""
        if self.solver.smooth is not None:
            return float(self.solver.smooth)
        return self.kind.smooth if self.kind is not None else 0.1

    @property
    def margin(self) -> float:
        """The NLP's initial constraint margin: ``solver.margin`` or the controller's default."""
        if self.solver.margin is not None:
            return float(self.solver.margin)
        return self.kind.margin if self.kind is not None else 0.005

    @property
    def max_iter(self) -> int:
        """IPOPT's iteration limit per run: ``solver.max_iter`` or the controller's default."""
        if self.solver.max_iter is not None:
            return int(self.solver.max_iter)
        return self.kind.max_iter if self.kind is not None else 80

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
                if k in RENAMED:
                    raise ValueError(f"setting '{head}.{k}' is now called '{head}.{RENAMED[k]}'")
                if k not in known:
                    raise ValueError(f"unknown setting '{head}.{k}'{did_you_mean(k, known)}")
            top[head] = obj.replace(**sub) if isinstance(obj, ArmParams) else replace(obj, **sub)
        return replace(self, **top)

    @classmethod
    def from_toml(cls, path: str | Path, *, controller: str | None = None) -> TuningProblem:
        """Read a problem from a TOML file.

        Sections ``[arm]``, ``[requirements]``, ``[bounds]``, ``[solver]``, an
        array ``[[scenarios]]`` (keys of :class:`Scenario`, plus ``payload``
        and ``mass_scale`` of the scenario's arm) and top-level keys
        ``controller``, ``gravity_compensation``, ``anti_windup``,
        ``reference``, ``reference_time``, ``derivative``, ``sample_time``.
        ``controller`` overrides the
        file's (they must agree if both are given).

        Raises
        ------
        ValueError
            For a missing or unreadable file, invalid TOML, an unknown key
            or a bad value; the message names it.
        """
        return cls.from_settings(read_settings(path), controller=controller)

    @classmethod
    def from_settings(
        cls, settings: Mapping[str, Any], *, controller: str | None = None
    ) -> TuningProblem:
        """A problem from dotted settings (``{"requirements.undershoot": 10}``, ``"scenarios"``
        a list of tables), on the paper's arm with unit steps unless they say otherwise, and
        the kind's own defaults (:attr:`ControllerKind.defaults`: the PID's default problem
        asks for a steady-state error of at most 0.1 % of the step) where they are silent."""
        settings = dict(settings)
        given = settings.pop("controller", None)
        if (renamed := renamed_kind_message(given)) is not None:
            raise ValueError(f"settings: {renamed}")
        if given is not None and controller is not None and given != controller:
            raise ValueError(
                f"controller {controller!r} conflicts with the settings' controller = {given!r}"
            )
        controller = controller or given or "pid"
        if controller in KINDS:  # the kind's default problem, where the settings are silent
            settings = {**KINDS[controller].defaults, **settings}
        scen = settings.pop("scenarios", None)
        urdf = settings.pop("urdf", None)
        tip = settings.pop("urdf_tip_link", None)
        arm_changes = {k[4:]: v for k, v in settings.items() if k.startswith("arm.")}
        rest = {k: v for k, v in settings.items() if not k.startswith("arm.")}
        if urdf is not None:
            if arm_changes:
                raise ValueError(
                    f"the arm is read from the URDF {str(urdf)!r}: [arm] settings "
                    f"{sorted(arm_changes)} do not apply to it"
                )
            try:
                problem = cls.for_urdf(urdf, tip_link=tip, controller=controller)
            except (OSError, ValueError) as exc:
                raise ValueError(f"urdf {str(urdf)!r}: {exc}") from None
        else:
            arm = ArmParams.paper().replace(**arm_changes) if arm_changes else ArmParams.paper()
            n = arm.n_links
            problem = cls(
                controller=controller,
                arm=arm,
                scenarios=(Scenario(amplitude=(1.0,) * n, initial=(0.0,) * n),),
            )
        if scen is not None:
            problem = replace(problem, scenarios=_scenarios(scen, problem.arm))
        return problem.with_changes(rest)


_SECTIONS = ("arm", "requirements", "bounds", "solver")
_TOP = (
    "controller",
    "urdf",
    "urdf_tip_link",
    "gravity_compensation",
    "anti_windup",
    "reference",
    "reference_time",
    "derivative",
    "sample_time",
)
_SCENARIO_ARM = ("payload", "mass_scale")


def read_settings(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration into dotted settings (``{"requirements.undershoot": 10}``)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ValueError(f"config file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"config file {str(path)!r} is a directory") from None
    except UnicodeDecodeError:
        raise ValueError(f"config file {str(path)!r} is not a text file") from None
    except OSError as exc:
        raise ValueError(f"config file {str(path)!r} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    settings: dict[str, Any] = {}
    for key, value in data.items():
        if key in _SECTIONS:
            if not isinstance(value, dict):
                raise ValueError(f"config [{key}] must be a table")
            for k, v in value.items():
                settings[f"{key}.{k}"] = v
        elif key == "scenarios" or key in _TOP:
            settings[key] = value
        else:
            known = sorted([*_SECTIONS, "scenarios", *_TOP])
            raise ValueError(f"config: unknown key {key!r}{did_you_mean(key, known)}")
    return settings


def _scenarios(tables: Any, arm: ArmParams | UrdfArm) -> tuple[Scenario, ...]:
    """Scenarios from TOML tables; ``payload`` and ``mass_scale`` change the scenario's arm."""
    if not isinstance(tables, list) or not all(isinstance(s, dict) for s in tables):
        raise ValueError("config [[scenarios]] must be an array of tables")
    known = {f.name for f in fields(Scenario)} - {"arm"}
    built = []
    for k, table in enumerate(tables):
        s = dict(table)
        bad = set(s) - known - set(_SCENARIO_ARM)
        if bad:
            raise ValueError(
                f"scenario {k + 1}: unknown key(s) {sorted(bad)}; "
                f"known: {sorted(known | set(_SCENARIO_ARM))}"
            )
        s.setdefault("name", f"scenario {k + 1}")
        own = arm
        if isinstance(arm, UrdfArm):  # the URDF's masses and inertias scaled, a payload
            if "payload" in s or "mass_scale" in s:
                scale, payload = float(s.pop("mass_scale", 1.0)), float(s.pop("payload", 0.0))
                own = ArmVariant.scaled(arm, scale, payload, s["name"])
        else:
            if "payload" in s:
                own = own.replace(payload=s.pop("payload"))
            if "mass_scale" in s:
                scale = float(s.pop("mass_scale"))
                own = own.replace(masses=[m * scale for m in own.masses])
        built.append(Scenario(**s, arm=own if own is not arm and own != arm else None))
    return tuple(built)
