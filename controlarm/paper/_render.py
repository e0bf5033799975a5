"""The paper's constants and its reproduction: ``python -m controlarm.paper``.

Kabir et al., "Performance analysis of PID, PD and fuzzy controllers for
position control of 3-DOF robot manipulator": Table 2 is
:meth:`controlarm.ArmParams.paper`, Table 3 is :data:`controlarm.PAPER_GAINS`,
and the published step-response figures of Tables 4-6 are the frozen
:data:`PUBLISHED_TABLES` below.

:func:`reproduce` runs the paper's experiment on the correct (Lagrangian)
model with Table 3's gains and returns a :class:`PaperReproduction`: the
open-loop response (Figure 3), the closed-loop unit-step responses of PID, PD
and FLC (Figures 8-10), Tables 4-6 recomputed beside the published values,
the audit of the printed and of the derived model, the assumptions the paper
leaves open, and why our figures differ from the published ones.  It writes
nothing; :func:`to_text`, :func:`to_markdown`, :func:`to_json` and
:func:`figures` render it, :func:`write_results` writes the files, and
:func:`main` is the command line::

    python -m controlarm.paper [--out DIR] [--duration S] [--dt S] [--force]

Examples
--------
>>> from controlarm.paper import TABLE_4, published_values
>>> TABLE_4.value("PD", "undershoot")
16.1508
>>> published_values()["PID"][2]["rise_time"]  # Table 6, link 3
0.3583
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import re
import sys
import textwrap
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import control as ct
import numpy as np

from .._closed_loop import closed_loop
from ..arm import AuditResult, audit_model, open_loop_response, planar_arm, plot_open_loop
from ..controllers import PAPER_GAINS, fuzzy_pd, pd, pid, step
from ..metrics import Comparison, StepMetrics, compare, step_metrics
from ..report import jsonable
from ..simulation import SimulationError, simulate

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "CONTROLLERS",
    "FILES",
    "PAPER_GAINS",
    "PUBLISHED_TABLES",
    "STEP_AMPLITUDE",
    "TABLE_4",
    "TABLE_5",
    "TABLE_6",
    "PaperReproduction",
    "PublishedTable",
    "figures",
    "main",
    "paper_controllers",
    "published_values",
    "reproduce",
    "to_json",
    "to_markdown",
    "to_text",
    "write_results",
]

# --------------------------------------------------------------------------
# The paper's constants
# --------------------------------------------------------------------------

#: Controllers of Tables 3-6, in the paper's column order.
CONTROLLERS: tuple[str, ...] = ("PID", "PD", "FLC")

#: Step amplitude on every link, rad. Our assumption: the paper says only
#: "step input signals with zero step time".
STEP_AMPLITUDE = 1.0

#: Solver tolerances of the closed-loop runs (those of :func:`controlarm.simulate`).
RTOL, ATOL = 1e-8, 1e-10


@dataclass(frozen=True)
class PublishedTable:
    """One of the paper's Tables 4-6, typed as printed.

    Attributes
    ----------
    number : int
        Table number in the paper (4, 5 or 6).
    link : int
        The link it describes, 1-based as in the paper.
    title : str
        The caption as printed.
    rows : tuple of (str, tuple of float)
        One row per metric (a :class:`~controlarm.LinkMetrics` field name),
        values in the order of :attr:`controllers`.  Times in s, overshoot
        and undershoot in %, steady-state error in the paper's (unstated)
        unit and sign convention.
    controllers : tuple of str
        Column order, ``("PID", "PD", "FLC")``.
    notes : tuple of str
        Where the paper contradicts itself about this table.
    """

    number: int
    link: int
    title: str
    rows: tuple[tuple[str, tuple[float, ...]], ...]
    controllers: tuple[str, ...] = CONTROLLERS
    notes: tuple[str, ...] = ()

    def value(self, controller: str, metric: str) -> float:
        """Return one published number, e.g. ``TABLE_4.value("PD", "undershoot")``."""
        if controller not in self.controllers:
            raise KeyError(f"Table {self.number} has no controller {controller!r}")
        for name, values in self.rows:
            if name == metric:
                return values[self.controllers.index(controller)]
        raise KeyError(f"Table {self.number} has no metric {metric!r}")

    def column(self, controller: str) -> dict[str, float]:
        """Return ``{metric: value}`` of one controller."""
        return {name: self.value(controller, name) for name, _ in self.rows}


TABLE_4 = PublishedTable(
    number=4,
    link=1,
    title="Link 1 Comparison Between PID, PD and FLC",
    rows=(
        ("rise_time", (0.3149, 0.4513, 1.8507)),
        ("settling_time", (0.6361, 1.0213, 3.3064)),
        ("overshoot", (0.1395, 0.0, 2.2594e-04)),
        ("undershoot", (1.3941, 16.1508, 0.0)),
        ("steady_state_error", (-0.002, 0.0, -0.001)),
    ),
)
TABLE_5 = PublishedTable(
    number=5,
    link=2,
    title="Link 2 Comparison Between PID, PD and FLC",
    rows=(
        ("rise_time", (0.3011, 0.1215, 1.1373)),
        ("settling_time", (0.5264, 1.3642, 2.4064)),
        ("overshoot", (0.1790, 6.5930, 7.2402e-04)),
        ("undershoot", (0.0028, 0.0, 0.0)),
        ("steady_state_error", (-0.002, -0.001, -0.002)),
    ),
    notes=(
        "the PD settling time is 1.3642 s in Table 5 but 0.3642 s in the text below it; "
        "the table's value is used",
    ),
)
TABLE_6 = PublishedTable(
    number=6,
    link=3,
    title="Link 3 Comparison Between PID, PD and FLC",
    rows=(
        ("rise_time", (0.3583, 0.1612, 0.6444)),
        ("settling_time", (0.6832, 0.4484, 1.4413)),
        ("overshoot", (0.1847, 4.7933, 1.2071e-04)),
        ("undershoot", (0.0, 0.0, 0.0)),
        ("steady_state_error", (-0.002, -0.002, -0.003)),
    ),
)

#: Tables 4, 5 and 6 (links 1, 2 and 3), as printed.
PUBLISHED_TABLES: tuple[PublishedTable, ...] = (TABLE_4, TABLE_5, TABLE_6)

#: Files :func:`write_results` writes, and the paper's item each reproduces.
FILES = MappingProxyType(
    {
        "open_loop.png": "Figure 3",
        "link1.png": "Figure 8",
        "link2.png": "Figure 9",
        "link3.png": "Figure 10",
        "torques.png": "joint torques (not in the paper)",
        "report.md": "Tables 4-6, audit, assumptions (Markdown)",
        "report.json": "Tables 4-6, audit, assumptions (JSON)",
    }
)


def published_values(
    tables: Sequence[PublishedTable] = PUBLISHED_TABLES,
) -> dict[str, list[dict[str, float]]]:
    """Published values in the shape :func:`controlarm.compare` takes as ``published``.

    Returns
    -------
    dict
        ``{"PID": [{metric: value} for link 1, 2, 3], "PD": [...], "FLC": [...]}``,
        links in the order of ``tables``.
    """
    ordered = sorted(tables, key=lambda t: t.link)
    return {c: [t.column(c) for t in ordered] for c in ordered[0].controllers}


def paper_controllers() -> dict[str, Any]:
    """PID, PD and FLC with Table 3's gains, as :func:`reproduce` runs them.

    PID and PD take the derivative on the measurement and have no torque
    limit; the FLC has the default output gain :func:`controlarm.default_ku`
    and input clipping.
    """
    return {
        "PID": pid(**PAPER_GAINS["pid"]),
        "PD": pd(**PAPER_GAINS["pd"]),
        "FLC": fuzzy_pd(**PAPER_GAINS["flc"]),
    }


# --------------------------------------------------------------------------
# The reproduction
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PaperReproduction:
    """Everything :func:`reproduce` computed; rendered by :func:`to_text` and friends.

    Attributes
    ----------
    duration, dt : float
        Simulated time and output grid spacing, s.
    open_loop : control.TimeResponseData
        The arm released at rest at ``q = 0`` with zero torque (Figure 3).
    responses : mapping of str to control.TimeResponseData
        ``"PID"``, ``"PD"``, ``"FLC"``: closed-loop unit-step responses on the
        Lagrangian model (inputs ``q_ref[i]``, outputs ``q[i]``, ``qd[i]``,
        ``tau[i]``; Figures 8-10).
    comparison : Comparison
        Tables 4-6 recomputed, each controller's column beside the published
        one (settling band around the reference).
    final_band : mapping of str to StepMetrics
        The same metrics measured towards each response's final value
        (MATLAB ``stepinfo``'s default for data), for the assumptions text.
    gains : mapping of str to mapping
        The gains used, per controller (the FLC's with ``ku``).
    audit_paper, audit_lagrange : AuditResult
        Audit of the printed model (eqs. 3-17) and of ours.
    printed_model_runs : mapping of str to str
        For each controller, why its closed loop on the printed model could
        not be simulated (``""`` if it could).
    assumptions : tuple of str
        What the paper leaves open and what we chose, one item each.
    differences : tuple of str
        Why our figures differ from the published ones, one sentence each.
    timings : mapping of str to float
        Wall time of each part, s.
    """

    duration: float
    dt: float
    open_loop: ct.TimeResponseData
    responses: Mapping[str, ct.TimeResponseData]
    comparison: Comparison
    final_band: Mapping[str, StepMetrics]
    gains: Mapping[str, Mapping[str, tuple[float, ...]]]
    audit_paper: AuditResult
    audit_lagrange: AuditResult
    printed_model_runs: Mapping[str, str]
    assumptions: tuple[str, ...]
    differences: tuple[str, ...]
    timings: Mapping[str, float]

    @property
    def metrics(self) -> dict[str, StepMetrics]:
        """Our step metrics per controller (the computed columns of :attr:`comparison`)."""
        return dict(self.comparison.results)

    @property
    def ok(self) -> bool:
        """True when our model passes its audit (the printed one is expected to fail)."""
        return self.audit_lagrange.ok

    def assumptions_text(self, width: int = 99) -> str:
        """The assumptions as a bulleted plain-text list."""
        return _bullets(self.assumptions, width)


def _time_grid(duration: float, dt: float) -> np.ndarray:
    """Output grid ``0, dt, ..., duration``; ``ValueError`` naming a bad value."""
    duration, dt = float(duration), float(dt)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration:g}")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"dt must be in (0, duration] = (0, {duration:g}] s, got {dt:g}")
    intervals = round(duration / dt)
    if intervals > 10**6:
        raise ValueError(
            f"duration / dt = {duration / dt:.3g} samples; at most 1e6 are supported: "
            f"use a coarser dt than {dt:g} s"
        )
    if intervals < 2:
        raise ValueError(f"dt = {dt:g} s gives fewer than 3 samples over {duration:g} s")
    return np.linspace(0.0, duration, intervals + 1)


def _step_response(arm: Any, controller: Any, timepts: np.ndarray) -> ct.TimeResponseData:
    loop = closed_loop(arm, controller)
    reference = step(STEP_AMPLITUDE, n=arm.n_links)
    return simulate(loop, timepts, reference.inputs_for(loop, timepts), 0.0, rtol=RTOL, atol=ATOL)


def _printed_model_run(controller: Any, timepts: np.ndarray) -> str:
    try:
        _step_response(planar_arm(model="paper"), controller, timepts)
    except SimulationError as exc:
        return str(exc)
    return ""


def reproduce(*, duration: float = 5.0, dt: float = 0.001) -> PaperReproduction:
    """Run the paper's experiment on the Lagrangian model with Table 3's gains.

    Simulates the open-loop arm (Figure 3) and the closed-loop unit steps of
    PID, PD and FLC (Figures 8-10), recomputes Tables 4-6 beside the
    published values, audits the printed and the derived model, and tries
    the three closed loops on the printed model.  Writes nothing.

    Parameters
    ----------
    duration : float
        Simulated time, s (the paper's figures span about 5 s).
    dt : float
        Output grid spacing, s (the grid has ``round(duration / dt) + 1``
        points, so it ends at ``duration``); metrics interpolate between
        samples.

    Returns
    -------
    PaperReproduction

    Raises
    ------
    ValueError
        For a non-positive or non-finite ``duration`` or ``dt``, or
        ``dt > duration``.
    SimulationError
        If a closed loop on the Lagrangian model fails to integrate.

    Examples
    --------
    >>> from controlarm.paper import reproduce
    >>> rep = reproduce(duration=2.0, dt=0.01)
    >>> rep.comparison.columns[:2]
    ('PID', 'PID (published)')
    >>> rep.audit_paper.ok, rep.audit_lagrange.ok
    (False, True)
    """
    timepts = _time_grid(duration, dt)
    timings: dict[str, float] = {}
    arm = planar_arm()

    start = time.perf_counter()
    open_loop = open_loop_response(duration=float(duration), dt=float(dt))
    timings["open_loop"] = time.perf_counter() - start

    controllers = paper_controllers()
    responses = {}
    for name, ctrl in controllers.items():
        start = time.perf_counter()
        responses[name] = _step_response(arm, ctrl, timepts)
        timings[name] = time.perf_counter() - start

    start = time.perf_counter()
    comparison = compare(responses, published=published_values())
    final_band = {name: step_metrics(r, band="final") for name, r in responses.items()}
    timings["metrics"] = time.perf_counter() - start

    start = time.perf_counter()
    audit_paper = audit_model(planar_arm(model="paper"))
    audit_lagrange = audit_model(arm)
    printed_runs = {name: _printed_model_run(ctrl, timepts) for name, ctrl in controllers.items()}
    timings["audit"] = time.perf_counter() - start

    gains: dict[str, Mapping[str, tuple[float, ...]]] = {
        "PID": MappingProxyType(dict(PAPER_GAINS["pid"])),
        "PD": MappingProxyType(dict(PAPER_GAINS["pd"])),
        "FLC": MappingProxyType(dict(PAPER_GAINS["flc"]) | {"ku": tuple(controllers["FLC"].ku)}),
    }
    facts = _Facts(arm, float(duration), float(dt), responses, comparison, final_band, gains)
    return PaperReproduction(
        duration=float(duration),
        dt=float(dt),
        open_loop=open_loop,
        responses=MappingProxyType(responses),
        comparison=comparison,
        final_band=MappingProxyType(final_band),
        gains=MappingProxyType(gains),
        audit_paper=audit_paper,
        audit_lagrange=audit_lagrange,
        printed_model_runs=MappingProxyType(printed_runs),
        assumptions=_assumptions(facts),
        differences=_differences(facts, audit_paper, printed_runs),
        timings=MappingProxyType(timings),
    )


@dataclass(frozen=True, eq=False)
class _Facts:
    """The numbers the assumptions and differences quote."""

    arm: Any
    duration: float
    dt: float
    responses: Mapping[str, ct.TimeResponseData]
    comparison: Comparison
    final_band: Mapping[str, StepMetrics]
    gains: Mapping[str, Mapping[str, tuple[float, ...]]]

    def per_link(self, controller: str, metric: str, band: str = "reference") -> list[float]:
        source = dict(self.comparison.results) if band == "reference" else self.final_band
        return [float(getattr(link, metric)) for link in source[controller]]

    def final_angles(self, controller: str) -> np.ndarray:
        resp = self.responses[controller]
        labels = list(resp.output_labels)
        return np.array(
            [resp.outputs[labels.index(f"q[{i}]"), -1] for i in range(self.arm.n_links)]
        )


def _vec(values: Sequence[float], fmt: str = ".3g", unit: str = "") -> str:
    body = ", ".join("inf" if math.isinf(v) else f"{v:{fmt}}" for v in values)
    return f"({body}){' ' + unit if unit else ''}"


def _assumptions(f: _Facts) -> tuple[str, ...]:
    ku = f.gains["FLC"]["ku"]
    pid_peak = f.per_link("PID", "peak_torque")
    pd_peak = f.per_link("PD", "peak_torque")
    flc_peak = f.per_link("FLC", "peak_torque")
    settle = " and ".join(
        f"{c} {_vec(f.per_link(c, 'settling_time', 'final'), '.3g', 's')}" for c in ("PID", "PD")
    )
    return (
        "Model: controlarm's Lagrangian model of Table 2 (vertical plane, relative angles with "
        "q1 from the horizontal, point masses at the link ends, inertias J_i on the absolute "
        "link rates), not the printed eqs. 3-17, which fail the audit below.",
        f"Step: the paper steps at t = 0 but states no amplitude or initial pose; we step "
        f"q_ref = {STEP_AMPLITUDE:g} rad on every link at t = 0, from rest at q = 0 (the arm "
        "stretched horizontally), with PID integrators at zero.",
        "Derivative on the measurement: PD and PID apply -kd qd instead of kd de/dt (the same "
        "for t > 0 with a constant reference, without the impulse a step at t = 0 would give); "
        "the FLC's rate input is likewise -kd qd.",
        "Integral term: eq. 19 prints it as k_I times the second derivative of the error; we "
        "read it as ki times the integral of the error (integrator from zero, no anti-windup).",
        f"Torque limit: the paper states none, and none is applied to PID or PD (their peak "
        f"torques are {_vec(pid_peak, '.4g', 'N m')} and {_vec(pd_peak, '.4g', 'N m')}); the "
        f"FLC's torque is bounded by its structure to +-ku (peak {_vec(flc_peak, '.4g', 'N m')}), "
        "with no added limit: no simulation needed one.",
        f"FLC: the paper's Sugeno rules (Table 1) with Table 3's kp and kd as input scaling "
        f"gains; the paper gives no output gain, and its +-1 N m output could not hold the "
        f"29 N m of gravity at link 1, so ku = default_ku() = {_vec(ku, '.5g', 'N m')} "
        "(four times the largest gravity torque of each joint); the scaled inputs are clipped "
        "to the FIS range [-1, 1] (unclipped, with kp = 20 an error above 0.1 rad fires no "
        "rule).",
        "Metrics: MATLAB stepinfo conventions measured from the initial value towards the "
        "reference: rise time 10-90 %, settling band +-2 % of the step around the reference "
        "(inf: outside it at the end of the record), overshoot and undershoot in % of the "
        f"step, steady-state error = reference - q at t = {f.duration:g} s; the paper states "
        f"none of its conventions.  Towards the final value instead (stepinfo's default for "
        f"data) the settling times would be {settle} (the FLC is still rising at the end).",
        f"Solver: CVODES (rtol {RTOL:g}, atol {ATOL:g}) over {f.duration:g} s, output every "
        f"{f.dt:g} s (crossings interpolated between samples).",
        "Published values are typed from Tables 4-6 as printed; "
        + "; ".join(f"Table {t.number}: {n}" for t in PUBLISHED_TABLES for n in t.notes)
        + ".",
    )


def _differences(
    f: _Facts, audit_paper: AuditResult, printed_runs: Mapping[str, str]
) -> tuple[str, ...]:
    kp_pd = np.array(f.gains["PD"]["kp"])
    q_pd = f.final_angles("PD")
    e_pd = f.per_link("PD", "steady_state_error")
    e_pid = f.per_link("PID", "steady_state_error")
    kp_pid = np.array(f.gains["PID"]["kp"])
    ki_pid = np.array(f.gains["PID"]["ki"])
    kd_flc = np.array(f.gains["FLC"]["kd"])
    ku = np.array(f.gains["FLC"]["ku"])
    q_flc = f.final_angles("FLC")
    rate = (1 - 2 * f.arm.gravity(np.zeros(f.arm.n_links)) / ku) / kd_flc
    flc_rise = [t.value("FLC", "rise_time") for t in PUBLISHED_TABLES]
    max_published_error = max(
        abs(t.value(c, "steady_state_error")) for t in PUBLISHED_TABLES for c in t.controllers
    )
    failed = [r for r in printed_runs.values() if r]
    printed = (
        f"and every closed loop on it fails to integrate within "
        f"{max(_failure_time(r) for r in failed):.2g} s"
        if failed
        else "although our closed loops on it happened to integrate"
    )
    return (
        f"The published model cannot be simulated: its M(q) is indefinite at q = 0 (smallest "
        f"eigenvalue {audit_paper.min_eigenvalue_at_zero:.3g}), the unforced run fails at "
        f"t = {audit_paper.simulated_time:.2g} s {printed}, so the Simulink model behind "
        "Figures 8-10 and Tables 4-6 was a different, unknown one, and no simulation can "
        "reproduce their numbers.",
        f"Without gravity compensation PD holds the arm where kp e = g(q): with Table 3's PD "
        f"gains that leaves e = {_vec(e_pd, '.3g', 'rad')} (g(q)/kp at the final pose is "
        f"{_vec(f.arm.gravity(q_pd) / kp_pd, '.3g', 'rad')}), outside the 2 % band, where the "
        f"paper reports errors of at most {max_published_error:g}.",
        f"PID starts from the same offset g(q)/kp with its own kp, and with ki = 1 its integral "
        f"removes it with a time constant of about kp/ki = {_vec(kp_pid / ki_pid, '.3g', 's')}, "
        f"so after {f.duration:g} s PID still has e = {_vec(e_pid, '.3g', 'rad')}.",
        f"Once its error input saturates the FLC moves at about (1 - 2 g(q)/ku)/kd rad/s "
        f"({_vec(rate, '.3g', 'rad/s')} at q = 0), so it reaches only "
        f"{_vec(q_flc, '.3g', 'rad')} in {f.duration:g} s instead of rising in "
        f"{min(flc_rise):.3g}-{max(flc_rise):.3g} s as published: the paper's FLC must have had "
        "output and input scaling it does not state.",
        f"The published figures do not follow from one convention either (PD on link 1: "
        f"{TABLE_4.value('PD', 'overshoot'):g} % overshoot but "
        f"{TABLE_4.value('PD', 'undershoot'):g} % undershoot and a steady-state error of "
        f"{TABLE_4.value('PD', 'steady_state_error'):g}), so even a matching model would need "
        "the paper's unstated metric definitions.",
    )


def _failure_time(message: str) -> float:
    m = re.search(r"and t = ([0-9.eE+-]+) s", message)
    return float(m.group(1)) if m else math.nan


# --------------------------------------------------------------------------
# Rendering (no computation beyond formatting)
# --------------------------------------------------------------------------


def _bullets(items: Sequence[str], width: int = 99) -> str:
    return "\n".join(
        textwrap.fill(s, width=width, initial_indent="  - ", subsequent_indent="    ")
        for s in items
    )


def _link_comparison(c: Comparison, i: int) -> Comparison:
    """The table of one link, as a Comparison of its own (a paper Table)."""
    return Comparison(
        links=(c.links[i],),
        metrics=c.metrics,
        columns=c.columns,
        controllers=c.controllers,
        sources=c.sources,
        values=(c.values[i],),
        results=tuple((name, sm[i : i + 1]) for name, sm in c.results),
    )


def _table_caption(i: int) -> str:
    t = PUBLISHED_TABLES[i]
    return f"Table {t.number}: {t.title} (recomputed, published values beside)"


def _settings(rep: PaperReproduction) -> str:
    return (
        f"Lagrangian model, Table 2 parameters, Table 3 gains; unit steps at t = 0; "
        f"{rep.duration:g} s at {rep.dt:g} s"
    )


def _audit_verdict(rep: PaperReproduction) -> str:
    return (
        "Verdict: the printed model (eqs. 3-17) "
        + ("passes" if rep.audit_paper.ok else "is not a valid mechanical model")
        + "; ours "
        + ("passes" if rep.audit_lagrange.ok else "FAILS")
        + "."
    )


def _printed_runs_lines(rep: PaperReproduction) -> list[str]:
    return [
        f"{name} on the printed model: " + (msg or "integrated")
        for name, msg in rep.printed_model_runs.items()
    ]


def to_text(rep: PaperReproduction, *, precision: int = 4) -> str:
    """Render as plain text: settings, assumptions, Tables 4-6, audit, differences."""
    from ..report import to_text as table_text

    out = [
        "Reproduction of Kabir et al., Tables 4-6 and Figures 3, 8-10",
        _settings(rep),
        "",
        "Assumptions",
        _bullets(rep.assumptions),
        "",
    ]
    for i in range(len(rep.comparison.links)):
        out += [
            _table_caption(i),
            table_text(_link_comparison(rep.comparison, i), precision=precision),
        ]
    out += ["Model audit", rep.audit_paper.summary(), "", rep.audit_lagrange.summary(), ""]
    out += [*_printed_runs_lines(rep), _audit_verdict(rep), ""]
    out += ["Why our figures differ from the published ones", _bullets(rep.differences)]
    return "\n".join(out) + "\n"


def to_markdown(rep: PaperReproduction, *, precision: int = 4) -> str:
    """Render as Markdown, with a table per link and the figures by file name."""
    from ..report import to_markdown as table_markdown

    out = [
        "# Reproduction of Kabir et al.: Tables 4-6 and Figures 3, 8-10",
        "",
        _settings(rep) + ".",
        "",
        "## Assumptions",
        "",
        *(f"- {s}" for s in rep.assumptions),
        "",
        "## Tables 4-6 recomputed",
        "",
    ]
    for i, link in enumerate(rep.comparison.links):
        lines = table_markdown(_link_comparison(rep.comparison, i), precision=precision)
        lines = lines.splitlines()
        if lines[:1] == [f"### {link}"]:  # the renderer's heading, documented
            lines = lines[1:]
        out += [f"### {_table_caption(i)}", *lines, ""]
    out += ["## Figures", ""]
    out += [
        f"- {item}: ![{name}]({name})" for name, item in FILES.items() if name.endswith(".png")
    ]
    out += ["", "## Model audit", ""]
    for audit in (rep.audit_paper, rep.audit_lagrange):
        out += ["```", audit.summary(), "```", ""]
    out += [*(f"- {line}" for line in _printed_runs_lines(rep)), "", _audit_verdict(rep), ""]
    out += ["## Why our figures differ from the published ones", ""]
    out += [f"- {s}" for s in rep.differences]
    return "\n".join(out) + "\n"


def _audit_dict(audit: AuditResult) -> dict[str, Any]:
    return {f.name: jsonable(getattr(audit, f.name)) for f in fields(audit)}


def to_json(rep: PaperReproduction, *, indent: int | None = 2) -> str:
    """Render as JSON; non-finite numbers are the strings ``"inf"``, ``"nan"``.

    Keys: ``kind``, ``settings``, ``gains``, ``comparison`` (as
    :func:`controlarm.report.to_json`: ``tables[link][metric][column]``),
    ``published`` (Tables 4-6 with their numbers and notes), ``audit``
    (``paper`` and ``lagrange``), ``printed_model_runs``, ``assumptions``,
    ``differences``, ``files``, ``timings``.
    """
    from ..report import to_json as table_json

    doc = {
        "kind": "controlarm.paper",
        "settings": {
            "duration": rep.duration,
            "dt": rep.dt,
            "step_amplitude": STEP_AMPLITUDE,
            "model": "lagrange",
            "rtol": RTOL,
            "atol": ATOL,
        },
        "gains": jsonable(rep.gains),
        "comparison": json.loads(table_json(rep.comparison)),
        "published": [
            {
                "table": t.number,
                "link": t.link,
                "title": t.title,
                "values": {c: jsonable(t.column(c)) for c in t.controllers},
                "notes": list(t.notes),
            }
            for t in PUBLISHED_TABLES
        ],
        "audit": {
            "paper": _audit_dict(rep.audit_paper),
            "lagrange": _audit_dict(rep.audit_lagrange),
        },
        "printed_model_runs": dict(rep.printed_model_runs),
        "assumptions": list(rep.assumptions),
        "differences": list(rep.differences),
        "files": dict(FILES),
        "timings": jsonable(rep.timings),
    }
    return json.dumps(doc, indent=indent, allow_nan=False)


def figures(rep: PaperReproduction) -> dict[str, Figure]:
    """The figures by file name: open loop, one per link, torques. Never shown."""
    from ..plotting import plot_responses, plot_torques

    out: dict[str, Figure] = {"open_loop.png": plot_open_loop(rep.open_loop)}
    links = plot_responses(dict(rep.responses), layout="figures")
    for i, fig in enumerate(links):
        fig.suptitle(
            f"Unit step, Table 3 gains, Lagrangian model (cf. the paper's "
            f"{FILES[f'link{i + 1}.png']})"
        )
        out[f"link{i + 1}.png"] = fig
    torques = plot_torques(dict(rep.responses), layout="rows")
    torques.suptitle("Joint torques, unit steps, Table 3 gains, no torque limit")
    out["torques.png"] = torques
    return out


def _png_bytes(fig: Figure) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)  # Agg, whatever the default backend: no display needed
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def _write_atomic(path: Path, data: bytes, *, force: bool) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if not force and path.exists():
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _existing(out: Path) -> list[Path]:
    return [out / name for name in FILES if (out / name).exists()]


def write_results(
    rep: PaperReproduction, out: str | os.PathLike[str], *, force: bool = False
) -> tuple[Path, ...]:
    """Write the figures, ``report.md`` and ``report.json`` into ``out``.

    Every file is written to a temporary file in ``out`` and moved into
    place with :func:`os.replace`, so a reader never sees a partial file.

    Parameters
    ----------
    rep : PaperReproduction
    out : path
        Directory, created if missing.
    force : bool
        Overwrite existing files; without it an existing file raises.

    Returns
    -------
    tuple of Path
        The files written, in the order of :data:`FILES`.

    Raises
    ------
    FileExistsError
        If one of the files exists and ``force`` is false (nothing written).
    NotADirectoryError
        If ``out`` exists and is not a directory.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a directory")
    if not force and (existing := _existing(out)):
        raise FileExistsError(f"{existing[0]} exists; pass --force to overwrite it")
    contents = {name: _png_bytes(fig) for name, fig in figures(rep).items()}
    contents["report.md"] = to_markdown(rep).encode()
    contents["report.json"] = to_json(rep).encode()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in FILES:
        _write_atomic(out / name, contents[name], force=force)
        written.append(out / name)
    return tuple(written)


# --------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------

_PROG = "python -m controlarm.paper"


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage block, no SystemExit
        raise _UsageError(message)


def _parser() -> _Parser:
    parser = _Parser(
        prog=_PROG,
        description=(
            "Reproduce the paper's Figures 3, 8-10 and Tables 4-6 on the correct (Lagrangian) "
            "model with Table 3's gains, beside the published values, with the audit of the "
            "printed model."
        ),
    )
    parser.add_argument(
        "--out", default="paper_results", metavar="DIR", help="output directory (paper_results)"
    )
    parser.add_argument(
        "--duration", type=float, default=5.0, metavar="S", help="simulated time, s (5)"
    )
    parser.add_argument(
        "--dt", type=float, default=0.001, metavar="S", help="output step, s (0.001)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run :func:`reproduce`, print the tables, write the files.

    Exit status: 0 on success; 1 if a simulation failed or our model failed
    its audit; 2 on bad usage or when a file exists without ``--force`` (a
    one-line message on stderr, nothing written).
    """
    try:
        args = _parser().parse_args(argv)
        _time_grid(args.duration, args.dt)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise _UsageError(f"--out {out} exists and is not a directory")
        if not args.force and (existing := _existing(out)):
            raise _UsageError(f"{existing[0]} exists; pass --force to overwrite it")
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except (_UsageError, ValueError) as exc:
        print(f"{_PROG}: error: {exc}", file=sys.stderr)
        return 2

    try:
        rep = reproduce(duration=args.duration, dt=args.dt)
    except SimulationError as exc:
        print(f"{_PROG}: simulation failed: {exc}", file=sys.stderr)
        return 1
    print(to_text(rep), end="")
    try:
        written = write_results(rep, out, force=args.force)
    except (FileExistsError, NotADirectoryError) as exc:
        print(f"{_PROG}: error: {exc}", file=sys.stderr)
        return 2
    print()
    print(f"Wrote {', '.join(str(p) for p in written)}")
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
