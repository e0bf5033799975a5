"""Verification of gains by exact simulation: the requirement table, the Monte Carlo check.

"Optimise smooth, verify exact": whatever the NLP found is simulated on the
exact closed loop (real saturation, no smoothing) and measured with the
same step metrics as every report. One compiled exact loop per scenario
serves every candidate, the gains passed as block parameters.

With ``problem.sample_time`` set the exact loop is a sampled-data loop
(:class:`~controlarm.SampledLoop`): :func:`controlarm.simulate` runs it (the
controller updated at the sample instants, the arm integrated by CVODES in
between with the torque held), its rest point is the fixed point of the
per-sample map and its stability that of the map's Jacobian (see
:mod:`._equilibrium`), and the responses are measured at the sample
instants (the output grid ``dt`` rounded to a whole number of samples).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._closed_loop import ClosedLoop
from .._typing import Gains
from ..controllers import ControllerIOSystem
from ..metrics import StepMetrics, step_metrics
from ..simulation import SampledLoop, SimulationError, simulate, simulate_batch
from ._disturbance import (
    disturbance_inputs,
    disturbance_metrics,
    held_inputs,
    held_start,
    refuse_many_arms,
    scenario_loop,
)
from ._equilibrium import (
    Equilibrium,
    LoopRest,
    converged_at,
    distance,
    mode_rest,
    state_scale,
)
from ._problem import TuningProblem
from ._requirements import CheckData, Requirements, SteadyStateError
from ._result import MonteCarloCheck, RequirementCheck
from ._scenarios import Scenario
from ._verdict import Verdict

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "ArmOutcome",
    "Verification",
    "check_arms",
    "exact_loops",
    "gain_params",
    "monte_carlo",
    "requirement_checks",
    "scenario_inputs",
    "verify",
    "verify_all_time",
    "worst_settling",
]

_BIND = 0.05  # a requirement that holds with less than 5 % to spare binds


def scenario_inputs(
    problem: TuningProblem, scenario: Scenario, timepts: np.ndarray, loop: Any = None
) -> np.ndarray:
    """The reference fed to the controller: ``q_ref``, shape (n, N), or with ``loop`` the
    loop's whole input array by label (``q_ref[i]``, and ``qd_ref[i]``, ``qdd_ref[i]`` for
    a controller that reads them; a disturbance scenario's ``d[i]``)."""
    if scenario.disturbance is not None:
        return disturbance_inputs(scenario, timepts, loop)
    ref = problem.reference_for(scenario)
    if loop is not None:
        return ref.inputs_for(loop, timepts)
    return ref.evaluate(timepts)[0]


def gain_params(ctrl: ControllerIOSystem, gains: Gains) -> dict[str, np.ndarray]:
    """Gains as the controller block's parameters: one compiled loop serves every candidate."""
    return {f"{ctrl.name}.{k}": np.asarray(v, float) for k, v in gains.items()}


@functools.lru_cache(maxsize=8)
def exact_loops(problem: TuningProblem):
    """The exact controller (placeholder gains) and one closed loop per scenario."""
    ctrl = problem.controller_for()
    return ctrl, [scenario_loop(sc.arm or problem.arm, ctrl, (sc,)) for sc in problem.scenarios]


def _output_step(loop: ClosedLoop | SampledLoop, dt: float) -> float:
    """The output grid's step: ``dt``, or for a sampled loop the nearest whole number
    of samples (at least one: its outputs exist at the sample instants)."""
    if not isinstance(loop, SampledLoop):
        return dt
    return loop.dt * max(1, round(dt / loop.dt))


def _grid_to(loop: ClosedLoop | SampledLoop, horizon: float, dt: float) -> np.ndarray:
    """Output times from 0 to ``horizon`` (a sampled loop's: sample instants, the last
    at or after ``horizon``)."""
    if not isinstance(loop, SampledLoop):
        return np.linspace(0.0, horizon, round(horizon / dt) + 1)
    step = _output_step(loop, dt)
    return step * np.arange(math.ceil(horizon / step - 1e-9) + 1)


def _grid(problem: TuningProblem, dt: float, loop: ClosedLoop | SampledLoop | None = None):
    if loop is None:
        duration = problem.solver.discretisation.duration
        return np.linspace(0.0, duration, round(duration / dt) + 1)
    return _grid_to(loop, problem.solver.discretisation.duration, dt)


def _initial_state(loop: ClosedLoop, scenario: Scenario) -> np.ndarray:
    x0 = np.zeros(loop.nstates)
    x0[: len(scenario.initial)] = scenario.initial
    return x0


@dataclass(frozen=True)
class Verification:
    """The exact check of one gain set, for all time.

    Attributes
    ----------
    metrics : tuple of StepMetrics or None
        One per scenario, over the whole simulated run (None where the
        simulation failed).
    checks : tuple of RequirementCheck
        The requirement table, with each scenario's equilibrium rows.
    equilibria : tuple of Equilibrium
        One per scenario.
    """

    metrics: tuple[StepMetrics | None, ...]
    checks: tuple[RequirementCheck, ...]
    equilibria: tuple[Equilibrium, ...]


def verify(
    problem: TuningProblem, gains: Gains, *, dt: float = 0.001
) -> tuple[tuple[StepMetrics | None, ...], tuple[RequirementCheck, ...]]:
    """Check requirements on the exact closed loop (real saturation, no smoothing), for all time.

    For each scenario: the loop's equilibrium under the final reference, its
    local exponential stability (eigenvalues of the exact Jacobian), and a
    simulation until the state is within ``solver.convergence_tol`` of the
    equilibrium, at most ``solver.horizon_cap`` seconds; the requirements
    are checked over that whole run and the steady-state error is the
    equilibrium's (see :func:`verify_all_time`, which also returns the
    equilibria).

    Parameters
    ----------
    problem : TuningProblem
    gains : dict
        Per-link gains by name (``{"kp": [...], ...}``).
    dt : float
        Output grid of the simulation, s (with ``problem.sample_time`` set:
        rounded to a whole number of samples, at least one).

    Returns
    -------
    metrics : tuple of StepMetrics or None
        One per scenario (None where the simulation failed).
    checks : tuple of RequirementCheck
    """
    v = verify_all_time(problem, gains, dt=dt)
    return v.metrics, v.checks


def verify_all_time(problem: TuningProblem, gains: Gains, *, dt: float = 0.001) -> Verification:
    """:func:`verify` with the equilibria: a :class:`Verification`."""
    key = tuple((k, tuple(float(x) for x in np.ravel(v))) for k, v in gains.items())
    return _verify_cached(problem, key, dt)


@functools.lru_cache(maxsize=64)
def _verify_cached(problem: TuningProblem, key: tuple, dt: float) -> Verification:
    gains = {k: np.array(v) for k, v in key}
    ctrl, loops = exact_loops(problem)
    params = gain_params(ctrl, gains)
    metrics, checks, equilibria = [], [], []
    seen: set[int | None] = set()  # the margins depend on the arm and the gains: once per arm
    for sc, loop in zip(problem.scenarios, loops, strict=True):
        resp, eq, held = _run_to_rest(problem, sc, loop, params, dt)
        m = None if resp is None else _scenario_metrics(problem, sc, resp, held)
        metrics.append(m)
        equilibria.append(eq)
        arm_key = None if sc.arm is None else id(sc.arm)
        linear = None if arm_key in seen else (sc.arm or problem.arm, ctrl, params)
        seen.add(arm_key)
        checks += requirement_checks(
            problem.requirements,
            m,
            sc.name,
            problem.arm.n_links,
            eq,
            resp,
            linear,
            sc.reference,
            disturbance=(sc.disturbance, held),
        )
    return Verification(tuple(metrics), tuple(checks), tuple(equilibria))


def _simulate(problem, sc, loop, params, T, x0, joint_limits="ignore"):
    try:
        U = scenario_inputs(problem, sc, T, loop)
        return simulate(loop, T, U, x0, params, joint_limits=joint_limits)
    except SimulationError:
        return None


def _run_to_rest(
    problem: TuningProblem,
    sc: Scenario,
    loop: ClosedLoop,
    params: dict[str, np.ndarray],
    dt: float,
    joint_limits: str = "ignore",
) -> tuple[ct.TimeResponseData | None, Equilibrium, np.ndarray | None]:
    """Simulate the window, find the equilibrium, then simulate until the state is there
    (the horizon from the slowest time constant, doubled while short, up to the cap); and
    a disturbance scenario's held angles (its start: the rest without the disturbance).

    A continuous loop with dry friction (simulated exactly, by stick-slip) comes to rest
    in a dead band, not at the smoothed loop's root: its rest point is the exact
    simulation's, found again from the end of each run (see :func:`._equilibrium.mode_rest`;
    every joint stuck and nothing else moving is at rest, exactly). ``joint_limits``: as
    for :func:`controlarm.simulate` (the certificate's ``"stop"``)."""
    cap = problem.solver.verification.horizon_cap
    tol = problem.solver.verification.convergence_tol
    n = problem.arm.n_links
    amp = np.array(sc.amplitude)
    ref = np.array(sc.initial) + amp
    rest = LoopRest(loop)
    p = rest.param_vector(params)
    dry = rest.dry_layout(p)
    T = _grid(problem, dt, loop)
    u = scenario_inputs(problem, sc, T[-1:], loop)[:, -1]
    x0, held_x = _initial_state(loop, sc), None
    if sc.disturbance is not None:  # from rest at the held angles: errors from them
        U0 = scenario_inputs(problem, sc, T[:1], loop)
        held_x = held_start(rest, sc, held_inputs(U0, loop.input_labels), p)
        ref = np.array(sc.initial) if held_x is None else held_x[:n]
        x0 = x0 if held_x is None else held_x
    guess = np.zeros(rest.nstates)
    guess[:n] = ref

    def locate(resp: ct.TimeResponseData | None) -> tuple[np.ndarray | None, np.ndarray]:
        end = None if resp is None else np.asarray(resp.states)[:, -1]
        if dry is not None:
            return (
                (None, np.zeros(0, complex))
                if end is None
                else mode_rest(rest.block, dry, u, p, end)
            )
        return rest.find(u, p, [guess] if end is None else [end, guess])

    resp = _simulate(problem, sc, loop, params, T, x0, joint_limits)
    x_eq, eig = locate(resp)
    stable, tc = (False, math.inf) if x_eq is None else rest.stability(eig)
    t_conv = math.inf
    # a run that ends with a joint stuck short of its rest while an integrator still
    # winds (no rest point in that mode) has not come to rest yet: it runs on to the cap
    while resp is not None and (stable or (dry is not None and x_eq is None)):
        if x_eq is None:  # stuck short, still winding: twice as long
            if T[-1] >= cap:
                break
            horizon = 2 * T[-1]
        else:
            X = np.asarray(resp.states)
            scale = state_scale(x_eq, amp)
            t_conv = converged_at(T, X, x_eq, scale, tol)
            if math.isfinite(t_conv) or T[-1] >= cap:
                break
            # exponential decay from where the run ends: the time to the tolerance, with room
            d = distance(X[:, -1], x_eq, scale)
            need = T[-1] + 1.5 * tc * math.log(max(d / tol, math.e)) + 1.0
            horizon = max(need, 2 * T[-1])
        T = _grid_to(loop, min(cap, horizon), dt)
        resp = _simulate(problem, sc, loop, params, T, x0, joint_limits)
        if dry is not None and resp is not None:  # where the exact loop now comes to rest
            x_eq, eig = locate(resp)
            stable, tc = (False, math.inf) if x_eq is None else rest.stability(eig)
    verdict = Verdict(sc.name, rest, ref, amp, cap, tol, dry is not None)
    held = None if sc.disturbance is None or held_x is None else x0[:n]
    return resp, verdict(resp, T[-1], x_eq, eig, stable, tc, t_conv), held


def _scenario_metrics(
    problem: TuningProblem, sc: Scenario, resp: ct.TimeResponseData, held: Any = None
) -> StepMetrics:
    """Step metrics of one scenario's response, measured against its step (a disturbance
    scenario's: see :func:`~._disturbance.disturbance_metrics`)."""
    if sc.disturbance is not None:
        return disturbance_metrics(sc, resp, held)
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
    req: Requirements,
    m: StepMetrics | None,
    scenario: str,
    n: int,
    eq: Equilibrium | None = None,
    response: ct.TimeResponseData | None = None,
    linear: tuple[Any, Any, dict[str, np.ndarray]] | None = None,
    trajectory: Any = None,
    *,
    disturbance: tuple[Any, Any] = (None, None),
) -> list[RequirementCheck]:
    """The requirement table of one scenario (a failed simulation fails everything):
    each requirement's rows (:meth:`~controlarm.tune.Requirement.checks`).

    With the scenario's equilibrium ``eq``: the steady-state error is the
    equilibrium's, and two rows for the whole loop (link 0) say that the
    equilibrium is locally exponentially stable (its slowest time constant
    at most the cap) and that the loop reached it within the cap. With
    ``linear`` (the arm, the exact controller, the gains as its parameters):
    the margins too; with ``trajectory`` (the scenario's own), its tracking error and
    not the step's shape; with ``disturbance`` (a disturbance scenario's torques and held
    angles), its peak and recovery. An ``at_least`` requirement holds at or above its limit.
    """
    arm, ctrl, params = (None, None, None) if linear is None else linear
    data = CheckData(m, response, eq, arm, ctrl, params, trajectory, *disturbance)
    out = []
    for r in req.items():
        for label, link, value, limit in r.labelled_checks(data, n):
            holds, binds = _verdict(value, limit, r.at_least)
            out.append(
                RequirementCheck(
                    label, link, scenario, float(value), float(limit), holds, binds, r.at_least
                )
            )
    return out


def _verdict(value: float, limit: float, at_least: bool) -> tuple[bool, bool]:
    """Whether a value meets its limit (at or below it, or at or above with ``at_least``),
    and whether it binds (holds with less than 5 % of the limit to spare)."""
    if at_least:
        holds = value >= limit * (1 - 1e-9) - 1e-12
        return bool(holds), bool(holds and value <= limit * (1 + _BIND))
    holds = value <= limit * (1 + 1e-9) + 1e-12
    return bool(holds), bool(holds and value >= limit * (1 - _BIND))


def worst_settling(metrics: tuple[StepMetrics | None, ...]) -> float:
    """The largest settling time over links and scenarios (inf if a simulation failed)."""
    if any(m is None for m in metrics):
        return math.inf
    return max(lm.settling_time for m in metrics if m is not None for lm in m)


def _whole_response(
    req: Requirements, scenario: Scenario, n: int, tol: float, resp: ct.TimeResponseData
) -> tuple[tuple[tuple[str, int, float, float, bool, bool], ...], np.ndarray, float]:
    """A batch summary, run in the workers (plain arguments, so it travels to any
    executor): every envelope requirement's rows (all but the steady-state error,
    which is the equilibrium's) over the whole run as ``(label, link, value, limit,
    holds, at_least)``, the final outputs, and the time from which the outputs stay within
    ``tol`` of them (scale: the largest step for ``q`` and ``qd``, the torque limit
    for ``tau``)."""
    req = req.without(SteadyStateError)
    m, ref = _step_metrics(req, scenario, resp), scenario.reference
    checks = requirement_checks(req, m, scenario.name, n, response=resp, trajectory=ref)
    rows = tuple((c.requirement, c.link, c.value, c.limit, c.holds, c.at_least) for c in checks)
    Y = np.asarray(resp.outputs)
    scale = _output_scale(req, n, scenario.amplitude, resp.output_labels)
    t = np.asarray(resp.time)
    return rows, Y[:, -1].copy(), converged_at(t, Y, Y[:, -1], scale, tol)


def _output_scale(req: Requirements, n: int, amplitude, labels) -> np.ndarray:
    """Each output's scale in the at-rest test: the joint's torque limit for ``tau[i]``,
    the largest step for the others."""
    lim, amp = req.tau_limits(n), float(np.max(np.abs(amplitude)))
    return np.array(
        [float(lim[int(lab[4:-1])]) if lab.startswith("tau[") else amp for lab in labels]
    )


@dataclass(frozen=True, kw_only=True)
class ArmOutcome:
    """The exact check of gains on one arm, for all time (:func:`check_arms`).

    Attributes
    ----------
    holds : bool
        Every requirement holds over the whole run and the arm ends at a stable
        equilibrium whose error is within the steady-state requirement.
    excess : float
        The worst requirement's excess over its limit, relative to the limit
        (``> 0`` where one fails; how close to failing otherwise); ``inf`` for an
        arm whose simulation failed or whose equilibrium is unstable.
    failed : tuple of str
        What broke (``"undershoot (%) Link 2"``, ``"unstable"``, ``"not at rest"``).
    unstable, at_rest : bool
    excesses : dict of str to float
        Each requirement's excess by the names of ``failed`` (the ones that hold too).
    """

    holds: bool
    excess: float
    failed: tuple[str, ...]
    unstable: bool
    at_rest: bool
    excesses: dict[str, float] = field(default_factory=dict)


def check_arms(
    problem: TuningProblem,
    gains: Gains,
    arms: list,
    *,
    executor: Any = None,
    horizon: float | None = None,
) -> tuple[list[ArmOutcome], float]:
    """The first scenario on each of ``arms`` (of the problem's arm's model), checked as
    :func:`verify` checks it, for all time; ``(outcomes, horizon)``.

    Each arm's equilibrium (here, in this process) must be locally exponentially
    stable with its error within the steady-state requirement, and the simulation
    (one batch over the exact compiled loop, checked in the workers) must meet every
    envelope over the whole run and end at that equilibrium: ``q``, ``qd`` and
    ``tau`` within ``solver.convergence_tol``. The run lasts ``horizon`` seconds
    (default: twice the time the nominal arm takes to reach its equilibrium, at
    least the window, at most ``solver.horizon_cap``); an arm not at rest by then
    fails. ``executor``: where the batch runs (see :func:`~controlarm.simulate_batch`).
    A sampled-data loop's batch runs in this process (``executor`` must be None).
    """
    opts = problem.solver
    req = problem.requirements
    n = problem.arm.n_links
    ctrl, loops = exact_loops(problem)
    loop = loops[0]  # every arm parameter is overridden below
    sc = problem.scenarios[0]
    refuse_many_arms(sc)
    if isinstance(loop, SampledLoop) and executor is not None:
        raise ValueError(
            f"the check on many arms of a sampled-data loop (sample_time = "
            f"{problem.sample_time:g} s) runs in this process: executor= is not available "
            "for it (simulate_batch runs a SampledLoop's batch without workers)"
        )
    nominal = verify_all_time(problem, gains).equilibria[0]
    if horizon is None:
        cap = opts.verification.horizon_cap
        reach = nominal.converged_at if nominal.converged else cap
        horizon = float(min(cap, max(opts.discretisation.duration, 2.0 * reach)))
    T = _grid_to(loop, horizon, 0.001)
    at_rest = LoopRest(loop)
    u = scenario_inputs(problem, sc, T[-1:], loop)[:, -1]
    amp = np.array(sc.amplitude)
    ref = np.array(sc.initial) + amp
    sse_limits = np.full(n, math.inf)  # the error at rest, per joint (the batch: the rest)
    for r in req.items():
        if isinstance(r, SteadyStateError):
            sse_limits = np.minimum(sse_limits, r.limits(n))
    params, rest = [], []
    guess = np.array(nominal.state) if nominal.found else np.r_[ref, np.zeros(at_rest.nstates - n)]
    for arm in arms:
        pk = {f"arm.{k}": v for k, v in arm.theta_values().items()} | gain_params(ctrl, gains)
        params.append(pk)
        pv = at_rest.param_vector(pk)
        x_eq, eig = at_rest.find(u, pv, [guess])
        stable = x_eq is not None and at_rest.stability(eig)[0]
        y_eq = None if x_eq is None else at_rest.outputs(x_eq, u, pv)
        sse = np.full(n, math.inf) if x_eq is None else 100 * np.abs(ref - x_eq[:n]) / np.abs(amp)
        rest.append((stable, y_eq, sse))
    batch = simulate_batch(
        loop,
        T,
        scenario_inputs(problem, sc, T, loop),
        _initial_state(loop, sc),
        params=params,
        errors="mask",  # an arm whose simulation fails counts as failing the requirements
        executor=executor,
        summary=functools.partial(_whole_response, req, sc, n, opts.verification.convergence_tol),
        progress=False,
    )
    if batch.summaries is None:
        raise RuntimeError("simulate_batch returned no summaries for a summary= batch")
    tol = opts.verification.convergence_tol * _output_scale(req, n, amp, at_rest.output_labels)
    outcomes = [
        _outcome(summary, stable, y_eq, sse, sse_limits, tol)
        for summary, (stable, y_eq, sse) in zip(batch.summaries, rest, strict=True)
    ]
    return outcomes, horizon


def _outcome(summary, stable, y_eq, sse, sse_limits, tol) -> ArmOutcome:
    """One arm's :class:`ArmOutcome` from its batch summary and its equilibrium."""
    if summary is None or not stable:  # a failed simulation fails
        why = "simulation failed" if summary is None else "unstable"
        return ArmOutcome(
            holds=False,
            excess=math.inf,
            failed=(why,),
            unstable=summary is not None,
            at_rest=False,
        )
    rows, y_end, t_rest = summary
    rested = math.isfinite(t_rest) and bool(np.all(np.abs(y_end - y_eq) <= tol))
    failed = [f"{label} Link {link}" for label, link, _, _, ok, _ in rows if not ok and link]
    failed += [label for label, link, _, _, ok, _ in rows if not ok and not link]
    excesses = {  # past the limit (> 0 fails), a ">=" row's below it, relative to the limit
        f"{label} Link {link}" if link else label: (limit - value if at_least else value - limit)
        / (abs(limit) if limit else 1.0)
        for label, link, value, limit, _, at_least in rows
    }
    for i in range(len(sse)):
        if math.isfinite(sse_limits[i]):
            name = f"steady-state error (%) Link {i + 1}"
            excesses[name] = (sse[i] - sse_limits[i]) / sse_limits[i]
            if not sse[i] <= sse_limits[i] * (1 + 1e-9):
                failed.append(name)
    return stable_outcome(failed, excesses, rested)


def stable_outcome(failed: list[str], excesses: dict[str, float], rested: bool) -> ArmOutcome:
    """The :class:`ArmOutcome` of an arm with a stable rest point: the rows that fail and
    their excesses, and ``"not at rest"`` (excess 1) if it did not reach it by the cap."""
    if not rested:
        failed = [*failed, "not at rest"]
        excesses = excesses | {"not at rest": 1.0}
    return ArmOutcome(
        holds=not failed,
        excess=float(max(excesses.values(), default=-math.inf)),
        failed=tuple(failed),
        unstable=False,
        at_rest=rested,
        excesses={k: float(v) for k, v in excesses.items()},
    )


def monte_carlo(
    problem: TuningProblem,
    gains: Gains,
    samples: int,
    variation: float,
    *,
    executor: Any = None,
) -> MonteCarloCheck:
    """Seeded random arms: the fraction on which every requirement still holds, for all time.

    Masses, inertias and lengths (a chain's masses and inertias) are varied by
    ``+-variation``, a payload of up to ``variation`` times the last mass
    added (:meth:`~controlarm.RigidArm.perturbed`); the first scenario is
    checked on each as :func:`check_arms` checks it.
    """
    rng = np.random.default_rng(problem.solver.search.seed + 1)
    arms = [problem.arm.perturbed(rng, variation) for _ in range(samples)]
    outcomes, horizon = check_arms(problem, gains, arms, executor=executor)
    return MonteCarloCheck(
        samples=samples,
        fraction=sum(o.holds for o in outcomes) / samples,
        seed=problem.solver.search.seed + 1,
        variation=variation,
        horizon=horizon,
        unstable=sum(o.unstable for o in outcomes),
        not_at_rest=sum(
            not o.unstable and o.excess != math.inf and not o.at_rest for o in outcomes
        ),
    )
