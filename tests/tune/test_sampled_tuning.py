"""Tuning at the sample rate: the sampled NLP, the fixed point of the per-sample map,
its stability inside the unit circle, the sample-time study."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

import controlarm
from controlarm.simulation import RK4
from controlarm.tune import (
    Requirements,
    SampleTimeStudy,
    Scenario,
    TuningProblem,
    sample_time_study,
    tune,
)
from controlarm.tune._equilibrium import slowest_time_constant
from controlarm.tune._nlp import build_nlp
from controlarm.tune._verify import monte_carlo, verify_all_time

from . import _small
from ._small import BOUNDS, ONE, TWO

FAST = replace(_small.FAST, duration=1.5, horizon_cap=20.0)


def problem(controller="pd", arm=ONE, sample_time=None, **req) -> TuningProblem:
    n = arm.n_links
    return TuningProblem(
        controller=controller,
        arm=arm,
        scenarios=(Scenario(amplitude=(1.0,) * n, initial=(0.0,) * n),),
        requirements=Requirements(**({"tau_max": 20.0} | req)),
        bounds=BOUNDS,
        solver=FAST,
        uncertainty=None,  # nominal: the sampled machinery, not the robust rounds
        sample_time=sample_time,
    )


@pytest.fixture(scope="module")
def tuned():
    return tune(problem("pd", sample_time=0.004), bound=False)


def test_tuning_at_a_sample_time_gives_gains_whose_sampled_check_holds(tuned):
    res = tuned
    assert res.success, res.message
    eq = res.equilibria[0]
    assert eq.sample_time == 0.004
    assert eq.ok, eq.message
    assert all(abs(z) < 1 for z in eq.eigenvalues)  # inside the unit circle
    # independently: the sampled loop built by the factory's dt=, simulated for 5 s
    ctrl = controlarm.pd(res.gains["kp"], res.gains["kd"], tau_max=20.0, dt=0.004)
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    T = 0.004 * np.arange(1251)
    q = controlarm.simulate(loop, T, 1.0).outputs[0]
    assert q.max() <= 1.02 + 1e-9  # overshoot within 2 %
    assert q.min() >= -0.02 - 1e-9  # undershoot within 2 %
    assert abs(q[-1] - eq.state[0]) <= 1e-4  # at the fixed point
    assert_allclose(res.verified[0][0].overshoot, 100 * (q.max() - 1), atol=1e-6)


def test_the_nlp_shoots_the_sampled_loop():
    # a sample time that solver.dt does not divide: 3 ms with dt = 2 ms gives two RK4
    # steps of 1.5 ms per sample; the NLP's end state is the hybrid simulator's with
    # the same (smoothed) controller and two RK4 steps per sample
    p = replace(problem("pd", sample_time=0.003), solver=replace(FAST, equilibrium="variable"))
    nlp = build_nlp(p)
    assert nlp.step == 0.003
    gains = {"kp": [150.0], "kd": [15.0]}
    xT = np.array(nlp.final(nlp.coding.encode(gains))).ravel()
    ctrl = p.controller_for(gains, smooth=p.smooth)
    assert isinstance(ctrl, controlarm.DiscreteController)
    assert ctrl.dt == 0.003
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    K = round(FAST.discretisation.duration / 0.003)
    resp = controlarm.simulate(loop, 0.003 * np.arange(K + 1), 1.0, method=RK4(substeps=2))
    assert_allclose(xT, resp.states[:, -1], rtol=1e-10, atol=1e-12)


def test_the_fixed_point_and_its_multipliers_match_an_independent_computation():
    # two links, a sampled PD at 5 ms: the fixed point is kp e = g(q) at rest (fsolve);
    # the multipliers are the eigenvalues of a finite-difference Jacobian of a hand-stepped
    # sample (the law in numpy, the arm by scipy's solve_ivp with the torque held)
    kp, kd, Ts = np.array([80.0, 30.0]), np.array([8.0, 3.0]), 0.005
    p = problem("pd", arm=TWO, sample_time=Ts, overshoot=None, undershoot=None)
    eq = verify_all_time(p, {"kp": kp, "kd": kd}).equilibria[0]
    assert eq.found, eq.message
    assert eq.stable, eq.message
    assert eq.converged, eq.message
    arm = controlarm.planar_arm(TWO)
    r = np.ones(2)
    q = fsolve(lambda q: kp * (r - q) - arm.gravity(q), r, xtol=1e-13)
    assert_allclose(eq.state[:2], q, atol=1e-8)
    assert_allclose(eq.state[2:], 0.0, atol=1e-10)

    def sample(x):
        tau = np.clip(kp * (r - x[:2]) - kd * x[2:], -20.0, 20.0)
        sol = solve_ivp(
            lambda t, z: np.r_[z[2:], arm.forward_dynamics(z[:2], z[2:], tau)],
            (0.0, Ts),
            x,
            method="DOP853",
            rtol=1e-13,
            atol=1e-14,
        )
        return sol.y[:, -1]

    x0 = np.array(eq.state)
    assert_allclose(sample(x0), x0, atol=1e-10)  # a fixed point of the hand-stepped map
    h = 1e-6
    J = np.column_stack([(sample(x0 + h * e) - sample(x0 - h * e)) / (2 * h) for e in np.eye(4)])
    lam = np.linalg.eigvals(J)
    assert_allclose(np.sort(np.abs(eq.eigenvalues)), np.sort(np.abs(lam)), rtol=1e-6, atol=1e-7)
    assert_allclose(eq.time_constant, -Ts / np.log(np.max(np.abs(lam))), rtol=1e-5)


def test_an_unstable_sample_time_is_rejected_naming_lambda():
    gains = {"kp": [400.0], "kd": [40.0]}  # kd dt / I about 2.7 at 20 ms: beyond 2
    cont = verify_all_time(problem("pd"), gains).equilibria[0]
    assert cont.ok, cont.message
    v = verify_all_time(problem("pd", sample_time=0.02), gains)
    eq = v.equilibria[0]
    assert eq.found
    assert not eq.stable
    assert "|lambda| = " in eq.message
    assert "0.02 s" in eq.message
    assert max(abs(z) for z in eq.eigenvalues) > 1
    row = next(c for c in v.checks if c.requirement == "slowest time constant (s)")
    assert not row.holds
    assert row.link == 0
    assert slowest_time_constant(np.array([0.5, -1.2]), 0.02) == (False, math.inf)
    assert slowest_time_constant(np.array([0.5, -0.25]), 0.02)[1] == pytest.approx(
        -0.02 / math.log(0.5)
    )


def test_the_study_finds_the_sample_time_at_which_the_gains_fail():
    p = problem("pd", sample_time=0.002)  # the study replaces the sample time
    gains = {"kp": [400.0], "kd": [40.0]}
    study = sample_time_study(p, gains, (0.01, 0.001, 0.02, 0.005))
    assert isinstance(study, SampleTimeStudy)
    assert [r.sample_time for r in study.rows] == [None, 0.001, 0.005, 0.01, 0.02]
    assert [r.holds for r in study.rows] == [True, True, True, True, False]
    assert study.first_failing == 0.02
    bad = study.rows[-1]
    assert bad.spectral_radius > 1
    assert "|lambda|" in bad.message
    assert bad.failing.requirement == "slowest time constant (s)"
    assert bad.failing.value == math.inf
    assert all(r.spectral_radius < 1 for r in study.rows[1:-1])
    # the continuous row is the continuous verification, whatever the problem's sample time
    cont = verify_all_time(replace(p, sample_time=None), gains)
    row = study.continuous
    assert row.sample_time is None
    assert row.spectral_radius is None
    assert row.verification.checks == cont.checks
    assert row.worst_overshoot == max(lm.overshoot for lm in cont.metrics[0])
    assert row.worst_settling == max(lm.settling_time for lm in cont.metrics[0])
    assert row.time_constant == cont.equilibria[0].time_constant
    # rendered and JSON
    text = study.render("text")
    assert "20 ms" in text
    assert "FAIL" in text
    assert "stop meeting" in text
    md = study.render("markdown").splitlines()
    assert sum(line.startswith("| ") for line in md) == 1 + len(study.rows)
    assert r"max \|lambda\|" in md[2]
    back = json.loads(json.dumps(study.as_dict(), allow_nan=False))
    assert back["first_failing"] == 0.02
    assert back["rows"][-1]["failing"]["value"] == "inf"


def test_a_larger_sample_time_breaks_an_envelope():
    # overshoot grows with the sample time: gains that hold in continuous time and at 1 ms
    # miss the 2 % overshoot bound at a longer sample time, while the loop stays stable
    # (measured: 0.42 % continuous, 0.71 % at 1 ms, 1.05 % at 2 ms, 2.38 % at 5 ms)
    gains = {"kp": [500.0], "kd": [26.0]}
    study = sample_time_study(problem("pd"), gains)  # 1, 2, 5, 10 ms
    assert [r.holds for r in study.rows] == [True, True, True, False, False]
    assert study.first_failing == 0.005
    row = study.rows[3]
    assert row.failing.requirement == "overshoot (%)"
    assert row.failing.link == 1
    assert row.failing.value > 2.0 == row.failing.limit
    assert row.spectral_radius < 1
    assert row.message == ""  # stable, at rest: the envelope
    overshoots = [r.worst_overshoot for r in study.rows]
    assert overshoots == sorted(overshoots)


def test_bad_study_arguments_say_what_is_wrong():
    p = problem("pd")
    with pytest.raises(ValueError, match="sample_times must be"):
        sample_time_study(p, {"kp": [1.0], "kd": [1.0]}, (0.001, -0.002))
    with pytest.raises(ValueError, match="exactly the tuned gains"):
        sample_time_study(p, {"kp": [1.0]})
    with pytest.raises(ValueError, match="fmt must be"):
        sample_time_study(p, {"kp": [100.0], "kd": [10.0]}, (0.01,)).render("html")


def test_monte_carlo_on_sampled_loops():
    gains = {"kp": [200.0], "kd": [20.0]}
    p = problem("pd", sample_time=0.005)
    mc = monte_carlo(p, gains, samples=6, variation=0.1)
    assert mc.samples == 6
    assert mc.fraction == 1.0
    assert mc.unstable == 0
    # at 50 ms these gains are unstable on every arm (|lambda| about 2.7 nominally)
    bad = monte_carlo(replace(p, sample_time=0.05), gains, samples=4, variation=0.1)
    assert bad.fraction == 0.0
    with pytest.raises(ValueError, match="runs in this process"):
        monte_carlo(p, gains, samples=2, variation=0.1, executor=object())


def test_the_nlp_stability_rows_follow_the_spectral_radius_and_bar_instability():
    p = problem("pd", sample_time=0.02)
    nlp = build_nlp(p)
    rows = [k for k, name in enumerate(nlp.constraint_names) if name == "sampled stability"]
    assert len(rows) == 2
    k_dt = 2**20 * 0.02
    for gains, stable in (
        ({"kp": [200.0], "kd": [20.0]}, True),
        ({"kp": [400.0], "kd": [40.0]}, False),
    ):
        x = nlp.coding.encode(gains)
        f, g = (np.array(v).ravel() for v in nlp.evaluate(x, nlp.parameter(None, 1, 0.0)))
        eq = verify_all_time(p, gains).equilibria[0]
        radius = max(abs(z) for z in eq.eigenvalues)
        # log ||J^k|| / (k dt) -> log max |lambda| / dt, less the allowance log(10) / (k dt);
        # the NLP's J is the rest-point linearisation of the smoothed loop (4th-order
        # hold): within 1e-2 1/s of the exact map's, 2e-4 of |lambda| at 20 ms
        expected = math.log(radius) / 0.02 - math.log(10.0) / k_dt
        assert g[rows[0]] == pytest.approx(expected, abs=1e-2)
        assert (g[rows] <= 0).all() == stable == eq.stable
        assert np.isfinite(f) == stable  # the barrier: NaN outside the stable region
