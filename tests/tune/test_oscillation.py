"""ResidualOscillation: the exact check on a hunting and a resting loop, its NLP rows."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

import controlarm
from controlarm.tune import AllTimeCheck, Requirements
from controlarm.tune._oscillation import ResidualOscillation
from controlarm.tune._requirement import CheckData, NLPSignals
from controlarm.tune._verify import verify_all_time

from ._small import FAST, ONE, small

STICKY = replace(ONE, coulomb=(0.5,), static=(1.0,), stribeck_velocity=(0.01,))
HUNTS = {"kp": 20.0, "ki": 40.0, "kd": 1.0}  # integral action on stiction: it hunts
STEP = 0.5


def _check_data(gains, T=30.0):
    loop = controlarm.closed_loop(controlarm.planar_arm(STICKY), controlarm.pid(**gains, n=1))
    t = np.linspace(0.0, T, int(T * 200) + 1)
    resp = controlarm.simulate(loop, t, STEP)
    metrics = controlarm.step_metrics(resp, reference=STEP)
    return CheckData(metrics, resp), resp


def test_a_hunting_joint_is_charged_its_amplitude_in_percent_of_the_step():
    data, resp = _check_data(HUNTS)
    req = ResidualOscillation(0.05)
    value = req.value(data, 0)
    # by hand: half the range of q over the run's last 30 %, in % of the step
    t, q = resp.time, resp.outputs[0]
    tail = q[t >= 0.7 * t[-1]]
    expected = 100 * 0.5 * (tail.max() - tail.min()) / STEP
    assert expected > 1.0  # a real hunt: above 1 % of the step
    assert math.isclose(value, expected, rel_tol=1e-12)
    ((link, got, limit),) = req.checks(data, 1)
    assert (link, limit) == (1, 0.05)
    assert got > limit


def test_a_joint_at_rest_has_none_and_a_failed_run_is_charged_infinitely():
    # a PD: no integrator to wind the stuck joint up again, it stays where it sticks
    data, resp = _check_data({"kp": 20.0, "ki": 0.0, "kd": 1.0}, T=10.0)
    assert resp.outputs[1, -1] == 0.0  # stuck, exactly
    assert ResidualOscillation(0.05).value(data, 0) == 0.0
    assert ResidualOscillation(0.05).value(CheckData(None), 0) == math.inf


def test_the_nlp_rows_bound_the_late_deviation_from_the_end_value():
    grid = np.linspace(0.0, 2.0, 101)
    req = ResidualOscillation(0.05, tail=0.25)
    late = grid >= 1.5

    def rows(progress):
        s = NLPSignals(
            grid=grid, progress=ca.DM(progress[None, :]), rest=ca.DM([1.0]),
            torque=None, velocity=None, margin=ca.DM(0.0), settle=None,
            settling_search=False, saturated=False, terminal=None, terminal_tol=1e-3,
            keep=ca.DM(1.0),
        )  # fmt: skip
        (row,) = req.rows(s, 0, 0.05)
        return np.asarray(ca.DM(row.values)).ravel()

    still = 1.0 - 0.5 * np.exp(-10 * grid)  # within 1e-9 of its end after 1.5 s
    assert rows(still).size == np.count_nonzero(late)
    assert np.all(rows(still) < 0)
    hunting = still + 0.001 * np.sin(2 * np.pi * grid / 0.3)  # 0.1 % of the step
    r = rows(hunting)
    assert np.max(r) > 0
    dev = hunting[late] - hunting[-1]
    np.testing.assert_allclose(r, (dev / 5e-4) ** 2 - 1, rtol=1e-12)


def test_it_is_a_requirement_like_the_others():
    req = Requirements(extra=(ResidualOscillation((0.05,)),))
    assert req.items()[-1].label == "residual oscillation (%)"
    req.check_joints(1)
    with pytest.raises(ValueError, match="tail"):
        ResidualOscillation(0.05, tail=1.0)
    with pytest.raises(ValueError, match="positive"):
        ResidualOscillation(0.0)


@pytest.mark.filterwarnings("ignore::controlarm.blocks._codegen.CodegenNotice")
def test_the_verification_reports_the_hunt():
    # the run never comes to rest: it goes on to the cap (12 s: four periods of the hunt)
    solver = replace(FAST, verification=AllTimeCheck(horizon_cap=12.0))
    problem = small("pid", solver=solver, extra=(ResidualOscillation(0.05),))
    problem = replace(problem, arm=STICKY)
    v = verify_all_time(problem, {k: [val] for k, val in HUNTS.items()})
    (check,) = [c for c in v.checks if c.requirement == "residual oscillation (%)"]
    assert not check.holds
    assert check.value > 1.0
    # and its message names the cycle, not only "does not come to rest"
    assert "it ends in a limit cycle: Link 1 +-" in v.equilibria[0].message


def test_a_run_that_hunts_is_described_as_a_limit_cycle_and_one_at_rest_is_not():
    from controlarm.tune._equilibrium import cycle_words

    _, resp = _check_data(HUNTS)
    words = cycle_words(resp, np.array([STEP]))
    t, q = resp.time, resp.outputs[0]
    tail = q[t >= 0.5 * t[-1]]
    half = 0.5 * (tail.max() - tail.min())  # by hand: half the range over the second half
    # the period by hand: the mean spacing of upward crossings of the tail's middle
    mid = 0.5 * (tail.max() + tail.min())
    up = np.flatnonzero((tail[:-1] < mid) & (tail[1:] >= mid))
    period = np.mean(np.diff(t[t >= 0.5 * t[-1]][up]))
    assert words.startswith("; it ends in a limit cycle: Link 1 +-")
    assert f"+-{1e3 * half:.3g} mrad" in words
    got = float(words.split("period ")[1].split(" s")[0])
    assert math.isclose(got, period, rel_tol=0.02)
    _, still = _check_data({"kp": 20.0, "ki": 0.0, "kd": 1.0}, T=10.0)
    assert cycle_words(still, np.array([STEP])) == ""


def test_a_frictionless_joint_at_zero_speed_is_not_read_as_stuck():
    from controlarm.blocks import compile_system
    from controlarm.simulation._stickslip import dry_layout
    from controlarm.tune._equilibrium import mode_rest

    params = controlarm.ArmParams(
        masses=[1.0, 1.0], lengths=[0.5, 0.5], inertias=[0.05, 0.05],
        coulomb=[0.0, 0.5], static=[0.0, 0.8], gravity=0.0,
    )  # fmt: skip
    loop = controlarm.closed_loop(controlarm.planar_arm(params), controlarm.pd(400.0, 40.0, n=2))
    block = compile_system(loop)
    p = block.param_vector(None)
    u = np.array([0.3, 0.2])
    x = np.array([0.29, 0.2, 0.0, 0.0])  # both speeds exactly zero; joint 1 off its rest
    rest, _ = mode_rest(block, dry_layout(loop, block, p), u, p, x)
    assert rest is not None
    # without gravity joint 1 slides to its reference (the PD's rest: zero error); the
    # dry joint 2, at its reference with no torque on it, is held exactly where it was
    assert abs(rest[0] - 0.3) < 1e-10
    assert rest[1] == 0.2
    assert abs(rest[2]) < 1e-12
    assert rest[3] == 0.0
