"""Benchmark: simulate_batch through a Dask scheduler against the local forked path.

The 3-link closed loop with a PID, unit steps, 5 s on a 1 ms grid (5001
points), each simulation with its own gains. In one run, on this machine:

1. 2,000 simulations through a ``distributed.LocalCluster`` (a scheduler and
   two worker processes on 127.0.0.1, one thread each) against the local
   forked path (``simulate_batch`` with all cores): the full responses (each
   one 9 x 5001 floats that travel back to the client), and with a
   worker-side ``summary`` (each joint's peak angle), the form a Monte Carlo
   study takes; the results are checked equal;
2. the throughput of a 100,000-arm Monte Carlo (masses, lengths and inertias
   varied by +-10 %, a summary per arm) through the cluster and locally
   (``--arms``, default 100000; 0 skips it).

Run: ``python benchmarks/bench_dask.py [--arms 100000]`` (needs ``controlarm[dask]``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import time
from pathlib import Path

import numpy as np

import controlarm

try:
    from ._harness import Row, print_table
except ImportError:  # run as a script
    from _harness import Row, print_table


def peak(resp):
    """Each joint's largest angle: what a Monte Carlo check keeps of a response."""
    return resp.outputs[:3].max(axis=1)


def _gains(B: int, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [
        {"pid.kp": rng.uniform(50, 150, 3), "pid.kd": rng.uniform(10, 60, 3)} for _ in range(B)
    ]


def _arms(B: int, seed: int = 1) -> list[dict]:
    rng = np.random.default_rng(seed)
    base = controlarm.ArmParams.paper()
    out = []
    for _ in range(B):
        arm = base.replace(
            masses=np.array(base.masses) * rng.uniform(0.9, 1.1, 3),
            lengths=np.array(base.lengths) * rng.uniform(0.9, 1.1, 3),
            inertias=np.array(base.inertias) * rng.uniform(0.9, 1.1, 3),
        )
        out.append({f"arm.{k}": v for k, v in arm.as_vectors().items()})
    return out


def _timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run(arms: int = 100_000) -> list[Row]:
    import distributed

    gains = controlarm.PAPER_GAINS["pid"]
    loop = controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**gains, tau_max=100.0))
    T = np.linspace(0.0, 5.0, 5001)
    params = _gains(2000)
    rows = []
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        # warm up: every worker compiles (or loads from the code cache) once
        controlarm.simulate_batch(loop, T, 1.0, params=params[:16])
        controlarm.simulate_batch(loop, T, 1.0, params=params[:512], executor=client, summary=peak)

        def best(fn, repeat=3):
            times = []
            for _ in range(repeat):
                t, out = _timed(fn)
                times.append(t)
            return min(times), out

        for label, kw in (("full responses", {}), ("summary per run", {"summary": peak})):
            t_local, local = best(
                lambda kw=kw: controlarm.simulate_batch(loop, T, 1.0, params=params, **kw)
            )
            t_dask, dask = best(
                lambda kw=kw: controlarm.simulate_batch(
                    loop, T, 1.0, params=params, executor=client, **kw
                )
            )
            if "summary" in kw:
                same = all(
                    np.array_equal(a, b)
                    for a, b in zip(dask.summaries, local.summaries, strict=True)
                )
            else:
                same = np.array_equal(dask.outputs, local.outputs)
            print(
                f"  2000 sims, {label}: local {2000 / t_local:.0f}/s, Dask {2000 / t_dask:.0f}/s "
                f"= {t_local / t_dask:.0%} of local; results {'identical' if same else 'DIFFER'}"
            )
            # ours is the Dask path here, the baseline the local forked one: ratio = share
            rows.append(
                Row(
                    f"2000 x 5 s, {label}, Dask",
                    t_dask,
                    t_local,
                    "local forked path",
                    target=">= 0.8x",
                )
            )
        if arms:
            mc = _arms(arms)
            t_dask, d = _timed(
                lambda: controlarm.simulate_batch(
                    loop, T, 1.0, params=mc, executor=client, summary=peak, errors="mask"
                )
            )
            t_local, _ = _timed(
                lambda: controlarm.simulate_batch(
                    loop, T, 1.0, params=mc, summary=peak, errors="mask"
                )
            )
            ok = int((~d.failed).sum())
            print(
                f"  {arms} arms (+-10 %), summary per arm: Dask {arms / t_dask:.0f} arms/s "
                f"({t_dask:.1f} s), local {arms / t_local:.0f} arms/s ({t_local:.1f} s); "
                f"{ok} simulated, {arms - ok} failed"
            )
            rows.append(
                Row(f"{arms} arms Monte Carlo, Dask", t_dask, t_local, "local forked path")
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=100_000)
    parser.add_argument("--out", metavar="FILE", help="also write the output to FILE")
    args = parser.parse_args(argv)
    buf = io.StringIO()
    with contextlib.redirect_stdout(_Tee(buf)):
        print_table("simulate_batch on a Dask LocalCluster (2 workers, 127.0.0.1)", run(args.arms))
    if args.out:
        out = Path(args.out)
        tmp = out.with_name(f".{out.name}.tmp")
        tmp.write_text(buf.getvalue())
        os.replace(tmp, out)
    return 0


class _Tee(io.TextIOBase):
    def __init__(self, buf: io.StringIO):
        self.buf = buf

    def write(self, s: str) -> int:
        sys.__stdout__.write(s)
        self.buf.write(s)
        return len(s)


if __name__ == "__main__":
    sys.exit(main())
