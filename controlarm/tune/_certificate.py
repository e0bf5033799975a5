"""The certificate of tuned gains: fresh arms from the uncertainty set, a stated bound.

``N`` arms drawn from the set with their own seed (never used as scenarios),
each checked for all time as :func:`~controlarm.tune.verify` checks the
nominal arm; ``k`` of them fail. The statement is the exact (Clopper-Pearson)
one-sided binomial bound: with confidence ``1 - alpha`` the probability that
an arm drawn from the set fails is below ``p_hi``, the ``p`` at which ``k``
or fewer failures in ``N`` draws have probability ``alpha``
(``1 - alpha**(1/N)`` for ``k = 0``: 1.0 % for 300 arms at 95 %).

The arms are simulated in the form the tuner's verification simulates: where the
problem's arm (or a drawn one) has dry friction, by exact stick-slip, each arm to its
rest in the dead band (and against its joint stops when the problem requires
:class:`~controlarm.tune.JointLimits`); with ``sensors``/``timing`` on a sampled loop,
each arm with its own seeded noise and jitter (see :mod:`._exact_arms`). The
certificate's text says which. A frictionless, noise-free problem is checked as
before: one compiled batch (:func:`~controlarm.tune._verify.check_arms`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from .._typing import Gains
from ..simulation import Sensors, Timing
from ..simulation._sensors import check_effects
from ._exact_arms import check_exact, check_noisy, has_dry_friction, joint_stops, noise_seed
from ._problem import TuningProblem
from ._uncertainty import Uncertainty
from ._verify import ArmOutcome, check_arms

__all__ = ["Certificate", "certify", "failure_bound"]

CERTIFICATE_STREAM = 2
"""The certificate's draws come from ``default_rng([seed, 2])`` (the worst-case search
uses other streams of the same seed), so they are never the tuner's scenarios."""


def failure_bound(failures: int, samples: int, confidence: float = 0.95) -> float:
    """The exact one-sided upper confidence bound on a failure probability.

    Parameters
    ----------
    failures, samples : int
        ``k`` failures seen in ``N`` independent draws (``0 <= k <= N``, ``N >= 1``).
    confidence : float
        ``1 - alpha``, in (0, 1).

    Returns
    -------
    float
        The Clopper-Pearson bound: the ``p`` with ``P(X <= k; N, p) = alpha``
        (``1`` when every draw failed).

    Examples
    --------
    >>> round(failure_bound(0, 300), 5)
    0.00994
    """
    k, N = int(failures), int(samples)
    if N < 1 or not 0 <= k <= N:
        raise ValueError(f"need 0 <= failures <= samples and samples >= 1, got {k} of {N}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if k == N:
        return 1.0
    return float(stats.beta.ppf(confidence, k + 1, N - k))


@dataclass(frozen=True, kw_only=True)
class Certificate:
    """What fresh arms from the uncertainty set say about tuned gains.

    Attributes
    ----------
    samples, failures : int
        Arms drawn and arms on which a requirement broke (for all time).
    confidence : float
    bound : float
        With that confidence, the failure probability on the set is below it.
    seed : int
        The draws' seed (stream :data:`CERTIFICATE_STREAM` of it).
    uncertainty : str
        The set, in words.
    horizon : float
        How long each arm was simulated, s (by exact stick-slip, each arm runs to its
        rest or the cap: the longest run).
    worst : str or None
        The worst failing arm's parameters, in words (None if none failed).
    worst_failed : tuple of str
        Which requirements broke on it.
    simulated : str
        How the arms were simulated, in words, where it is not the plain exact loop
        (``"exact stick-slip friction"``, the noise and jitter drawn per arm); empty
        for a frictionless, noise-free problem.
    """

    samples: int
    failures: int
    confidence: float
    bound: float
    seed: int
    uncertainty: str
    horizon: float
    worst: str | None = None
    worst_failed: tuple[str, ...] = ()
    simulated: str = ""

    @property
    def holds_on(self) -> int:
        """How many arms met every requirement."""
        return self.samples - self.failures

    @property
    def fraction(self) -> float:
        """The share of arms that met every requirement."""
        return self.holds_on / self.samples

    def text(self) -> str:
        """The statement: ``0 of 300 failed: with 95 % confidence ... below 1.0 %``."""
        head = (
            f"{self.failures} of {self.samples} arms ({self.uncertainty}) failed: with "
            f"{100 * self.confidence:g} % confidence the failure probability on this set is "
            f"below {100 * self.bound:.1f} %"
        )
        if self.simulated:
            head = f"{head} (simulated: {self.simulated})"
        if self.worst is None:
            return head
        return f"{head}; worst: {self.worst} ({', '.join(self.worst_failed)})"


def certify(
    problem: TuningProblem,
    gains: Gains,
    uncertainty: Uncertainty,
    samples: int,
    *,
    confidence: float = 0.95,
    executor: Any = None,
    sensors: Sensors | None = None,
    timing: Timing | None = None,
) -> Certificate:
    """Check ``gains`` on ``samples`` fresh arms from ``uncertainty`` around the problem's arm.

    Each arm is checked on the first scenario for all time (as
    :func:`~controlarm.tune.verify` checks the nominal one); the result
    states the exact binomial bound (:func:`failure_bound`). An arm with dry
    friction is simulated by exact stick-slip (each arm as the verification runs
    it, to its rest in the dead band; with joint stops where the problem requires
    :class:`~controlarm.tune.JointLimits`), on forked workers or ``executor``.

    Parameters
    ----------
    problem : TuningProblem
        Its arm is the set's centre; its first scenario the experiment; its
        ``solver.search.seed`` the seed (stream :data:`CERTIFICATE_STREAM`).
    gains : dict
        The gains to certify, by name (one value per link).
    uncertainty : Uncertainty
        The set the arms are drawn from.
    samples : int
        How many arms.
    confidence : float
        Of the stated bound (default 95 %).
    executor : optional
        Where the batch runs (see :func:`~controlarm.simulate_batch`).
    sensors, timing : Sensors, Timing, optional
        Measurement noise and sample-time jitter or computation delay of a sampled
        loop (``problem.sample_time`` set; see :meth:`~controlarm.SampledLoop.with_options`;
        default the problem's own ``sensors`` and ``timing``):
        arm ``k`` draws its own realisation, seeded with
        :func:`~controlarm.tune._exact_arms.noise_seed` ``(seed, k)``, in this process.

    Returns
    -------
    Certificate
        Its ``simulated`` says how the arms were simulated where it is not the plain
        exact loop.
    """
    if not (isinstance(samples, int) and samples >= 1):
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    seed = problem.solver.search.seed
    rng = np.random.default_rng([seed, CERTIFICATE_STREAM])
    base = problem.arm
    Z = uncertainty.sample(base, rng, samples)
    arms = [uncertainty.arm_at(base, z) for z in Z]
    sensors = problem.sensors if sensors is None else sensors  # the problem's, by default
    timing = problem.timing if timing is None else timing
    outcomes, horizon, simulated = _check(problem, gains, arms, executor, sensors, timing)
    failed = [k for k, o in enumerate(outcomes) if not o.holds]
    worst = max(failed, key=lambda k: outcomes[k].excess, default=None)
    return Certificate(
        samples=samples,
        failures=len(failed),
        confidence=confidence,
        bound=failure_bound(len(failed), samples, confidence),
        seed=seed,
        uncertainty=uncertainty.text(base),
        horizon=horizon,
        worst=None if worst is None else uncertainty.describe(base, Z[worst]),
        worst_failed=() if worst is None else outcomes[worst].failed,
        simulated=simulated,
    )


def _check(
    problem: TuningProblem,
    gains: Gains,
    arms: list,
    executor: Any,
    sensors: Sensors | None,
    timing: Timing | None,
) -> tuple[list[ArmOutcome], float, str]:
    """The arms' outcomes, the horizon and how they were simulated (words; empty: the
    plain exact loop, one batch as before)."""
    check_effects(problem.sample_time, sensors, timing)
    if any(e is not None and e.active for e in (sensors, timing)):
        if executor is not None:
            raise ValueError(
                "the certificate of a sampled loop with sensors or timing runs in this "
                "process: executor= is not available for it"
            )
        seed = problem.solver.search.seed
        seeds = [noise_seed(seed, k) for k in range(len(arms))]
        outcomes, horizon = check_noisy(
            problem, gains, arms, seeds, sensors=sensors, timing=timing
        )
        return outcomes, horizon, _effects_words(sensors, timing, seed)
    if problem.sample_time is None and any(map(has_dry_friction, [problem.arm, *arms])):
        outcomes, horizon = check_exact(problem, gains, arms, executor=executor)
        stops = " and joint stops" if joint_stops(problem) == "stop" else ""
        return outcomes, horizon, f"exact stick-slip friction{stops}, each arm to rest"
    outcomes, horizon = check_arms(problem, gains, arms, executor=executor)
    return outcomes, horizon, ""


def _effects_words(sensors: Sensors | None, timing: Timing | None, seed: int) -> str:
    """``"noise q 0.0001 rad, qd 0.01 rad/s, jitter 2e-05 s (uniform), ..."``."""
    words = []
    if sensors is not None and sensors.active:
        words.append(
            f"noise q {_per_joint(sensors.q_std)} rad, qd {_per_joint(sensors.qd_std)} rad/s"
        )
    if timing is not None and timing.jitter > 0:
        words.append(f"jitter {timing.jitter:g} s ({timing.distribution})")
    if timing is not None and timing.computation_delay > 0:
        words.append(f"computation delay {timing.computation_delay:g} s")
    return (
        f"{', '.join(words)}; a realisation per arm, seeded from [{seed}, 3, arm], rest "
        "and stability of the noise-free loop"
    )


def _per_joint(value: Any) -> str:
    return f"{value:g}" if np.ndim(value) == 0 else "/".join(f"{v:g}" for v in value)
