"""Robust tuning: gains for the family of arms, not for the model.

1. Tune on the nominal arm, as a nominal tuning does (that answer is kept:
   its settling beside the robust one is what robustness costs).
2. Search the uncertainty set for the arms on which the current gains do
   worst (:func:`~controlarm.tune._worst.worst_cases`: the box's corners and
   a seeded sample screened by the exact check, then climbs of the smoothed
   worst requirement on the loop's exact derivatives). If none fails, stop.
3. Put the worst arms into the problem as scenarios (a fixed number of
   them, so the NLP keeps its shape and is compiled once: its arms are
   parameters), solve again from the current gains, and go to 2 while the
   budget (``solver.robust_search.rounds``) lasts.
4. Tighten the common settling bound on the final scenarios (the settling
   search), then certify the gains on fresh arms from the set
   (:func:`~controlarm.tune._certificate.certify`).

Where the solve cannot make the gains hold on a worst arm, the story says
which requirement binds there and which gain bounds the solution sits on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ._certificate import Certificate, certify
from ._problem import TuningProblem
from ._result import RobustStory, TuningResult
from ._worst import WorstCase, worst_cases

__all__ = ["finished", "robust_tune"]

_SAME = 0.05  # two points of the box this close (in each coordinate) are one arm


def robust_tune(
    tuning: Any, problem: TuningProblem, certificate: int, bound: bool
) -> TuningResult:
    """Run the robust rounds on a nominal ``_Tuning`` whose stages have run (the nominal
    answer is its chosen point); the result carries the story and the certificate."""
    unc = problem.uncertainty
    if unc is None:
        raise ValueError("robust_tune needs a problem with an uncertainty set")
    say: Callable[[str], None] = tuning.say
    opts = problem.solver.robust_search
    nominal = tuning.problem
    first = tuning.chosen
    log = _Rounds(why={}, tried=[])
    say(f"  robust: worst arms of {unc.text(problem.arm)} for the gains so far")
    if first.holds:
        _search_and_solve(tuning, problem, unc, log)
    else:  # nothing to make robust: the model's own answer fails
        say("  the gains fail on the model itself: no robust rounds")
        log.blocked = "the requirements do not hold on the nominal arm itself"
    tried, why, last, rounds, blocked = log.tried, log.why, log.last, log.rounds, log.blocked
    # the point that holds on the nominal arm and on most of the screened arms (a later
    # round's solve can end worse than an earlier one: IPOPT at its iteration limit)
    share, chosen_problem, chosen = max(
        tried or [(math.nan, nominal, first)],
        key=lambda t: (_holds_nominally(t[2], nominal), t[0], -t[2].run.worst_settling),
    )
    if chosen is not first:
        if chosen_problem is not tuning.problem:
            tuning.restart(chosen_problem)
        tuning.best = chosen
        if chosen.holds:
            tuning.settling_search(opts.robust_settling)
    else:
        tuning.problem, tuning.best = nominal, first
    result = tuning.result(bound)
    cert = None
    if certificate:
        say(f"  certificate: {certificate} fresh arms from the set ...")
        with tuning._timed("certificate"):
            cert = certify(problem, result.gains, unc, certificate, executor=tuning.executor)
        say(f"  {cert.text()}")
    story = RobustStory(
        uncertainty=unc.text(problem.arm),
        nominal_gains=first.run.gains,
        nominal_settling=first.run.worst_settling,
        nominal_holds=first.holds,
        scenarios=tuple(
            (sc.name, why.get(id(sc.arm), "the nominal arm" if sc.arm is None else "given"))
            for sc in chosen_problem.scenarios
        ),
        rounds=rounds,
        worst="none searched" if last is None else unc.describe(problem.arm, last.z),
        worst_excess=math.nan if last is None else float(last.excess),
        worst_failed=() if last is None else last.outcome.failed,
        blocked=blocked if cert is None or cert.failures else None,
        screen_share=share,
    )
    return finished(result, tuning, problem, cert, story)


@dataclass
class _Rounds:
    """What the robust rounds leave: every point solved with its screened share, why each
    worst arm was added (by the arm's id), the last search's worst arm, how many
    searches ran, and what blocked the last robust solve."""

    why: dict[int, str]
    tried: list[tuple[float, TuningProblem, Any]]
    last: WorstCase | None = None
    rounds: int = 0
    blocked: str | None = None


def _search_and_solve(tuning: Any, problem: TuningProblem, unc: Any, log: _Rounds) -> None:
    """Search for the worst arms at the current gains; while one fails and the budget
    lasts, add them as scenarios and solve again from the current gains."""
    say, opts = tuning.say, problem.solver.robust_search
    nominal = tuning.problem
    gains, x = tuning.chosen.run.gains, tuning.chosen.x
    slots: list[WorstCase] = []
    current = (nominal, tuning.chosen)
    for r in range(opts.rounds):
        with tuning._timed("worst-case search"):
            found = worst_cases(
                nominal,
                gains,
                unc,
                samples=opts.screen,
                climbs=opts.climbs,
                round_=r,
                executor=tuning.executor,
            )
        log.rounds += 1
        last = log.last = found[0]
        draws = [w.outcome.holds for w in found if w.how == "random draw"]
        share = float(np.mean(draws)) if draws else 0.0
        log.tried.append((share, *current))
        words = ", ".join(last.outcome.failed) or "every requirement holds"
        say(
            f"  round {r + 1}: the gains hold on {share:.0%} of {len(draws)} random arms; worst "
            f"of {len(found)} ({last.how}): {unc.describe(problem.arm, last.z)}; excess "
            f"{last.excess:+.3g} ({words})"
        )
        if last.excess <= 0 or r == opts.rounds - 1:
            return
        slots, added = _slots(slots, found, opts.worst_arms)
        for k in added:
            w = slots[k]
            log.why[id(w.arm)] = (
                f"round {r + 1}, {w.how}: {unc.describe(problem.arm, w.z)}; "
                f"{', '.join(w.outcome.failed) or 'closest to failing'} at the gains of then"
            )
        sc0 = nominal.scenarios[0]
        worst = (replace(sc0, arm=w.arm, name=f"worst arm {k + 1}") for k, w in enumerate(slots))
        tuning.restart(replace(nominal, scenarios=(*nominal.scenarios, *worst)))
        n_extra = tuning.nlp.lbx.size - tuning.nlp.n_gain
        tuning.local_starts(
            [tuning.nlp.with_equilibria(np.r_[x[: tuning.nlp.n_gain], np.zeros(n_extra)])]
        )
        current = (tuning.problem, tuning.chosen)
        gains, x = tuning.chosen.run.gains, tuning.chosen.x
        if not tuning.chosen.holds:
            log.blocked = _blocked(tuning.nlp, tuning.chosen)


def finished(
    result: TuningResult,
    tuning: Any,
    problem: TuningProblem,
    cert: Certificate | None,
    story: RobustStory | None = None,
) -> TuningResult:
    """The result with the problem as asked, its certificate, story and their time."""
    spent = tuning.timings.get("certificate", 0.0)
    timings = dict(result.timings) | (
        {"certificate": spent, "total": result.timings.get("total", 0.0) + spent} if cert else {}
    )
    return replace(result, certificate=cert, robust=story, problem=problem, timings=timings)


def _holds_nominally(cand: Any, nominal: TuningProblem) -> bool:
    """Whether a candidate meets every requirement in the nominal problem's scenarios."""
    names = {sc.name for sc in nominal.scenarios}
    return all(c.holds for c in cand.checks if c.scenario in names)


def _slots(
    slots: list[WorstCase], found: list[WorstCase], size: int
) -> tuple[list[WorstCase], list[int]]:
    """The scenarios' arms for the next solve: new arms that fail first (for each broken
    requirement the arm it breaks on worst, then the worst overall), then the arms of the
    last solve (most recent first), ``size`` in all; and which slots are new. Before any
    solve with worst arms the slots are filled from the search alone."""
    distinct: list[WorstCase] = []
    for w in found:  # climbs may end where another arm is: one scenario each
        if all(np.max(np.abs(w.z - d.z)) > _SAME for d in distinct):
            distinct.append(w)
    # one arm per requirement that breaks (the arm it breaks on worst), worst first, so
    # that the scenarios cover every way the gains fail; then the worst arms overall
    broken: dict[str, WorstCase] = {}
    for w in distinct:
        for name in w.outcome.failed:
            had = broken.get(name)
            if had is None or _by(w, name) > _by(had, name):
                broken[name] = w
    ranked = sorted(broken.items(), key=lambda kv: -_by(kv[1], kv[0]))
    new: list[WorstCase] = []
    for w in [w for _, w in ranked] + [w for w in distinct if w.excess > 0]:
        if len(new) < size and all(w is not n for n in new):
            new.append(w)
    if len(new) < size and not slots:
        new += [w for w in distinct if all(w is not n for n in new)][: size - len(new)]
    kept = [w for w in slots if all(w is not n for n in new)]
    out = (new + kept)[:size]
    return out, [k for k, w in enumerate(out) if any(w is n for n in new)]


def _by(w: WorstCase, name: str) -> float:
    """How far one requirement is over its limit on an arm."""
    return w.outcome.excesses.get(name, w.excess)


def _blocked(nlp: Any, cand: Any) -> str:
    """Why a robust solve could not make the gains hold: the binding requirement on the
    scenario that fails and the gains that sit on their bounds."""
    failed = [c for c in cand.checks if not c.holds]
    where = sorted({c.scenario for c in failed})
    reqs = sorted({f"{c.requirement} Link {c.link}" if c.link else c.requirement for c in failed})
    x = cand.x[: nlp.n_gain]
    lo, hi = nlp.lbx[: nlp.n_gain], nlp.ubx[: nlp.n_gain]
    names = nlp.coding.variable_names()
    at = [
        f"{name} at its {'upper' if abs(v - h) <= abs(v - lo_) else 'lower'} bound "
        f"{np.exp(h if abs(v - h) <= abs(v - lo_) else lo_):.4g}"
        for name, v, lo_, h in zip(names, x, lo, hi, strict=True)
        if min(abs(v - lo_), abs(v - h)) <= 1e-3  # log scale: within 0.1 %
    ]
    bounds = "; ".join(at) if at else "no gain at a bound (the requirements conflict there)"
    return (
        f"on {', '.join(where)}: {', '.join(reqs)} cannot be met ({bounds}; IPOPT: "
        f"{cand.run.status})"
    )
