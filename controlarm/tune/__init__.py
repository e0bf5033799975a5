"""Requirement-based gain tuning with CasADi and IPOPT (``python -m controlarm.tune``).

:func:`tune` takes a :class:`TuningProblem` (controller, arm, requirements,
bounds, scenarios, solver options), solves a single-shooting NLP over the
compiled closed loop from a seeded global first stage, tightens the settling
time while the requirements hold, verifies the gains by exact simulation and
returns a :class:`TuningResult` beside the paper's Table 3 gains and the
minimum-time bound.

``controlarm.tune`` is at once this package, the command ``python -m
controlarm.tune`` and the function: ``controlarm.tune(problem)`` calls
:func:`controlarm.tune.tune`, so the name is never shadowed (the package
is callable). Import the pieces from here::

    from controlarm.tune import TuningProblem, Requirements, tune

Layout: ``_kinds`` (the controller kinds: factory, gains, defaults,
baseline), ``_gains`` (gains and their bounds <-> the optimiser's vector),
``_requirements`` (what the loop must do), ``_scenarios`` (the experiments
and the arm's variants), ``_options`` (how the NLP is built and solved),
``_problem`` (the problem), ``_settings`` (TOML and dotted overrides),
``_nlp`` (the NLP), ``_verify`` (exact verification, Monte Carlo),
``_solve`` (:func:`tune` in stages), ``_bound`` (the minimum-time bound),
``_result``, ``_report`` and ``_plots`` (rendering), ``_load`` (results written whole
and :func:`load_controller`), ``_cli`` (the command
line, :func:`main`) and ``__main__``.
"""

import inspect as _inspect
import sys as _sys
import types as _types

from ._bound import MinimumTime, minimum_time
from ._certificate import Certificate, certify, failure_bound
from ._cli import main
from ._disturbance import DisturbanceRejection
from ._gains import Bounds
from ._joint_limits import JointLimits, JointVelocity
from ._kinds import CONTROLLERS, KINDS, ControllerKind
from ._load import LoadedController, load_controller
from ._options import (
    AllTimeCheck,
    Cost,
    Discretisation,
    GlobalSearch,
    RobustSearch,
    SettlingSearch,
    Smoothing,
    SolverOptions,
)
from ._oscillation import ResidualOscillation
from ._physical import JointInertia, joint_inertia, physical_bounds
from ._problem import TuningProblem
from ._requirements import (
    AtRest,
    CheckData,
    DiskMargin,
    GainMargin,
    NLPSignals,
    Overshoot,
    PeakVelocity,
    PhaseMargin,
    Requirement,
    Requirements,
    RiseTime,
    Row,
    Settling,
    Stable,
    SteadyStateError,
    TorqueLimit,
    Undershoot,
)
from ._result import MonteCarloCheck, RequirementCheck, RobustStory, TuningResult, TuningRun
from ._sampled import SampleTimeStudy, sample_time_study
from ._scenarios import Scenario
from ._solve import tune
from ._tracking import TrackingError
from ._uncertainty import Uncertainty
from ._verify import verify
from ._worst import WorstCase, worst_cases

__all__ = [
    "CONTROLLERS",
    "KINDS",
    "AllTimeCheck",
    "AtRest",
    "Bounds",
    "Certificate",
    "CheckData",
    "ControllerKind",
    "Cost",
    "Discretisation",
    "DiskMargin",
    "DisturbanceRejection",
    "GainMargin",
    "GlobalSearch",
    "JointInertia",
    "JointLimits",
    "JointVelocity",
    "LoadedController",
    "MinimumTime",
    "MonteCarloCheck",
    "NLPSignals",
    "Overshoot",
    "PeakVelocity",
    "PhaseMargin",
    "Requirement",
    "RequirementCheck",
    "Requirements",
    "ResidualOscillation",
    "RiseTime",
    "RobustSearch",
    "RobustStory",
    "Row",
    "SampleTimeStudy",
    "Scenario",
    "Settling",
    "SettlingSearch",
    "Smoothing",
    "SolverOptions",
    "Stable",
    "SteadyStateError",
    "TorqueLimit",
    "TrackingError",
    "TuningProblem",
    "TuningResult",
    "TuningRun",
    "Uncertainty",
    "Undershoot",
    "WorstCase",
    "certify",
    "failure_bound",
    "joint_inertia",
    "load_controller",
    "main",
    "minimum_time",
    "physical_bounds",
    "sample_time_study",
    "tune",
    "verify",
    "worst_cases",
]


class _CallablePackage(_types.ModuleType):
    """The ``controlarm.tune`` package, callable as the :func:`tune` function."""

    def __call__(self, *args, **kwargs) -> TuningResult:
        return tune(*args, **kwargs)


__signature__ = _inspect.signature(tune)
_sys.modules[__name__].__class__ = _CallablePackage
