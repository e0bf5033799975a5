"""Many simulations of one system: stacked in CVODES, spread over workers or an executor."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..blocks import SymbolicBlock, compile_system
from ._hybrid import SampledLoop, simulate_sampled_batch
from ._inputs import as_grid, input_segments
from ._methods import CVODES, method_options
from ._parallel import (
    Failure,
    Shipped,
    executor_slots,
    private_array,
    run_forked,
    run_on_executor,
    shared_array,
    ship,
)
from ._results import ERRORS, BatchResponse, batch_arguments
from ._runner import RUNNERS, Stack, run_stack

__all__ = ["CHUNK", "RESULT_BYTES", "STACK", "BatchResponse", "simulate_batch"]

STACK = 8
"""Simulations that :func:`simulate_batch` integrates together, as one ODE in
one CVODES instance (tolerances divided by the square root of the count, so
that each one's error test is at least as strict as alone)."""

CHUNK = 16
"""Stacks per task, at most, that :func:`simulate_batch` hands to an executor
(fewer when the batch would otherwise give a worker fewer than four tasks, or
the task's signals exceed :data:`RESULT_BYTES`)."""

RESULT_BYTES = 24 * 2**20
"""The signals one executor task sends back, at most (unless one stack is more):
64 five-second responses of 5001 points, 23 MB, the task size that costs a Dask
cluster the least CPU per response."""


@dataclass(frozen=True, eq=False)
class _Batch:
    """The simulations of a batch, checked and shaped: what every worker needs.

    ``inputs`` and ``segments`` hold one entry per simulation (the same
    object for all when the inputs are shared); ``x0`` and ``p`` one row.
    """

    block: SymbolicBlock
    T: np.ndarray
    method: CVODES
    codegen: bool | None
    inputs: Sequence[np.ndarray]
    segments: Sequence[tuple[bool, np.ndarray]]
    x0: np.ndarray
    p: np.ndarray
    shared_inputs: bool
    first: int = 0  # index of the first simulation, for messages

    def __len__(self) -> int:
        return self.x0.shape[0]

    def stack(self, c: int) -> Stack:
        """The stack that starts at simulation ``c``, padded with copies of its last."""
        ks = list(range(c, min(c + STACK, len(self))))
        ks += ks[-1:] * (STACK - len(ks))
        return Stack(
            [self.inputs[k] for k in ks],
            [self.segments[k] for k in ks],
            self.x0[ks],
            self.p[ks],
            [f" (simulation {self.first + k})" for k in ks],
        )

    def chunk(self, c: int, n: int) -> _Chunk:
        """Simulations ``c`` to ``c + n``, as a task on an executor carries them."""
        s = slice(c, c + n)
        own = not self.shared_inputs
        return _Chunk(
            self.first + c,
            self.x0[s],
            self.p[s],
            list(self.inputs[s]) if own else None,
            list(self.segments[s]) if own else None,
        )


@dataclass(frozen=True, eq=False)
class _Common:
    """What every chunk of a batch on an executor needs, scattered to the workers once:
    the system, the grid, the solver, the job, and the inputs when they are shared."""

    block: Shipped
    T: np.ndarray
    method: CVODES
    codegen: bool | None
    job: _Job
    inputs: np.ndarray | None
    segments: tuple[bool, np.ndarray] | None


@dataclass(frozen=True, eq=False)
class _Chunk:
    """The simulations of one task: where they start, their rows, their own inputs."""

    first: int
    x0: np.ndarray
    p: np.ndarray
    inputs: list[np.ndarray] | None  # None: the shared ones of _Common
    segments: list[tuple[bool, np.ndarray]] | None

    def batch(self, common: _Common) -> _Batch:
        n = self.x0.shape[0]
        shared = self.inputs is None
        if self.inputs is not None and self.segments is not None:
            inputs, segments = self.inputs, self.segments
        elif common.inputs is not None and common.segments is not None:
            inputs, segments = [common.inputs] * n, [common.segments] * n
        else:  # _Batch.chunk gives a chunk its own inputs exactly when they are not shared
            raise RuntimeError("neither the chunk nor the batch it comes from has inputs")
        return _Batch(
            common.block.load(),
            common.T,
            common.method,
            common.codegen,
            inputs,
            segments,
            self.x0,
            self.p,
            shared,
            self.first,
        )


@dataclass(frozen=True)
class _Job:
    """What a worker does with each simulation besides integrating it."""

    return_states: bool
    mask: bool  # failed simulations become NaN rows instead of an error
    summary: Callable[[ct.TimeResponseData], Any] | None  # kept instead of the signals


@dataclass
class _Part:
    """What a worker returns: signals (rows of the batch) or summaries, and failures."""

    Y: np.ndarray | None
    X: np.ndarray | None
    failures: list[Failure]
    summaries: dict[int, Any]


def _response(batch: _Batch, k: int, Y: np.ndarray, X: np.ndarray | None) -> ct.TimeResponseData:
    """Simulation ``k`` of the batch (signals ``Y``, ``X``) as python-control labels it."""
    block = batch.block
    return ct.TimeResponseData(
        batch.T,
        Y,
        X,
        batch.inputs[k],
        output_labels=list(block.outputs),
        input_labels=list(block.inputs),
        state_labels=list(block.states) if X is not None else None,
        sysname=block.name,
        title=f"Input/output response for {block.name}",
    )


def _run_stacks(
    batch: _Batch,
    starts: Sequence[int],
    job: _Job,
    Y: np.ndarray | None = None,
    X: np.ndarray | None = None,
) -> _Part:
    """Run the stacks of ``batch`` that begin at ``starts``: into ``Y`` and ``X`` (one
    row per simulation of the batch), or, with a summary, through a stack-sized
    buffer into summaries. Failures and summaries are keyed by simulation index."""
    B = len(batch)
    ny, nx, N = batch.block.noutputs, batch.block.nstates, batch.T.size
    summary = job.summary
    pad_Y = np.empty((STACK, ny, N))
    pad_X = np.empty((STACK, nx, N)) if job.return_states else None
    part = _Part(None, None, [], {})  # the signals are in Y and X, not sent back
    for j, c in enumerate(starts):
        stack = batch.stack(c)
        n = min(STACK, B - c)
        # a whole stack without a summary is written into its rows of Y and X directly
        # (which the callers give exactly then: X exactly with return_states)
        whole = False
        if summary is None and Y is not None and n == STACK:
            whole, Yc, Xc = True, Y[c : c + STACK], None if X is None else X[c : c + STACK]
        else:
            Yc, Xc = pad_Y, pad_X
        runner = RUNNERS.get(
            batch.block, batch.T, batch.method, batch.codegen, stack.constant, STACK
        )
        failed_here: set[int] = set()

        def failed(k: int, msg: str, c: int = c, n: int = n, seen: set = failed_here) -> None:
            if k < n:  # not a padding copy
                part.failures.append((batch.first + c + k, msg))
                seen.add(k)

        run_stack(
            runner,
            stack,
            Yc,
            Xc,
            copy_inputs=j == 0 or not batch.shared_inputs,  # shared inputs: once per worker
            failures=failed if job.mask else None,
        )
        if summary is not None:
            for i in range(n):
                if i not in failed_here:
                    resp = _response(batch, c + i, Yc[i], None if Xc is None else Xc[i])
                    value = summary(resp)
                    if isinstance(value, np.ndarray):  # python-control's NamedSignal
                        value = np.asarray(value)  # does not survive pickling: plain arrays
                    part.summaries[batch.first + c + i] = value
        elif not whole and Y is not None:
            Y[c : c + n] = pad_Y[:n]
            if X is not None and pad_X is not None:
                X[c : c + n] = pad_X[:n]
    return part


def _simulate_chunk(common: _Common, chunk: _Chunk) -> _Part:
    """An executor's task: every stack of a part of a batch, its results returned
    (the signals as one contiguous block of rows, written in place)."""
    batch, job = chunk.batch(common), common.job
    B, N = len(batch), batch.T.size
    if job.summary is not None:
        return _run_stacks(batch, range(0, B, STACK), job)
    # np.empty: a task's signals are at most RESULT_BYTES, below glibc's largest
    # mmap threshold, so the memory of the tasks before is reused, not faulted in
    Y = np.empty((B, batch.block.noutputs, N))
    X = np.empty((B, batch.block.nstates, N)) if job.return_states else None
    part = _run_stacks(batch, range(0, B, STACK), job, Y, X)
    part.Y, part.X = Y, X  # an executor's task returns its signals
    return part


def _chunk_stacks(stacks: int, slots: int, stack_bytes: int) -> int:
    """Stacks per task: at most :data:`CHUNK`, fewer so that every slot gets about
    four tasks (a batch of 400 on two workers is 8 tasks, not 3 and a remainder),
    and, for a task that sends its signals back (``stack_bytes`` a stack), at
    most :data:`RESULT_BYTES` of them."""
    n = min(CHUNK, -(-stacks // (4 * slots)))
    if stack_bytes:
        n = min(n, RESULT_BYTES // stack_bytes)
    return max(1, n)


def _check_options(
    sys: Any,
    timepts: Any,
    *,
    method: str | CVODES,
    rtol: float | None,
    atol: float | None,
    max_steps: int | None,
    workers: int | None,
    executor: Any,
    errors: str,
) -> tuple[SymbolicBlock, np.ndarray, CVODES]:
    """The compiled system, the grid and the CVODES options (a batch's looser
    default tolerances), the options that do not go together refused."""
    block = compile_system(sys)
    T = as_grid(timepts)
    if errors not in ERRORS:
        raise ValueError(f"errors must be one of {ERRORS}, got {errors!r}")
    if method == "cvodes":
        rtol = 1e-6 if rtol is None else rtol
        atol = 1e-8 if atol is None else atol
    options = method_options(method, rtol=rtol, atol=atol, max_steps=max_steps)
    if not isinstance(options, CVODES):
        raise ValueError(f"simulate_batch integrates with CVODES, got method={method!r}")
    if executor is not None and workers is not None:
        raise ValueError("give workers or executor, not both")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    return block, T, options


def _make_batch(
    block: SymbolicBlock,
    T: np.ndarray,
    options: CVODES,
    codegen: bool | None,
    inputs: Any,
    initial_state: Any,
    params: Sequence[Mapping[str, Any]] | None,
) -> tuple[_Batch, tuple[dict, ...], np.ndarray, np.ndarray | None]:
    """The batch, its parameter overrides, its inputs (B, ninputs, N) and the shared
    inputs (ninputs, N), or None when each simulation has its own."""
    B, overrides, U, U_shared, X0 = batch_arguments(block, T.size, inputs, initial_state, params)
    P = (
        np.column_stack([block.param_vector(p) for p in overrides])
        if block.nparams
        else np.zeros((0, B))
    )
    shared = U_shared is not None
    if U_shared is not None:
        segments = [input_segments(T, U_shared)] * B
        per_sim = [U_shared] * B  # the same object: copied into the runner once
    else:
        segments = [input_segments(T, u) for u in U]
        per_sim = list(U)
    batch = _Batch(block, T, options, codegen, per_sim, segments, X0, P.T, shared)
    return batch, overrides, U, U_shared


@dataclass
class _Gathered:
    """The batch's signals (None: not kept), failures and summaries, as they come in."""

    Y: np.ndarray | None = None
    X: np.ndarray | None = None
    failures: list[Failure] = field(default_factory=list)
    summaries: dict[int, Any] = field(default_factory=dict)


def _on_executor(
    batch: _Batch, job: _Job, executor: Any, U_shared: np.ndarray | None, progress: bool | None
) -> _Gathered:
    """Run the batch on an executor, in chunks of stacks, gathering their results."""
    block, T = batch.block, batch.T
    B, N = len(batch), T.size
    ny, nx = block.noutputs, block.nstates
    stacks = len(range(0, B, STACK))
    out = _Gathered()
    no_signals = job.summary is not None
    stack_bytes = 0 if no_signals else STACK * N * 8 * (ny + nx * job.return_states)
    size = _chunk_stacks(stacks, executor_slots(executor), stack_bytes) * STACK
    firsts = range(0, B, size)
    shared = U_shared is not None
    common = _Common(
        ship(block),
        T,
        batch.method,
        batch.codegen,
        job,
        U_shared if shared else None,
        batch.segments[0] if shared else None,
    )
    tasks = [batch.chunk(c, size) for c in firsts]
    names = [f"simulations {c} to {min(c + size, B) - 1}" for c in firsts]

    def collect(k: int, part: _Part) -> None:
        c = firsts[k]
        if part.Y is not None:
            if out.Y is None:  # now, not before the tasks go out: this takes a while
                out.Y = private_array((B, ny, N))
            out.Y[c : c + len(part.Y)] = part.Y
        if part.X is not None:
            if out.X is None:
                out.X = private_array((B, nx, N))
            out.X[c : c + len(part.X)] = part.X
        out.failures.extend(part.failures)
        out.summaries.update(part.summaries)

    run_on_executor(executor, _simulate_chunk, common, tasks, names, collect, progress)
    return out


def _forked(batch: _Batch, job: _Job, workers: int | None) -> _Gathered:
    """Run the batch's stacks in forked workers writing into shared memory."""
    block, T = batch.block, batch.T
    B, N = len(batch), T.size
    starts = range(0, B, STACK)
    out = _Gathered()
    nw = max(1, min(workers or os.cpu_count() or 1, len(starts)))
    if job.summary is None:
        out.Y = shared_array((B, block.noutputs, N))
        out.X = shared_array((B, block.nstates, N)) if job.return_states else None
    # build the runners before forking, so that every worker shares the compiled calls
    for constant in {batch.stack(c).constant for c in starts}:
        RUNNERS.get(block, T, batch.method, batch.codegen, constant, STACK)
    Y, X = out.Y, out.X
    for part in run_forked(lambda some: [_run_stacks(batch, some, job, Y, X)], starts, nw):
        out.failures.extend(part.failures)
        out.summaries.update(part.summaries)
    return out


def simulate_batch(
    sys: Any,
    timepts: Any,
    inputs: Any = 0,
    initial_state: Any = 0,
    params: Sequence[Mapping[str, Any]] | None = None,
    *,
    method: str | CVODES = "cvodes",
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    workers: int | None = None,
    executor: Any = None,
    errors: str = "raise",
    return_states: bool = False,
    summary: Callable[[ct.TimeResponseData], Any] | None = None,
    codegen: bool | None = None,
    progress: bool | None = None,
) -> BatchResponse:
    """Simulate many variants of one system, on all cores.

    The simulations are integrated :data:`STACK` at a time as one ODE, by
    one compiled CVODES integrator (no Python per step, nothing compiled
    twice; the tolerances are tightened so that each simulation's error test
    is at least as strict as alone), and the stacks are split between worker
    processes. A stack that fails is rerun one simulation at a time, so an
    error names the simulation it comes from.

    Parameters
    ----------
    sys : controlarm block or diagram
    timepts : array_like (N,)
    inputs : array_like
        Shared by all (as for :func:`simulate`) or one per simulation, shape
        (B, ninputs, N).
    initial_state : array_like
        Shared, or shape (B, nstates).
    params : sequence of dict, optional
        One parameter override per simulation (keys as for :func:`simulate`).
    method : "cvodes" or CVODES
        The integrator (batches stack simulations in CVODES).
    rtol, atol, max_steps : float, float, int, optional
        CVODES settings (looser defaults than :func:`simulate`, for speed:
        batches serve Monte Carlo studies and searches): 1e-6, 1e-8, 20000.
    workers : int, optional
        Worker processes (forked, writing into shared memory; default: all
        cores). 1 runs in this process.
    executor : concurrent.futures.Executor, optional
        Run the stacks on this executor instead (any object with
        ``submit(fn, *args)`` returning a future, such as a Dask
        ``distributed.Client``), in chunks of up to :data:`CHUNK` stacks. The
        compiled system, the grid and shared inputs go to every worker once;
        each chunk carries its own rows and returns its results as one block,
        gathered in order (from a Dask cluster straight from the workers,
        unless the client was made with ``direct_to_workers=False``). Not
        together with ``workers``.
    errors : {"raise", "mask"}
        ``"raise"`` (default): a failed simulation raises
        :class:`SimulationError` naming it. ``"mask"``: its rows are NaN,
        ``BatchResponse.failed`` marks it and ``BatchResponse.errors`` holds
        the reason; the other simulations are kept.
    return_states : bool
        Keep the states (memory: B x nstates x N floats).
    summary : callable, optional
        ``summary(response) -> value``, called in the worker on each
        simulation's ``control.TimeResponseData`` (not on failed ones); the
        values are kept in ``BatchResponse.summaries`` instead of the
        signals, so a batch of any size needs memory and transfer for its
        summaries only (a Monte Carlo study of 100,000 arms, a cluster). With
        an executor it must pickle (a module-level function or a
        ``functools.partial`` of one; Dask also takes lambdas).
    codegen : bool, optional
        As for :func:`simulate`.
    progress : bool, optional
        With an executor, a progress bar of the chunks on stderr (tqdm);
        None (default): when stderr is a terminal.

    Returns
    -------
    BatchResponse

    Raises
    ------
    SimulationError
        With ``errors="raise"``, for the first simulation that failed.

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> loop = controlarm.closed_loop(controlarm.planar_arm(),
    ...                               controlarm.pd(**controlarm.PAPER_GAINS["pd"]))
    >>> gains = [{"pd.kp": [k, k, k]} for k in (50.0, 100.0, 200.0)]
    >>> batch = controlarm.simulate_batch(loop, np.linspace(0, 2, 201), 1.0, params=gains)
    >>> len(batch), batch.outputs.shape
    (3, (3, 9, 201))
    """
    if isinstance(sys, SampledLoop):  # a continuous arm and a sampled controller
        if workers not in (None, 1) or executor is not None:
            raise ValueError("a sampled-data loop's batch runs in this process: no workers")
        return simulate_sampled_batch(
            sys, timepts, inputs, initial_state, params, method=method, rtol=rtol, atol=atol,
            max_steps=max_steps, errors=errors, return_states=return_states, summary=summary,
            codegen=codegen,
        )  # fmt: skip
    block, T, options = _check_options(
        sys, timepts, method=method, rtol=rtol, atol=atol, max_steps=max_steps,
        workers=workers, executor=executor, errors=errors,
    )  # fmt: skip
    batch, overrides, U, U_shared = _make_batch(
        block, T, options, codegen, inputs, initial_state, params
    )
    B = len(batch)
    job = _Job(return_states, errors == "mask", summary)
    if executor is not None:
        out = _on_executor(batch, job, executor, U_shared, progress)
    else:
        out = _forked(batch, job, workers)
    out.failures.sort()
    reasons: list[str | None] = [None] * B
    for k, msg in out.failures:
        reasons[k] = msg
    return BatchResponse(
        time=T,
        outputs=out.Y,
        states=out.X,
        inputs=U,
        params=overrides,
        output_labels=tuple(block.outputs),
        state_labels=tuple(block.states),
        input_labels=tuple(block.inputs),
        sysname=getattr(sys, "name", block.name),
        errors=tuple(reasons),
        summaries=None if summary is None else tuple(out.summaries.get(k) for k in range(B)),
    )
