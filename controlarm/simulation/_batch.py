"""Many simulations of one system: stacked in CVODES, spread over workers or an executor."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ..blocks import SymbolicBlock, compile_system
from ._inputs import as_grid, as_inputs, as_state, input_segments
from ._methods import CVODES, method_options
from ._parallel import Failure, run_forked, run_on_executor, shared_array
from ._runner import RUNNERS, Stack, run_stack

__all__ = ["CHUNK", "STACK", "BatchResponse", "simulate_batch"]

STACK = 8
"""Simulations that :func:`simulate_batch` integrates together, as one ODE in
one CVODES instance (tolerances divided by the square root of the count, so
that each one's error test is at least as strict as alone)."""

CHUNK = 16
"""Stacks per task that :func:`simulate_batch` hands to an executor."""

ERRORS = ("raise", "mask")


@dataclass(frozen=True, eq=False)
class BatchResponse:
    """Responses of one system to many parameter sets, inputs or initial states.

    Attributes
    ----------
    time : ndarray (N,)
    outputs : ndarray (B, noutputs, N)
    states : ndarray (B, nstates, N) or None
        Only with ``return_states=True``.
    inputs : ndarray (B, ninputs, N)
    params : tuple of dict
        The parameter overrides of each simulation.
    output_labels, state_labels, input_labels : tuple of str
    sysname : str
    errors : tuple of (str or None)
        Why each simulation failed (``errors="mask"``), None where it did not.
    failed : ndarray of bool (B,)
        Which simulations failed (their rows are NaN).

    Indexing gives the k-th response as a ``control.TimeResponseData``, so
    :func:`controlarm.step_metrics` and plots take it unchanged.
    """

    time: np.ndarray
    outputs: np.ndarray
    states: np.ndarray | None
    inputs: np.ndarray
    params: tuple[dict, ...]
    output_labels: tuple[str, ...]
    state_labels: tuple[str, ...]
    input_labels: tuple[str, ...]
    sysname: str
    errors: tuple[str | None, ...] = ()

    @property
    def failed(self) -> np.ndarray:
        """Which simulations failed (``errors="mask"``); their rows are NaN."""
        if not self.errors:
            return np.zeros(len(self), dtype=bool)
        return np.array([e is not None for e in self.errors], dtype=bool)

    def __len__(self) -> int:
        return self.outputs.shape[0]

    def __getitem__(self, k: int) -> ct.TimeResponseData:
        k = range(len(self))[k]
        return ct.TimeResponseData(
            self.time,
            self.outputs[k],
            None if self.states is None else self.states[k],
            self.inputs[k],
            params=self.params[k],
            output_labels=list(self.output_labels),
            input_labels=list(self.input_labels),
            state_labels=list(self.state_labels) if self.states is not None else None,
            sysname=self.sysname,
            title=f"Input/output response for {self.sysname}",
        )

    def __iter__(self):
        return (self[k] for k in range(len(self)))


def _batch_size(*sizes: int | None) -> int:
    given = {s for s in sizes if s is not None}
    if len(given) > 1:
        raise ValueError(f"batched arguments disagree on the batch size: {sorted(given)}")
    return given.pop() if given else 1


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

    def part(self, c: int, n: int) -> _Batch:
        """Simulations ``c`` to ``c + n`` as a batch of their own (for an executor)."""
        s = slice(c, c + n)
        return _Batch(
            self.block,
            self.T,
            self.method,
            self.codegen,
            list(self.inputs[s]),
            list(self.segments[s]),
            self.x0[s],
            self.p[s],
            self.shared_inputs,
            self.first + c,
        )


def _run_stacks(
    batch: _Batch,
    starts: Sequence[int],
    Y: np.ndarray,
    X: np.ndarray | None,
    mask: bool,
) -> list[Failure]:
    """Run the stacks of ``batch`` that begin at ``starts`` into ``Y`` and ``X``
    (one row per simulation of the batch); the failures, by simulation index."""
    B = len(batch)
    ny, nx, N = batch.block.noutputs, batch.block.nstates, batch.T.size
    pad_Y = np.empty((STACK, ny, N))
    pad_X = np.empty((STACK, nx, N)) if X is not None else None
    failures: list[Failure] = []
    for j, c in enumerate(starts):
        stack = batch.stack(c)
        n = min(STACK, B - c)
        whole = n == STACK
        Yc = Y[c : c + STACK] if whole else pad_Y
        Xc = (X[c : c + STACK] if whole else pad_X) if X is not None else None
        runner = RUNNERS.get(
            batch.block, batch.T, batch.method, batch.codegen, stack.constant, STACK
        )

        def failed(k: int, msg: str, c: int = c, n: int = n) -> None:
            if k < n:  # not a padding copy
                failures.append((batch.first + c + k, msg))

        run_stack(
            runner,
            stack,
            Yc,
            Xc,
            copy_inputs=j == 0 or not batch.shared_inputs,  # shared inputs: once per worker
            failures=failed if mask else None,
        )
        if not whole:
            Y[c : c + n] = pad_Y[:n]
            if X is not None:
                X[c : c + n] = pad_X[:n]
    return failures


def _simulate_chunk(
    job: tuple[_Batch, bool, bool],
) -> tuple[np.ndarray, np.ndarray | None, list[Failure]]:
    """An executor's task: every stack of a part of a batch, results returned."""
    batch, return_states, mask = job
    B, N = len(batch), batch.T.size
    Y = np.empty((B, batch.block.noutputs, N))
    X = np.empty((B, batch.block.nstates, N)) if return_states else None
    failures = _run_stacks(batch, range(0, B, STACK), Y, X, mask)
    return Y, X, failures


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
    codegen: bool | None = None,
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
        ``distributed.Client``), in chunks of :data:`CHUNK` stacks; each
        chunk carries the compiled system and returns its results, gathered
        in order. Not together with ``workers``.
    errors : {"raise", "mask"}
        ``"raise"`` (default): a failed simulation raises
        :class:`SimulationError` naming it. ``"mask"``: its rows are NaN,
        ``BatchResponse.failed`` marks it and ``BatchResponse.errors`` holds
        the reason; the other simulations are kept.
    return_states : bool
        Keep the states (memory: B x nstates x N floats).
    codegen : bool, optional
        As for :func:`simulate`.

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
    block = compile_system(sys)
    T = as_grid(timepts)
    N = T.size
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
    U_in = np.asarray(inputs, dtype=float)
    X_in = np.asarray(initial_state, dtype=float)
    B = _batch_size(
        None if params is None else len(params),
        U_in.shape[0] if U_in.ndim == 3 else None,
        X_in.shape[0] if X_in.ndim == 2 else None,
    )
    params = tuple(dict(p) for p in params) if params is not None else ({},) * B
    P = (
        np.column_stack([block.param_vector(p) for p in params])
        if block.nparams
        else np.zeros((0, B))
    )
    if U_in.ndim == 3:
        U = np.stack([as_inputs(u, block, N) for u in U_in])
        U_shared = None
    else:
        U_shared = as_inputs(U_in, block, N)
        U = np.broadcast_to(U_shared, (B, block.ninputs, N))
    if X_in.ndim == 2:
        X0 = np.column_stack([as_state(x, block) for x in X_in])
    else:
        X0 = np.repeat(as_state(initial_state, block)[:, None], B, axis=1)
    shared = U_shared is not None
    if shared:
        segments = [input_segments(T, U_shared)] * B
        per_sim = [U_shared] * B  # the same object: copied into the runner once
    else:
        segments = [input_segments(T, u) for u in U]
        per_sim = list(U)
    batch = _Batch(block, T, options, codegen, per_sim, segments, X0.T, P.T, shared)
    ny, nx = block.noutputs, block.nstates
    starts = range(0, B, STACK)
    mask = errors == "mask"
    if executor is not None:
        size = CHUNK * STACK
        jobs = [(batch.part(c, min(size, B - c)), return_states, mask) for c in range(0, B, size)]
        parts = run_on_executor(executor, _simulate_chunk, jobs)
        Y = np.concatenate([y for y, _, _ in parts])
        X = np.concatenate([x for _, x, _ in parts]) if return_states else None
        failures = sorted(f for _, _, fs in parts for f in fs)
    else:
        nw = max(1, min(workers or os.cpu_count() or 1, len(starts)))
        Y = shared_array((B, ny, N))
        X = shared_array((B, nx, N)) if return_states else None
        # build the runners before forking, so that every worker shares the compiled calls
        for constant in {batch.stack(c).constant for c in starts}:
            RUNNERS.get(block, T, options, codegen, constant, STACK)
        failures = run_forked(lambda part: _run_stacks(batch, part, Y, X, mask), starts, nw)
    reasons: list[str | None] = [None] * B
    for k, msg in failures:
        reasons[k] = msg
    return BatchResponse(
        T,
        Y,
        X,
        U,
        params,
        tuple(block.outputs),
        tuple(block.states),
        tuple(block.inputs),
        getattr(sys, "name", block.name),
        tuple(reasons),
    )
