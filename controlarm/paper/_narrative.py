"""What the reproduction reports in words: its assumptions and why it differs.

Each sentence quotes the numbers of the run it describes (:class:`_Facts`),
so the text stays true when the settings change.  :func:`_bullets` lays such
sentences out as a plain-text list.
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import control as ct
import numpy as np

from ..analysis import AuditResult
from ..arm import PlanarArm
from ..metrics import Comparison, StepMetrics
from ._constants import ATOL, PUBLISHED_TABLES, RTOL, STEP_AMPLITUDE, TABLE_4

__all__: list[str] = []  # package-private helpers only, used by _experiment and _render


@dataclass(frozen=True, eq=False)
class _Facts:
    """The numbers the assumptions and differences quote."""

    arm: PlanarArm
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


def _vec(values: Iterable[float], fmt: str = ".3g", unit: str = "") -> str:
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


def _bullets(items: Sequence[str], width: int = 99) -> str:
    return "\n".join(
        textwrap.fill(s, width=width, initial_indent="  - ", subsequent_indent="    ")
        for s in items
    )
