"""Benchmark: the first ``simulate`` of a 6- and a 7-joint PID loop from an empty code cache.

Each figure comes from a fresh process whose ``HOME`` is an empty directory
(the code cache lives under ``~/.cache/controlarm``), measured in one run:

1. the first ``controlarm.simulate`` (2 s step, CVODES): the virtual machine
   while the loop's library builds in the background, against the same call
   with ``codegen=True``, which compiles first (the behaviour before);
2. the warm call once the background build has finished, against the warm
   call with ``codegen=True`` (compiled first), interleaved in that process
   (target: the same speed), and the largest
   difference between the first (virtual machine) and the warm (compiled)
   response (the same to the bit);
3. the C an RK4 run at 100 substeps per interval generates, against the steps
   unrolled as before.

Run: ``python benchmarks/bench_first_simulate.py [URDF ...]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import casadi as ca

import controlarm
from controlarm.arm import sample_urdf
from controlarm.blocks import _codegen, compile_system
from controlarm.simulation import _integrators

try:
    from ._harness import Row, print_table
except ImportError:  # run as a script
    from _harness import Row, print_table

COLD = textwrap.dedent(
    """
    import json, sys, time, warnings
    import numpy as np
    import controlarm
    from controlarm.blocks import compile_system
    from controlarm.simulation import _integrators
    warnings.simplefilter("ignore")
    path, tip, codegen = sys.argv[1], sys.argv[2] or None, sys.argv[3] == "1"
    arm = controlarm.urdf_arm(path, tip_link=tip)
    n = arm.n_links
    loop = controlarm.closed_loop(arm, controlarm.pid([400.0] * n, [100.0] * n, [40.0] * n,
                                                      arm=arm))
    T = np.linspace(0, 2, 2001)
    ref = 0.3 * np.ones(n)
    kw = {"codegen": True} if codegen else {}
    t0 = time.perf_counter()
    first = controlarm.simulate(loop, T, ref, **kw)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    block = compile_system(loop)
    built = _integrators.ode_lazy(block).wait(900) and _integrators.output_lazy(block).wait(900)
    t_build = time.perf_counter() - t0
    warm, eager = [], []
    for _ in range(6):  # interleaved: the machine's load alike for both
        t0 = time.perf_counter()
        last = controlarm.simulate(loop, T, ref, **kw)
        warm.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        controlarm.simulate(loop, T, ref, codegen=True)
        eager.append(time.perf_counter() - t0)
    diff = float(np.max(np.abs(last.outputs - first.outputs)))
    print(json.dumps({"first": t_first, "build": t_build, "warm": min(warm[1:]),
                      "eager": min(eager[1:]), "diff": diff, "built": bool(built)}))
    """
)


def _cold(path: Path, tip: str | None, codegen: bool) -> dict:
    """One fresh process with an empty HOME: its first and warm simulate."""
    with tempfile.TemporaryDirectory() as home:
        env = {**os.environ, "HOME": home, "OPENBLAS_NUM_THREADS": "1"}
        out = subprocess.run(
            [sys.executable, "-c", COLD, str(path), tip or "", "1" if codegen else "0"],
            capture_output=True,
            text=True,
            check=True,
            env=env,
        )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _rk4_source(path: Path, tip: str | None, substeps: int) -> tuple[int, int]:
    """Bytes of C of one RK4 interval at ``substeps``: now, and with the steps unrolled."""
    arm = controlarm.urdf_arm(path, tip_link=tip)
    n = arm.n_links
    loop = controlarm.closed_loop(arm, controlarm.pid([400.0] * n, [100.0] * n, [40.0] * n))
    block = compile_system(loop)
    now = len(_codegen._source_of([_integrators._rk4_symbolic(block, substeps)]))
    step = _integrators.rk4_step(block)
    nx, nu = block.nstates, block.ninputs
    x, u0, u1 = ca.SX.sym("x", nx), ca.SX.sym("u0", nu), ca.SX.sym("u1", nu)
    t, h, p = ca.SX.sym("t"), ca.SX.sym("h"), ca.SX.sym("p", block.nparams)
    xk, k = x, substeps
    for j in range(k):  # as before: every step written out
        xk = step(
            xk, u0 + j / k * (u1 - u0), u0 + (j + 1) / k * (u1 - u0), t + j * h / k, h / k, p
        )
    unrolled = ca.Function("unrolled", [x, u0, u1, t, h, p], [xk])
    return now, len(_codegen._source_of([unrolled]))


def run(paths: list[tuple[str, Path, str | None]]) -> list[Row]:
    rows = []
    for label, path, tip in paths:
        lazy = _cold(path, tip, codegen=False)
        eager = _cold(path, tip, codegen=True)
        print(
            f"{label}: first simulate {lazy['first']:.2f} s (virtual machine; library built "
            f"{lazy['build']:.1f} s later in the background), {eager['first']:.2f} s compiling "
            f"first; warm {1e3 * lazy['warm']:.1f} ms against {1e3 * lazy['eager']:.1f} ms; "
            f"first against warm: max |dy| = {lazy['diff']:.1e}"
        )
        rows.append(
            Row(
                f"{label}: first simulate, empty cache",
                lazy["first"],
                eager["first"],
                "the same compiling first (codegen=True)",
                target="< 5 s",
            )
        )
        rows.append(
            Row(
                f"{label}: warm simulate after the background build",
                lazy["warm"],
                lazy["eager"],
                "the same compiled first (codegen=True)",
                target="1x",
            )
        )
        now, unrolled = _rk4_source(path, tip, 100)
        print(
            f"{label}: RK4 at 100 substeps, {now / 1e6:.2f} MB of C "
            f"({unrolled / 1e6:.1f} MB unrolled)"
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    paths = [("arm6", sample_urdf("arm6"), None), ("arm7", sample_urdf("arm7"), "hand")]
    paths += [(Path(a).stem, Path(a), None) for a in args]
    print_table("The first simulate from an empty code cache", run(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
