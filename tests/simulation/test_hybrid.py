"""Sampled-data loops: the arm integrated between sample instants, the controller at them.

The reference is a loop stepped by hand: the arm integrated by scipy's
``solve_ivp`` between samples from its numeric ``forward_dynamics``, the PID
stepped in plain Python exactly as issue 14 writes it.
"""

import casadi
import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import controlarm

DT = 0.002
GAINS = {"kp": [150.0, 120.0, 80.0], "ki": [80.0, 60.0, 40.0], "kd": [40.0, 15.0, 10.0]}
TAU_MAX = 40.0


def hand_stepped(arm, q_ref, K, dt, *, kp, ki, kd, tau_max, anti_windup):
    """The PID of issue 14 in plain Python, the arm by scipy between samples."""
    kp, ki, kd = (np.asarray(g, float) for g in (kp, ki, kd))
    n = kp.size
    x = np.zeros(2 * n)
    z = np.zeros(n)
    qs, taus = [], []
    for _ in range(K + 1):
        q, qd = x[:n], x[n:]
        e = q_ref - q
        u = kp * e + ki * z - kd * qd
        tau = np.clip(u, -tau_max, tau_max)
        qs.append(q.copy())
        taus.append(tau)
        if anti_windup:
            hold = (np.abs(u) > tau_max) & (e * u > 0)
            z = z + np.where(hold, 0.0, dt * e)
        else:
            z = z + dt * e
        sol = solve_ivp(
            lambda t, s, tau=tau: np.concatenate([s[n:], arm.forward_dynamics(s[:n], s[n:], tau)]),
            (0.0, dt),
            x,
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
        )
        x = sol.y[:, -1]
    return np.array(qs).T, np.array(taus).T


@pytest.fixture(scope="module")
def arm():
    return controlarm.planar_arm()


@pytest.mark.parametrize("anti_windup", ["none", "conditional"])
def test_agrees_with_a_hand_stepped_loop(arm, anti_windup):
    K = 150  # 0.3 s: the torque saturates at first, then leaves the limit
    ctrl = controlarm.pid(**GAINS, tau_max=TAU_MAX, anti_windup=anti_windup, dt=DT)
    loop = controlarm.closed_loop(arm, ctrl)
    T = DT * np.arange(K + 1)
    q_ref = np.array([0.5, -0.4, 0.3])
    resp = controlarm.simulate(loop, T, q_ref, method="cvodes", rtol=1e-11, atol=1e-13)
    q, tau = hand_stepped(
        arm, q_ref, K, DT, **GAINS, tau_max=TAU_MAX, anti_windup=anti_windup != "none"
    )
    assert np.any(np.abs(tau) == TAU_MAX)  # the limit is exercised
    np.testing.assert_allclose(resp.outputs[:3], q, atol=1e-6, rtol=0)
    np.testing.assert_allclose(resp.outputs[6:], tau, atol=1e-4, rtol=0)


def test_rk4_and_cvodes_agree(arm):
    ctrl = controlarm.pid(**GAINS, tau_max=TAU_MAX, dt=DT)
    loop = controlarm.closed_loop(arm, ctrl)
    T = np.linspace(0, 0.5, 51)
    a = controlarm.simulate(loop, T, 0.5, method="cvodes", rtol=1e-10, atol=1e-12)
    b = controlarm.simulate(loop, T, 0.5, method="rk4", substeps=4)
    np.testing.assert_allclose(a.outputs[:6], b.outputs[:6], atol=1e-7)


def test_labels_and_states(arm):
    loop = controlarm.closed_loop(arm, controlarm.pid(**GAINS, dt=DT))
    assert isinstance(loop, controlarm.SampledLoop)
    resp = controlarm.simulate(loop, np.linspace(0, 0.1, 11), 0.2, method="rk4")
    assert resp.input_labels == ["q_ref[0]", "q_ref[1]", "q_ref[2]"]
    assert resp.output_labels[-3:] == ["tau[0]", "tau[1]", "tau[2]"]
    cont = controlarm.closed_loop(arm, controlarm.pid(**GAINS))
    assert resp.state_labels == cont.state_labels  # as control.interconnect names them
    assert resp.outputs.shape == (9, 11)
    assert resp.states[6, 0] == 0.0


def test_interconnect_refuses_mixed_timebases(arm):
    ctrl = controlarm.pid(**GAINS, dt=DT)
    with pytest.raises(ValueError, match="incompatible timebases"):
        ct.interconnect([arm, ctrl], inplist=["pid.q_ref[0]"], outlist=["arm.q[0]"])


def test_grid_off_the_sample_instants_is_an_error(arm):
    loop = controlarm.closed_loop(arm, controlarm.pd(50.0, 10.0, n=3, dt=0.01))
    with pytest.raises(ValueError, match=r"sample instants.*dt = 0.01"):
        controlarm.simulate(loop, np.linspace(0, 0.1, 16), 0.1)


def test_unknown_parameter_key_is_named(arm):
    loop = controlarm.closed_loop(arm, controlarm.pd(50.0, 10.0, n=3, dt=0.01))
    with pytest.raises(ValueError, match=r"pd\.kpp"):
        controlarm.simulate(loop, np.linspace(0, 0.1, 11), 0.1, params={"pd.kpp": 1.0})


def test_batch_agrees_with_single_runs(arm):
    loop = controlarm.closed_loop(arm, controlarm.pid(**GAINS, tau_max=TAU_MAX, dt=DT))
    T = DT * np.arange(101)
    params = [{"pid.kp": [k, k, k]} for k in (60.0, 90.0, 150.0)]
    batch = controlarm.simulate_batch(loop, T, 0.4, params=params, return_states=True)
    assert batch.outputs.shape == (3, 9, 101)
    for k, p in enumerate(params):
        single = controlarm.simulate(loop, T, 0.4, params=p)
        np.testing.assert_array_equal(batch.outputs[k], single.outputs)
        np.testing.assert_array_equal(batch.states[k], single.states)


def test_converges_to_the_continuous_loop_at_first_order(arm):
    # sampling with a zero-order hold and forward Euler is first order in dt
    T = np.linspace(0, 0.5, 11)
    cont = controlarm.simulate(
        controlarm.closed_loop(arm, controlarm.pid(**GAINS)), T, 0.3, rtol=1e-11, atol=1e-13
    )
    errors = []
    for dt in (1e-3, 2.5e-4):
        loop = controlarm.closed_loop(arm, controlarm.pid(**GAINS, dt=dt))
        resp = controlarm.simulate(loop, T, 0.3, method="rk4")
        errors.append(np.abs(resp.outputs[:3] - cont.outputs[:3]).max())
    assert errors[0] < 1e-2
    assert 3.0 < errors[0] / errors[1] < 5.0  # a quarter of the sample time, a quarter the error


def test_batch_takes_per_simulation_inputs_and_states(arm):
    loop = controlarm.closed_loop(arm, controlarm.pd(80.0, 20.0, n=3, dt=0.01))
    T = np.linspace(0, 0.5, 51)
    U = np.stack([np.full((3, 51), a) for a in (0.1, 0.2)])
    X0 = np.zeros((2, 6))
    X0[1, 0] = 0.05
    batch = controlarm.simulate_batch(loop, T, U, X0)
    for k in range(2):
        single = controlarm.simulate(loop, T, U[k], X0[k])
        np.testing.assert_array_equal(batch[k].outputs, single.outputs)
    summaries = controlarm.simulate_batch(
        loop, T, U, X0, summary=lambda r: float(r.outputs[0, -1])
    ).summaries
    assert summaries == (batch.outputs[0, 0, -1], batch.outputs[1, 0, -1])


def test_what_a_sampled_loop_does_not_take(arm):
    ctrl = controlarm.pd(80.0, 20.0, n=3, dt=0.01)
    pushed = controlarm.closed_loop(arm, ctrl, disturbance=True)  # d[i]: a torque at the arm
    with pytest.raises(ValueError, match="sensors and timing are not available"):
        pushed.with_options(sensors=controlarm.simulation.Sensors(qd_std=0.01))
    loop = controlarm.closed_loop(arm, ctrl)
    with pytest.raises(ValueError, match="in this process"):
        controlarm.simulate_batch(loop, np.linspace(0, 0.1, 11), 0.1, workers=2)


def test_sample_map_fixed_point_and_stability(arm):
    # the PID's equilibrium q = q_ref, qd = 0, ki z = g(q_ref) is a fixed point of one
    # sample; stable (eigenvalues inside the unit circle) at 2 ms, not at 30 ms
    q_ref = np.array([0.5, -0.4, 0.3])
    x_eq = np.r_[q_ref, np.zeros(3), arm.gravity(q_ref) / np.array(GAINS["ki"])]
    radius = {}
    for dt in (0.002, 0.03):
        loop = controlarm.closed_loop(arm, controlarm.pid(**GAINS, dt=dt))
        sample = loop.sample_function(controlarm.simulation.RK4(8), codegen=False)
        pa, pc = loop.param_vectors(None)
        x = casadi.MX.sym("x", loop.nstates)
        jac = casadi.Function("jacobian_x", [x], [casadi.jacobian(sample(x, q_ref, pa, pc)[0], x)])
        x_next = np.asarray(sample(x_eq, q_ref, pa, pc)[0]).ravel()
        np.testing.assert_allclose(x_next, x_eq, atol=1e-12)
        radius[dt] = np.abs(np.linalg.eigvals(np.asarray(jac(x_eq)))).max()
    assert radius[0.002] < 1.0
    assert radius[0.03] > 1.0
    # and the simulation says the same: 1 mrad off the equilibrium, back at 2 ms, away at 30 ms
    x0 = x_eq + np.r_[1e-3, np.zeros(8)]
    for dt, settles in ((0.002, True), (0.03, False)):
        loop = controlarm.closed_loop(arm, controlarm.pid(**GAINS, dt=dt))
        resp = controlarm.simulate(
            loop, dt * np.arange(round(3 / dt) + 1), q_ref, x0, method="rk4"
        )
        assert (np.abs(resp.outputs[:3, -1] - q_ref).max() < 1e-3) == settles
