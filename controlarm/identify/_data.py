"""Identification data: a log of time, joint positions and torques, checked, read and hashed.

A log holds, for ``N`` samples of an ``n``-joint arm, the time ``t`` (N,),
the positions ``q`` (N, n), the torques ``tau`` (N, n) (or the motor
currents with a torque constant per joint) and optionally the velocities
``qd`` and accelerations ``qdd`` (N, n). It comes as

* a CSV file whose header names the columns ``t``, ``q[0]`` ... ``q[n-1]``,
  ``tau[0]`` ... ``tau[n-1]`` and optionally ``qd[i]``, ``qdd[i]`` (any
  order, 0-based joint indices as the arm's signals; one row per sample;
  ``#`` starts a comment line);
* a NumPy ``.npz`` file with the arrays ``t``, ``q``, ``tau`` (and ``qd``,
  ``qdd``), or the per-joint columns as the CSV names them;
* a pandas ``DataFrame`` with the CSV's column names (pandas is not a
  dependency: a DataFrame is recognised by its ``columns`` and ``to_numpy``);
* a mapping with the keys ``t``, ``q``, ``tau`` (``current``,
  ``torque_constant``), ``qd``, ``qdd``.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeAlias

import numpy as np

from .._typing import ArrayLike

__all__ = ["FrameLike", "IdentificationData", "LogLike", "as_data", "read_log", "write_log"]


class FrameLike(Protocol):
    """What :func:`as_data` uses of a pandas ``DataFrame``: its columns, each ``to_numpy``."""

    @property
    def columns(self) -> Any: ...

    def to_numpy(self) -> Any: ...

    def __getitem__(self, key: Any) -> Any: ...


MIN_SAMPLES = 20
"""Fewest samples per parameter-free joint (``identify`` asks for more: see there)."""

_COLUMN = re.compile(r"^(q|qd|qdd|tau)\[(\d+)\]$")
_KEYS = ("t", "q", "tau", "qd", "qdd", "current", "torque_constant")


@dataclass(frozen=True, eq=False)
class IdentificationData:
    """A checked log: ``t`` (N,), ``q`` and ``tau`` (N, n), ``qd``/``qdd`` (N, n) or None.

    Attributes
    ----------
    t : ndarray (N,)
        Time, s, strictly increasing.
    q, tau : ndarray (N, n)
        Joint positions (rad, m) and torques (N m, N).
    qd, qdd : ndarray (N, n) or None
        Velocities and accelerations where measured (or computed exactly).
    sha256 : str
        Hash of the arrays (``t``, ``q``, ``tau``, ``qd``, ``qdd`` as float64
        bytes, in this order, the absent ones skipped).
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray | None
    qdd: np.ndarray | None
    sha256: str

    @property
    def n_samples(self) -> int:
        """Number of samples ``N``."""
        return int(self.t.size)

    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return int(self.q.shape[1])


LogLike: TypeAlias = (
    "IdentificationData | Mapping[str, ArrayLike | None] | str | os.PathLike[str] | FrameLike"
)
"""A log as :func:`as_data` takes it: checked data, arrays by key, a file, or a DataFrame."""


def _array(name: str, value: Any, n: int | None, N: int | None) -> np.ndarray:
    """``value`` as a finite float array (N,) for ``t``, else (N, n); the message names it."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r:.80}") from None
    if name == "t":
        if a.ndim != 1:
            raise ValueError(f"t must have shape (N,), got {a.shape}")
    else:
        if a.ndim == 1 and n == 1:
            a = a[:, None]
        if a.ndim != 2 or (n is not None and a.shape[1] != n):
            want = f"(N, {n})" if n is not None else "(N, n)"
            raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if N is not None and a.shape[0] != N:
        raise ValueError(f"{name} must have {N} samples (as t), got {a.shape[0]}")
    bad = ~np.isfinite(a)
    if np.any(bad):
        k = int(np.argwhere(bad)[0][0])
        where = (
            f"sample {k}" if a.ndim == 1 else f"sample {k}, joint index {np.argwhere(bad)[0][1]}"
        )
        raise ValueError(f"{name} must be finite, got {a[bad][0]} at {where}")
    return a


def _check_time(t: np.ndarray) -> None:
    if t.size < MIN_SAMPLES:
        raise ValueError(f"the log must have at least {MIN_SAMPLES} samples, got {t.size}")
    step = np.diff(t)
    if np.any(step <= 0):
        k = int(np.argmax(step <= 0))
        raise ValueError(
            f"t must be strictly increasing, got t[{k}] = {t[k]} then t[{k + 1}] = {t[k + 1]}"
        )


def _torques(source: Mapping[str, Any], n: int | None, N: int) -> np.ndarray:
    """``tau``, or ``current`` times ``torque_constant`` (per joint)."""
    if "tau" in source:
        if "current" in source:
            raise ValueError("give tau or current (with torque_constant), not both")
        return _array("tau", source["tau"], n, N)
    if "current" not in source:
        raise ValueError("the log must have tau (or current with torque_constant); it has neither")
    current = _array("current", source["current"], n, N)
    if "torque_constant" not in source:
        raise ValueError("current needs torque_constant (N m/A per joint); none given")
    kt = np.array(source["torque_constant"], dtype=float)
    kt = np.full(current.shape[1], float(kt)) if kt.ndim == 0 else kt
    if kt.shape != (current.shape[1],) or not np.all(np.isfinite(kt) & (kt != 0)):
        raise ValueError(
            f"torque_constant must be {current.shape[1]} finite non-zero numbers (N m/A), "
            f"got {kt.tolist()}"
        )
    return current * kt


def as_data(source: LogLike, *, n: int | None = None) -> IdentificationData:
    """Check a log and return it as :class:`IdentificationData`.

    Parameters
    ----------
    source : IdentificationData, mapping, DataFrame, str or path
        A log as the module docstring describes; a path is read by :func:`read_log`.
    n : int, optional
        The number of joints expected (the arm's).

    Returns
    -------
    IdentificationData

    Raises
    ------
    ValueError
        Naming the field and the value: a missing or unknown key, a shape that
        disagrees with ``t`` or the arm, NaN or infinity, fewer than
        :data:`MIN_SAMPLES` samples, time not strictly increasing.
    """
    if isinstance(source, str | os.PathLike):
        return as_data(read_log(source), n=n)
    fields: Any = source
    if isinstance(source, IdentificationData):
        fields = {k: getattr(source, k) for k in ("t", "q", "tau", "qd", "qdd")}
    elif hasattr(source, "columns") and hasattr(source, "to_numpy"):
        frame: Any = source
        fields = _from_columns({str(c): frame[c].to_numpy() for c in frame.columns})
    if not isinstance(fields, Mapping):
        raise TypeError(
            f"data must be a mapping, a DataFrame, a log file or IdentificationData, "
            f"got {type(source).__name__}"
        )
    return _checked(fields, n)


def _checked(source: Mapping[str, Any], n: int | None) -> IdentificationData:
    """:func:`as_data` of a mapping."""
    unknown = sorted(set(source) - set(_KEYS))
    if unknown:
        raise ValueError(f"unknown data key {unknown[0]!r}; known: {', '.join(_KEYS)}")
    for key in ("t", "q"):
        if key not in source:
            raise ValueError(f"the log must have {key}; it has {', '.join(map(str, source))}")
    t = _array("t", source["t"], None, None)
    _check_time(t)
    q = _array("q", source["q"], n, t.size)
    n = q.shape[1]
    tau = _torques(source, n, t.size)
    rates = {
        k: None if source.get(k) is None else _array(k, source[k], n, t.size)
        for k in ("qd", "qdd")
    }
    digest = hashlib.sha256()
    for a in (t, q, tau, rates["qd"], rates["qdd"]):
        if a is not None:
            digest.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return IdentificationData(t, q, tau, rates["qd"], rates["qdd"], digest.hexdigest())


def _from_columns(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``t``, ``q``, ``tau`` (``qd``, ``qdd``) from per-joint columns ``q[0]``, ...; the
    columns of a kind must be ``[0]`` to ``[n-1]``."""
    if "t" not in columns:
        raise ValueError(f"the log must have a column t; it has {', '.join(columns) or 'none'}")
    kinds: dict[str, dict[int, np.ndarray]] = {}
    for name, values in columns.items():
        if name == "t":
            continue
        match = _COLUMN.match(name.strip())
        if match is None:
            raise ValueError(
                f"unknown log column {name!r}; known: t, q[i], tau[i], qd[i], qdd[i] (i from 0)"
            )
        kinds.setdefault(match[1], {})[int(match[2])] = values
    out: dict[str, np.ndarray] = {"t": np.asarray(columns["t"])}
    for kind, cols in kinds.items():
        if sorted(cols) != list(range(len(cols))):
            raise ValueError(
                f"the {kind}[i] columns must be {kind}[0] to {kind}[{len(cols) - 1}], "
                f"got {', '.join(f'{kind}[{i}]' for i in sorted(cols))}"
            )
        out[kind] = np.column_stack([cols[i] for i in range(len(cols))])
    return out


def read_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a CSV or ``.npz`` log into arrays ``t``, ``q``, ``tau`` (``qd``, ``qdd``).

    Parameters
    ----------
    path : str or path
        A ``.npz`` file (arrays ``t``, ``q``, ``tau``, ... or per-joint
        columns), or a CSV file with a header (see the module docstring).

    Returns
    -------
    dict of str to ndarray
        Unchecked: :func:`as_data` checks them.

    Raises
    ------
    ValueError
        For a file that cannot be read, an unknown column, a row with another
        number of fields than the header, or a field that is not a number.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read the log {str(p)!r}: {exc.strerror or exc}") from None
    if p.suffix.lower() == ".npz":
        try:
            with np.load(io.BytesIO(raw), allow_pickle=False) as archive:
                arrays = {k: archive[k] for k in archive.files}
        except (ValueError, OSError) as exc:
            raise ValueError(f"{p}: not a readable .npz file ({exc})") from None
        return arrays if "q" in arrays else _from_columns(arrays)
    return _from_columns(_read_csv(p, raw.decode("utf-8", errors="replace")))


def _read_csv(path: Path, text: str) -> dict[str, np.ndarray]:
    lines = [
        (k + 1, line)
        for k, line in enumerate(text.splitlines())
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise ValueError(f"{path}: empty log (no header)")
    header = [h.strip() for h in lines[0][1].split(",")]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise ValueError(f"{path}: column {dup!r} appears twice in the header")
    rows = []
    for number, line in lines[1:]:
        fields = line.split(",")
        if len(fields) != len(header):
            raise ValueError(
                f"{path}, line {number}: {len(fields)} fields, the header has {len(header)}"
            )
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            bad = next(f for f in fields if not _is_number(f))
            raise ValueError(f"{path}, line {number}: {bad.strip()!r} is not a number") from None
    table = np.array(rows, dtype=float).reshape(-1, len(header))
    return {h: table[:, k] for k, h in enumerate(header)}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_log(path: str | os.PathLike, data: LogLike) -> Path:
    """Write a log as CSV (the header ``t, q[i]..., tau[i]..., qd[i]..., qdd[i]...``).

    Parameters
    ----------
    path : str or path
        The file to write (replaced if it exists).
    data : IdentificationData or mapping
        As :func:`as_data` takes it.

    Returns
    -------
    Path
        The file written; numbers as ``repr`` (read back exactly).
    """
    d = as_data(data)
    header, columns = ["t"], [d.t[:, None]]
    for kind in ("q", "tau", "qd", "qdd"):
        a = getattr(d, kind)
        if a is not None:
            header += [f"{kind}[{i}]" for i in range(d.n_joints)]
            columns.append(a)
    table = np.hstack(columns)
    lines = [",".join(header), *(",".join(repr(float(x)) for x in row) for row in table)]
    p = Path(path)
    p.write_text("\n".join(lines) + "\n")
    return p
