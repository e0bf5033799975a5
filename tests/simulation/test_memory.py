"""Memory does not grow with each new time grid: nothing compiled or kept per grid length."""

from __future__ import annotations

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
