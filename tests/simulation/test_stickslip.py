"""Exact stick-slip simulation: analytic sticking and slipping, energy, limits, dispatch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import cumulative_trapezoid

import controlarm
from controlarm import ArmParams

G = 9.81
PENDULUM = {"masses": [1.0], "lengths": [0.5], "inertias": [0.05]}
FS = 1.0  # the issue's static friction, N m


def pendulum(**friction):
    return controlarm.planar_arm(ArmParams(**PENDULUM, **friction))


def test_the_issues_pendulum_swings_and_sticks_where_gravity_no_longer_overcomes_it():
    # q is measured from the horizontal: q = 0 is the arm held out level, where gravity's
    # torque m g l cos(q) = 4.9 N m is far above the static friction; it hangs at -pi/2
    arm = pendulum(coulomb=[0.8], static=[FS])
    t = np.linspace(0.0, 10.0, 1001)
    resp = controlarm.simulate(arm, t, 0.0, initial_state=[0.0, 0.0])
    q, qd = resp.states
    assert q.min() < -math.pi / 2 - 0.5  # it swings through the bottom
    stuck = np.flatnonzero(qd != 0)[-1] + 1  # from here on exactly at rest
    assert t[stuck] < 5.0
    assert np.all(q[stuck:] == q[-1])
    assert np.all(qd[stuck:] == 0.0)
    # it sticks where the gravity torque is within the static friction
    assert abs(1.0 * G * 0.5 * math.cos(q[-1])) <= FS
    assert_array_equal(resp.outputs, resp.states)
    # the smooth form never sticks: it creeps on
    smooth = controlarm.simulate(arm, t, 0.0, initial_state=[0.0, 0.0], friction="smooth")
    assert smooth.states[1, -1] != 0.0
    assert abs(smooth.states[0, -1] - q[-1]) > 1e-3


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_pendulum_at_rest_holds_exactly_up_to_the_analytic_angle(side):
    # held at rest at q, the joint stays iff |m g l cos(q)| <= F_s
    arm = pendulum(coulomb=[0.8], static=[FS])
    edge = -math.pi / 2 + side * math.asin(FS / (G * 0.5))  # |cos q| = F_s / (m g l)
    t = np.linspace(0.0, 1.0, 11)
    inside = edge - side * 1e-6
    held = controlarm.simulate(arm, t, 0.0, initial_state=[inside, 0.0])
    assert np.all(held.states[0] == inside)
    assert np.all(held.states[1] == 0.0)
    outside = edge + side * 1e-6
    slips = controlarm.simulate(arm, t, 0.0, initial_state=[outside, 0.0])
    # it breaks away at once, and (the gravity torque falling below F_s as it moves
    # towards the bottom) comes to rest again a little further
    bottom = -math.pi / 2
    assert slips.states[1, 1] != 0.0
    assert abs(slips.states[0, -1] - bottom) < abs(outside - bottom)


def test_breakaway_under_a_ramp_torque_at_the_analytic_instant():
    # at rest without gravity, tau = k t breaks away at t* = F_s / k; then (static =
    # coulomb, no viscous friction) qd = k (t - t*)^2 / (2 I), I = m l^2 + J
    arm = controlarm.planar_arm(ArmParams(**PENDULUM, coulomb=[FS], gravity=0.0))
    k, inertia = 2.2, 1.0 * 0.5**2 + 0.05
    t = np.linspace(0.0, 1.0, 1001)
    resp = controlarm.simulate(arm, t, k * t, initial_state=[-math.pi / 2, 0.0])
    qd = resp.states[1]
    moving = np.flatnonzero(qd != 0.0)
    t_star = FS / k
    assert t[moving[0] - 1] <= t_star < t[moving[0]]
    later = moving[:300]
    assert_allclose(t[later] - np.sqrt(2 * inertia * qd[later] / k), t_star, atol=1e-9)


def _slope(alpha: float, mass: float, friction: float) -> bytes:
    axis = f"{math.cos(alpha)} 0 {-math.sin(alpha)}"  # downhill, gravity along -z
    return f"""<robot name="slope"><link name="world"/>
<link name="block"><inertial><mass value="{mass}"/>
<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<joint name="slide" type="prismatic"><parent link="world"/><child link="block"/>
<axis xyz="{axis}"/><limit lower="-10" upper="10" effort="100" velocity="10"/>
<dynamics damping="0" friction="{friction}"/></joint></robot>""".encode()


def test_a_block_on_a_slope_sticks_slides_and_stops_as_the_textbook_says():
    pytest.importorskip("yourdfpy")
    from controlarm.arm import urdf_arm

    m, fc = 2.0, 3.0
    t = np.linspace(0.0, 2.0, 201)
    # steep (m g sin 20 deg = 6.7 N > 3 N): slides from rest with a = g sin - F_c / m
    steep = urdf_arm(_slope(math.radians(20), m, fc), coulomb="urdf")
    a = G * math.sin(math.radians(20)) - fc / m
    slid = controlarm.simulate(steep, t, 0.0, initial_state=[0.0, 0.0])
    assert_allclose(slid.states[0], 0.5 * a * t**2, atol=1e-9)
    # critical angle: sin(alpha*) = F_s / (m g); just below it the block stays put
    critical = math.asin(fc / (m * G))
    below = urdf_arm(_slope(critical - 1e-6, m, fc), coulomb="urdf")
    assert np.all(controlarm.simulate(below, t, 0.0, initial_state=[0.0, 0.0]).states == 0.0)
    above = urdf_arm(_slope(critical + 1e-6, m, fc), coulomb="urdf")
    assert controlarm.simulate(above, t, 0.0, initial_state=[0.0, 0.0]).states[0, -1] > 0
    # gentle (5 deg): pushed at 1 m/s it decelerates, stops at v0^2 / (2 |a|) and stays
    gentle = urdf_arm(_slope(math.radians(5), m, fc), coulomb="urdf")
    a = G * math.sin(math.radians(5)) - fc / m
    stopped = controlarm.simulate(gentle, t, 0.0, initial_state=[0.0, 1.0])
    t_stop = 1.0 / -a
    assert_allclose(stopped.states[0, -1], 1.0 / (2 * -a), atol=1e-9)
    assert np.all(stopped.states[1, t > t_stop + 1e-9] == 0.0)
    before = t < t_stop
    assert_allclose(stopped.states[1, before], 1.0 + a * t[before], atol=1e-9)


def test_energy_dissipated_equals_the_friction_work():
    # viscous, Coulomb and Stribeck friction; a swinging two-link arm sticks and slips
    p = ArmParams(
        masses=[1.0, 0.5],
        lengths=[0.5, 0.4],
        inertias=[0.05, 0.02],
        friction=[0.05, 0.02],
        coulomb=[0.6, 0.3],
        static=[0.9, 0.4],
        stribeck_velocity=0.2,
    )
    arm = controlarm.planar_arm(p)
    t = np.linspace(0.0, 4.0, 40001)
    resp = controlarm.simulate(arm, t, 0.0, initial_state=[0.3, -0.5, 0.0, 0.0])
    q, qd = resp.states[:2].T, resp.states[2:].T
    energy = arm.energy(q, qd)
    power = np.sum(arm.friction_torque(qd, form="exact") * qd, axis=1)  # >= 0
    work = cumulative_trapezoid(power, t, initial=0.0)
    assert energy[0] - energy[-1] > 1.0  # most of the energy is gone
    assert_allclose(energy[0] - energy, work, atol=2e-6 * (energy[0] - energy[-1]))
    assert np.any(qd[:, 1] == 0.0)
    assert np.any(qd[:, 0] == 0.0)


def test_a_stuck_joint_makes_two_links_one_rigid_link():
    # joint 2 never breaks away: the arm swings as one link with the same mass moments
    m1, m2, L1, L2, J1, J2 = 1.0, 0.5, 0.5, 0.4, 0.2, 0.1
    two = controlarm.planar_arm(
        ArmParams(masses=[m1, m2], lengths=[L1, L2], inertias=[J1, J2], coulomb=[0.0, 1e3])
    )
    L = L1 + L2
    m = (m1 * L1 + m2 * L) / L
    J = J1 + J2 - m1 * L1 * L2  # m L^2 + J = m1 L1^2 + m2 L^2 + J1 + J2
    one = controlarm.planar_arm(ArmParams(masses=[m], lengths=[L], inertias=[J]))
    t = np.linspace(0.0, 2.0, 201)
    tol = {"rtol": 1e-11, "atol": 1e-12}
    locked = controlarm.simulate(two, t, 0.0, initial_state=[0.4, 0.0, 0.0, 0.0], **tol)
    rigid = controlarm.simulate(one, t, 0.0, initial_state=[0.4, 0.0], codegen=False, **tol)
    assert np.all(locked.states[1] == 0.0)
    assert np.all(locked.states[3] == 0.0)
    assert_allclose(locked.states[0], rigid.states[0], atol=1e-9)


def test_a_stuck_shoulder_leaves_the_other_links_a_two_link_arm():
    # joint 1 held level by its friction: links 2 and 3 swing as a two-link arm
    p = ArmParams.paper().replace(coulomb=[1e3, 0.0, 0.0])
    three = controlarm.planar_arm(p)
    two = controlarm.planar_arm(
        ArmParams(masses=[1.0, 1.0], lengths=[0.5, 0.5], inertias=[0.5, 0.5])
    )
    t = np.linspace(0.0, 2.0, 201)
    tol = {"rtol": 1e-11, "atol": 1e-12}
    held = controlarm.simulate(three, t, 0.0, initial_state=[0.0, 0.3, -0.2, 0, 0, 0], **tol)
    free = controlarm.simulate(two, t, 0.0, initial_state=[0.3, -0.2, 0, 0], codegen=False, **tol)
    assert np.all(held.states[0] == 0.0)
    assert np.all(held.states[3] == 0.0)
    assert_allclose(held.states[[1, 2, 4, 5]], free.states, atol=1e-8)


def test_three_coupled_joints_break_away_together_and_stop_in_the_dead_band():
    # a unit step on every joint under gravity compensation: at t = 0 all three joints
    # must slide, in the directions of their coupled accelerations (not of their own
    # torques); at rest the holding torque is the PD's, kp e, so they stop at |e| <= F_s/kp
    arm = controlarm.planar_arm(ArmParams.paper().replace(coulomb=0.5, static=0.7))
    loop = controlarm.closed_loop(
        arm, controlarm.gravity_compensation(arm, controlarm.pd([200.0] * 3, [20.0] * 3))
    )
    t = np.linspace(0.0, 3.5, 351)
    resp = controlarm.simulate(loop, t, 1.0)
    q, qd = resp.outputs[:3], resp.outputs[3:6]
    assert np.all(qd[:, 1] != 0.0)  # all three moving after the first step
    assert np.all(qd[:, -10:] == 0.0)
    assert np.all(np.abs(200.0 * (1.0 - q[:, -1])) <= 0.7)


def test_the_smooth_form_converges_to_the_exact_one():
    arm = pendulum(coulomb=[0.8], static=[FS])
    t = np.linspace(0.0, 3.0, 301)
    exact = controlarm.simulate(arm, t, 0.0, initial_state=[0.0, 0.0]).states[0]
    errors = []
    for eps in (1e-2, 1e-3, 1e-4):
        smooth = controlarm.simulate(
            arm, t, 0.0, initial_state=[0.0, 0.0], friction="smooth", codegen=False,
            params={"arm.smoothing_velocity": eps},
        )  # fmt: skip
        errors.append(np.max(np.abs(smooth.states[0] - exact)))
    # first order in eps: 1.6e-3, 1.6e-4, 1.6e-5 rad
    assert errors[1] < errors[0] / 5
    assert errors[2] < errors[1] / 5
    assert errors[2] < 3e-5


def test_without_dry_friction_simulate_is_unchanged():
    t = np.linspace(0.0, 1.0, 51)
    viscous = pendulum(friction=[0.1])
    exact = controlarm.simulate(viscous, t, 0.0, initial_state=[0.0, 0.0], codegen=False)
    smooth = controlarm.simulate(
        viscous, t, 0.0, initial_state=[0.0, 0.0], codegen=False, friction="smooth"
    )
    assert_array_equal(exact.states, smooth.states)
    # dry friction overridden to zero: the ordinary compiled simulation of the same physics
    dry = pendulum(friction=[0.1], coulomb=[0.8])
    zero = controlarm.simulate(
        dry, t, 0.0, initial_state=[0.0, 0.0], codegen=False,
        params={"arm.coulomb": 0.0, "arm.static": 0.0},
    )  # fmt: skip
    assert_allclose(zero.states, exact.states, rtol=0, atol=1e-12)


def test_a_continuous_closed_loop_with_friction_and_the_limits_of_exact_friction():
    arm = pendulum(coulomb=[0.8], static=[FS])
    ctrl = controlarm.pd([20.0], [2.0])
    loop = controlarm.closed_loop(arm, ctrl)
    t = np.linspace(0.0, 3.0, 301)
    resp = controlarm.simulate(loop, t, 0.0, initial_state=[-1.2, 0.0])
    q, qd = resp.outputs[0], resp.outputs[1]
    # the PD with gravity pulls towards 0 and stops short: held by friction where the
    # PD torque minus gravity is within the static level
    assert np.all(qd[-20:] == 0.0)
    tau = resp.outputs[2, -1]
    assert abs(tau - 1.0 * G * 0.5 * math.cos(q[-1])) <= FS + 1e-9
    with pytest.raises(ValueError, match="method='rk4' is not available"):
        controlarm.simulate(loop, t, 0.0, method="rk4")
    with pytest.raises(ValueError, match="friction must be one of"):
        controlarm.simulate(loop, t, 0.0, friction="tanh")
    with pytest.raises(ValueError, match=r"arm.static\[0\].*>= arm.coulomb\[0\] = 0.8.*got 0.5"):
        controlarm.simulate(loop, t, 0.0, params={"arm.static": 0.5})
    sampled = controlarm.closed_loop(arm, controlarm.pd([20.0], [2.0], dt=0.01))
    with pytest.raises(NotImplementedError, match="friction='smooth'"):
        controlarm.simulate(sampled, t, 0.0)
    smooth = controlarm.simulate(sampled, t, 0.0, friction="smooth", codegen=False)
    assert smooth.outputs.shape[1] == t.size


def test_a_joint_stuck_while_others_switch_stays_stuck_exactly():
    # the tuner's PD on the paper's arm with Coulomb friction (the gains of its second
    # IPOPT solve): joint 0 sticks at 0.85 s, joint 2 comes to rest at 12.9 s while joint 1
    # creeps on. LSODA's interpolant gave the stuck joint a velocity of 5e-27 there, which
    # released it as sliding forwards against its holding torque, and its velocity event
    # (4.9e-27 at the start of the next integration, through zero at once) made solve_ivp's
    # root bracketing fail ("f(a) and f(b) must have different signs")
    kp = [3000.0002317322824, 463.8651740623022, 321.2878690836624]
    kd = [284.5731765163914, 406.16701368568994, 208.80472245472575]
    arm = controlarm.planar_arm(ArmParams.paper().replace(coulomb=2.0))
    loop = controlarm.closed_loop(arm, controlarm.pd(kp, kd, tau_max=100.0))
    t = np.linspace(0.0, 14.753009592799698, 1476)
    resp = controlarm.simulate(loop, t, 1.0)
    q, qd = resp.states[:3], resp.states[3:]
    late = t > 0.9
    assert np.all(qd[0, late] == 0.0)  # stuck exactly, through the other joints' events
    assert np.all(q[0, late] == q[0, -1])
    assert np.all(qd[2, t > 13.0] == 0.0)
    assert np.all(qd[1] >= 0.0)  # creeping up to the dead band's edge, never back
    # at rest in the dead band: the PD's torque minus gravity within the static friction
    assert np.all(np.abs(resp.outputs[6:, -1] - arm.gravity(q[:, -1])) <= 2.0 + 1e-6)


def test_an_event_within_the_interpolants_error_of_zero_is_located_at_the_steps_start():
    # solve_ivp brackets the root on the interpolant; at a step's start the interpolant is
    # not the accepted state, and an event function that is +1e-20 there by the accepted
    # state and -1e-18 by the interpolant has no bracket: located at the start instead
    from controlarm.simulation._stickslip import _locate

    def interp(s):
        return np.array([-1e-18 - (s - 1.0)])

    def event(s, y):
        return float(y[0])

    assert _locate([event], np.array([0]), interp, 1.0, 1.1) == (0, 1.0)
    # bracketed: Brent's root; not yet past zero on the interpolant at the end: the end
    assert _locate([event], np.array([0]), lambda s: np.array([0.05 - (s - 1.0)]), 1.0, 1.1)[
        1
    ] == pytest.approx(1.05, abs=1e-14)
    assert _locate([event], np.array([0]), lambda s: np.array([1.0]), 1.0, 1.1) == (0, 1.1)


def test_breakaway_exactly_where_the_inputs_slope_changes():
    # tau = k t reaches F_s at t* = F_s / k, an output time where the slope doubles: the
    # breakaway event falls on the end of an integration interval, and the next one
    # starts (and ends) there; then qd = k (t - t*)^2 / I (static = coulomb, no gravity)
    arm = controlarm.planar_arm(ArmParams(**PENDULUM, coulomb=[FS], gravity=0.0))
    k, inertia = 2.0, 1.0 * 0.5**2 + 0.05
    t = np.linspace(0.0, 1.0, 101)
    t_star = FS / k
    tau = np.where(t <= t_star, k * t, FS + 2 * k * (t - t_star))
    resp = controlarm.simulate(arm, t, tau, initial_state=[-math.pi / 2, 0.0])
    qd = resp.states[1]
    assert np.all(qd[t <= t_star] == 0.0)
    after = t > t_star
    assert_allclose(qd[after], k * (t[after] - t_star) ** 2 / inertia, rtol=1e-7, atol=1e-9)


def _exact(sys, t, inputs, x0, rtol=1e-8, atol=1e-10):
    """The states and the number of events of the exact stick-slip simulation."""
    from controlarm.blocks import compile_system
    from controlarm.simulation._stickslip import dry_layout, simulate_stickslip

    block = compile_system(sys)
    p = block.param_vector(None)
    U = np.broadcast_to(np.asarray(inputs, float), (block.ninputs, t.size))
    x0 = np.asarray(x0, float)
    opts = {"rtol": rtol, "atol": atol, "max_steps": 10000}
    X, _, events = simulate_stickslip(block, dry_layout(sys, block, p), t, U, x0, p, **opts)
    return X, events


def test_a_frictionless_joint_beside_a_dry_one_always_slides_and_has_no_events():
    # joint 2 locked by its friction, joint 1 frictionless swings to and fro: its velocity
    # crosses zero at every reversal (counted on the rigid one-link arm), and none of these
    # is an event; the motion is the rigid link's
    two = controlarm.planar_arm(
        ArmParams(masses=[1.0, 0.5], lengths=[0.5, 0.4], inertias=[0.2, 0.1], coulomb=[0.0, 1e3])
    )
    t = np.linspace(0.0, 4.0, 401)
    x0 = [0.4, 0.0, 0.0, 0.0]
    resp = controlarm.simulate(two, t, 0.0, initial_state=x0)
    qd = resp.states[2]
    assert np.count_nonzero(np.diff(np.sign(qd[1:])) != 0) >= 2  # it reverses
    assert _exact(two, t, 0.0, x0)[1] == 0
    assert np.all(resp.states[3] == 0.0)


def test_a_sticking_elbow_has_the_held_out_simulators_events_and_no_others():
    # the paper's arm, only the elbow with dry friction, the hunting PID of the worked
    # example: every event of ours is a switching of the elbow that the held-out
    # simulator (which gives the frictionless joints no events) finds too
    from .test_stickslip_held_out import held_out

    elbow = {"coulomb": (0.0, 1.0, 0.0), "static": (0.0, 2.0, 0.0), "stribeck_velocity": 0.01}
    gains = {"kp": (90.0, 100.0, 75.0), "ki": (300.0, 600.0, 300.0), "kd": (90.0, 15.0, 15.0)}
    params = ArmParams.paper().replace(**elbow)
    loop = controlarm.closed_loop(controlarm.planar_arm(params), controlarm.pid(**gains))
    t = np.linspace(0.0, 8.0, 801)
    sim = held_out(params, tuple(gains.values()), [1.0, 1.0, 1.0])
    ref, log = sim.simulate(t, np.zeros(9), rtol=1e-10, atol=1e-12)
    assert {j for _, j, _ in log} == {1}
    assert len(log) >= 10  # it sticks and slips again and again
    # (at rtol 1e-9 both before and after the change, the sharp Stribeck reversal at
    # 0.55 s costs 6e-6 rad; at 1e-8 4e-8 rad, at 1e-11 7e-11 rad)
    X, events = _exact(loop, t, 1.0, np.zeros(9), rtol=1e-11, atol=1e-13)
    assert events == len(log)
    assert np.max(np.abs(X[:3] - ref[:3])) < 1e-9


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("stribeck", [False, True])
def test_a_holding_torque_of_exactly_the_static_level_sticks_and_a_ramp_above_it_slips(
    side, stribeck
):
    # at rest without gravity, tau = +-F_s: |lambda| == F_s exactly, the ambiguous case
    # ("the joints' modes do not resolve" before): it sticks (|lambda| <= F_s (1 + tol));
    # from t1 on tau = +-(F_s + k (t - t1)) breaks it away at t1, in the direction of the
    # torque. Sliding, I qdd = tau - level(qd) sign, F_c <= level <= F_s: k (t - t1)^2 / 2I
    # <= |qd| <= that + (F_s - F_c)(t - t1) / I, equal for static = coulomb
    from controlarm.simulation._stickslip import HOLD_TOLERANCE

    fc = 0.8 if stribeck else FS
    friction = {"coulomb": [fc], "static": [FS], "stribeck_velocity": [0.01]}
    arm = controlarm.planar_arm(ArmParams(**PENDULUM, **friction, gravity=0.0))
    k, inertia, t1 = 2.0, 1.0 * 0.5**2 + 0.05, 0.5
    t = np.linspace(0.0, 1.0, 101)
    held = controlarm.simulate(arm, t, side * FS, initial_state=[0.0, 0.0])
    assert np.all(held.states == 0.0)
    tau = side * np.where(t <= t1, FS, FS + k * (t - t1))
    resp = controlarm.simulate(arm, t, tau, initial_state=[0.0, 0.0])
    qd = side * resp.states[1]
    assert np.all(qd[t <= t1] == 0.0)
    after = t > t1
    s = t[after] - t1 - HOLD_TOLERANCE * FS / k  # from the breakaway
    lower = k * s**2 / (2 * inertia)
    assert np.all(qd[after] >= lower * (1 - 1e-7) - 1e-9)
    assert np.all(qd[after] <= lower + (FS - fc) * s / inertia + 1e-9)
    if not stribeck:
        assert_allclose(qd[after], lower, rtol=1e-7, atol=1e-9)
