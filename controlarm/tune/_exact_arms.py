"""The certificate's arms as they really are: stick-slip friction, joint stops, noise, jitter.

:func:`~controlarm.tune._verify.check_arms` checks fresh arms in one
:func:`~controlarm.simulate_batch`, which integrates the arm's block as it is: with dry
friction its smooth form (``tanh(qd / eps)``), which never sticks, and a sampled loop
without its sensors' noise or its clock's jitter. :func:`~controlarm.tune.certify`
replaces it by one of two checks here where the arms are not that:

* :func:`check_exact`, for a continuous-time loop whose arm (or any drawn arm) has dry
  friction (``coulomb`` or ``static`` above zero on some joint). Each arm is checked
  as :func:`~controlarm.tune.verify` checks the nominal one (the same function,
  :func:`~._verify._run_to_rest`): its exact stick-slip simulation (event-located,
  :mod:`controlarm.simulation._stickslip`), its rest point where that simulation comes
  to rest (in the dead band, not at the smooth loop's root), run until it is there
  (``solver.convergence_tol``) or the cap (``solver.horizon_cap``); with the arm's
  position limits as hard stops when the problem requires
  :class:`~controlarm.tune.JointLimits` (``joint_limits="stop"`` of
  :func:`~controlarm.simulate`). The requirements are those check_arms checks (all
  but the stability margins: no linearisation per arm) over the whole run, and the
  equilibrium's rows (locally exponentially stable, reached). The arms run on forked
  workers (every core) or on the executor, a few per task.
* :func:`check_noisy`, for a sampled loop with measurement noise or timing
  (:class:`~controlarm.Sensors`, :class:`~controlarm.Timing`). Arm ``k`` draws its own
  realisation, seeded with :func:`noise_seed` (from the certificate's seed and ``k``):
  an arm gets the same realisation whatever the number of arms drawn. Its rest point
  and its stability are the noise-free loop's (the per-sample map's fixed point, as
  check_arms finds them), its envelopes (overshoot, settling, the torque's peak with
  the noise in it, the final value within the band) the noisy run's, over
  check_arms' horizon. A noisy loop never stays within ``convergence_tol`` of a rest
  point: check_arms' "not at rest" is not checked on it. These run in this process,
  as every sampled batch does.

Cost, measured (2 shared cores): the exact check costs what the tuner's verification
costs per arm (its stick-slip run, from Python: about 0.1-0.3 s for a one-link arm
over a few seconds), against a few ms per arm in a compiled batch; frictionless
problems do not come here and are checked exactly as before.
"""

from __future__ import annotations

import functools
import math
import os
import pickle
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._typing import Gains
from ..simulation import SampledLoop, SimulationError, simulate
from ..simulation._parallel import executor_slots, run_forked, run_on_executor
from ._disturbance import refuse_many_arms
from ._equilibrium import Equilibrium, LoopRest
from ._joint_limits import JointLimits
from ._problem import TuningProblem
from ._requirements import AtRest, Stable, SteadyStateError
from ._result import RequirementCheck
from ._verify import (
    ArmOutcome,
    _grid_to,
    _outcome,
    _output_scale,
    _run_to_rest,
    _scenario_metrics,
    _whole_response,
    exact_loops,
    gain_params,
    requirement_checks,
    scenario_inputs,
    stable_outcome,
    verify_all_time,
)

__all__ = [
    "NOISE_STREAM",
    "check_exact",
    "check_noisy",
    "exact_outcome",
    "has_dry_friction",
    "joint_stops",
    "noise_seed",
]

NOISE_STREAM = 3
"""Arm ``k``'s noise and jitter come from ``SeedSequence([seed, 3, k])``: a stream of
the certificate's seed that neither its draws (2) nor the worst-case search use."""

_EQUILIBRIUM_ROWS = (Stable.name, AtRest.name)  # judged from the Equilibrium itself


def noise_seed(seed: int, k: int) -> int:
    """Arm ``k``'s seed of its noise and jitter: a 63-bit integer from
    ``numpy.random.SeedSequence([seed, NOISE_STREAM, k])``.

    Examples
    --------
    >>> noise_seed(0, 1) == noise_seed(0, 1) != noise_seed(0, 2)
    True
    """
    state = np.random.SeedSequence([int(seed), NOISE_STREAM, int(k)]).generate_state(1, np.uint64)
    return int(state[0] >> np.uint64(1))


def has_dry_friction(arm: Any) -> bool:
    """Whether ``arm`` (a RigidArm) has dry friction on some joint: its ``coulomb`` or
    ``static`` above zero."""
    values = arm.theta_values()
    return any(np.any(np.asarray(values.get(k, 0.0), float) > 0) for k in ("coulomb", "static"))


def joint_stops(problem: TuningProblem) -> str:
    """``"stop"`` when the problem requires :class:`~controlarm.tune.JointLimits` and its
    arm has a position limit, else ``"ignore"`` (as :func:`~controlarm.simulate` takes)."""
    asks = any(isinstance(r, JointLimits) for r in problem.requirements.items())
    arm = problem.arm
    limits = np.r_[np.ravel(getattr(arm, "lower", [])), np.ravel(getattr(arm, "upper", []))]
    return "stop" if asks and bool(np.any(np.isfinite(limits))) else "ignore"


def _excess(c: RequirementCheck) -> float:
    """A row's excess over its limit, relative to the limit (``> 0``: it fails)."""
    over = c.limit - c.value if c.at_least else c.value - c.limit
    return float(over / (abs(c.limit) if c.limit else 1.0))


def _failed(why: tuple[str, ...], *, unstable: bool, excesses: Any = None) -> ArmOutcome:
    return ArmOutcome(
        holds=False,
        excess=math.inf,
        failed=why,
        unstable=unstable,
        at_rest=False,
        excesses=dict(excesses or {}),
    )


def outcome_of(checks: Sequence[RequirementCheck], eq: Equilibrium, simulated: bool) -> ArmOutcome:
    """An :class:`~._verify.ArmOutcome` from the verification's rows of one arm.

    As check_arms names them: ``"simulation failed"``, ``"unstable"`` (or ``"no rest
    point"``: the exact simulation ends in a mode that static friction does not hold;
    an arm at rest against a joint stop too, whose torque the rest point does not
    know), with an infinite excess and the rows that fail after it; else each row that
    fails as ``"<requirement> Link <i>"``, and ``"not at rest"`` if the loop did not
    reach its rest point by the cap.
    """
    if not simulated:
        return _failed(("simulation failed",), unstable=False)
    failed: list[str] = []
    excesses: dict[str, float] = {}
    for c in checks:
        if not c.link and c.requirement.split(" (")[0] in _EQUILIBRIUM_ROWS:
            continue
        name = f"{c.requirement} Link {c.link}" if c.link else c.requirement
        excesses[name] = max(excesses.get(name, -math.inf), _excess(c))
        if not c.holds and name not in failed:
            failed.append(name)
    if not (eq.found and eq.stable):
        why = "unstable" if eq.found else "no rest point"
        return _failed((why, *failed), unstable=True, excesses=excesses)
    return stable_outcome(failed, excesses, bool(eq.converged))


def exact_outcome(
    problem: TuningProblem, gains: Gains, theta: dict[str, Any], joint_limits: str = "ignore"
) -> tuple[ArmOutcome, float]:
    """One arm (its parameter values ``theta``, as ``RigidArm.theta_values``) checked on
    the problem's first scenario as :func:`~controlarm.tune.verify` checks the nominal
    arm: ``(outcome, how long it was simulated in s)``."""
    ctrl, loops = exact_loops(problem)
    loop, sc = loops[0], problem.scenarios[0]
    params = {f"arm.{k}": v for k, v in theta.items()} | gain_params(ctrl, gains)
    resp, eq, held = _run_to_rest(problem, sc, loop, params, 0.001, joint_limits)
    m = None if resp is None else _scenario_metrics(problem, sc, resp, held)
    n = problem.arm.n_links
    checks = requirement_checks(
        problem.requirements, m, sc.name, n, eq, resp, None, sc.reference,
        disturbance=(sc.disturbance, held),
    )  # fmt: skip
    return outcome_of(checks, eq, resp is not None), float(eq.horizon)


@functools.lru_cache(maxsize=4)
def _problem(blob: bytes) -> TuningProblem:
    """The problem a task carries pickled, unpickled once per worker process: its exact
    loop (:func:`~._verify.exact_loops`, cached by the problem) is then built once there,
    not once per task."""
    return pickle.loads(blob)


def _exact_task(shared: tuple, part: Sequence[tuple[int, dict]]) -> list[tuple[int, Any]]:
    """An executor's task: the arms of ``part`` (index, theta), checked exactly."""
    problem, gains, stops = shared
    if isinstance(problem, bytes):
        problem = _problem(problem)
    return [(k, exact_outcome(problem, gains, theta, stops)) for k, theta in part]


def check_exact(
    problem: TuningProblem, gains: Gains, arms: Sequence[Any], *, executor: Any = None
) -> tuple[list[ArmOutcome], float]:
    """Each of ``arms`` checked by :func:`exact_outcome` (exact stick-slip, joint stops
    if the problem requires its limits): ``(outcomes, the longest run in s)``.

    ``executor``: None runs the arms on forked workers (every core), else on it (any
    object with ``submit``, as :func:`~controlarm.simulate_batch` takes), a few arms
    per task (about four tasks per slot).
    """
    loop = exact_loops(problem)[1][0]
    if isinstance(loop, SampledLoop):
        raise ValueError(
            "exact stick-slip friction is not implemented for a sampled loop (sample_time "
            f"= {problem.sample_time!r} s): controlarm.simulate refuses it"
        )
    refuse_many_arms(problem.scenarios[0])
    stops = joint_stops(problem)
    verify_all_time(problem, gains)  # the exact loop and its stick-slip functions, built once
    items = [(k, arm.theta_values()) for k, arm in enumerate(arms)]
    found: dict[int, tuple[ArmOutcome, float]] = {}
    if executor is None:
        workers = max(1, min(os.cpu_count() or 1, len(items)))
        shared = (problem, gains, stops)
        found.update(run_forked(lambda part: _exact_task(shared, part), items, workers))
    else:
        size = max(1, -(-len(items) // (4 * executor_slots(executor))))
        chunks = [items[c : c + size] for c in range(0, len(items), size)]
        names = [
            f"arms {c} to {min(c + size, len(items)) - 1}" for c in range(0, len(items), size)
        ]
        run_on_executor(
            executor, _exact_task, (pickle.dumps(problem), gains, stops), chunks, names,
            lambda _k, part: found.update(part), progress=False,
        )  # fmt: skip
    outcomes = [found[k][0] for k in range(len(items))]
    return outcomes, max((found[k][1] for k in range(len(items))), default=0.0)


def _horizon(problem: TuningProblem, nominal: Equilibrium) -> float:
    """check_arms' horizon: twice the nominal arm's time to rest, within the window and
    the cap."""
    opts = problem.solver
    cap = opts.verification.horizon_cap
    reach = nominal.converged_at if nominal.converged else cap
    return float(min(cap, max(opts.discretisation.duration, 2.0 * reach)))


def check_noisy(
    problem: TuningProblem,
    gains: Gains,
    arms: Sequence[Any],
    seeds: Sequence[int],
    *,
    sensors: Any = None,
    timing: Any = None,
) -> tuple[list[ArmOutcome], float]:
    """Each of ``arms`` on the problem's sampled loop with ``sensors`` and ``timing``,
    arm ``k`` with the realisation of ``seeds[k]``: ``(outcomes, horizon in s)``.

    As check_arms checks an arm (the noise-free loop's rest point, stable, with its error
    within the steady-state requirement; the envelopes over the run), but on the noisy
    run and without the test that the outputs end within ``convergence_tol`` of rest.
    """
    ctrl, loops = exact_loops(problem)
    loop, sc = loops[0], problem.scenarios[0]
    if not isinstance(loop, SampledLoop):
        raise ValueError(
            "sensors and timing are those of a sampled loop: the problem's sample_time is None"
        )
    refuse_many_arms(sc)
    req, n = problem.requirements, problem.arm.n_links
    nominal = verify_all_time(problem, gains).equilibria[0]
    horizon = _horizon(problem, nominal)
    T = _grid_to(loop, horizon, 0.001)
    U = scenario_inputs(problem, sc, T, loop)
    u, amp = U[:, -1], np.array(sc.amplitude)
    ref = np.array(sc.initial) + amp
    rest = LoopRest(loop)
    guess = np.array(nominal.state) if nominal.found else np.r_[ref, np.zeros(rest.nstates - n)]
    sse_limits = np.full(n, math.inf)
    for r in req.items():
        if isinstance(r, SteadyStateError):
            sse_limits = np.minimum(sse_limits, r.limits(n))
    tol_c = problem.solver.verification.convergence_tol
    tol = tol_c * _output_scale(req, n, amp, rest.output_labels)
    x0 = np.zeros(loop.nstates)
    x0[: len(sc.initial)] = sc.initial
    outcomes = []
    for arm, seed in zip(arms, seeds, strict=True):
        pk = {f"arm.{k}": v for k, v in arm.theta_values().items()} | gain_params(ctrl, gains)
        pv = rest.param_vector(pk)
        x_eq, eig = rest.find(u, pv, [guess])
        stable = x_eq is not None and rest.stability(eig)[0]
        y_eq = None if x_eq is None else rest.outputs(x_eq, u, pv)
        sse = np.full(n, math.inf) if x_eq is None else 100 * np.abs(ref - x_eq[:n]) / np.abs(amp)
        noisy = loop.with_options(sensors=sensors, timing=timing, seed=int(seed))
        try:
            summary = _whole_response(req, sc, n, tol_c, simulate(noisy, T, U, x0, pk))
        except SimulationError:
            summary = None
        outcomes.append(_without_rest(_outcome(summary, stable, y_eq, sse, sse_limits, tol)))
    return outcomes, horizon


def _without_rest(o: ArmOutcome) -> ArmOutcome:
    """``o`` without check_arms' "not at rest" (a noisy loop never is, to a tolerance)."""
    if "not at rest" not in o.failed:
        return o
    failed = tuple(f for f in o.failed if f != "not at rest")
    excesses = {k: v for k, v in o.excesses.items() if k != "not at rest"}
    return ArmOutcome(
        holds=not failed,
        excess=float(max(excesses.values(), default=-math.inf)),
        failed=failed,
        unstable=o.unstable,
        at_rest=o.at_rest,
        excesses=excesses,
    )
