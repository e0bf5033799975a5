"""Verification for all time: the loop's equilibrium, its stability, convergence to it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import fsolve

import controlarm
from controlarm.tune import Requirements, Scenario, SolverOptions, TuningProblem, verify
from controlarm.tune._verify import monte_carlo, verify_all_time

from . import _small
from ._small import ONE, TWO

SOLVER = SolverOptions(duration=2.0, dt=0.002, constraint_dt=0.02, horizon_cap=20.0)


def problem(controller="pd", arm=TWO, **solver) -> TuningProblem:
    n = arm.n_links
    return TuningProblem(
        controller=controller,
        arm=arm,
        scenarios=(Scenario(amplitude=(1.0,) * n, initial=(0.0,) * n),),
        requirements=Requirements(tau_max=50.0, overshoot=None, undershoot=None),
        solver=replace(SOLVER, **solver),
    )


def test_pd_equilibrium_is_kp_e_equals_gravity_solved_independently():
    kp, kd = np.array([80.0, 30.0]), np.array([8.0, 3.0])
    v = verify_all_time(problem("pd"), {"kp": kp, "kd": kd})
    eq = v.equilibria[0]
    assert eq.found, eq.message
    # independently: the static balance kp (r - q) = g(q), numeric gravity, scipy's hybrid
    arm = controlarm.planar_arm(TWO)
    r = np.ones(2)
    q = fsolve(lambda q: kp * (r - q) - arm.gravity(q), r, xtol=1e-13)
    assert_allclose(eq.state[:2], q, atol=1e-8)
    assert_allclose(eq.state[2:4], 0.0, atol=1e-10)  # at rest
    assert_allclose(eq.error, r - q, atol=1e-8)
    assert_allclose(eq.error_percent, 100 * np.abs(r - q), atol=1e-6)
    # the steady-state error is the equilibrium's, and the run really ends there
    assert eq.stable
    assert 0 < eq.time_constant < math.inf
    assert eq.converged, eq.message
    assert eq.converged_at <= eq.horizon <= SOLVER.verification.horizon_cap
    m = v.metrics[0]
    for i in range(2):
        assert abs(m[i].final_value - q[i]) <= 2 * SOLVER.verification.convergence_tol


def test_time_constant_is_the_slowest_mode_of_the_linearised_loop():
    # one link near the equilibrium: I_eff qdd = -kd qd - (kp + g'(q*)) dq, whose
    # slowest root is independent of the Jacobian the verification builds
    kp, kd = 40.0, 2.0
    eq = verify_all_time(problem("pd", arm=ONE), {"kp": [kp], "kd": [kd]}).equilibria[0]
    arm = controlarm.planar_arm(ONE)
    q = eq.state[0]
    inertia = float(arm.mass_matrix([q])[0, 0])
    h = 1e-6
    dg = float((arm.gravity([q + h]) - arm.gravity([q - h]))[0] / (2 * h))
    roots = np.roots([inertia, kd, kp + dg])
    assert_allclose(eq.time_constant, 1 / np.min(-roots.real), rtol=1e-5)


def test_an_unstable_gain_set_is_rejected_with_a_message():
    v = verify_all_time(problem("pd", arm=ONE), {"kp": [40.0], "kd": [-1.0]})  # negative damping
    eq = v.equilibria[0]
    assert eq.found
    assert not eq.stable
    assert "not locally exponentially stable" in eq.message
    assert max(z.real for z in eq.eigenvalues) > 0
    row = next(c for c in v.checks if c.requirement == "slowest time constant (s)")
    assert not row.holds
    assert row.link == 0  # the whole loop


def test_a_loop_not_converged_by_the_cap_fails_and_says_so():
    # a PID whose integral takes far longer than the 6 s cap to remove the gravity offset
    p = problem("pid", arm=ONE, horizon_cap=6.0)
    v = verify_all_time(p, {"kp": [40.0], "ki": [0.01], "kd": [4.0]})
    eq = v.equilibria[0]
    assert eq.found
    assert eq.stable
    assert eq.time_constant > 6.0
    assert not eq.converged
    assert eq.horizon == pytest.approx(6.0)
    assert "has not converged to its equilibrium by the 6 s cap" in eq.message
    row = next(c for c in v.checks if c.requirement == "converged to equilibrium (s)")
    assert not row.holds
    # the steady-state error of an unconverged loop is not claimed
    p = replace(p, requirements=replace(p.requirements, steady_state_error=0.5))
    _, checks = verify(p, {"kp": [40.0], "ki": [0.01], "kd": [4.0]})
    sse = next(c for c in checks if c.requirement == "steady-state error (%)")
    assert not sse.holds


def test_pid_equilibrium_has_no_error_and_the_integrator_holds_gravity():
    ki = np.array([60.0, 20.0])
    v = verify_all_time(problem("pid"), {"kp": [80.0, 30.0], "ki": ki, "kd": [12.0, 4.0]})
    eq = v.equilibria[0]
    assert eq.ok, eq.message
    assert_allclose(eq.error, 0.0, atol=1e-9)
    arm = controlarm.planar_arm(TWO)
    g = arm.gravity(np.ones(2))
    # the integrator state times ki is the gravity torque at the reference
    assert_allclose(ki * np.array(eq.state[4:6]), g, rtol=1e-8)


def test_a_response_that_leaves_its_band_after_the_window_fails():
    # a PID whose integral overshoots late: the 2 s window ends before it is over
    p = replace(problem("pid", arm=ONE, horizon_cap=60.0), requirements=Requirements(tau_max=50.0))
    v = verify_all_time(p, {"kp": [40.0], "ki": [15.0], "kd": [10.0]})
    eq = v.equilibria[0]
    assert eq.ok, eq.message
    assert eq.horizon >= eq.converged_at > p.solver.discretisation.duration  # the whole response
    # the window alone, simulated independently, measures something else
    T = np.linspace(0, p.solver.discretisation.duration, 1001)
    ctrl = controlarm.pid([40.0], [15.0], [10.0], tau_max=50.0, anti_windup="conditional")
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    window = controlarm.step_metrics(controlarm.simulate(loop, T, 1.0), reference=1.0)[0]
    whole = v.metrics[0][0]
    assert whole.settling_time > p.solver.discretisation.duration  # never visible in the window
    assert whole.overshoot > window.overshoot


def test_monte_carlo_checks_the_whole_response():
    p = replace(problem("pd", arm=ONE), requirements=Requirements(tau_max=50.0))
    stable = monte_carlo(p, {"kp": [200.0], "kd": [30.0]}, 8, 0.1)
    assert stable.horizon >= p.solver.discretisation.duration
    assert stable.fraction == 1.0  # a well-damped PD: overshoot-free on every arm
    unstable = monte_carlo(p, {"kp": [200.0], "kd": [-1.0]}, 8, 0.1)
    assert unstable.fraction == 0.0


# the equilibrium variables: IPOPT took 150 iterations on this PID
FAST = replace(_small.FAST, max_iter=200, horizon_cap=30.0)


def small(controller, **req) -> TuningProblem:
    return _small.small(controller, solver=FAST, **req)


def test_the_nlp_equilibrium_is_the_exact_loops():
    from controlarm.tune._nlp import build_nlp

    p = small("pid", steady_state_error=0.5)
    p = replace(p, solver=replace(p.solver, equilibrium="variable"))
    nlp = build_nlp(p)
    gains = {"kp": [60.0], "ki": [30.0], "kd": [8.0]}
    x = nlp.with_equilibria(np.r_[nlp.coding.encode(gains), np.zeros(len(nlp.lbx) - 3)])
    exact = verify_all_time(p, gains).equilibria[0]
    # the NLP's loop is smoothed (0.1 N m): its rest point moves by ~1e-5 relative,
    # ten times less than the convergence tolerance of the exact check
    assert_allclose(
        x[nlp.eq_slices[0]], exact.state, rtol=p.solver.verification.convergence_tol, atol=1e-9
    )
    _f, g = (np.array(v).ravel() for v in nlp.evaluate(x, nlp.parameter(None, 1, 0.0)))
    eq_rows = [k for k, name in enumerate(nlp.constraint_names) if name == "equilibrium"]
    assert len(eq_rows) == nlp.block.nstates
    assert_allclose(g[eq_rows], 0.0, atol=1e-9)


def test_a_tuned_pid_meets_the_steady_state_requirement_for_all_time():
    res = tune_small("pid", steady_state_error=0.5)
    assert res.success, res.message
    eq = res.equilibria[0]
    assert eq.ok, eq.message
    # independently: 30 s of the exact loop; the error ends within 0.1 % of the step
    ctrl = controlarm.pid(
        res.gains["kp"], res.gains["ki"], res.gains["kd"], tau_max=20.0, anti_windup="conditional"
    )
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    T = np.linspace(0, 30, 30001)
    resp = controlarm.simulate(loop, T, 1.0)
    q = resp.outputs[0]
    assert abs(1.0 - q[-1]) <= 1e-3
    assert q.max() <= 1.0 + 0.02 + 1e-9  # overshoot within 2 % over the whole 30 s
    settle = res.verified[0][0].settling_time
    assert np.all(np.abs(q[settle + 1e-9 <= T] - 1.0) <= 0.02 + 1e-9)


def tune_small(controller, **req):
    from controlarm.tune import tune

    return tune(small(controller, **req), bound=False)


def test_robust_tuning_raises_the_pass_rate_on_random_arms():
    from controlarm.tune import tune

    p = small("pd", overshoot=2.0, undershoot=2.0)
    nominal = tune(p, bound=False, monte_carlo=20, variation=0.2)
    robust = tune(p.robust(0.2), bound=False, monte_carlo=20, variation=0.2)
    assert robust.success, robust.message
    assert {c.scenario for c in robust.checks} == {"step", "step, heavy +20%", "step, light -20%"}
    # the same 20 fresh arms of the +-20 % box (the certificate's own seed, not the corners)
    assert robust.certificate.samples == nominal.certificate.samples == 20
    assert robust.certificate.fraction > nominal.certificate.fraction
    assert robust.certificate.fraction >= 0.95


def test_the_report_answers_pd_versus_pid():
    from controlarm.tune._report import comparison, render_results

    pd_res = tune_small("pd", steady_state_error=0.5)
    pid_res = tune_small("pid", steady_state_error=0.5)
    lines = comparison([pd_res, pid_res])
    assert lines[0].startswith("PD versus PID")
    assert any(line.startswith("  PID:") for line in lines)
    assert any("integral acts" in line for line in lines)
    assert "PD versus PID" in render_results([pd_res, pid_res])
    # a PID that is not at rest by the cap is named a PD with a drifting integrator
    eq = replace(pid_res.equilibria[0], converged_at=math.inf)
    drifting = replace(pid_res, equilibria=(eq,))
    assert any("does not act" in line for line in comparison([pd_res, drifting]))
    assert comparison([pd_res]) == []
