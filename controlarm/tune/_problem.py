"""What a tuning problem is: which controller, which arm, what is required.

A frozen value built from the pieces in their own modules (requirements,
gain bounds, scenarios, solver options), so a problem can be written to and
read from a TOML file (:meth:`TuningProblem.from_toml`) and compared; the
command line maps its flags onto these fields one-to-one.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._typing import Gains
from .._validation import did_you_mean
from ..arm import ArmParams, RigidArm, as_arm, urdf_arm
from ..blocks import CasadiIOSystem
from ..controllers import DiscreteController, Reference
from ..controllers._discrete import check_dt
from ..simulation import Sensors, Timing
from ..simulation._sensors import check_effects
from ._fis_tuning import check_system_tunable, check_tunable, fis_options, join_fis
from ._from_settings import problem_from_settings
from ._gains import DEFAULT_BOUNDS, Bounds, GainCoding
from ._kinds import CONTROLLERS, KINDS, ControllerKind, option_error
from ._load import scenario_reference
from ._options import SolverOptions
from ._physical import inertia_envelope, urdf_bounds
from ._requirements import Requirements
from ._scenarios import Scenario, box_corners
from ._settings import changed_fields, read_settings
from ._uncertainty import Uncertainty

__all__ = ["TuningProblem"]

ANTI_WINDUP = ("none", "conditional", "back-calculation")  # as the pid factory takes
DERIVATIVE = ("measurement", "error")  # as the pd and pid factories take
URDF_SOLVER = SolverOptions().replace(max_iter=300, settling_iterations=0)
"""A URDF arm's default solver (:meth:`TuningProblem.for_urdf`; docs/urdf.rst)."""


@dataclass(frozen=True)
class TuningProblem:
    """A whole tuning problem: which controller, which arm, what is required.

    Parameters
    ----------
    controller : {"pd", "pid", "fuzzy_pd"} or ControllerIOSystem
        A controller kind the tuner builds (:data:`~controlarm.tune.KINDS`,
        named after the factories), or any controller system (e.g.
        ``controlarm.pid(..., tau_max=100)``) whose parameters ``tunable`` are
        tuned; its other parameters stay as they are.
    arm : RigidArm or ArmParams
        The nominal arm, named ``"arm"``: a planar arm (default Table 2; an
        ArmParams becomes its planar arm, which ``problem.arm`` then is), or
        a serial arm read from URDF (:func:`~controlarm.urdf_arm`; see
        :meth:`for_urdf` for its defaults: a step within the joint limits,
        the URDF's effort limits as ``tau_max``).
    requirements : Requirements, optional
        Default: the kind's default problem's (:attr:`ControllerKind.defaults
        <controlarm.tune.ControllerKind.defaults>`: the PID's asks for an error at
        rest of at most 0.1 % of the step), as on the command line.
    bounds : Bounds
        Bounds of the tuned gains by name; a kind's gain left out gets the
        kind's default (:attr:`ControllerKind.bounds
        <controlarm.tune.ControllerKind.bounds>`). A bound for a name that is
        no gain of this problem nor of any kind is an error.
    scenarios : tuple of Scenario
        Default: unit steps on all links at t = 0 from rest at q = 0.
    solver : SolverOptions
    gravity_compensation : bool
        Add the arm's g(q) as feed-forward to the controller (kinds only).
    anti_windup : str
        PID anti-windup at the torque limit (default ``"conditional"``; kinds only).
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
        Sample time of the controller, s (None, the default: continuous time). The
        kinds are built with ``dt=sample_time`` (forward-Euler integrator, the torque
        held between samples) for tuning and verification alike.
    sensors, timing : Sensors, Timing, optional
        With ``sample_time``: the noise, jitter or delay each of the certificate's
        arms draws (seeded per arm); the NLP and the verification stay noise-free.
    tunable : tuple of str, optional
        The controller parameters to tune (keys without the block name, one
        value per link, each with bounds in ``bounds``). Default: the kind's
        gains; required with a controller system. The fuzzy PD also takes
        ``"mf"`` (its FIS's input membership functions) and ``"rules"`` (its
        Sugeno consequents), e.g. ``("kp", "kd", "ku", "mf", "rules")``: the
        FIS's numbers join the decision vector, coded so that every iterate
        is an ordered, overlapping, covering FIS (see :doc:`/fuzzy`), and the
        tuned gains carry them under ``"fis"``.
    fis_radius : float
        With ``"mf"`` or ``"rules"`` tunable: how far the FIS may move from
        the start (the paper's), in (0, 1] (default 1: log-coded shares
        within a factor 3, consequents within the output range's width): a
        trust region, the regularisation toward the start FIS.
    fis_symmetric : bool
        With ``"mf"`` or ``"rules"`` tunable: tie the FIS's negative and
        positive halves (default False), so the tuned surface stays odd, the
        same response to a step up and down: each input's MFs ``k`` and
        ``n-1-k`` (by peak) are mirror images about 0, and a rule's consequent
        and its mirror rule's are opposite (see :doc:`/fuzzy`); about half the
        FIS's variables.
    uncertainty : Uncertainty, float or None
        The family of arms the gains must hold on (default
        :class:`~controlarm.tune.Uncertainty`: +-10 % on every link's mass,
        length or centre of mass, and inertia): :func:`~controlarm.tune.tune`
        searches it for the worst arms, tunes on them and certifies the gains
        on fresh arms from it. A number ``v`` is ``Uncertainty.uniform(v)``;
        ``None`` or ``0`` tunes on the nominal arm alone.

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

    controller: str | CasadiIOSystem | DiscreteController = "pid"
    arm: RigidArm = field(default_factory=ArmParams.paper)  # type: ignore[assignment]  # as_arm
    # None: the kind's default problem's requirements, set in __post_init__
    requirements: Requirements = None  # type: ignore[assignment]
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
    uncertainty: Uncertainty | None = field(default_factory=Uncertainty)
    fis_radius: float = 1.0
    fis_symmetric: bool = False
    sensors: Sensors | None = None
    timing: Timing | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "arm", as_arm(self.arm))  # an ArmParams: its planar arm
        unc = self.uncertainty
        if isinstance(unc, int | float) and not isinstance(unc, bool):
            if not (math.isfinite(unc) and 0 <= unc < 0.5):
                raise ValueError(f"uncertainty must be a relative range in [0, 0.5), got {unc!r}")
            object.__setattr__(self, "uncertainty", Uncertainty.uniform(unc))
        elif not (unc is None or isinstance(unc, Uncertainty)):
            raise ValueError(
                f"uncertainty must be an Uncertainty, a number or None, got {type(unc).__name__}"
            )
        if self.arm.name != "arm":
            raise ValueError(
                f"the arm must be named 'arm' (its parameters are 'arm.m', ...), got "
                f"{self.arm.name!r}"
            )
        if self.requirements is None:  # the kind's default problem, as on the command line
            own = self.kind.requirement_defaults() if self.kind is not None else {}
            object.__setattr__(self, "requirements", Requirements(**own))
        # the arm's joint limits where requirements.joint_limits / joint_velocity ask for them
        object.__setattr__(self, "requirements", self.requirements.for_arm(self.arm))
        n = self.arm.n_links
        self.requirements.check_joints(n)  # every per-joint limit has n entries
        if isinstance(self.controller, CasadiIOSystem | DiscreteController):
            check_system_tunable(self.system, self.tunable, n)
        elif self.controller not in CONTROLLERS:
            raise ValueError(
                f"controller must be one of {CONTROLLERS} or a controller system, got "
                f"{self.controller!r}{did_you_mean(str(self.controller), CONTROLLERS)}"
            )
        elif self.tunable is not None:
            check_tunable(KINDS[self.controller], tuple(self.tunable))
        if self.tunable is not None:
            object.__setattr__(self, "tunable", tuple(self.tunable))
        r = self.fis_radius
        if isinstance(r, bool) or not (isinstance(r, int | float) and 0 < r <= 1):
            raise ValueError(f"fis_radius must be a number in (0, 1], got {r!r}")
        if not isinstance(self.fis_symmetric, bool) or (self.fis_symmetric and not self.fis_parts):
            raise ValueError(
                "fis_symmetric must be True or False, True only with 'mf' or 'rules' in "
                f"tunable, got {self.fis_symmetric!r} with tunable={self.tunable!r}"
            )
        check_effects(self.sample_time, self.sensors, self.timing)
        self._check_bounds()
        object.__setattr__(self, "scenarios", self._scenarios_checked(n))
        self._check_structure()

    def _scenarios_checked(self, n: int) -> tuple[Scenario, ...]:
        """The scenarios, one amplitude per link (one given: every link's), each arm sharing
        the problem's arm's model; the arm's default step when none is given."""
        scenarios = tuple(self.scenarios)
        if scenarios == (Scenario(),):  # the arm's default step (a chain's: within its limits)
            scenarios = (Scenario.default_for(self.arm),)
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
            if sc.arm is not None and not self.arm.shares_model(as_arm(sc.arm)):
                raise ValueError(
                    f"scenario {sc.name!r}: its arm must share the problem's arm's model "
                    "(the problem's arm scaled, arm.scaled(...), or for a planar problem an "
                    "ArmParams)"
                )
            fixed.append(sc)
        return tuple(fixed)

    def _check_structure(self) -> None:
        """The structure options: known values, none a kind refuses, a valid sample time."""
        if self.reference not in ("step", "quintic"):
            raise ValueError(f"reference must be 'step' or 'quintic', got {self.reference!r}")
        if self.anti_windup not in ANTI_WINDUP:
            raise ValueError(
                f"anti_windup must be one of {ANTI_WINDUP}, got {self.anti_windup!r}"
                f"{did_you_mean(str(self.anti_windup), ANTI_WINDUP)}"
            )
        if not self.reference_time > 0:
            raise ValueError(f"reference_time must be positive, got {self.reference_time!r}")
        if self.derivative not in DERIVATIVE:
            raise ValueError(
                f"derivative must be one of {DERIVATIVE}, got {self.derivative!r}"
                f"{did_you_mean(str(self.derivative), DERIVATIVE)}"
            )
        if self.kind is not None:  # the options the kind refuses stay at their defaults
            default = {f.name: f.default for f in fields(self)}
            for option in self.kind.refuses:
                value = getattr(self, option, default.get(option))
                if option in default and value != default[option]:
                    raise ValueError(option_error(self.kind, option, value))
        if self.sample_time is not None:
            try:
                dt = check_dt(self.sample_time)
            except ValueError:
                raise ValueError(
                    "sample_time (the controller's sample time, s) must be a positive finite "
                    f"number or None, got {self.sample_time!r}"
                ) from None
            object.__setattr__(self, "sample_time", dt)

    def _check_bounds(self) -> None:
        """Every tuned gain has bounds; every bound is for a gain of this problem or a kind."""
        for key in self.gain_keys:
            if self._bound(key) is None:
                raise ValueError(f"bounds.{key} is None: a tuned gain needs (low, high)")
        known = {*self.gain_keys}
        for kind in KINDS.values():
            known |= {*kind.gains, *kind.bounds}
        for key in self.bounds:
            if key not in known:
                raise ValueError(
                    f"bounds for {key!r}, which is no gain of this problem "
                    f"{self.gain_keys} nor of a kind{did_you_mean(key, sorted(known))}"
                )

    def _bound(self, key: str) -> tuple[float, float] | None:
        """The (low, high) bounds of ``key``: the problem's, else the kind's default."""
        return self.bounds.of(key, self.kind.bounds if self.kind is not None else DEFAULT_BOUNDS)

    @property
    def system(self) -> CasadiIOSystem | DiscreteController:
        """The controller system the problem brings (a kind's problem has none)."""
        if isinstance(self.controller, str):
            raise TypeError(f"the {self.controller!r} problem has no controller system")
        return self.controller

    def _kind(self) -> ControllerKind:
        """The kind, where only a kind's problem gets (a controller system has none)."""
        if self.kind is None:
            raise TypeError(f"the problem of {self.system.name!r} has no controller kind")
        return self.kind

    def _span(self, key: str) -> tuple[float, float]:
        """The bounds of a tuned gain (every tuned gain has them: see _check_bounds)."""
        span = self._bound(key)
        if span is None:
            raise ValueError(f"bounds.{key} is None: a tuned gain needs (low, high)")
        return span

    @classmethod
    def for_urdf(
        cls, arm: str | Path | bytes | RigidArm, *, tip_link: str | None = None, **fields_: Any
    ) -> TuningProblem:
        """A problem on a URDF arm with the defaults of its file.

        ``arm`` is a :class:`~controlarm.UrdfArm` (any arm) or a URDF path or
        text (read with :func:`~controlarm.urdf_arm`, up to ``tip_link`` where
        the tree branches). Unless given: the scenario is the arm's
        :meth:`~controlarm.RigidArm.default_step` (a step within the joint limits),
        ``requirements.tau_max`` is the URDF's effort limit of each joint
        (100 N m where the URDF gives none), the joints keep within their position
        limits and below their velocity limits (``requirements.joint_limits = 0``,
        ``joint_velocity = 1``: :class:`~controlarm.tune.JointLimits`,
        :class:`~controlarm.tune.JointVelocity`), IPOPT has up to 300 iterations per
        solve and there is no settling-time search (``solver.max_iter = 300``,
        ``solver.settling_iterations = 0``: on 6 and 7 joints the kinds' 80 left
        solves short of a velocity limit, and each settling step costs a solve of the
        whole arm; ask for the search with ``solver.settling_iterations``), and the
        gains' bounds are the arm's physics (:func:`~controlarm.tune.physical_bounds`:
        per joint, bandwidths on its inertia envelope that the integrator and the sample
        rate follow, damping ratios 0.4 to 4; bounds given are used over them, and ``kd``
        bounds given without ``damping`` search ``kd`` within them). Other fields as the
        constructor.

        Examples
        --------
        >>> from controlarm.tune import TuningProblem
        >>> from controlarm.arm import sample_urdf
        >>> p = TuningProblem.for_urdf(sample_urdf("arm6"), controller="pd")
        >>> p.requirements.tau_max
        (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
        """
        if isinstance(arm, str | os.PathLike | bytes):
            arm = urdf_arm(arm, name="arm", tip_link=tip_link)
        arm = as_arm(arm)
        effort = np.asarray(arm.effort_limit, float)
        limits = tuple(float(v) if np.isfinite(v) and v > 0 else 100.0 for v in effort)
        req = fields_.pop("requirements", None)
        if req is None:  # the kind's default problem's, at the URDF's effort limits
            kind = KINDS.get(fields_.get("controller", "pid"))
            own: dict[str, Any] = dict(kind.requirement_defaults()) if kind is not None else {}
            # the URDF's limits: never through a stop, never above its velocity limit
            req = Requirements(
                **{**own, "tau_max": limits, "joint_limits": 0.0, "joint_velocity": 1.0}
            )
        fields_.setdefault("scenarios", (Scenario.default_for(arm),))
        fields_.setdefault("solver", URDF_SOLVER)
        fields_["bounds"] = urdf_bounds(
            arm,
            fields_["scenarios"],
            fields_.get("solver") or SolverOptions(),
            fields_.get("sample_time"),
            fields_.get("bounds"),
        )
        return cls(arm=arm, requirements=req, **fields_)

    def robust(self, variation: float) -> TuningProblem:
        """This problem tuned for arms within ``+-variation`` of its own.

        Each scenario is joined by the two corners of the box: every link's
        mass, length and inertia (a chain's masses and inertias: its geometry
        is its file's; :attr:`~controlarm.RigidArm.scalable`) ``1 + variation``
        times the nominal with a payload of ``variation`` times the last mass
        added (heavy), and ``1 - variation`` times without one (light); the
        scenarios are combined by the worst one (``solver.robust = "worst"``).
        The Monte Carlo check
        stays independent of these scenarios (random arms, its own seed).

        Examples
        --------
        >>> from controlarm.tune import TuningProblem
        >>> [sc.name for sc in TuningProblem(controller="pd").robust(0.1).scenarios]
        ['step', 'step, heavy +10%', 'step, light -10%']
        """
        added = box_corners(self.scenarios, self.arm, variation)
        return replace(
            self,
            scenarios=(*self.scenarios, *added),
            solver=self.solver.replace(robust="worst"),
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
            return self.system.name
        return self.kind.name + "".join(suffix for suffix, _ in self._variant())

    @property
    def label(self) -> str:
        """The controller's name in reports (PD, PID, FLC, ``PID, quintic move 1.5 s``, or
        the system's name)."""
        if self.kind is None:
            return self.system.name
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
        if self.fis_parts:  # the same name: its files are the fuzzy PD's
            out.append(
                (
                    "",
                    " and ".join({"mf": "MFs", "rules": "rules"}[k] for k in self.fis_parts)
                    + " tuned",
                )
            )
        return out

    @property
    def gain_keys(self) -> tuple[str, ...]:
        """The tuned parameters, in the optimiser's order."""
        if self.tunable is not None:
            parts = self.kind.fis_parts if self.kind is not None else ()
            return tuple(k for k in self.tunable if k not in parts)
        return self._kind().gains

    @property
    def fis_parts(self) -> tuple[str, ...]:
        """The parts of the fuzzy PD's FIS that are tuned: ``"mf"``, ``"rules"`` (or none)."""
        if self.tunable is None or self.kind is None:
            return ()
        return tuple(k for k in self.tunable if k in self.kind.fis_parts)

    def coding(self) -> GainCoding:
        """How the gains map to the optimiser's vector: each gain within its bounds, a
        kind's coded gains as the kind declares (:attr:`ControllerKind.ratios
        <controlarm.tune.ControllerKind.ratios>`: the PID's ``ki`` as its integral time
        ``kp / ki`` within ``bounds.integral_time``, when both are tuned;
        :attr:`~controlarm.tune.ControllerKind.products`: the fuzzy PD's ``kp`` and
        ``kd`` as its linear-region gains ``ku kp s``, ``s`` the FIS's slope at the
        origin, within ``bounds.kp`` and ``bounds.kd``)."""
        keys = self.gain_keys
        bounds = {k: self._span(k) for k in keys}
        ratios = {}
        for key, (over, quantity) in (self.kind.ratios if self.kind is not None else {}).items():
            span = self._bound(quantity)
            if span is not None and {key, over} <= set(keys):
                ratios[key] = over
                bounds[key] = span
        products = self.kind.products() if self.kind is not None else {}
        scales = {k: v for k, v in products.items() if k in keys and v[0] in keys}
        damping = {}
        for key, (over, quantity) in (self.kind.dampings if self.kind is not None else {}).items():
            span = self._bound(quantity)
            if span is not None and {key, over} <= set(keys) and not {key, over} & {*ratios}:
                damping[key] = (over, tuple(inertia_envelope(self.arm)))
                bounds[key] = span
        coding = GainCoding.from_bounds(keys, self.arm.n_links, bounds, ratios, scales, damping)
        fixed = {k: v for k, v in products.items() if k in keys and v[0] not in keys}
        if not fixed:
            return join_fis(self, coding)
        # the other factor is not tuned: the product's bounds are per-link bounds of the key
        n = coding.n
        lo, hi = coding.lower.copy(), coding.upper.copy()
        for k, (by, factor) in fixed.items():
            j = keys.index(k)
            other = np.asarray(self._untuned(by), float)
            lo[j * n : (j + 1) * n] -= np.log(factor * other)
            hi[j * n : (j + 1) * n] -= np.log(factor * other)
        return join_fis(self, replace(coding, lower=lo, upper=hi))

    def controller_for(
        self, gains: Gains | None = None, smooth: float = 0.0
    ) -> CasadiIOSystem | DiscreteController:
        """The controller with ``gains`` (default: placeholders, the middle of the
        bounds), exact or with its non-smooth parts smoothed (width ``smooth``).

        A kind's gains that ``tunable`` leaves out keep their baseline value
        (Table 3's, the fuzzy PD's default ``ku``), or the geometric middle of
        their bounds where there is none. The NLP and the verification pass
        the tuned gains as block parameters (``"<name>.kp"``), so one
        controller serves every candidate.
        """
        if self.kind is None:
            sys = self.system
            return sys.smoothed(smooth) if smooth and hasattr(sys, "smoothed") else sys
        kind = self.kind
        g = self.coding().middle() if gains is None else dict(gains)
        for k in kind.gains:
            if k not in g:
                g[k] = self._untuned(k)
        return kind.build(
            self.arm,
            g,
            tau_max=self.requirements.tau_max,
            smooth=smooth,
            sample_time=self.sample_time,
            fis_options=fis_options(self, gains),
            **self.structure(),
        )

    def structure(self) -> dict[str, Any]:
        """The kind's structure options as this problem builds it (the factory's keyword
        names: ``derivative``, ``filter_time``, ``anti_windup``, ...); empty for a
        controller system, which is built already."""
        if self.kind is None:
            return {}
        own = {f.name for f in fields(self)}
        return self.kind.structure(**{k: getattr(self, k) for k in self.kind.options if k in own})

    def reference_for(self, scenario: Scenario) -> Reference:
        """What the controller is fed in ``scenario``: its own trajectory
        (:attr:`Scenario.reference <controlarm.tune.Scenario.reference>`), else the step
        itself, or the quintic move to it over ``reference_time`` (with its ``qd_ref``
        and ``qdd_ref``)."""
        if scenario.reference is not None:
            return scenario.reference
        return scenario_reference(
            self.reference, self.reference_time, scenario.initial, scenario.amplitude
        )

    def _untuned(self, key: str) -> tuple[float, ...]:
        """A kind's gain that ``tunable`` leaves out: its baseline value, or the
        geometric middle of its bounds where there is none."""
        lo, hi = self._span(key)
        n = self.arm.n_links
        middle = np.broadcast_to(np.sqrt(np.multiply(lo, hi)), (n,))
        return tuple(self._kind().baseline(self.arm).get(key, tuple(map(float, middle))))

    def baseline_gains(self) -> dict[str, tuple[float, ...]]:
        """The gains the tuned ones are compared with: Table 3's for a kind on the
        paper's 3-link arm, the controller system's own values otherwise."""
        if self.kind is not None:
            return self.kind.baseline(self.arm)
        sys = self.system
        return {
            k: tuple(float(v) for v in np.ravel(sys.params[f"{sys.name}.{k}"]))
            for k in self.gain_keys
        }

    @property
    def smooth(self) -> float:
        """The NLP's smoothing width: ``solver.smooth`` or the controller's default."""
        if self.solver.smoothing.smooth is not None:
            return float(self.solver.smoothing.smooth)
        return self.kind.smooth if self.kind is not None else 0.1

    @property
    def margin(self) -> float:
        """The NLP's initial constraint margin: ``solver.margin`` or the controller's default."""
        if self.solver.smoothing.margin is not None:
            return float(self.solver.smoothing.margin)
        return self.kind.margin if self.kind is not None else 0.005

    @property
    def max_iter(self) -> int:
        """IPOPT's iteration limit per run: ``solver.max_iter`` or the controller's default."""
        if self.solver.search.max_iter is not None:
            return int(self.solver.search.max_iter)
        return self.kind.max_iter if self.kind is not None else 80

    def with_changes(self, changes: Mapping[str, Any]) -> TuningProblem:
        """Apply dotted overrides such as ``{"requirements.undershoot": 10}``."""
        return replace(self, **changed_fields(self, changes))

    @classmethod
    def from_toml(cls, path: str | Path, *, controller: str | None = None) -> TuningProblem:
        """Read a problem from a TOML file.

        Sections ``[arm]``, ``[requirements]``, ``[bounds]``, ``[solver]``,
        ``[uncertainty]``, ``[sensors]``, ``[timing]``, an array ``[[scenarios]]``
        (keys of :class:`Scenario`, plus ``payload`` and ``mass_scale`` of the
        scenario's arm) and the other fields as top-level keys (:doc:`/tuning`).
        ``controller`` overrides the file's (they must agree if both are given).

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
        return problem_from_settings(cls, settings, controller)
