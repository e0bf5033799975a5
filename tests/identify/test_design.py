"""excitation(): at rest, within the limits, better conditioned than its start, the
figures it reports recomputed independently, and the table a robot takes.

Independent references: the limits and rest conditions on a grid of 4001 points
(neither the NLP's nor the check grid), the torques by ``arm.inverse_dynamics``, the
condition number by ``numpy.linalg.cond`` of a regressor stacked here from
``base_parameters`` and the friction columns written out, the surrogate by numpy's
``slogdet``.
"""

import numpy as np
import pytest

import controlarm
from controlarm import ArmParams, planar_arm
from controlarm.arm import base_parameters
from controlarm.identify import Excitation, FourierReference, excitation

PERIODS = 15  # of the design fixture, in the held-out log
SMALL = {"period": 4.0, "harmonics": 3, "max_iter": 300}


@pytest.fixture(scope="module")
def paper():
    return planar_arm()


@pytest.fixture(scope="module")
def design(paper):
    return excitation(paper, qd_max=[1.5, 2.0, 2.5], qdd_max=6.0, q_min=-1.0, q_max=1.2, **SMALL)


def _dense(exc, count=4001):
    t = np.linspace(0.0, exc.period, count)
    return t, *(v.T for v in exc.evaluate(t))


def test_a_reference_at_rest_within_the_limits(design):
    assert isinstance(design, Excitation)
    assert isinstance(design, FourierReference)
    assert design.success, design.message
    _, q, qd, qdd = _dense(design)
    for v in (qd, qdd):  # at rest at the start and at the end of the period
        np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(q[0], q[-1], atol=1e-12)
    assert np.all(np.abs(qd) <= np.array([1.5, 2.0, 2.5]) * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= 6.0 * (1 + 1e-6))
    assert np.all((q >= -1.0 - 1e-6) & (q <= 1.2 + 1e-6))
    # the limits are used: a velocity bound is (nearly) reached somewhere
    assert np.max(np.abs(qd) / np.array([1.5, 2.0, 2.5])) > 0.9


def _stacked(arm, q, qd, qdd):
    """The identification regressor written out: base, sign(qd) per joint, offsets."""
    Yb = base_parameters(arm).regressor(q, qd, qdd)
    N, n = q.shape
    dry = np.einsum("ki,ij->kij", np.sign(qd), np.eye(n))
    return np.concatenate([Yb, dry, np.broadcast_to(np.eye(n), (N, n, n))], 2).reshape(N * n, -1)


def test_condition_numbers_recomputed_and_improved(paper, design):
    M = 10 * 20 * 3  # the check grid: ten times the design grid of 20 per harmonic
    t = np.arange(M) * design.period / M
    q, qd, qdd = (v.T for v in design.evaluate(t))
    A = _stacked(paper, q, qd, qdd)
    expected = np.linalg.cond(A / np.linalg.norm(A, axis=0))
    assert design.condition == pytest.approx(expected, rel=1e-9)
    assert design.condition < 0.5 * design.start_condition
    assert 0 <= design.objective < design.start_objective


def test_the_surrogate_is_minus_the_log_det_of_the_correlation(paper, design):
    M = 20 * 3
    t = np.arange(M) * design.period / M
    q, qd, qdd = (v.T for v in design.evaluate(t))
    Yb = base_parameters(paper).regressor(q, qd, qdd)
    n = 3
    dry = np.einsum("ki,ij->kij", np.tanh(qd / 0.05), np.eye(n))
    W = np.concatenate([Yb, dry, np.broadcast_to(np.eye(n), (M, n, n))], 2).reshape(M * n, -1)
    G = W.T @ W
    C = G / np.sqrt(np.outer(np.diag(G), np.diag(G)))
    assert design.objective == pytest.approx(-np.linalg.slogdet(C)[1], rel=1e-8)


def test_torque_limits_and_a_start_position():
    arm = planar_arm(ArmParams(masses=[1.0, 0.8], lengths=[0.5, 0.4], inertias=[0.1, 0.05]))
    tau_max = np.array([20.0, 5.5])  # the free design's peaks are about 28 and 7.4 N m
    exc = excitation(arm.scaled(damping=1.0), tau_max=tau_max, start=[0.2, -0.1], **SMALL)
    assert exc.success, exc.message
    _, q, qd, qdd = _dense(exc)
    assert np.all(np.abs(arm.inverse_dynamics(q, qd, qdd)) <= tau_max * (1 + 1e-3))
    np.testing.assert_allclose(q[0], [0.2, -0.1], atol=1e-9)
    assert max(dict(exc.margins)["tau"]) <= 1 + 1e-6


def test_it_drives_a_closed_loop(paper, design):
    # computed torque on the arm itself: it tracks q_ref with qd_ref and qdd_ref exactly
    loop = controlarm.closed_loop(paper, controlarm.computed_torque(paper, 100.0, 20.0))
    t = np.linspace(0, design.period, 201)
    U = design.inputs_for(loop, t)
    np.testing.assert_allclose(U[:3], design(t))
    x0 = np.concatenate([design([0.0])[:, 0], np.zeros(3)])  # at rest at the start
    response = controlarm.simulate(loop, t, U, x0, codegen=False)
    # within the error of the inputs' linear interpolation between the 201 samples (2e-4)
    assert np.max(np.abs(response.outputs[:3] - design(t))) < 1e-3


def test_the_table_for_a_robot(design, tmp_path):
    path = design.write_csv(tmp_path / "exc.csv", rate=50.0, periods=2)
    data = np.genfromtxt(path, delimiter=",", names=True)
    names = ["t", *(f"{k}{i}" for k in ("q", "qd", "qdd") for i in range(3))]
    assert list(data.dtype.names) == names  # genfromtxt drops the brackets
    assert data.size == 2 * 4 * 50 + 1
    np.testing.assert_allclose(data["t"][-1], 8.0)
    q = design(data["t"])
    np.testing.assert_allclose(np.stack([data[f"q{i}"] for i in range(3)]), q, rtol=1e-15)
    with pytest.raises(FileExistsError):
        design.write_csv(path)
    with open(path) as fh:
        assert fh.readline().strip() == "t,q[0],q[1],q[2],qd[0],qd[1],qd[2],qdd[0],qdd[1],qdd[2]"


def test_messages(paper):
    with pytest.raises(ValueError, match="period must be positive"):
        excitation(paper, period=0.0)
    with pytest.raises(ValueError, match="harmonics must be a positive integer, got 0"):
        excitation(paper, harmonics=0)
    with pytest.raises(ValueError, match="qd_max must be positive"):
        excitation(paper, qd_max=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="q_min must be below q_max"):
        excitation(paper, q_min=1.0, q_max=0.5)
    with pytest.raises(ValueError, match=r"samples must be an integer >= 20"):
        excitation(paper, samples=3)
    with pytest.raises(ValueError, match="rate must be positive"):
        excitation(paper, max_iter=1, **{k: v for k, v in SMALL.items() if k != "max_iter"}).table(
            rate=0.0
        )


def test_the_designed_log_identifies_a_held_out_arm_issue_26(paper, design):
    """The issue's done-when on the designed trajectory (CI-sized: 15 periods of 4 s at
    500 Hz): masses and inertias moved 20 %, friction added, a 17-bit encoder, torque
    noise of 1 % of the peak torque, qd and qdd not logged. The loosest target is
    joint 2's viscous friction: its standard deviation is 1.7 % here, the 5 % target
    about 3 of them (seeded: not flaky)."""
    true = planar_arm(
        ArmParams.paper().replace(
            masses=(1.2, 0.8, 1.2),
            inertias=(0.4, 0.6, 0.4),
            friction=(0.5, 0.3, 0.2),
            coulomb=(1.0, 0.5, 0.3),
        )
    )
    rng = np.random.default_rng(26)
    t = np.arange(0.0, PERIODS * design.period, 0.002)
    q, qd, qdd = (v.T for v in design.evaluate(t))
    tau = true.inverse_dynamics(q, qd, qdd) - true.friction_torque(qd)
    tau += true.friction_torque(qd, form="exact")
    sigma = 0.01 * np.max(np.abs(tau), axis=0)
    step = 2 * np.pi / 2**17
    log = {
        "t": t,
        "q": np.round(q / step) * step,
        "tau": tau + sigma * rng.standard_normal(q.shape),
    }
    result = controlarm.identify(paper, log)  # type: ignore[operator]
    assert result.success, result.message
    p = result.arm.arm_params
    np.testing.assert_allclose(p.masses, (1.2, 0.8, 1.2), rtol=0.02)
    np.testing.assert_allclose(p.friction, (0.5, 0.3, 0.2), rtol=0.05)
    np.testing.assert_allclose(p.coulomb, (1.0, 0.5, 0.3), rtol=0.05)
    # an unseen trajectory with fresh noise: measured minus predicted is the noise
    unseen = controlarm.identify.fourier_reference(3, period=3.0, harmonics=3, amplitude=0.4)
    tu = np.arange(0.0, 6.0, 0.002)
    qu, qdu, qddu = (v.T for v in unseen.evaluate(tu))
    want = true.inverse_dynamics(qu, qdu, qddu) - true.friction_torque(qdu)
    want += true.friction_torque(qdu, form="exact") + sigma * rng.standard_normal(qu.shape)
    rms = np.sqrt(np.mean((want - result.predict(qu, qdu, qddu)) ** 2, axis=0))
    assert np.all(rms < 1.2 * sigma)
