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
with what every chunk shares, to the workers once (and again, with the
chunks still to run, if every worker holding it died).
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
from ._interrupt import forking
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
            with forking(), _interrupts_kept():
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
        if proc.pid is None:  # its start failed before the fork
            continue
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
    once; a chunk whose worker died is run again, see :class:`_DaskChunks`).
    ``names`` say what each chunk holds, for the error raised when a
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
    bar = _bar(len(chunks), progress)
    run = _run_on_dask if is_dask_client(executor) else _run_on_pool
    try:
        run(executor, task, shared, chunks, names, collect, bar)
    finally:
        if bar is not None:
            bar.close()


def _run_on_pool(executor, task, shared, chunks, names, collect, bar) -> None:
    """Run the chunks on a ``concurrent.futures``-like executor, one result at a time."""
    futures = [executor.submit(task, shared, c) for c in chunks]
    index = {id(f): k for k, f in enumerate(futures)}
    try:
        for f in cf.as_completed(futures):
            k = index[id(f)]
            collect(k, _result(f, [names[k]]))
            if bar is not None:
                bar.update(1)
    finally:
        for f in futures:  # after an error the rest are not waited for
            f.cancel()


LOSSES = 3
"""How many times a chunk lost on a Dask cluster is submitted again (as many as
the scheduler's default ``allowed-failures`` for a task whose worker died)."""

WORKER_WAIT = 300.0
"""Seconds a lost chunk waits for a running worker to scatter its shared data
to again (when every worker died, until their nannies have restarted one)."""


class _DaskChunks:
    """The chunks of a batch as tasks on a Dask cluster, and what they share.

    The shared part is scattered data, which a cluster cannot compute again:
    when every worker that held it dies (its broadcast replicas may have
    been reduced to one by the cluster's active memory manager), the
    scheduler forgets it, and with it every chunk not yet in memory (their
    futures are cancelled, "already forgotten"). :meth:`resubmit` scatters
    it again if it was lost and submits the chunk anew, :data:`LOSSES`
    times at most per chunk.
    """

    def __init__(
        self,
        client: Any,
        task: Callable[..., Any],
        shared: Any,
        chunks: Sequence[Any],
        names: Sequence[str],
    ) -> None:
        self.client, self.task, self.value = client, task, shared
        self.chunks, self.names = chunks, names
        self.shared: Any = None
        self.index: dict[Any, int] = {}
        self.losses = [0] * len(chunks)
        self.live: list[Any] = []

    def submit(self, k: int) -> Any:
        """Chunk ``k`` as a task (its shared part scattered first, if not held)."""
        if self.shared is None:
            self.shared = self.client.scatter(self.value, broadcast=True, hash=False)
        elif self.shared.status != "finished":  # lost: every worker holding it died
            self.shared = self.client.scatter(
                self.value, broadcast=True, hash=False, timeout=WORKER_WAIT
            )
        f = self.client.submit(self.task, self.shared, self.chunks[k], pure=False)
        self.index[f.key] = k
        self.live.append(f)
        return f

    def resubmit(self, f: Any) -> Any:
        """The chunk of the lost (cancelled) future ``f``, submitted again."""
        k = self.index[f.key]
        self.losses[k] += 1
        if self.losses[k] > LOSSES:
            raise RuntimeError(
                f"the Dask cluster lost {self.names[k]} {self.losses[k]} times ({f.key} "
                "cancelled: workers died with the data the batch shares); see their logs"
            )
        return self.submit(k)


def _run_on_dask(client, task, shared, chunks, names, collect, bar) -> None:
    """Run the chunks on a Dask cluster, gathering those finished so far in one go.

    A chunk whose worker died is rerun by the scheduler, or, when the data
    the chunks share was lost with it, submitted again (:class:`_DaskChunks`).
    """
    from distributed import as_completed  # only with a Dask client, which brings it

    direct = getattr(client, "direct_to_workers", None)
    direct = True if direct is None else direct
    tasks = _DaskChunks(client, task, shared, chunks, names)
    pending = as_completed([tasks.submit(k) for k in range(len(chunks))])
    try:
        for done in pending.batches():
            ready = []
            for f in done:
                if f.cancelled():
                    pending.add(tasks.resubmit(f))
                elif f.status != "finished":
                    _result(f, [names[tasks.index[f.key]]])  # raises what the chunk raised
                else:
                    ready.append(f)
            ks = [tasks.index[f.key] for f in ready]
            try:
                results = client.gather(ready, direct=direct) if ready else []
            except cf.CancelledError:  # a result lost after the chunk finished
                lost = [f for f in ready if f.cancelled()]
                if not lost:
                    raise
                for f in ready:
                    pending.add(tasks.resubmit(f) if f.cancelled() else f)
                continue
            except Exception as exc:
                _reraise(exc, [names[k] for k in ks])
            for f, k, result in zip(ready, ks, results, strict=True):
                collect(k, result)
                f.release()  # the cluster may drop its copy
            if bar is not None:
                bar.update(len(ready))
    finally:
        for f in tasks.live:  # after an error the rest are not waited for
            f.cancel()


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
