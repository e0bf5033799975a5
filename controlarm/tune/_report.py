"""Rendering of tuning results: text, Markdown, JSON and gains.toml (no computation)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..report import jsonable
from ._fis_report import fis_lines
from ._load import controller_record, toml_table
from ._requirements import limit_text
from ._result import TuningResult

__all__ = ["comparison", "gains_toml", "render_results", "results_json"]

_ROWS = (
    ("rise_time", "Rise time (s)"),
    ("settling_time", "Settling time (s)"),
    ("overshoot", "Overshoot (%)"),
    ("undershoot", "Undershoot (%)"),
    ("steady_state_error", "Steady-state error (rad)"),
    ("peak_torque", "Peak |torque| (N m)"),
)


def _num(v: float, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{digits}g}"


def _link_rows(res: TuningResult, i: int) -> list[tuple[str, str, str]]:
    rows = []
    tuned = res.verified[0][i] if res.verified[0] is not None else None
    base = res.baseline[0][i] if res.baseline and res.baseline[0] is not None else None
    for attr, label in _ROWS:
        rows.append(
            (
                label,
                _num(getattr(base, attr)) if base else ("failed" if res.baseline_gains else "n/a"),
                _num(getattr(tuned, attr)) if tuned else "failed",
            )
        )
    eq = res.equilibria[0] if res.equilibria else None
    if eq is not None:  # the steady state is the equilibrium's, and when it is reached
        rows.append(("Equilibrium error (%)", "", _num(eq.error_percent[i])))
    if res.bound is not None:
        rows.append(("Minimum-time bound (s)", _num(res.bound.time), _num(res.bound.time)))
    return rows


def _equilibrium_lines(res: TuningResult) -> list[str]:
    """For all time: each scenario's equilibrium, stability and time to reach it."""
    out = []
    for eq in res.equilibria:
        if not eq.found:
            out.append(f"For all time ({eq.scenario}): {eq.message}.")
            continue
        err = ", ".join(f"{v:.3g}" for v in eq.error_percent)
        sampled = getattr(eq, "sample_time", None) is not None
        radius = max((abs(z) for z in eq.eigenvalues), default=float("nan"))
        where = (
            f" (eigenvalues of the per-sample map inside the unit circle, max |lambda| = "
            f"{radius:.6g})"
            if sampled and eq.stable
            else ""
        )
        stab = (
            f"locally exponentially stable{where}, slowest time constant {eq.time_constant:.3g} s"
            if eq.stable
            else "NOT locally exponentially stable"
        )
        reach = (
            f"reached within {eq.tolerance:g} (relative) at {eq.converged_at:.3g} s"
            if eq.converged
            else f"not reached by the {eq.cap:g} s cap"
        )
        out.append(
            f"For all time ({eq.scenario}): equilibrium error [{err}] % of the step; {stab}; "
            f"{reach}; simulated {eq.horizon:.3g} s."
        )
    return out


def _gain_line(gains: Mapping[str, Sequence[float]]) -> str:
    """The per-link gains (a tuned FIS's numbers, ``"fis"``, have their own section)."""
    return ", ".join(
        f"{k} = [{', '.join(f'{v:.4g}' for v in vals)}]" for k, vals in gains.items() if k != "fis"
    )


def at_bounds(res: TuningResult) -> list[str]:
    """What the search found at a bound of its box, e.g. ``"ku (links 1, 2) at its upper
    bound 500"``: there the optimum may lie beyond, and the bound is part of the answer."""
    if res.problem is None:
        return []
    coding = res.problem.coding()
    z = coding.encode(res.gains)
    n = coding.n
    out = []
    for j, key in enumerate(coding.keys):
        if key in coding.ratios:
            name = f"T_i = {coding.ratios[key]}/{key}"
        elif key in coding.scales:
            by, factor = coding.scales[key]
            name = f"the linear-region gain {factor:g} {by} {key}"
        else:
            name = key
        for side, bound, gap in (
            ("lower", coding.lower, z - coding.lower),
            ("upper", coding.upper, coding.upper - z),
        ):
            links = [i for i in range(n) if gap[j * n + i] < _AT_BOUND]
            if links:
                where = ", ".join(str(i + 1) for i in links)
                value = ", ".join(dict.fromkeys(f"{np.exp(bound[j * n + i]):.4g}" for i in links))
                s = "s" if len(links) > 1 else ""
                out.append(f"{name} (link{s} {where}) at its {side} bound {value}")
    return out


_AT_BOUND = 1e-3
"""A searched quantity within 0.1 % of a bound of the box is at it."""


def render_results(results: Sequence[TuningResult], fmt: str = "text") -> str:
    """The before/after tables per link, the requirement table and the gains."""
    if fmt == "json":
        return json.dumps(results_json(results), indent=2)
    md = fmt == "markdown"
    out: list[str] = robust_answer(results)
    if out:
        out.append("")
    if len(results) > 1:
        cmp = comparison(results)
        if cmp:
            out += [*cmp, ""]
    for res in results:
        out += _headline(res, md)
        out += fis_lines(res, md)
        out += _link_tables(res, md)
        out += _check_table(res, md)
        if res.sample_study is not None:
            out.append("### Sample time\n" if md else "Sample time:")
            out.append(res.sample_study.render("markdown" if md else "text"))
            out.append("")
    return "\n".join(out)


def _headline(res: TuningResult, md: bool) -> list[str]:
    """The result's title, its solver story, gains, equilibria and Monte Carlo."""
    label = _label(res)
    title = f"{label}: {res.message}"
    if not res.success:
        title = f"{label} (NOT A TUNED RESULT, {res.status}): {res.message}"
    out = [f"## {title}" if md else title, ""]
    lim = res.problem.requirements.tau_text if res.problem else "n/a"
    out.append(
        f"Torque limit {lim} per joint; {res.iterations} IPOPT iterations, "
        f"{res.wall_time:.1f} s ({res.compile_time:.1f} s building and compiling), "
        f"status {res.status}."
    )
    if res.timings:
        parts = [f"{k} {v:.1f}" for k, v in res.timings.items() if k != "total"]
        out.append(f"Where the time went (s): {', '.join(parts)}.")
    out.append(f"Tuned gains: {_gain_line(res.gains)}")
    if edges := at_bounds(res):
        out.append(f"At a bound of the search (the optimum may lie beyond): {'; '.join(edges)}.")
    out.append(
        "Table 3 gains: "
        + (
            _gain_line(res.baseline_gains)
            if res.baseline_gains
            else "n/a (Table 3 is for the paper's planar 3-link arm)"
        )
    )
    out += _equilibrium_lines(res)
    out += _robust_lines(res)
    if res.margins is not None:  # a fixed-width table: a code block in Markdown
        table = res.margins.text.splitlines()
        out += ["", "```text", *table, "```", ""] if md else table
    if res.monte_carlo:
        mc = res.monte_carlo
        out.append(
            f"Monte Carlo: requirements hold on {mc.holds_on} "
            f"({100 * mc.fraction:.1f} %) of "
            f"{mc.samples} arms with parameters varied by +-"
            f"{100 * mc.variation:.0f} % (seed {mc.seed}, whole response over "
            f"{mc.horizon:.3g} s)."
        )
    out.append("")
    return out


def _robust_lines(res: TuningResult) -> list[str]:
    """The robust tuning's story (scenarios and why) and the certificate."""
    out = []
    story = res.robust
    if story is not None:
        out.append(
            f"Robust tuning on {story.uncertainty}: {story.rounds} search(es) for the worst arm; "
            f"nominal gains {_gain_line(story.nominal_gains)} (worst settling "
            f"{story.nominal_settling:.3g} s on the model)."
        )
        for name, why in story.scenarios:
            out.append(f"  scenario {name}: {why}")
        failed = ", ".join(story.worst_failed) or "every requirement holds"
        out.append(
            f"  the last search's worst arm: {story.worst} (excess {story.worst_excess:+.3g}: "
            f"{failed}); the chosen gains held on {100 * story.screen_share:.0f} % of its "
            "random arms"
        )
        if story.blocked:
            out.append(f"  cannot be had: {story.blocked}")
    if res.certificate is not None:
        out.append(
            f"Certificate: {res.certificate.text()} (whole response over "
            f"{res.certificate.horizon:.3g} s)."
        )
    return out


def _link_tables(res: TuningResult, md: bool) -> list[str]:
    """Per link: the Table 3 gains' and the tuned gains' step metrics."""
    out = []
    n = len(res.verified[0]) if res.verified[0] is not None else 0
    for i in range(n):
        rows = _link_rows(res, i)
        if md:
            out.append(f"### Link {i + 1}\n")
            out.append("| | Table 3 gains | tuned |")
            out.append("|---|---:|---:|")
            out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
        else:
            out.append(f"Link {i + 1}            Table 3 gains      tuned")
            out += [f"  {a:<26} {b:>12} {c:>10}" for a, b, c in rows]
        out.append("")
    return out


def _check_table(res: TuningResult, md: bool) -> list[str]:
    """The requirement table: one row per requirement, link and scenario."""
    out = ["### Requirements (exact simulation)\n" if md else "Requirements (exact simulation):"]
    if md:
        out.append("| requirement | link | scenario | value | limit | holds | binds |")
        out.append("|---|---:|---|---:|---:|---|---|")
    for c in res.checks:
        cells = (
            c.requirement,
            str(c.link) if c.link else "loop",
            c.scenario,
            _num(c.value),
            ("" if not c.at_least else ">= ") + _num(c.limit),
            "yes" if c.holds else "NO",
            "yes" if c.binds else "",
        )
        where = f"Link {c.link}" if c.link else "loop"
        out.append(
            "| " + " | ".join(cells) + " |"
            if md
            else f"  {cells[0]:<28} {where:<8} {cells[2]:<10} {cells[3]:>9} "
            f"{c.relation} {_num(c.limit):<7} {'holds' if c.holds else 'FAILS'}"
            f"{'  (binds)' if c.binds else ''}"
        )
    out.append("")
    return out


def _label(res: TuningResult) -> str:
    """The controller's name in reports (the kind's name where no problem came with it)."""
    return res.problem.label if res.problem else res.controller.upper()


def _summary(res: TuningResult) -> str:
    eq = res.equilibria[0] if res.equilibria else None
    verdict = "meets every requirement" if res.requirements_hold else "fails"
    worst = _num(res.worst_settling_time) if res.verified and res.verified[0] else "n/a"
    if eq is None or not eq.found:
        return f"{verdict}; worst-link settling {worst} s; no equilibrium found"
    reach = (
        f"at rest at {_num(eq.converged_at, 3)} s"
        if eq.converged
        else (f"not at rest by the {eq.cap:g} s cap")
    )
    return (
        f"{verdict}; worst-link settling {worst} s; equilibrium error at most "
        f"{_num(max(eq.error_percent), 3)} % of the step; slowest time constant "
        f"{_num(eq.time_constant, 3)} s, {reach}"
    )


def robust_answer(results: Sequence[TuningResult]) -> list[str]:
    """The first lines of a report: per controller, whether its gains hold on the family of
    arms (the certificate), the nominal settling beside the robust one, and what blocks a
    structure that cannot hold."""
    rows = [r for r in results if r.certificate is not None or r.robust is not None]
    if not rows:
        return []
    first = next((r.robust.uncertainty for r in rows if r.robust is not None), None)
    out = [f"Robust answer (arms within {first}):" if first else "On the family of arms:"]
    for r in rows:
        out.append(f"  {_label(r)}: {_robust_line(r)}.")
        if r.robust is not None and r.robust.blocked:
            out.append(f"    cannot be had: {r.robust.blocked}.")
    return out


def _robust_line(r: TuningResult) -> str:
    parts = []
    if not r.requirements_hold:
        parts.append("the requirements FAIL on its own scenarios")
    story = r.robust
    if story is not None:
        own = r.verified[0] if r.verified else None  # the robust gains on the model
        worst = math.inf if own is None else max(m.settling_time for m in own)
        robust = "inf" if not math.isfinite(worst) else f"{worst:.3g}"
        parts.append(
            f"on the model it settles in {story.nominal_settling:.3g} s tuned on the model "
            f"alone, {robust} s tuned robustly"
        )
    cert = r.certificate
    if cert is not None:
        parts.append(
            f"{cert.holds_on} of {cert.samples} fresh arms hold (failure probability below "
            f"{100 * cert.bound:.1f} % at {100 * cert.confidence:g} % confidence)"
        )
    return "; ".join(parts)


def comparison(results: Sequence[TuningResult]) -> list[str]:
    """The PD-versus-PID answer, when a run tuned both: each one's verdict for all
    time, whether the PID's integral acts (a PID whose slowest mode is far slower
    than the cap is a PD with a drifting integrator), and, where the run tuned it,
    the PID tracking the quintic move (the structure that meets the requirements
    when the PID on the step cannot)."""
    plain, moving = _by_kind(results)
    if "pd" not in plain or "pid" not in plain:
        return []
    pd, pid = plain["pd"], plain["pid"]
    smooth = moving.get("pid")
    out = [
        "PD versus PID (exact loop, checked for all time):",
        f"  PD:  {_summary(pd)}.",
        f"  PID: {_summary(pid)}.",
    ]
    if smooth is not None:
        out.append(f"  {_label(smooth)}: {_summary(smooth)}.")
    eq = pid.equilibria[0] if pid.equilibria else None
    if eq is not None and eq.found and eq.stable:
        ki = pid.gains.get("ki", ())
        if eq.converged:
            out.append(
                "  The PID's integral acts: it removes the offset and the loop is at rest "
                f"within {_num(eq.converged_at, 3)} s."
            )
        else:
            out.append(
                f"  The PID's integral does not act within the {eq.cap:g} s cap (slowest "
                f"time constant {_num(eq.time_constant, 3)} s, ki = "
                f"[{', '.join(_num(v, 3) for v in ki)}]): within these bounds this PID is "
                "a PD whose integrator drifts."
            )
    out += _answer(pd, pid, smooth)
    return out


def _by_kind(
    results: Sequence[TuningResult],
) -> tuple[dict[str, TuningResult], dict[str, TuningResult]]:
    """By kind name: each kind's result in its default structure, and tracking the quintic
    move (nothing else changed)."""
    plain: dict[str, TuningResult] = {}
    moving: dict[str, TuningResult] = {}
    for r in results:
        if r.problem is None or r.problem.kind is None:
            continue
        variant = [suffix for suffix, _ in r.problem._variant()]
        if not variant:
            plain.setdefault(r.problem.kind.name, r)
        elif variant == ["_quintic"]:
            moving.setdefault(r.problem.kind.name, r)
    return plain, moving


def _failing(res: TuningResult) -> str:
    """The requirement a result misses most, in words (relative excess)."""
    rows = [c for c in res.checks if not c.holds]
    if not rows:
        return "none"
    c = max(rows, key=lambda c: c.excess)
    where = f"link {c.link}" if c.link else "the loop"
    return f"{c.requirement} on {where}: {_num(c.value)}, limit {_num(c.limit)}"


def _answer(pd: TuningResult, pid: TuningResult, smooth: TuningResult | None) -> list[str]:
    """The answer in one paragraph: which meets the requirements, and why the others not."""
    out = []
    sse = pid.problem.requirements.steady_state_error if pid.problem else None
    need = f" and an error at rest of at most {limit_text(sse, '%')} of the step" if sse else ""
    if pid.requirements_hold:
        out.append(f"  Answer: the PID on the step meets every requirement{need}.")
    else:
        out.append(
            f"  Answer: no PID on the step within the bounds meets the requirements{need}; "
            f"the closest gains found miss most on {_failing(pid)}. On a step the integral "
            "winds up on the large error of the transient and overshoots, or, kept slow "
            "enough not to, does not act."
        )
    if smooth is not None:
        if smooth.requirements_hold:
            out.append(
                f"  The structure that meets them: {_label(smooth)} (derivative on "
                f"the error): worst-link settling {_num(smooth.worst_settling_time, 3)} s, "
                "no offset at rest (the integral holds gravity)."
            )
        else:
            out.append(
                f"  {_label(smooth)} does not meet them either: it misses most on "
                f"{_failing(smooth)}."
            )
    if pd.requirements_hold:
        eq = pd.equilibria[0] if pd.equilibria else None
        off = f" (offset at rest up to {_num(max(eq.error_percent), 3)} %)" if eq else ""
        out.append(
            f"  The PD meets the step requirements{off}"
            + (
                f", but not an error at rest of {limit_text(sse, '%')}: it has no integral."
                if sse and eq and bool(np.any(np.asarray(eq.error_percent) > np.asarray(sse)))
                else "."
            )
        )
    elif not pid.requirements_hold and (smooth is None or not smooth.requirements_hold):
        out.append(
            "  Neither meets the requirements within the bounds given; gravity "
            "compensation (--set gravity_compensation=true) or the quintic move "
            "(--controller pid_quintic) is the structure to try."
        )
    return out


def results_json(
    results: Sequence[TuningResult],
    *,
    urdf: str | Path | None = None,
    model: str | Path | None = None,
) -> dict[str, Any]:
    """A JSON-ready dict; non-finite numbers as the strings "inf" and "nan". Each result's
    ``"controller"`` is the whole controller, as in ``gains.toml``."""
    out = {}
    for res in results:
        mc = res.monte_carlo
        out[res.controller] = jsonable(
            {
                "controller": controller_record(res, urdf=urdf, model=model),
                "gains": {k: list(v) for k, v in res.gains.items()},
                "at_bounds": at_bounds(res),
                "baseline_gains": {k: list(v) for k, v in res.baseline_gains.items()},
                "success": res.success,
                "status": res.status,
                "message": res.message,
                "objective": res.objective,
                "iterations": res.iterations,
                "wall_time": res.wall_time,
                "compile_time": res.compile_time,
                "minimum_time_bound": None if res.bound is None else res.bound.time,
                "verified": [
                    None if m is None else [lm.as_dict() for lm in m] for m in res.verified
                ],
                "baseline": [
                    None if m is None else [lm.as_dict() for lm in m] for m in res.baseline
                ],
                "requirements": [c.__dict__ for c in res.checks],
                "monte_carlo": None if mc is None else dataclasses.asdict(mc),
                "certificate": None
                if res.certificate is None
                else dataclasses.asdict(res.certificate),
                "robust": None if res.robust is None else dataclasses.asdict(res.robust),
                "margins": None if res.margins is None else dataclasses.asdict(res.margins),
                "equilibria": [eq.as_dict() for eq in res.equilibria],
                "timings": res.timings,
                "runs": [dataclasses.asdict(r) for r in res.runs],
                "sample_study": None if res.sample_study is None else res.sample_study.as_dict(),
            }
        )
    return out


def gains_toml(
    results: Sequence[TuningResult],
    *,
    urdf: str | Path | None = None,
    model: str | Path | None = None,
) -> str:
    """``gains.toml``: a table per controller, whole: its kind, per-link gains, structure
    options (the factory's keyword names), torque limit, sample time, and ``[<name>.arm]``,
    ``[<name>.requirements]``, ``[[<name>.scenarios]]`` (see
    :func:`~controlarm.load_controller`, which reads it back); ``urdf`` is the file a URDF
    arm was read from, ``model`` the identified model file (``--model``)."""
    lines = ["# gains tuned by python -m controlarm.tune", ""]
    for res in results:
        if not res.success:  # the file says so, where the gains are read
            lines.append(f"# NOT A TUNED RESULT ({res.status}): {res.message}")
        record = controller_record(res, urdf=urdf, model=model) or {
            k: [float(v) for v in vals] for k, vals in res.gains.items()
        }
        lines += toml_table(res.controller, record)
        lines.append("")
    return "\n".join(lines)
