"""The regressor's compiled evaluation: CasADi functions of ``(q, qd, qdd, ...)`` at N samples,
in numpy memory and in mapped batches (:mod:`controlarm.arm._regressor`)."""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from .._typing import ArrayLike

__all__ = ["Compiled", "evaluate"]

_CHUNK = 256  # samples per call of a mapped function: larger maps take long to build


class Compiled:
    """A regressor with a dense output, evaluated in numpy memory (``Function.buffer``:
    CasADi's conversions from and to numpy cost more than the evaluation), batches by
    ``fn.map(size)``, ``size`` a power of two up to :data:`_CHUNK`, each built once."""

    def __init__(self, fn: ca.Function):
        self.fn = fn  # its output dense
        self._maps: dict[int, ca.Function] = {}

    def __call__(self, args: Sequence[np.ndarray]) -> np.ndarray:
        """``Y`` at ``N`` samples, ``(N, n, p)``, from arguments of shape ``(N, k_i)``."""
        N = args[0].shape[0]
        n, p = self.fn.size1_out(0), self.fn.size2_out(0)
        size = min(_CHUNK, 1 << max(N - 1, 0).bit_length())
        fn = self._maps.get(size)
        if fn is None:
            fn = self._maps[size] = self.fn if size == 1 else self.fn.map(size)
        total = -(-N // size) * size  # the last chunk filled up with the last sample
        rows = [np.concatenate([a, np.repeat(a[-1:], total - N, 0)]) for a in args]
        out = np.empty((total, p, n))  # column-major n x p per sample
        buffer, evaluate = fn.buffer()
        for start in range(0, total, size):
            chunk = [np.ascontiguousarray(a[start : start + size], float) for a in rows]
            res = out[start : start + size]
            # chunk and res live until evaluate() returns; CasADi's wrapper gives the size
            for i, a in enumerate(chunk):
                buffer.set_arg(i, a.reshape(-1).data)  # type: ignore[call-arg]
            buffer.set_res(0, res.reshape(-1).data)  # type: ignore[call-arg]
            evaluate()
        return out[:N].transpose(0, 2, 1)


def evaluate(
    fn: Compiled,
    n: int,
    args: Sequence[tuple[str, ArrayLike]],
    constants: Sequence[np.ndarray],
    stacked: bool,
) -> np.ndarray:
    """``fn(*args, *constants)`` at one point (n,) or N points (N, n), as
    :func:`regressor` returns it; ``constants`` are the same at every point."""
    arrays = []
    for name, a in args:
        arr = np.asarray(a, dtype=float)
        if arr.shape[-1:] != (n,) or arr.ndim > 2:
            raise ValueError(f"{name} must have shape ({n},) or (N, {n}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr.tolist()!r:.200}")
        arrays.append(arr)
    batch = {a.shape[0] for a in arrays if a.ndim == 2}
    if len(batch) > 1:
        raise ValueError(f"q, qd and qdd must have the same length N, got {sorted(batch)}")
    if not batch:
        return fn([a[None, :] for a in arrays] + [np.ravel(c)[None, :] for c in constants])[0]
    N = batch.pop()
    rows = [np.broadcast_to(a, (N, n)) for a in arrays]
    rows += [np.broadcast_to(np.ravel(c), (N, np.size(c))) for c in constants]
    out = fn(rows)
    return out.reshape(N * n, -1) if stacked else out
