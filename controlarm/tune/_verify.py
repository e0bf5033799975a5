"""Verification of gains by exact simulation: the requirement table, the Monte Carlo check.

"Optimise smooth, verify exact": whatever the NLP found is simulated on the
exact closed loop (real saturation, no smoothing) and measured with the
same step metrics as every report. One compiled exact loop per scenario
serves every candidate, the gains passed as block parameters.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .._closed_loop import ClosedLoop, closed_loop
from .._typing import Gains
from ..arm import planar_arm
from ..controllers import ControllerIOSystem, quintic
from ..metrics import LinkMetrics, StepMetrics, step_metrics
from ..simulation import SimulationError, simulate, simulate_batch
from ._problem import Requirements, Scenario, TuningProblem
from ._result import RequirementCheck

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "exact_loops",
    "gain_params",
    "monte_carlo",
    "requirement_checks",
    "scenario_inputs",
    "verify",
    "worst_settling",
]

_BIND = 0.05  # a requirement that holds with less than 5 % to spare binds


def scenario_inputs(problem: TuningProblem, scenario: Scenario, timepts: np.ndarray) -> np.ndarray:
    """The reference fed to the controller, shape (n, N)."""
    q0 = np.array(scenario.initial)
    qf = q0 + np.array(scenario.amplitude)
    if problem.reference == "quintic":
        return quintic(q0, qf, t0=0.0, tf=problem.reference_time)(timepts)
    return np.repeat(qf[:, None], timepts.size, axis=1)


def gain_params(ctrl: ControllerIOSystem, gains: Gains) -> dict[str, np.ndarray]:
    """Gains as the controller block's parameters: one compiled loop serves every candidate."""
    return {f"{ctrl.name}.{k}": np.asarray(v, float) for k, v in gains.items()}


@functools.lru_cache(maxsize=8)
def exact_loops(problem: TuningProblem):
    """The exact controller (placeholder gains) and one closed loop per scenario."""
    ctrl = problem.controller_for()
    return ctrl, [closed_loop(planar_arm(sc.arm or problem.arm), ctrl) for sc in problem.scenarios]


def _grid(problem: TuningProblem, dt: float) -> np.ndarray:
    duration = problem.solver.duration
    return np.linspace(0.0, duration, round(duration / dt) + 1)


def _initial_state(loop: ClosedLoop, scenario: Scenario) -> np.ndarray:
    x0 = np.zeros(loop.nstates)
    x0[: len(scenario.initial)] = scenario.initial
    return x0


def verify(
    problem: TuningProblem, gains: Gains, *, dt: float = 0.001
) -> tuple[tuple[StepMetrics | None, ...], tuple[RequirementCheck, ...]]:
    """Simulate the exact closed loop (real saturation, no smoothing) and check requirements.

    Parameters
    ----------
    problem : TuningProblem
    gains : dict
        Per-link gains by name (``{"kp": [...], ...}``).
    dt : float
        Output grid of the simulation, s.

    Returns
    -------
    metrics : tuple of StepMetrics or None
        One per scenario (None where the simulation failed).
    checks : tuple of RequirementCheck
    """
    ctrl, loops = exact_loops(problem)
    params = gain_params(ctrl, gains)
    T = _grid(problem, dt)
    metrics, checks = [], []
    for sc, loop in zip(problem.scenarios, loops, strict=True):
        try:
            resp = simulate(
                loop, T, scenario_inputs(problem, sc, T), _initial_state(loop, sc), params
            )
            m = _scenario_metrics(problem, sc, resp)
        except SimulationError:
            m = None
        metrics.append(m)
        checks += requirement_checks(problem.requirements, m, sc.name, problem.arm.n_links)
    return tuple(metrics), tuple(checks)


def _scenario_metrics(
    problem: TuningProblem, sc: Scenario, resp: ct.TimeResponseData
) -> StepMetrics:
    """Step metrics of one scenario's response, measured against its step."""
    return _step_metrics(problem.requirements, sc, resp)


def _step_metrics(req: Requirements, sc: Scenario, resp: ct.TimeResponseData) -> StepMetrics:
    return step_metrics(
        resp,
        reference=np.array(sc.initial) + np.array(sc.amplitude),
        yinit=np.array(sc.initial),
        step_time=0.0,
        settling_threshold=req.settling_band,
    )


def requirement_checks(
    req: Requirements, m: StepMetrics | None, scenario: str, n: int
) -> list[RequirementCheck]:
    """The requirement table of one scenario (a failed simulation fails everything)."""
    out = []
    for i in range(n):
        lm = None if m is None else m[i]

        def get(attr: str, lm: LinkMetrics | None = lm) -> float:
            return math.inf if lm is None else getattr(lm, attr)

        rows = [
            ("overshoot (%)", get("overshoot"), req.overshoot),
            ("undershoot (%)", get("undershoot"), req.undershoot),
            ("rise to 90 % (s)", get("rise_start_time") + get("rise_time"), req.rise_time),
            ("settling time (s)", get("settling_time"), req.settling_time),
            ("steady-state error (%)", _sse_percent(lm), req.steady_state_error),
            ("peak torque (N m)", get("peak_torque"), req.tau_max),
        ]
        for name, value, limit in rows:
            if limit is None:
                continue
            holds = value <= limit * (1 + 1e-9) + 1e-12
            binds = holds and value >= limit * (1 - _BIND)
            out.append(
                RequirementCheck(
                    name, i + 1, scenario, float(value), float(limit), bool(holds), bool(binds)
                )
            )
    return out


def _sse_percent(lm: LinkMetrics | None) -> float:
    """``|reference - final value|`` in % of the step."""
    if lm is None:
        return math.inf
    return 100.0 * abs(lm.steady_state_error) / abs(lm.reference - lm.yinit)


def worst_settling(metrics: tuple[StepMetrics | None, ...]) -> float:
    """The largest settling time over links and scenarios (inf if a simulation failed)."""
    if any(m is None for m in metrics):
        return math.inf
    return max(lm.settling_time for m in metrics for lm in m)


def _requirements_hold(
    req: Requirements, scenario: Scenario, n: int, resp: ct.TimeResponseData
) -> bool:
    """Whether every requirement holds on one response: a batch summary, run in the
    workers (its arguments are plain values, so it travels to any executor)."""
    checks = requirement_checks(req, _step_metrics(req, scenario, resp), scenario.name, n)
    return all(c.holds for c in checks)


def monte_carlo(
    problem: TuningProblem,
    gains: Gains,
    samples: int,
    variation: float,
    *,
    executor: Any = None,
) -> dict[str, Any]:
    """Seeded random arms: the fraction on which every requirement still holds.

    Masses, inertias and lengths are varied by ``+-variation``, a payload of
    up to ``variation`` times the last mass added; the first scenario is
    simulated on each (one batch over the exact compiled loop, checked in
    the workers: only a yes or no per arm comes back). ``executor``: where
    the batch runs (a Dask ``distributed.Client``, see
    :func:`~controlarm.simulate_batch`); the fraction does not depend on it.
    """
    rng = np.random.default_rng(problem.solver.seed + 1)
    req = problem.requirements
    base = problem.arm
    n = base.n_links
    ctrl, loops = exact_loops(problem)
    loop = loops[0]  # every arm parameter is overridden below
    T = _grid(problem, 0.001)
    sc = problem.scenarios[0]
    params = []
    for _ in range(samples):

        def f():
            return rng.uniform(1 - variation, 1 + variation, n)

        arm = base.replace(
            masses=np.array(base.masses) * f(),
            inertias=np.array(base.inertias) * f(),
            lengths=np.array(base.lengths) * f(),
            payload=float(rng.uniform(0, variation * base.masses[-1])),
        )
        params.append(
            {f"arm.{k}": v for k, v in arm.as_vectors().items()} | gain_params(ctrl, gains)
        )
    batch = simulate_batch(
        loop,
        T,
        scenario_inputs(problem, sc, T),
        _initial_state(loop, sc),
        params=params,
        errors="mask",  # an arm whose simulation fails counts as failing the requirements
        executor=executor,
        summary=functools.partial(_requirements_hold, req, sc, n),
        progress=False,
    )
    ok = sum(bool(holds) for holds in batch.summaries)  # None (failed) counts as False
    return {
        "samples": samples,
        "fraction": ok / samples,
        "seed": problem.solver.seed + 1,
        "variation": variation,
    }
