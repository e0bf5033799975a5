"""Sensors and timing of sampled loops: noise, jitter, computation delay, velocity estimator.

The references are independent: the noise statistics against their stated
distributions (tolerances from the sampling error of the estimator, stated at
each check), the loop against a hand-stepped pure inertia integrated in closed
form between the actual events, and the velocity estimator against its
difference equation written in plain Python.
"""

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest
from scipy import stats

import controlarm
from controlarm.simulation import Sensors, Timing

DT = 0.001
FAST = {"method": "rk4", "substeps": 2, "codegen": False}
CC = shutil.which("cc") or shutil.which("gcc")


@pytest.fixture(scope="module")
def link():
    """One link, no gravity, no friction: a pure inertia ``I qdd = tau``."""
    params = controlarm.ArmParams(masses=[1.0], lengths=[0.5], inertias=[0.05], gravity=0.0)
    return controlarm.planar_arm(params)


@pytest.fixture(scope="module")
def inertia(link):
    return float(link.mass_matrix(np.zeros(1))[0, 0])


def pd_loop(link, kp=20.0, kd=2.0, dt=DT, **kw):
    return controlarm.closed_loop(link, sampled_pd(kp, kd, dt, **kw))


def sampled_pd(kp, kd, dt=DT, **kw):
    return controlarm.discretize(controlarm.pd(kp, kd, n=1), dt, **kw)


def grid(K, dt=DT):
    return dt * np.arange(K + 1)


# -- off by default: bit-identical ------------------------------------------------


@pytest.mark.parametrize("method", ["rk4", "cvodes"])
def test_zero_noise_jitter_delay_is_bit_identical(method):
    arm = controlarm.planar_arm()
    loop = controlarm.closed_loop(arm, controlarm.pid(**controlarm.PAPER_GAINS["pid"], dt=0.002))
    T = grid(100, 0.002)
    base = controlarm.simulate(loop, T, 0.3, method=method, codegen=False)
    zero = loop.with_options(sensors=Sensors(), timing=Timing(), seed=5)
    assert not zero.effects_active
    assert loop.sensors is None
    assert loop.timing is None
    again = controlarm.simulate(zero, T, 0.3, method=method, codegen=False)
    np.testing.assert_array_equal(again.outputs, base.outputs)
    np.testing.assert_array_equal(again.states, base.states)
    np.testing.assert_array_equal(base.sample_times, T)
    np.testing.assert_array_equal(base.measurements, base.outputs[:6])


def test_effects_path_without_effects_agrees_with_the_nominal_path(link):
    # the scaled-time spans of the effects path reproduce the fixed-interval path
    loop = pd_loop(link)
    T = grid(200)
    base = controlarm.simulate(loop, T, 0.5, rtol=1e-11, atol=1e-13, codegen=False)
    tiny = loop.with_options(timing=Timing(jitter=1e-15), seed=0)
    other = controlarm.simulate(tiny, T, 0.5, rtol=1e-11, atol=1e-13, codegen=False)
    np.testing.assert_allclose(other.outputs, base.outputs, atol=1e-9, rtol=0)


# -- noise ---------------------------------------------------------------------------


def noise_of(resp, n=1):
    return resp.measurements - resp.outputs[: 2 * n]


def test_white_noise_has_the_stated_std_and_no_correlation(link):
    K = 20000
    sens = Sensors(q_std=2e-3, qd_std=0.05)
    loop = pd_loop(link).with_options(sensors=sens, seed=11)
    w = noise_of(controlarm.simulate(loop, grid(K), 0.0, **FAST))
    # sample std of N iid normals: relative standard error 1 / sqrt(2 N) = 0.5 %; 4 SE
    tol = 4 / math.sqrt(2 * (K + 1))
    np.testing.assert_allclose(w.std(axis=1), [2e-3, 0.05], rtol=tol)
    assert np.all(np.abs(w.mean(axis=1)) < 4 * np.array([2e-3, 0.05]) / math.sqrt(K))
    for row in w:  # lag-1 autocorrelation of white noise: SE 1 / sqrt(N)
        r1 = np.corrcoef(row[:-1], row[1:])[0, 1]
        assert abs(r1) < 4 / math.sqrt(K)
    assert abs(np.corrcoef(w[0], w[1])[0, 1]) < 4 / math.sqrt(K)  # q and qd independent


def bartlett_se(phi, k, N):
    """Standard error of the lag-k sample autocorrelation of an AR(1) (Bartlett)."""
    var = ((1 + phi**2) * (1 - phi ** (2 * k)) / (1 - phi**2) - 2 * k * phi ** (2 * k)) / N
    return math.sqrt(var)


def test_coloured_noise_has_the_stated_std_and_autocorrelation(link):
    K, tau_c = 40000, 5 * DT
    sens = Sensors(q_std=1e-3, q_correlation_time=tau_c, qd_std=0.02, qd_correlation_time=0.0)
    loop = pd_loop(link).with_options(sensors=sens, seed=3)
    w = noise_of(controlarm.simulate(loop, grid(K), 0.0, **FAST))
    phi = math.exp(-DT / tau_c)
    # variance of the sample variance of an AR(1): 2 s^4 / N (1 + phi^2) / (1 - phi^2)
    tol = 4 * math.sqrt((1 + phi**2) / (1 - phi**2) / (2 * K))
    assert abs(w[0].std() / 1e-3 - 1) < tol, (w[0].std(), tol)
    x = w[0] - w[0].mean()
    for k in (1, 2, 5, 10):
        r = float(np.dot(x[:-k], x[k:]) / np.dot(x, x))
        assert abs(r - phi**k) < 4 * bartlett_se(phi, k, K), (k, r, phi**k)
    r1 = np.corrcoef(w[1][:-1], w[1][1:])[0, 1]  # qd stays white
    assert abs(r1) < 4 / math.sqrt(K)


def test_noise_per_joint_on_a_three_link_loop():
    arm = controlarm.planar_arm()
    loop = controlarm.closed_loop(arm, controlarm.pd(**controlarm.PAPER_GAINS["pd"], dt=0.002))
    sens = Sensors(q_std=[1e-3, 2e-3, 0.0], qd_std=[0.0, 0.01, 0.03])
    K = 5000
    resp = controlarm.simulate(
        loop.with_options(sensors=sens, seed=1), grid(K, 0.002), 0.2, **FAST
    )
    w = noise_of(resp, 3)
    stated = np.array([1e-3, 2e-3, 0.0, 0.0, 0.01, 0.03])
    tol = 4 / math.sqrt(2 * K)
    np.testing.assert_allclose(w.std(axis=1), stated, rtol=tol, atol=1e-15)
    assert np.all(w[[2, 3]] == 0.0)


# -- jitter --------------------------------------------------------------------------


@pytest.mark.parametrize("distribution", ["uniform", "gaussian"])
def test_jitter_has_the_stated_distribution_and_keeps_order(link, distribution):
    K, a = 5000, 1e-4
    timing = Timing(jitter=a, distribution=distribution)
    loop = pd_loop(link).with_options(timing=timing, seed=7)
    resp = controlarm.simulate(loop, grid(K), 0.3, **FAST)
    s = resp.sample_times
    T = grid(K)
    assert s[0] == T[0]
    assert np.all(np.diff(s) > 0)
    j = (s - T)[1:]
    assert np.abs(j).max() <= timing.bound
    if distribution == "uniform":
        ref = stats.uniform(loc=-a, scale=2 * a)
    else:
        ref = stats.truncnorm(-3.0, 3.0, loc=0.0, scale=a)
    # Kolmogorov-Smirnov: D above 1.95 / sqrt(N) has probability 0.1 %
    d = stats.kstest(j, ref.cdf).statistic
    assert d < 1.95 / math.sqrt(K), d
    assert abs(j.std() / ref.std() - 1) < 4 / math.sqrt(2 * K) * 1.5


def test_jitter_arm_integrated_exactly_between_the_actual_instants(link, inertia):
    # jitter, delay and noise together against a pure inertia stepped in closed form
    kp, kd, d = 20.0, 2.0, 3e-4
    timing = Timing(jitter=1e-4, distribution="gaussian", computation_delay=d)
    sens = Sensors(q_std=1e-3, qd_std=0.01, qd_correlation_time=0.004)
    loop = pd_loop(link, kp, kd).with_options(sensors=sens, timing=timing, seed=2)
    K = 400
    resp = controlarm.simulate(loop, grid(K), 0.5, rtol=1e-12, atol=1e-14, codegen=False)
    s, w = resp.sample_times, noise_of(resp)
    q, v, held = 0.0, 0.0, 0.0
    qs, taus = [], []
    for k in range(K + 1):
        qs.append(q)
        tau = kp * (0.5 - (q + w[0, k])) - kd * (v + w[1, k])
        taus.append(tau)
        if k == K:
            break
        for u, h in ((held, d), (tau, s[k + 1] - s[k] - d)):  # exact: constant acceleration
            q, v = q + v * h + u / inertia * h**2 / 2, v + u / inertia * h
        held = tau
    # CVODES at rtol 1e-12 restarted 800 times: 1e-10 rad accumulated over the run
    np.testing.assert_allclose(resp.outputs[0], qs, atol=1e-9, rtol=0)
    np.testing.assert_allclose(resp.outputs[2], taus, atol=1e-7, rtol=0)


# -- computation delay ---------------------------------------------------------------


@pytest.mark.parametrize("method", ["cvodes", "rk4"])
def test_torque_switches_at_the_sample_plus_the_delay(link, inertia, method):
    dt, d, K = 0.01, 0.0037, 60
    loop = pd_loop(link, 20.0, 2.0, dt=dt).with_options(timing=Timing(computation_delay=d))
    tight = {"rtol": 1e-12, "atol": 1e-14} if method == "cvodes" else {"substeps": 4}
    resp = controlarm.simulate(loop, grid(K, dt), 0.5, method=method, codegen=False, **tight)
    tau = resp.outputs[2]
    prev = np.concatenate([[0.0], tau[:-1]])  # applied until t_k + d (zero before sample 0)
    # velocity gained over [t_k, t_k+1] = (prev d + tau (dt - d)) / I: solve it for d
    gain = inertia * np.diff(resp.outputs[1])
    jump = prev[:-1] - tau[:-1]
    big = np.abs(jump) > 0.1
    assert big.sum() > 20
    d_seen = (gain - tau[:-1] * dt)[big] / jump[big]
    np.testing.assert_allclose(d_seen, d, atol=1e-9 if method == "cvodes" else 1e-12)
    # the first torque acts from d on: the arm is at rest until then
    late = loop.with_options(timing=Timing(computation_delay=d))
    fine = controlarm.simulate(late, grid(2, dt), 0.5, method=method, codegen=False)
    assert fine.outputs[1, 1] == pytest.approx(tau[0] * (dt - d) / inertia, rel=1e-9)


def test_computation_delay_adds_to_the_one_sample_delay(link, inertia):
    dt, d, K = 0.01, 0.004, 30
    base = controlarm.closed_loop(link, sampled_pd(20.0, 2.0, dt, delay=True))
    loop = base.with_options(timing=Timing(computation_delay=d))
    resp = controlarm.simulate(loop, grid(K, dt), 0.5, rtol=1e-12, atol=1e-14, codegen=False)
    tau = resp.outputs[2]
    assert tau[0] == 0.0  # the law's one-sample delay, as without timing
    assert tau[1] != 0.0
    gain = inertia * np.diff(resp.outputs[1])
    prev = np.concatenate([[0.0], tau[:-1]])
    np.testing.assert_allclose(gain, prev[:-1] * d + tau[:-1] * (dt - d), atol=1e-10)


# -- the filtered-difference velocity estimator -------------------------------------


def estimator_reference(qs, dt, cutoff, res):
    a = math.exp(-2 * math.pi * cutoff * dt)
    qh = res * np.floor(np.asarray(qs) / res + 0.5)
    v = np.zeros(len(qs))
    for k in range(1, len(qs)):
        v[k] = a * v[k - 1] + (1 - a) * (qh[k] - qh[k - 1]) / dt
    return v


def test_estimator_matches_its_difference_equation():
    dt, fc, res = 0.002, 40.0, 2 * np.pi / 4096
    kd = np.array([3.0, 2.0])
    ctrl = controlarm.discretize(
        controlarm.pd([0.0, 0.0], kd), dt, quantization=res, velocity_cutoff=fc
    )
    assert ctrl.state_labels == [
        "qd_est[0]", "qd_est[1]", "q_prev[0]", "q_prev[1]", "est_ready",
    ]  # fmt: skip
    rng = np.random.default_rng(0)
    t = dt * np.arange(300)
    qs = np.stack([0.7 * np.sin(5 * t) + 0.3, -0.2 * t + 1e-3 * rng.standard_normal(t.size)])
    x, p = np.zeros(ctrl.nstates), ctrl.param_vector()
    taus = []
    for k in range(t.size):  # the measured qd input (99) is ignored
        x, tau = ctrl.step_function(x, [0.0, 0.0, *qs[:, k], 99.0, 99.0], p)
        x = np.asarray(x).ravel()
        taus.append(np.asarray(tau).ravel())
    v = np.stack([estimator_reference(row, dt, fc, res) for row in qs])
    np.testing.assert_allclose(np.array(taus).T, -kd[:, None] * v, rtol=1e-12, atol=1e-12)
    assert ctrl.with_options(dt=0.001).velocity_cutoff == fc


def test_estimator_in_a_simulated_loop(link):
    dt, fc, res = 0.001, 100.0, 2 * np.pi / 8192
    loop = controlarm.closed_loop(
        link, sampled_pd(20.0, 2.0, dt, quantization=res, velocity_cutoff=fc)
    )
    assert loop.state_labels[-3:] == ["pd_qd_est[0]", "pd_q_prev[0]", "pd_est_ready"]
    loop = loop.with_options(sensors=Sensors(q_std=2e-4, qd_std=1.0), seed=4)
    resp = controlarm.simulate(loop, grid(500), 0.5, **FAST)
    v = estimator_reference(resp.measurements[0], dt, fc, res)
    # the estimate as state: the value computed at sample k is stored at k + 1
    np.testing.assert_allclose(resp.states[2, 1:], v[:-1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(resp.outputs[2], 20.0 * (0.5 - res * np.floor(
        resp.measurements[0] / res + 0.5)) - 2.0 * v, atol=1e-10)  # fmt: skip


@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_estimator_is_exported(tmp_path):
    dt, fc, res = 0.002, 40.0, 2 * np.pi / 4096
    ctrl = sampled_pd(10.0, 3.0, dt, quantization=res, velocity_cutoff=fc)
    out = controlarm.export_c(ctrl, tmp_path, prefix="est")
    assert out.nstates == 3
    lib = tmp_path / "libest.so"
    subprocess.run(
        [CC, "-std=c99", "-O1", "-shared", "-fPIC", str(out.source), "-o", str(lib), "-lm"],
        check=True,
    )
    c = ctypes.CDLL(str(lib))
    one = ctypes.c_double * 1
    c.est_reset()
    qs = 0.4 * np.sin(30 * dt * np.arange(100))
    tau, got = one(), []
    for q in qs:
        c.est_step(one(0.0), one(q), one(123.0), tau)
        got.append(tau[0])
    v = estimator_reference(qs, dt, fc, res)
    want = 10.0 * (0.0 - res * np.floor(qs / res + 0.5)) - 3.0 * v
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


# -- chatter -------------------------------------------------------------------------


def test_torque_chatter_grows_with_velocity_noise(link):
    kd, K = 2.0, 4000
    loop = pd_loop(link, 20.0, kd)
    stds = []
    for sigma in (0.0, 0.01, 0.02, 0.04):
        noisy = loop.with_options(sensors=Sensors(qd_std=sigma), seed=9)
        tau = controlarm.simulate(noisy, grid(K), 0.0, **FAST).outputs[2]
        stds.append(tau.std())
    assert stds[0] == 0.0
    assert stds[1] < stds[2] < stds[3]
    # at rest the chatter is the derivative term's: kd sigma (the motion it causes is small)
    np.testing.assert_allclose(stds[1:], kd * np.array([0.01, 0.02, 0.04]), rtol=0.05)


def test_a_lower_estimator_cutoff_chatters_less(link):
    res, K = 2 * np.pi / 4096, 3000
    sens = Sensors(q_std=5e-4)
    out = {}
    for fc in (30.0, 300.0):
        ctrl = sampled_pd(20.0, 2.0, DT, quantization=res, velocity_cutoff=fc)
        loop = controlarm.closed_loop(link, ctrl).with_options(sensors=sens, seed=1)
        out[fc] = controlarm.simulate(loop, grid(K), 0.0, **FAST).outputs[2, 500:].std()
    assert out[30.0] < 0.5 * out[300.0], out


# -- determinism ---------------------------------------------------------------------


def test_deterministic_per_seed(link):
    loop = pd_loop(link).with_options(
        sensors=Sensors(q_std=1e-3, qd_std=0.02, q_correlation_time=0.01),
        timing=Timing(jitter=5e-5, computation_delay=2e-4),
    )
    T = grid(300)

    def run(seed):
        return controlarm.simulate(loop.with_options(seed=seed), T, 0.4, **FAST)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.outputs, b.outputs)
    np.testing.assert_array_equal(a.sample_times, b.sample_times)
    assert not np.array_equal(a.outputs, c.outputs)
    gen = np.random.default_rng(1)
    g1, g2 = run(gen), run(gen)  # a Generator is advanced by each simulation
    np.testing.assert_array_equal(g1.outputs, a.outputs)
    assert not np.array_equal(g2.outputs, a.outputs)


def test_batch_draws_one_realisation_per_simulation(link):
    loop = pd_loop(link).with_options(sensors=Sensors(qd_std=0.05), seed=8)
    T = grid(200)
    params = [{"pd.kp": 20.0}, {"pd.kp": 20.0}, {"pd.kp": 30.0}]
    rk4 = {"method": "rk4", "codegen": False}
    batch = controlarm.simulate_batch(loop, T, 0.4, params=params, **rk4)
    first = controlarm.simulate(loop, T, 0.4, params=params[0], **rk4)
    np.testing.assert_array_equal(batch.outputs[0], first.outputs)
    assert not np.array_equal(batch.outputs[0], batch.outputs[1])
    again = controlarm.simulate_batch(loop, T, 0.4, params=params, **rk4)
    np.testing.assert_array_equal(again.outputs, batch.outputs)
    stds = controlarm.simulate_batch(
        loop, T, 0.4, params=params, summary=lambda r: noise_of(r)[1].std(), **rk4
    ).summaries
    assert all(0.04 < s < 0.06 for s in stds)


# -- bad values ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Sensors(q_std=-0.1), r"q_std \(rad\) must be a non-negative.*-0\.1"),
        (lambda: Sensors(q_std=[0.1, -2]), r"q_std\[1\] \(link 2\) must be non-negative.*-2"),
        (lambda: Sensors(qd_std=[0.1, float("nan")]), r"qd_std\[1\].*finite.*nan"),
        (lambda: Sensors(qd_correlation_time=-1.0), r"qd_correlation_time.*-1\.0"),
        (lambda: Sensors(q_std="0.1"), r"q_std.*'0\.1'"),
        (lambda: Timing(jitter=-1e-4), r"jitter \(s\).*-0\.0001"),
        (lambda: Timing(computation_delay=float("inf")), r"computation_delay.*inf"),
        (lambda: Timing(jitter=1e-4, distribution="normal"), r"distribution.*'normal'"),
        (lambda: Timing(jitter=1e-4, distribution="gaussian", truncation=0.0), "truncation"),
    ],
)
def test_bad_values_are_named(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_values_against_the_loop(link):
    loop = pd_loop(link, dt=0.001)
    with pytest.raises(ValueError, match=r"computation_delay must be below one sample.*0\.001"):
        loop.with_options(timing=Timing(computation_delay=0.001))
    with pytest.raises(ValueError, match=r"jitter = 0\.0002 s.*reorder"):
        loop.with_options(timing=Timing(jitter=2e-4, distribution="gaussian"))
    with pytest.raises(ValueError, match=r"reorder.*= 0\.0011 must be below dt = 0\.001"):
        loop.with_options(timing=Timing(jitter=3e-4, computation_delay=5e-4))
    with pytest.raises(ValueError, match=r"q_std must have 1 entries.*got 3"):
        loop.with_options(sensors=Sensors(q_std=[0.1, 0.1, 0.1]))
    with pytest.raises(ValueError, match=r"seed.*-1"):
        loop.with_options(seed=-1)
    with pytest.raises(ValueError, match=r"seed.*1\.5"):
        loop.with_options(seed=1.5)
    with pytest.raises(TypeError, match="sensors must be a Sensors"):
        loop.with_options(sensors={"q_std": 0.1})
    with pytest.raises(ValueError, match=r"velocity_cutoff \(Hz\).*-5"):
        sampled_pd(1.0, 1.0, 0.001, velocity_cutoff=-5)
    with pytest.raises(ValueError, match=r"velocity_cutoff.*True"):
        controlarm.discretize(controlarm.pd(1.0, 1.0, n=1), 0.001, velocity_cutoff=True)


def test_jittered_law_uses_its_nominal_dt(link):
    # the integral grows by dt e_k with the nominal dt, whatever the actual interval
    ctrl = controlarm.discretize(controlarm.pid(20.0, 10.0, 2.0, n=1), DT)
    loop = controlarm.closed_loop(link, ctrl).with_options(
        timing=Timing(jitter=3e-4), sensors=Sensors(q_std=1e-3), seed=5
    )
    resp = controlarm.simulate(loop, grid(300), 0.5, **FAST)
    assert np.ptp(np.diff(resp.sample_times)) > 4e-4  # the intervals do vary
    e = 0.5 - resp.measurements[0]
    np.testing.assert_allclose(resp.states[2, 1:], DT * np.cumsum(e[:-1]), rtol=1e-12, atol=1e-15)
