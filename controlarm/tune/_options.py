"""How a tuning problem is discretised, searched, solved and verified."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._validation import did_you_mean

__all__ = ["OBJECTIVES", "SolverOptions"]

OBJECTIVES = ("itae", "iae", "ise")


@dataclass(frozen=True)
class SolverOptions:
    """How the NLP is built and solved.

    Parameters
    ----------
    duration : float
        Simulated time of each scenario, s (default 5).
    dt : float
        RK4 step of the shooting discretisation, s (default 1 ms).
    constraint_dt : float
        Spacing of the envelope constraints, s (default 10 ms).
    objective : {"itae", "iae", "ise"}
        Integral criterion of the joint errors, summed over links.
    effort_weight : float
        Weight of the integral of squared torque, 1/(N m)^2.
    robust : {"sum", "worst"}
        Combine scenarios by their weighted sum or the worst one.
    starts : int
        IPOPT runs from the best points of the global first stage (default
        1: on the default problems a second start has not done better).
    samples : int
        Points of the global first stage (seeded Latin hypercube in log gains).
    seed : int
        Seed of the first stage.
    max_iter : int, optional
        IPOPT iterations per run. Default (None): 80; 150 for the fuzzy PD,
        which needs more from the default start.
    minimize_settling : bool
        After the first solve, tighten a common settling-time bound while the
        problem stays feasible (bisection), to find the gains that settle the
        worst link soonest within the requirements.
    settling_iterations : int
        Solves of that search (fewer when a step gains less than 0.5 %).
    smooth : float, optional
        Smoothing width of saturation, anti-windup and clipping inside the
        NLP. Default (None): 0.1 N m for PD and PID; 1.0 for the fuzzy PD
        (its input clipping, which spans [-1, 1], smoothed only within 0.5
        of the range's ends, so that near rest the NLP's loop is the exact
        one; see :func:`~controlarm.fuzzy_pd`).
    margin : float, optional
        Fraction by which envelope bounds are tightened inside the NLP; the
        exact verification uses the requirements themselves. Default (None):
        0.005 for PD and PID (a 2 % overshoot bound becomes 1.99 %), 0.02
        for the fuzzy PD, whose smoothed clipping differs more from the
        exact one. When the exact loop misses a requirement
        that the NLP met, the margin is widened (x3, up to 5 %) and the
        problem solved again from there, as long as that helps.
    codegen : bool or None
        Generated C for the NLP (None: where a compiler exists).
    terminal_tol : float
        Inside the NLP, for all time: the loop's equilibrium under the final
        reference is a variable (``f(x_eq) = 0``), the requirements apply
        to it, and every state at the end of the window must be within this
        fraction of its scale of it (default 1e-2; tighter keeps IPOPT from
        converging), so that IPOPT cannot win with a response still moving
        when the window ends.
    equilibrium : {"newton", "variable"}
        How the NLP knows each scenario's equilibrium: ``"newton"``
        (default), four Newton steps on the exact Jacobian from the state at
        the end of the window, unrolled in the expression graph (no extra
        variables); ``"variable"``, decision variables tied to the gains by
        equality constraints ``f(x_eq) = 0``, with which IPOPT converges
        more slowly, or not at all on robust problems.
    horizon_cap : float
        Verification for all time: each scenario is simulated until its
        state is within ``convergence_tol`` of the loop's equilibrium, for at
        most this long, s (default 60); a loop not converged by then fails.
    convergence_tol : float
        How close to the equilibrium counts as there: every state within
        this fraction of its scale (the largest step, or the equilibrium
        value where larger), default 1e-4.
    """

    duration: float = 5.0
    dt: float = 0.001
    constraint_dt: float = 0.01
    objective: str = "itae"
    effort_weight: float = 1e-6
    robust: str = "sum"
    starts: int = 1
    samples: int = 64
    seed: int = 0
    max_iter: int | None = None
    minimize_settling: bool = True
    settling_iterations: int = 4
    smooth: float | None = None
    margin: float | None = None
    codegen: bool | None = None
    terminal_tol: float = 1e-2
    equilibrium: str = "newton"
    horizon_cap: float = 60.0
    convergence_tol: float = 1e-4

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"objective must be one of {OBJECTIVES}, got {self.objective!r}"
                f"{did_you_mean(str(self.objective), OBJECTIVES)}"
            )
        if self.robust not in ("sum", "worst"):
            raise ValueError(f"robust must be 'sum' or 'worst', got {self.robust!r}")
        for name in ("duration", "dt", "constraint_dt", "horizon_cap"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
        if self.dt > self.constraint_dt or self.constraint_dt > self.duration:
            raise ValueError(
                f"need dt <= constraint_dt <= duration, got {self.dt}, {self.constraint_dt}, "
                f"{self.duration}"
            )
        for name in ("starts", "samples", "max_iter", "settling_iterations"):
            v = getattr(self, name)
            if name == "max_iter" and v is None:
                continue
            if not (isinstance(v, int) and v >= (0 if name == "settling_iterations" else 1)):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.horizon_cap < self.duration:
            raise ValueError(
                f"horizon_cap must be at least duration, got {self.horizon_cap} < {self.duration}"
            )
        if self.equilibrium not in ("newton", "variable"):
            raise ValueError(
                f"equilibrium must be 'newton' or 'variable', got {self.equilibrium!r}"
            )
        if not 0 < self.terminal_tol < 0.5:
            raise ValueError(f"terminal_tol must be in (0, 0.5), got {self.terminal_tol!r}")
        if not 0 < self.convergence_tol < 0.01:
            raise ValueError(f"convergence_tol must be in (0, 0.01), got {self.convergence_tol!r}")
        if self.margin is not None and not 0 <= self.margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {self.margin!r}")
        if self.smooth is not None and not self.smooth > 0:
            raise ValueError(f"smooth must be positive, got {self.smooth!r}")
        if not self.effort_weight >= 0:
            raise ValueError(f"effort_weight must be non-negative, got {self.effort_weight!r}")
