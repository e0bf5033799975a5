"""Membership functions with MATLAB's names, parameter order and formulas.

Each formula is written once, generic over a backend, in
:mod:`._mf_formulas` (with the parameter checks and the registry
:data:`MF_SPECS`, re-exported here). The public wrappers
(``trimf(x, params)`` ...) check the parameters and pick the backend from
``x``.
"""

from __future__ import annotations

import difflib
from typing import Any

import numpy as np

from ._mf_formulas import INPUT_MF_TYPES, MF_SPECS, SUGENO_MF_TYPES, MFSpec, Params, _mf_function
from ._ops import FLOAT, NUMPY, ops_for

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
