"""What each controller kind the tuner knows means: one registry entry each.

An entry says how to build the controller from a problem and gains (exact,
or smoothed for the NLP), which of its parameters are the tuned gains, the
NLP's smoothing width and constraint margin that suit it, and its baseline
gains (the paper's Table 3). :data:`KINDS` holds the entries by name; a
problem may also bring its own controller system instead (see
:class:`~controlarm.tune.TuningProblem`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from .._typing import Gains
from ..arm import ArmParams
from ..controllers import (
    PAPER_GAINS,
    ControllerIOSystem,
    default_ku,
    discretize,
    fuzzy_pd,
    gravity_compensation,
    pd,
    pid,
)
from ..fuzzy import evalfis, paper_fis

if TYPE_CHECKING:  # the problem refers to the kinds: annotations only
    from ._problem import TuningProblem

__all__ = ["CONTROLLERS", "KINDS", "ControllerKind"]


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
    build : callable
        ``build(problem, gains, smooth) -> ControllerIOSystem``: the
        controller of a problem with per-link ``gains``, exact
        (``smooth=0``) or with its non-smooth parts smoothed.
    smooth : float
        Default smoothing width inside the NLP.
    margin : float
        Default fraction by which envelope bounds are tightened in the NLP.
    baseline : callable
        ``baseline(arm) -> dict``: the reference gains to compare with
        (Table 3's for the paper's 3-link arm, else empty).
    defaults : mapping
        Settings of this kind's default problem (dotted keys, as
        :meth:`TuningProblem.from_settings` takes them) where they differ
        from every kind's: the PID's steady-state requirement.
    max_iter : int
        Default IPOPT iteration limit per run.
    products : callable
        ``products() -> {key: (by, s)}``: gains the optimiser codes, and bounds,
        as the product ``s * by * key`` (see :class:`GainCoding`): the fuzzy
        PD's linear-region gains.
    """

    name: str
    label: str
    gains: tuple[str, ...]
    build: Callable[[TuningProblem, Gains, float], ControllerIOSystem]
    smooth: float
    margin: float
    baseline: Callable[[ArmParams], dict[str, tuple[float, ...]]]
    defaults: Mapping[str, object] = field(default_factory=dict)
    max_iter: int = 80
    products: Callable[[], Mapping[str, tuple[str, float]]] = dict


def _feedforward(problem: TuningProblem) -> ArmParams | None:
    return problem.arm if problem.gravity_compensation else None


def _sampled(problem: TuningProblem, ctrl: ControllerIOSystem) -> ControllerIOSystem:
    """The controller at the problem's sample time (itself when continuous)."""
    return ctrl if problem.sample_time is None else discretize(ctrl, problem.sample_time)


def _build_pd(problem: TuningProblem, g: Gains, smooth: float) -> ControllerIOSystem:
    lim = problem.requirements.tau_max
    ctrl = pd(
        g["kp"],
        g["kd"],
        tau_max=lim,
        arm=_feedforward(problem),
        derivative=problem.derivative,
        smooth=smooth,
    )
    return _sampled(problem, ctrl)


def _build_pid(problem: TuningProblem, g: Gains, smooth: float) -> ControllerIOSystem:
    ctrl = pid(
        g["kp"],
        g["ki"],
        g["kd"],
        tau_max=problem.requirements.tau_max,
        anti_windup=problem.anti_windup,
        arm=_feedforward(problem),
        derivative=problem.derivative,
        smooth=smooth,
    )
    return _sampled(problem, ctrl)


def _build_fuzzy_pd(problem: TuningProblem, g: Gains, smooth: float) -> ControllerIOSystem:
    ctrl = fuzzy_pd(
        g["kp"], g["kd"], ku=g["ku"], tau_max=problem.requirements.tau_max, smooth=smooth
    )
    arm = _feedforward(problem)
    return _sampled(problem, ctrl if arm is None else gravity_compensation(arm, ctrl))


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


def _table3(name: str, label: str, with_ku: bool = False) -> Callable[[ArmParams], dict]:
    def baseline(arm: ArmParams) -> dict[str, tuple[float, ...]]:
        if not isinstance(arm, ArmParams) or arm.n_links != 3:  # Table 3: the paper's arm
            return {}
        gains = {k: tuple(v) for k, v in PAPER_GAINS[name].items()}
        if with_ku:  # the paper gives no output gain: the default one
            gains["ku"] = tuple(float(v) for v in default_ku(arm))
        return gains

    baseline.__doc__ = f"Table 3's {label} gains (empty unless 3 links)."
    return baseline


KINDS: Mapping[str, ControllerKind] = MappingProxyType(
    {
        "pd": ControllerKind("pd", "PD", ("kp", "kd"), _build_pd, 0.1, 0.005, _table3("pd", "PD")),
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
        ),
    }
)
"""The controller kinds the tuner builds, by name (the factory's: ``"fuzzy_pd"``)."""

CONTROLLERS = tuple(KINDS)
"""Their names: ``("pd", "pid", "fuzzy_pd")``."""
