"""Ctrl-C stops a simulation with KeyboardInterrupt, never a failure report or a bisection."""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import signal
import threading
import time

import numpy as np
import pytest

import controlarm
from controlarm import PAPER_GAINS
from controlarm.simulation import simulate_batch
from controlarm.simulation._interrupt import interruptible

pytestmark = pytest.mark.skipif(
    threading.current_thread() is not threading.main_thread(), reason="signals: main thread"
)

# inputs that change at every point: CVODES restarts 200,000 times, a run of many seconds
T_LONG = np.linspace(0, 2000, 200_001)
U_LONG = np.tile(0.5 * np.sin(T_LONG), (3, 1))


@pytest.fixture(autouse=True)
def _python_handles_ctrl_c():
    """Python's own SIGINT handler for each test, whatever the run inherited: a job
    started in the background by a non-interactive shell has SIGINT ignored, and
    then no KeyboardInterrupt ever comes (all four tests failed that way)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="module")
def loop():
    sys = controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"]))
    T = np.linspace(0, 1, 101)
    controlarm.simulate(sys, T, np.tile(np.sin(T), (3, 1)))  # compiled before the clock runs
    return sys


def _interrupt_after(delay: float) -> tuple[threading.Timer, list[float]]:
    sent: list[float] = []

    def fire():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(delay, fire)
    timer.start()
    return timer, sent


def _interrupted(run) -> float:
    """Run ``run()`` with a SIGINT 0.5 s in; it must raise KeyboardInterrupt. The latency."""

    def run_then_wait():
        run()
        time.sleep(5)  # finished before the signal (a very fast machine): let it land here

    # no finalizer of an earlier test's objects (a Popen's __del__) may run when the
    # signal lands: the KeyboardInterrupt would be raised in it, and lost
    gc.collect()
    gc.disable()
    timer, sent = _interrupt_after(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_then_wait()
    finally:
        timer.cancel()
        gc.enable()
    return time.perf_counter() - sent[0]


def test_simulate_of_a_long_grid_stops_with_keyboard_interrupt(loop, capfd):
    latency = _interrupted(lambda: controlarm.simulate(loop, T_LONG, U_LONG))
    print(f"simulate interrupted after {latency:.3f} s")  # measured, not asserted
    # the next run is unaffected: the same answer as ever
    T = np.linspace(0, 1, 101)
    a = controlarm.simulate(loop, T, 1.0)
    b = controlarm.simulate(controlarm.closed_loop(*loop.syslist), T, 1.0)
    np.testing.assert_allclose(a.outputs, b.outputs, rtol=1e-10, atol=1e-12)


def test_simulate_batch_in_process_stops_with_keyboard_interrupt(loop):
    latency = _interrupted(
        lambda: simulate_batch(loop, T_LONG, U_LONG, params=[{}, {}], workers=1)
    )
    print(f"simulate_batch(workers=1) interrupted after {latency:.3f} s")


def test_forked_batch_leaves_no_worker_behind(loop):
    # the signal reaches the parent only (as from another process, or Jupyter's interrupt)
    latency = _interrupted(
        lambda: simulate_batch(loop, T_LONG, U_LONG, params=[{}] * 16, workers=2)
    )
    print(f"simulate_batch(workers=2) interrupted after {latency:.3f} s")
    assert mp.active_children() == []


def test_interruptible_turns_a_swallowed_interrupt_into_keyboard_interrupt():
    # CasADi runs Python's handler inside its callback, swallows the KeyboardInterrupt and
    # fails with a RuntimeError: that failure must come out as the interrupt it was
    def casadi_like():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            pass  # what CasADi does with it
        raise RuntimeError("CVode returned CV_RHSFUNC_FAIL")

    with pytest.raises(KeyboardInterrupt), interruptible():
        casadi_like()
    with pytest.raises(RuntimeError, match="a real failure"), interruptible():
        raise RuntimeError("a real failure")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


_ARMED: list[bool] = []


def _raise_once_after_fork() -> None:
    if _ARMED:
        _ARMED.clear()
        raise KeyboardInterrupt  # as a Ctrl-C that lands in an at-fork handler


os.register_at_fork(after_in_parent=_raise_once_after_fork)


def test_a_ctrl_c_inside_a_forks_handlers_is_not_lost():
    # Python drops an exception raised in an at-fork handler (logging's lock release,
    # where CI's Ctrl-C once landed): run_forked must raise it, and leave no worker
    from controlarm.simulation._parallel import run_forked

    _ARMED.append(True)
    with pytest.raises(KeyboardInterrupt):
        run_forked(lambda part: [time.sleep(0.2) or len(part)], list(range(8)), 2)
    assert not _ARMED
    assert mp.active_children() == []


def test_a_ctrl_c_right_after_the_fork_leaves_no_worker_running(monkeypatch):
    # CI's Ctrl-C once landed in Popen._launch, after the fork and before the process
    # object knew its child: join() then failed ('can only join a started process')
    # and the child ran on. The first os.close of the parent after the fork (the
    # child's end of a pipe) is where the signal lands here
    from controlarm.simulation._parallel import run_forked, shared_array

    parent, real_close, armed = os.getpid(), os.close, [True]

    def close_then_interrupt(fd):
        real_close(fd)
        if armed and os.getpid() == parent:
            armed.clear()
            os.kill(parent, signal.SIGINT)

    finished = shared_array((8,))

    def work(part):
        time.sleep(1.0)
        for i in part:
            finished[i] = 1.0  # a worker left running would get here
        return list(part)

    monkeypatch.setattr(os, "close", close_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_forked(work, list(range(8)), 2)
    monkeypatch.undo()
    assert not armed
    assert mp.active_children() == []
    time.sleep(1.5)
    assert not finished.any()
