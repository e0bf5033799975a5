"""Verification and tuning on an arm with dry friction: at rest in the dead band."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.tune import tune
from controlarm.tune._verify import verify_all_time

from ._small import FAST, ONE, TWO, small

FC = 2.0  # Coulomb (= static) friction, N m


def dry(problem, arm, coulomb):
    return replace(problem, arm=arm.replace(coulomb=coulomb))


def test_a_pd_with_coulomb_friction_is_at_rest_where_the_exact_simulation_stops():
    # the smoothed loop's root is the frictionless kp e = g(q); the exact loop sticks as
    # soon as its velocity reaches zero with |kp e - g(q)| <= F_s, anywhere in that band
    kp, kd = 40.0, 4.0
    problem = dry(small("pd"), ONE, [FC])
    v = verify_all_time(problem, {"kp": [kp], "kd": [kd]})
    eq = v.equilibria[0]
    assert eq.ok, eq.message
    arm = controlarm.planar_arm(ONE)
    q, qd = eq.state
    assert qd == 0.0  # stuck: nothing free, reached exactly
    assert eq.eigenvalues == ()
    assert eq.time_constant == 0.0
    assert abs(kp * (1.0 - q) - arm.gravity([q])[0]) <= FC
    frictionless = verify_all_time(small("pd"), {"kp": [kp], "kd": [kd]}).equilibria[0]
    assert abs(frictionless.state[0] - q) > 1e-3  # not the smoothed root
    # the run really ends there, and the steady-state error is the rest point's
    m = v.metrics[0]
    assert m[0].final_value == q
    assert_allclose(eq.error, [1.0 - q])
    assert eq.converged_at <= eq.horizon


def test_a_joint_creeping_to_the_edge_of_the_band_is_at_rest_in_the_limit():
    # overdamped, the second joint slides up to |kp e - g| = F_s and its velocity decays
    # without reaching zero: the rest point is its sliding mode's equilibrium
    kp, kd = np.array([300.0, 60.0]), np.array([20.0, 30.0])
    problem = dry(small("pd"), TWO, [FC, 0.5])
    problem = replace(
        problem,
        scenarios=(controlarm.tune.Scenario(amplitude=(1.0, 1.0), initial=(0.0, 0.0)),),
    )
    v = verify_all_time(problem, {"kp": kp, "kd": kd})
    eq = v.equilibria[0]
    assert eq.ok, eq.message
    arm = controlarm.planar_arm(TWO)
    q = np.array(eq.state[:2])
    assert_allclose(eq.state[2:], 0.0, atol=1e-12)
    held = np.abs(kp * (1.0 - q) - arm.gravity(q))
    assert np.all(held <= np.array([FC, 0.5]) + 1e-8)
    assert len(eq.eigenvalues) == 2  # one joint still sliding: its q and qd are free
    assert all(z.real < 0 for z in eq.eigenvalues)
    assert 0 < eq.time_constant < math.inf


@pytest.mark.filterwarnings("ignore::controlarm.blocks._codegen.CodegenNotice")
def test_tuning_a_pd_on_an_arm_with_coulomb_friction_is_verified_exactly():
    problem = dry(small("pd", overshoot=2.0, undershoot=2.0, solver=FAST), ONE, [0.5])
    res = tune(problem, bound=False)
    eq = res.equilibria[0]
    assert eq.ok, eq.message
    assert res.success, res.message
    assert all(c.holds for c in res.checks)
