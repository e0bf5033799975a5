"""The paper's experiment, run: :func:`reproduce` and its :class:`PaperReproduction`.

The open-loop arm (Figure 3) and the closed-loop unit steps of PID, PD and
FLC with Table 3's gains (Figures 8-10) on the Lagrangian model, Tables 4-6
recomputed beside the published values, the audit of the printed and of the
derived model.  Computation only: nothing is written or plotted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import control as ct
import numpy as np

from .._closed_loop import closed_loop
from ..analysis import AuditResult, audit_model, open_loop_response
from ..arm import PlanarArm, planar_arm
from ..controllers import PAPER_GAINS, ControllerIOSystem, fuzzy_pd, pd, pid, step
from ..metrics import Comparison, StepMetrics, compare, step_metrics
from ..simulation import SimulationError, simulate
from ._constants import ATOL, RTOL, STEP_AMPLITUDE, published_values
from ._narrative import _assumptions, _bullets, _differences, _Facts

__all__ = ["PaperReproduction", "paper_controllers", "reproduce"]


def paper_controllers() -> dict[str, ControllerIOSystem]:
    """PID, PD and FLC with Table 3's gains, as :func:`reproduce` runs them.

    PID and PD take the derivative on the measurement and have no torque
    limit; the FLC has the default output gain :func:`controlarm.default_ku`
    and input clipping.
    """
    pid_gains, pd_gains, flc_gains = PAPER_GAINS["pid"], PAPER_GAINS["pd"], PAPER_GAINS["fuzzy_pd"]
    return {
        "PID": pid(kp=pid_gains["kp"], ki=pid_gains["ki"], kd=pid_gains["kd"]),
        "PD": pd(kp=pd_gains["kp"], kd=pd_gains["kd"]),
        "FLC": fuzzy_pd(kp=flc_gains["kp"], kd=flc_gains["kd"]),
    }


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


def _step_response(
    arm: PlanarArm, controller: ControllerIOSystem, timepts: np.ndarray
) -> ct.TimeResponseData:
    loop = closed_loop(arm, controller)
    reference = step(STEP_AMPLITUDE, n=arm.n_links)
    return simulate(loop, timepts, reference.inputs_for(loop, timepts), 0.0, rtol=RTOL, atol=ATOL)


def _printed_model_run(controller: ControllerIOSystem, timepts: np.ndarray) -> str:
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
        "FLC": MappingProxyType(
            dict(PAPER_GAINS["fuzzy_pd"])
            | {"ku": tuple(float(v) for v in controllers["FLC"].gains["ku"])}
        ),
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
