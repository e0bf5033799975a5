"""Joint limits: hard stops in simulation (penetration, restitution, no energy made), checks."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import controlarm
from controlarm import ArmParams
from controlarm.arm import sample_urdf, urdf_arm
from controlarm.arm._limits import (
    STOP_FREQUENCY,
    limit_violations,
    stop_parameters,
    stop_torque,
)
from controlarm.blocks import compile_system

RTOL, ATOL = 1e-10, 1e-12
FLAT = {"masses": [1.0], "lengths": [0.5], "inertias": [0.05], "gravity": 0.0}
I_FLAT = 1.0 * 0.5**2 + 0.05  # the joint's inertia
OMEGA = 2 * math.pi * STOP_FREQUENCY


def test_default_stop_is_critically_damped_at_the_stated_frequency():
    arm = controlarm.planar_arm(ArmParams(**FLAT, q_max=1.0))
    k, c = stop_parameters(arm)
    assert_allclose(k, [I_FLAT * OMEGA**2])
    assert_allclose(c, [2 * I_FLAT * OMEGA])
    # stated values win; the rotor's reflected inertia counts in the default
    own = controlarm.planar_arm(ArmParams(**FLAT, q_max=1.0, stop_stiffness=5e3, stop_damping=1))
    assert_allclose(np.ravel(stop_parameters(own)), [5e3, 1.0])
    geared = controlarm.planar_arm(ArmParams(**FLAT, q_max=1.0, rotor_inertia=1e-4, gear_ratio=50))
    assert_allclose(stop_parameters(geared)[0], [(I_FLAT + 0.25) * OMEGA**2])


def test_held_against_the_stop_it_penetrates_torque_over_stiffness():
    tau = 20.0
    arm = controlarm.planar_arm(ArmParams(**FLAT, q_max=1.0))
    k = stop_parameters(arm)[0][0]
    t = np.linspace(0, 0.1, 1001)
    resp = controlarm.simulate(arm, t, tau, [1.0, 0.0], rtol=RTOL, atol=ATOL, joint_limits="stop")
    pen = resp.states[0] - 1.0
    assert pen.max() <= tau / k * (1 + 1e-6)  # critically damped: no overshoot
    assert pen[-1] == pytest.approx(tau / k, rel=1e-6)


@pytest.mark.parametrize(("damping", "restitution"), [(None, math.exp(-2)), (0.0, 1.0)])
def test_a_link_bounces_off_its_stop_with_the_stated_restitution(damping, restitution):
    v0 = 2.0
    arm = controlarm.planar_arm(ArmParams(**FLAT, q_max=1.0, stop_damping=damping))
    k = stop_parameters(arm)[0][0]
    omega = math.sqrt(k / I_FLAT)
    t = np.linspace(0, 0.1, 2001)
    resp = controlarm.simulate(arm, t, 0.0, [0.9, v0], rtol=RTOL, atol=ATOL, joint_limits="stop")
    q, qd = resp.states
    assert qd[-1] == pytest.approx(-restitution * v0, rel=1e-6)
    # the deepest penetration: v0 / (omega e) critically damped, v0 / omega undamped
    deepest = v0 / omega / (math.e if damping is None else 1.0)
    assert q.max() - 1.0 == pytest.approx(deepest, rel=1e-4)  # sampled every 50 us
    assert q.max() - 1.0 <= deepest * (1 + 1e-6)
    # no energy is made: kinetic after <= before (equal for the elastic stop)
    assert 0.5 * I_FLAT * qd[-1] ** 2 <= 0.5 * I_FLAT * v0**2 * (1 + 1e-8)


def test_the_stops_make_no_energy_on_a_three_link_arm():
    p = ArmParams.paper().replace(q_min=[-2.0, -1.0, -0.5], q_max=[0.5, 1.0, 0.5])
    arm = controlarm.planar_arm(p)
    k, _ = stop_parameters(arm)
    t = np.linspace(0, 1.0, 2001)
    resp = controlarm.simulate(arm, t, 0.0, [0.4, 0.0, 0.0, 0, 0, 0], joint_limits="stop")
    q, qd = resp.states[:3].T, resp.states[3:].T
    assert limit_violations(arm, resp).position.max() > 1e-4  # it hit its stops
    over = np.maximum(q - arm.upper, 0) + np.maximum(arm.lower - q, 0)
    stored = 0.5 * (k * over**2).sum(axis=1)  # the springs' energy, at most what they hold
    total = arm.energy(q, qd) + stored
    assert np.all(np.diff(total) <= 1e-6 * abs(total[0]) + 1e-6)
    assert arm.energy(q[-1], qd[-1]) < arm.energy(q[0], qd[0])


def test_stops_off_by_default_and_arms_without_limits_unchanged():
    arm = controlarm.planar_arm(ArmParams(**FLAT, q_max=1.0))
    t = np.linspace(0, 0.5, 51)
    free = controlarm.simulate(arm, t, 0.0, [0.9, 2.0])
    assert_allclose(free.states[0], 0.9 + 2.0 * t, rtol=1e-9)  # falls through its limit
    paper = controlarm.planar_arm()
    block = compile_system(paper)
    from controlarm.arm._limits import stopped_block

    assert stopped_block(paper, block) is block  # no limits: the very same block
    loop = controlarm.closed_loop(paper, controlarm.pid(**controlarm.PAPER_GAINS["pid"]))
    a = controlarm.simulate(loop, t, 1.0)
    b = controlarm.simulate(loop, t, 1.0, joint_limits="stop")
    assert_array_equal(a.outputs, b.outputs)
    with pytest.raises(ValueError, match=r"joint_limits must be one of .*'hard'"):
        controlarm.simulate(arm, t, joint_limits="hard")
    sampled = controlarm.closed_loop(arm, controlarm.pd(kp=[20.0], kd=[3.0], dt=0.01))
    with pytest.raises(NotImplementedError, match=r"joint stops .* sampled loop"):
        controlarm.simulate(sampled, t, 0.5, joint_limits="stop")


def test_stop_in_a_closed_loop_and_with_stick_slip():
    # a PD asked for 1.5 rad on a joint stopped at 1 rad: it rests at the stop, pressed in
    p = ArmParams(**FLAT, q_max=1.0, coulomb=0.2)
    arm = controlarm.planar_arm(p)
    loop = controlarm.closed_loop(arm, controlarm.pd(kp=[20.0], kd=[3.0]))
    t = np.linspace(0, 3, 301)
    resp = controlarm.simulate(loop, t, 1.5, joint_limits="stop")
    k = stop_parameters(arm)[0][0]
    q, qd = resp.outputs[0], resp.outputs[1]
    assert q[-1] == pytest.approx(1.0 + 20.0 * 0.5 / k, rel=1e-3)  # kp e / k, e = 0.5
    impact = np.abs(qd).max()  # at most: v / (omega e) deep, plus the holding torque's
    assert limit_violations(arm, resp).position[0] <= impact / (OMEGA * math.e) + 10.0 / k


def test_smooth_stop_is_close_to_the_exact_one():
    q, qd = ca.SX.sym("q"), ca.SX.sym("qd")
    k, c = 1e4, 50.0
    fns = [
        ca.Function("s", [q, qd], [stop_torque(q, qd, [-1.0], [1.0], [k], [c], smooth=s)])
        for s in (0.0, 1e-5)
    ]
    for qv, qdv in ((0.5, 1.0), (1.01, 0.3), (1.01, -1.0), (-1.02, 0.1), (-1.001, 3.0)):
        exact, smooth = (float(f(qv, qdv)) for f in fns)
        assert smooth == pytest.approx(exact, abs=1.01 * k * 1e-5)  # within k s
    assert float(fns[0](1.01, 0.3)) == pytest.approx(-(k * 0.01 + c * 0.3))
    assert float(fns[0](1.01, -10.0)) == 0.0  # clamped: the stop never pulls
    assert float(fns[1](0.99, 5.0)) == 0.0  # the smooth form is zero inside the range


def test_limit_violations_of_a_urdf_arm():
    arm = urdf_arm(sample_urdf("arm6"), q_min=-0.2, q_max=0.2)
    assert_allclose(arm.upper, 0.2)
    t = np.linspace(0, 0.5, 51)
    resp = controlarm.simulate(arm, t, 0.0, np.r_[np.zeros(6), 0.3 * np.ones(6)])
    found = limit_violations(arm, resp)
    q = resp.states[:6]
    assert_allclose(found.position, np.max(np.abs(q) - 0.2, axis=1).clip(0))
    assert not found.ok
    vlim = arm.velocity_limit
    qd = np.abs(resp.states[6:])
    assert_allclose(found.velocity, np.max(qd - vlim[:, None], axis=1).clip(0))
    inside = limit_violations(urdf_arm(sample_urdf("arm6")), resp)
    assert_allclose(inside.position, 0.0)
    assert np.all(np.isnan(inside.position_time))


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {"q_min": 1.0, "q_max": 0.0},
            r"q_min\[0\] \(joint 1\) must be <= q_max\[0\] = 0.0, got 1",
        ),
        ({"q_max": math.nan}, r"q_max\[0\] \(joint 1\) must be a number, got nan"),
        ({"qd_max": 0.0}, r"qd_max\[0\].*positive.*got 0"),
        ({"stop_stiffness": -1.0}, r"stop_stiffness\[0\].*positive.*-1"),
        ({"stop_damping": math.inf}, r"stop_damping\[0\].*finite.*inf"),
    ],
)
def test_bad_limits_name_the_parameter_and_the_value(changes, match):
    with pytest.raises(ValueError, match=match):
        ArmParams(**FLAT, **changes)
