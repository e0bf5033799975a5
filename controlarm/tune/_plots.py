"""The plot and the animation of a tuning result: tuned and Table 3 responses with the
requirement envelopes, over the whole run to rest.

Each run starts as the verification starts it (:func:`~._scenario_runs.scenario_start`):
a step or a trajectory at rest at its initial angles, a disturbance or payload scenario
at each gain set's own held equilibrium (on the arm without the payload), with the
torques ``d[i]`` (and the payload) from t = 0. A step's plot draws the step's envelopes,
a trajectory's its reference, a held scenario's the deviations from the held angles
with its :class:`~controlarm.tune.DisturbanceRejection` bounds about zero. The command
line draws every scenario, one picture each (:func:`response_files` names them)."""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Sequence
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

__all__ = [
    "plot_result",
    "response_files",
    "result_responses",
    "save_result_animation",
    "write_response_pictures",
]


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
    name; the first by default), from its start until the tuned loop is at rest: a step's
    angles with the step's envelopes; a trajectory's angles with its reference (dashed);
    a disturbance or payload scenario's deviation from the held pose, ``q - q_held``
    (each gain set's own held angles, where its run starts), with the
    :class:`DisturbanceRejection` peak and recovery band about zero."""
    from ..plotting import plot_responses  # lazy: importing controlarm needs no matplotlib

    problem = _problem(res)
    k = _scenario_index(problem, scenario)
    sc = problem.scenarios[k]
    responses = result_responses(res, dt=dt, scenario=k)
    req = problem.requirements
    limit = f"torque limit {req.tau_text}"
    if sc.disturbance is not None:
        fig = plot_responses({label: _deviation(r) for label, r in responses.items()})
        if "tuned" in responses:
            _draw_disturbance(fig.axes, req.items(), float(responses["tuned"].time[-1]))
        for i, ax in enumerate(fig.axes):
            ax.set_ylabel(f"q[{i}] - q_held (rad)")
        _suptitle(fig, f"{problem.label} holding {sc.name!r}: {_held_words(sc)} ({limit})")
        return fig
    if sc.reference is not None:  # the reference is the loop's input q_ref, dashed
        fig = plot_responses(responses)
        _suptitle(fig, f"{problem.label} following {sc.name!r} ({limit})")
        return fig
    envs = []
    for fields in req.envelopes(problem.arm.n_links):  # each requirement's line
        if "settling_time" not in fields and np.isfinite(res.worst_settling_time):
            fields["settling_time"] = res.worst_settling_time  # where the search got to
        envs.append(StepEnvelope(**fields))
    fig = plot_responses(responses, envelopes=envs)
    title = f"{problem.label} tuned against the requirements ({limit})"
    if k > 0:
        title = f"{problem.label}, scenario {sc.name!r}, against the requirements ({limit})"
    _suptitle(fig, title)
    return fig


def _suptitle(fig: Figure, text: str) -> None:
    """The figure's title, wrapped to its width (a 6-joint arm's torque limits made one
    line wider than the figure, cut at both ends)."""
    size = 12.0
    width = max(20, int(fig.get_figwidth() * 72 / (0.55 * size)))  # characters per line
    fig.suptitle(textwrap.fill(text, width), fontsize=size)


def response_files(controller: str, scenarios: Sequence[Scenario]) -> list[str]:
    """The file names of a controller's response pictures, one per scenario:
    ``response_<controller>.png`` for the first (the name it always had),
    ``response_<controller>_<k>_<name>.png`` for the k-th from k = 2 (its name in lower
    case, each run of other characters than letters and digits one ``-``).

    Examples
    --------
    >>> from controlarm.tune import Scenario
    >>> from controlarm.tune._plots import response_files
    >>> response_files("pd", [Scenario(), Scenario(disturbance=(0, 10, 0), name="Push, 10 N m")])
    ['response_pd.png', 'response_pd_2_push-10-n-m.png']
    """
    names = [f"response_{controller}.png"]
    for k, sc in enumerate(scenarios[1:], start=2):
        slug = re.sub(r"[^a-z0-9]+", "-", sc.name.lower()).strip("-") or "scenario"
        names.append(f"response_{controller}_{k}_{slug}.png")
    return names


def write_response_pictures(res: TuningResult, out: Path, *, dt: float = 0.001) -> list[Path]:
    """Draw every scenario of ``res`` (:func:`plot_result`) and write each picture into
    ``out`` as PNG (110 dpi) under its :func:`response_files` name, atomically (a
    temporary file in ``out`` renamed over the name: it appears whole or not at all),
    one figure open at a time; the paths written, in the scenarios' order."""
    import io

    import matplotlib.pyplot as plt  # lazy: only pictures need matplotlib

    from .._cli import write_atomic

    written = []
    for k, name in enumerate(response_files(res.controller, _problem(res).scenarios)):
        fig = plot_result(res, dt=dt, scenario=k)
        buf = io.BytesIO()
        try:
            fig.savefig(buf, format="png", dpi=110)
        finally:
            plt.close(fig)
        write_atomic(Path(out) / name, buf.getvalue())
        written.append(Path(out) / name)
    return written


def _held_words(sc: Scenario) -> str:
    """What a held scenario does: picks up a payload, is pushed, or both."""
    words = []
    if sc.payload is not None:
        words.append(f"picking up {sc.payload:g} kg")
    if sc.disturbance is not None and any(sc.disturbance):
        push = ", ".join(f"{d:g}" for d in sc.disturbance)
        words.append(f"against [{push}] N m")
    return " and ".join(words)


def _deviation(resp: ct.TimeResponseData) -> ct.TimeResponseData:
    """A held run's joint angles less where they start (its held angles), labelled
    ``q[i]`` as the run's, for :func:`~controlarm.plotting.plot_responses` (no reference)."""
    import control as ct

    labels = [s for s in resp.output_labels if s.startswith("q[")]
    q = np.array([np.asarray(resp.outputs[s]) for s in labels])
    return ct.TimeResponseData(
        resp.time, q - q[:, :1], output_labels=labels, sysname=resp.sysname, issiso=False
    )


def _draw_disturbance(axes: list[Axes], items: tuple, end: float) -> None:
    """The :class:`DisturbanceRejection` bounds on each link's axes of deviations from
    the held angles, dotted: +- the peak, and +- the band from the recovery time."""
    reqs = [r for r in items if isinstance(r, DisturbanceRejection)]
    n = len(axes)
    for req in reqs:
        peaks, bands, times = req.limits(n), req.bands(n), req.recoveries(n)
        for i, ax in enumerate(axes):
            ax.hlines(
                [-peaks[i], peaks[i]],
                0.0,
                end,
                colors="tab:red",
                linestyles=":",
                label="disturbance peak",
            )
            if np.isfinite(times[i]) and times[i] < end:
                ax.hlines(
                    [-bands[i], bands[i]],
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
