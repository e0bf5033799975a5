"""Controllers that output motor current, and the motor drive (controlarm.controllers._current).

References: the current ``tau / (N K_t)`` by hand from the controller's torque;
the torque-output loop (the current loop with an ideal motor must be it to
rounding); a hand-written one-link pendulum with the torque-speed line
integrated by scipy's ``solve_ivp``.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import controlarm
from controlarm.controllers._current import current_output, motor_drive

N2, KT2 = np.array([50.0, 30.0]), np.array([0.1, 0.05])


def _arm(**motor):
    p = controlarm.ArmParams(
        masses=[1.0, 0.8],
        lengths=[0.5, 0.4],
        inertias=[0.05, 0.03],
        gear_ratio=N2,
        torque_constant=KT2,
        **motor,
    )
    return controlarm.planar_arm(p)


def _loop(ctrl, drive, arm, n):
    """controller -> drive -> arm, wired by name with control.interconnect."""
    names = ("q", "qd", "tau", "current")
    return ct.interconnect(
        [arm, ctrl, drive],  # the states in closed_loop's order: the arm's first
        inplist=[f"q_ref[{i}]" for i in range(n)],
        inputs=[f"q_ref[{i}]" for i in range(n)],
        outlist=[f"{s}[{i}]" for s in names for i in range(n)],
        outputs=[f"{s}[{i}]" for s in names for i in range(n)],
        name="current_loop",
    )


CONTROLLERS = {
    "pd": lambda arm: controlarm.pd([20.0, 10.0], [5.0, 3.0], tau_max=[30.0, 20.0]),
    "pid": lambda arm: controlarm.pid([40.0, 20.0], [10.0, 5.0], [6.0, 3.0]),
    "fuzzy_pd": lambda arm: controlarm.fuzzy_pd([20.0, 10.0], [2.0, 1.0], ku=[20.0, 10.0]),
    "gravity_pd": lambda arm: controlarm.gravity_compensation(arm, controlarm.pd(20.0, 5.0, n=2)),
    "computed_torque": lambda arm: controlarm.computed_torque(arm, [100.0, 100.0], [20.0, 20.0]),
}


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_current_is_the_torque_over_gear_and_torque_constant(kind):
    arm = _arm(rotor_inertia=[1e-5, 2e-5])
    ctrl = CONTROLLERS[kind](arm)
    ci = current_output(ctrl, arm)
    assert ci.output_labels == ["current[0]", "current[1]"]
    assert ci.input_labels == ctrl.input_labels
    assert ci.state_labels == ctrl.state_labels
    assert ci.tunable == ctrl.tunable
    assert ci.options["output"] == "current"
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=ctrl.nstates)
        u = rng.normal(size=ctrl.ninputs)
        tau = ctrl.output(0.0, x, u)
        assert_allclose(ci.output(0.0, x, u), tau / (N2 * KT2), rtol=1e-14)  # by hand
        if ctrl.nstates:
            assert_allclose(ci.dynamics(0.0, x, u), ctrl.dynamics(0.0, x, u), rtol=1e-15)
    # the block's own parameters: a changed torque constant halves the current
    x, u = rng.normal(size=ctrl.nstates), rng.normal(size=ctrl.ninputs)
    tau = ctrl.output(0.0, x, u)
    half = ci.output(0.0, x, u, params={f"{ci.name}.torque_constant": 2 * KT2})
    assert_allclose(half, tau / (2 * N2 * KT2), rtol=1e-14)


def test_ideal_motor_current_loop_is_the_torque_loop():
    arm = _arm(rotor_inertia=[1e-5, 2e-5])
    ctrl = controlarm.pid([40.0, 20.0], [10.0, 5.0], [6.0, 3.0])
    loop = _loop(current_output(ctrl, arm), motor_drive(arm), arm, 2)
    t = np.linspace(0.0, 1.5, 151)
    # fixed steps: the same arithmetic but for the division and product by N K_t (an
    # adaptive integrator would amplify that rounding through its step choice, to 5e-12)
    ri = controlarm.simulate(loop, t, [0.5, -0.3], method="rk4")
    rt = controlarm.simulate(controlarm.closed_loop(arm, ctrl), t, [0.5, -0.3], method="rk4")
    assert_allclose(ri.outputs[:6], rt.outputs, rtol=0, atol=1e-12)
    assert_allclose(ri.outputs[6:], rt.outputs[4:] / (N2 * KT2)[:, None], rtol=0, atol=1e-12)
    # and the right-hand sides at random states agree to rounding
    rng = np.random.default_rng(0)
    closed = controlarm.closed_loop(arm, ctrl)
    assert loop.state_labels == closed.state_labels
    for _ in range(3):
        x = rng.normal(size=closed.nstates)
        r = rng.normal(size=2)
        assert_allclose(loop.dynamics(0.0, x, r), closed.dynamics(0.0, x, r), atol=1e-12)


# one link: m, L, J; gear N, rotor J_m, K_t; stall torque T and no-load speed w0 (motor side)
M1, L1, J1, G = 1.0, 0.5, 0.05, 9.81
N, JM, KT, T, W0 = 50.0, 1e-5, 0.05, 0.2, 300.0
KP, KD = 100.0, 5.0


def _hand_pendulum(t_end, q_ref):
    """The one-link current loop written out: PD current, drive with the speed line."""
    inertia = M1 * L1**2 + J1 + N**2 * JM

    def rhs(_t, x):
        q, qd = x
        current = (KP * (q_ref - q) - KD * qd) / (N * KT)
        w = N * qd
        hi = N * T * np.clip(1 - w / W0, -1, 1)
        lo = -N * T * np.clip(1 + w / W0, -1, 1)
        tau = np.clip(N * KT * current, lo, hi)
        return [qd, (tau - M1 * G * L1 * np.cos(q)) / inertia]

    return rhs


def limited_arm():
    """One link behind a gear of ``N`` and a motor of stall torque ``T`` and no-load
    speed ``W0`` (also the sampled current loop's tests' arm)."""
    p = controlarm.ArmParams(
        masses=[M1],
        lengths=[L1],
        inertias=[J1],
        gear_ratio=N,
        rotor_inertia=JM,
        torque_constant=KT,
        motor_max_torque=T,
        motor_max_speed=W0,
    )
    return controlarm.planar_arm(p)


def test_torque_speed_line_saturates_the_current_loop_as_by_hand():
    arm = limited_arm()
    ci = current_output(controlarm.pd(KP, KD, n=1), arm)
    loop = _loop(ci, motor_drive(arm), arm, 1)
    t = np.linspace(0.0, 1.5, 301)
    resp = controlarm.simulate(loop, t, 1.0, rtol=1e-11, atol=1e-12)
    ref = solve_ivp(
        _hand_pendulum(t[-1], 1.0),
        (0, t[-1]),
        [0.0, 0.0],
        t_eval=t,
        rtol=1e-11,
        atol=1e-12,
        method="LSODA",
        max_step=1e-3,
    )
    assert ref.success
    assert_allclose(resp.outputs[0], ref.y[0], atol=1e-8)  # 9e-11 measured
    assert_allclose(resp.outputs[1], ref.y[1], atol=1e-7)  # 1.2e-9 measured
    # the line was hit: for a stretch the torque is the speed-dependent bound, below N T
    tau, qd, current = resp.outputs[2], resp.outputs[1], resp.outputs[3]
    bound = N * T * np.clip(1 - N * qd / W0, -1, 1)
    on_line = np.abs(tau - bound) < 1e-9
    assert on_line.sum() > 20
    assert np.all(bound[on_line & (qd > 0.5)] < 0.95 * N * T)
    assert np.any(N * KT * current[on_line] > bound[on_line] + 1.0)  # commanded above it
    assert_allclose(
        tau, arm.applied_torque(qd[:, None], (N * KT * current)[:, None]).ravel(), atol=1e-12
    )


def test_refuses_what_it_cannot_convert():
    arm = _arm()
    unknown = controlarm.planar_arm(
        controlarm.ArmParams(masses=[1.0], lengths=[0.5], inertias=[0.05], gear_ratio=10)
    )
    with pytest.raises(ValueError, match="torque_constant of joint 1"):
        current_output(controlarm.pd(1.0, 1.0, n=1), unknown)
    with pytest.raises(ValueError, match="torque_constant of joint 1"):
        motor_drive(unknown)
    with pytest.raises(ValueError, match=r"must output \['tau\[0\]', 'tau\[1\]'\]"):
        current_output(controlarm.pd(1.0, 1.0, n=3), arm)
    with pytest.raises(TypeError, match="controller must be a controlarm controller"):
        current_output(controlarm.saturation(1.0, n=2), arm)
    with pytest.raises(ValueError, match="smooth must be"):
        motor_drive(arm, smooth=-1.0)
    with pytest.raises(ValueError, match="torque_constant"):
        current_output(controlarm.pd([1.0, 1.0], [1.0, 1.0]), arm).output(
            0.0, [], np.zeros(6), params={"pd.torque_constant": [0.0, 1.0]}
        )


def test_rebuilds_keep_the_current_output():
    arm = _arm()
    ci = current_output(controlarm.pd([20.0, 10.0], [5.0, 3.0], tau_max=30.0), arm)
    smooth = ci.smoothed(0.1)
    assert smooth.output_labels == ci.output_labels
    assert smooth.params["pd.gear_ratio"].tolist() == N2.tolist()
    changed = ci.with_options(kp=[1.0, 2.0])
    assert changed.gains["kp"].tolist() == [1.0, 2.0]
    assert changed.options["output"] == "current"


def test_current_loop_is_the_interconnect_of_the_three_blocks():
    from controlarm.controllers._current import current_loop

    arm = _arm(rotor_inertia=[1e-5, 2e-5], motor_max_torque=[0.2, 0.2], motor_max_speed=300.0)
    ctrl = controlarm.pd([20.0, 10.0], [5.0, 3.0])
    loop = current_loop(arm, ctrl)
    assert loop.input_labels == ["q_ref[0]", "q_ref[1]"]
    names = ("q", "qd", "current", "tau")
    assert loop.output_labels == [f"{s}[{i}]" for s in names for i in range(2)]
    by_hand = _loop(current_output(ctrl, arm), motor_drive(arm), arm, 2)
    order = [by_hand.output_labels.index(s) for s in loop.output_labels]
    rng = np.random.default_rng(1)
    for _ in range(3):
        x, r = rng.normal(size=loop.nstates), rng.normal(size=2)
        assert_allclose(loop.dynamics(0.0, x, r), by_hand.dynamics(0.0, x, r), rtol=1e-15)
        assert_allclose(loop.output(0.0, x, r), by_hand.output(0.0, x, r)[order], rtol=1e-15)
    with pytest.raises(ValueError, match=r"pd\.kq"):
        loop.dynamics(0.0, np.zeros(4), np.zeros(2), params={"pd.kq": 1.0})
    # an already current-output controller is taken as it is
    again = current_loop(arm, current_output(ctrl, arm))
    assert again.params.keys() == loop.params.keys()


def test_exact_stick_slip_runs_through_the_drive():
    from controlarm.controllers._current import current_loop

    p = controlarm.ArmParams(
        masses=[1.0],
        lengths=[0.5],
        inertias=[0.05],
        gear_ratio=50,
        torque_constant=0.05,
        coulomb=[0.8],
        static=[1.0],
    )
    arm = controlarm.planar_arm(p)
    ctrl = controlarm.pd(100.0, 5.0, n=1)
    t = np.linspace(0.0, 2.0, 201)
    torque = controlarm.simulate(controlarm.closed_loop(arm, ctrl), t, 1.0)
    current = controlarm.simulate(current_loop(arm, ctrl), t, 1.0)
    # the PD sticks short of the step where kp e no longer beats gravity and static friction
    assert abs(torque.outputs[1, -1]) < 1e-9
    q_end = current.outputs[0, -1]
    net = 100.0 * (1.0 - q_end) - 1.0 * 9.81 * 0.5 * np.cos(q_end)
    assert 0.1 < abs(net) <= 1.0  # held by friction (static 1.0), not at kp e = g(q)
    assert_allclose(current.outputs[:2], torque.outputs[:2], atol=1e-9)
