"""simulate_batch on a real Dask cluster: worker processes on this machine, loopback only."""

from __future__ import annotations

import functools
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import controlarm
from controlarm import PAPER_GAINS

distributed = pytest.importorskip("distributed")
cloudpickle = pytest.importorskip("cloudpickle")
cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers need not import tests/


def peak(resp):
    """A summary: each joint's largest angle."""
    return resp.outputs[:3].max(axis=1)


def peak_or_die(marker: str, resp):
    """The same summary, but the first call on the cluster kills its worker process."""
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return peak(resp)


def peak_or_die_together(folder: str, resp):
    """The same summary, but the first two worker processes to call it wait there for
    each other and both die (with them every copy of what the batch's tasks share)."""
    if not _claimed_a_death(Path(folder)):
        return peak(resp)
    deadline = time.monotonic() + 30
    while len(list(Path(folder).iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    os._exit(1)


def _claimed_a_death(folder: Path) -> bool:
    for slot in ("first", "second"):
        try:
            os.close(os.open(folder / slot, os.O_CREAT | os.O_EXCL))
            return True
        except FileExistsError:
            continue
    return False


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


@pytest.fixture(scope="module")
def loop():
    return controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"]))


def _params(B, seed=0):
    rng = np.random.default_rng(seed)
    return [
        {"pid.kp": rng.uniform(50, 150, 3), "pid.kd": rng.uniform(10, 60, 3)} for _ in range(B)
    ]


def test_results_on_a_cluster_equal_the_local_ones(client, loop):
    from controlarm.simulation import CHUNK, STACK

    T = np.linspace(0, 1, 1001)
    params = _params(CHUNK + STACK + 3)  # two chunks, the last with a partial stack
    params[20] = {"pid.kd": [-2000.0] * 3}  # diverges within 3 ms: fails fast
    local = controlarm.simulate_batch(loop, T, 1.0, params=params, errors="mask", workers=2)
    remote = controlarm.simulate_batch(
        loop, T, 1.0, params=params, errors="mask", executor=client, return_states=False
    )
    assert_array_equal(remote.outputs, local.outputs)  # bit for bit, NaN rows included
    assert remote.errors == local.errors
    assert remote.failed.sum() == 1
    summed = controlarm.simulate_batch(
        loop, T, 1.0, params=params, errors="mask", executor=client, summary=peak
    )
    assert summed.outputs is None
    assert summed.summaries[20] is None
    for k in (0, 7, len(params) - 1):
        assert_array_equal(summed.summaries[k], peak(local[k]))


@pytest.mark.parametrize("direct", [None, False])
def test_own_inputs_and_states_on_a_cluster_equal_the_local_ones(client, loop, direct):
    """Inputs and initial states per simulation travel in the tasks, the states come
    back; a client made with direct_to_workers=False has the results relayed by the
    scheduler (None: simulate_batch fetches them from the workers)."""
    T = np.linspace(0, 0.5, 501)
    B = 70  # tasks of 16 on two workers (about four each), the last a padded stack of 6
    rng = np.random.default_rng(4)
    U = rng.uniform(0.5, 1.5, (B, 3, 1)) * np.ones((1, 1, T.size))
    X0 = np.zeros((B, loop.nstates))
    X0[:, :3] = rng.uniform(-0.1, 0.1, (B, 3))
    kw = {"params": _params(B, seed=5), "return_states": True}
    local = controlarm.simulate_batch(loop, T, U, X0, workers=1, **kw)
    with distributed.Client(client.scheduler.address, direct_to_workers=direct) as c:
        remote = controlarm.simulate_batch(loop, T, U, X0, executor=c, **kw)
    assert_array_equal(remote.outputs, local.outputs)
    assert_array_equal(remote.states, local.states)
    assert_array_equal(remote.inputs, local.inputs)


def test_a_failure_on_the_cluster_names_the_simulation(client, loop):
    params = _params(10)
    params[3] = {"pid.kd": [-2000.0] * 3}  # diverges within 3 ms: fails fast
    with pytest.raises(controlarm.SimulationError, match=r"\(simulation 3\)"):
        controlarm.simulate_batch(
            loop, np.linspace(0, 1, 101), 1.0, params=params, executor=client
        )


def test_a_worker_that_dies_mid_batch_has_its_chunk_rerun(client, loop, tmp_path):
    T = np.linspace(0, 1, 1001)
    params = _params(300, seed=2)
    marker = str(tmp_path / "died")
    local = controlarm.simulate_batch(loop, T, 1.0, params=params, summary=peak, workers=1)
    remote = controlarm.simulate_batch(
        loop,
        T,
        1.0,
        params=params,
        executor=client,
        summary=functools.partial(peak_or_die, marker),
    )
    assert os.path.exists(marker)  # a worker really died
    for a, b in zip(remote.summaries, local.summaries, strict=True):
        assert_array_equal(a, b)
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it


def test_chunks_lost_with_the_data_they_share_are_submitted_again(client, loop, tmp_path):
    """Both workers die at once, with every replica of the scattered data (the
    scheduler forgets it and cancels the chunks: "already forgotten"): the batch
    scatters it again to the restarted workers, resubmits the lost chunks and
    completes, with the results of a local run."""
    T = np.linspace(0, 0.2, 201)
    params = _params(24, seed=3)  # three stacks: a task on each worker
    local = controlarm.simulate_batch(loop, T, 1.0, params=params, summary=peak, workers=1)
    remote = controlarm.simulate_batch(
        loop,
        T,
        1.0,
        params=params,
        executor=client,
        summary=functools.partial(peak_or_die_together, str(tmp_path)),
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["first", "second"]
    lost = [
        e["lost-scattered-tasks"]
        for _, e in client.cluster.scheduler.get_events("all")
        if isinstance(e, dict) and e.get("action") == "remove-worker"
    ]
    assert any(lost)  # the cluster really lost the data the chunks share
    for a, b in zip(remote.summaries, local.summaries, strict=True):
        assert_array_equal(a, b)
    client.wait_for_workers(2, timeout=60)
