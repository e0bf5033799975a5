"""A disturbance scenario written to a results file and read back: the same Scenario, its
reference held at the initial angles, its run from the held equilibrium under the push,
equal to the verification's run and to the one-link PD integrated by hand (scipy Radau);
the result's plot of that scenario is the same run."""

from __future__ import annotations

import json
import math
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controlarm.tune import Scenario, load_controller
from controlarm.tune._load import controller_record
from controlarm.tune._plots import plot_result, result_responses
from controlarm.tune._report import gains_toml
from controlarm.tune._verify import _run_to_rest, exact_loops, gain_params, verify_all_time

from ._small import STEP
from .test_disturbance import Q0, _hand, _held, _problem

PUSH = 2.0  # N m, on the one-link arm held at Q0
GAINS = {"kp": (100.0,), "kd": (6.0,)}  # held at 0.2525 rad, pushed up by about d / kp
BASELINE = {"kp": (60.0,), "kd": (3.0,)}
# CVODES's own tolerances (rtol 1e-8, atol 1e-10) on angles of 0.3 rad; Radau at 1e-10
SAME_RUN = 1e-7
BY_HAND = 1e-6


@pytest.fixture(scope="module")
def problem():
    push = Scenario(disturbance=(PUSH,), initial=(Q0,), name="push")
    return _problem(
        scenarios=(*STEP, push),
        disturbance_peak=0.05,
        disturbance_recovery=1.0,
        disturbance_band=0.03,
    )


@pytest.fixture(scope="module")
def verified(problem):
    """The verification's own run of the push scenario with GAINS, and its held angles."""
    ctrl, loops = exact_loops(problem)
    resp, _, held = _run_to_rest(
        problem, problem.scenarios[1], loops[1], gain_params(ctrl, GAINS), 0.001
    )
    return resp, held


def _result(problem):
    """A result as the tuner returns it, for writing and plotting: no tuning."""
    v = verify_all_time(problem, GAINS)
    return SimpleNamespace(
        problem=problem,
        gains=GAINS,
        baseline_gains=BASELINE,
        equilibria=v.equilibria,
        worst_settling_time=math.inf,
        success=True,
        status="ok",
        message="",
        controller=problem.name,
    )


def test_a_push_scenario_loads_back_as_the_same_scenario_and_runs_as_verified(
    tmp_path, problem, verified
):
    res = _result(problem)
    toml = tmp_path / "gains.toml"
    toml.write_text(gains_toml([res]))
    table = tomllib.loads(toml.read_text())[problem.name]
    assert [sc.get("disturbance") for sc in table["scenarios"]] == [None, [PUSH]]
    js = tmp_path / "report.json"
    js.write_text(json.dumps({problem.name: {"controller": controller_record(res)}}))
    for path in (toml, js):
        loaded = load_controller(path, problem.name)
        assert loaded.scenario(0) == problem.scenarios[0]
        assert loaded.scenario(1) == problem.scenarios[1]  # not a 1 rad step any more
    assert "d[0]" in loaded.closed_loop(1).input_labels
    assert "d[0]" not in loaded.closed_loop().input_labels
    resp, held = verified
    T = np.asarray(resp.time)
    # fed the constant reference at the held angles, pushed from t = 0
    assert_allclose(loaded.references[1].evaluate(T)[0], np.full((1, T.size), Q0), atol=0)
    U = loaded.inputs(T, 1)
    assert_allclose(U[list(loaded.closed_loop(1).input_labels).index("d[0]")], PUSH, atol=0)
    # from the PD's rest at Q0 without the push: kp (Q0 - q) = m g L cos q, by brentq
    x0 = loaded.initial_state(1)
    assert_allclose(x0, [_held(100.0), 0.0], atol=1e-9)
    assert_allclose(held, x0[:1], atol=1e-12)
    run = loaded.response(T, 1)
    assert list(run.output_labels) == list(resp.output_labels)
    assert_allclose(np.asarray(run.outputs), np.asarray(resp.outputs), atol=SAME_RUN)
    assert_allclose(run.outputs[0] - x0[0], _hand(100.0, 6.0, PUSH, T), atol=BY_HAND)
    assert np.ptp(run.outputs[0]) > 0.015  # it moves: d / kp alone is 0.02 rad
    # the step scenario is still the step from rest at 0
    assert_allclose(loaded.initial_state(0), [0.0, 0.0], atol=0)
    assert_allclose(loaded.inputs(T[:3], 0)[0], [1.0, 1.0, 1.0], atol=0)
    with pytest.raises(ValueError, match="scenario must be an index below 2, got 2"):
        loaded.scenario(2)


def test_the_plot_of_a_push_scenario_is_the_verified_run_from_each_gains_hold(problem, verified):
    res = _result(problem)
    resp, held = verified
    runs = result_responses(res, scenario="push")
    tuned = runs["tuned"]
    n = min(tuned.time.size, resp.time.size)
    assert_allclose(tuned.time[:n], resp.time[:n], atol=1e-12)
    assert_allclose(
        np.asarray(tuned.outputs)[:, :n], np.asarray(resp.outputs)[:, :n], atol=SAME_RUN
    )
    # the baseline held at its own rest: kp 60 sags further, by hand
    assert runs["Table 3"].outputs[0][0] == pytest.approx(_held(60.0), abs=1e-9)
    assert_allclose(runs["Table 3"].outputs[1][0], 0.0, atol=1e-9)
    # the plot: each gain set's deviation from its own held angles, the bounds about 0
    fig = plot_result(res, scenario=1)
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert_allclose(lines["tuned"].get_ydata()[:n], np.asarray(resp.outputs)[0, :n] - held[0])
    assert lines["Table 3"].get_ydata()[0] == 0.0
    bounds = {c.get_label(): c for c in ax.collections}
    peak = np.array([seg[0, 1] for seg in bounds["disturbance peak"].get_segments()])
    assert_allclose(np.sort(peak), [-0.05, 0.05], atol=1e-12)
    band = bounds["recovery band"].get_segments()
    assert_allclose([seg[0] for seg in band], [[1.0, -0.03], [1.0, 0.03]])
    assert "Overshoot bound" not in lines  # the step's envelope is not the push's
    with pytest.raises(ValueError, match=r"scenario must be one of \['step', 'push'\]"):
        result_responses(res, scenario="pull")
