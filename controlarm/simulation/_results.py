"""What a batch returns, and the batch arguments every batch path shapes the same way."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ._inputs import Signals, as_inputs, as_state

__all__ = ["ERRORS", "BatchResponse", "batch_arguments"]

ERRORS = ("raise", "mask")


@dataclass(frozen=True, eq=False, kw_only=True)
class BatchResponse:
    """Responses of one system to many parameter sets, inputs or initial states.

    Attributes
    ----------
    time : ndarray (N,)
    outputs : ndarray (B, noutputs, N) or None
        None when the batch kept ``summaries`` instead.
    states : ndarray (B, nstates, N) or None
        Only with ``return_states=True`` (and no summary).
    inputs : ndarray (B, ninputs, N)
    params : tuple of dict
        The parameter overrides of each simulation.
    output_labels, state_labels, input_labels : tuple of str
    sysname : str
    errors : tuple of (str or None)
        Why each simulation failed (``errors="mask"``), None where it did not.
    failed : ndarray of bool (B,)
        Which simulations failed (their rows are NaN).
    summaries : tuple or None
        With ``summary=``: its value for each simulation (None where it failed).

    Indexing gives the k-th response as a ``control.TimeResponseData``, so
    :func:`controlarm.step_metrics` and plots take it unchanged.
    """

    time: np.ndarray
    outputs: np.ndarray | None
    states: np.ndarray | None
    inputs: np.ndarray
    params: tuple[dict, ...]
    output_labels: tuple[str, ...]
    state_labels: tuple[str, ...]
    input_labels: tuple[str, ...]
    sysname: str
    errors: tuple[str | None, ...] = ()
    summaries: tuple[Any, ...] | None = None

    @property
    def failed(self) -> np.ndarray:
        """Which simulations failed (``errors="mask"``); their rows are NaN."""
        if not self.errors:
            return np.zeros(len(self), dtype=bool)
        return np.array([e is not None for e in self.errors], dtype=bool)

    def __len__(self) -> int:
        return len(self.params)

    def __getitem__(self, k: int) -> ct.TimeResponseData:
        if self.outputs is None:
            raise TypeError("this batch kept its summaries, not the responses (summary=...)")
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
    size = given.pop() if given else 1
    if size < 1:
        raise ValueError(
            "simulate_batch needs at least one simulation: params, inputs (3-D) or "
            "initial_state (2-D) has no entries"
        )
    return size


def batch_arguments(
    shape: Signals,
    N: int,
    inputs: Any,
    initial_state: Any,
    params: Sequence[Mapping[str, Any]] | None,
) -> tuple[int, tuple[dict, ...], np.ndarray, np.ndarray | None, np.ndarray]:
    """The batch size, the parameter overrides, the inputs (B, ninputs, N), the shared
    inputs (ninputs, N) or None when each simulation has its own, and the initial
    states (B, nstates); ``shape`` has ``ninputs``, ``nstates`` and their labels."""
    U_in = np.asarray(inputs, dtype=float)
    X_in = np.asarray(initial_state, dtype=float)
    B = _batch_size(
        None if params is None else len(params),
        U_in.shape[0] if U_in.ndim == 3 else None,
        X_in.shape[0] if X_in.ndim == 2 else None,
    )
    params = tuple(dict(p) for p in params) if params is not None else ({},) * B
    if U_in.ndim == 3:
        U = np.stack([as_inputs(u, shape, N) for u in U_in])
        U_shared = None
    else:
        U_shared = as_inputs(U_in, shape, N)
        U = np.broadcast_to(U_shared, (B, shape.ninputs, N))
    if X_in.ndim == 2:
        X0 = np.stack([as_state(x, shape) for x in X_in])
    else:
        X0 = np.repeat(as_state(initial_state, shape)[None], B, axis=0)
    return B, params, U, U_shared, X0
