"""Membership functions with MATLAB's names, parameter order and formulas.

Each function is written once, generic over a backend (:mod:`._ops`):
``_trimf(x, params, ops)`` works on numpy arrays, Python floats and CasADi
expressions alike. Degenerate parameter cases (``a == b`` in ``trimf``,
``a >= b`` in ``smf`` ...) are decided on the parameters in Python, as
MATLAB's own ``if a ~= b`` does, so no branch ever divides by zero.

The public wrappers (``trimf(x, params)`` ...) pick the backend from ``x``.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ._ops import FLOAT, NUMPY, Ops, ops_for

__all__ = [
    "INPUT_MF_TYPES",
    "MF_SPECS",
    "SUGENO_MF_TYPES",
    "MFSpec",
    "dsigmf",
    "evalmf",
    "gauss2mf",
    "gaussmf",
    "gbellmf",
    "pimf",
    "psigmf",
    "sigmf",
    "smf",
    "trapmf",
    "trimf",
    "zmf",
]

Params = Sequence[float]


# --- the formulas, once ----------------------------------------------------


def _trimf(x: Any, p: Params, ops: Ops) -> Any:
    a, b, c = p
    if a < b < c:
        return ops.maximum(ops.minimum((x - a) / (b - a), (c - x) / (c - b)), 0.0)
    if a == b < c:  # vertical left side: 1 at x == a, 0 to its left
        return ops.where(x < a, 0.0, ops.maximum((c - x) / (c - b), 0.0))
    if a < b == c:  # vertical right side
        return ops.where(x > c, 0.0, ops.maximum((x - a) / (b - a), 0.0))
    return ops.where(x == b, 1.0, 0.0)  # a == b == c: a spike


def _trapmf(x: Any, p: Params, ops: Ops) -> Any:
    a, b, c, d = p
    if a < b:
        y1 = ops.minimum(ops.maximum((x - a) / (b - a), 0.0), 1.0)
    else:
        y1 = ops.where(x >= b, 1.0, 0.0)
    if c < d:
        y2 = ops.minimum(ops.maximum((d - x) / (d - c), 0.0), 1.0)
    else:
        y2 = ops.where(x <= c, 1.0, 0.0)
    return ops.minimum(y1, y2)


def _gauss(x: Any, sigma: float, c: float, ops: Ops) -> Any:
    d = x - c
    return ops.exp(-(d * d) / (2.0 * (sigma * sigma)))


def _gaussmf(x: Any, p: Params, ops: Ops) -> Any:
    sigma, c = p
    return _gauss(x, sigma, c, ops)


def _gauss2mf(x: Any, p: Params, ops: Ops) -> Any:
    s1, c1, s2, c2 = p
    left = ops.where(x <= c1, _gauss(x, s1, c1, ops), 1.0)
    right = ops.where(x >= c2, _gauss(x, s2, c2, ops), 1.0)
    return left * right


def _gbellmf(x: Any, p: Params, ops: Ops) -> Any:
    a, b, c = p
    z = (x - c) / a
    tmp = z * z
    if b > 0:
        return 1.0 / (1.0 + ops.power(tmp, b))
    if b == 0:
        return ops.where(x == x, 0.5, 0.5)
    # b < 0: tmp**b is infinite at the centre, where MATLAB returns 0
    safe = ops.where(tmp == 0, 1.0, tmp)
    return ops.where(tmp == 0, 0.0, 1.0 / (1.0 + ops.power(safe, b)))


def _sig(x: Any, a: float, c: float, ops: Ops) -> Any:
    return 1.0 / (1.0 + ops.exp(-a * (x - c)))


def _sigmf(x: Any, p: Params, ops: Ops) -> Any:
    a, c = p
    return _sig(x, a, c, ops)


def _dsigmf(x: Any, p: Params, ops: Ops) -> Any:
    a1, c1, a2, c2 = p
    return ops.abs(_sig(x, a1, c1, ops) - _sig(x, a2, c2, ops))


def _psigmf(x: Any, p: Params, ops: Ops) -> Any:
    a1, c1, a2, c2 = p
    return _sig(x, a1, c1, ops) * _sig(x, a2, c2, ops)


def _smf(x: Any, p: Params, ops: Ops) -> Any:
    a, b = p
    m = (a + b) / 2
    if a >= b:  # MATLAB: a step from 0 to 1 at (a + b) / 2
        return ops.where(x >= m, 1.0, 0.0)
    r1 = (x - a) / (b - a)
    r2 = (b - x) / (b - a)
    upper = ops.where(x <= b, 1.0 - 2.0 * (r2 * r2), 1.0)
    return ops.where(x <= a, 0.0, ops.where(x <= m, 2.0 * (r1 * r1), upper))


def _zmf(x: Any, p: Params, ops: Ops) -> Any:
    a, b = p
    m = (a + b) / 2
    if a >= b:  # MATLAB: a step from 1 to 0 at (a + b) / 2
        return ops.where(x <= m, 1.0, 0.0)
    r1 = (x - a) / (b - a)
    r2 = (b - x) / (b - a)
    lower = ops.where(x <= b, 2.0 * (r2 * r2), 0.0)
    return ops.where(x <= a, 1.0, ops.where(x <= m, 1.0 - 2.0 * (r1 * r1), lower))


def _pimf(x: Any, p: Params, ops: Ops) -> Any:
    a, b, c, d = p
    return _smf(x, (a, b), ops) * _zmf(x, (c, d), ops)


# --- parameter checks (MATLAB's "Illegal parameter condition") -------------


def _check_trimf(p: Params) -> str | None:
    a, b, c = p
    if not a <= b <= c:
        return f"trimf parameters [a b c] must satisfy a <= b <= c, got {_show(p)}"
    return None


def _check_trapmf(p: Params) -> str | None:
    a, b, c, d = p
    if not (a <= b and c <= d):
        return f"trapmf parameters [a b c d] must satisfy a <= b and c <= d, got {_show(p)}"
    return None


def _nonzero(name: str, indices: tuple[int, ...], what: str) -> Callable[[Params], str | None]:
    # a sigma whose square underflows to 0 would divide by zero, as sigma == 0 does
    def check(p: Params) -> str | None:
        if any(p[i] * p[i] == 0 for i in indices):
            where = " and ".join(str(i + 1) for i in indices)
            return (
                f"{name} {what} (parameter {where}) must be non-zero "
                f"(and its square must not underflow), got {_show(p)}"
            )
        return None

    return check


def _show(p: Params) -> str:
    return "[" + " ".join(repr(float(v)) for v in p) + "]"


# --- the registry ----------------------------------------------------------


@dataclass(frozen=True)
class MFSpec:
    """What the engine knows about one membership-function type.

    Attributes
    ----------
    name : str
        MATLAB's name, e.g. ``"trimf"``.
    n_params : int or None
        Number of parameters; ``None`` for ``linear`` (one per input plus one).
    func : callable or None
        ``func(x, params, ops)``; ``None`` for the Sugeno output types.
    check : callable or None
        ``check(params)`` returns an error message or ``None``.
    params_doc : str
        Parameter names in MATLAB's order, for messages and docs.
    """

    name: str
    n_params: int | None
    func: Callable[[Any, Params, Ops], Any] | None
    check: Callable[[Params], str | None] | None
    params_doc: str


MF_SPECS: MappingProxyType[str, MFSpec] = MappingProxyType(
    {
        s.name: s
        for s in (
            MFSpec("trimf", 3, _trimf, _check_trimf, "[a b c]"),
            MFSpec("trapmf", 4, _trapmf, _check_trapmf, "[a b c d]"),
            MFSpec("gaussmf", 2, _gaussmf, _nonzero("gaussmf", (0,), "sigma"), "[sigma c]"),
            MFSpec(
                "gauss2mf",
                4,
                _gauss2mf,
                _nonzero("gauss2mf", (0, 2), "sigmas"),
                "[sigma1 c1 sigma2 c2]",
            ),
            MFSpec("gbellmf", 3, _gbellmf, _nonzero("gbellmf", (0,), "width a"), "[a b c]"),
            MFSpec("sigmf", 2, _sigmf, None, "[a c]"),
            MFSpec("dsigmf", 4, _dsigmf, None, "[a1 c1 a2 c2]"),
            MFSpec("psigmf", 4, _psigmf, None, "[a1 c1 a2 c2]"),
            MFSpec("zmf", 2, _zmf, None, "[a b]"),
            MFSpec("smf", 2, _smf, None, "[a b]"),
            MFSpec("pimf", 4, _pimf, None, "[a b c d]"),
            MFSpec("constant", 1, None, None, "[c]"),
            MFSpec("linear", None, None, None, "[c1 ... cn c0]"),
        )
    }
)

#: Membership-function types usable for inputs and Mamdani outputs.
INPUT_MF_TYPES: tuple[str, ...] = tuple(n for n, s in MF_SPECS.items() if s.func is not None)
#: Output membership-function types of Sugeno systems.
SUGENO_MF_TYPES: tuple[str, ...] = ("constant", "linear")


def _mf_function(name: str) -> Callable[[Any, Params, Ops], Any]:
    """``func(x, params, ops)`` of an input (or Mamdani output) type.

    The Sugeno output types ``constant`` and ``linear`` have none: asking for
    theirs is an error.
    """
    func = MF_SPECS[name].func
    if func is None:
        raise ValueError(f"{name!r} is a Sugeno output type, not a function of x")
    return func


def _apply(name: str, x: Any, params: Params) -> Any:
    spec = MF_SPECS[name]
    func = _mf_function(name)
    p = tuple(float(v) for v in params)
    if len(p) != spec.n_params:
        raise ValueError(f"{name} needs {spec.n_params} parameters, got {len(p)}")
    if spec.check is not None and (msg := spec.check(p)) is not None:
        raise ValueError(msg)
    ops = ops_for(x)
    if ops is FLOAT:
        return float(func(float(x), p, FLOAT))
    if ops is NUMPY:
        xa = np.asarray(x, dtype=float)
        with np.errstate(over="ignore"):
            y = func(xa, p, NUMPY)
        return np.broadcast_to(np.asarray(y, dtype=float), xa.shape).copy()
    return func(x, p, ops)


def evalmf(x: Any, params: Params, mf_type: str) -> Any:
    """Evaluate a membership function by its MATLAB name.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Points. A Python or numpy scalar gives a float, an array an array of
        the same shape, a CasADi expression an expression.
    params : sequence of float
        Parameters in MATLAB's order (see the individual functions).
    mf_type : str
        One of ``trimf, trapmf, gaussmf, gauss2mf, gbellmf, sigmf, dsigmf,
        psigmf, zmf, smf, pimf``.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX
        Membership degrees in [0, 1].

    Examples
    --------
    >>> from controlarm.fuzzy import evalmf
    >>> evalmf(0.5, [0, 1, 2], "trimf")
    0.5
    """
    if mf_type not in INPUT_MF_TYPES:
        close = difflib.get_close_matches(str(mf_type), INPUT_MF_TYPES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(
            f"unknown membership function type {mf_type!r} "
            f"(known: {', '.join(INPUT_MF_TYPES)}){hint}"
        )
    return _apply(mf_type, x, params)


def trimf(x: Any, params: Params) -> Any:
    """Triangular membership function, MATLAB ``trimf``.

    ``params = [a b c]`` with ``a <= b <= c``::

        y = max(min((x - a)/(b - a), (c - x)/(c - b)), 0)

    With ``a == b`` (or ``b == c``) the left (right) side is vertical and
    ``y(b) = 1``; with ``a == b == c``, ``y`` is 1 at ``b`` and 0 elsewhere.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import trimf
    >>> trimf([-1.0, -0.5, 0.0, 0.25], [-1, 0, 1]).tolist()
    [0.0, 0.5, 1.0, 0.75]
    """
    return _apply("trimf", x, params)


def trapmf(x: Any, params: Params) -> Any:
    """Trapezoidal membership function, MATLAB ``trapmf``.

    ``params = [a b c d]`` with ``a <= b`` and ``c <= d``::

        y = min(clip((x - a)/(b - a), 0, 1), clip((d - x)/(d - c), 0, 1))

    A vertical side (``a == b`` or ``c == d``) belongs to the plateau. If
    ``b > c`` the peak is below 1, as in MATLAB.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import trapmf
    >>> trapmf([0.0, 0.5, 1.5, 2.75], [0, 1, 2, 3]).tolist()
    [0.0, 0.5, 1.0, 0.25]
    """
    return _apply("trapmf", x, params)


def gaussmf(x: Any, params: Params) -> Any:
    """Gaussian membership function, MATLAB ``gaussmf``.

    ``params = [sigma c]``, ``sigma != 0``: ``y = exp(-(x - c)^2 / (2 sigma^2))``.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import gaussmf
    >>> gaussmf(1.0, [1, 1])
    1.0
    """
    return _apply("gaussmf", x, params)


def gauss2mf(x: Any, params: Params) -> Any:
    """Two-sided Gaussian membership function, MATLAB ``gauss2mf``.

    ``params = [sigma1 c1 sigma2 c2]``: the left Gaussian (``sigma1, c1``) for
    ``x <= c1``, the right one for ``x >= c2``, their product everywhere
    (each factor is 1 on the other side). With ``c1 <= c2`` there is a plateau
    of 1 on ``[c1, c2]``; with ``c1 > c2`` the peak is below 1.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import gauss2mf
    >>> gauss2mf(0.5, [1, 0, 1, 1])
    1.0
    """
    return _apply("gauss2mf", x, params)


def gbellmf(x: Any, params: Params) -> Any:
    """Generalised bell membership function, MATLAB ``gbellmf``.

    ``params = [a b c]``, ``a != 0``: ``y = 1 / (1 + ((x - c)/a)^(2 b))``
    (computed as MATLAB does, ``(((x - c)/a)^2)^b``; 0 at ``x == c`` when
    ``b < 0``).

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import gbellmf
    >>> gbellmf(3.0, [2, 4, 1])
    0.5
    """
    return _apply("gbellmf", x, params)


def sigmf(x: Any, params: Params) -> Any:
    """Sigmoid membership function, MATLAB ``sigmf``.

    ``params = [a c]``: ``y = 1 / (1 + exp(-a (x - c)))``.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import sigmf
    >>> sigmf(2.0, [5, 2])
    0.5
    """
    return _apply("sigmf", x, params)


def dsigmf(x: Any, params: Params) -> Any:
    """Difference of two sigmoids, MATLAB ``dsigmf``.

    ``params = [a1 c1 a2 c2]``: ``y = |sigmf(x, [a1 c1]) - sigmf(x, [a2 c2])|``.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import dsigmf
    >>> round(dsigmf(0.0, [5, -2, 5, 2]), 4)
    0.9999
    """
    return _apply("dsigmf", x, params)


def psigmf(x: Any, params: Params) -> Any:
    """Product of two sigmoids, MATLAB ``psigmf``.

    ``params = [a1 c1 a2 c2]``: ``y = sigmf(x, [a1 c1]) * sigmf(x, [a2 c2])``.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import psigmf
    >>> psigmf(0.0, [1, 0, -1, 0])
    0.25
    """
    return _apply("psigmf", x, params)


def smf(x: Any, params: Params) -> Any:
    """S-shaped spline membership function, MATLAB ``smf``.

    ``params = [a b]``; with ``m = (a + b)/2``::

        0                        x <= a
        2 ((x - a)/(b - a))^2    a < x <= m
        1 - 2 ((b - x)/(b - a))^2  m < x <= b
        1                        x >= b

    With ``a >= b`` it is a step from 0 to 1 at ``m`` (1 at ``m``).

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import smf
    >>> smf([0.0, 0.25, 0.5, 0.75, 1.0], [0, 1]).tolist()
    [0.0, 0.125, 0.5, 0.875, 1.0]
    """
    return _apply("smf", x, params)


def zmf(x: Any, params: Params) -> Any:
    """Z-shaped spline membership function, MATLAB ``zmf``.

    ``params = [a b]``; ``zmf(x, [a b]) = 1 - smf(x, [a b])`` up to rounding::

        1                        x <= a
        1 - 2 ((x - a)/(b - a))^2  a < x <= m
        2 ((b - x)/(b - a))^2    m < x <= b
        0                        x >= b

    With ``a >= b`` it is a step from 1 to 0 at ``m`` (1 at ``m``).

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import zmf
    >>> zmf([0.0, 0.25, 0.5, 0.75, 1.0], [0, 1]).tolist()
    [1.0, 0.875, 0.5, 0.125, 0.0]
    """
    return _apply("zmf", x, params)


def pimf(x: Any, params: Params) -> Any:
    """Pi-shaped membership function, MATLAB ``pimf``.

    ``params = [a b c d]``: ``y = smf(x, [a b]) * zmf(x, [c d])``.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Values of the input variable.
    params : sequence of float
        The MF's parameters in MATLAB's order (above).

    Returns
    -------
    Membership degrees in [0, 1], of the kind and shape of ``x``.

    Examples
    --------
    >>> from controlarm.fuzzy import pimf
    >>> pimf([0.5, 2.0, 3.5], [0, 1, 3, 4]).tolist()
    [0.5, 1.0, 0.5]
    """
    return _apply("pimf", x, params)
