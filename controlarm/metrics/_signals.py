"""The signals to measure, read from a labelled response or from arrays, and checked."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._options import Band


@dataclass(frozen=True)
class _Signals:
    time: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray  # (n, N)
    reference: np.ndarray | None
    step_time: np.ndarray
    torques: Sequence[np.ndarray | None] | None


def _check_time(t: np.ndarray) -> np.ndarray:
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"timepts must be a vector of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"timepts must be finite, got {t[k]} at index {k}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ValueError(
            f"timepts must be strictly increasing, got timepts[{k - 1}] = {t[k - 1]} "
            f"followed by timepts[{k}] = {t[k]}"
        )
    return t


def _check_values(what: str, names: Sequence[str], values: np.ndarray, t: np.ndarray) -> None:
    bad = ~np.isfinite(values)
    for i, name in enumerate(names):
        if bad[i].any():
            k = np.flatnonzero(bad[i])
            raise ValueError(
                f"{what} {name} has {k.size} non-finite sample(s) (NaN or inf), the first "
                f"{values[i, k[0]]} at t = {t[k[0]]} (index {k[0]})"
            )


@dataclass(frozen=True)
class _Response:
    """Time, outputs and inputs of a single-trace response, indexed by label."""

    time: np.ndarray
    outputs: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]


def _response_arrays(data: Any) -> _Response:
    """Split a single-trace ``TimeResponseData`` into labelled 1-D signals."""
    ntraces = int(getattr(data, "ntraces", 0) or 0)
    if ntraces > 1:
        raise ValueError(
            f"expected a single-trace response, got {ntraces} traces; pass one trace "
            "(e.g. the response to one input) or arrays"
        )
    t = _check_time(np.asarray(data.time, dtype=float))

    def split(arr: Any, labels: Sequence[str] | None) -> dict[str, np.ndarray]:
        if arr is None or not labels:
            return {}
        a = np.asarray(arr, dtype=float)
        a = a[:, 0, :] if a.ndim == 3 else a.reshape(len(labels), -1)
        return dict(zip(labels, a, strict=True))

    return _Response(
        t,
        split(data.y, list(data.output_labels)),
        split(data.u, list(getattr(data, "input_labels", None) or [])),
    )


def _joint_outputs(resp: _Response, prefix: str = "q") -> list[str]:
    """Labels ``q[0]..q[n-1]`` of a response, checked to be contiguous."""
    pattern = re.compile(re.escape(prefix) + r"\[(\d+)\]\Z")
    found = sorted((int(m.group(1)), lab) for lab in resp.outputs if (m := pattern.match(lab)))
    if not found:
        raise ValueError(
            f"the response has no outputs '{prefix}[i]'; its outputs are "
            f"{', '.join(resp.outputs) or 'none'}"
        )
    idx = [i for i, _ in found]
    if idx != list(range(len(idx))):
        raise ValueError(
            f"the response's outputs {prefix}[i] must be {prefix}[0]..[n-1], got {idx}"
        )
    return [lab for _, lab in found]


def _signals_from(
    data: Any,
    timepts: ArrayLike | None,
    reference: ArrayLike | None,
    torques: ArrayLike | None,
    band: Band,
) -> _Signals:
    # A TimeResponseData (duck-typed so that any labelled response works).
    if hasattr(data, "output_labels") and hasattr(data, "time"):
        if timepts is not None:
            raise TypeError("timepts is only for array data; a TimeResponseData has its own time")
        if torques is not None:
            raise TypeError("torques is only for array data; a response supplies its tau[i]")
        return _signals_from_response(data, need_ref=reference is None and band == "reference")

    if timepts is None:
        raise ValueError("timepts is required for array data")
    t = _check_time(np.asarray(timepts, dtype=float))
    y = _as_signals("data", data, t)
    names = tuple(f"y[{i}]" for i in range(y.shape[0]))
    _check_values("data", names, y, t)
    taus = None
    if torques is not None:
        tau = _as_signals("torques", torques, t)
        if tau.shape != y.shape:
            raise ValueError(f"torques must have the shape of data {y.shape}, got {tau.shape}")
        _check_values("torques", [f"tau[{i}]" for i in range(len(tau))], tau, t)
        taus = list(tau)
    return _Signals(t, names, y, None, np.full(y.shape[0], t[0]), taus)


def _as_signals(what: str, values: ArrayLike, t: np.ndarray) -> np.ndarray:
    try:
        y = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a numeric array, got {type(values).__name__}") from None
    if y.ndim == 1:
        y = y[np.newaxis, :]
    if y.ndim != 2:
        raise ValueError(f"{what} must have shape (N,) or (n, N), got shape {y.shape}")
    if y.shape[1] != t.size:
        raise ValueError(
            f"{what} has {y.shape[1]} samples per signal (shape {y.shape}) but timepts has "
            f"{t.size}"
        )
    if y.shape[0] == 0:
        raise ValueError(f"{what} has no signals (shape {y.shape})")
    return y


def _signals_from_response(data: Any, *, need_ref: bool) -> _Signals:
    resp = _response_arrays(data)
    t = resp.time
    try:
        names = tuple(_joint_outputs(resp))
    except ValueError as err:
        raise ValueError(f"{err} (pass arrays with timepts instead)") from None
    y = np.array([resp.outputs[name] for name in names])
    _check_values("output", names, y, t)

    taus = [resp.outputs.get(f"tau[{i}]") for i in range(len(names))]
    present = [f"tau[{i}]" for i, tau in enumerate(taus) if tau is not None]
    if present:
        _check_values("output", present, np.array([resp.outputs[k] for k in present]), t)

    refs = np.full(len(names), np.nan)
    steps = np.full(len(names), t[0])
    missing = []
    for i in range(len(names)):
        lab = f"q_ref[{i}]"
        if lab not in resp.inputs:
            missing.append(lab)
            continue
        u = resp.inputs[lab]
        _check_values("input", [lab], u[np.newaxis], t)
        refs[i] = u[-1]
        scale = max(1.0, float(np.max(np.abs(u))))
        moved = np.flatnonzero(np.abs(u - u[0]) > 1e-12 * scale)
        if moved.size:
            steps[i] = t[moved[0]]
    if missing and need_ref:
        raise ValueError(
            f"the response has no reference input(s) {', '.join(missing)} (its inputs are "
            f"{', '.join(resp.inputs) or 'none'}); pass reference= (and step_time=)"
        )
    return _Signals(t, names, y, None if missing else refs, steps, taus)
