"""The report of a tuned FIS: its MFs and rule table before and after, and a figure.

For a fuzzy PD tuned with ``"mf"`` and/or ``"rules"`` (``--tune-fis``): the input MFs'
parameters and the rule table with its consequents, the start FIS's (the paper's)
against the tuned one's; :func:`plot_fis` draws the MFs and the control surfaces
(:func:`~controlarm.fuzzy.plot_surface`) before and after.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..fuzzy import FIS, evalfis, evalmf, plot_surface
from ._fis_tuning import start_fis, tuned_fis

if TYPE_CHECKING:
    from ._result import TuningResult

__all__ = ["fis_lines", "plot_fis", "tunes_fis"]


def tunes_fis(res: TuningResult) -> bool:
    """Whether ``res`` tuned its controller's FIS (and carries it under ``"fis"``)."""
    return res.problem is not None and bool(res.problem.fis_parts) and "fis" in res.gains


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
