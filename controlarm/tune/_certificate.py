"""The certificate of tuned gains: fresh arms from the uncertainty set, a stated bound.

``N`` arms drawn from the set with their own seed (never used as scenarios),
each checked for all time as :func:`~controlarm.tune.verify` checks the
nominal arm; ``k`` of them fail. The statement is the exact (Clopper-Pearson)
one-sided binomial bound: with confidence ``1 - alpha`` the probability that
an arm drawn from the set fails is below ``p_hi``, the ``p`` at which ``k``
or fewer failures in ``N`` draws have probability ``alpha``
(``1 - alpha**(1/N)`` for ``k = 0``: 1.0 % for 300 arms at 95 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from .._typing import Gains
from ._problem import TuningProblem
from ._uncertainty import Uncertainty
from ._verify import check_arms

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
        How long each arm was simulated, s.
    worst : str or None
        The worst failing arm's parameters, in words (None if none failed).
    worst_failed : tuple of str
        Which requirements broke on it.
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
) -> Certificate:
    """Check ``gains`` on ``samples`` fresh arms from ``uncertainty`` around the problem's arm.

    Each arm is checked on the first scenario for all time (as
    :func:`~controlarm.tune.verify` checks the nominal one); the result
    states the exact binomial bound (:func:`failure_bound`).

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

    Returns
    -------
    Certificate
    """
    if not (isinstance(samples, int) and samples >= 1):
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    seed = problem.solver.search.seed
    rng = np.random.default_rng([seed, CERTIFICATE_STREAM])
    base = problem.arm
    Z = uncertainty.sample(base, rng, samples)
    arms = [uncertainty.arm_at(base, z) for z in Z]
    outcomes, horizon = check_arms(problem, gains, arms, executor=executor)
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
    )
