"""What a tuning run returns: gains, solver story, verified metrics, requirement table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..metrics import StepMetrics
from ._bound import MinimumTime
from ._equilibrium import Equilibrium
from ._problem import TuningProblem

__all__ = ["MonteCarloCheck", "RequirementCheck", "TuningResult", "TuningRun"]


@dataclass(frozen=True)
class RequirementCheck:
    """One requirement on one link in one scenario, checked by exact simulation.

    Attributes
    ----------
    requirement : str
        What is checked, with its unit, e.g. ``"undershoot (%)"``.
    link : int
        Link number, from 1.
    scenario : str
        Scenario name.
    value : float
        The measured value (``inf`` when the simulation failed).
    limit : float
        The requirement's bound.
    holds : bool
        The value is within the limit.
    binds : bool
        It holds with less than 5 % of the limit to spare (an active constraint).
    at_least : bool
        The value must be at or above the limit (a margin), not at or below it.
    """

    requirement: str
    link: int
    scenario: str
    value: float
    limit: float
    holds: bool
    binds: bool
    at_least: bool = False

    @property
    def excess(self) -> float:
        """How far the value is past its limit, relative to the limit (0 where it holds)."""
        past = self.limit - self.value if self.at_least else self.value - self.limit
        return max(0.0, past) / max(abs(self.limit), 1e-9)

    @property
    def relation(self) -> str:
        """``">="`` or ``"<="``: how the value must stand to the limit."""
        return ">=" if self.at_least else "<="


@dataclass(frozen=True, kw_only=True)
class MonteCarloCheck:
    """The robustness check: seeded random arms on which every requirement still holds.

    Attributes
    ----------
    samples : int
        Random arms drawn.
    fraction : float
        The fraction of them on which every requirement holds, for all time.
    seed : int
        Seed of the draw.
    variation : float
        Relative range of the parameters (``0.1``: +-10 %).
    horizon : float
        How long each arm was simulated, s.
    unstable : int
        Arms whose simulation ran but whose equilibrium is not stable.
    not_at_rest : int
        Arms not at rest by the end of the run.
    """

    samples: int
    fraction: float
    seed: int
    variation: float
    horizon: float
    unstable: int
    not_at_rest: int

    @property
    def holds_on(self) -> int:
        """How many arms meet every requirement."""
        return round(self.fraction * self.samples)


@dataclass(frozen=True, kw_only=True)
class RobustStory:
    """How robust gains were found: the nominal answer, the worst arms added, what blocks.

    Attributes
    ----------
    uncertainty : str
        The set, in words.
    nominal_gains : dict
        The gains tuned on the nominal arm alone (the first stage).
    nominal_settling : float
        Their worst settling time on the nominal arm, s; beside the robust
        gains' it says what robustness costs.
    nominal_holds : bool
        Whether they meet every requirement on the nominal arm.
    scenarios : tuple of (str, str)
        The scenarios the tuning ended with and why each was added.
    rounds : int
        Searches for the worst arm that ran.
    worst : str
        The worst arm the last search found, in words.
    worst_excess : float
        Its worst requirement's excess over the limit, relative (> 0: fails).
    worst_failed : tuple of str
        What broke on it (empty if nothing).
    blocked : str or None
        Why no gains of this structure hold on the set, when the tuning shows
        it: the binding requirement on the worst arm and the bound that stops it.
    screen_share : float
        The share of the last search's random arms on which the chosen gains
        held (the certificate is the statement; this is what chose them).
    """

    uncertainty: str
    nominal_gains: dict[str, tuple[float, ...]]
    nominal_settling: float
    nominal_holds: bool
    scenarios: tuple[tuple[str, str], ...]
    rounds: int
    worst: str
    worst_excess: float
    worst_failed: tuple[str, ...] = ()
    blocked: str | None = None
    screen_share: float = float("nan")


@dataclass(frozen=True, kw_only=True)
class TuningRun:
    """One IPOPT run of a tuning and the exact verification of its point.

    Attributes
    ----------
    label : str
        Which run: ``"start 1"``, ``"settling <= 1.234 s"``, ...
    gains : dict of str to tuple of float
        The point it ended at.
    objective : float
        NLP objective there (smoothed model; NaN if interrupted).
    status : str
        IPOPT's return status.
    iterations : int
    violation : float
        Largest NLP constraint value (<= 0 where every constraint holds).
    margin : float
        The constraint margin it was solved with.
    settling_bound : float or None
        The common settling-time bound it was solved with, s.
    holds : bool
        Every requirement holds in the exact simulation of its gains.
    worst_settling : float
        Worst-link settling time of that simulation, s.
    """

    label: str
    gains: dict[str, tuple[float, ...]]
    objective: float
    status: str
    iterations: int
    violation: float
    margin: float
    settling_bound: float | None
    holds: bool
    worst_settling: float


@dataclass(frozen=True)
class TuningResult:
    """The outcome of :func:`controlarm.tune`.

    Attributes
    ----------
    controller : str
    gains : dict of str to tuple of float
        Per-link gains, e.g. ``{"kp": (..), "ki": (..), "kd": (..)}``.
    objective : float
        NLP objective at the gains (smoothed model).
    success : bool
        The solver converged and every requirement holds in the exact
        simulation.
    status : str
        IPOPT's return status of the chosen run (or ``"interrupted"``).
    message : str
        One sentence on the outcome, naming a failed requirement if any.
    iterations : int
        IPOPT iterations, all runs together.
    wall_time : float
        Seconds, compilation included.
    compile_time : float
        Seconds spent building and compiling the NLP.
    verified : tuple of StepMetrics
        Exact-simulation metrics of the tuned gains, one per scenario.
    baseline : tuple of StepMetrics
        The same for Table 3's gains on the same model and limits.
    baseline_gains : dict
    checks : tuple of RequirementCheck
        The requirement table of the tuned gains.
    baseline_checks : tuple of RequirementCheck
    bound : MinimumTime or None
        The minimum-time move of the first scenario.
    runs : tuple of TuningRun
        Each IPOPT run, in order.
    monte_carlo : MonteCarloCheck or None
        The robustness check, where the run asked for one.
    problem : TuningProblem
    equilibria : tuple of Equilibrium
        Per scenario: where the exact loop comes to rest with the tuned
        gains, its eigenvalues and slowest time constant, and when it got
        there (the verification runs until then, see
        :func:`~controlarm.tune.verify`).
    timings : dict of str to float
        Where the wall time went, s: ``"build and compile"``, ``"global
        stage"``, ``"IPOPT"``, ``"exact verification"``, ``"baseline
        verification"``, ``"Monte Carlo"``, ``"minimum-time bound"`` and
        ``"total"`` (stages that did not run are absent).
    certificate : Certificate or None
        The tuned gains on fresh arms from the uncertainty set, as a
        statistical statement (:class:`~controlarm.tune.Certificate`).
    robust : RobustStory or None
        How the robust gains were found (None for a nominal tuning).
    margins : MarginsSummary or None
        The tuned loop's worst gain, phase and disk margins per joint over a
        grid of poses, where the run asked for them (the command line does by
        default, ``--margins``).
    sample_study : SampleTimeStudy or None
        The tuned gains checked in continuous time and at 1, 2, 5 and 10 ms
        (:func:`~controlarm.tune.sample_time_study`), where the run asked for
        it (``--sample-time``, ``--sample-study``).
    """

    controller: str
    gains: dict[str, tuple[float, ...]]
    objective: float
    success: bool
    status: str
    message: str
    iterations: int
    wall_time: float
    compile_time: float
    verified: tuple[StepMetrics | None, ...]
    baseline: tuple[StepMetrics | None, ...]
    baseline_gains: dict[str, tuple[float, ...]]
    checks: tuple[RequirementCheck, ...]
    baseline_checks: tuple[RequirementCheck, ...]
    bound: MinimumTime | None
    runs: tuple[TuningRun, ...] = field(default=())
    monte_carlo: MonteCarloCheck | None = None
    problem: TuningProblem | None = None
    equilibria: tuple[Equilibrium, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)
    sample_study: Any = None
    certificate: Any = None
    robust: RobustStory | None = None
    margins: Any = None

    @property
    def worst_settling_time(self) -> float:
        """Largest settling time over links and scenarios, s (inf where a simulation failed)."""
        if any(sm is None for sm in self.verified):
            return math.inf
        return max(m.settling_time for sm in self.verified if sm is not None for m in sm)

    @property
    def requirements_hold(self) -> bool:
        return all(c.holds for c in self.checks)

    def failed(self) -> list[RequirementCheck]:
        return [c for c in self.checks if not c.holds]
