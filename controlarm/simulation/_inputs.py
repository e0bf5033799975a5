"""What a simulation is given: the time grid, inputs and initial state, checked and shaped."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np

__all__ = ["SignalShape", "Signals", "as_grid", "as_inputs", "as_state", "input_segments"]


class Signals(Protocol):
    """What the input and state checks read: labels and sizes (a :class:`SymbolicBlock`)."""

    @property
    def inputs(self) -> Sequence[str]: ...
    @property
    def ninputs(self) -> int: ...
    @property
    def states(self) -> Sequence[str]: ...
    @property
    def nstates(self) -> int: ...


class SignalShape(NamedTuple):
    """The :class:`Signals` of a system that is not one block (a sampled loop)."""

    inputs: tuple[str, ...]
    ninputs: int
    states: tuple[str, ...]
    nstates: int


def as_grid(timepts: Any) -> np.ndarray:
    """``timepts`` as a strictly increasing float array of at least 2 finite times."""
    T = np.asarray(timepts, dtype=float)
    if T.ndim != 1 or T.size < 2:
        raise ValueError(f"timepts must be a 1-D array of at least 2 times, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError("timepts must be finite")
    if np.any(np.diff(T) <= 0):
        k = int(np.argmax(np.diff(T) <= 0))
        raise ValueError(
            f"timepts must be strictly increasing; timepts[{k + 1}] = {T[k + 1]} follows {T[k]}"
        )
    return T


def as_inputs(inputs: Any, block: Signals, N: int) -> np.ndarray:
    """Inputs as an array (ninputs, N): a scalar or a vector is held over the grid.

    Raises ``ValueError`` for a wrong shape or a NaN or infinite entry (named
    by its input and grid point: it would otherwise surface as an
    integration failure that looks like a diverging system).
    """
    return _finite_inputs(_shaped_inputs(inputs, block, N), block)


def _finite_inputs(U: np.ndarray, block: Signals) -> np.ndarray:
    # a sum is cheaper than isfinite over the grid; only a non-finite sum is looked at closely
    if U.size and not math.isfinite(U.sum()) and not np.all(np.isfinite(U)):
        i, k = (int(v[0]) for v in np.nonzero(~np.isfinite(U)))
        raise ValueError(
            f"inputs must be finite: input {block.inputs[i]!r} is {U[i, k]} at point {k} of "
            "the grid"
        )
    return U


def _shaped_inputs(inputs: Any, block: Signals, N: int) -> np.ndarray:
    nu = block.ninputs
    U = np.asarray(inputs, dtype=float)
    if U.ndim == 0:
        return np.full((nu, N), float(U))
    if U.ndim == 1:
        if U.size == nu and not (nu == 1 and N == 1):
            return np.repeat(U[:, None], N, axis=1)
        if nu == 1 and U.size == N:
            return U[None, :]
    if U.ndim == 2 and U.shape == (nu, N):
        return U
    raise ValueError(
        f"inputs must be a scalar, a vector of {nu} values or an array of shape "
        f"({nu}, {N}) (inputs {list(block.inputs)} at {N} times), got shape {U.shape}"
    )


def as_state(initial_state: Any, block: Signals) -> np.ndarray:
    """The initial state as a vector: a scalar for all, a vector, or per-subsystem vectors."""
    nx = block.nstates
    if (
        isinstance(initial_state, Sequence)
        and not isinstance(initial_state, str)
        and any(np.ndim(v) > 0 for v in initial_state)
    ):
        initial_state = np.concatenate([np.ravel(v) for v in initial_state])
    X0 = np.asarray(initial_state, dtype=float)
    if X0.ndim == 0:
        X0 = np.full(nx, float(X0))
    if X0.size != nx:
        raise ValueError(
            f"initial_state must have {nx} entries (states {list(block.states)}), got {X0.size}"
        )
    X0 = X0.ravel()
    if not math.isfinite(X0.sum()) and not np.all(np.isfinite(X0)):
        i = int(np.argmax(~np.isfinite(X0)))
        raise ValueError(f"initial_state must be finite: state {block.states[i]!r} is {X0[i]}")
    return X0


def input_segments(T: np.ndarray, U: np.ndarray) -> tuple[bool, np.ndarray]:
    """Inputs as ``a + b t`` per interval, rows ``[a; b]`` (2 ninputs, N - 1), and
    whether they are the same over the whole grid (held inputs: CVODES needs no
    restart at the output times)."""
    slope = np.diff(U, axis=1) / np.diff(T)
    offset = U[:, :-1] - slope * T[:-1]
    ab = np.vstack([offset, slope])
    return bool(np.all(ab == ab[:, :1])), ab
