"""The worst arms of an uncertainty set for given gains: found, not guessed.

At fixed gains, the arms of the box (:class:`~controlarm.tune.Uncertainty`)
are ranked by the exact all-time check (:func:`check_arms`: the worst
requirement's excess over its limit). The search:

1. screens the box's corners and a seeded sample of it with the exact check
   (one batch);
2. from the worst few, climbs the smoothed loop's worst requirement row (a
   log-sum-exp of the NLP's rows of the first scenario, at the requirements
   themselves, as a function of the point ``z`` of the box) with L-BFGS-B in
   ``[-1, 1]^d``, on the compiled loop's exact derivatives (CasADi's reverse
   mode through the shooting);
3. checks where each climb ended with the exact check again.

Every arm it looked at comes back, worst first, with why it was looked at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from .._typing import Gains
from ..arm import RigidArm
from ..blocks._codegen import compile_function
from ._nlp import _ScenarioTemplate, _theta, shooting_of
from ._problem import TuningProblem
from ._uncertainty import Uncertainty
from ._verify import ArmOutcome, check_arms

__all__ = ["WorstCase", "worst_cases"]

SEARCH_STREAM = 3
"""The search's draws come from ``default_rng([seed, 3, round])``: never the certificate's."""
_SHARPNESS = 500.0  # log-sum-exp of rows in progress units: a 0.002 resolution
_IGNORED = ("settling", "terminal state")  # rows that are zero (inactive) at the check


@dataclass(frozen=True, kw_only=True)
class WorstCase:
    """An arm of the uncertainty set and what the exact check says of the gains on it.

    Attributes
    ----------
    z : ndarray
        Its point in the box (``[-1, 1]^d``).
    arm : RigidArm
    outcome : ArmOutcome
        The exact check (``excess > 0``: a requirement fails on it).
    how : str
        Why it was looked at: ``"corner"``, ``"random draw"``, or the climb
        from one of these (``"search from random draw"``).
    """

    z: np.ndarray
    arm: RigidArm
    outcome: ArmOutcome
    how: str

    @property
    def excess(self) -> float:
        return self.outcome.excess


class _Violation:
    """``(x, z) -> (V, dV/dz)``: the smoothed worst row of the first scenario at the gains'
    coding ``x`` on the arm at ``z``, compiled once per problem (then cached on disk)."""

    def __init__(self, problem: TuningProblem, uncertainty: Uncertainty, codegen: bool | None):
        ctrl, loop, shoot, F, tgrid, cidx = shooting_of(problem, arm_derivatives=True)
        template = _ScenarioTemplate(problem, problem.scenarios[0], shoot, F, loop, ctrl)
        coding = problem.coding()
        fn, rows = template.function(coding.size, tgrid, cidx)
        keep = np.concatenate(
            [
                np.full(int(r.values.numel()), not r.name.startswith(_IGNORED) and not r.equality)
                for r in rows
            ]
        )
        base = problem.arm
        d = uncertainty.dimension(base)
        theta0 = _theta(base)
        # theta is affine in z (factors scale, the payload adds): its columns exactly
        A = (
            np.column_stack(
                [
                    _theta(uncertainty.arm_at(base, e)) - _theta(uncertainty.arm_at(base, 0 * e))
                    for e in np.eye(d)
                ]
            )
            if d
            else np.zeros((theta0.size, 0))
        )
        offset = _theta(uncertainty.arm_at(base, np.zeros(d))) if d else theta0
        x = ca.MX.sym("x", coding.size)
        z = ca.MX.sym("z", d)
        theta = ca.DM(offset) + ca.mtimes(ca.DM(A), z)
        _, g, _, stab = fn(x, theta, ca.DM.zeros(1, cidx.size), 0.0)
        g = g[np.flatnonzero(keep).tolist()]
        if stab.numel():
            g = ca.vertcat(g, stab)
        top = ca.mmax(g)  # log-sum-exp about the largest row: no overflow
        V = top + ca.log(ca.sum1(ca.exp(_SHARPNESS * (g - top)))) / _SHARPNESS
        self.fn = compile_function(
            ca.Function("worst_row", [x, z], [V, ca.gradient(V, z)]), enabled=codegen
        )
        self.coding = coding

    def climb(self, gains: Gains, z0: np.ndarray, iterations: int) -> np.ndarray:
        """The point of the box near ``z0`` where the smoothed worst row is largest."""
        x = self.coding.encode(gains)

        def negative(z):
            V, dV = self.fn(x, z)
            v = float(V)
            if not math.isfinite(v):  # an unstable arm: as bad as it gets
                return -1e3, np.zeros(z.size)
            return -v, -np.array(dV).ravel()

        res = minimize(
            negative,
            z0,
            jac=True,
            method="L-BFGS-B",
            bounds=[(-1.0, 1.0)] * z0.size,
            options={"maxiter": iterations},
        )
        return np.clip(res.x, -1.0, 1.0)


_CACHE: dict[int, tuple[TuningProblem, Uncertainty, _Violation]] = {}


def _violation(problem: TuningProblem, uncertainty: Uncertainty) -> _Violation:
    """The problem's :class:`_Violation`, built once per problem and set."""
    key = id(problem)
    got = _CACHE.get(key)
    if got is None or got[0] is not problem or got[1] != uncertainty:
        _CACHE.clear()  # one problem at a time
        got = (
            problem,
            uncertainty,
            _Violation(problem, uncertainty, problem.solver.discretisation.codegen),
        )
        _CACHE[key] = got
    return got[2]


def worst_cases(
    problem: TuningProblem,
    gains: Gains,
    uncertainty: Uncertainty,
    *,
    samples: int = 48,
    climbs: int = 2,
    iterations: int = 15,
    round_: int = 0,
    executor: Any = None,
) -> list[WorstCase]:
    """The arms of ``uncertainty`` around the problem's arm on which ``gains`` do worst.

    Parameters
    ----------
    problem : TuningProblem
        Its first scenario is the experiment (its arm the box's centre).
    gains : dict
    uncertainty : Uncertainty
    samples : int
        Random points screened besides the corners.
    climbs : int
        Climbs of the smoothed worst row, from the worst screened points.
    iterations : int
        L-BFGS-B iterations per climb.
    round_ : int
        Which of the search's seeded draws (one per round of the robust tuning).
    executor : optional
        Where the exact checks' batches run.

    Returns
    -------
    list of WorstCase
        Every arm looked at, worst first.
    """
    base = problem.arm
    nominal = replace(problem, scenarios=problem.scenarios[:1])
    rng = np.random.default_rng([problem.solver.search.seed, SEARCH_STREAM, round_])
    corners = uncertainty.corners(base)
    Z = np.vstack([corners, uncertainty.sample(base, rng, samples)])
    how = ["corner"] * len(corners) + ["random draw"] * samples
    found = _checked(nominal, gains, uncertainty, Z, how, executor)
    if climbs and uncertainty.dimension(base):
        viol = _violation(nominal, uncertainty)
        starts = found[:climbs]
        Zc = np.array([viol.climb(gains, w.z, iterations) for w in starts])
        found += _checked(
            nominal, gains, uncertainty, Zc, [f"search from {w.how}" for w in starts], executor
        )
    return sorted(found, key=lambda w: -w.excess)


def _checked(problem, gains, uncertainty, Z, how, executor) -> list[WorstCase]:
    arms = [uncertainty.arm_at(problem.arm, z) for z in Z]
    outcomes, _ = check_arms(problem, gains, arms, executor=executor)
    found = [
        WorstCase(z=np.array(z), arm=a, outcome=o, how=h)
        for z, a, o, h in zip(Z, arms, outcomes, how, strict=True)
    ]
    return sorted(found, key=lambda w: -w.excess)
