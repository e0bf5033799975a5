"""Membership-function formulas, their parameter checks and the registry of types.

Each function is written once, generic over a backend (:mod:`._ops`):
``_trimf(x, params, ops)`` works on numpy arrays, Python floats and CasADi
expressions alike. Degenerate parameter cases (``a == b`` in ``trimf``,
``a >= b`` in ``smf`` ...) are decided on the parameters in Python, as
MATLAB's own ``if a ~= b`` does, so no branch ever divides by zero.

:data:`MF_SPECS` names each type with its formula, its parameter count and
its check; the public, MATLAB-named wrappers are in :mod:`._membership`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from ._ops import Ops

__all__ = ["INPUT_MF_TYPES", "MF_SPECS", "SUGENO_MF_TYPES", "MFSpec", "Params"]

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
