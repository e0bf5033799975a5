"""What each controller kind the tuner knows means: one registry entry each.

An entry says how to build the controller from an arm, gains and its
structure options (exact, or smoothed for the NLP), which structure options
it takes (and why it refuses others), which of its parameters are the tuned
gains and how the optimiser codes and bounds them, the NLP's smoothing width
and constraint margin that suit it, its default problem and its baseline
gains (the paper's Table 3). :data:`KINDS` holds the entries by name; a
problem may also bring its own controller system instead (see
:class:`~controlarm.tune.TuningProblem`). Nothing outside this module names
a kind.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._typing import ArmLike, Gains
from .._validation import did_you_mean
from ..arm import as_arm
from ..controllers import (
    PAPER_GAINS,
    ControllerIOSystem,
    DiscreteController,
    default_ku,
    discretize,
    fuzzy_pd,
    pd,
    pid,
)
from ..fuzzy import FIS, FISParameters, evalfis, paper_fis
from ._gains import DEFAULT_BOUNDS

__all__ = ["CONTROLLERS", "KINDS", "ControllerKind", "option_error"]


@dataclass(frozen=True)
class ControllerKind:
    """One kind of controller the tuner builds itself.

    Attributes
    ----------
    name : str
        Its name in problems, configuration files and on the command line:
        the factory's (``"pd"``, ``"pid"``, ``"fuzzy_pd"``).
    label : str
        Its name in reports (the paper's: PD, PID, FLC).
    gains : tuple of str
        The tuned parameters, in the optimiser's order.
    builder : callable
        ``builder(arm, gains, *, tau_max, smooth, **options) ->
        ControllerIOSystem``, every option of :attr:`options` given; call
        :meth:`build`, which checks and completes the options.
    smooth : float
        Default smoothing width inside the NLP.
    margin : float
        Default fraction by which envelope bounds are tightened in the NLP.
    baseline : callable
        ``baseline(arm) -> dict``: the reference gains to compare with
        (Table 3's for the paper's 3-link arm, else empty).
    defaults : mapping
        Requirements of this kind's default problem where they differ from
        every kind's, as dotted settings (``"requirements.<field>"``): the
        PID's steady-state requirement. A problem made without requirements,
        from Python or the command line, gets them.
    max_iter : int
        Default IPOPT iteration limit per run.
    products : callable
        ``products() -> {key: (by, s)}``: gains the optimiser codes, and bounds,
        as the product ``s * by * key`` (see :class:`GainCoding`): the fuzzy
        PD's linear-region gains.
    options : mapping
        The structure options it takes, under the factory's keyword names,
        with the values a problem builds it with unless told otherwise
        (``derivative``, ``filter_time``, ``gravity_compensation``,
        ``anti_windup``).
    refuses : mapping
        ``{option: why}``: problem options that are an error on this kind
        when set (the fuzzy PD's ``derivative`` and
        ``gravity_compensation``). A problem option neither taken nor refused
        does not apply to the kind (the PD has no integrator to hold).
    bounds : mapping
        Default ``(low, high)`` of its gains, and of the quantities of
        :attr:`ratios`, where the problem's :class:`Bounds` gives none.
    ratios : mapping
        ``{key: (over, quantity)}``: ``key`` coded as ``log(over / key)``
        within the bounds of ``quantity`` when both gains are tuned and that
        bound is not None: the PID's ``ki`` as its integral time
        ``T_i = kp / ki``.
    dampings : mapping
        ``{key: (over, quantity)}``: ``key`` coded as its damping ratio
        ``key / (2 sqrt(J over))`` on each joint's inertia envelope ``J`` within
        the bounds of ``quantity`` when both gains are tuned and that bound is
        not None: the PD's and PID's ``kd`` on ``kp``, within ``bounds.damping``.
    effort : int
        How long it takes to tune, relative to the other kinds: the command
        line starts the costliest first, so that no core waits long at the end.
    fis_parts : tuple of str
        Parts of its fuzzy inference system that a problem's ``tunable`` may
        name besides the gains: the fuzzy PD's ``"mf"`` (the input membership
        functions) and ``"rules"`` (the Sugeno consequents); see
        :class:`~controlarm.tune.TuningProblem`.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune import KINDS
    >>> ctrl = KINDS["pid"].build(controlarm.ArmParams.paper(),
    ...                           controlarm.PAPER_GAINS["pid"], tau_max=100.0)
    >>> ctrl.options["anti_windup"], ctrl.options["derivative"]
    ('conditional', 'measurement')
    """

    name: str
    label: str
    gains: tuple[str, ...]
    builder: Callable[..., ControllerIOSystem]
    smooth: float
    margin: float
    baseline: Callable[[ArmLike], dict[str, tuple[float, ...]]]
    defaults: Mapping[str, object] = field(default_factory=dict)
    max_iter: int = 80
    products: Callable[[], Mapping[str, tuple[str, float]]] = dict
    options: Mapping[str, object] = field(default_factory=dict)
    refuses: Mapping[str, str] = field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float] | None] = field(default_factory=dict)
    ratios: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    dampings: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    effort: int = 1
    fis_parts: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        bad = [k for k in self.defaults if not k.startswith("requirements.")]
        if bad:
            raise ValueError(
                f"kind {self.name!r}: defaults are requirements ('requirements.<field>'), "
                f"got {bad}"
            )
        both = set(self.options) & set(self.refuses)
        if both:
            raise ValueError(f"kind {self.name!r} both takes and refuses {sorted(both)}")

    def requirement_defaults(self) -> dict[str, object]:
        """:attr:`defaults` as keywords of :class:`Requirements`."""
        return {k.split(".", 1)[1]: v for k, v in self.defaults.items()}

    def structure(self, **options: Any) -> dict[str, object]:
        """Every structure option, ``options`` over the kind's own values.

        Raises
        ------
        TypeError
            For an option the kind does not take; the message names it and
            the options it takes.
        """
        unknown = [k for k in options if k not in self.options]
        if unknown:
            known = tuple(self.options)
            raise TypeError(
                f"the {self.name} kind takes the structure options {known}, got "
                f"{unknown[0]!r}{did_you_mean(unknown[0], known)}"
            )
        return {**self.options, **options}

    def build(
        self,
        arm: ArmLike,
        gains: Gains,
        *,
        tau_max: float | tuple[float, ...],
        smooth: float = 0.0,
        sample_time: float | None = None,
        fis_options: Mapping[str, Any] | None = None,
        **options: Any,
    ) -> ControllerIOSystem | DiscreteController:
        """The controller with per-link ``gains`` on ``arm``.

        Parameters
        ----------
        arm : ArmParams or UrdfArm
            The arm the controller is for (its ``g(q)`` when it compensates
            gravity).
        gains : dict
            Per-link values of every gain in :attr:`gains`.
        tau_max : float or tuple of float
            Torque limit per joint, N m.
        smooth : float
            Width of the smoothed non-smooth parts (0: the exact law).
        sample_time : float, optional
            Sample time, s: the controller sampled (``dt=`` of the
            factories); None is continuous.
        **options
            Structure options of :attr:`options` (the kind's values where
            not given).
        fis_options : mapping, optional
            The factory's ``fis`` and ``tunable_fis`` (kinds with
            :attr:`fis_parts` only).

        Returns
        -------
        ControllerIOSystem or DiscreteController
        """
        full = self.structure(**options)
        missing = [k for k in self.gains if k not in gains]
        if missing:
            raise ValueError(f"the {self.name} kind needs gains {self.gains}, missing {missing}")
        g = {k: gains[k] for k in self.gains}
        if fis_options and not self.fis_parts:
            raise TypeError(f"the {self.name} kind has no FIS, got fis_options {fis_options}")
        own = dict(fis_options or {})
        ctrl = self.builder(arm, g, tau_max=tau_max, smooth=smooth, **full, **own)
        return ctrl if sample_time is None else discretize(ctrl, sample_time)


def option_error(kind: ControllerKind, option: str, value: object) -> str | None:
    """Why ``option=value`` is an error on ``kind`` (one it refuses), else None."""
    if option not in kind.refuses:
        return None
    takers = " and ".join(k.name for k in KINDS.values() if option in k.options)
    return f"{option}={value!r} is for the {takers} kinds; {kind.refuses[option]}"


def _build_pd(
    arm: ArmLike,
    g: Gains,
    *,
    tau_max: Any,
    smooth: float,
    derivative: str,
    filter_time: float,
    gravity_compensation: bool,
) -> ControllerIOSystem:
    return pd(
        g["kp"],
        g["kd"],
        tau_max=tau_max,
        arm=arm if gravity_compensation else None,
        derivative=derivative,
        filter_time=filter_time,
        smooth=smooth,
    )


def _build_pid(
    arm: ArmLike,
    g: Gains,
    *,
    tau_max: Any,
    smooth: float,
    derivative: str,
    filter_time: float,
    gravity_compensation: bool,
    anti_windup: str,
) -> ControllerIOSystem:
    return pid(
        g["kp"],
        g["ki"],
        g["kd"],
        tau_max=tau_max,
        anti_windup=anti_windup,
        arm=arm if gravity_compensation else None,
        derivative=derivative,
        filter_time=filter_time,
        smooth=smooth,
    )


def _build_fuzzy_pd(
    arm: ArmLike,
    g: Gains,
    *,
    tau_max: Any,
    smooth: float,
    fis: FIS | None = None,
    tunable_fis: bool | FISParameters = False,
) -> ControllerIOSystem:
    return fuzzy_pd(
        g["kp"],
        g["kd"],
        ku=g["ku"],
        tau_max=tau_max,
        smooth=smooth,
        fis=fis,
        tunable_fis=tunable_fis,
    )


@functools.cache
def _fuzzy_products() -> Mapping[str, tuple[str, float]]:
    """The fuzzy PD's linear-region gains: ``ku kp s1`` and ``ku kd s2``, ``s`` the
    slopes of its FIS at the origin (central differences; 1/2 for the paper's).

    Near rest the fuzzy PD is a PD with these gains: bounds on them keep the loop as
    stiff as a PD's within its bounds, whatever the split between ``kp`` and ``ku``.
    """
    h = 1e-4
    y = evalfis(paper_fis(), np.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]]))
    s1, s2 = (y[0] - y[1]) / (2 * h), (y[2] - y[3]) / (2 * h)
    return MappingProxyType({"kp": ("ku", float(s1)), "kd": ("ku", float(s2))})


def _table3(name: str, label: str, with_ku: bool = False) -> Callable[[ArmLike], dict]:
    def baseline(arm: ArmLike) -> dict[str, tuple[float, ...]]:
        rigid = as_arm(arm)  # an ArmParams has no kind
        if rigid.kind != "planar" or rigid.n_links != 3:  # Table 3: the paper's arm
            return {}
        gains = {k: tuple(v) for k, v in PAPER_GAINS[name].items()}
        if with_ku:  # the paper gives no output gain: the default one
            gains["ku"] = tuple(float(v) for v in default_ku(rigid))
        return gains

    baseline.__doc__ = f"Table 3's {label} gains (empty unless 3 links)."
    return baseline


_PD_OPTIONS = {"derivative": "measurement", "filter_time": 0.01, "gravity_compensation": False}
"""The pd factory's structure as the tuner builds it: derivative on the measurement (10 ms
filter when on the error), no feed-forward."""


def _bounds(*keys: str) -> Mapping[str, tuple[float, float] | None]:
    return MappingProxyType({k: DEFAULT_BOUNDS[k] for k in keys})


_DAMPING = MappingProxyType({"kd": ("kp", "damping")})
"""The PD's and PID's ``kd`` as a damping ratio on ``kp`` where ``bounds.damping`` is set."""


KINDS: Mapping[str, ControllerKind] = MappingProxyType(
    {
        "pd": ControllerKind(
            "pd",
            "PD",
            ("kp", "kd"),
            _build_pd,
            0.1,
            0.005,
            _table3("pd", "PD"),
            options=MappingProxyType(_PD_OPTIONS),
            bounds=_bounds("kp", "kd", "damping"),
            dampings=_DAMPING,
            effort=2,
        ),
        # a PID is for the offset a PD leaves: its default problem asks the error at
        # rest to be within 0.1 % of the step, which only integral action meets
        "pid": ControllerKind(
            "pid",
            "PID",
            ("kp", "ki", "kd"),
            _build_pid,
            0.1,
            0.005,
            _table3("pid", "PID"),
            MappingProxyType({"requirements.steady_state_error": 0.1}),
            options=MappingProxyType({**_PD_OPTIONS, "anti_windup": "conditional"}),
            bounds=_bounds("kp", "ki", "kd", "integral_time", "damping"),
            ratios=MappingProxyType({"ki": ("kp", "integral_time")}),
            dampings=_DAMPING,
            effort=1,
        ),
        # the fuzzy PD's clipped inputs span [-1, 1], smoothed within 0.5 of their ends
        # (exact near rest); its smoothed clipping differs more from the exact one (a
        # wider margin), and it needs more iterations from the default start
        "fuzzy_pd": ControllerKind(
            "fuzzy_pd",
            "FLC",
            ("kp", "kd", "ku"),
            _build_fuzzy_pd,
            1.0,
            0.02,
            _table3("fuzzy_pd", "FLC", with_ku=True),
            max_iter=150,
            products=_fuzzy_products,
            refuses=MappingProxyType(
                {
                    "derivative": "the fuzzy PD's inputs are the error and the joint velocity",
                    "gravity_compensation": "the fuzzy PD takes no feed-forward (its output "
                    "gain ku is sized for gravity)",
                }
            ),
            bounds=_bounds("kp", "kd", "ku"),
            effort=3,
            fis_parts=("mf", "rules"),
        ),
    }
)
"""The controller kinds the tuner builds, by name (the factory's: ``"fuzzy_pd"``)."""

CONTROLLERS = tuple(KINDS)
"""Their names: ``("pd", "pid", "fuzzy_pd")``."""
