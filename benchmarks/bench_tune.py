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
``--joints [paper arm6 arm7] [--kind pd]`` the NLP's C size, gcc's time on it, IPOPT's
time per iteration and iterations for 3, 6 and 7 joints;
``--scenarios [1 3 6]`` IPOPT's time per iteration with K scenarios that differ
in their arm (the robust tuning's problems), mapped over the arms (ours) against
one expression graph per scenario (the baseline: how the NLP was built before),
on one core and on two.
"""

from __future__ import annotations

import argparse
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


def _compile_seconds(source: str) -> float:
    """gcc on the NLP's C with the tuner's flags (-O1 below 12 MB, else -O0), in a temp dir."""
    import subprocess
    import tempfile

    from controlarm.blocks._codegen import find_compiler
    from controlarm.tune._ipopt import _FLAGS_NLP, _LARGE_FLAGS_NLP, _LARGE_NLP

    flags = _FLAGS_NLP if len(source) <= _LARGE_NLP else _LARGE_FLAGS_NLP
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp, "nlp.c")
        src.write_text(source)
        t0 = time.perf_counter()
        cmd = [find_compiler(), *flags, str(src), "-o", str(Path(tmp, "nlp.so")), "-lm"]
        subprocess.run(cmd, check=True, capture_output=True)
        return time.perf_counter() - t0


def joints(arms: list[str], kind: str, iterations: int = 15) -> list[Row]:
    """Per arm (3, 6, 7 joints): the tuning NLP's C (code and data) against the NLP with
    the RK4 stages inlined and every parameter differentiated (how it was built before
    the split), gcc's time on it, IPOPT's time per iteration over ``iterations``
    iterations from the tuner's own start (its global stage's best point), and the
    iterations a full solve from there takes (its status)."""
    import casadi as ca

    import controlarm.tune._shooting as shooting
    from controlarm.blocks._codegen import generated_source
    from controlarm.tune._ipopt import code_bytes, ipopt_solver
    from controlarm.tune._nlp import build_nlp
    from controlarm.tune._solve import _Tuning

    rows = []
    for arm in arms:
        problem = _problem_of(arm, kind)
        sizes = {}
        for label, limit in (("split", shooting._SPLIT_INSTRUCTIONS), ("inlined", 10**12)):
            saved, shooting._SPLIT_INSTRUCTIONS = shooting._SPLIT_INSTRUCTIONS, limit
            try:
                nlp = build_nlp(problem)
                opts = {"ipopt.hessian_approximation": "limited-memory"}
                solver = ca.nlpsol("s", "ipopt", nlp.nlp, opts)
                src = generated_source(
                    lambda f, solver=solver: solver.generate_dependencies(f, {"verbose": False})
                )
            finally:
                shooting._SPLIT_INSTRUCTIONS = saved
            sizes[label] = (len(src), len(src) - code_bytes(src))
            if label == "split":
                source = src
        seconds = _compile_seconds(source)
        tuning = _Tuning(problem, say=lambda _: None)
        tuning.build()
        x0, ours = tuning.global_stage()[0], tuning.nlp
        p = ours.parameter(None, len(problem.scenarios), problem.margin)
        solver, _ = ipopt_solver(ours, max_iter=iterations, codegen=None)
        t0 = time.perf_counter()
        solver(x0=x0, lbx=ours.lbx, ubx=ours.ubx, lbg=ours.lbg, ubg=0, p=p)
        per = (time.perf_counter() - t0) / max(solver.stats()["iter_count"], 1)
        full, _ = ipopt_solver(ours, max_iter=problem.max_iter, codegen=None)
        full(x0=x0, lbx=ours.lbx, ubx=ours.ubx, lbg=ours.lbg, ubg=0, p=p)
        st = full.stats()
        n = problem.arm.n_links
        (mb, data), (mb0, _) = (tuple(v / 2**20 for v in sizes[k]) for k in ("split", "inlined"))
        rows.append(
            Row(
                f"{kind}, {n} joints ({arm}): NLP C",
                mb,
                mb0,
                "the same NLP, RK4 stages inlined, all parameters differentiated",
                unit="MB",
                target=f"{mb - data:.2f} MB code + {data:.2f} MB data; gcc {seconds:.1f} s; "
                f"IPOPT {per:.3f} s per iteration; full solve {st['iter_count']} iterations, "
                f"{st['return_status']}",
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
        "--joints",
        nargs="*",
        metavar="ARM",
        help="instead: the NLP's C size, compile time, time per IPOPT iteration and "
        "iterations on the paper's arm and the built-in URDF arms (default paper arm6 arm7)",
    )
    args = parser.parse_args(argv)
    if args.joints is not None:
        rows = joints(args.joints or ["paper", "arm6", "arm7"], args.kind)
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
