"""The first simulation does not wait for gcc: the virtual machine runs while the library
builds in the background, with the same results to the bit; a killed build leaves the
cache entry complete or absent; RK4's code does not grow with its substeps."""

from __future__ import annotations

import os
import signal
import time

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.blocks import _background, _codegen, compile_system
from controlarm.simulation import CVODES, RK4, _integrators
from controlarm.simulation._runner import RUNNERS

pytestmark = pytest.mark.skipif(_codegen.find_compiler() is None, reason="needs a C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(_codegen, "CACHE_DIR", tmp_path / "cache")
    monkeypatch.setattr(_codegen, "_loaded", {})
    monkeypatch.setattr(_background, "LAZY_LIMIT", 0)  # every library in the background
    return tmp_path / "cache"


def _loop():  # a small loop: its libraries build in a moment
    arm = controlarm.planar_arm(
        ArmParams(masses=[1.0, 0.5], lengths=[0.5, 0.4], inertias=[0.05] * 2)
    )
    return controlarm.closed_loop(arm, controlarm.pid([40.0, 20.0], [5.0, 2.0], [8.0, 4.0]))


def test_the_first_run_on_the_virtual_machine_equals_the_compiled_run(cache):
    loop = _loop()
    block = compile_system(loop)
    T = np.linspace(0, 1.0, 501)
    U = np.vstack([0.5 + 0 * T, np.sin(2 * T)])
    methods = {"cvodes": CVODES(), "rk4": RK4(4)}
    first = {k: controlarm.simulate(loop, T, U, method=m) for k, m in methods.items()}
    libs = [_integrators.ode_lazy(block), _integrators.rk4_lazy(block, 4)]
    libs.append(_integrators.output_lazy(block))
    assert all(lib.library is not None and not lib.compiled for lib in libs[:2])
    assert all(lib.wait(120) for lib in libs), "the background builds did not finish"
    assert all("External" in str(lib.functions()[0]) for lib in libs)
    ref = controlarm.simulate(loop, T, U, rtol=1e-11, atol=1e-12, codegen=False)
    for key, method in methods.items():
        again = controlarm.simulate(loop, T, U, method=method)  # the runner rebuilt, compiled
        runner = RUNNERS.get(block, T, method, None, False, lazy=True)
        assert not runner.outdated
        assert not runner._pending
        # CVODES takes the same steps on both (the twin's Jacobian is the library's)
        assert_allclose(again.states, first[key].states, rtol=1e-12, atol=1e-12)
        assert_allclose(again.outputs, first[key].outputs, rtol=1e-12, atol=1e-12)
        # and both are the loop: against CVODES at tight tolerances
        tol = 1e-6 if key == "cvodes" else 1e-5  # the default tolerances; RK4 at 0.5 ms
        assert_allclose(first[key].states, ref.states, atol=tol)


def _builder_pid(lock, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            text = lock.read_text().strip()
            if text:
                return int(text)
        except OSError:
            pass
        time.sleep(0.005)
    pytest.fail("no builder took the lock")


def _fn(name, size=60):
    x = ca.SX.sym("x", 3)
    y = x
    for k in range(size):  # enough C for gcc to take a moment
        y = ca.sin(y + k) * ca.cos(y[::-1]) + 0.5 * y
    return ca.Function(name, [x], [y])


def test_a_killed_build_leaves_the_entry_absent_and_one_build_at_a_time_completes_it(cache):
    fn = _fn("killed")
    lazy = _background.compile_lazily([fn], name="")
    lib = lazy.library
    lock = lib.with_name(lib.name + ".lock")
    os.kill(_builder_pid(lock), signal.SIGKILL)
    time.sleep(0.3)  # a complete pair, or nothing that loads: never a half
    assert _codegen._valid(lib) == (lib.exists() and lib.with_suffix(".sha256").exists())
    if not _codegen._valid(lib):
        assert not lazy.compiled
        assert lazy.functions()[0] is fn  # the virtual machine meanwhile
    # a new process: the dead builder's lock is taken over, the entry built whole
    _background._spawned.discard(str(lib))
    later = _background.compile_lazily([fn], name="")
    _background._spawned.discard(str(lib))  # and a third while it builds: it gives way
    _background.compile_lazily([fn], name="")
    assert later.wait(120)
    assert _codegen._valid(lib)
    x = np.array([0.1, -0.2, 0.3])
    assert_allclose(np.array(later.functions()[0](x)), np.array(fn(x)), rtol=1e-15, atol=0)
    end = time.monotonic() + 30
    while (len(list(cache.glob("build-*"))) > 1 or lock.exists()) and time.monotonic() < end:
        time.sleep(0.01)
    assert not lock.exists()
    # the killed builder's scratch directory stays until the cache is tidied; no other
    assert len(list(cache.glob("build-*"))) <= 1


def test_rk4_code_does_not_grow_with_the_substeps_and_is_the_unrolled_step():
    block = compile_system(_loop())
    sizes = {
        k: len(_codegen._source_of([_integrators._rk4_symbolic(block, k)])) for k in (2, 1000)
    }
    # CasADi nests the accumulated calls in chunks: the C grows like log(substeps)
    assert sizes[1000] < 2.5 * sizes[2]  # before: the steps unrolled, 500 times the C
    # the reference: the steps unrolled, as before
    step = _integrators.rk4_step(block)
    nx, nu = block.nstates, block.ninputs
    args = [ca.SX.sym(s, n) for s, n in (("x", nx), ("u0", nu), ("u1", nu), ("t", 1), ("h", 1))]
    p = ca.SX.sym("p", block.nparams)
    x, u0, u1, t, h = args
    k, xk = 7, x
    for j in range(k):
        xk = step(
            xk, u0 + j / k * (u1 - u0), u0 + (j + 1) / k * (u1 - u0), t + j * h / k, h / k, p
        )
    unrolled = ca.Function("unrolled", [*args, p], [xk])
    rng = np.random.default_rng(3)
    vals = [rng.normal(size=nx), rng.normal(size=nu), rng.normal(size=nu), 0.3, 0.01]
    pv = block.param_vector()
    ours = np.array(_integrators._rk4_symbolic(block, k)(*vals, pv))
    assert_allclose(ours, np.array(unrolled(*vals, pv)), rtol=1e-14, atol=1e-14)


def test_the_sampled_loops_held_rk4_does_not_grow_and_is_the_unrolled_step():
    from controlarm.simulation import _sensors

    arm = _loop().syslist[0].block  # the arm alone, torque held between samples
    sizes = [len(_codegen._source_of([_sensors._span_rk4(arm, k, False)])) for k in (2, 1000)]
    assert sizes[1] < 2.5 * sizes[0]
    x, tau = ca.SX.sym("x", arm.nstates), ca.SX.sym("tau", arm.ninputs)
    p, span = ca.SX.sym("p", arm.nparams), ca.SX.sym("h")
    k, xk, h = 5, x, span / 5
    for j in range(k):  # the reference: the steps written out, as before
        tj = j * h
        k1 = arm.update(tj, xk, tau, p)
        k2 = arm.update(tj + h / 2, xk + h / 2 * k1, tau, p)
        k3 = arm.update(tj + h / 2, xk + h / 2 * k2, tau, p)
        k4 = arm.update(tj + h, xk + h * k3, tau, p)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    unrolled = ca.Function("unrolled", [x, tau, p, span], [xk])
    rng = np.random.default_rng(8)
    vals = [rng.normal(size=arm.nstates), 5 * rng.normal(size=arm.ninputs), arm.param_vector()]
    ours = np.array(_sensors.arm_span(arm, RK4(k), False)(*vals, 0.004))
    assert_allclose(ours, np.array(unrolled(*vals, 0.004)), rtol=1e-14, atol=1e-14)


def test_a_failed_background_build_is_raised_by_the_next_process(cache, monkeypatch):
    monkeypatch.setattr(_codegen, "find_compiler", lambda: "/bin/false")  # every build fails
    fn = _fn("broken", 5)
    lazy = _background.compile_lazily([fn], name="")
    failed = lazy.library.with_suffix(".failed")
    end = time.monotonic() + 30
    while not failed.exists() and time.monotonic() < end:
        time.sleep(0.01)
    assert failed.exists()
    assert not lazy.compiled
    assert lazy.functions()[0] is fn  # this process goes on on the virtual machine
    _background._spawned.discard(str(lazy.library))  # the next process builds here, and says why
    with pytest.raises(RuntimeError, match="compiling broken failed"):
        _background.compile_lazily([fn], name="")
