"""Sampled controllers that output motor current: the current held, the drive on the arm's side.

References: the sampled torque loop (with an ideal motor the current loop must be
it to rounding, also with noise, jitter, a late torque and in a batch); a
hand-written one-link sampled loop (the PID law per sample typed here, the current
held, the joint torque ``clip(N K_t i, N lo(N qd), N hi(N qd))`` at the
instantaneous speed, ``solve_ivp`` over each sample); the same hand loop with the
torque the drive gives at the instant held instead, which must differ.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import controlarm
from controlarm.controllers._current import current_loop, current_output, motor_drive
from controlarm.simulation import Sensors, Timing

from .test_current import J1, JM, KT, L1, M1, W0, G, N, T, limited_arm

N2, KT2 = np.array([50.0, 30.0]), np.array([0.1, 0.05])


def _arm2(**motor):
    p = controlarm.ArmParams(
        masses=[1.0, 0.8],
        lengths=[0.5, 0.4],
        inertias=[0.05, 0.03],
        gear_ratio=N2,
        rotor_inertia=[1e-5, 2e-5],
        torque_constant=KT2,
        **motor,
    )
    return controlarm.planar_arm(p)


def _pid2(**sampling):
    cont = controlarm.pid([40.0, 20.0], [10.0, 5.0], [6.0, 3.0])
    return controlarm.discretize(cont, 0.005, **sampling)


@pytest.mark.parametrize(
    "sampling", [{}, {"integrator": "tustin", "delay": True, "quantization": 1e-3}]
)
def test_ideal_motor_sampled_current_loop_is_the_torque_loop(sampling):
    arm = _arm2()
    ctrl = _pid2(**sampling)
    cur = current_output(ctrl, arm)
    # the composition either way round: the same sampled law with current outputs
    other = controlarm.discretize(current_output(ctrl.continuous, arm), 0.005, **sampling)
    assert cur.sampling == other.sampling == ctrl.sampling
    assert cur.output_labels == ["current[0]", "current[1]"] == other.output_labels
    loop = controlarm.closed_loop(arm, cur)
    assert isinstance(loop, controlarm.SampledLoop)
    assert loop.output_labels == [
        f"{s}[{i}]" for s in ("q", "qd", "current", "tau") for i in range(2)
    ]
    assert loop.state_labels == controlarm.closed_loop(arm, ctrl).state_labels
    t = np.arange(0.0, 1.0 + 1e-9, 0.005)
    torque = controlarm.closed_loop(arm, ctrl)
    for method in ("rk4", "cvodes"):
        opts = {"substeps": 4} if method == "rk4" else {"rtol": 1e-10, "atol": 1e-12}
        ri = controlarm.simulate(loop, t, [0.5, -0.3], method=method, **opts)
        rt = controlarm.simulate(torque, t, [0.5, -0.3], method=method, **opts)
        assert_allclose(ri.outputs[:4], rt.outputs[:4], rtol=0, atol=1e-9)
        current = rt.outputs[4:] / (N2 * KT2)[:, None]  # by hand: tau / (N K_t)
        assert_allclose(ri.outputs[4:6], current, rtol=0, atol=1e-9)
        assert_allclose(ri.outputs[6:], rt.outputs[4:], rtol=0, atol=1e-9)  # N K_t i
        assert np.ptp(ri.outputs[0]) > 0.1  # it moved
    # current_loop of the torque controller is the same loop
    same = controlarm.simulate(current_loop(arm, ctrl), t, [0.5, -0.3], method="rk4")
    ri = controlarm.simulate(loop, t, [0.5, -0.3], method="rk4")
    assert_allclose(same.outputs, ri.outputs, rtol=0, atol=1e-12)


def test_noise_jitter_delay_and_batches_run_through_the_drive():
    arm = _arm2()
    ctrl = _pid2()
    effects = {
        "sensors": Sensors(qd_std=0.01),
        "timing": Timing(jitter=2e-4, computation_delay=1e-3),
        "seed": 4,
    }
    loop = current_loop(arm, ctrl).with_options(**effects)
    torque = controlarm.closed_loop(arm, ctrl).with_options(**effects)
    t = np.arange(0.0, 0.5 + 1e-9, 0.005)
    ri = controlarm.simulate(loop, t, [0.5, -0.3], method="rk4")
    rt = controlarm.simulate(torque, t, [0.5, -0.3], method="rk4")
    assert_allclose(ri.sample_times, rt.sample_times, rtol=0, atol=0)
    assert_allclose(ri.measurements, rt.measurements, rtol=0, atol=1e-9)
    assert_allclose(ri.outputs[:4], rt.outputs[:4], rtol=0, atol=1e-9)
    assert_allclose(ri.outputs[6:], rt.outputs[4:], rtol=0, atol=1e-9)
    # a batch: each member is its own simulation, tau appended per member
    nominal = current_loop(arm, ctrl)
    params = [{"arm.m": [1.0, 0.8]}, {"arm.m": [1.3, 0.8]}]
    batch = controlarm.simulate_batch(nominal, t, [0.5, -0.3], params=params, method="rk4")
    for b, p in enumerate(params):
        one = controlarm.simulate(nominal, t, [0.5, -0.3], params=p, method="rk4")
        assert_allclose(batch.outputs[b], one.outputs, rtol=0, atol=1e-12)
    assert np.max(np.abs(batch.outputs[1] - batch.outputs[0])) > 1e-3


# one link: m, L, J; gear N, rotor J_m, K_t; stall torque T and no-load speed w0 (motor side)
KP, KI, KD, DT = 100.0, 30.0, 5.0, 0.01


def _line(qd):
    """The torque range at the joint at speed ``qd`` (motor side T, w0; gear N)."""
    w = N * qd
    return -N * T * np.clip(1 + w / W0, -1, 1), N * T * np.clip(1 - w / W0, -1, 1)


def _hand_loop(t, q_ref, *, hold_torque=False, kt_drive=KT):
    """The sampled PID current loop of one link, written out: forward-Euler integral,
    derivative on measurement, current computed at each instant and held; over each
    sample solve_ivp of the pendulum with the drive's torque at the instantaneous speed
    (``hold_torque``: the drive's torque at the instant, held). Rows q, qd, current, tau."""
    inertia = M1 * L1**2 + J1 + N**2 * JM
    x, z, rows = np.zeros(2), 0.0, []
    for k in range(t.size):
        q, qd = x
        e = q_ref - q
        current = (KP * e + KI * z - KD * qd) / (N * KT)  # the controller's K_t
        z += DT * e
        tau_k = np.clip(N * kt_drive * current, *_line(qd))
        rows.append([q, qd, current, tau_k])
        if k == t.size - 1:
            break

        def rhs(_t, s, current=current, tau_k=tau_k):
            tau = tau_k if hold_torque else np.clip(N * kt_drive * current, *_line(s[1]))
            return [s[1], (tau - M1 * G * L1 * np.cos(s[0])) / inertia]

        sol = solve_ivp(rhs, (0.0, DT), x, method="DOP853", rtol=1e-12, atol=1e-13)
        assert sol.success
        x = sol.y[:, -1]
    return np.array(rows).T


def _arm1():
    return limited_arm()


def test_torque_follows_the_speed_line_between_samples():
    arm = _arm1()
    loop = current_loop(arm, controlarm.pid(KP, KI, KD, n=1, dt=DT))
    t = np.arange(0.0, 1.0 + DT / 2, DT)
    resp = controlarm.simulate(loop, t, 1.0, rtol=1e-10, atol=1e-12)
    ref = _hand_loop(t, 1.0)
    # to the integrator's tolerance (measured 1.3e-9 rad, 1.2e-8 rad/s; both scale
    # with rtol: 1.3e-7 rad at 1e-8, 9e-12 rad at 1e-12)
    assert_allclose(resp.outputs[0], ref[0], rtol=0, atol=1e-7)
    assert_allclose(resp.outputs[1], ref[1], rtol=0, atol=1e-6)
    assert_allclose(resp.outputs[2:], ref[2:], rtol=0, atol=1e-5)
    # the line is active: at many instants the torque is the speed-dependent bound,
    # well below the stall torque N T, while the current asks for more
    qd, current, tau = resp.outputs[1], resp.outputs[2], resp.outputs[3]
    on = np.abs(tau - _line(qd)[1]) < 1e-9
    assert on.sum() > 20
    assert np.all(N * KT * current[on] > tau[on] + 1e-3)
    assert np.any(tau[on] < 0.7 * N * T)
    # holding the drive's torque of the instant instead is a different loop, by far more
    # than the tolerance (measured 1.3e-2 rad)
    held = _hand_loop(t, 1.0, hold_torque=True)
    assert np.max(np.abs(resp.outputs[0] - held[0])) > 1e-3
    # the arm applies its own line to a held torque command too: the sampled torque loop
    # on this arm is the current loop (the clip twice is the clip once)
    torque = controlarm.closed_loop(arm, controlarm.pid(KP, KI, KD, n=1, dt=DT))
    rt = controlarm.simulate(torque, t, 1.0, rtol=1e-10, atol=1e-12)
    assert_allclose(rt.outputs[:2], resp.outputs[:2], rtol=0, atol=1e-9)


def test_a_drive_torque_constant_off_the_controllers():
    """What the torque loop cannot say: the motor's K_t 10 % above what the controller
    assumes (a simulation's params), against the hand loop with that drive."""
    loop = current_loop(_arm1(), controlarm.pid(KP, KI, KD, n=1, dt=DT))
    t = np.arange(0.0, 0.6 + DT / 2, DT)
    resp = controlarm.simulate(
        loop, t, 1.0, params={"drive.torque_constant": 1.1 * KT}, rtol=1e-10, atol=1e-12
    )
    ref = _hand_loop(t, 1.0, kt_drive=1.1 * KT)
    assert_allclose(resp.outputs[0], ref[0], rtol=0, atol=1e-7)
    nominal = _hand_loop(t, 1.0)
    assert np.max(np.abs(resp.outputs[0] - nominal[0])) > 1e-3


def test_refuses_combinations_that_make_no_sense():
    arm = _arm2()
    ctrl = current_output(_pid2(), arm)
    other = controlarm.planar_arm(
        controlarm.ArmParams(
            masses=[1.0, 0.8],
            lengths=[0.5, 0.4],
            inertias=[0.05, 0.03],
            gear_ratio=[100.0, 30.0],
            rotor_inertia=[1e-5, 2e-5],
            torque_constant=KT2,
        )
    )
    with pytest.raises(ValueError, match=r"drive 'drive' has gear_ratio = \[100.0, 30.0\]"):
        controlarm.simulation._hybrid.sampled_loop(arm, ctrl, drive=motor_drive(other))
    limited = _arm2(motor_max_torque=0.2)
    with pytest.raises(ValueError, match="motor limit on one and not the other"):
        controlarm.simulation._hybrid.sampled_loop(arm, ctrl, drive=motor_drive(limited))
    with pytest.raises(ValueError, match=r"drive 'drive' takes currents; controller 'pid'"):
        controlarm.simulation._hybrid.sampled_loop(arm, _pid2(), drive=motor_drive(arm))
    with pytest.raises(ValueError, match=r"controller 'pid' has gear_ratio = \[50.0, 30.0\]"):
        current_loop(other, ctrl)
    with pytest.raises(ValueError, match=r"must output \['current\[0\]'\] \(the 1 joints"):
        current_loop(_arm1(), ctrl)
    with pytest.raises(ValueError, match="disturbance=True is not available"):
        controlarm.closed_loop(arm, ctrl, disturbance=True)
    loop = current_loop(arm, ctrl)
    t = np.arange(0.0, 0.02, 0.005)
    with pytest.raises(ValueError, match=r"drive\.gear_ratio = \[60.0, 30.0\] and arm\.gear"):
        controlarm.simulate(loop, t, 0.1, params={"drive.gear_ratio": [60.0, 30.0]})
    with pytest.raises(ValueError, match=r"drive\.torque_constan"):  # a misspelt key
        controlarm.simulate(loop, t, 0.1, params={"drive.torque_constan": [1.0, 1.0]})
    # both set to a changed gear is a changed arm, accepted
    both = {"drive.gear_ratio": [60.0, 30.0], "arm.gear_ratio": [60.0, 30.0]}
    assert controlarm.simulate(loop, t, 0.1, params=both).outputs.shape == (8, t.size)
    # a rebuilt sampled current controller stays one
    slower = ctrl.with_options(dt=0.01, kp=[30.0, 20.0])
    assert (slower.dt, slower.options["output"]) == (0.01, "current")
    assert slower.output_labels == ["current[0]", "current[1]"]
