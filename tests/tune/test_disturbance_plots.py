"""The command line draws every scenario: one picture per scenario of a problem with a
step, a push, a pick-up and a trajectory (written atomically under the documented names,
listed among the files an ``--out`` run refuses to overwrite), each drawn as its kind:
the step with its envelope, the held scenarios as deviations from the held angles with
their bands, the trajectory with its reference."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.tune import Scenario
from controlarm.tune._cli import _outputs
from controlarm.tune._plots import plot_result, response_files, write_response_pictures
from controlarm.tune._verify import verify_all_time

from ._small import STEP
from .test_disturbance import Q0, _problem

GAINS = {"kp": (100.0,), "kd": (6.0,)}
MOVE = controlarm.waypoints([[0.0], [0.5]], times=[0.0, 1.0])


@pytest.fixture(scope="module")
def result():
    """A result as the tuner returns it (no tuning): four scenarios, one of each kind."""
    problem = _problem(
        scenarios=(
            *STEP,
            Scenario(disturbance=(2.0,), initial=(Q0,), name="push, 2 N m"),
            Scenario(payload=0.5, initial=(Q0,), name="lift"),
            Scenario(reference=MOVE, name="move"),
        ),
        disturbance_peak=0.05,
        disturbance_recovery=1.0,
        disturbance_band=0.03,
    )
    v = verify_all_time(problem, GAINS)
    return SimpleNamespace(
        problem=problem,
        gains=GAINS,
        baseline_gains={},
        equilibria=v.equilibria,
        worst_settling_time=math.inf,
        controller=problem.name,
    )


def test_every_scenario_gets_its_picture(result, tmp_path):
    names = ["response_pd.png", "response_pd_2_push-2-n-m.png"]
    names += ["response_pd_3_lift.png", "response_pd_4_move.png"]
    assert response_files("pd", result.problem.scenarios) == names
    written = write_response_pictures(result, tmp_path)
    assert [p.name for p in written] == names
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # only the pictures: no temporary file left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)
    # an --out run without --force refuses to overwrite any of them
    listed = {p.name for p in _outputs(tmp_path, [result.problem])}
    assert set(names) <= listed


def test_each_kind_of_scenario_is_drawn_as_its_kind(result):
    held = {}
    for k in (1, 2):
        fig = plot_result(result, scenario=k)
        (ax,) = fig.axes
        tuned = next(line for line in ax.get_lines() if line.get_label() == "tuned")
        held[k] = tuned.get_ydata()
        bounds = {c.get_label() for c in ax.collections}
        assert bounds == {"disturbance peak", "recovery band"}
        assert ax.get_ylabel() == "q[0] - q_held (rad)"
    # deviations from the held pose: 0 at the start, pushed up, or sagging under 0.5 kg
    assert held[1][0] == held[2][0] == 0.0
    assert np.max(held[1]) > 0.01
    assert np.min(held[2]) < -0.01
    assert "picking up 0.5 kg" in plot_result(result, scenario=2)._suptitle.get_text()
    # the trajectory with its reference, no step envelope
    (ax,) = plot_result(result, scenario="move").axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert "Overshoot bound" not in lines
    t = lines["Reference"].get_xdata()
    assert_allclose(lines["Reference"].get_ydata(), MOVE(t)[0], atol=1e-12)
    # the step with its envelope
    (ax,) = plot_result(result, scenario=0).axes
    assert "Overshoot bound" in {line.get_label() for line in ax.get_lines()}
