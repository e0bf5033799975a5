"""A PID tuned with ResidualOscillation on the hunting example's arm has no limit cycle, by
controlarm's verification and by a hand-written stick-slip simulation; the hunting gains
have one, by both.

The arm is Table 2's with docs/arm_real.rst's sticking elbow; the tuned structure is
``pid_quintic`` (benchmarks/residual_oscillation_tuning.py tunes it and prints the
figures). Tuning takes minutes, so the gains it returned are stored here (``TUNED``) and
checked as they are: the hand-written simulator (:class:`HandLoop` in the benchmark: the
arm from Newton's law for its point masses, the law typed out, the switchings located by
``solve_ivp``'s events on DOP853) knows nothing of controlarm.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

import controlarm
from controlarm.blocks import compile_system
from controlarm.simulation._stickslip import dry_layout
from controlarm.tune._equilibrium import mode_rest
from controlarm.tune._oscillation import ResidualOscillation
from controlarm.tune._requirement import CheckData
from controlarm.tune._verify import verify_all_time

from .._benchmarks import load_benchmark
from ._small import ONE, small

bench = load_benchmark("residual_oscillation_tuning")

TUNED = {
    "kp": (1204.364, 734.1676, 319.1461),
    "ki": (2612.495, 1679.497, 680.7602),
    "kd": (43.34292, 18.30975, 9.424222),
}
"""``python benchmarks/residual_oscillation_tuning.py``'s gains, to 7 digits: IPOPT's
Solve_Succeeded after 74 iterations, every requirement of the problem held by the tuner's
own all-time verification (274 s at a load of 12 on two cores, 2026-12-18)."""

STEP = 1.0  # unit steps on every joint
LIMIT = bench.LIMIT  # % of the step


def test_the_tuned_gains_leave_no_limit_cycle_by_the_hand_simulation_and_by_controlarm():
    # the hand-written stick-slip simulation, 60 s: at rest within the band, nothing left
    hand = bench.hand_figures(bench.hand_loop(TUNED), 60.0, tail=0.5)
    assert max(hand["residual (%)"]) < LIMIT  # over 30 s to 60 s
    assert max(hand["error at the end (%)"]) < 0.1  # the problem's error at rest
    assert max(hand["speed at the end (rad/s)"]) < 1e-6
    assert hand["switchings"] > 0  # the elbow did stick on the way
    # controlarm's all-time verification of the problem the gains were tuned on
    ours = bench.verification(bench.problem(), TUNED)
    assert ours["holds"], ours["failing"]
    assert max(ours["residual (%)"]) < LIMIT
    assert math.isfinite(ours["converged at (s)"])
    # both simulators see the same transient: each joint's overshoot, % of the step
    np.testing.assert_allclose(ours["overshoot (%)"], hand["overshoot (%)"], atol=1e-3)


def test_the_hunting_gains_hunt_by_both_simulators():
    # the docs' hunting gains in the tuned structure hunt with a period of about 2.2 s;
    # 8 s is enough to see it, by each simulator over the same last half
    horizon = 8.0
    hand = bench.hand_figures(bench.hand_loop(bench.HUNTING), horizon, tail=0.5)
    assert min(hand["residual (%)"]) > 3 * LIMIT
    prob = bench.problem()
    loop = controlarm.closed_loop(prob.arm, prob.controller_for(bench.HUNTING))
    t = hand["time"]
    u = prob.reference_for(prob.scenarios[0]).inputs_for(loop, t)
    resp = controlarm.simulate(loop, t, u, rtol=1e-9, atol=1e-11)
    late = t >= horizon / 2
    half = 0.5 * np.ptp(resp.outputs[:3, late], axis=1)  # the hand figure's measure
    np.testing.assert_allclose(100 * half / STEP, hand["residual (%)"], rtol=0.01)
    # and the requirement's exact check charges it on controlarm's run
    data = CheckData(controlarm.step_metrics(resp, reference=STEP), resp)
    req = ResidualOscillation(LIMIT)
    assert all(got > limit for _, got, limit in req.checks(data, 3))


STICKY = replace(ONE, coulomb=(0.5,), static=(1.0,), stribeck_velocity=(0.01,))
CREEPS = {"kp": [200.0], "ki": [50.0], "kd": [20.0]}  # sticks short, then creeps to rest


def test_a_joint_stuck_short_at_the_end_of_the_window_is_run_on_to_its_rest():
    # the 2 s window ends with the joint stuck short of its set point while the integrator
    # winds up: not yet at rest (no rest point in that mode), but it comes to rest later
    problem = replace(small("pid", extra=(ResidualOscillation(LIMIT),)), arm=STICKY)
    v = verify_all_time(problem, CREEPS)
    assert all(c.holds for c in v.checks), [c for c in v.checks if not c.holds]
    assert v.equilibria[0].converged_at > 2.0
    # the hand-written simulation: stuck at the window's end, at rest within the
    # verification's tolerance (1e-4 of the step) by 25 s
    hand = bench.HandLoop(
        masses=(1.0,), lengths=(0.5,), inertias=(0.05,), coulomb=(0.5,), static=(1.0,),
        stribeck_velocity=0.01, kp=(200.0,), ki=(50.0,), kd=(20.0,), target=(1.0,),
        tau_max=20.0,
    )  # fmt: skip
    t = np.array([0.0, 2.0, 25.0])
    states, _ = hand.simulate(t)
    assert states[1, 1] == 0.0
    assert 1e-4 < 1.0 - states[0, 1] < 0.02
    assert abs(1.0 - states[0, 2]) < 1e-4
    assert abs(v.equilibria[0].state[0] - states[0, 2]) < 1e-4


def test_at_a_rest_with_the_joint_stuck_its_integrator_is_no_eigenvalue():
    # stuck at the set point with the integrator holding gravity: a rest point, and the
    # integrator's direction (held error, its torque taken up by the friction) is none of
    # the motion's, so the rest has no eigenvalue of zero
    loop = controlarm.closed_loop(controlarm.planar_arm(STICKY), controlarm.pid(n=1, **CREEPS))
    block = compile_system(loop)
    p = block.param_vector(None)
    gravity = controlarm.planar_arm(STICKY).gravity([1.0])[0]
    x = np.array([1.0, 0.0, gravity / 50.0 + 0.3 / 50.0])  # holds 0.3 N m of the 1.0
    rest, eig = mode_rest(block, dry_layout(loop, block, p), np.array([1.0]), p, x)
    assert rest is not None
    np.testing.assert_array_equal(rest, x)
    assert eig.size == 0
