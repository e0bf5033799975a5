"""Sampled controllers: the law per sample (issue 14), its options, its python-control face."""

import control as ct
import numpy as np
import pytest

import controlarm

GAINS = {"kp": [150.0, 120.0, 80.0], "ki": [80.0, 60.0, 40.0], "kd": [40.0, 15.0, 10.0]}
DT = 0.002


def _inputs(rng, K, scale=1.0):
    return [scale * rng.normal(size=9) for _ in range(K)]


def _run(ctrl, us):
    """Step the controller's CasADi law over the inputs: torques per sample."""
    step = ctrl.step_function
    p = ctrl.param_vector()
    x = np.zeros(ctrl.nstates)
    taus = []
    for u in us:
        x_next, tau = step(x, u, p)
        taus.append(np.asarray(tau).ravel())
        x = np.asarray(x_next).ravel()
    return np.array(taus)


def _pid_by_hand(us, dt, tau_max, *, anti_windup, c=0.0):
    kp, ki, kd = (np.array(GAINS[k]) for k in ("kp", "ki", "kd"))
    z = np.zeros(3)
    taus = []
    for u in us:
        q_ref, q, qd = u[:3], u[3:6], u[6:]
        e = q_ref - q
        v = z + c * dt * e
        uu = kp * e + ki * v - kd * qd
        taus.append(np.clip(uu, -tau_max, tau_max))
        if anti_windup:
            hold = (np.abs(uu) > tau_max) & (e * uu > 0)
            z = z + np.where(hold, 0.0, dt * e)
        else:
            z = z + dt * e
    return np.array(taus)


@pytest.mark.parametrize("anti_windup", ["none", "conditional"])
def test_pid_is_the_law_of_the_issue(anti_windup):
    ctrl = controlarm.pid(**GAINS, tau_max=30.0, anti_windup=anti_windup, dt=DT)
    us = _inputs(np.random.default_rng(1), 200, 0.3)
    expected = _pid_by_hand(us, DT, 30.0, anti_windup=anti_windup != "none")
    assert np.any(np.abs(expected) == 30.0)
    assert np.any(np.abs(expected) < 30.0)
    np.testing.assert_allclose(_run(ctrl, us), expected, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize(("integrator", "c"), [("backward", 1.0), ("tustin", 0.5)])
def test_backward_euler_and_tustin(integrator, c):
    ctrl = controlarm.discretize(controlarm.pid(**GAINS), DT, integrator=integrator)
    us = _inputs(np.random.default_rng(2), 50)
    expected = _pid_by_hand(us, DT, np.inf, anti_windup=False, c=c)
    np.testing.assert_allclose(_run(ctrl, us), expected, rtol=1e-13, atol=1e-12)


def test_tustin_integral_is_trapezoidal():
    # ki only: the torque is ki times the integral, which grows by dt (e_{k-1} + e_k) / 2
    ctrl = controlarm.discretize(controlarm.pid(0.0, 1.0, 0.0, n=1), DT, integrator="tustin")
    e = np.array([0.3, -0.1, 0.7, 0.2])
    taus = _run(ctrl, [np.array([ek, 0.0, 0.0]) for ek in e]).ravel()
    np.testing.assert_allclose(np.diff(taus), DT * (e[:-1] + e[1:]) / 2, rtol=1e-12)


def test_one_sample_delay():
    base = controlarm.pd(50.0, 5.0, n=3)
    us = _inputs(np.random.default_rng(3), 20)
    now = _run(controlarm.discretize(base, DT), us)
    late = _run(controlarm.discretize(base, DT, delay=True), us)
    np.testing.assert_array_equal(late[0], 0.0)
    np.testing.assert_allclose(late[1:], now[:-1], rtol=1e-14)


def test_encoder_quantisation():
    res = 2 * np.pi / 4096
    ctrl = controlarm.discretize(controlarm.pd(50.0, 0.0, n=3), DT, quantization=res)
    q = np.array([0.1234, -0.5678, 1.0])
    tau = _run(ctrl, [np.concatenate([np.zeros(3), q, np.zeros(3)])])[0]
    np.testing.assert_allclose(tau, -50.0 * res * np.round(q / res), rtol=1e-13)


def test_fuzzy_pd_is_sampled_and_held():
    cont = controlarm.fuzzy_pd(**controlarm.PAPER_GAINS["fuzzy_pd"])
    disc = controlarm.fuzzy_pd(**controlarm.PAPER_GAINS["fuzzy_pd"], dt=0.001)
    u = np.random.default_rng(4).normal(size=9) * 0.05
    expected = np.asarray(cont.block.out(0, [], u, cont.block.param_vector())).ravel()
    np.testing.assert_allclose(_run(disc, [u])[0], expected, rtol=1e-14)
    assert disc.tunable == ("kp", "kd", "ku")
    assert disc.nstates == 0


def test_python_control_face():
    ctrl = controlarm.pid(**GAINS, dt=DT)
    cont = controlarm.pid(**GAINS)
    assert isinstance(ctrl, ct.NonlinearIOSystem)
    assert ctrl.isdtime(strict=True)
    assert ctrl.dt == DT
    assert ctrl.input_labels == cont.input_labels
    assert ctrl.output_labels == cont.output_labels
    assert sorted(ctrl.params) == sorted(cont.params)
    assert ctrl.gains["ki"].tolist() == GAINS["ki"]
    # input_output_response steps it on its own grid exactly as the law does
    K = 30
    us = np.array(_inputs(np.random.default_rng(5), K)).T
    resp = ct.input_output_response(ctrl, DT * np.arange(K), us)
    np.testing.assert_allclose(resp.outputs, _run(ctrl, list(us.T)).T, rtol=1e-12, atol=1e-12)
    assert controlarm.pd(1.0, 1.0, n=3, dt=0.01).with_options(kp=2.0).dt == 0.01
    assert ctrl.with_options(dt=0.005).dt == 0.005


@pytest.mark.parametrize("dt", [0.0, -0.001, np.nan, np.inf, "fast", True])
def test_bad_sample_time_is_named(dt):
    with pytest.raises(ValueError, match="dt"):
        controlarm.pid(**GAINS, dt=dt)


def test_bad_options_are_named():
    with pytest.raises(ValueError, match=r"integrator.*did you mean 'tustin'"):
        controlarm.discretize(controlarm.pd(1.0, 1.0, n=3), DT, integrator="tustn")
    with pytest.raises(ValueError, match="quantization"):
        controlarm.discretize(controlarm.pd(1.0, 1.0, n=3), DT, quantization=0.0)
    with pytest.raises(TypeError, match="already sampled"):
        controlarm.discretize(controlarm.pd(1.0, 1.0, n=3, dt=DT), DT)


def test_model_based_controllers_take_a_sample_time():
    arm = controlarm.planar_arm()
    sampled = controlarm.gravity_compensation(arm, controlarm.pid(**GAINS, dt=DT, tau_max=80.0))
    assert sampled.dt == DT
    assert sampled.options["gravity_compensation"]
    u = np.concatenate([np.zeros(3), [0.3, -0.2, 0.1], np.zeros(3)])
    g = arm.gravity(u[3:6])
    kp = np.array(GAINS["kp"])
    np.testing.assert_allclose(_run(sampled, [u])[0], np.clip(-kp * u[3:6] + g, -80, 80))
    ctc = controlarm.computed_torque(arm, 100.0, 20.0, dt=DT)
    assert ctc.dt == DT
    assert ctc.input_labels[3] == "qd_ref[0]"
    with pytest.raises(ValueError, match=r"dt = 0\.01 disagrees"):
        controlarm.gravity_compensation(arm, controlarm.pd(1.0, 1.0, n=3, dt=DT), dt=0.01)


def test_a_continuous_controller_rebuilt_with_a_sample_time():
    cont = controlarm.pid(**GAINS, tau_max=30.0)
    for dt in (0.001, 0.01):
        sampled = cont.with_options(dt=dt)
        assert sampled.dt == dt
        assert sampled.continuous.options == cont.options
    assert cont.with_options(kp=1.0, dt=0.002).gains["kp"].tolist() == [1.0, 1.0, 1.0]
