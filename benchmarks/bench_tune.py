"""Benchmark: gradient-based tuning (CasADi + IPOPT) against a derivative-free search.

The default PID problem of ``python -m controlarm.tune`` (the paper's arm,
unit steps on all links, overshoot and undershoot at most 2 %, a torque limit
of 100 N m with conditional-integration anti-windup), with the ITAE objective
and no settling-time search, so that both methods minimise the same thing.
The baseline is what a user would otherwise write: scipy's
``differential_evolution`` over ``controlarm.simulate`` of the exact loop,
the same ITAE plus a penalty on the envelope violations (fixed-step RK4 at
1 ms, so that unstable candidates fail fast). Both results are
scored by that same exact function; the baseline runs until it matches our
objective or its time budget (``--budget`` times our wall time) runs out.
Ours is timed twice: compiling everything from scratch (an empty cache),
then with the compiled code cached, as on every later run.

Run: ``python benchmarks/bench_tune.py [--budget 30]``; ``--stages [pd pid fuzzy_pd]``
prints instead where the time of a default run goes, stage by stage;
``--joints [paper arm6 arm7] [--kind pd] [--before] [--cap 1500]`` the NLP's C size
(against the URDF path's NLP before ``controlarm.tune._compact``), gcc's time on it,
IPOPT's time per iteration and iterations for 3, 6 and 7 joints (``--before``: the
former NLP timed too; ``--cap``: a full solve's time limit, s);
``--scenarios [1 3 6]`` IPOPT's time per iteration with K scenarios that differ
in their arm (the robust tuning's problems), mapped over the arms (ours) against
one expression graph per scenario (the baseline: how the NLP was built before),
on one core and on two.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

import controlarm
from controlarm.tune import TuningProblem, tune

try:
    from ._harness import Row, print_table
except ImportError:  # run as a script
    from _harness import Row, print_table


def exact_objective(problem: TuningProblem):
    """ITAE of the exact closed loop plus 1e3 x the largest envelope violation."""
    T = np.linspace(
        0,
        problem.solver.discretisation.duration,
        round(problem.solver.discretisation.duration / 0.001) + 1,
    )
    arm = controlarm.planar_arm(problem.arm)
    req = problem.requirements
    n = problem.arm.n_links
    coding = problem.coding()
    base = problem.controller_for()
    loop = controlarm.closed_loop(arm, base)
    calls = [0]

    def f(z):
        calls[0] += 1
        params = {f"{base.name}.{k}": v for k, v in coding.decode(z).items()}
        try:
            # fixed-step RK4 (1 ms): an unstable candidate blows up quickly instead of
            # stalling a variable-step solver
            y = controlarm.simulate(loop, T, 1.0, params=params, method="rk4").outputs
        except controlarm.SimulationError:
            return 1e6
        q = y[:n]
        e = 1.0 - q
        itae = float(np.trapezoid(np.sum(np.abs(e), axis=0) * T, T))
        over = max(0.0, float(q.max()) - 1 - req.overshoot / 100)
        under = max(0.0, float(-q.min()) - req.undershoot / 100)
        return itae + 1e3 * (over + under)

    return f, calls


def run(budget: float) -> list[Row]:
    import tempfile

    from controlarm.blocks import _codegen

    problem = TuningProblem(controller="pid", uncertainty=None)  # both on the nominal arm
    problem = replace(problem, solver=replace(problem.solver, minimize_settling=False))
    # ours twice: compiling everything from scratch (an empty cache), then cached
    saved = _codegen.CACHE_DIR
    with tempfile.TemporaryDirectory() as tmp:
        _codegen.CACHE_DIR = Path(tmp)
        try:
            t0 = time.perf_counter()
            fresh = tune(problem, bound=False)
            t_fresh = time.perf_counter() - t0
            t0 = time.perf_counter()
            ours = tune(problem, bound=False)
            t_ours = time.perf_counter() - t0
        finally:
            _codegen.CACHE_DIR = saved
    f, calls = exact_objective(problem)
    z_ours = np.log(np.concatenate([ours.gains[k] for k in problem.gain_keys]))
    J_ours = f(z_ours)
    calls[0] = 0
    lo = np.log(
        [problem.bounds.kp[0]] * 3 + [problem.bounds.ki[0]] * 3 + [problem.bounds.kd[0]] * 3
    )
    hi = np.log(
        [problem.bounds.kp[1]] * 3 + [problem.bounds.ki[1]] * 3 + [problem.bounds.kd[1]] * 3
    )
    best = [np.inf, None]
    t1 = time.perf_counter()

    def callback(xk, convergence=None):
        val = f(xk)
        if val < best[0]:
            best[0], best[1] = val, time.perf_counter() - t1
        return val <= J_ours or time.perf_counter() - t1 > budget * t_ours

    differential_evolution(
        f,
        list(zip(lo, hi, strict=True)),
        seed=0,
        polish=False,
        maxiter=100000,
        tol=0,
        callback=callback,
    )
    t_de = time.perf_counter() - t1
    reached = best[0] <= J_ours
    print(
        f"ours: exact objective {J_ours:.4f} in {t_ours:.1f} s with the compiled NLP cached "
        f"({ours.iterations} IPOPT iterations), {t_fresh:.1f} s compiling everything first "
        f"({fresh.compile_time:.1f} s of it building and compiling the NLP); "
        f"differential evolution: best {best[0]:.4f} after {t_de:.1f} s, "
        f"{calls[0]} simulations, {'reached' if reached else 'did NOT reach'} ours"
    )
    note = "" if reached else f" (stopped at the {budget:g}x budget)"
    label = f"PID tuning to ITAE {J_ours:.4f} (DE best {best[0]:.4f})"
    baseline = "scipy differential_evolution over simulate" + note
    return [
        Row(label + ", compiled NLP cached", t_ours, t_de, baseline, target=">= 10x"),
        Row(label + ", compiling from scratch", t_fresh, t_de, baseline),
    ]


def stages(controllers: list[str], monte_carlo: int) -> None:
    """Where the time of a default run goes: each controller's stages (TuningResult.timings)
    and IPOPT's iterations, with the machine's load average, printed as a table."""
    import os

    from controlarm.tune import tune

    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    results = [tune(c, monte_carlo=monte_carlo) for c in controllers]
    keys = sorted({k for r in results for k in r.timings}, key=lambda k: k == "total")
    print(f"{'stage (s)':<24}" + "".join(f"{r.controller:>10}" for r in results))
    for k in keys:
        print(f"{k:<24}" + "".join(f"{r.timings.get(k, 0.0):>10.1f}" for r in results))
    print(f"{'IPOPT iterations':<24}" + "".join(f"{r.iterations:>10d}" for r in results))
    print(f"{'requirements hold':<24}" + "".join(f"{r.success!s:>10}" for r in results))


def per_iteration(kind: str, counts: list[int], iterations: int = 15) -> list[Row]:
    """IPOPT's wall time per iteration with K scenarios (the nominal arm and K - 1 arms
    within +-10 %), the NLP mapped over the arms against one graph per scenario, on one
    core and on two (``os.sched_setaffinity``); compiled C, cached after the first build."""
    import os

    import controlarm.tune._nlp as nlp_module
    from controlarm.tune._ipopt import ipopt_solver
    from controlarm.tune._nlp import build_nlp

    grouped = nlp_module._arm_groups
    base = TuningProblem(controller=kind, uncertainty=None)
    rng = np.random.default_rng(0)
    arms = [None] + [base.arm.perturbed(rng, 0.1) for _ in range(max(counts) - 1)]
    cores = sorted(os.sched_getaffinity(0))
    rows, one = [], {}
    for K in counts:
        sc = tuple(replace(base.scenarios[0], arm=a, name=f"s{k}") for k, a in enumerate(arms[:K]))
        problem = replace(base, scenarios=sc)
        timing = {}
        for label, groups in (("mapped", grouped), ("one graph each", lambda s: {})):
            nlp_module._arm_groups = groups
            try:
                nlp = build_nlp(problem)
                solver, _ = ipopt_solver(nlp, max_iter=iterations, codegen=None)
            finally:
                nlp_module._arm_groups = grouped
            x0 = nlp.coding.encode(problem.baseline_gains())
            x0 = np.r_[x0, np.zeros(nlp.lbx.size - x0.size)]
            p = nlp.parameter(None, K, problem.margin)
            # untimed: a process's first solve costs ~15 % more per iteration (loading)
            solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=0, p=p)
            for ncores in (1, 2):
                os.sched_setaffinity(0, set(cores[:ncores]))
                try:
                    t0 = time.perf_counter()
                    solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=0, p=p)
                    took = time.perf_counter() - t0
                finally:
                    os.sched_setaffinity(0, set(cores))
                per = 1000 * took / max(solver.stats()["iter_count"], 1)
                timing[label, ncores] = per
                if K == 1:
                    one[label, ncores] = per
        for ncores in (1, 2):
            mine, theirs = timing["mapped", ncores], timing["one graph each", ncores]
            rows.append(
                Row(
                    f"{kind}, K = {K}, {ncores} core(s), per IPOPT iteration",
                    mine / 1000,
                    theirs / 1000,
                    "the same NLP, one graph per scenario",
                    target=f"mapped {mine / one['mapped', 1]:.2f}x, one graph each "
                    f"{theirs / one['one graph each', 1]:.2f}x the 1-scenario time on one core",
                )
            )
    return rows


def _problem_of(arm: str, kind: str) -> TuningProblem:
    """The nominal default problem of ``kind`` (or ``pd_gc``, the PD with gravity
    feed-forward) on the paper's arm or a built-in URDF arm."""
    from controlarm.arm import sample_urdf

    own = {"controller": "pd", "gravity_compensation": True} if kind == "pd_gc" else {}
    fields = {"controller": kind, "uncertainty": None, **own}
    if arm == "paper":
        return TuningProblem(**fields)
    tip = "hand" if arm == "arm7" else None
    return TuningProblem.for_urdf(sample_urdf(arm), tip_link=tip, **fields)


@contextlib.contextmanager
def _former_nlp():
    """The URDF path's NLP as it was built before :mod:`controlarm.tune._compact`: the
    right-hand side's derivatives by forward and reverse sweeps, the constraint Jacobian's
    pattern as CasADi finds it, the constants over the window in the graph."""
    import controlarm.tune._compact as compact
    import controlarm.tune._shooting as shooting

    flags = [(shooting, "_JACOBIAN_PRODUCTS"), (compact, "DENSE_JACOBIAN")]
    flags.append((compact, "WINDOW_PARAMETERS"))
    saved = [getattr(m, k) for m, k in flags]
    caches = (shooting._split_rhs, shooting._split_jacobian, shooting._split_arm_rhs)
    for m, k in flags:
        setattr(m, k, False)
    for c in caches:
        c.cache_clear()
    try:
        yield
    finally:
        for (m, k), v in zip(flags, saved, strict=True):
            setattr(m, k, v)
        for c in caches:
            c.cache_clear()


def _c_sizes(nlp) -> tuple[float, float, float]:
    """The NLP's C as the tuner writes it: (MB in all, MB of it data, seconds to write)."""
    import casadi as ca

    from controlarm.blocks._codegen import generated_source
    from controlarm.tune._ipopt import code_bytes

    t0 = time.perf_counter()
    solver = ca.nlpsol("s", "ipopt", nlp.nlp, {"ipopt.hessian_approximation": "limited-memory"})
    src = generated_source(lambda f: solver.generate_dependencies(f, {"verbose": False}))
    took = time.perf_counter() - t0
    return len(src) / 2**20, (len(src) - code_bytes(src)) / 2**20, took


@contextlib.contextmanager
def _timed_compiles(record: dict):
    """gcc's wall and CPU time (the children's, from ``getrusage``) on the tuning NLPs
    the block compiles, without the time to write their C; in a fresh cache directory,
    so that nothing is read from (or evicted from) the user's code cache."""
    import resource
    import tempfile

    import controlarm.tune._ipopt as ipopt
    from controlarm.blocks import _codegen

    real = ipopt.compile_keyed

    def timed(name, key, source, flags=(), **kw):
        def src():
            t = time.perf_counter()
            out = source()
            record["write"] = record.get("write", 0.0) + time.perf_counter() - t
            return out

        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0, w0 = time.perf_counter(), record.get("write", 0.0)
        lib = real(name, key, src, flags, **kw)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall = time.perf_counter() - t0 - (record.get("write", 0.0) - w0)
        record["gcc wall"] = record.get("gcc wall", 0.0) + wall
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        record["gcc cpu"] = record.get("gcc cpu", 0.0) + cpu
        record["flags"] = flags[0] if flags else ""
        return lib

    saved = _codegen.CACHE_DIR
    with tempfile.TemporaryDirectory() as tmp:
        _codegen.CACHE_DIR, ipopt.compile_keyed = Path(tmp), timed
        try:
            yield
        finally:
            _codegen.CACHE_DIR, ipopt.compile_keyed = saved, real


def _ipopt_figures(problem, iterations: int, cap_seconds: float) -> dict:
    """Build and compile the NLP (timed), IPOPT's wall and CPU time per iteration over
    ``iterations`` iterations from the tuner's own start (its global stage's best point)
    with its functions' share, and a full solve from there, its iterations capped so
    that it stays within about ``cap_seconds``."""
    from controlarm.tune._ipopt import ipopt_solver
    from controlarm.tune._solve import _Tuning

    out: dict = {}
    with _timed_compiles(out):
        tuning = _Tuning(problem, say=lambda _: None)
        tuning.build()
        x0, nlp = tuning.global_stage()[0], tuning.nlp
        p = nlp.parameter(None, len(problem.scenarios), problem.margin)
        solver, out["compiled"] = ipopt_solver(nlp, max_iter=iterations, codegen=None)
        t0, c0 = time.perf_counter(), time.process_time()
        solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=0, p=p)
        st = solver.stats()
        n = max(st["iter_count"], 1)
        out["per"] = (time.perf_counter() - t0) / n
        out["per cpu"] = (time.process_time() - c0) / n
        fns = sum(v for k, v in st.items() if k.startswith("t_wall_nlp_"))
        out["functions"] = fns / n
        cap = max(1, min(problem.max_iter, int(cap_seconds / out["per"])))
        full, _ = ipopt_solver(nlp, max_iter=cap, codegen=None)
        t0 = time.perf_counter()
        full(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=0, p=p)
        st = full.stats()
        out["full"] = (st["iter_count"], st["return_status"], time.perf_counter() - t0)
        out["capped"] = cap < problem.max_iter
        out["rows"] = nlp.nlp["g"].numel()
    return out


def joints(
    arms: list[str], kind: str, iterations: int = 15, before: bool = False, cap: float = 1500.0
) -> list[Row]:
    """Per arm (3, 6, 7 joints): the tuning NLP's C (code and data) against the same NLP as
    built before :mod:`controlarm.tune._compact` (the URDF arms'; the paper's arm has one
    form), gcc's wall and CPU time on it, IPOPT's wall and CPU time per iteration over
    ``iterations`` iterations from the tuner's own start (its global stage's best point),
    the share of the NLP's functions in it, and the iterations a full solve from there takes
    (its status; capped at about ``cap`` seconds). ``before``: the former NLP compiled and
    timed too. The load average before and after each arm."""
    import os

    from controlarm.tune._nlp import build_nlp

    rows = []
    for arm in arms:
        problem = _problem_of(arm, kind)
        load = os.getloadavg()[0]
        mb, data, write = _c_sizes(build_nlp(problem))
        forms = {"now": (mb, data)}
        if arm != "paper":
            with _former_nlp():
                forms["before"] = _c_sizes(build_nlp(problem))[:2]
        figures = {"now": _ipopt_figures(problem, iterations, cap)}
        if before and arm != "paper":
            with _former_nlp():
                figures["before"] = _ipopt_figures(problem, iterations, cap)
        load = f"load {load:.1f}-{os.getloadavg()[0]:.1f}"
        for form, fig in figures.items():
            mb, data = forms[form]
            mb0, data0 = forms.get("before", forms["now"])
            its, status, took = fig["full"]
            capped = f" (capped at {its})" if fig["capped"] else ""
            rows.append(
                Row(
                    f"{kind}, {problem.arm.n_links} joints ({arm}), {form}: NLP C",
                    mb,
                    mb0,
                    "the NLP as built before _compact (URDF path)",
                    unit="MB",
                    target=f"{mb - data:.2f} MB code + {data:.2f} MB data (before "
                    f"{mb0 - data0:.2f} + {data0:.2f}; {fig['rows']} rows); C written in "
                    f"{write:.0f} s; gcc {fig.get('flags', '')} {fig.get('gcc wall', 0):.1f} s "
                    f"wall, {fig.get('gcc cpu', 0):.1f} s CPU; IPOPT {fig['per']:.3f} s per "
                    f"iteration ({fig['per cpu']:.3f} s CPU, {fig['functions']:.3f} s in the "
                    f"NLP's functions); full solve {its} iterations{capped}, {status}, "
                    f"{took:.0f} s; {load}",
                )
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--stages",
        nargs="*",
        metavar="CONTROLLER",
        help="instead: where the time of a default run goes, per stage "
        "(default controllers pd pid fuzzy_pd)",
    )
    parser.add_argument("--monte-carlo", type=int, default=50, help="with --stages")
    parser.add_argument(
        "--budget",
        type=float,
        default=30.0,
        help="baseline time budget, in multiples of our wall time",
    )
    parser.add_argument(
        "--scenarios",
        nargs="*",
        type=int,
        metavar="K",
        help="instead: IPOPT's time per iteration with K scenarios (default 1 3 6)",
    )
    parser.add_argument("--kind", default="pd", help="with --scenarios or --joints")
    parser.add_argument(
        "--before",
        action="store_true",
        help="with --joints: compile and time the NLP as built before _compact too",
    )
    parser.add_argument(
        "--cap", type=float, default=1500.0, help="with --joints: a full solve's time cap, s"
    )
    parser.add_argument(
        "--joints",
        nargs="*",
        metavar="ARM",
        help="instead: the NLP's C size, compile time, time per IPOPT iteration and "
        "iterations on the paper's arm and the built-in URDF arms (default paper arm6 arm7)",
    )
    args = parser.parse_args(argv)
    if args.joints is not None:
        rows = joints(
            args.joints or ["paper", "arm6", "arm7"], args.kind, before=args.before, cap=args.cap
        )
        print_table("Tuning NLP by the number of joints", rows)
        return 0
    if args.scenarios is not None:
        rows = per_iteration(args.kind, args.scenarios or [1, 3, 6])
        print_table("Tuning NLP: time per IPOPT iteration with K scenarios", rows)
        return 0
    if args.stages is not None:
        stages(args.stages or ["pd", "pid", "fuzzy_pd"], args.monte_carlo)
        return 0
    print_table("Tuning: CasADi/IPOPT vs derivative-free search", run(args.budget))
    return 0


if __name__ == "__main__":
    sys.exit(main())
