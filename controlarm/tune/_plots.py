"""The plot and the animation of a tuning result: tuned and Table 3 responses with the
requirement envelopes, over the whole run to rest.

Each run starts as the verification starts it (:func:`~._scenario_runs.scenario_start`):
a step or a trajectory at rest at its initial angles, a disturbance scenario at each
gain set's own held equilibrium, with the torques ``d[i]`` from t = 0; a disturbance
scenario's plot draws its :class:`~controlarm.tune.DisturbanceRejection` bounds about
the tuned loop's held angles instead of the step's envelope."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..metrics import StepEnvelope
from ..simulation import SimulationError, simulate
from ._disturbance import DisturbanceRejection
from ._problem import TuningProblem
from ._result import TuningResult
from ._scenario_runs import scenario_start
from ._scenarios import Scenario
from ._verify import _grid_to, exact_loops, gain_params, scenario_inputs

if TYPE_CHECKING:
    import control as ct
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_result", "result_responses", "save_result_animation"]


def _problem(res: TuningResult) -> TuningProblem:
    """The problem a result was tuned for (a result read back from JSON has none)."""
    if res.problem is None:
        raise ValueError(f"the result {res.controller!r} carries no problem: nothing to simulate")
    return res.problem


def _scenario_index(problem: TuningProblem, scenario: int | str) -> int:
    """The index of ``scenario`` (an index or a name) among the problem's scenarios."""
    names = [sc.name for sc in problem.scenarios]
    if isinstance(scenario, str):
        if scenario not in names:
            raise ValueError(f"scenario must be one of {names}, got {scenario!r}")
        return names.index(scenario)
    if isinstance(scenario, bool) or not -len(names) <= int(scenario) < len(names):
        raise ValueError(
            f"scenario must be an index below {len(names)} or a name in {names}, got {scenario!r}"
        )
    return int(scenario) % len(names)


def _horizon(res: TuningResult, index: int = 0) -> float:
    """The window, or longer: until the tuned loop is at rest in scenario ``index`` (with
    a second to spare), or as far as the verification simulated when it is not."""
    T = _problem(res).solver.discretisation.duration
    eq = res.equilibria[index] if len(res.equilibria) > index else None
    if eq is None or not eq.found:
        return T
    if math.isfinite(eq.converged_at):
        return max(T, min(eq.converged_at + 1.0, eq.horizon))
    return max(T, eq.horizon)


def result_responses(
    res: TuningResult,
    *,
    dt: float = 0.001,
    horizon: float | None = None,
    scenario: int | str = 0,
) -> dict[str, ct.TimeResponseData]:
    """The exact loop's responses of a scenario (an index or a name; the first by default)
    with the tuned gains (``"tuned"``) and the baseline gains (``"Table 3"`` or
    ``"given"``), each from where the verification starts it (a disturbance scenario:
    that gain set's held equilibrium), until the tuned loop is at rest (or until
    ``horizon``, s)."""
    problem = _problem(res)
    k = _scenario_index(problem, scenario)
    sc = problem.scenarios[k]
    ctrl, loops = exact_loops(problem)
    loop = loops[k]
    T = _grid_to(loop, _horizon(res, k) if horizon is None else horizon, dt)
    U = scenario_inputs(problem, sc, T, loop)
    responses = {}
    baseline = "Table 3" if problem.kind is not None else "given"
    for label, gains in (("tuned", res.gains), (baseline, res.baseline_gains)):
        if not gains:
            continue
        params = gain_params(ctrl, gains)
        try:
            responses[label] = simulate(loop, T, U, scenario_start(loop, sc, params), params)
        except SimulationError:
            continue
    return responses


def plot_result(res: TuningResult, *, dt: float = 0.001, scenario: int | str = 0) -> Figure:
    """Per-link responses of the tuned and the Table 3 gains in a scenario (an index or a
    name; the first by default), with envelopes, from the step until the tuned loop is at
    rest; a disturbance scenario's with its peak and recovery band about the tuned
    loop's held angles."""
    from ..plotting import plot_responses  # lazy: importing controlarm needs no matplotlib

    problem = _problem(res)
    sc = problem.scenarios[_scenario_index(problem, scenario)]
    responses = result_responses(res, dt=dt, scenario=scenario)
    req = problem.requirements
    if sc.disturbance is not None:
        fig = plot_responses(responses)
        if "tuned" in responses:
            _draw_disturbance(fig.axes, req.items(), responses["tuned"])
        push = ", ".join(f"{d:g}" for d in sc.disturbance)
        fig.suptitle(
            f"{problem.label} holding {sc.name!r} against [{push}] N m "
            f"(torque limit {req.tau_text})"
        )
        return fig
    envs = []
    for fields in req.envelopes(problem.arm.n_links):  # each requirement's line
        if "settling_time" not in fields and np.isfinite(res.worst_settling_time):
            fields["settling_time"] = res.worst_settling_time  # where the search got to
        envs.append(StepEnvelope(**fields))
    fig = plot_responses(responses, envelopes=envs)
    fig.suptitle(f"{problem.label} tuned against the requirements (torque limit {req.tau_text})")
    return fig


def _draw_disturbance(axes: list[Axes], items: tuple, tuned: ct.TimeResponseData) -> None:
    """The :class:`DisturbanceRejection` bounds on each link's axes, dotted: the held
    angles (the tuned run's start) +- the peak, and +- the band from the recovery time."""
    reqs = [r for r in items if isinstance(r, DisturbanceRejection)]
    n = len(axes)
    end = float(tuned.time[-1])
    for req in reqs:
        peaks, bands, times = req.limits(n), req.bands(n), req.recoveries(n)
        for i, ax in enumerate(axes):
            held = float(np.asarray(tuned.outputs[f"q[{i}]"])[0])
            ax.hlines(
                [held - peaks[i], held + peaks[i]],
                0.0,
                end,
                colors="tab:red",
                linestyles=":",
                label="disturbance peak",
            )
            if np.isfinite(times[i]) and times[i] < end:
                ax.hlines(
                    [held - bands[i], held + bands[i]],
                    float(times[i]),
                    end,
                    colors="tab:green",
                    linestyles=":",
                    label="recovery band",
                )
            ax.legend(loc="best", fontsize="small")


def save_result_animation(res: TuningResult, path: str | Path, *, force: bool = False) -> Path:
    """Write the arm moving along the tuned step (first scenario, the step's pose as the
    reference; a disturbance scenario: held at its initial angles under the push) to
    ``path`` (``.gif``, or ``.mp4`` where ffmpeg exists), atomically, over
    the problem's window (the plot runs on until the loop is at rest; a film of a minute
    at rest would say nothing more)."""
    from ..animation import save_animation  # lazy: matplotlib

    problem = _problem(res)
    sc: Scenario = problem.scenarios[0]
    horizon = problem.solver.discretisation.duration
    resp = result_responses(replace(res, baseline_gains={}), dt=0.01, horizon=horizon)["tuned"]
    arm = sc.arm or problem.arm
    target = np.array(sc.initial)  # a disturbance scenario holds its initial angles
    if sc.disturbance is None:
        target = target + np.array(sc.amplitude)
    return save_animation(
        path, resp, arm, reference=target, title=f"{problem.label}, tuned", force=force
    )
