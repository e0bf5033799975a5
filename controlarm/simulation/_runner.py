"""Running simulations: compiled calls bound to numpy buffers, and their checks.

A :class:`Runner` owns the buffers of one system on one grid with one
method and integrates a stack of simulations in two compiled calls. The
runners that calls keep between them live in one visible pool,
:data:`RUNNERS`, bounded in memory. :func:`run_stack` adds the checks of
:func:`~controlarm.simulate`: a failed or non-finite stack is rerun one
simulation at a time, so that an error names the one that failed.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock
from ..blocks._buffer import BoundFunction
from ._integrators import (
    chunk_sizes,
    cvodes_integrator,
    lazy_maps,
    ode_lazy,
    output_lazy,
    output_maps,
    rk4_interval,
    rk4_lazy,
)
from ._interrupt import interruptible
from ._methods import CVODES, RK4, Method

__all__ = [
    "RUNNERS",
    "Runner",
    "RunnerPool",
    "SimulationError",
    "Stack",
    "check_finite",
    "run_stack",
]

_BLOWUP = 1e8


class SimulationError(RuntimeError):
    """An integration failed or a signal became non-finite or unbounded."""

    __module__ = "controlarm.simulation"  # where users import it from (tracebacks say so)


class Runner:
    """Simulations of one system on one grid in two compiled calls: integrate, then outputs.

    The integrator writes the states time-major (one row per grid point)
    into an array that the output function reads in place; one numpy copy
    transposes the outputs into the caller's array (faster than generated
    C at it). No Python and no copy per step or per output point.
    ``stack`` simulations run together as one ODE (see
    :data:`~controlarm.simulation.STACK`).

    With ``constant`` inputs (``a + b t`` with the same ``a`` and ``b`` over
    the whole grid) CVODES takes them as parameters, which spares it a
    restart at every output time.

    ``lazy`` (with ``codegen=None``): the functions of
    :func:`~._integrators.ode_lazy` (or :func:`~._integrators.rk4_lazy`) and
    :func:`~._integrators.output_lazy`, on the virtual machine while a large
    library builds in the background; :attr:`outdated` says when it is built,
    and :class:`RunnerPool` then builds the runner again, compiled. The
    results are the same to the bit (:func:`~controlarm.blocks._background.vm_twin`).

    Attributes
    ----------
    block, T, method, codegen, constant, stack, lazy
        What the runner was built for (``T`` read-only).
    ode : casadi.Function or None
        The right-hand side CVODES integrates (None for RK4 and stateless systems).
    grid : bytes
        The bytes of ``T``, which ``T`` reads: the one copy of the grid that
        the runner, its key in :data:`RUNNERS` and the integrator's cache share.
    XT : ndarray (N, stack * nstates)
        The states of the last call, time-major.
    """

    def __init__(
        self,
        block: SymbolicBlock,
        T: np.ndarray,
        method: Method,
        codegen: bool | None,
        constant: bool,
        stack: int = 1,
        lazy: bool = False,
    ):
        N, K = T.size, stack
        nx, nu, npar = block.nstates, block.ninputs, block.nparams
        self.block, self.method, self.codegen = block, method, codegen
        self.constant, self.stack = constant, K
        self.lazy = lazy = lazy and codegen is None
        self._pending = []  # the lazy libraries not yet built when this runner was
        self.ode: ca.Function | None = None
        self.grid = np.ascontiguousarray(T, dtype=float).tobytes()
        self.T = np.frombuffer(self.grid)
        self.XT = np.zeros((N, K * nx))  # the states, time-major
        self.YT = np.zeros((N, K * block.noutputs))  # the outputs, time-major
        self.UT = np.zeros((N, K * nu))
        self.x0 = np.zeros((K, nx))
        self._integrate = None
        if nx and isinstance(method, RK4):
            if K != 1:
                raise ValueError("rk4 runs one simulation at a time")
            if lazy:
                lib = rk4_lazy(block, method.substeps)
                self._pending.append(lib)
                interval = lib.functions()[0]
            else:
                interval = rk4_interval(block, method.substeps, codegen)
            step = interval.mapaccum("rk4", N - 1, [0], [0])
            self.p = np.zeros((1, npar))
            self._P = np.zeros((N - 1, npar))
            self._integrate = BoundFunction(step)
            self._integrate.arg("x", self.x0)
            self._integrate.arg("u0", self.UT[:-1])
            self._integrate.arg("u1", self.UT[1:])
            self._integrate.arg("t", self.T[:-1])
            self._integrate.arg("h", np.diff(self.T))
            self._integrate.arg("p", self._P)
        elif nx:
            if lazy:
                lib = ode_lazy(block, K)
                self._pending.append(lib)
                self.ode = lib.functions()[0]
            F = cvodes_integrator(block, self.grid, method, codegen, constant, K, self.ode)
            self._integrate = BoundFunction(F)
            if constant:  # p = [a, b of each; parameters of each]
                pfull = np.zeros(K * (2 * nu + npar))
                self._ab = pfull[: 2 * nu * K].reshape(K, 2 * nu)
                self.p = pfull[2 * nu * K :].reshape(K, npar)
                self._integrate.arg("p", pfull)
            else:  # u = [a, b of each], per interval
                self._ab = np.zeros((N - 1, K, 2 * nu))
                self.p = np.zeros((K, npar))
                self._integrate.arg("u", self._ab)
                self._integrate.arg("p", self.p)
            self._integrate.arg("x0", self.x0)
            for name in F.name_in():  # unused inputs (z0, adjoint seeds) stay zero
                if name not in ("x0", "p", "u") and F.nnz_in(name):
                    self._integrate.arg(name, np.zeros(F.nnz_in(name)))
        else:
            self.p = np.zeros((K, npar))
        if self._integrate is not None:
            self._integrate.res("xf", self.XT[1:])
        if lazy:
            self._pending.append(output_lazy(block, K))
            maps = lazy_maps(block, K)
        else:
            maps = output_maps(block, codegen, K)
        self._outputs = ChunkedOutputs(maps, self.T, self.XT, self.UT, self.p, self.YT)
        self._pending = [lib for lib in self._pending if lib.library is not None]
        self._pending = [lib for lib in self._pending if not lib.compiled]

    @property
    def outdated(self) -> bool:
        """Whether a library this runner evaluates on the virtual machine is now built."""
        return any(lib.compiled for lib in self._pending)

    @property
    def nbytes(self) -> int:
        """Memory held by the runner's buffers."""
        return (
            self.XT.nbytes + self.YT.nbytes + self.UT.nbytes + self.T.nbytes + self._outputs.nbytes
        )

    def __call__(
        self,
        stack: Stack,
        Y: np.ndarray,
        X: np.ndarray | None = None,
        copy_inputs: bool = True,
    ) -> None:
        """Simulate the ``stack``; write the outputs into ``Y`` (stack, noutputs, N)
        and, if given, the states into ``X`` (stack, nstates, N). The states
        stay in :attr:`XT` until the next call. ``copy_inputs=False`` keeps
        the inputs of the previous call (a batch with shared inputs)."""
        K = self.stack
        self.x0[:] = stack.x0
        self.p[:] = stack.p
        U = stack.inputs
        if copy_inputs and self.UT.size:
            self.UT.reshape(-1, K, U[0].shape[0])[:] = np.stack(U, axis=2).transpose(1, 2, 0)
        self.XT[0] = self.x0.reshape(-1)
        if self._integrate is not None:
            if isinstance(self.method, RK4):
                self._P[:] = self.p[0]
            elif self.constant:
                self._ab[:] = [s[1][:, 0] for s in stack.segments]
            else:
                self._ab[:] = np.stack([s[1] for s in stack.segments], axis=2).transpose(1, 2, 0)
            with interruptible():
                self._integrate.eval()
        self._outputs.eval()
        np.copyto(Y.reshape(-1, self.YT.shape[0]), self.YT.T)
        if X is not None:
            nx = self.x0.shape[1]
            for k in range(K):
                X[k] = self.XT[:, k * nx : (k + 1) * nx].T


class ChunkedOutputs:
    """The outputs over a grid from compiled maps of a few fixed sizes.

    Each call reads the runner's arrays in place and writes the outputs in
    place (their rows are contiguous): full chunks of the largest size, then
    the tail as the last rows of the grid by the smallest map that covers it
    (overlapping the previous chunk, whose rows it computes again to the same
    values); a grid shorter than the smallest map goes through scratch
    arrays. The compiled functions do not depend on the grid's length, so a
    new grid compiles nothing and no library of its size is kept.

    Each map size used has one bound call, whose work buffer (CasADi's
    ``sz_w``, proportional to the map's size) serves all its chunks: the
    chunks of a long grid rebind its rows in turn rather than each holding a
    buffer of its own, so the runner's memory beyond its arrays does not
    grow with the grid.
    """

    def __init__(
        self,
        maps: Mapping[int, ca.Function],
        T: np.ndarray,
        XT: np.ndarray,
        UT: np.ndarray,
        p: np.ndarray,
        YT: np.ndarray,
    ) -> None:
        self.T, self.XT, self.UT, self.YT = T, XT, UT, YT
        N = T.size
        chunk = max(maps)
        full = N // chunk
        tail = N - full * chunk
        self._calls: dict[int, BoundFunction] = {}  # one per map size used
        self._rows: dict[int, slice] = {}  # the rows each is bound to
        self._chunks: list[tuple[int, slice]] = []  # (map size, rows), in order
        self._scratch: list[np.ndarray] = []
        for k in range(full):
            self._call(maps, chunk, p)
            self._chunks.append((chunk, slice(k * chunk, (k + 1) * chunk)))
        if tail:
            size = min(n for n in chunk_sizes() if n >= tail and n in maps)
            if size <= N:
                self._call(maps, size, p)
                self._chunks.append((size, slice(N - size, N)))
            else:  # a grid shorter than the smallest map
                self._scratch = [np.zeros((size, *a.shape[1:])) for a in (T, XT, UT, YT)]
                f = self._call(maps, size, p)
                for i, a in enumerate(self._scratch[:3]):
                    f.arg(i, a)
                f.res(0, self._scratch[3])
                self._tail = f
        for size, rows in self._chunks:  # a size used once is never bound again
            self._bind(size, rows)

    def _call(self, maps: Mapping[int, ca.Function], size: int, p: np.ndarray) -> BoundFunction:
        if size not in self._calls:
            f = BoundFunction(maps[size])
            f.arg(3, p)
            self._calls[size] = f
        return self._calls[size]

    def _bind(self, size: int, rows: slice) -> BoundFunction:
        f = self._calls[size]
        if self._rows.get(size) != rows:
            f.arg(0, self.T[rows])
            f.arg(1, self.XT[rows])
            f.arg(2, self.UT[rows])
            f.res(0, self.YT[rows])
            self._rows[size] = rows
        return f

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self._scratch)

    def eval(self) -> None:
        """Fill ``YT`` from ``T``, ``XT``, ``UT`` and ``p``."""
        for size, rows in self._chunks:
            self._bind(size, rows).eval()
        if self._scratch:
            n = self.T.size
            t, x, u, y = self._scratch
            t[:n] = self.T
            x[:n] = self.XT
            u[:n] = self.UT
            self._tail.eval()
            self.YT[:] = y[:n]


class RunnerPool:
    """The runners kept between calls, least recently used evicted first.

    A runner holds buffers the size of its grid, so the pool is bounded by
    the memory of its runners (``max_bytes``) rather than by their number;
    a runner larger than that is built, used and not kept. A runner is not
    thread-safe, so each thread gets its own (a forked worker finds those of
    the thread that forked it).
    """

    def __init__(self, max_bytes: int = 256 * 2**20):
        self.max_bytes = int(max_bytes)
        self._runners: OrderedDict[tuple, Runner] = OrderedDict()
        self._lock = threading.Lock()

    def get(
        self,
        block: SymbolicBlock,
        T: np.ndarray,
        method: Method,
        codegen: bool | None,
        constant: bool,
        stack: int = 1,
        lazy: bool = False,
    ) -> Runner:
        """The runner for these settings, built on first use (and again once the
        libraries a ``lazy`` one runs on the virtual machine are built)."""
        key = (threading.get_ident(), block, T.tobytes(), method, codegen, constant, stack, lazy)
        with self._lock:
            runner = self._runners.get(key)
            if runner is not None and not runner.outdated:
                self._runners.move_to_end(key)
                return runner
        runner = Runner(block, T, method, codegen, constant, stack, lazy)
        if runner.nbytes <= self.max_bytes:
            key = (*key[:2], runner.grid, *key[3:])  # the runner's copy of the grid, not a second
            with self._lock:
                self._runners[key] = runner
                while sum(r.nbytes for r in self._runners.values()) > self.max_bytes:
                    self._runners.popitem(last=False)
        return runner

    def clear(self) -> None:
        """Drop every kept runner."""
        with self._lock:
            self._runners.clear()

    def __len__(self) -> int:
        return len(self._runners)


RUNNERS = RunnerPool()
"""The pool :func:`~controlarm.simulate` and :func:`~controlarm.simulate_batch` keep
their runners in (256 MB of buffers at most)."""


@dataclass(frozen=True, eq=False)
class Stack:
    """Simulations integrated together, one entry (row) each.

    Attributes
    ----------
    inputs : sequence of ndarray (ninputs, N)
    segments : sequence of (bool, ndarray)
        The inputs as ``a + b t`` per interval
        (:func:`~controlarm.simulation._inputs.input_segments`).
    x0 : ndarray (K, nstates)
    p : ndarray (K, nparams)
    labels : sequence of str
        Names the simulations in error messages, e.g. ``" (simulation 3)"``.
    """

    inputs: Sequence[np.ndarray]
    segments: Sequence[tuple[bool, np.ndarray]]
    x0: np.ndarray
    p: np.ndarray
    labels: Sequence[str]

    def __len__(self) -> int:
        return len(self.inputs)

    @property
    def constant(self) -> bool:
        """Whether every simulation's inputs are the same over the whole grid."""
        return all(s[0] for s in self.segments)

    def one(self, k: int) -> Stack:
        """The ``k``-th simulation alone."""
        s = slice(k, k + 1)
        return Stack(self.inputs[s], self.segments[s], self.x0[s], self.p[s], self.labels[s])


def run_stack(
    runner: Runner,
    stack: Stack,
    Y: np.ndarray,
    X: np.ndarray | None = None,
    *,
    copy_inputs: bool = True,
    pool: RunnerPool = RUNNERS,
    failures: Callable[[int, str], None] | None = None,
) -> None:
    """Run a stack with the checks of :func:`~controlarm.simulate`, into ``Y`` and ``X``.

    If a stack of several fails, its simulations are rerun one by one, so
    that an error names the one that failed and the others still finish.
    A failed simulation raises :class:`SimulationError`; with ``failures``
    it is reported there instead (``failures(k, message)``, ``k`` its row in
    the stack) and its rows of ``Y`` and ``X`` are NaN.
    """
    K = len(stack)
    try:
        runner(stack, Y, X, copy_inputs)
        failed = None
    except RuntimeError as exc:
        failed = exc
    if K > 1:
        if failed is not None or not (finite(runner.XT) and finite(Y)):
            for k in range(K):
                one = stack.one(k)
                single = pool.get(
                    runner.block, runner.T, runner.method, runner.codegen, one.constant, 1
                )
                report = None if failures is None else (lambda _j, msg, k=k: failures(k, msg))
                run_stack(
                    single,
                    one,
                    Y[k : k + 1],
                    None if X is None else X[k : k + 1],
                    pool=pool,
                    failures=report,
                )
        return
    try:
        if failed is not None:
            if isinstance(runner.method, RK4):  # no solver failure to locate: CasADi's message
                msg = f"integration of {runner.block.name!r} failed: {failed}"
            else:
                msg = _cvodes_failure(runner, runner.method, stack, failed)
            raise SimulationError(msg + stack.labels[0]) from None
        check_finite(runner.XT.T, runner.T, runner.block.states, "state" + stack.labels[0])
        check_finite(Y[0], runner.T, runner.block.outputs, "output" + stack.labels[0])
    except SimulationError as exc:
        if failures is None:
            raise
        Y[0] = np.nan
        if X is not None:
            X[0] = np.nan
        failures(0, str(exc))


def finite(X: np.ndarray) -> bool:
    """Whether every entry is finite and at most 1e8 in magnitude.

    max and min, not a BLAS dot product: BLAS thread pools stall in forked
    workers.
    """
    flat = np.ravel(X, order="K")  # a view for C- and F-ordered arrays
    return flat.size == 0 or bool(flat.max() <= _BLOWUP and flat.min() >= -_BLOWUP)  # NaN: False


def check_finite(X: np.ndarray, T: np.ndarray, labels: Sequence[str], kind: str) -> None:
    """Raise if an entry of ``X`` (signals x times) is non-finite or above 1e8."""
    if finite(X):
        return
    bad = ~np.isfinite(X) | (np.abs(X) > _BLOWUP)
    if bad.any():
        k = int(np.argmax(bad.any(axis=0)))
        i = int(np.argmax(bad[:, k]))
        what = "non-finite" if not np.isfinite(X[i, k]) else "unbounded"
        raise SimulationError(
            f"{kind} {labels[i]!r} became {what} "
            f"({X[i, k]:.3g}) at t = {T[k]:.6g} s; the system is unstable or the step too large"
        )


def _cvodes_failure(runner: Runner, method: CVODES, stack: Stack, exc: Exception) -> str:
    """Locate a CVODES failure of a single simulation to one interval of the grid by bisection."""
    flag = re.search(r"(CV_[A-Z_]+)", str(exc))
    reason = flag.group(1) if flag else "integrator error"
    block, T, X0, p = runner.block, runner.T, stack.x0[0], stack.p[0]
    ab = stack.segments[0][1]
    good, bad = 1, T.size  # T[:good] integrates, T[:bad] fails
    last = X0
    # failing runs spend all their steps: bisect with fewer
    short = CVODES(method.rtol, method.atol, min(method.max_steps, 2000))
    while bad - good > 1:
        mid = (good + bad) // 2
        F = cvodes_integrator(
            block, T[:mid].tobytes(), short, runner.codegen, False, 1, runner.ode
        )
        try:
            with interruptible():
                last = np.array(F(x0=X0, u=ab[:, : mid - 1], p=p)["xf"])[:, -1]
            good = mid
        except RuntimeError:
            bad = mid
    i = int(np.argmax(np.abs(last)))
    return (
        f"integration of {block.name!r} failed between t = {T[good - 1]:.6g} s and "
        f"t = {T[good]:.6g} s ({reason}); the largest state there is "
        f"{block.states[i]!r} = {last[i]:.3g}: the system is diverging or singular"
    )
