"""Where the stacks of a batch run: this process, forked workers, or an executor.

:func:`run_forked` splits the work between worker processes forked from
this one, which share the compiled functions already built and write into
shared memory (:func:`shared_array`); nothing is pickled but the failure
reports. :func:`run_on_executor` hands chunks to any object with
``submit(fn, *args)`` returning a future (a ``concurrent.futures.Executor``,
or a Dask ``distributed.Client``): each chunk carries its part of the batch
and returns its results, which are gathered in order (from a Dask cluster
straight from the workers, all the chunks finished so far in one gather).
The system itself travels as a :class:`Shipped` block, unpickled once per
worker process and kept there (keyed by its content), so its compiled
functions and runners serve every later chunk; a Dask client scatters it,
with what every chunk shares, to the workers once.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import functools
import hashlib
import mmap
import multiprocessing as mp
import os
import pickle
import sys
import threading
import traceback
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..blocks import SymbolicBlock
from ._runner import SimulationError

__all__ = [
    "Shipped",
    "executor_slots",
    "is_dask_client",
    "private_array",
    "run_forked",
    "run_on_executor",
    "shared_array",
    "ship",
]

_KEEP = 8  # blocks a worker process keeps
_loaded: OrderedDict[str, SymbolicBlock] = OrderedDict()
_loaded_lock = threading.Lock()


@dataclass(frozen=True)
class Shipped:
    """A block as its pickle and the SHA-256 of that pickle (its content).

    :meth:`load` unpickles it once per process: later loads of the same
    content return the same block object, whose compiled functions and
    runners are then reused.
    """

    fingerprint: str
    data: bytes

    def load(self) -> SymbolicBlock:
        with _loaded_lock:
            block = _loaded.get(self.fingerprint)
            if block is not None:
                _loaded.move_to_end(self.fingerprint)
                return block
        block = pickle.loads(self.data)
        _remember(self.fingerprint, block)
        return block


def _remember(fingerprint: str, block: SymbolicBlock) -> None:
    with _loaded_lock:
        _loaded[fingerprint] = block
        while len(_loaded) > _KEEP:
            _loaded.popitem(last=False)


@functools.lru_cache(maxsize=_KEEP)
def ship(block: SymbolicBlock) -> Shipped:
    """The block ready to travel; in this process it loads as itself."""
    data = pickle.dumps(block, protocol=pickle.HIGHEST_PROTOCOL)
    shipped = Shipped(hashlib.sha256(data).hexdigest(), data)
    _remember(shipped.fingerprint, block)
    return shipped


def is_dask_client(executor: Any) -> bool:
    """Whether ``executor`` is a Dask ``distributed.Client`` (duck-typed: no import)."""
    return all(hasattr(executor, a) for a in ("scatter", "gather", "submit", "scheduler_info"))


Failure = tuple[int, str]


def shared_array(shape: tuple[int, ...]) -> np.ndarray:
    """A numpy array in anonymous shared memory, which forked workers can write into.

    Also for one worker: numpy asks the kernel for transparent huge pages
    for every array above 4 MB, and with THP defragmentation on request
    (``madvise``, common on Linux VMs) a fault may stall on memory
    compaction, which this memory does not.
    """
    size = int(np.prod(shape))
    buf = mmap.mmap(-1, max(1, size * 8))
    return np.frombuffer(buf, dtype=float, count=size).reshape(shape)


def private_array(shape: tuple[int, ...]) -> np.ndarray:
    """A numpy array in private anonymous memory, its pages faulted in by one system
    call (``MAP_POPULATE``) and without huge pages (see :func:`shared_array`).

    For the output of a batch on an executor, which only this process writes:
    cheaper to fill than :func:`shared_array` or ``np.empty``.
    """
    size = int(np.prod(shape))
    flags = getattr(mmap, "MAP_PRIVATE", None)
    if flags is None:  # no POSIX mmap flags (Windows)
        return np.empty(shape)
    flags |= mmap.MAP_ANONYMOUS | getattr(mmap, "MAP_POPULATE", 0)
    buf = mmap.mmap(-1, max(1, size * 8), flags=flags)
    return np.frombuffer(buf, dtype=float, count=size).reshape(shape)


def run_forked(
    run: Callable[[Sequence[Any]], list[Any]], items: Sequence[Any], workers: int
) -> list[Any]:
    """Run ``run(part)`` over parts of ``items`` in this process (one worker) or in
    forked workers; return what the runs return (lists), concatenated.

    Whatever the workers write into :func:`shared_array` memory is seen by
    the parent; their return values come back through a pipe. An interrupt,
    in the parent or in a worker, terminates every worker still running and
    raises ``KeyboardInterrupt`` here."""
    if workers == 1:
        return run(items)
    ctx = mp.get_context("fork")
    procs, pipes = [], []
    errors, results = [], []
    try:
        for w in range(workers):
            recv, send = ctx.Pipe(duplex=False)

            def target(part=items[w::workers], send=send):
                try:
                    send.send(("ok", run(part)))
                except BaseException as exc:  # report to the parent, never hang it
                    send.send(("error", (type(exc).__name__, str(exc), traceback.format_exc())))

            proc = ctx.Process(target=target, daemon=True)
            with _interrupts_kept():
                procs.append(proc)
                proc.start()
            send.close()  # only the worker writes: a worker that dies closes the pipe
            pipes.append(recv)
        for proc, recv in zip(procs, pipes, strict=True):
            try:
                kind, payload = recv.recv()
            except EOFError:
                kind, payload = (
                    "error",
                    ("RuntimeError", "a worker process died without a result", ""),
                )
            if kind == "error" and payload[0] == "KeyboardInterrupt":
                raise KeyboardInterrupt  # a worker was interrupted: stop the others now
            proc.join()
            if kind == "ok":
                results += payload
            else:
                errors.append(payload)
    except BaseException:
        # an interrupt (or any error) in the parent: no worker is left running
        _stop(procs)
        raise
    if errors:
        name, text, _ = errors[0]
        if name == "SimulationError":
            raise SimulationError(text)
        raise RuntimeError(f"a batch worker failed: {name}: {text}")
    return results


@contextlib.contextmanager
def _interrupts_kept() -> Iterator[None]:
    """Raise a Ctrl-C that lands inside a fork's at-fork handlers (``logging``'s lock
    release, say): Python reports an exception raised there as unraisable and drops
    it, and the interrupt would be lost."""
    swallowed: list[BaseException] = []
    previous = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            swallowed.append(unraisable.exc_value)
        else:
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous
    if swallowed:
        raise KeyboardInterrupt


def _stop(procs: Sequence[Any]) -> None:
    """Terminate the workers still running and reap them (killed if they linger)."""
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=2)
        if proc.is_alive():
            proc.kill()
            proc.join()


def executor_slots(executor: Any) -> int:
    """How many tasks ``executor`` runs at once: a Dask cluster's threads, a pool's
    workers (the cores of this machine when it does not say)."""
    if is_dask_client(executor):
        try:
            return max(1, sum(executor.nthreads().values()))
        except Exception:  # a cluster that does not answer: submit will say why
            return 1
    n = getattr(executor, "_max_workers", None)  # ThreadPool- and ProcessPoolExecutor
    return n if isinstance(n, int) and n > 0 else os.cpu_count() or 1


def run_on_executor(
    executor: Any,
    task: Callable[..., Any],
    shared: Any,
    chunks: Sequence[Any],
    names: Sequence[str],
    collect: Callable[[int, Any], None],
    progress: bool | None = None,
) -> None:
    """``task(shared, chunk)`` for every chunk on ``executor``; ``collect(k, result)``
    takes the result of chunk ``k`` as it arrives (in any order).

    ``shared`` goes to every task (a Dask client scatters it to all workers
    once). ``names`` say what each chunk holds, for the error raised when a
    worker died running it. ``progress``: a bar on stderr (None: when
    stderr is a terminal; needs tqdm).

    A Dask client fetches the results of all the chunks finished so far in
    one gather, straight from the workers that hold them (not relayed by
    the scheduler, which would move every byte twice), unless the client
    was made with ``direct_to_workers=False``.
    """
    submit = getattr(executor, "submit", None)
    if not callable(submit):
        raise TypeError(
            "executor must have a submit(fn, *args) method (a concurrent.futures.Executor "
            f"or a distributed.Client), got {type(executor).__name__}"
        )
    dask = is_dask_client(executor)
    if dask:
        shared = executor.scatter(shared, broadcast=True, hash=False)
        futures = [executor.submit(task, shared, c, pure=False) for c in chunks]
        index = {f.key: k for k, f in enumerate(futures)}
    else:
        futures = [submit(task, shared, c) for c in chunks]
        index = {id(f): k for k, f in enumerate(futures)}
    bar = _bar(len(futures), progress)
    try:
        if dask:
            _gather_dask(executor, futures, index, names, collect, bar)
        else:
            for f in cf.as_completed(futures):
                k = index[id(f)]
                collect(k, _result(f, [names[k]]))
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        for f in futures:  # after an error the rest are not waited for
            f.cancel()


def _gather_dask(client, futures, index, names, collect, bar) -> None:
    """Collect the chunks on a Dask cluster, in batches of those finished so far."""
    from distributed import as_completed  # only with a Dask client, which brings it

    direct = getattr(client, "direct_to_workers", None)
    direct = True if direct is None else direct
    for done in as_completed(futures).batches():
        for f in done:
            if f.status != "finished":
                _result(f, [names[index[f.key]]])  # raises what the chunk raised
        ks = [index[f.key] for f in done]
        try:
            results = client.gather(done, direct=direct)
        except Exception as exc:
            _reraise(exc, [names[k] for k in ks])
        for f, k, result in zip(done, ks, results, strict=True):
            collect(k, result)
            f.release()  # the cluster may drop its copy
        if bar is not None:
            bar.update(len(done))


def _result(f: Any, names: Sequence[str]) -> Any:
    try:
        return f.result()
    except Exception as exc:
        _reraise(exc, names)


def _reraise(exc: Exception, names: Sequence[str]):
    """Raise ``exc``, or for a worker that died, an error that names its chunks."""
    what = " and ".join(names)
    if isinstance(exc, BrokenProcessPool):
        raise RuntimeError(
            f"a worker process died while running {what}; the executor is broken"
        ) from None
    if type(exc).__name__ == "KilledWorker":  # Dask gave up on the chunk
        raise RuntimeError(
            f"the Dask workers running {what} died ({exc}); see their logs"
        ) from None
    raise exc


def _bar(total: int, progress: bool | None):
    """A tqdm progress bar over the chunks, or None."""
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    try:
        from tqdm import tqdm  # imported only when a bar is shown
    except ImportError:
        return None
    return tqdm(total=total, desc="simulate_batch", unit="chunk", file=sys.stderr)
