"""Low-overhead numeric calls of CasADi functions.

An ordinary call from Python converts every argument to a ``DM`` and every
result back, which costs tens of microseconds, and milliseconds for arrays of
thousands of columns. :class:`BoundFunction` binds numpy arrays to the
function's memory (``Function.buffer``), so that evaluating reads and writes
them in place; :class:`BufferedFunction` binds preallocated arrays of its own
and only copies values in and out.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__ = ["BoundFunction", "BufferedFunction"]


class BoundFunction:
    """A CasADi function evaluated on numpy arrays bound to its memory.

    ``arg(i, array)`` and ``res(i, array)`` (``i`` an index or a name) make
    an input or a result live in ``array``: C-contiguous float64 with the
    entry's number of nonzeros. ``eval()`` then reads and writes those arrays
    in place; nothing is copied in or out. Not thread-safe.
    """

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._buf, self.eval = fn.buffer()
        self._keep: dict[tuple[str, int], np.ndarray] = {}  # the bound arrays stay alive

    def arg(self, i: int | str, array: np.ndarray) -> None:
        i = self.fn.index_in(i) if isinstance(i, str) else i
        self._check("input", i, array, self.fn.nnz_in(i))
        # casadi's stub adds the C++ size argument, which the binding takes from the buffer
        self._buf.set_arg(i, array.reshape(-1).data)  # type: ignore[call-arg]  # stub: extra size

    def res(self, i: int | str, array: np.ndarray) -> None:
        i = self.fn.index_out(i) if isinstance(i, str) else i
        self._check("result", i, array, self.fn.nnz_out(i))
        self._buf.set_res(i, array.reshape(-1).data)  # type: ignore[call-arg]  # stub: extra size

    def _check(self, kind: str, i: int, array: np.ndarray, nnz: int) -> None:
        if array.size != nnz or not array.flags.c_contiguous or array.dtype != np.float64:
            raise ValueError(
                f"cannot bind {kind} {i} of {self.fn.name()} ({nnz} values) to an array of "
                f"shape {array.shape}, dtype {array.dtype}"
            )
        self._keep[kind, i] = array


class BufferedFunction(BoundFunction):
    """Call a CasADi function with numpy arrays through bound buffers.

    Dense inputs and outputs only; matrices are column-major as in CasADi.
    Not thread-safe: one instance per thread.
    """

    def __init__(self, fn: ca.Function):
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ValueError(f"input {fn.name_in(i)} of {fn.name()} is not dense")
        for i in range(fn.n_out()):
            if not fn.sparsity_out(i).is_dense():
                raise ValueError(f"output {fn.name_out(i)} of {fn.name()} is not dense")
        super().__init__(fn)
        self._args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._shapes_out = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        self._res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, a in enumerate(self._args):
            self.arg(i, a)
        for i, r in enumerate(self._res):
            self.res(i, r)

    def __call__(self, *args: Any, outputs: tuple[int, ...] | None = None) -> list[np.ndarray]:
        """Evaluate; a copy of each output (all, or those in ``outputs``), (size1, size2)."""
        for buf, a in zip(self._args, args, strict=True):
            arr = np.asarray(a, dtype=float)
            if arr.ndim == 2:
                arr = arr.ravel(order="F")
            buf[:] = arr
        self.eval()
        which = range(len(self._res)) if outputs is None else outputs
        return [self._res[i].reshape(self._shapes_out[i], order="F").copy() for i in which]

    def vector(self, *args: Any) -> np.ndarray:
        """Evaluate a single-output function of scalars/vectors; a copy of the flat result."""
        for buf, a in zip(self._args, args, strict=True):
            buf[:] = a
        self.eval()
        return self._res[0].copy()
