"""The diagram compiler: one SymbolicBlock per diagram, cached while the diagram holds."""

from __future__ import annotations

import gc
import weakref

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS
from controlarm.blocks import _compile


def test_compile_cache_returns_the_same_block_and_rebuilds_on_change(paper_arm):
    loop = controlarm.closed_loop(paper_arm, controlarm.pd(**PAPER_GAINS["pd"]))
    attrs = set(vars(loop))
    blk = controlarm.compile_system(loop)
    # the very same object while nothing changed (downstream lru_caches key on it)
    assert controlarm.compile_system(loop) is blk
    controlarm.simulate(loop, np.linspace(0, 0.1, 11), 1.0)
    assert controlarm.compile_system(loop) is blk
    # nothing was written onto the python-control system
    assert set(vars(loop)) == attrs
    # a changed diagram is compiled again: swap the q[0] and q[1] outputs
    x0 = np.r_[0.1, -0.2, 0.3, 0.0, 0.0, 0.0]
    r = np.zeros(3)
    before = np.array(blk.out(0, x0, r, blk.param_vector())).ravel()
    loop.output_map = loop.output_map[[1, 0, *range(2, loop.noutputs)]]
    changed = controlarm.compile_system(loop)
    assert changed is not blk
    after = np.array(changed.out(0, x0, r, changed.param_vector())).ravel()
    assert_allclose(after[[1, 0, *range(2, loop.noutputs)]], before, rtol=1e-14)
    assert controlarm.compile_system(loop) is changed


def test_compile_cache_does_not_keep_a_dropped_diagram_alive(paper_arm):

    loop = controlarm.closed_loop(paper_arm, controlarm.pd(**PAPER_GAINS["pd"]))
    blk = controlarm.compile_system(loop)
    ref = weakref.ref(loop)
    assert loop in _compile._COMPILED
    gc.collect()  # diagrams dropped by earlier tests (python-control systems are cyclic)
    entries = len(_compile._COMPILED)
    del loop
    gc.collect()
    assert ref() is None
    assert len(_compile._COMPILED) == entries - 1
    assert blk.outputs[-1] == "tau[2]"  # the block itself lives on while referenced


def _lag(name, a=-1.0):
    return ct.ss([[a]], [[1.0]], [[1.0]], [[0.0]], inputs=["u"], outputs=["y"], name=name)


def test_a_nested_diagram_of_statespace_blocks_compiles_to_its_equations():
    inner = ct.interconnect(
        [_lag("a", -1.0), _lag("b", -3.0)],
        connections=[["b.u", "a.y"]],
        inplist=["a.u"],
        outlist=["b.y"],
        inputs=["u"],
        outputs=["y"],
        name="inner",
    )
    outer = ct.interconnect(
        [inner, _lag("c", -2.0)],
        connections=[["c.u", "inner.y"]],
        inplist=["inner.u"],
        outlist=["c.y"],
        inputs=["u"],
        outputs=["y"],
        name="outer",
    )
    block = controlarm.compile_system(outer)
    assert block.nstates == 3
    x = np.array([0.5, -1.0, 2.0])
    xdot = np.array(block.update(0.0, x, [1.5], [])).ravel()
    # a' = -a + u, b' = -3 b + a, c' = -2 c + b
    assert_allclose(xdot, [-0.5 + 1.5, 3.0 + 0.5, -4.0 - 1.0], rtol=1e-15)
    assert_allclose(np.array(block.out(0.0, x, [1.5], [])).ravel(), [2.0], rtol=1e-15)


def test_a_discrete_time_block_is_refused():
    discrete = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.01, name="d")
    with pytest.raises(TypeError, match="discrete-time"):
        _compile.compile_system(discrete)
