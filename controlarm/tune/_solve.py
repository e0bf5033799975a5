"""Solving a tuning problem, in the stages of the method.

:func:`tune` reads like the method: build the NLP -> a global first stage
(seeded Latin hypercube) -> local IPOPT starts from its best points -> a
settling-time search -> the result, verified. Each stage is a method of
:class:`_Tuning`, which holds what the stages share; each IPOPT run is
verified by exact simulation and recorded as a :class:`TuningRun`.

A problem that tunes a fuzzy PD's FIS (``"mf"``/``"rules"``) runs in two stages:
the scaling gains alone with the start FIS (the cheap problem: global stage, IPOPT,
settling search; its runs labelled ``"scaling stage: ..."``), then the FIS freed,
IPOPT from that stage's gains (no global stage over the FIS's variables; runs
``"FIS stage: ..."``), then the robust rounds; only a FIS stage's NLPs have the rows
of :mod:`._fis_stiffness` (the loop at rest within the NLP's RK4).
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..arm import ArmParams, as_arm
from ..metrics import StepMetrics
from ._bound import minimum_time
from ._certificate import certify
from ._fis_report import CHOSEN, FIS_STAGE, HANDED_OVER, SCALING_STAGE
from ._fis_stiffness import with_stiffness_rows
from ._ipopt import compiled_evaluator, ipopt_solver
from ._nlp import build_nlp
from ._physical import physical_start
from ._problem import TuningProblem
from ._recorder import _ctrl_c_sets, _progress_none, _Recorder
from ._result import RequirementCheck, TuningResult, TuningRun
from ._robust import finished, robust_tune
from ._uncertainty import Uncertainty
from ._verify import verify, verify_all_time, worst_settling

__all__ = ["tune"]

_ROBUST_ITER = 1  # a robust round's IPOPT runs get the kind's iterations (more did not help)

_MAX_MARGIN = 0.05
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_STEP = 0.92  # settling search: each step down asks for 8 % less
_PROGRESS = 5e-3  # ... and a step that gains less than 0.5 % ends it


@dataclass(frozen=True, eq=False)
class _Candidate:
    """A point of the search: its run record, decision vector, verification and rank."""

    run: TuningRun
    x: np.ndarray
    metrics: tuple[StepMetrics | None, ...]
    checks: tuple[RequirementCheck, ...]
    score: tuple

    @property
    def holds(self) -> bool:
        return self.run.holds


class _Tuning:
    """One call of :func:`tune`: its stages and what they share."""

    def __init__(
        self,
        problem: TuningProblem,
        say: Callable[[str], None],
        executor: Any = None,
        *,
        stage: str = "",
        after: _Tuning | None = None,
    ):
        self.problem = problem
        self.say = say
        self.executor = executor
        self.stage = stage  # the prefix of the runs' labels ("": a tuning in one stage)
        self.t0 = time.perf_counter()
        # where the time goes, s: each stage's wall time (IPOPT's share and the exact
        # verification's share of the stages that solve are counted apart)
        self.timings: dict[str, float] = {}
        self.ipopt_iterations: list[int] = []
        self.runs: list[TuningRun] = []
        self.best: _Candidate | None = None
        self.interrupted = False
        self.margin = problem.margin  # widened when the exact check of a solution fails
        self.compile_time = 0.0
        if after is not None:  # a later stage: the earlier one's runs, clock, times, margin
            self.t0, self.runs, self.compile_time = after.t0, after.runs, after.compile_time
            self.timings, self.margin = dict(after.timings), after.margin
        self.first_run = len(self.runs)
        self.handed_over: TuningRun | None = None  # a later stage's start, verified

    # -- stage 1: the NLP ------------------------------------------------------------------
    def build(self, *, global_stage: bool = True, max_iter: int | None = None) -> None:
        """Build the NLP, IPOPT (``max_iter`` iterations, default the problem's) and the
        mapped evaluator of the global stage (where there is one)."""
        p = self.problem
        t = time.perf_counter()
        gains = len([k for k in p.gain_keys if k not in p.fis_parts]) * p.arm.n_links
        fis = p.coding().size - gains if p.fis_parts else 0  # the FIS's numbers, coded
        self.say(
            f"building the {p.label} tuning problem "
            f"({gains} gains{f' and {fis} FIS variables' if fis else ''}, "
            f"{len(p.scenarios)} scenario(s), torque limit "
            f"{p.requirements.tau_text})"
        )
        self.nlp = build_nlp(p)
        self.nlp = with_stiffness_rows(self.nlp, p) if p.fis_parts else self.nlp
        self.ng = self.nlp.nlp["g"].numel()
        iters = p.max_iter if max_iter is None else max_iter
        self.recorder = _Recorder(
            self.nlp.nlp["x"].numel(), self.ng, lbg=self.nlp.lbg, say=self.say, max_iter=iters
        )
        self.solver, compiled = ipopt_solver(
            self.nlp,
            max_iter=iters,
            codegen=p.solver.discretisation.codegen,
            callback=self.recorder,
        )
        if global_stage:
            self.evaluator = compiled_evaluator(
                self.nlp, p.solver.search.samples, p.solver.discretisation.codegen
            )
        took = time.perf_counter() - t
        self.compile_time += took
        self.timings["build and compile"] = self.compile_time
        self.say(
            f"  built in {took:.1f} s ("
            + (
                "compiled C)"
                if compiled
                else "CasADi VM: no C for this problem, too large to compile or codegen "
                "off; each IPOPT iteration costs several times what compiled C costs)"
            )
        )

    def restart(self, problem: TuningProblem) -> None:
        """Go on with another problem of the same gains (the robust rounds' scenarios):
        its NLP built (compiled once for its shape), no point of it chosen yet."""
        self.problem = problem
        self.best = None
        self.margin = problem.margin
        self.build(global_stage=False, max_iter=_ROBUST_ITER * problem.max_iter)

    # -- stage 2: global first stage -------------------------------------------------------
    def global_stage(self) -> list[np.ndarray]:
        """A seeded Latin hypercube in log gains (Table 3 one of its points), ranked by the
        NLP's merit; the best points are the local starts."""
        with self._timed("global stage"):
            return self._global_stage()

    def _global_stage(self) -> list[np.ndarray]:
        opts, nlp = self.problem.solver, self.nlp
        rng = np.random.default_rng(opts.search.seed)
        lo, hi = nlp.lbx[: nlp.n_gain], nlp.ubx[: nlp.n_gain]
        cube = (
            rng.permuted(np.tile(np.arange(opts.search.samples), (nlp.n_gain, 1)), axis=1).T
            + rng.uniform(size=(opts.search.samples, nlp.n_gain))
        ) / opts.search.samples
        Z = lo + cube * (hi - lo)
        start = self.problem.baseline_gains() or physical_start(self.problem)
        if start:
            Z[0] = np.clip(nlp.coding.encode(start), lo, hi)
        extra = nlp.nlp["x"].numel() - nlp.n_gain
        Zx = np.hstack([Z, np.zeros((opts.search.samples, extra))])
        # each point's own equilibrium (Newton on the smoothed loop), so that the
        # terminal rows of the merit say how far from rest each response ends
        Zx = np.array([nlp.with_equilibria(z) for z in Zx])
        p_free = nlp.parameter(None, len(self.problem.scenarios), self.margin)
        f_all, g_all = (np.array(v) for v in self.evaluator(Zx.T, p_free))
        f_all = f_all.ravel()
        rows = nlp.merit_rows  # the equilibrium variables are not set here: their rows wait
        viol = (
            np.maximum(g_all[rows], 0).max(axis=0) if rows.any() else np.zeros(opts.search.samples)
        )
        merit = np.where(np.isfinite(f_all), f_all, 1e12) + 1e3 * viol
        order = np.argsort(merit)
        self.say(f"  global stage: {opts.search.samples} points, best merit {merit[order[0]]:.4g}")
        return [nlp.with_equilibria(Zx[k]) for k in order[: opts.search.starts]]

    # -- stage 3: local starts -------------------------------------------------------------
    def local_starts(self, starts: list[np.ndarray]) -> None:
        """IPOPT from each start; the best verified point is kept."""
        for k, x0 in enumerate(starts):
            cand = self._run(x0, None, f"start {k + 1}")
            r = cand.run
            self.say(
                f"  start {k + 1}/{len(starts)}: {r.status}, objective "
                f"{r.objective:.4g}, {r.iterations} iterations, worst settling "
                f"{r.worst_settling:.3f} s, requirements {'hold' if r.holds else 'FAIL'}"
            )
            self._keep_if_better(cand)

    # -- stage 4: settling search ----------------------------------------------------------
    @property
    def chosen(self) -> _Candidate:
        """The best candidate (there is one once a run has ended)."""
        if self.best is None:
            raise RuntimeError("no IPOPT run has ended yet")
        return self.best

    def settling_search(self, steps: int | None = None) -> None:
        """Tighten a common settling-time bound while the exact loop meets every
        requirement: step down by 8 % (``_STEP``) while that works, then bisect
        towards the last failure; ``steps`` solves (default ``settling_iterations``)."""
        opts = self.problem.solver
        best = self.best
        steps_only = [sc for sc in self.problem.scenarios if sc.reference is None]
        if not (
            opts.settling.minimize_settling
            and steps_only  # a trajectory has no settling rows: nothing to search
            and best is not None
            and best.holds
            and math.isfinite(best.run.worst_settling)
        ):
            return
        failed_at = None
        for _ in range(opts.settling.settling_iterations if steps is None else steps):
            hi_t = best.run.worst_settling
            target = _STEP * hi_t if failed_at is None else 0.5 * (failed_at + hi_t)
            cand = self._run(best.x, target, f"settling <= {target:.3f} s")
            r = cand.run
            self.say(
                f"  settling bound {target:.3f} s: {r.status}, worst settling "
                f"{r.worst_settling:.3f} s, requirements {'hold' if r.holds else 'FAIL'}"
            )
            if r.holds and r.worst_settling < hi_t * (1 - _PROGRESS):
                self.best = best = cand
            elif r.holds:  # the NLP met its bound, the exact loop did not follow: its
                # resolution (the constraint grid, the smoothing); a tighter bound
                # would only repeat the same point
                if r.worst_settling < hi_t:
                    self.best = best = cand
                break
            else:
                failed_at = target

    def on_interrupt(self) -> None:
        """Ctrl-C: keep the best point so far (the last IPOPT iterate if there is none)."""
        self.interrupted = True
        if self.best is None and self.recorder.last_x is not None:
            self.best = self._candidate(
                self.recorder.last_x,
                "interrupted",
                math.nan,
                "interrupted",
                self.recorder.iterations,
                math.nan,
                None,
            )
        self.say("  interrupted: returning the best point so far")

    # -- stage 5: the result ---------------------------------------------------------------
    def result(self, bound: bool) -> TuningResult:
        """The best point, verified, beside the baseline, the Monte Carlo check and the bound."""
        p, best = self.problem, self.best
        if best is None:
            raise KeyboardInterrupt("tuning interrupted before any point was evaluated")
        gains = best.run.gains
        base_g = p.baseline_gains()
        with self._timed("baseline verification"):
            base_metrics, base_checks = verify(p, base_g) if base_g else ((), ())
        if self.interrupted:  # a Ctrl-C stops the run: no bound (and no certificate)
            bound = False
        mt = None
        if bound and p.arm.kind == "planar":  # the bound's model is the planar one
            sc = p.scenarios[0]
            self.say("  minimum-time bound ...")
            qf = tuple(np.array(sc.initial) + np.array(sc.amplitude))
            lim = p.requirements.tau_limits(p.arm.n_links)
            with self._timed("minimum-time bound"):
                planar = as_arm(sc.arm or p.arm).arm_params
                mt = _bound_of(planar, sc.initial, qf, float(min(lim)))
        failed = [c for c in best.checks if not c.holds]
        equilibria = verify_all_time(p, gains).equilibria
        status = "interrupted" if self.interrupted else best.run.status
        return TuningResult(
            controller=p.name,
            gains=gains,
            objective=float(best.run.objective),
            success=bool(not failed and not self.interrupted and self._converged()),
            status=status,
            message=self._message(failed, status, equilibria),
            iterations=int(sum(r.iterations for r in self.runs)),
            wall_time=time.perf_counter() - self.t0,
            compile_time=self.compile_time,
            verified=best.metrics,
            baseline=base_metrics,
            baseline_gains=base_g,
            checks=best.checks,
            baseline_checks=base_checks,
            bound=mt,
            runs=tuple(self.runs),
            problem=p,
            equilibria=equilibria,
            timings=dict(self.timings) | {"total": time.perf_counter() - self.t0},
        )

    def _message(self, failed: list[RequirementCheck], status: str, equilibria=()) -> str:
        wrong = [e.message for e in equilibria if e.message]
        rows = [c for c in failed if c.link != 0]  # link 0: the loop's all-time rows
        if rows:
            worst = max(rows, key=lambda c: c.excess)
            also = f"; and {wrong[0]}" if wrong else ""
            return (
                f"requirement not met: {worst.requirement} on Link {worst.link}"
                f" ({worst.scenario}) is {worst.value:.4g}, limit {worst.limit:.4g}{also}; "
                "these are the least-violating gains found"
            )
        if wrong or failed:  # not at rest by the cap, or not stable
            why = wrong[0] if wrong else f"{failed[0].requirement} fails"
            return f"requirement not met: {why}; these are the best gains found"
        if self.interrupted:
            return "interrupted; the best gains so far meet every requirement"
        settling = self.chosen.run.worst_settling
        if not self._converged():
            return (
                f"IPOPT stopped with {status} before converging: not a tuned result; the "
                f"point it stopped at meets every requirement in the exact check "
                f"(worst-link settling time {settling:.3f} s) but is not optimal"
            )
        if status not in _CONVERGED:  # a settling-search step past the feasible end
            return (
                f"every requirement holds; worst-link settling time {settling:.3f} s (found "
                f"by a settling-search step that IPOPT ended with {status}; verified exactly)"
            )
        return f"every requirement holds; worst-link settling time {settling:.3f} s"

    def _converged(self) -> bool:
        """IPOPT converged on a local start, or on the settling-search step whose point
        is the result (a KKT point of the NLP with that bound); the search's other steps
        may end infeasible: that is how it finds how far the bound goes."""
        if self.best is not None and self.best.run.status in _CONVERGED:
            return True
        own = self.runs[self.first_run :]  # a later stage: its own IPOPT runs (its start
        # handed over by the stage before is no KKT point of this stage's NLP)
        return any(
            r.status in _CONVERGED
            for r in own
            if r.settling_bound is None and r is not self.handed_over
        )

    # -- one IPOPT run, verified -----------------------------------------------------------
    def _run(self, x0: np.ndarray, settling: float | None, label: str) -> _Candidate:
        """Solve from ``x0`` and verify exactly. Without a settling bound, while the
        exact loop breaks a requirement that the NLP met (smoothing and the
        constraint grid make the two differ), widen the margin (x3, up to 5 %;
        it stays widened) and solve again from there, as long as that brings the
        exact loop closer; otherwise the margin goes back and the better point is
        kept. In the settling search a failure means the bound is too tight
        (widening there does not help)."""
        tried: list[_Candidate] = []
        while True:
            cand = self._solve(x0, settling, label)
            if tried and cand.score >= tried[-1].score:  # widening did not help
                self.margin = tried[-1].run.margin
                self.say(f"  a wider margin does not help: back to {self.margin:.1%}")
                return tried[-1]
            tried.append(cand)
            r = cand.run
            met = r.iterations > 0 and r.violation <= 1e-4  # NaN fails this
            if r.holds or settling is not None or not (met and self.margin < _MAX_MARGIN):
                return cand
            self.margin = min(3 * self.margin if self.margin > 0 else 0.005, _MAX_MARGIN)
            self.say(f"  the exact loop misses a requirement: margin widened to {self.margin:.1%}")
            x0 = cand.x

    def _solve(self, x0: np.ndarray, settling: float | None, label: str) -> _Candidate:
        nlp = self.nlp
        self.recorder.start()
        p = nlp.parameter(settling, len(self.problem.scenarios), self.margin)
        with self._timed("IPOPT"), _ctrl_c_sets(self.recorder):
            try:
                sol = self.solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=0, p=p)
            except KeyboardInterrupt:  # between callbacks
                self.recorder.interrupted = True
        if self.recorder.interrupted:
            raise KeyboardInterrupt
        st = self.solver.stats()
        gv = np.array(sol["g"]).ravel()
        gmax = float(np.max(np.maximum(gv, nlp.lbg - gv))) if self.ng else 0.0
        return self._candidate(
            np.array(sol["x"]).ravel(),
            label,
            float(sol["f"]),
            st["return_status"],
            int(st["iter_count"]),
            gmax,
            settling,
        )

    def _candidate(
        self,
        x: np.ndarray,
        label: str,
        objective: float,
        status: str,
        iterations: int,
        violation: float,
        settling: float | None,
    ) -> _Candidate:
        """Verify a point by exact simulation, rank it and record its run."""
        gains = self.nlp.coding.decode(x)
        label = f"{self.stage}: {label}" if self.stage else label
        with self._timed("exact verification"):
            metrics, checks = verify(self.problem, gains)
        holds = all(c.holds for c in checks)
        worst = worst_settling(metrics)
        nfail = sum(not c.holds for c in checks)
        excess = sum(c.excess for c in checks)
        score = (
            nfail > 0,
            excess if nfail else 0.0,
            worst if self.problem.solver.settling.minimize_settling else objective,
        )
        run = TuningRun(
            label=label,
            gains=gains,
            objective=objective,
            status=status,
            iterations=iterations,
            violation=violation,
            margin=self.margin,
            settling_bound=settling,
            holds=holds,
            worst_settling=worst,
        )
        self.runs.append(run)
        return _Candidate(run, x, metrics, checks, score)

    @contextlib.contextmanager
    def _timed(self, stage: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self.timings[stage] = self.timings.get(stage, 0.0) + time.perf_counter() - t

    def _keep_if_better(self, cand: _Candidate) -> None:
        if self.best is None or cand.score < self.best.score:
            self.best = cand


def tune(
    problem: TuningProblem | str | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    monte_carlo: int = 0,
    variation: float = 0.1,
    bound: bool = True,
    executor: Executor | None = None,
) -> TuningResult:
    """Tune a controller's gains against requirements with CasADi and IPOPT.

    The stages: build the single-shooting NLP over the compiled closed loop;
    a global first stage (seeded Latin hypercube in log gains, Table 3 among
    its points); IPOPT from its best points; a settling-time search that
    tightens a common bound while every requirement holds; and the result,
    every point verified by exact simulation. A problem that tunes a fuzzy PD's
    FIS (``tunable`` with ``"mf"`` and/or ``"rules"``) runs these stages on the
    scaling gains alone with the start FIS first, then IPOPT and the settling
    search with the FIS freed from that stage's gains (that point is the second
    stage's first candidate: the result is never worse), then the robust rounds;
    the result's ``runs`` are labelled ``"scaling stage: ..."`` and
    ``"FIS stage: ..."``, the first stage's chosen one ending in ``"(chosen)"``.

    Parameters
    ----------
    problem : TuningProblem or str, optional
        A problem, or a controller name (``"pd"``, ``"pid"``, ``"fuzzy_pd"``) for
        its default problem. Default: the paper's arm, unit steps on all links, a PID with
        derivative on the measurement and conditional-integration anti-windup
        at 100 N m, overshoot and undershoot at most 2 %.
    progress : callable, optional
        Called with one line of text at each stage.
    monte_carlo : int
        Fresh arms of the problem's uncertainty set on which the tuned gains
        are certified (:class:`~controlarm.tune.Certificate`, the result's
        ``certificate``; 0: skip).
    variation : float
        For a problem without an uncertainty set: the certificate's arms are
        drawn from ``Uncertainty.uniform(variation)``.
    bound : bool
        Also solve the minimum-time problem of the first scenario.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the Monte Carlo batch runs (default: forked workers on this
        machine); the fraction does not depend on it.

    Returns
    -------
    TuningResult
        Gains, solver story, verified metrics beside the baseline (Table 3's
        gains on the same model and limits), the requirement table and the
        minimum-time bound. An interrupt (Ctrl-C) returns the best point so
        far with ``status="interrupted"``.

    Examples
    --------
    >>> from controlarm.tune import TuningProblem, SolverOptions, tune
    >>> fast = SolverOptions(duration=2.0, dt=0.002, constraint_dt=0.02, samples=8, starts=1,
    ...                      max_iter=30, minimize_settling=False)
    >>> res = tune(TuningProblem(controller="pd", solver=fast), bound=False)  # doctest: +SKIP
    """
    if problem is None:
        problem = TuningProblem()
    elif isinstance(problem, str):
        problem = TuningProblem(controller=problem)
    elif not isinstance(problem, TuningProblem):
        raise TypeError(
            f"problem must be a TuningProblem or a controller name, got {type(problem).__name__}"
        )
    robust = problem.uncertainty is not None
    nominal = replace(problem, uncertainty=None)
    say = progress or _progress_none
    steps = problem.solver.robust_search.nominal_settling if robust else None
    if nominal.fis_parts:  # the scaling stage first (a Ctrl-C there ends the tuning)
        tuning = _scaling_stage(nominal, say, executor, steps)
        if tuning.interrupted:
            return finished(tuning.result(False), tuning, problem, None)
        tuning, starts = _fis_stage(nominal, tuning)
    else:
        tuning = _Tuning(nominal, say, executor)
        tuning.build()
        starts = tuning.global_stage()
    try:
        tuning.local_starts(starts)
        tuning.settling_search(steps)
        if robust:
            return robust_tune(tuning, problem, monte_carlo, bound)
    except KeyboardInterrupt:
        tuning.on_interrupt()
    result = tuning.result(bound)
    cert = None
    if monte_carlo and not tuning.interrupted and variation > 0:  # on the +-variation box
        with tuning._timed("certificate"):
            box = Uncertainty.uniform(variation) or Uncertainty()
            cert = certify(problem, result.gains, box, monte_carlo, executor=executor)
    return finished(result, tuning, problem, cert)


def _scaling_stage(
    problem: TuningProblem, say: Callable[[str], None], executor: Any, steps: int | None
) -> _Tuning:
    """A FIS tuning's first stage: the scaling gains alone with the start FIS, as the
    scaling-only tuning runs them (global stage, IPOPT, settling search; the same NLP);
    on Ctrl-C the tuning is marked interrupted, its best point kept."""
    gains = tuple(k for k in problem.tunable or () if k not in problem.fis_parts)
    gains_only = replace(problem, tunable=gains, fis_symmetric=False)
    say(f"stage 1 of 2: the scaling gains {gains_only.tunable} with the start FIS")
    first = _Tuning(gains_only, say, executor, stage=SCALING_STAGE)
    first.build()
    starts = first.global_stage()
    try:
        first.local_starts(starts)
        first.settling_search(steps)
    except KeyboardInterrupt:
        first.on_interrupt()
    return first


def _fis_stage(problem: TuningProblem, first: _Tuning) -> tuple[_Tuning, list[np.ndarray]]:
    """The second stage's tuning (the FIS freed; the first stage's runs, times and margin
    carried on) and its one start: the first stage's chosen gains with the start FIS. That
    point, verified, is the stage's first candidate (a run of 0 iterations), so the stage
    ends no worse than the first; the first stage's run of it is marked ``CHOSEN``."""
    chosen = first.chosen
    k = next(i for i, r in enumerate(first.runs) if r is chosen.run)
    first.runs[k] = replace(chosen.run, label=chosen.run.label + CHOSEN)
    first.say(
        f"stage 2 of 2: the FIS's {' and '.join(problem.fis_parts)} freed, from the scaling "
        f"stage's gains (worst settling {chosen.run.worst_settling:.3f} s, requirements "
        f"{'hold' if chosen.holds else 'FAIL'})"
    )
    tuning = _Tuning(problem, first.say, first.executor, stage=FIS_STAGE, after=first)
    tuning.build(global_stage=False)
    nlp = tuning.nlp
    x = np.clip(nlp.coding.encode(chosen.run.gains), nlp.lbx[: nlp.n_gain], nlp.ubx[: nlp.n_gain])
    extra = nlp.nlp["x"].numel() - nlp.n_gain
    x0 = nlp.with_equilibria(np.r_[x, np.zeros(extra)])
    r = chosen.run  # the same loop and objective: the start FIS at the same gains
    tuning.best = tuning._candidate(x0, HANDED_OVER, r.objective, r.status, 0, r.violation, None)
    tuning.handed_over = tuning.best.run
    return tuning, [x0]


@functools.lru_cache(maxsize=8)
def _bound_of(arm: ArmParams, q0: tuple, qf: tuple, tau_max: float):
    """The minimum-time bound, solved once per move (shared by all controllers of a run)."""
    return minimum_time(arm, q0, qf, tau_max, intervals=30)
