"""Where the stacks of a batch run: this process, forked workers, or an executor.

:func:`run_forked` splits the work between worker processes forked from
this one, which share the compiled functions already built and write into
shared memory (:func:`shared_array`); nothing is pickled but the failure
reports. :func:`run_on_executor` hands chunks to any object with
``submit(fn, *args)`` returning a future (a ``concurrent.futures.Executor``,
and so a Dask ``distributed.Client``): each chunk carries what it needs and
returns its results, which are gathered in order.
"""

from __future__ import annotations

import mmap
import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ._runner import SimulationError

__all__ = ["run_forked", "run_on_executor", "shared_array"]

Failure = tuple[int, str]


def shared_array(shape: tuple[int, ...]) -> np.ndarray:
    """A numpy array that forked worker processes can write into.

    Anonymous shared memory also for one worker: on this kind of machine its
    pages fault in several times faster than ``np.empty``'s (0.16 s against
    0.9 s for the 360 MB of 1000 responses of 5001 points).
    """
    size = int(np.prod(shape))
    buf = mmap.mmap(-1, max(1, size * 8))
    return np.frombuffer(buf, dtype=float, count=size).reshape(shape)


def run_forked(
    run: Callable[[Sequence[Any]], list[Failure]], items: Sequence[Any], workers: int
) -> list[Failure]:
    """Run ``run(part)`` over parts of ``items`` in this process (one worker) or in
    forked workers; return the failures they report, in item order."""
    if workers == 1:
        return run(items)
    ctx = mp.get_context("fork")
    procs, pipes = [], []
    for w in range(workers):
        recv, send = ctx.Pipe(duplex=False)

        def target(part=items[w::workers], send=send):
            try:
                send.send(("ok", run(part)))
            except BaseException as exc:  # report to the parent, never hang it
                send.send(("error", (type(exc).__name__, str(exc), traceback.format_exc())))

        proc = ctx.Process(target=target, daemon=True)
        proc.start()
        send.close()  # only the worker writes: a worker that dies closes the pipe
        procs.append(proc)
        pipes.append(recv)
    errors, failures = [], []
    for proc, recv in zip(procs, pipes, strict=True):
        try:
            kind, payload = recv.recv()
        except EOFError:
            kind, payload = "error", ("RuntimeError", "a worker process died without a result", "")
        proc.join()
        if kind == "ok":
            failures += payload
        else:
            errors.append(payload)
    if errors:
        name, text, _ = errors[0]
        if name == "SimulationError":
            raise SimulationError(text)
        raise RuntimeError(f"a batch worker failed: {name}: {text}")
    return sorted(failures)


def run_on_executor(executor: Any, task: Callable[..., Any], chunks: Sequence[Any]) -> list[Any]:
    """``task(chunk)`` for every chunk on ``executor``; the results in chunk order."""
    submit = getattr(executor, "submit", None)
    if not callable(submit):
        raise TypeError(
            "executor must have a submit(fn, *args) method (a concurrent.futures.Executor "
            f"or a distributed.Client), got {type(executor).__name__}"
        )
    futures = [submit(task, chunk) for chunk in chunks]
    return [f.result() for f in futures]
