"""Memory does not grow with each new time grid: nothing compiled or kept per grid length;
nor with repeated runs on one grid, whose resident memory stays a small multiple of the result."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS
from controlarm.blocks import _codegen
from controlarm.simulation import _integrators


def _loop():
    return controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"]))


@pytest.mark.skipif(_codegen.find_compiler() is None, reason="needs a C compiler")
def test_grids_of_new_lengths_compile_nothing_new(tmp_path, monkeypatch):
    monkeypatch.setattr(_codegen, "CACHE_DIR", tmp_path)
    loop = _loop()
    controlarm.simulate(loop, np.linspace(0, 1, 101), 1.0)
    libs = sorted(p.name for p in tmp_path.glob("*.so"))
    for N in (5001, 9000, 37):
        r = controlarm.simulate(loop, np.linspace(0, 2, N), 1.0)
        assert r.outputs.shape == (9, N)
    # before: one compiled output map per grid length (2 MB of C for 100,000 points)
    assert sorted(p.name for p in tmp_path.glob("*.so")) == libs


@pytest.mark.parametrize("N", [1000, 64, 63, 2])
def test_outputs_in_chunks_equal_the_whole_grid(monkeypatch, N):
    T = np.linspace(0, 2, N)
    U = np.vstack([np.sin(3 * T), np.cos(T), 0.5 + 0 * T])
    whole = controlarm.simulate(_loop(), T, U, rtol=1e-10, atol=1e-12)
    monkeypatch.setattr(_integrators, "OUTPUT_CHUNK", 128)  # a fresh loop: maps of 64, 128
    chunked = controlarm.simulate(_loop(), T, U, rtol=1e-10, atol=1e-12)
    assert_allclose(chunked.states, whole.states, rtol=0, atol=0)
    assert_allclose(chunked.outputs, whole.outputs, rtol=1e-14, atol=1e-14)
    # the outputs are the block's output function at each point
    fn = controlarm.blocks.compile_system(_loop()).out
    p = controlarm.blocks.compile_system(_loop()).param_vector()
    k = N // 2
    y = np.array(fn(T[k], whole.states[:, k], U[:, k], p)).ravel()
    assert_allclose(whole.outputs[:, k], y, rtol=1e-12, atol=1e-12)


def test_integrators_kept_between_calls_are_bounded_by_grid_memory(monkeypatch):
    loop = _loop()
    _integrators.cvodes_integrator.cache_clear()
    # an integrator of N points with constant inputs keeps about N x (2 + 9 states) x 8 bytes
    monkeypatch.setattr(_integrators, "INTEGRATOR_CACHE_BYTES", 8 * 11 * 15_000)
    for N in (10_000, 12_000, 14_000):
        controlarm.simulate(loop, np.linspace(0, 1, N), 1.0)
    assert _integrators.cvodes_integrator.cache_len() == 1  # the last grid's


# Five runs of the paper's PID loop on one grid in a fresh process: the resident
# memory before the first and after each run, the peak of each run (VmHWM reset
# before it; null where the kernel refuses), and the size of one result.
_REPEATED_RUNS = """
import json, sys
import numpy as np
import controlarm

def status(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    raise LookupError(field)

def reset_peak():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False

N, keep = int(sys.argv[1]), sys.argv[2] == "keep"
loop = controlarm.closed_loop(
    controlarm.planar_arm(), controlarm.pid(**controlarm.PAPER_GAINS["pid"])
)
controlarm.simulate(loop, np.linspace(0, 1, 101), [1, 1, 1])  # libraries built and loaded
T = np.linspace(0, 10, N)
rss, peak, size = [status("VmRSS")], [], 0
for _ in range(5):
    peaks = reset_peak()
    r = controlarm.simulate(loop, T, [1, 1, 1])
    peak.append(status("VmHWM") if peaks else None)
    rss.append(status("VmRSS"))
    size = sum(a.nbytes for a in (r.t, r.x, r.y, r.u))
    if not keep:
        del r
print(json.dumps({"rss": rss, "peak": peak, "size": size}))
"""


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)")
@pytest.mark.parametrize("result", ["keep", "del"])
def test_repeated_runs_on_one_grid_do_not_grow_memory(result):
    # the user keeps each result until the next one replaces it, or deletes it first
    out = subprocess.run(
        [sys.executable, "-c", _REPEATED_RUNS, "200001", result],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        cwd=Path(controlarm.__file__).parents[1],  # the same controlarm as this process
    )
    d = json.loads(out.stdout)
    rss, peak, size = d["rss"], d["peak"], d["size"]
    mb = [round(v / 2**20) for v in rss]
    for k in range(2, 6):
        assert rss[k] - rss[1] <= 2 * size, f"resident MB before and after each run: {mb}"
    # the first run keeps its result, its runner (about one result of buffers) and its
    # integrator (CasADi's patterns of the grid): nothing else of the grid's size
    assert rss[1] - rss[0] <= 4 * size, f"resident MB before and after each run: {mb}"
    if peak[0] is not None:
        rise = [p - r for p, r in zip(peak, rss, strict=False)]  # above the run's start
        msg = f"peak above the start of each run, MB: {[round(v / 2**20) for v in rise]}"
        assert rise[0] <= 4.5 * size, msg
        for k in range(1, 5):
            assert rise[k] <= rise[0], msg
