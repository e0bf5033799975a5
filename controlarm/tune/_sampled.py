"""How given gains fare at each sample time: the sample-time study of a tuning report.

:func:`sample_time_study` checks one gain set exactly, for all time (the
same verification as every tuning result, :func:`~controlarm.tune.verify`),
with the controller run in continuous time and sampled at each of a list
of sample times (``discretize``: the law updated at the instants, the torque
held, the arm integrated in between). Each row says how the response
changes (worst-link settling time, worst overshoot, the slowest time
constant and, sampled, the largest ``|lambda|`` of the per-sample map at
its fixed point) and whether every requirement still holds; the study says
from which sample time on the gains stop meeting their requirements.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._typing import Gains
from ..report import jsonable
from ._problem import TuningProblem
from ._result import RequirementCheck
from ._verify import Verification, verify_all_time, worst_settling

__all__ = ["SampleTimeRow", "SampleTimeStudy", "sample_time_study"]

FORMATS = ("text", "markdown")


@dataclass(frozen=True)
class SampleTimeRow:
    """The exact check of the gains at one sample time (or in continuous time).

    Attributes
    ----------
    sample_time : float or None
        The controller's sample time, s (None: continuous time).
    holds : bool
        Every requirement holds, for all time (equilibrium stable and reached).
    worst_settling : float
        Largest settling time over links and scenarios, s (inf: a link never
        settles in its band, or the simulation failed).
    worst_overshoot : float
        Largest overshoot over links and scenarios, % of the step (inf where
        the simulation failed).
    time_constant : float
        Slowest time constant of the loop at its rest point over the
        scenarios, s (inf: not locally exponentially stable).
    spectral_radius : float or None
        Sampled: the largest ``|lambda|`` of the per-sample map's Jacobian at
        its fixed point over the scenarios (stable below 1). None in
        continuous time (or where no rest point was found).
    failing : RequirementCheck or None
        The first requirement that fails, in the order of the requirement
        table (the loop's all-time rows, then link by link), with its value
        and limit; None when every requirement holds.
    message : str
        What is wrong with the loop's rest point (not found, not stable, not
        reached by the cap), empty when nothing is.
    verification : Verification
        The whole check (metrics, requirement table, equilibria).
    """

    sample_time: float | None
    holds: bool
    worst_settling: float
    worst_overshoot: float
    time_constant: float
    spectral_radius: float | None
    failing: RequirementCheck | None
    message: str
    verification: Verification

    @property
    def label(self) -> str:
        """``"continuous"`` or the sample time, e.g. ``"2 ms"``."""
        return "continuous" if self.sample_time is None else _ms(self.sample_time)

    def as_dict(self) -> dict[str, Any]:
        """Plain values for JSON (non-finite numbers as ``"inf"``, as
        :func:`~controlarm.report.jsonable` writes them)."""
        f = self.failing
        return jsonable(
            {
                "sample_time": self.sample_time,
                "holds": self.holds,
                "worst_settling": self.worst_settling,
                "worst_overshoot": self.worst_overshoot,
                "time_constant": self.time_constant,
                "spectral_radius": self.spectral_radius,
                "failing": None
                if f is None
                else {
                    "requirement": f.requirement,
                    "link": f.link,
                    "scenario": f.scenario,
                    "value": f.value,
                    "limit": f.limit,
                },
                "message": self.message,
            }
        )


@dataclass(frozen=True)
class SampleTimeStudy:
    """Given gains checked exactly in continuous time and at each sample time.

    Made by :func:`sample_time_study` (a result record: read it rather than build
    it); its parameters are its attributes.

    Parameters
    ----------
    controller : str
        The controller's name in reports (PD, PID, FLC, ...).
    gains : dict of str to tuple of float
        The gains studied.
    rows : tuple of SampleTimeRow
        The continuous-time row first, then one per sample time, ascending.
    first_failing : float or None
        The smallest sample time (s) at which the gains do not meet every
        requirement; None when they meet them at every sample time studied.
    """

    controller: str
    gains: dict[str, tuple[float, ...]]
    rows: tuple[SampleTimeRow, ...]
    first_failing: float | None

    @property
    def continuous(self) -> SampleTimeRow:
        """The continuous-time row."""
        return self.rows[0]

    @property
    def sampled(self) -> tuple[SampleTimeRow, ...]:
        """The rows at a sample time, ascending."""
        return self.rows[1:]

    def render(self, fmt: str = "text") -> str:
        """The study as a table: ``fmt`` ``"text"`` (aligned columns) or ``"markdown"``.

        Columns: the sample time, the worst-link settling time (s), the worst
        overshoot (%), the slowest time constant (s), the largest ``|lambda|``
        of the per-sample map (sampled rows), whether every requirement holds,
        and the first failing requirement with its value and limit. A line
        under the table says from which sample time the gains fail.
        ``|lambda|`` within 1e-4 of 1 is written ``1 - 3.4e-07``.
        """
        if fmt not in FORMATS:
            raise ValueError(f"fmt must be one of {FORMATS}, got {fmt!r}")
        head = [
            "Sample time",
            "Worst settling (s)",
            "Worst overshoot (%)",
            "Slowest time constant (s)",
            "max |lambda|",
            "Requirements",
            "First failing",
        ]
        several = len({c.scenario for c in self.continuous.verification.checks}) > 1
        body = [
            [
                r.label,
                _num(r.worst_settling, 3, fixed=True),
                _num(r.worst_overshoot, 2, fixed=True),
                _num(r.time_constant, 3),
                _radius(r.spectral_radius),
                "hold" if r.holds else "FAIL",
                _failing(r.failing, several),
            ]
            for r in self.rows
        ]
        gains = "; ".join(
            f"{k} = [{', '.join(f'{v:.4g}' for v in vals)}]" for k, vals in self.gains.items()
        )
        title = f"Sample-time study: {self.controller}, gains {gains}"
        if self.first_failing is None:
            longest = self.sampled[-1].sample_time if self.sampled else None
            verdict = (
                "The gains meet every requirement at every sample time studied "
                f"(up to {_ms(longest)})."
                if longest is not None
                else "No sample time studied."
            )
        else:
            verdict = f"The gains stop meeting their requirements at {_ms(self.first_failing)}."
        if not self.continuous.holds:
            verdict = "The gains do not meet their requirements in continuous time" + (
                "."
                if self.first_failing is None
                else f"; sampled, they first fail at {_ms(self.first_failing)}."
            )
        if fmt == "markdown":
            lines = [
                f"**{title}**",
                "",
                _md_row(head),
                "|" + "|".join("---" if i in (0, 5, 6) else "---:" for i in range(7)) + "|",
                *(_md_row(row) for row in body),
                "",
                verdict,
            ]
            return "\n".join(lines)
        widths = [max(len(h), *(len(row[i]) for row in body)) for i, h in enumerate(head)]

        def line(cells):
            return "  ".join(
                c.ljust(w) if i in (0, 5, 6) else c.rjust(w)
                for i, (c, w) in enumerate(zip(cells, widths, strict=True))
            ).rstrip()

        rule = "  ".join("-" * w for w in widths)
        return "\n".join([title, "", line(head), rule, *(line(row) for row in body), "", verdict])

    def as_dict(self) -> dict[str, Any]:
        """Plain values for JSON (non-finite numbers as ``"inf"``)."""
        return {
            "controller": self.controller,
            "gains": {k: list(v) for k, v in self.gains.items()},
            "rows": [r.as_dict() for r in self.rows],
            "first_failing": self.first_failing,
        }


def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _ms(dt: float) -> str:
    return f"{1000 * dt:g} ms"


def _num(v: float, digits: int, *, fixed: bool = False) -> str:
    if v is None or math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return "inf"
    return f"{v:.{digits}f}" if fixed else f"{v:.{digits}g}"


def _radius(r: float | None) -> str:
    """``|lambda|`` to 6 decimals; within 1e-4 of 1 as ``1 - 3.4e-07`` (six decimals
    would print a 5000 s mode at 2 ms as 1.000000)."""
    if r is None:
        return "-"
    if math.isfinite(r) and 0 < abs(1.0 - r) < 1e-4:
        return f"1 {'-' if r < 1 else '+'} {abs(1.0 - r):.2g}"
    return _num(r, 6, fixed=True)


def _failing(c: RequirementCheck | None, several: bool) -> str:
    if c is None:
        return "-"
    where = "loop" if c.link == 0 else f"Link {c.link}"
    if several:
        where += f" ({c.scenario})"
    past = "<" if c.at_least else ">"
    return f"{c.requirement} {where}: {_num(c.value, 4)} {past} {_num(c.limit, 4)}"


def _row(problem: TuningProblem, gains: Gains, sample_time: float | None, dt: float):
    v = verify_all_time(replace(problem, sample_time=sample_time), gains, dt=dt)
    failed = [c for c in v.checks if not c.holds]
    metrics = [m for m in v.metrics if m is not None]  # None: a scenario that failed
    overshoot = (
        math.inf
        if len(metrics) < len(v.metrics)
        else max(lm.overshoot for m in metrics for lm in m)
    )
    tc = max(e.time_constant if e.stable else math.inf for e in v.equilibria)
    radius = None
    if sample_time is not None and all(e.found for e in v.equilibria):
        radius = max(float(np.max(np.abs(e.eigenvalues), initial=0.0)) for e in v.equilibria)
    message = next((e.message for e in v.equilibria if e.message), "")
    return SampleTimeRow(
        sample_time,
        not failed,
        worst_settling(v.metrics),
        overshoot,
        tc,
        radius,
        failed[0] if failed else None,
        message,
        v,
    )


def _sample_times(sample_times: Any) -> tuple[float, ...]:
    try:
        values = [float(v) for v in np.ravel(np.asarray(sample_times, dtype=object))]
    except (TypeError, ValueError):
        raise ValueError(
            f"sample_times must be positive finite numbers (s), got {sample_times!r}"
        ) from None
    bad = [v for v in values if not (math.isfinite(v) and v > 0)]
    if bad or not values:
        raise ValueError(
            f"sample_times must be one or more positive finite numbers (s), got {sample_times!r}"
        )
    return tuple(sorted(set(values)))


def sample_time_study(
    problem: TuningProblem,
    gains: Mapping[str, Sequence[float]],
    sample_times: Sequence[float] = (0.001, 0.002, 0.005, 0.01),
    *,
    dt: float = 0.001,
) -> SampleTimeStudy:
    """Check ``gains`` exactly, for all time, in continuous time and at each sample time.

    For each sample time the problem's controller is sampled at it
    (``replace(problem, sample_time=...)``: the law updated at the instants,
    the torque held, forward-Euler integrator) and verified as a tuning
    result is (:func:`~controlarm.tune.verify`): the rest point of the
    sampled loop (the fixed point of its per-sample map), its local
    exponential stability (every ``|lambda| < 1`` of the map's exact
    Jacobian), a simulation until at rest within ``solver.convergence_tol``
    (at most ``solver.horizon_cap``), and every requirement over that whole
    run. The continuous-time row is the same check with ``sample_time=None``,
    whatever the problem's own sample time.

    Parameters
    ----------
    problem : TuningProblem
        Arm, requirements, scenarios and solver options; its ``sample_time``
        is replaced by each of ``sample_times``.
    gains : dict
        The gains to study, by name, one entry per link (a tuning result's
        ``gains``); exactly the problem's tuned gains.
    sample_times : sequence of float
        Sample times, s (positive; sorted, duplicates dropped).
    dt : float
        Output grid of the simulations, s (at a sample time: rounded to a
        whole number of samples, at least one; the responses are measured
        at the sample instants).

    Returns
    -------
    SampleTimeStudy
        The rows (continuous first, then ascending sample times), and
        ``first_failing``: the smallest sample time at which the gains do not
        meet every requirement (None if they meet them at every one).

    Raises
    ------
    ValueError
        For a non-positive or non-finite sample time, or gains that are not
        exactly the problem's (``gain_keys``).

    Examples
    --------
    >>> from controlarm.tune import TuningProblem, sample_time_study
    >>> problem = TuningProblem(controller="pd")
    >>> study = sample_time_study(problem, problem.baseline_gains())  # doctest: +SKIP
    >>> print(study.render("markdown"))  # doctest: +SKIP
    """
    if not isinstance(problem, TuningProblem):
        raise TypeError(f"problem must be a TuningProblem, got {type(problem).__name__}")
    times = _sample_times(sample_times)
    keys = set(problem.gain_keys)
    if not isinstance(gains, Mapping) or set(gains) != keys:
        got = sorted(gains) if isinstance(gains, Mapping) else type(gains).__name__
        raise ValueError(
            f"gains must give exactly the tuned gains of {problem.label} {sorted(keys)}, got {got}"
        )
    n = problem.arm.n_links
    g: dict[str, tuple[float, ...]] = {}
    for k in problem.gain_keys:
        v = np.ravel(np.asarray(gains[k], float))
        if v.size == 1:
            v = np.repeat(v, n)
        if v.size != n or not np.all(np.isfinite(v)):
            raise ValueError(
                f"gain {k} must have {n} finite entries (one per link), got {gains[k]!r}"
            )
        g[k] = tuple(float(x) for x in v)
    arrays = {k: np.array(v) for k, v in g.items()}
    rows = [_row(problem, arrays, None, dt)]
    rows += [_row(problem, arrays, ts, dt) for ts in times]
    failing = next((r.sample_time for r in rows[1:] if not r.holds), None)
    return SampleTimeStudy(problem.label, g, tuple(rows), failing)
