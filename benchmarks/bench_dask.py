"""Benchmark: simulate_batch through a Dask scheduler against the local forked path.

The 3-link closed loop with a PID, unit steps, 5 s on a 1 ms grid (5001
points), each simulation with its own gains. In one run, on this machine:

1. 2,000 simulations through a ``distributed.LocalCluster`` (a scheduler and
   two worker processes on 127.0.0.1, one thread each) against the local
   forked path (``simulate_batch`` with all cores): the full responses (each
   one 9 x 5001 floats that travel back to the client), and with a
   worker-side ``summary`` (each joint's peak angle), the form a Monte Carlo
   study takes. The four runs are interleaved and repeated (``--repeat``), so
   that load from other jobs falls on both paths alike; the results are
   checked equal. Reported: the best time of each (the throughput), the
   median of the ratios within one round, and the CPU time of every process
   involved (the client with its scheduler and nannies, the workers, the
   forked children), which other jobs disturb less than wall time;
2. what moving the full responses costs at the least: the bytes per
   simulation, and raw loopback TCP (no Dask, no Python objects) sending
   those bytes in the tasks' messages into fresh buffers copied into one
   output array, as the client must. Its CPU time, less what the local path
   spends writing its own output into shared memory, added to the local
   path's CPU time bounds the share of the local throughput that any
   loopback cluster can reach on two cores; a second bound adds Dask's own
   cost, as the summary rounds measure it;
3. the throughput of a 100,000-arm Monte Carlo (masses, lengths and inertias
   varied by +-10 %, a summary per arm) through the cluster and locally
   (``--arms``, default 100000; 0 skips it).

Run: ``python benchmarks/bench_dask.py [--arms 100000] [--repeat 5]`` (needs
``controlarm[dask]`` and psutil, which distributed brings).

Last measured 2026-12-16 06:28 UTC, the machine shared with other jobs (load
average 1.9 to 3.0 on its 2 cores): full responses, Dask 788/s against 967/s
locally, 81 % (median of the rounds 80 %; CPU 5.73 against 4.32 s); with a
summary 952/s against 876/s; the floor from raw loopback TCP 93 %, 87 % with
Dask's own cost; 100,000 arms 1017/s on the cluster, 719/s locally (one run
each, the load rising). The whole output is on docs/distributed.rst.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import os
import socket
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


class _Clock:
    """Wall time and the CPU time of this process, its reaped children and ``others``."""

    def __init__(self, others):
        import psutil  # distributed depends on it

        self.procs = [psutil.Process()] + [psutil.Process(p) for p in others]

    def _cpu(self) -> float:
        total = 0.0
        for k, p in enumerate(self.procs):
            c = p.cpu_times()
            total += c.user + c.system
            if k == 0:
                total += c.children_user + c.children_system
        return total

    def __call__(self, fn):
        c0, t0 = self._cpu(), time.perf_counter()
        out = fn()
        return time.perf_counter() - t0, self._cpu() - c0, out


def _same(a, b, summary: bool) -> bool:
    if summary:
        return all(np.array_equal(x, y) for x, y in zip(a.summaries, b.summaries, strict=True))
    return np.array_equal(a.outputs, b.outputs) and a.outputs.shape == b.outputs.shape


def _loopback(total: int, message: int) -> tuple[float, float, float]:
    """Raw TCP on 127.0.0.1, no Dask: ``total`` bytes in messages of ``message`` bytes
    from a forked sender; the receiver reads each into a fresh buffer and copies it
    into one output array in anonymous memory (as the client of a cluster must).
    Returns the wall time, the receiver's and the sender's CPU time."""
    import resource

    from controlarm.simulation._parallel import private_array

    def cpu(who):
        r = resource.getrusage(who)
        return r.ru_utime + r.ru_stime

    n = total // message
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    kids0 = cpu(resource.RUSAGE_CHILDREN)
    pid = os.fork()
    if pid == 0:  # the sender: one block of results, sent n times
        try:
            s = socket.create_connection(srv.getsockname())
            block = np.ones(message // 8).data.cast("B")
            for _ in range(n):
                s.sendall(block)
            s.close()
        finally:
            os._exit(0)
    conn, _ = srv.accept()
    t0, c0 = time.perf_counter(), cpu(resource.RUSAGE_SELF)
    out = private_array((n * message // 8,))  # the output simulate_batch fills
    for k in range(n):
        buf = np.empty(message, dtype="u1")
        view, got = memoryview(buf), 0
        while got < message:
            got += conn.recv_into(view[got:], message - got)
        out[k * (message // 8) : (k + 1) * (message // 8)] = buf.view(float)
    wall, recv_cpu = time.perf_counter() - t0, cpu(resource.RUSAGE_SELF) - c0
    os.waitpid(pid, 0)
    conn.close()
    srv.close()
    return wall, recv_cpu, cpu(resource.RUSAGE_CHILDREN) - kids0


def _shared_fill(n: int, piece: int) -> float:
    """CPU time to write ``n`` floats into fresh shared memory, ``piece`` at a time, as
    the local forked path writes its output."""
    from controlarm.simulation._parallel import shared_array

    src = np.ones(piece)
    c0 = time.process_time()
    out = shared_array((n,))
    for k in range(0, n, piece):
        out[k : k + piece] = src[: n - k]
    return time.process_time() - c0


def run(arms: int = 100_000, repeat: int = 5) -> list[Row]:
    import distributed

    from controlarm.simulation import STACK
    from controlarm.simulation._batch import RESULT_BYTES

    gains = controlarm.PAPER_GAINS["pid"]
    loop = controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**gains, tau_max=100.0))
    T = np.linspace(0.0, 5.0, 5001)
    B = 2000
    params = _gains(B)
    rows = []
    print(
        f"Measured {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, load average "
        f"{os.getloadavg()[0]:.1f} at the start (the machine is shared with other jobs)"
    )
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
        clock = _Clock(client.run(os.getpid).values())
        # warm up: every worker compiles (or loads from the code cache) once
        controlarm.simulate_batch(loop, T, 1.0, params=params[:16])
        controlarm.simulate_batch(loop, T, 1.0, params=params[:512], executor=client, summary=peak)
        kinds = (("full responses", {}), ("summary per run", {"summary": peak}))
        runs = {(k, w): [] for k, _ in kinds for w in ("local", "dask")}
        same = True
        loads = []
        for _ in range(repeat):
            for label, kw in kinds:
                t, c, local = clock(
                    lambda kw=kw: controlarm.simulate_batch(loop, T, 1.0, params=params, **kw)
                )
                runs[label, "local"].append((t, c))
                t, c, dask = clock(
                    lambda kw=kw: controlarm.simulate_batch(
                        loop, T, 1.0, params=params, executor=client, **kw
                    )
                )
                runs[label, "dask"].append((t, c))
                same &= _same(dask, local, "summary" in kw)
                del local, dask
                loads.append(os.getloadavg()[0])
        print(
            f"2000 sims, {repeat} interleaved rounds, load average {min(loads):.1f} to "
            f"{max(loads):.1f} during them; results {'identical' if same else 'DIFFER'}:"
        )
        for label, _ in kinds:
            lt, lc = zip(*runs[label, "local"], strict=True)
            dt, dc = zip(*runs[label, "dask"], strict=True)
            paired = sorted(a / b for a, b in zip(lt, dt, strict=True))
            print(
                f"  {label}: best local {B / min(lt):.0f}/s, Dask {B / min(dt):.0f}/s "
                f"= {min(lt) / min(dt):.0%} of local (median of the rounds' ratios "
                f"{np.median(paired):.0%}, range {paired[0]:.0%} to {paired[-1]:.0%}); "
                f"CPU s (median) local {np.median(lc):.2f}, Dask {np.median(dc):.2f} "
                f"= {np.median(lc) / np.median(dc):.0%}"
            )
            # ours is the Dask path here, the baseline the local forked one: ratio = share
            rows.append(
                Row(
                    f"2000 x 5 s, {label}, Dask",
                    min(dt),
                    min(lt),
                    "local forked path",
                    target=">= 0.8x",
                )
            )
        # the least that moving the full responses costs: raw loopback TCP, no Dask
        per_sim = loop.noutputs * T.size * 8
        message = (RESULT_BYTES // (STACK * per_sim)) * STACK * per_sim
        wall, rc, sc = min((_loopback(B * per_sim, message) for _ in range(3)), key=sum)
        own = min(_shared_fill(B * per_sim // 8, message // 8) for _ in range(3))
        med = {key: np.median([c for _, c in v]) for key, v in runs.items()}
        lc = med["full responses", "local"]
        fixed = med["summary per run", "dask"] - med["summary per run", "local"]
        least = rc + sc - own  # the local path writes its output too, into shared memory
        print(
            f"Moving the full responses: {per_sim} bytes a simulation, {B * per_sim / 1e6:.0f} MB "
            f"for 2000. Raw loopback TCP (no Dask, {message / 1e6:.0f} MB messages into fresh "
            f"buffers, copied into one array): {B * per_sim / wall / 1e9:.2f} GB/s, CPU "
            f"{rc:.2f} s receiving + {sc:.2f} s sending, less the {own:.2f} s the local path "
            f"spends writing its shared output: {least:.2f} CPU s more than the local "
            f"path's {lc:.2f}, so at most {lc / (lc + least):.0%} of its throughput on two "
            f"cores for any loopback cluster; with Dask's own cost as the summary rounds "
            f"measure it ({fixed:.2f} CPU s), at most {lc / (lc + least + max(fixed, 0)):.0%}."
        )
        if arms:
            mc = _arms(arms)
            t_dask, c_dask, d = clock(
                lambda: controlarm.simulate_batch(
                    loop, T, 1.0, params=mc, executor=client, summary=peak, errors="mask"
                )
            )
            t_local, c_local, _ = clock(
                lambda: controlarm.simulate_batch(
                    loop, T, 1.0, params=mc, summary=peak, errors="mask"
                )
            )
            ok = int((~d.failed).sum())
            print(
                f"{arms} arms (+-10 %), summary per arm: Dask {arms / t_dask:.0f} arms/s "
                f"({t_dask:.1f} s, {c_dask:.0f} CPU s), local {arms / t_local:.0f} arms/s "
                f"({t_local:.1f} s, {c_local:.0f} CPU s); {ok} simulated, {arms - ok} failed; "
                f"load average {os.getloadavg()[0]:.1f} at the end"
            )
            rows.append(
                Row(f"{arms} arms Monte Carlo, Dask", t_dask, t_local, "local forked path")
            )
    print()
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=5, help="interleaved rounds (default 5)")
    parser.add_argument("--out", metavar="FILE", help="also write the output to FILE")
    args = parser.parse_args(argv)
    buf = io.StringIO()
    with contextlib.redirect_stdout(_Tee(buf)):
        print_table(
            "simulate_batch on a Dask LocalCluster (2 workers, 127.0.0.1)",
            run(args.arms, args.repeat),
        )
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
