"""Benchmark: sampled-data controllers, exported as C and simulated in closed loop.

1. One call of the exported ``<prefix>_step`` (``controlarm.export_c``), timed in
   C by a driver compiled with it (a million calls, ``clock_gettime``), for the
   PID (with conditional anti-windup) and the paper's fuzzy PD, against one
   call of the same law as a CasADi ``Function`` from Python (target for the
   PID: under 1 us).
2. A 5 s sampled-data run at 1 kHz of the arm with a PID: ``controlarm.simulate``
   of ``closed_loop(arm, pid(..., dt=0.001))`` against what a python-control
   user writes, stepping ``control.input_output_response`` of the arm over one
   sample at a time with the torque held and the controller's update in
   between (target >= 50x). The baseline runs the first ``--baseline-samples``
   samples (default 500) and its time is scaled to the 5000 samples, to keep
   the run short; ``--baseline-samples 5000`` runs it whole.

Run: ``python benchmarks/bench_sampled.py``
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import control as ct
import numpy as np

import controlarm

try:
    from ._harness import Row, best_time, print_table
except ImportError:  # run as a script
    from _harness import Row, best_time, print_table

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "ctl.h"
int main(void) {
    double q_ref[CTL_N_LINKS], q[CTL_N_LINKS], qd[CTL_N_LINKS], tau[CTL_N_LINKS], sink = 0.0;
    struct timespec a, b;
    long k, calls = 1000000;
    int i, r;
    double best = 1e30;
    for (i = 0; i < CTL_N_LINKS; ++i) { q_ref[i] = 0.5; q[i] = 0.0; qd[i] = 0.0; }
    for (r = 0; r < 5; ++r) {
        ctl_reset();
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (k = 0; k < calls; ++k) {
            q[0] = 1e-7 * (double)(k % 1000);  /* inputs change: no call is folded away */
            ctl_step(q_ref, q, qd, tau);
            sink += tau[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        double t = ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / calls;
        if (t < best) best = t;
    }
    printf("%.6e %g\n", best, sink);
    return 0;
}
"""


def c_step_time(ctrl: controlarm.DiscreteController) -> float:
    """Seconds per call of the exported step, measured in C."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("bench_sampled: no C compiler")
    with tempfile.TemporaryDirectory() as tmp:
        controlarm.export_c(ctrl, tmp, prefix="ctl")
        Path(tmp, "main.c").write_text(DRIVER)
        exe = Path(tmp, "bench")
        cmd = [cc, "-std=c99", "-O2", "-I", tmp, str(Path(tmp, "ctl.c")), str(Path(tmp, "main.c"))]
        subprocess.run([*cmd, "-o", str(exe), "-lm"], check=True)
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return float(out.split()[0])


def casadi_step_time(ctrl: controlarm.DiscreteController) -> float:
    """Seconds per call of the same law as a CasADi Function called from Python."""
    step = ctrl.step_function
    x = np.zeros(ctrl.nstates)
    u = np.r_[np.full(3, 0.5), np.zeros(6)]
    p = ctrl.param_vector()
    return best_time(lambda: step(x, u, p), repeat=5, number=2000)


def stepped_baseline(arm, ctrl, q_ref: np.ndarray, samples: int) -> float:
    """Seconds for ``samples`` samples, stepping input_output_response of the arm."""
    import time

    dt = ctrl.dt
    x = np.zeros(arm.nstates)
    z = np.zeros(ctrl.nstates)
    p = ctrl.param_vector()
    step = ctrl.step_function
    t0 = time.perf_counter()
    for _ in range(samples):
        u = np.concatenate([q_ref, x[:3], x[3:]])
        z_next, tau = step(z, u, p)
        z = np.asarray(z_next).ravel()
        tau = np.asarray(tau).ravel()
        resp = ct.input_output_response(arm, [0.0, dt], np.repeat(tau[:, None], 2, axis=1), x)
        x = resp.states[:, -1]
    return time.perf_counter() - t0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-samples", type=int, default=500)
    args = parser.parse_args(argv)
    pid = controlarm.pid(
        [150.0, 120.0, 80.0], [80.0, 60.0, 40.0], [40.0, 15.0, 10.0],
        tau_max=40.0, anti_windup="conditional", dt=0.001,
    )  # fmt: skip
    flc = controlarm.fuzzy_pd(**controlarm.PAPER_GAINS["fuzzy_pd"], dt=0.001)
    rows = [
        Row("exported PID step (C, per call)", c_step_time(pid), casadi_step_time(pid),
            "the same law, CasADi Function from Python", target="< 1 us"),
        Row("exported fuzzy PD step (C, per call)", c_step_time(flc), casadi_step_time(flc),
            "the same law, CasADi Function from Python"),
    ]  # fmt: skip
    arm = controlarm.planar_arm()
    loop = controlarm.closed_loop(arm, pid)
    T = 0.001 * np.arange(5001)
    q_ref = np.array([0.5, -0.4, 0.3])
    controlarm.simulate(loop, T, q_ref, method="rk4")  # compile once, outside the timing
    controlarm.simulate(loop, T, q_ref)
    ours_rk4 = best_time(lambda: controlarm.simulate(loop, T, q_ref, method="rk4"), repeat=3)
    ours_cv = best_time(lambda: controlarm.simulate(loop, T, q_ref), repeat=3)
    n = max(1, min(args.baseline_samples, 5000))
    base = stepped_baseline(arm, pid, q_ref, n) * 5000 / n
    name = "input_output_response stepped per sample" + (
        "" if n == 5000 else f" ({n} of 5000, scaled)"
    )
    rows += [
        Row("5 s at 1 kHz, PID loop, simulate rk4", ours_rk4, base, name, target=">= 50x"),
        Row("5 s at 1 kHz, PID loop, simulate cvodes", ours_cv, base, name, target=">= 50x"),
    ]
    print_table("Sampled-data control (benchmarks/bench_sampled.py)", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
