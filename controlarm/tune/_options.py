"""How a tuning problem is discretised, searched, solved and verified.

:class:`SolverOptions` gathers one small frozen object per concern:
:class:`Discretisation` (the NLP's window and steps), :class:`Cost` (the
objective), :class:`GlobalSearch` (the first stage and IPOPT's runs),
:class:`SettlingSearch`, :class:`Smoothing`, :class:`AllTimeCheck` (the
all-time check) and :class:`RobustSearch` (the robust tuning's rounds).
Every option has one name, unique across the concerns, so
``SolverOptions(dt=0.002)``, ``[solver] dt = 0.002`` in TOML and
``--set solver.dt=0.002`` all mean ``Discretisation(dt=0.002)``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields, replace
from typing import Any

from .._validation import did_you_mean

__all__ = [
    "OBJECTIVES",
    "AllTimeCheck",
    "Cost",
    "Discretisation",
    "GlobalSearch",
    "RobustSearch",
    "SettlingSearch",
    "Smoothing",
    "SolverOptions",
]

OBJECTIVES = ("itae", "iae", "ise")


def _seconds(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")


def _counts(obj: Any, low: int, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, int) and not isinstance(v, bool) and v >= low):
            words = "a positive integer" if low else "a non-negative integer"
            raise ValueError(f"{name} must be {words}, got {v!r}")


@dataclass(frozen=True, kw_only=True)
class Discretisation:
    """The NLP's window and its discretisation.

    Parameters
    ----------
    duration : float
        Simulated time of each scenario, s (default 5).
    dt : float
        RK4 step of the shooting discretisation, s (default 1 ms).
    constraint_dt : float
        Spacing of the envelope constraints, s (default 10 ms).
    terminal_tol : float
        Inside the NLP, for all time: the loop's equilibrium under the final
        reference is known (see ``equilibrium``), the requirements apply to
        it, and every state at the end of the window must be within this
        fraction of its scale of it (default 1e-2), so that IPOPT cannot win
        with a response still moving when the window ends.
    equilibrium : {"newton", "variable"}
        How the NLP knows each scenario's equilibrium: ``"newton"``
        (default), four Newton steps on the exact Jacobian from the state at
        the end of the window, unrolled in the expression graph;
        ``"variable"``, decision variables tied to the gains by equality
        constraints ``f(x_eq) = 0``.
    codegen : bool or None
        Generated C for the NLP (None: where a compiler exists).
    """

    duration: float = 5.0
    dt: float = 0.001
    constraint_dt: float = 0.01
    terminal_tol: float = 1e-2
    equilibrium: str = "newton"
    codegen: bool | None = None

    def __post_init__(self) -> None:
        _seconds(self, "duration", "dt", "constraint_dt")
        if self.dt > self.constraint_dt or self.constraint_dt > self.duration:
            raise ValueError(
                f"need dt <= constraint_dt <= duration, got {self.dt}, {self.constraint_dt}, "
                f"{self.duration}"
            )
        if not 0 < self.terminal_tol < 0.5:
            raise ValueError(f"terminal_tol must be in (0, 0.5), got {self.terminal_tol!r}")
        if self.equilibrium not in ("newton", "variable"):
            raise ValueError(
                f"equilibrium must be 'newton' or 'variable', got {self.equilibrium!r}"
            )


@dataclass(frozen=True, kw_only=True)
class Cost:
    """What the NLP minimises.

    Parameters
    ----------
    objective : {"itae", "iae", "ise"}
        Integral criterion of the joint errors, summed over links.
    effort_weight : float
        Weight of the integral of squared torque, 1/(N m)^2.
    robust : {"sum", "worst"}
        Combine scenarios by their weighted sum or the worst one.
    """

    objective: str = "itae"
    effort_weight: float = 1e-6
    robust: str = "sum"

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"objective must be one of {OBJECTIVES}, got {self.objective!r}"
                f"{did_you_mean(str(self.objective), OBJECTIVES)}"
            )
        if self.robust not in ("sum", "worst"):
            raise ValueError(f"robust must be 'sum' or 'worst', got {self.robust!r}")
        if not self.effort_weight >= 0:
            raise ValueError(f"effort_weight must be non-negative, got {self.effort_weight!r}")


@dataclass(frozen=True, kw_only=True)
class GlobalSearch:
    """The global first stage and the IPOPT runs started from it.

    Parameters
    ----------
    samples : int
        Points of the first stage (seeded Latin hypercube in log gains).
    seed : int
        Seed of the first stage (the Monte Carlo check draws from ``seed + 1``).
    starts : int
        IPOPT runs from the best points of the first stage (default 1).
    max_iter : int, optional
        IPOPT iterations per run. Default (None): the controller kind's
        (:attr:`ControllerKind.max_iter`).
    """

    samples: int = 64
    seed: int = 0
    starts: int = 1
    max_iter: int | None = None

    def __post_init__(self) -> None:
        _counts(self, 1, "samples", "starts", *(() if self.max_iter is None else ("max_iter",)))
        if not isinstance(self.seed, numbers.Integral):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")


@dataclass(frozen=True, kw_only=True)
class SettlingSearch:
    """The search for the gains that settle the worst link soonest.

    Parameters
    ----------
    minimize_settling : bool
        After the first solve, tighten a common settling-time bound while the
        problem stays feasible (bisection), within the requirements.
    settling_iterations : int
        Solves of that search (fewer when a step gains less than 0.5 %).
    """

    minimize_settling: bool = True
    settling_iterations: int = 4

    def __post_init__(self) -> None:
        _counts(self, 0, "settling_iterations")


@dataclass(frozen=True, kw_only=True)
class Smoothing:
    """How the NLP's loop differs from the exact one.

    Parameters
    ----------
    smooth : float, optional
        Smoothing width of saturation, anti-windup and clipping inside the
        NLP. Default (None): the controller kind's
        (:attr:`ControllerKind.smooth`).
    margin : float, optional
        Fraction by which envelope bounds are tightened inside the NLP; the
        exact verification uses the requirements themselves. Default (None):
        the controller kind's. When the exact loop misses a requirement that
        the NLP met, the margin is widened (x3, up to 5 %) and the problem
        solved again from there, as long as that helps.
    """

    smooth: float | None = None
    margin: float | None = None

    def __post_init__(self) -> None:
        if self.margin is not None and not 0 <= self.margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {self.margin!r}")
        if self.smooth is not None and not self.smooth > 0:
            raise ValueError(f"smooth must be positive, got {self.smooth!r}")


@dataclass(frozen=True, kw_only=True)
class AllTimeCheck:
    """The exact check of the tuned loop, for all time.

    Parameters
    ----------
    horizon_cap : float
        Each scenario is simulated until its state is within
        ``convergence_tol`` of the loop's equilibrium, for at most this
        long, s (default 60); a loop not converged by then fails.
    convergence_tol : float
        How close to the equilibrium counts as there: every state within
        this fraction of its scale (the largest step, or the equilibrium
        value where larger), default 1e-4.
    """

    horizon_cap: float = 60.0
    convergence_tol: float = 1e-4

    def __post_init__(self) -> None:
        _seconds(self, "horizon_cap")
        if not 0 < self.convergence_tol < 0.01:
            raise ValueError(f"convergence_tol must be in (0, 0.01), got {self.convergence_tol!r}")


@dataclass(frozen=True, kw_only=True)
class RobustSearch:
    """The robust tuning's rounds: worst arms found in the uncertainty set, added, solved.

    Parameters
    ----------
    rounds : int
        Searches for the worst arms (each but the last followed by a solve with
        them; default 3).
    worst_arms : int
        Scenarios the worst arms take beside the nominal one (default 3); the
        NLP keeps that size from round to round, so it is compiled once.
    screen : int
        Random arms of the set screened by the exact check in each search,
        besides the box's corners (default 48).
    climbs : int
        Climbs of the smoothed worst requirement from the worst screened arms,
        on the loop's exact derivatives (default 2).
    robust_settling : int
        Steps of the settling search on the final scenarios (default 1; each
        solves the whole robust problem again).
    nominal_settling : int, optional
        Steps of the settling search on the nominal arm before the rounds
        (default None: ``settling_iterations``; each step costs a solve). The
        nominal settling the report gives beside the robust one is after
        these steps. Measured on the default run: 1 step took the PD from
        257 s to 118 s, but the default run as a whole from 640 s to 845 s of
        tuning (the quintic PID's rounds started from other gains and needed
        wider margins), with settling 2-10 % longer for three kinds.
    """

    rounds: int = 3
    worst_arms: int = 3
    screen: int = 48
    climbs: int = 2
    robust_settling: int = 1
    nominal_settling: int | None = None

    def __post_init__(self) -> None:
        _counts(self, 1, "rounds", "worst_arms")
        _counts(self, 0, "screen", "climbs", "robust_settling")
        if self.nominal_settling is not None:
            _counts(self, 0, "nominal_settling")


_CONCERNS: dict[str, Any] = {
    "discretisation": Discretisation,
    "cost": Cost,
    "search": GlobalSearch,
    "settling": SettlingSearch,
    "smoothing": Smoothing,
    "verification": AllTimeCheck,
    "robust_search": RobustSearch,
}
#: Every flat option name and the concern that owns it.
OWNER = {f.name: c for c, cls in _CONCERNS.items() for f in fields(cls)}


@dataclass(frozen=True, init=False)
class SolverOptions:
    """How the NLP is built, solved and verified: one object per concern.

    ``SolverOptions(dt=0.002, samples=8)`` is sugar: each flat keyword goes
    to the concern that owns it (here :class:`Discretisation` and
    :class:`GlobalSearch`); a concern may also be given whole
    (``SolverOptions(search=GlobalSearch(samples=8))``, or a mapping of its
    fields), and flat keywords then change that object.

    Parameters
    ----------
    **options
        Flat option names (any field of the concerns below) or whole
        concerns by the names below (an object or a mapping of its fields).

    Attributes
    ----------
    discretisation : Discretisation
    cost : Cost
    search : GlobalSearch
    settling : SettlingSearch
    smoothing : Smoothing
    verification : AllTimeCheck
    robust_search : RobustSearch

    Raises
    ------
    ValueError
        For an unknown keyword (the message suggests the nearest name) or a
        bad value (the concern's own check).
    """

    discretisation: Discretisation = field(default_factory=Discretisation)
    cost: Cost = field(default_factory=Cost)
    search: GlobalSearch = field(default_factory=GlobalSearch)
    settling: SettlingSearch = field(default_factory=SettlingSearch)
    smoothing: Smoothing = field(default_factory=Smoothing)
    verification: AllTimeCheck = field(default_factory=AllTimeCheck)
    robust_search: RobustSearch = field(default_factory=RobustSearch)

    def __init__(self, **options: Any) -> None:
        flat: dict[str, dict[str, Any]] = {c: {} for c in _CONCERNS}
        given: dict[str, Any] = {}
        for name, value in options.items():
            if name in _CONCERNS:
                given[name] = value
            elif name in OWNER:
                flat[OWNER[name]][name] = value
            else:
                known = [*_CONCERNS, *OWNER]
                raise ValueError(f"unknown solver option {name!r}{did_you_mean(name, known)}")
        for concern, cls in _CONCERNS.items():
            obj: Any = given.get(concern)
            if obj is None:
                obj = cls(**flat[concern])
            elif isinstance(obj, dict):
                obj = _from_mapping(concern, cls, {**obj, **flat[concern]})
            elif isinstance(obj, cls):
                obj = replace(obj, **flat[concern]) if flat[concern] else obj
            else:
                raise ValueError(
                    f"solver option {concern!r} must be a {cls.__name__} or a table, "
                    f"got {type(obj).__name__}"
                )
            object.__setattr__(self, concern, obj)
        cap, window = self.verification.horizon_cap, self.discretisation.duration
        if cap < window:
            raise ValueError(f"horizon_cap must be at least duration, got {cap} < {window}")

    def replace(self, **options: Any) -> SolverOptions:
        """A copy with flat options or whole concerns changed: ``replace(robust="worst")``."""
        return SolverOptions(**{c: getattr(self, c) for c in _CONCERNS}, **options)

    @staticmethod
    def keys() -> tuple[str, ...]:
        """Every option name ``SolverOptions`` takes: the concerns and their flat fields."""
        return (*_CONCERNS, *OWNER)


def _from_mapping(concern: str, cls: type, table: dict[str, Any]) -> Any:
    known = [f.name for f in fields(cls)]
    for k in table:
        if k not in known:
            raise ValueError(f"unknown solver option '{concern}.{k}'{did_you_mean(k, known)}")
    return cls(**table)
