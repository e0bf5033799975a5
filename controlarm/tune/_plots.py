"""The plot and the animation of a tuning result: tuned and Table 3 responses with the
requirement envelopes, over the whole run to rest."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..metrics import StepEnvelope
from ..simulation import SimulationError, simulate
from ._problem import TuningProblem
from ._result import TuningResult
from ._verify import _grid_to, _initial_state, exact_loops, gain_params, scenario_inputs

if TYPE_CHECKING:
    import control as ct
    from matplotlib.figure import Figure

__all__ = ["plot_result", "result_responses", "save_result_animation"]


def _problem(res: TuningResult) -> TuningProblem:
    """The problem a result was tuned for (a result read back from JSON has none)."""
    if res.problem is None:
        raise ValueError(f"the result {res.controller!r} carries no problem: nothing to simulate")
    return res.problem


def _horizon(res: TuningResult) -> float:
    """The window, or longer: until the tuned loop is at rest (with a second to spare),
    or as far as the verification simulated when it is not."""
    T = _problem(res).solver.discretisation.duration
    eq = res.equilibria[0] if res.equilibria else None
    if eq is None or not eq.found:
        return T
    if math.isfinite(eq.converged_at):
        return max(T, min(eq.converged_at + 1.0, eq.horizon))
    return max(T, eq.horizon)


def result_responses(
    res: TuningResult, *, dt: float = 0.001, horizon: float | None = None
) -> dict[str, ct.TimeResponseData]:
    """The exact loop's responses of the first scenario with the tuned gains (``"tuned"``)
    and the baseline gains (``"Table 3"`` or ``"given"``), until the tuned loop is at rest
    (or until ``horizon``, s)."""
    problem = _problem(res)
    sc = problem.scenarios[0]
    ctrl, loops = exact_loops(problem)
    loop = loops[0]
    T = _grid_to(loop, _horizon(res) if horizon is None else horizon, dt)
    x0 = _initial_state(loop, sc)
    responses = {}
    baseline = "Table 3" if problem.kind is not None else "given"
    for label, gains in (("tuned", res.gains), (baseline, res.baseline_gains)):
        if not gains:
            continue
        try:
            responses[label] = simulate(
                loop, T, scenario_inputs(problem, sc, T, loop), x0, gain_params(ctrl, gains)
            )
        except SimulationError:
            continue
    return responses


def plot_result(res: TuningResult, *, dt: float = 0.001) -> Figure:
    """Per-link responses of the tuned and the Table 3 gains (first scenario), with envelopes,
    from the step until the tuned loop is at rest."""
    from ..plotting import plot_responses  # lazy: importing controlarm needs no matplotlib

    problem = _problem(res)
    responses = result_responses(res, dt=dt)
    req = problem.requirements
    envs = []
    for fields in req.envelopes(problem.arm.n_links):  # each requirement's line
        if "settling_time" not in fields and np.isfinite(res.worst_settling_time):
            fields["settling_time"] = res.worst_settling_time  # where the search got to
        envs.append(StepEnvelope(**fields))
    fig = plot_responses(responses, envelopes=envs)
    fig.suptitle(f"{problem.label} tuned against the requirements (torque limit {req.tau_text})")
    return fig


def save_result_animation(res: TuningResult, path: str | Path, *, force: bool = False) -> Path:
    """Write the arm moving along the tuned step (first scenario, the step's pose as the
    reference) to ``path`` (``.gif``, or ``.mp4`` where ffmpeg exists), atomically, over
    the problem's window (the plot runs on until the loop is at rest; a film of a minute
    at rest would say nothing more)."""
    from ..animation import save_animation  # lazy: matplotlib

    problem = _problem(res)
    sc = problem.scenarios[0]
    horizon = problem.solver.discretisation.duration
    resp = result_responses(replace(res, baseline_gains={}), dt=0.01, horizon=horizon)["tuned"]
    arm = sc.arm or problem.arm
    target = np.array(sc.initial) + np.array(sc.amplitude)
    return save_animation(
        path, resp, arm, reference=target, title=f"{problem.label}, tuned", force=force
    )
