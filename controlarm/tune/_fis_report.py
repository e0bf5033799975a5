"""The report of a tuned FIS: its MFs and rule table before and after, and a figure.

For a fuzzy PD tuned with ``"mf"`` and/or ``"rules"`` (``--tune-fis``): its two stages
(the scaling gains alone with the start FIS, then the FIS freed from those gains) side by
side, the input MFs' parameters and the rule table with its consequents, the start FIS's
(the paper's) against the tuned one's; :func:`plot_fis` draws the MFs and the control
surfaces (:func:`~controlarm.fuzzy.plot_surface`) before and after.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..fuzzy import FIS, evalfis, evalmf, plot_surface
from ._fis_tuning import start_fis, tuned_fis
from ._verify import worst_settling

if TYPE_CHECKING:
    from ._result import TuningResult, TuningRun

__all__ = [
    "CHOSEN",
    "FIS_STAGE",
    "HANDED_OVER",
    "SCALING_STAGE",
    "fis_lines",
    "plot_fis",
    "stages",
    "tunes_fis",
]

SCALING_STAGE = "scaling stage"
"""The label prefix of a FIS tuning's first-stage runs (the scaling gains, the start FIS)."""
FIS_STAGE = "FIS stage"
"""The label prefix of its second-stage runs (the FIS freed), robust rounds included."""
CHOSEN = " (chosen)"
"""The suffix of the scaling stage's run whose gains the FIS stage starts from."""
HANDED_OVER = "the scaling stage's gains, the start FIS"
"""The label (after ``FIS_STAGE``) of the FIS stage's start, verified (no IPOPT run)."""


def tunes_fis(res: TuningResult) -> bool:
    """Whether ``res`` tuned its controller's FIS (and carries it under ``"fis"``)."""
    return res.problem is not None and bool(res.problem.fis_parts) and "fis" in res.gains


def stages(res: TuningResult) -> tuple[TuningRun, list[TuningRun], list[TuningRun]] | None:
    """A staged FIS tuning's runs: the scaling stage's chosen run (the FIS stage's start),
    the scaling stage's runs and the FIS stage's; None for a tuning in one stage."""
    first = [r for r in res.runs if r.label.startswith(SCALING_STAGE + ": ")]
    chosen = [r for r in first if r.label.endswith(CHOSEN)]
    if len(chosen) != 1:
        return None
    return chosen[0], first, [r for r in res.runs if r.label.startswith(FIS_STAGE + ": ")]


def _stage_lines(res: TuningResult, md: bool) -> list[str]:
    """The two stages side by side: worst settling, requirements, runs and iterations."""
    staged = stages(res)
    if staged is None:
        return []
    chosen, first, second = staged
    worst = worst_settling(res.verified) if res.verified else float("nan")
    change = (worst / chosen.worst_settling - 1) if chosen.worst_settling > 0 else float("nan")
    where = "robust rounds included; " if res.robust is not None else ""

    def its(runs: list[TuningRun]) -> str:  # the FIS stage's start (0 iterations) not counted
        solves = [r for r in runs if not r.label.endswith(HANDED_OVER)]
        n = sum(r.iterations for r in solves)
        return f"{len(solves)} IPOPT run{'s' * (len(solves) != 1)}, {n} iterations"

    gains = "; ".join(
        f"{k} = [{', '.join(f'{v:.4g}' for v in vals)}]"
        for k, vals in chosen.gains.items()
        if k != "fis"
    )
    return [
        f"Stage 1, the scaling gains with the start FIS ({its(first)}): worst settling "
        f"{chosen.worst_settling:.3f} s on the nominal arm, requirements "
        f"{'hold' if chosen.holds else 'FAIL'}; {gains}.",
        f"Stage 2, the FIS freed from those gains ({where}{its(second)}): worst settling "
        f"{worst:.3f} s ({change:+.1%}), requirements "
        f"{'hold' if all(c.holds for c in res.checks) else 'FAIL'}.",
        "",
    ]


def _mf_rows(before: FIS, after: FIS) -> list[tuple[str, str, str]]:
    rows = []
    for v0, v1 in zip(before.inputs, after.inputs, strict=True):
        for m0, m1 in zip(v0.mfs, v1.mfs, strict=True):
            rows.append(
                (
                    f"{v0.name} {m0.name} ({m0.type})",
                    " ".join(f"{p:.4g}" for p in m0.params),
                    " ".join(f"{p:.4g}" for p in m1.params),
                )
            )
    return rows


def _rule_rows(before: FIS, after: FIS) -> list[tuple[str, str, str]]:
    rows = []
    out0, out1 = before.outputs[0], after.outputs[0]
    for rule in before.rules:
        words = [
            f"{var.name} is {'not ' if idx < 0 else ''}{var.mfs[abs(idx) - 1].name}"
            for var, idx in zip(before.inputs, rule.antecedent, strict=True)
            if idx != 0
        ]
        join = " and " if rule.connection == 1 else " or "
        c = rule.consequent[0]
        if c == 0:
            continue
        name = out0.mfs[abs(c) - 1].name
        rows.append(
            (
                f"if {join.join(words)} then {out0.name} is {name}",
                " ".join(f"{p:.4g}" for p in out0.mfs[abs(c) - 1].params),
                " ".join(f"{p:.4g}" for p in out1.mfs[abs(c) - 1].params),
            )
        )
    return rows


def _table(title: str, head: str, rows: list[tuple[str, str, str]], md: bool) -> list[str]:
    if md:
        out = [f"**{title}**", "", f"| {head} | start | tuned |", "|---|---|---|"]
        return out + [f"| {a} | {b} | {c} |" for a, b, c in rows] + [""]
    wide = max(len(head), *(len(r[0]) for r in rows))
    mid = max(5, *(len(r[1]) for r in rows))
    out = [f"{title}:", f"  {head:<{wide}}  {'start':<{mid}}  tuned"]
    return out + [f"  {a:<{wide}}  {b:<{mid}}  {c}" for a, b, c in rows] + [""]


def fis_lines(res: TuningResult, md: bool) -> list[str]:
    """The report's FIS section: the MFs and the rule table, start against tuned."""
    if not tunes_fis(res) or res.problem is None:
        return []
    before, after = start_fis(res.problem), tuned_fis(res.problem, res.gains)
    x = np.linspace(-1.0, 1.0, 201)
    grid = np.array(np.meshgrid(x, x)).reshape(2, -1).T
    change = np.abs(evalfis(after, grid) - evalfis(before, grid))
    out = ["### The tuned FIS" if md else "The tuned FIS:", ""]
    odd = ", symmetric: an odd surface" if res.problem.fis_symmetric else ""
    out.append(
        f"Tuned: {' and '.join(res.problem.fis_parts)} (fis_radius "
        f"{res.problem.fis_radius:g}{odd}); the surface on [-1, 1]^2 moved by at most "
        f"{change.max():.3g} (mean {change.mean():.3g}) from the start FIS's "
        f"({before.name})."
    )
    out.append("")
    out += _stage_lines(res, md)
    out += _table("Membership functions", "input MF", _mf_rows(before, after), md)
    out += _table("Rules (Sugeno consequents)", "rule", _rule_rows(before, after), md)
    return out


def plot_fis(res: TuningResult) -> Any:
    """The tuned FIS against the start: each input's MFs, and both control surfaces."""
    import matplotlib.pyplot as plt

    if res.problem is None:
        raise ValueError("the result has no problem: no FIS to plot")
    before, after = start_fis(res.problem), tuned_fis(res.problem, res.gains)
    n_in = len(before.inputs)
    fig = plt.figure(figsize=(5 * max(2, n_in), 8.5))
    for j, (v0, v1) in enumerate(zip(before.inputs, after.inputs, strict=True)):
        ax = fig.add_subplot(2, max(2, n_in), j + 1)
        lo, hi = v0.range
        x = np.linspace(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), 401)
        for k, (m0, m1) in enumerate(zip(v0.mfs, v1.mfs, strict=True)):
            color = f"C{k}"
            ax.plot(
                x,
                evalmf(x, m0.params, m0.type),
                color=color,
                ls="--",
                lw=1,
                label=f"{m0.name} start",
            )
            ax.plot(x, evalmf(x, m1.params, m1.type), color=color, lw=2, label=f"{m1.name} tuned")
        ax.axvspan(lo, hi, color="0.93", zorder=0)
        ax.set_title(f"input {v0.name}: MFs (dashed: start)")
        ax.set_xlabel(v0.name)
        ax.legend(fontsize=7, ncol=2)
    for k, (fis, words) in enumerate(((before, "start"), (after, "tuned"))):
        ax = fig.add_subplot(2, 2, 3 + k, projection="3d")
        plot_surface(fis, ax=ax)
        ax.set_title(f"control surface, {words}")
    fig.tight_layout()
    return fig
