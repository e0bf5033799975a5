"""What keeps a large arm's tuning NLP small in C, its mathematics unchanged.

On the split path (a loop above :data:`~._shooting._SPLIT_INSTRUCTIONS`, the URDF
arms; the paper's arm's NLPs are built as before, byte for byte), two kinds of data
made most of the generated C (the built-in 7-joint arm's PID NLP, 115 556 rows: 29.4 of
its 33.2 MB; 2.04 MB in all now):

- the constraint Jacobian's sparsity pattern, two arrays of an index per nonzero,
  written out for a Jacobian that is dense but for the rows at ``t = 0``
  (27 MB): :func:`dense_jacobian` makes it dense, an exact zero added to those rows;
- the constants over the window (the reference inputs, the ITAE's time weights, the
  initial angles repeated per step; 1.9 of the 2.0 MB of decimal text, the rest the
  output times, which stay: the loop's right-hand side need not depend on ``t``, and
  a parameter it does not depend on makes the Lagrangian's gradient in ``p`` sparse,
  its pattern in the C):
  :class:`WindowConstants` makes them parameters of the NLP, filled by
  :meth:`~._nlp.ShootingNLP.parameter`.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ._shooting import _constant

__all__ = ["WindowConstants", "dense_jacobian", "embedded"]

DENSE_JACOBIAN = True
"""Whether :func:`dense_jacobian` acts (False: the NLP as built before; tests compare)."""
NEARLY_DENSE = 0.99
"""A constraint Jacobian with at least this fraction of its entries structurally nonzero
is made dense (one with rows on a few variables keeps its pattern)."""
WINDOW_PARAMETERS = True
"""Whether :class:`WindowConstants` makes parameters (False: constants, as before)."""
WINDOW_MIN = 1000
"""A constant of at least this many entries, not all equal, becomes a parameter (CasADi
writes a uniform one as a single number)."""


def dense_jacobian(g: Any, x: Any) -> Any:
    """``g`` with an exact zero that depends on every variable added to the rows that do
    not depend on all of ``x``, when those are few (:data:`NEARLY_DENSE`).

    The zero is ``|x - x|^2``, the second ``x`` held out of the derivatives: its value is
    0 and its derivative ``2 (x - x) = 0`` at every point, so ``g`` and its Jacobian keep
    their values; the Jacobian's pattern is dense, which CasADi writes as three numbers.
    """
    sp = ca.jacobian_sparsity(g, x)
    if not DENSE_JACOBIAN or sp.nnz() == sp.numel() or sp.nnz() < NEARLY_DENSE * sp.numel():
        return g
    counts = np.bincount(np.array(sp.get_triplet()[0], dtype=int), minlength=sp.size1())
    short = np.flatnonzero(counts < sp.size2()).tolist()
    held = _constant(ca.Function("held", [x], [x]))(x)
    zero = ca.sumsqr(x - held)
    pick = ca.DM(ca.Sparsity.triplet(sp.size1(), 1, short, [0] * len(short)), 1.0)
    return g + pick * zero


def embedded(value: Any) -> Any:
    """``value`` itself: the constants stay in the graph (the paper's arm, the scenarios
    mapped over arms)."""
    return value


class WindowConstants:
    """Large constants of an NLP (values over the window) as symbols of its parameter
    vector, when ``enabled``; the values, in the order of :attr:`symbols`, to fill it.

    Parameters
    ----------
    enabled : bool
        False: every constant is returned as given (the NLP unchanged).
    """

    def __init__(self, enabled: bool):
        self.enabled = bool(enabled) and WINDOW_PARAMETERS
        self.symbols: list[Any] = []
        self._values: list[np.ndarray] = []

    def __call__(self, value: Any) -> Any:
        """``value`` (an array or a DM), or a symbol of its shape standing for it."""
        if not self.enabled:
            return value
        arr = np.array(ca.DM(value) if isinstance(value, ca.DM) else value, dtype=float)
        if arr.ndim != 2:
            raise ValueError(f"value must be a matrix (2-D), got shape {arr.shape!r}")
        if arr.size < WINDOW_MIN or np.all(arr == arr.flat[0]):
            return value
        sym = ca.MX.sym(f"window_{len(self.symbols)}", *arr.shape)
        self.symbols.append(sym)
        self._values.append(arr.ravel(order="F"))
        return sym

    @property
    def vector(self) -> Any:
        """The symbols, one column (:meth:`values`' layout)."""
        return ca.vertcat(*[ca.vec(s) for s in self.symbols]) if self.symbols else ca.MX(0, 1)

    def values(self) -> np.ndarray:
        """The constants' values, one vector (each column-major, as ``casadi.vec``)."""
        return np.concatenate(self._values) if self._values else np.zeros(0)

    def substituted(self, expr: Any) -> Any:
        """``expr`` with the constants' values in place of their symbols."""
        if not self.symbols:
            return expr
        vals = [
            ca.DM(v.reshape(s.shape, order="F"))
            for s, v in zip(self.symbols, self._values, strict=True)
        ]
        return ca.substitute([expr], self.symbols, vals)[0]
