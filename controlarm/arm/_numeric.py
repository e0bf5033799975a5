"""The arm's numeric methods at compiled speed: :class:`NumericCalls`.

``arm.forward_dynamics(q, qd, tau)`` called as ``fn(q, qd, tau, theta)``
costs about 150 us on a 6-joint arm, nearly all of it CasADi's conversions
of numpy arrays to ``DM`` and back and the virtual machine; the compiled
function evaluated in place costs 2-4 us. Here each model function is
evaluated through buffers bound to its memory
(:class:`~controlarm.blocks._buffer.BoundFunction`: no conversion), and once
a function is hot (:data:`HOT` points evaluated, by any arm of its model) its
library is built in the background
(:func:`~controlarm.blocks._background.compile_lazily`) and used from then
on: a method called a few times never starts a compiler, one called in a
loop runs compiled a few seconds later. Compiled and virtual machine give the
same values (the same algorithm, in the same order).

Many points at once (arrays of shape (N, n)) go through ``fn.map(size)`` of
the current function in chunks of powers of two up to :data:`CHUNK`, each
map built once per function and size.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ..blocks._background import LazyLibrary, compile_lazily
from ..blocks._buffer import BoundFunction
from ..blocks._codegen import find_compiler
from ._model import ArmModel

__all__ = ["CHUNK", "HOT", "NumericCalls", "compile_now", "shared_entry"]

HOT = 200
"""Points a model function evaluates (over all arms of its model) before its
library is built in the background."""

CHUNK = 256
"""Largest number of points per call of a mapped function."""

_RECHECK = 0.2  # s between looks for a library under way
_ident = threading.get_ident
_ndarray = np.ndarray


class _Entry:
    """One model function: dense, counted, compiled once hot."""

    def __init__(self, fn: ca.Function):
        self.vm = _dense(fn)
        self.names = tuple(fn.name_in()[:-1])
        self.shape = (fn.size1_out(0), fn.size2_out(0))
        self.points = 0
        self.lib: LazyLibrary | None = None
        self.compiled: ca.Function | None = None
        self._next = 0.0
        self._maps: dict[tuple[int, int], ca.Function] = {}

    def current(self, points: int) -> ca.Function:
        """The function to evaluate now (compiled once its library is built)."""
        if self.compiled is not None:
            return self.compiled
        if self.lib is None:
            self.points += points
            if self.points >= HOT and find_compiler() is not None:
                self.lib = compile_lazily([self.vm], name="", limit=0)
            return self.vm
        now = time.monotonic()
        if now >= self._next:
            self._next = now + _RECHECK
            if self.lib.compiled:
                self.compiled = self.lib.functions()[0]
                return self.compiled
        return self.vm

    def mapped(self, fn: ca.Function, size: int) -> ca.Function:
        """``fn`` over ``size`` points, ``theta`` shared (built once)."""
        key = (id(fn), size)
        m = self._maps.get(key)
        if m is None:
            last = fn.n_in() - 1
            m = self._maps[key] = fn.map(f"{fn.name()}_{size}", "serial", size, [last], [], {})
        return m


def shared_entry(shared: dict[int, tuple[ca.Function, _Entry]], fn: ca.Function) -> _Entry:
    """``fn``'s entry in ``shared`` (an :class:`~controlarm.arm.ArmModel`'s ``numeric``,
    so that the arms of one model share it and it goes with the model), made on first use."""
    hit = shared.get(id(fn))
    if hit is None or hit[0] is not fn:
        hit = shared[id(fn)] = (fn, _Entry(fn))
    return hit[1]


def _dense(fn: ca.Function) -> ca.Function:
    """``fn`` with dense outputs (structural zeros as zeros), the same algorithm."""
    if all(fn.sparsity_out(i).is_dense() for i in range(fn.n_out())):
        return fn
    args: list[Any] = list(fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in())
    outs: list[Any] = [ca.densify(o) for o in fn.call(args)]
    return ca.Function(fn.name(), args, outs, fn.name_in(), fn.name_out())


class _Bound:
    """A function bound to numpy buffers: its inputs but the last (``theta``, set once)."""

    def __init__(self, fn: ca.Function, theta: np.ndarray, points: int = 1):
        self.fn = fn
        self._call = BoundFunction(fn)
        n_args = fn.n_in() - 1
        self.ins = [np.zeros(fn.nnz_in(i)) for i in range(n_args)]
        for i, buf in enumerate(self.ins):
            self._call.arg(i, buf)
        self._call.arg(n_args, np.ascontiguousarray(theta, dtype=float))
        self.out = np.zeros(fn.nnz_out(0))
        self._call.res(0, self.out)
        self.eval = self._call.eval
        self.points = points


class _Point:
    """One function at one point, for one arm in one thread: the methods' fast path."""

    __slots__ = ("bound", "entry", "ev", "final", "fn", "ins", "live", "thread", "views")

    def __init__(self, fn: ca.Function, entry: _Entry, theta: np.ndarray):
        self.fn, self.entry = fn, entry
        self.thread = threading.get_ident()
        self.live: ca.Function | None = None
        self.refresh(theta, 0)

    def refresh(self, theta: np.ndarray, points: int = 1) -> None:
        """Count the points; bind the compiled function once it is there."""
        current = self.entry.current(points)
        if current is not self.live:
            self.bound = bound = _Bound(current, theta)  # kept: it owns the memory
            self.live, self.ins, self.ev = current, bound.ins, bound.eval
            nrow, ncol = self.entry.shape
            self.views = (bound.out, bound.out.reshape(ncol, nrow).T)  # flat; column-major
        self.final = self.entry.compiled is not None


def _fill(ins: list[np.ndarray], args: Sequence[Any], shape: tuple[int]) -> bool:
    """Copy ``args`` into the buffers ``ins`` if each is one state of that ``shape``.

    Written out for up to three arguments (more go the general path): a loop
    over ``zip`` costs more than the compiled evaluation itself. ``buf[...] =
    a`` casts as ``np.asarray(a, dtype=float)`` would (and is faster than
    ``buf[:] = a``)."""
    k = len(args)
    if k != len(ins):
        return False
    a = args[0]
    if a.__class__ is not _ndarray:
        a = np.asarray(a, dtype=float)
    if a.shape != shape:
        return False
    if k == 1:
        ins[0][...] = a
        return True
    b = args[1]
    if b.__class__ is not _ndarray:
        b = np.asarray(b, dtype=float)
    if b.shape != shape:
        return False
    if k == 2:
        ins[0][...] = a
        ins[1][...] = b
        return True
    if k > 3:
        return False  # the general path
    c = args[2]
    if c.__class__ is not _ndarray:
        c = np.asarray(c, dtype=float)
    if c.shape != shape:
        return False
    ins[0][...] = a
    ins[1][...] = b
    ins[2][...] = c
    return True


class NumericCalls:
    """An arm's model functions evaluated with its ``theta``, one point or many.

    Not shared between threads: each thread gets its own buffers.

    Parameters
    ----------
    theta : ndarray
        The arm's physical parameter vector (the functions' last input).
    n : int
        Number of joints (the length of every other input).
    shared : dict
        Where the functions' entries (their counts, libraries and maps) are
        kept for every arm of the model: the model's ``numeric``.
    """

    def __init__(self, theta: np.ndarray, n: int, shared: dict[int, tuple[ca.Function, _Entry]]):
        self._shared = shared
        self._theta = np.array(theta, dtype=float)
        self._n = n
        self._shape = (n,)
        self._bound: dict[tuple[int, int, int], _Bound] = {}
        self._entries: dict[int, tuple[ca.Function, _Entry]] = {}  # by id: a SWIG hash costs 1 us
        self._points: dict[int, _Point] = {}

    def _get(self, entry: _Entry, fn: ca.Function, size: int) -> _Bound:
        key = (id(fn), size, threading.get_ident())
        bound = self._bound.get(key)
        if bound is None or bound.fn is not fn:
            target = fn if size == 1 else entry.mapped(fn, size)
            bound = self._bound[key] = _Bound(target, self._theta, size)
            bound.fn = fn
        return bound

    def __call__(self, fn: ca.Function, args: Sequence[object], matrix: bool) -> np.ndarray:
        """``fn(*args, theta)``, each argument of shape (n,) or (N, n).

        Returns
        -------
        ndarray
            One point: (nrow, ncol) if ``matrix`` else flat; N points: (N, nrow,
            ncol) or (N, nrow * ncol).
        """
        slot = self._points.get(id(fn))
        if slot is not None and slot.fn is fn and slot.thread == _ident():
            if not slot.final:
                slot.refresh(self._theta)
            if _fill(slot.ins, args, self._shape):
                slot.ev()
                return slot.views[matrix].copy()
        return self._general(fn, args, matrix)

    def _general(self, fn: ca.Function, args: Sequence[object], matrix: bool) -> np.ndarray:
        known = self._entries.get(id(fn))
        if known is None or known[0] is not fn:
            known = self._entries[id(fn)] = (fn, shared_entry(self._shared, fn))
        entry = known[1]
        arrays = [np.asarray(a, dtype=float) for a in args]
        shape = self._shape
        if len(arrays) == len(entry.names) and all(a.shape == shape for a in arrays):
            slot = self._points.get(id(fn))
            if slot is None or slot.fn is not fn:  # this thread's from now on
                self._points[id(fn)] = _Point(fn, entry, self._theta)
            return self.point(entry, arrays, matrix)
        n = self._n
        if len(arrays) != len(entry.names):
            raise TypeError(f"expected {len(entry.names)} arguments, got {len(arrays)}")
        batch = set()
        for name, arr in zip(entry.names, arrays, strict=True):
            if arr.shape[-1:] != shape or arr.ndim > 2:
                raise ValueError(f"{name} must have shape ({n},) or (N, {n}), got {arr.shape}")
            if arr.ndim == 2:
                batch.add(arr.shape[0])
        if len(batch) > 1:
            raise ValueError(f"batched arguments must have the same length, got {sorted(batch)}")
        return self.batch(entry, arrays, batch.pop(), matrix)

    def point(self, entry: _Entry, arrays: Sequence[np.ndarray], matrix: bool) -> np.ndarray:
        """The entry's function at one point: (nrow, ncol) if ``matrix`` else flat."""
        current = entry.current(1)
        bound = self._bound.get((id(current), 1, threading.get_ident()))
        if bound is None or bound.fn is not current:
            bound = self._get(entry, current, 1)
        for buf, a in zip(bound.ins, arrays, strict=True):
            buf[:] = a
        bound.eval()
        if matrix:  # column-major
            return bound.out.reshape(entry.shape[1], entry.shape[0]).T.copy()
        return bound.out.copy()

    def batch(
        self, entry: _Entry, arrays: Sequence[np.ndarray], N: int, matrix: bool
    ) -> np.ndarray:
        """The entry's function at ``N`` points (each array (n,) or (N, n)): (N, nrow, ncol)
        or (N, nrow * ncol)."""
        current = entry.current(N)
        nrow, ncol = entry.shape
        rows = [np.broadcast_to(np.asarray(a, dtype=float), (N, self._n)) for a in arrays]
        out = np.empty((N, ncol, nrow))  # each point's result column-major
        flat = out.reshape(N, nrow * ncol)
        size = min(CHUNK, 1 << max(N - 1, 0).bit_length())
        bound = self._get(entry, current, size)
        views = [buf.reshape(size, self._n) for buf in bound.ins]  # (n, size) column-major
        res = bound.out.reshape(size, nrow * ncol)
        for start in range(0, N, size):
            stop = min(start + size, N)
            k = stop - start
            for view, r in zip(views, rows, strict=True):
                view[:k] = r[start:stop]
                if k < size:
                    view[k:] = r[stop - 1]  # the last chunk filled up with its last point
            bound.eval()
            flat[start:stop] = res[:k]
        out = out.transpose(0, 2, 1)
        return out if matrix else out.reshape(N, nrow * ncol)


def compile_now(model: ArmModel, fn: ca.Function, timeout: float = 600.0) -> bool:
    """Build ``fn``'s library now (without waiting for it to be hot) and wait for it.

    Parameters
    ----------
    model : ArmModel
        The arm's model (``arm.model``).
    fn : casadi.Function
        One of its functions (``arm.model.forward_dynamics``, ...).
    timeout : float
        Seconds to wait at most.

    Returns
    -------
    bool
        Whether the numeric methods now evaluate ``fn`` compiled (False
        without a compiler or when the build did not finish in time).
    """
    e = shared_entry(model.numeric, fn)
    if e.lib is None and find_compiler() is not None:
        e.lib = compile_lazily([e.vm], name="", limit=0)
    if e.lib is None or not e.lib.wait(timeout):
        return False
    e.compiled = e.lib.functions()[0]
    return True
