"""The small tuning problems the tuner's tests share: one link, 2 s, coarse grids, small
enough for CI, the same machinery as the default problem."""

from __future__ import annotations

from controlarm import ArmParams
from controlarm.tune import Bounds, Requirements, Scenario, SolverOptions, TuningProblem

ONE = ArmParams(masses=[1.0], lengths=[0.5], inertias=[0.05])
TWO = ArmParams(masses=[1.0, 0.5], lengths=[0.5, 0.4], inertias=[0.05, 0.02])
FAST = SolverOptions(
    duration=2.0,
    dt=0.002,
    constraint_dt=0.02,
    samples=12,
    starts=1,
    max_iter=60,
    settling_iterations=1,
)
BOUNDS = Bounds(kp=(1.0, 500.0), ki=(0.1, 500.0), kd=(0.1, 50.0))
STEP = (Scenario(amplitude=(1.0,), initial=(0.0,)),)


def small(controller="pd", *, solver: SolverOptions = FAST, **req) -> TuningProblem:
    """A unit step of the one-link arm at 20 N m, requirements ``req`` over the defaults."""
    return TuningProblem(
        controller=controller,
        arm=ONE,
        scenarios=STEP,
        requirements=Requirements(**({"tau_max": 20.0} | req)),
        bounds=BOUNDS,
        solver=solver,
        uncertainty=None,  # nominal: the robust tuning has its own tests
    )
