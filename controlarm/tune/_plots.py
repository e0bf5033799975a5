"""The plot of a tuning result: tuned and Table 3 responses with the requirement envelopes."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..metrics import StepEnvelope
from ..simulation import SimulationError, simulate
from ._result import TuningResult
from ._verify import exact_loops, gain_params, scenario_inputs

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_result"]


def plot_result(res: TuningResult, *, dt: float = 0.001) -> Figure:
    """Per-link responses of the tuned and the Table 3 gains (first scenario), with envelopes."""
    from ..plotting import plot_responses  # lazy: importing controlarm needs no matplotlib

    problem = res.problem
    sc = problem.scenarios[0]
    T = np.linspace(0, problem.solver.duration, round(problem.solver.duration / dt) + 1)
    ctrl, loops = exact_loops(problem)
    loop = loops[0]
    x0 = np.zeros(loop.nstates)
    x0[: problem.arm.n_links] = sc.initial
    responses = {}
    baseline = "Table 3" if problem.kind is not None else "given"
    for label, gains in (("tuned", res.gains), (baseline, res.baseline_gains)):
        if not gains:
            continue
        try:
            responses[label] = simulate(
                loop, T, scenario_inputs(problem, sc, T), x0, gain_params(ctrl, gains)
            )
        except SimulationError:
            continue
    req = problem.requirements
    settle = req.settling_time or res.worst_settling_time
    env = StepEnvelope(
        overshoot=req.overshoot,
        undershoot=req.undershoot,
        rise_time=req.rise_time,
        settling_time=settle if np.isfinite(settle) else None,
        settling_threshold=req.settling_band,
    )
    fig = plot_responses(responses, envelopes=env)
    fig.suptitle(
        f"{problem.label} tuned against the requirements (torque limit {req.tau_max:g} N m)"
    )
    return fig
