"""Integration methods as small option objects, as scipy's ``method``/``options``.

:class:`CVODES` and :class:`RK4` are frozen values: they name the method,
carry its settings, check them once and serve as cache keys of the compiled
integrators.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .._validation import did_you_mean

__all__ = ["CVODES", "METHODS", "RK4", "Method", "method_options"]

METHODS = ("cvodes", "rk4")
"""Integration methods: ``"cvodes"`` (variable-step BDF with error control,
SUNDIALS CVODES) and ``"rk4"`` (classical fixed-step Runge-Kutta)."""


def _positive(cls: str, name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{cls}: {name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{cls}: {name} must be a positive number, got {value!r}")
    return v


def _count(cls: str, name: str, value: Any) -> int:
    if isinstance(value, bool) or not (isinstance(value, int) or hasattr(value, "__index__")):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    v = int(value)
    if v < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return v


@dataclass(frozen=True)
class CVODES:
    """SUNDIALS CVODES: variable-step BDF with error control.

    Parameters
    ----------
    rtol, atol : float
        Relative and absolute tolerances.
    max_steps : int
        Step limit per output interval: an integration that needs more
        fails instead of hanging.
    """

    rtol: float = 1e-8
    atol: float = 1e-10
    max_steps: int = 20_000
    name = "cvodes"

    def __post_init__(self) -> None:
        object.__setattr__(self, "rtol", _positive("CVODES", "rtol", self.rtol))
        object.__setattr__(self, "atol", _positive("CVODES", "atol", self.atol))
        object.__setattr__(self, "max_steps", _count("CVODES", "max_steps", self.max_steps))


@dataclass(frozen=True)
class RK4:
    """Classical fixed-step Runge-Kutta, inputs linear over each interval.

    Parameters
    ----------
    substeps : int
        RK4 steps per interval of the output grid.
    """

    substeps: int = 1
    name = "rk4"

    def __post_init__(self) -> None:
        object.__setattr__(self, "substeps", _count("RK4", "substeps", self.substeps))


Method = CVODES | RK4


def method_options(method: str | Method, **options: Any) -> Method:
    """The option object of ``method`` (a name or an option object).

    ``options`` are the keyword settings a caller gave (None: not given);
    with an option object they must all be None.
    """
    given = {k: v for k, v in options.items() if v is not None}
    if isinstance(method, CVODES | RK4):
        if given:
            raise ValueError(
                f"give {sorted(given)} inside method={method!r}, not also as keywords"
            )
        return method
    if method not in METHODS:
        raise ValueError(
            f"method must be one of {METHODS} or an option object (CVODES(...), RK4(...)), "
            f"got {method!r}{did_you_mean(str(method), METHODS)}"
        )
    cls = CVODES if method == "cvodes" else RK4
    wrong = sorted(set(given) - set(cls.__dataclass_fields__))
    if wrong:
        raise ValueError(f"method {method!r} takes no {', '.join(wrong)}")
    return cls(**given)
