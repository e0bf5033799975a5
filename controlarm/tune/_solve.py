"""Solving a tuning problem: global first stage, IPOPT runs, settling search, verification."""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from ..arm import planar_arm
from .._closed_loop import closed_loop
from ..controllers import PAPER_GAINS
from ..metrics import StepMetrics, step_metrics
from ..simulation import SimulationError, simulate, simulate_batch
from ._bound import minimum_time
from ._nlp import build_nlp, compiled_evaluator, ipopt_solver, make_controller, scenario_inputs
from ._problem import TuningProblem
from ._result import RequirementCheck, TuningResult

__all__ = ["tune", "verify"]

_BIND = 0.05
_MAX_MARGIN = 0.05
_STEP = 0.85  # settling search: each step down asks for 15 % less


def _progress_none(msg: str) -> None:
    """Default progress sink: say nothing."""


def _gains_dict(problem: TuningProblem, z: np.ndarray) -> dict[str, tuple[float, ...]]:
    n = problem.arm.n_links
    g = np.exp(np.asarray(z, float)[: n * len(problem.gain_keys)])
    return {
        k: tuple(float(v) for v in g[j * n : (j + 1) * n]) for j, k in enumerate(problem.gain_keys)
    }


def _baseline_gains(problem: TuningProblem) -> dict[str, tuple[float, ...]]:
    """Table 3's gains (with the default fuzzy output gain); empty unless 3 links."""
    if problem.arm.n_links != 3:
        return {}
    g = {k: tuple(v) for k, v in PAPER_GAINS[problem.controller].items()}
    if problem.controller == "flc":
        from ..controllers import default_ku

        g["ku"] = tuple(float(v) for v in default_ku(problem.arm))
    return g


def verify(
    problem: TuningProblem, gains: dict[str, Any], *, dt: float = 0.001
) -> tuple[tuple[StepMetrics, ...], tuple[RequirementCheck, ...]]:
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
    req = problem.requirements
    ctrl, loops = _exact_loops(problem)
    params = gain_params(ctrl, gains)
    T = np.linspace(0.0, problem.solver.duration, round(problem.solver.duration / dt) + 1)
    metrics, checks = [], []
    for sc, loop in zip(problem.scenarios, loops, strict=True):
        n = problem.arm.n_links
        x0 = np.zeros(loop.nstates)
        x0[:n] = sc.initial
        try:
            resp = simulate(loop, T, scenario_inputs(problem, sc, T), x0, params)
            m = _scenario_metrics(problem, sc, resp)
        except SimulationError:
            m = None
        metrics.append(m)
        checks += _checks(req, m, sc.name, n)
    return tuple(metrics), tuple(checks)


def gain_params(ctrl, gains: dict[str, Any]) -> dict[str, np.ndarray]:
    """Gains as the controller block's parameters: one compiled loop serves every candidate."""
    return {f"{ctrl.name}.{k}": np.asarray(v, float) for k, v in gains.items()}


@functools.lru_cache(maxsize=8)
def _exact_loops(problem: TuningProblem):
    """The exact controller (placeholder gains) and one closed loop per scenario."""
    ctrl = make_controller(problem)
    return ctrl, [closed_loop(planar_arm(sc.arm or problem.arm), ctrl) for sc in problem.scenarios]


def _scenario_metrics(problem: TuningProblem, sc, resp) -> StepMetrics:
    """Step metrics of one scenario's response, measured against its step."""
    return step_metrics(
        resp,
        reference=np.array(sc.initial) + np.array(sc.amplitude),
        yinit=np.array(sc.initial),
        step_time=0.0,
        settling_threshold=problem.requirements.settling_band,
    )


def _checks(req, m: StepMetrics | None, scenario: str, n: int) -> list[RequirementCheck]:
    """The requirement table of one scenario (a failed simulation fails everything)."""
    out = []
    for i in range(n):
        lm = None if m is None else m[i]

        def get(attr, lm=lm):
            return math.inf if lm is None else getattr(lm, attr)

        rows = [
            ("overshoot (%)", get("overshoot"), req.overshoot),
            ("undershoot (%)", get("undershoot"), req.undershoot),
            ("rise to 90 % (s)", get("rise_start_time") + get("rise_time"), req.rise_time),
            ("settling time (s)", get("settling_time"), req.settling_time),
            ("steady-state error (%)", _sse_percent(lm), req.steady_state_error),
            ("peak torque (N m)", get("peak_torque"), req.torque_limit),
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


def _sse_percent(lm) -> float:
    """``|reference - final value|`` in % of the step."""
    if lm is None:
        return math.inf
    return 100.0 * abs(lm.steady_state_error) / abs(lm.reference - lm.yinit)


def _worst_settling(metrics) -> float:
    if any(m is None for m in metrics):
        return math.inf
    return max(lm.settling_time for m in metrics for lm in m)


class _Recorder(ca.Callback):
    """IPOPT iteration callback: remembers the last iterate (for an interrupt)."""

    def __init__(self, nx: int, ng: int):
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.last_x: np.ndarray | None = None
        self.iterations = 0
        self.construct("recorder", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.last_x = np.array(arg[0]).ravel()
        self.iterations += 1
        return [0]


def tune(
    problem: TuningProblem | str | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    monte_carlo: int = 0,
    variation: float = 0.1,
    bound: bool = True,
) -> TuningResult:
    """Tune a controller's gains against requirements with CasADi and IPOPT.

    Parameters
    ----------
    problem : TuningProblem or str, optional
        A problem, or a controller name (``"pd"``, ``"pid"``, ``"flc"``) for
        its default problem. Default: the paper's arm, unit steps on all links, a PID with
        derivative on the measurement and conditional-integration anti-windup
        at 100 N m, overshoot and undershoot at most 2 %.
    progress : callable, optional
        Called with one line of text at each stage.
    monte_carlo : int
        Number of seeded random arms (masses, inertias and lengths varied by
        ``+-variation``, payload up to ``variation`` times the last mass) on
        which the tuned gains are simulated to report how often the
        requirements still hold (0: skip).
    variation : float
        Relative parameter spread of the Monte Carlo check.
    bound : bool
        Also solve the minimum-time problem of the first scenario.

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
    say = progress or _progress_none
    opts = problem.solver
    t0 = time.perf_counter()
    say(
        f"building the {problem.controller.upper()} tuning problem "
        f"({len(problem.gain_keys) * problem.arm.n_links} gains, "
        f"{len(problem.scenarios)} scenario(s), torque limit "
        f"{problem.requirements.torque_limit:g} N m)"
    )
    nlp = build_nlp(problem)
    ng = nlp.nlp["g"].numel()
    recorder = _Recorder(nlp.nlp["x"].numel(), ng)
    solver, compiled = ipopt_solver(
        nlp, max_iter=opts.max_iter, codegen=opts.codegen, callback=recorder
    )
    evaluator = compiled_evaluator(nlp, opts.samples, opts.codegen)
    compile_time = time.perf_counter() - t0
    say(f"  built in {compile_time:.1f} s ({'compiled C' if compiled else 'CasADi VM'})")

    nsc = len(problem.scenarios)
    margin = problem.margin  # widened when the exact check of a solution fails
    p_free = nlp.parameter(None, nsc, problem.margin)
    base_g = _baseline_gains(problem)

    # global first stage: seeded Latin hypercube in log gains, plus Table 3
    rng = np.random.default_rng(opts.seed)
    lo, hi = nlp.lbx[: nlp.n_gain], nlp.ubx[: nlp.n_gain]
    cube = (
        rng.permuted(np.tile(np.arange(opts.samples), (nlp.n_gain, 1)), axis=1).T
        + rng.uniform(size=(opts.samples, nlp.n_gain))
    ) / opts.samples
    Z = lo + cube * (hi - lo)
    if base_g:  # Table 3 is one of the candidates
        z_base = np.log(np.concatenate([np.asarray(base_g[k], float) for k in problem.gain_keys]))
        Z[0] = np.clip(z_base, lo, hi)
    extra = nlp.nlp["x"].numel() - nlp.n_gain
    Zx = np.hstack([Z, np.zeros((opts.samples, extra))])
    f_all, g_all = (np.array(v) for v in evaluator(Zx.T, p_free))
    f_all = f_all.ravel()
    viol = np.maximum(g_all, 0).max(axis=0) if ng else np.zeros(opts.samples)
    merit = np.where(np.isfinite(f_all), f_all, 1e12) + 1e3 * viol
    order = np.argsort(merit)
    starts = [Zx[k] for k in order[: opts.starts]]
    say(f"  global stage: {opts.samples} points, best merit {merit[order[0]]:.4g}")

    runs: list[dict[str, Any]] = []
    best: dict[str, Any] | None = None
    status = "not run"
    interrupted = False

    def run(x0: np.ndarray, settling: float | None, label: str) -> tuple[dict[str, Any], tuple]:
        """Solve from ``x0`` and verify exactly. Without a settling bound,
        while the exact loop breaks a requirement that the NLP met (smoothing
        and the constraint grid make the two differ), widen the margin (x3,
        up to 5 %; it stays widened) and solve again from there, as long as
        that brings the exact loop closer; otherwise the margin goes back and
        the better point is kept. In the settling search a failure means the
        bound is too tight (widening there was measured not to help)."""
        nonlocal margin
        tried: list[tuple[tuple, dict[str, Any]]] = []
        while True:
            rec = solve(x0, nlp.parameter(settling, nsc, margin), label)
            s = score(rec)
            if tried and s >= tried[-1][0]:  # widening did not help: the mismatch is elsewhere
                margin = tried[-1][1]["margin"]
                say(f"  a wider margin does not help: back to {margin:.1%}")
                return tried[-1][1], tried[-1][0]
            tried.append((s, rec))
            met = rec["iterations"] > 0 and rec["violation"] <= 1e-4  # NaN fails this
            if rec["holds"] or settling is not None or not (met and margin < _MAX_MARGIN):
                return rec, s
            margin = min(3 * margin if margin > 0 else 0.005, _MAX_MARGIN)
            say(f"  the exact loop misses a requirement: margin widened to {margin:.1%}")
            x0 = rec["x"]

    def solve(x0: np.ndarray, p: np.ndarray, label: str) -> dict[str, Any]:
        recorder.iterations = 0
        sol = solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, ubg=0, p=p)
        st = solver.stats()
        x = np.array(sol["x"]).ravel()
        gmax = float(np.max(np.array(sol["g"]))) if ng else 0.0
        rec = {
            "label": label,
            "x": x,
            "objective": float(sol["f"]),
            "status": st["return_status"],
            "iterations": int(st["iter_count"]),
            "violation": gmax,
            "margin": float(p[-1]),
        }
        runs.append(rec)
        return rec

    def score(rec: dict[str, Any]) -> tuple:
        metrics, checks = verify(problem, _gains_dict(problem, rec["x"]))
        rec["metrics"], rec["checks"] = metrics, checks
        rec["holds"] = all(c.holds for c in checks)
        rec["worst_settling"] = _worst_settling(metrics)
        nfail = sum(not c.holds for c in checks)
        excess = sum(max(0.0, c.value - c.limit) / max(c.limit, 1e-9) for c in checks)
        return (
            nfail > 0,
            excess if nfail else 0.0,
            rec["worst_settling"] if opts.minimize_settling else rec["objective"],
        )

    try:
        for k, x0 in enumerate(starts):
            rec, s = run(x0, None, f"start {k + 1}")
            say(
                f"  start {k + 1}/{len(starts)}: {rec['status']}, objective "
                f"{rec['objective']:.4g}, {rec['iterations']} iterations, worst settling "
                f"{rec['worst_settling']:.3f} s, requirements "
                f"{'hold' if rec['holds'] else 'FAIL'}"
            )
            if best is None or s < best["score"]:
                best = rec | {"score": s}
        # tighten a common settling-time bound while the exact loop meets every requirement:
        # step down by 15 % while that works, then bisect towards the last failure
        if (
            opts.minimize_settling
            and best is not None
            and best["holds"]
            and math.isfinite(best["worst_settling"])
        ):
            failed_at = None
            for _ in range(opts.settling_iterations):
                hi_t = best["worst_settling"]
                target = _STEP * hi_t if failed_at is None else 0.5 * (failed_at + hi_t)
                rec, s = run(best["x"], target, f"settling <= {target:.3f} s")
                ok = rec["holds"] and rec["worst_settling"] < hi_t
                say(
                    f"  settling bound {target:.3f} s: {rec['status']}, worst settling "
                    f"{rec['worst_settling']:.3f} s, requirements "
                    f"{'hold' if rec['holds'] else 'FAIL'}"
                )
                if ok:
                    best = rec | {"score": s}
                else:
                    failed_at = target
    except KeyboardInterrupt:
        interrupted = True
        if best is None and recorder.last_x is not None:
            best = {
                "x": recorder.last_x,
                "objective": math.nan,
                "status": "interrupted",
                "iterations": recorder.iterations,
                "violation": math.nan,
            }
            best["score"] = score(best)
        say("  interrupted: returning the best point so far")
    if best is None:
        raise KeyboardInterrupt("tuning interrupted before any point was evaluated")

    gains = _gains_dict(problem, best["x"])
    base_metrics, base_checks = verify(problem, base_g) if base_g else ((), ())
    mc = _monte_carlo(problem, gains, monte_carlo, variation) if monte_carlo else None
    mt = None
    if bound:
        sc = problem.scenarios[0]
        say("  minimum-time bound ...")
        mt = _bound_of(
            sc.arm or problem.arm,
            sc.initial,
            tuple(np.array(sc.initial) + np.array(sc.amplitude)),
            problem.requirements.torque_limit,
        )
    failed = [c for c in best["checks"] if not c.holds]
    status = "interrupted" if interrupted else best["status"]
    solved = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    if failed:
        worst = max(failed, key=lambda c: (c.value - c.limit) / max(c.limit, 1e-9))
        message = (
            f"requirement not met: {worst.requirement} on Link {worst.link}"
            f" ({worst.scenario}) is {worst.value:.4g}, limit {worst.limit:.4g}; these "
            "are the least-violating gains found"
        )
    elif interrupted:
        message = "interrupted; the best gains so far meet every requirement"
    elif not solved:
        message = (
            f"IPOPT stopped with {status}; the best point found meets every requirement "
            f"(worst-link settling time {best['worst_settling']:.3f} s)"
        )
    else:
        message = (
            f"every requirement holds; worst-link settling time {best['worst_settling']:.3f} s"
        )
    return TuningResult(
        controller=problem.controller,
        gains=gains,
        objective=float(best["objective"]),
        success=bool(not failed and not interrupted),
        status=status,
        message=message,
        iterations=int(sum(r["iterations"] for r in runs)),
        wall_time=time.perf_counter() - t0,
        compile_time=compile_time,
        verified=best["metrics"],
        baseline=base_metrics,
        baseline_gains=base_g,
        checks=best["checks"],
        baseline_checks=base_checks,
        bound=mt,
        runs=tuple(
            {k: v for k, v in r.items() if k not in ("metrics", "checks", "x")}
            | {"gains": _gains_dict(problem, r["x"])}
            for r in runs
        ),
        monte_carlo=mc,
        problem=problem,
    )


@functools.lru_cache(maxsize=8)
def _bound_of(arm, q0, qf, limit):
    """The minimum-time bound, solved once per move (shared by all controllers of a run)."""
    return minimum_time(arm, q0, qf, limit, intervals=30)


def _monte_carlo(problem: TuningProblem, gains, samples: int, variation: float) -> dict:
    """Seeded random arms: the fraction on which every requirement still holds."""
    rng = np.random.default_rng(problem.solver.seed + 1)
    req = problem.requirements
    base = problem.arm
    n = base.n_links
    ctrl, loops = _exact_loops(problem)
    loop = loops[0]  # every arm parameter is overridden below
    T = np.linspace(0, problem.solver.duration, round(problem.solver.duration / 0.001) + 1)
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
    x0 = np.zeros(loop.nstates)
    x0[:n] = sc.initial
    batch = simulate_batch(loop, T, scenario_inputs(problem, sc, T), x0, params=params)
    ok = sum(
        all(c.holds for c in _checks(req, _scenario_metrics(problem, sc, resp), sc.name, n))
        for resp in batch
    )
    return {
        "samples": samples,
        "fraction": ok / samples,
        "seed": problem.solver.seed + 1,
        "variation": variation,
    }
