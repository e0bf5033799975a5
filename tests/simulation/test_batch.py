"""simulate_batch: stacked simulations, per-item failures, summaries, executors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS


@pytest.fixture(scope="module")
def pid_loop():
    return controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"]))


def test_batch_equals_individual_runs(pid_loop):
    T = np.linspace(0, 2, 201)
    rng = np.random.default_rng(1)
    params = [
        {"pid.kp": rng.uniform(50, 150, 3), "pid.kd": rng.uniform(10, 60, 3)} for _ in range(5)
    ]
    batch = controlarm.simulate_batch(
        pid_loop, T, 1.0, params=params, rtol=1e-9, atol=1e-11, return_states=True
    )
    assert len(batch) == 5
    for k, p in enumerate(params):
        single = controlarm.simulate(pid_loop, T, 1.0, params=p, rtol=1e-9, atol=1e-11)
        assert_allclose(batch.outputs[k], single.outputs, atol=1e-6)
        assert_allclose(batch[k].states, single.states, atol=1e-6)
    assert batch[2].output_labels == pid_loop.output_labels
    # initial states batched instead
    X0 = np.zeros((3, 9))
    X0[:, 0] = [0.0, 0.5, 1.0]
    b2 = controlarm.simulate_batch(pid_loop, T, 1.0, X0)
    assert_allclose(b2.outputs[:, 0, 0], [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match="disagree on the batch size"):
        controlarm.simulate_batch(pid_loop, T, 1.0, X0, params=params)


def test_batch_failure_names_the_simulation(pid_loop):
    T = np.linspace(0, 3, 31)
    params = [{"pid.kp": [90.0, 100.0, 75.0]}, {"pid.kp": [-5000.0, -5000.0, -5000.0]}]
    with pytest.raises(controlarm.SimulationError, match=r"simulation 1"):
        controlarm.simulate_batch(pid_loop, T, 1.0, params=params, workers=2)


def test_stacked_batches_keep_each_simulations_accuracy(pid_loop):
    """simulate_batch integrates STACK simulations as one ODE. Each must stay
    as accurate as when run alone at the same tolerances, whatever the
    inputs (held steps and ramps mixed in one stack, a padded last stack)."""
    from controlarm.simulation import STACK

    T = np.linspace(0, 2, 401)
    B = STACK + 3
    rng = np.random.default_rng(7)
    params = [
        {"pid.kp": rng.uniform(50, 150, 3), "pid.kd": rng.uniform(10, 60, 3)} for _ in range(B)
    ]
    U = np.empty((B, 3, T.size))
    for k in range(B):  # even: a held step of some height; odd: a ramp
        U[k] = rng.uniform(0.2, 1.0, (3, 1)) * (1.0 if k % 2 == 0 else np.minimum(T, 1.0))
    rtol, atol = 1e-6, 1e-8
    batch = controlarm.simulate_batch(
        pid_loop, T, U, params=params, rtol=rtol, atol=atol, return_states=True, workers=1
    )
    for k in range(B):
        ref = controlarm.simulate(pid_loop, T, U[k], params=params[k], rtol=1e-11, atol=1e-13)
        alone = controlarm.simulate(pid_loop, T, U[k], params=params[k], rtol=rtol, atol=atol)
        err_alone = np.abs(alone.states - ref.states).max()
        err_batch = np.abs(batch[k].states - ref.states).max()
        assert err_batch <= 2 * max(err_alone, 1e-7), (k, err_batch, err_alone)
        assert_allclose(batch.outputs[k], ref.outputs, rtol=1e-4, atol=1e-4)
        assert_allclose(batch.outputs[k, :6], batch.states[k, :6])  # q, qd are states


def test_a_failure_inside_a_stack_names_its_simulation(pid_loop):
    T = np.linspace(0, 3, 31)
    params = [{"pid.kp": [90.0, 100.0, 75.0]} for _ in range(12)]
    params[5] = {"pid.kp": [-5000.0, -5000.0, -5000.0]}
    with pytest.raises(controlarm.SimulationError, match=r"\(simulation 5\)$"):
        controlarm.simulate_batch(pid_loop, T, 1.0, params=params, workers=1)
    good = controlarm.simulate_batch(pid_loop, T, 1.0, params=params[6:], workers=2)
    assert np.all(np.isfinite(good.outputs))


def test_batch_masks_failed_simulations_and_keeps_the_rest(pid_loop):
    T = np.linspace(0, 3, 31)
    params = [{"pid.kp": [90.0, 100.0, 75.0 + k]} for k in range(12)]
    params[5] = {"pid.kp": [-5000.0, -5000.0, -5000.0]}
    for workers in (1, 2):
        batch = controlarm.simulate_batch(
            pid_loop, T, 1.0, params=params, workers=workers, errors="mask", return_states=True
        )
        assert batch.failed.tolist() == [k == 5 for k in range(12)]
        assert "(simulation 5)" in batch.errors[5]
        assert all(e is None for k, e in enumerate(batch.errors) if k != 5)
        assert np.isnan(batch.outputs[5]).all()
        assert np.isnan(batch.states[5]).all()
        good = [k for k in range(12) if k != 5]
        for k in good[::3]:  # the others as accurate as alone (rtol 1e-6 of the batch)
            ref = controlarm.simulate(pid_loop, T, 1.0, params=params[k], rtol=1e-10)
            assert_allclose(batch.outputs[k], ref.outputs, rtol=1e-4, atol=1e-4)
    assert not controlarm.simulate_batch(pid_loop, T, 1.0, params=params[:3]).failed.any()
    with pytest.raises(ValueError, match="errors must be one of"):
        controlarm.simulate_batch(pid_loop, T, 1.0, params=params, errors="ignore")


@pytest.mark.parametrize("kind", ["thread", "process"])
def test_batch_on_an_executor_equals_the_local_path(pid_loop, kind):
    import concurrent.futures as cf
    import multiprocessing as mp

    from controlarm.simulation import CHUNK, STACK

    T = np.linspace(0, 1, 101)
    B = CHUNK * STACK + 5  # two chunks, the second with a padded stack
    rng = np.random.default_rng(3)
    params = [{"pid.kp": rng.uniform(50, 150, 3)} for _ in range(B)]
    params[7] = {"pid.kp": [-5000.0, -5000.0, -5000.0]}
    local = controlarm.simulate_batch(pid_loop, T, 1.0, params=params, errors="mask", workers=1)
    pool = (
        cf.ThreadPoolExecutor(2)
        if kind == "thread"
        else cf.ProcessPoolExecutor(2, mp_context=mp.get_context("fork"))
    )
    with pool:
        remote = controlarm.simulate_batch(
            pid_loop, T, 1.0, params=params, errors="mask", executor=pool
        )
        assert_allclose(remote.outputs, local.outputs, rtol=0, atol=0, equal_nan=True)
        assert remote.errors == local.errors
        with pytest.raises(controlarm.SimulationError, match=r"\(simulation 7\)"):
            controlarm.simulate_batch(pid_loop, T, 1.0, params=params, executor=pool)
    with pytest.raises(ValueError, match="workers or executor, not both"):
        controlarm.simulate_batch(pid_loop, T, 1.0, params=params, executor=pool, workers=2)
    with pytest.raises(TypeError, match="executor must have a submit"):
        controlarm.simulate_batch(pid_loop, T, 1.0, params=params, executor=object())


def test_runner_pool_is_bounded_by_memory(pid_loop):
    from controlarm.simulation import CVODES, RunnerPool

    block = controlarm.compile_system(pid_loop)
    pool = RunnerPool(max_bytes=3 * 2**20)
    grids = [np.linspace(0, 1, n) for n in (5001, 5002, 5003, 5004)]
    runners = [pool.get(block, T, CVODES(), None, True) for T in grids]
    assert pool.get(block, grids[-1], CVODES(), None, True) is runners[-1]  # kept
    assert 0 < len(pool) < len(grids)  # the oldest were evicted
    assert sum(r.nbytes for r in pool._runners.values()) <= pool.max_bytes
    huge = pool.get(block, np.linspace(0, 1, 100_000), CVODES(), None, True)
    assert huge.nbytes > pool.max_bytes
    assert len(pool) <= len(grids)


def _final_q(resp):
    return resp.outputs[:3, -1]


def test_batch_summaries_replace_the_signals(pid_loop):
    T = np.linspace(0, 1, 101)
    params = [{"pid.kp": [90.0, 100.0, 75.0 + k]} for k in range(11)]
    params[4] = {"pid.kp": [-5000.0, -5000.0, -5000.0]}
    full = controlarm.simulate_batch(pid_loop, T, 1.0, params=params, errors="mask", workers=1)
    for workers in (1, 2):
        summed = controlarm.simulate_batch(
            pid_loop, T, 1.0, params=params, errors="mask", workers=workers, summary=_final_q
        )
        assert summed.outputs is None
        assert len(summed) == 11
        assert summed.failed.tolist() == full.failed.tolist()
        assert summed.summaries[4] is None
        for k in (0, 3, 10):
            assert type(summed.summaries[k]) is np.ndarray  # not python-control's NamedSignal
            assert_allclose(summed.summaries[k], full.outputs[k, :3, -1], rtol=0, atol=0)
        with pytest.raises(TypeError, match="kept its summaries"):
            summed[0]
