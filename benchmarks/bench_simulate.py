"""Benchmark: the compiled simulator against what a user would otherwise write.

The 3-link closed loop with the paper's PID gains (Table 3), unit steps on all
links at t = 0, 5 s, outputs on a 1 ms grid (5001 points). In one run:

1. ``controlarm.simulate`` against ``control.input_output_response`` on the
   same interconnected system (python-control's defaults, and at matched
   tolerances);
2. against a hand-written monolithic numpy right-hand side (the arm in closed
   form plus the PID) in ``scipy.integrate.solve_ivp`` with LSODA;
3. a batch of 1000 such simulations with different gains
   (``controlarm.simulate_batch``), on all cores and on one, in simulations
   per second.

Run: ``python benchmarks/bench_simulate.py [--batch 1000]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

import controlarm

try:
    from ._harness import Row, best_time, print_table
    from .bench_arm import numpy_arm
except ImportError:  # run as a script
    from _harness import Row, best_time, print_table
    from bench_arm import numpy_arm

GAINS = controlarm.PAPER_GAINS["pid"]


def numpy_closed_loop_rhs():
    """The whole loop as one numpy function, as a user would write it for solve_ivp."""
    arm = numpy_arm(controlarm.ArmParams.paper())
    kp, ki, kd = (np.array(GAINS[k]) for k in ("kp", "ki", "kd"))
    q_ref = np.ones(3)

    def rhs(t, x):
        q, qd, xi = x[:3], x[3:6], x[6:]
        e = q_ref - q
        tau = kp * e + ki * xi - kd * qd
        return np.concatenate([arm.updfcn(t, x[:6], tau, {}), e])

    return rhs


def run(batch: int = 1000) -> list[Row]:
    loop = controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**GAINS))
    T = np.linspace(0.0, 5.0, 5001)
    rows = []

    # 1. against input_output_response on the same diagram
    ours = controlarm.simulate(loop, T, 1.0)  # compiles (cached on disk after the first run)
    ref = controlarm.simulate(loop, T, 1.0, rtol=1e-12, atol=1e-12)
    t_ours = best_time(lambda: controlarm.simulate(loop, T, 1.0), repeat=9)
    err_ours = np.abs(ours.outputs[:6] - ref.outputs[:6]).max()
    ct_default = ct.input_output_response(loop, T, 1.0)
    err_ct = np.abs(ct_default.outputs[:6] - ref.outputs[:6]).max()
    t_ct = best_time(lambda: ct.input_output_response(loop, T, 1.0), repeat=3)
    rows.append(
        Row(
            "simulate vs input_output_response (defaults)",
            t_ours,
            t_ct,
            f"python-control RK45 (its error {err_ct:.1e}, ours {err_ours:.1e})",
            target=">= 100x",
        )
    )
    kw = {"solve_ivp_kwargs": {"rtol": 1e-8, "atol": 1e-10}}
    t_ct_tight = best_time(lambda: ct.input_output_response(loop, T, 1.0, **kw), repeat=1)
    rows.append(
        Row(
            "simulate vs input_output_response (rtol 1e-8)",
            t_ours,
            t_ct_tight,
            "python-control RK45 at our tolerances",
        )
    )

    # 2. against a monolithic numpy right-hand side in solve_ivp (LSODA)
    rhs = numpy_closed_loop_rhs()
    sol = solve_ivp(rhs, (0, 5), np.zeros(9), t_eval=T, method="LSODA", rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(sol.y[:6], ref.states[:6], atol=1e-4)  # the same loop
    t_np = best_time(
        lambda: solve_ivp(
            rhs, (0, 5), np.zeros(9), t_eval=T, method="LSODA", rtol=1e-8, atol=1e-10
        ),
        repeat=3,
    )
    rows.append(
        Row(
            "simulate vs numpy RHS in solve_ivp",
            t_ours,
            t_np,
            "scipy LSODA, same tolerances",
            target=">= 5x",
        )
    )

    # fuzzy PD in the same loop: the FIS compiles into the closed loop
    fuzzy_loop = controlarm.closed_loop(
        controlarm.planar_arm(), controlarm.fuzzy_pd(**controlarm.PAPER_GAINS["fuzzy_pd"])
    )
    pd_loop = controlarm.closed_loop(
        controlarm.planar_arm(), controlarm.pd(**controlarm.PAPER_GAINS["pd"])
    )
    controlarm.simulate(fuzzy_loop, T, 1.0)
    controlarm.simulate(pd_loop, T, 1.0)
    t_fuzzy = best_time(lambda: controlarm.simulate(fuzzy_loop, T, 1.0), repeat=9)
    t_pd = best_time(lambda: controlarm.simulate(pd_loop, T, 1.0), repeat=9)
    rows.append(
        Row(
            "simulate with fuzzy_pd vs with pd",
            t_fuzzy,
            t_pd,
            "the same run with pd",
            target=">= 0.5x (at most twice the cost)",
        )
    )

    # 3. batches of simulations with different gains
    rng = np.random.default_rng(0)
    params = [
        {
            "pid.kp": np.array(GAINS["kp"]) * rng.uniform(0.5, 1.5, 3),
            "pid.kd": np.array(GAINS["kd"]) * rng.uniform(0.5, 1.5, 3),
        }
        for _ in range(batch)
    ]
    cores = os.cpu_count() or 1
    # baseline: the same simulations as single simulate() calls, one after another
    t1 = time.perf_counter()
    for p in params:
        controlarm.simulate(loop, T, 1.0, params=p, rtol=1e-6, atol=1e-8)
    t_loop = time.perf_counter() - t1
    for workers in (1, cores):
        controlarm.simulate_batch(loop, T, 1.0, params=params[:8], workers=workers)  # warm-up
        t0 = time.perf_counter()
        res = controlarm.simulate_batch(loop, T, 1.0, params=params, workers=workers)
        dt = time.perf_counter() - t0
        assert res.outputs.shape == (batch, 9, 5001)
        rows.append(
            Row(
                f"batch of {batch}, {workers} worker(s): {batch / dt:.0f} sims/s",
                dt,
                t_loop,
                f"the same {batch} simulate() calls in a loop ({batch / t_loop:.0f} sims/s)",
                target=">= 1000 sims/s" if workers == cores else "",
            )
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    args = parser.parse_args(argv)
    print_table("Closed-loop simulation, 3-link arm + PID, 5 s on a 1 ms grid", run(args.batch))
    return 0


if __name__ == "__main__":
    sys.exit(main())
