"""Exact linearisation: by hand on a pendulum, against finite differences, labels kept.

Tolerances. controlarm's Jacobians are CasADi's symbolic derivatives, exact to
rounding: against a formula derived by hand they agree to ``1e-12`` relative.
``control.linearize`` takes forward differences with ``eps = 1e-6``, whose
truncation error is ``eps |f''| / 2`` (about ``1e-5`` for the paper arm, whose
second derivatives are O(10)) plus a rounding error ``1e-16 |f| / eps``
(about ``1e-8``): agreement to ``2e-5 (1 + |A|)`` is its accuracy, not a loose
bound. Central differences of our own with ``h = 1e-5`` are accurate to
``h^2 |f'''| / 6 + 1e-16 |f| / h``, about ``1e-9``: agreement to ``1e-7``.
"""

import control as ct
import numpy as np
import pytest

import controlarm
from controlarm import ArmParams
from controlarm.analysis import linearize, operating_point
from controlarm.simulation._methods import RK4

M, L, J, G = 1.0, 0.5, 0.05, 9.81  # the pendulum
INERTIA = M * L**2 + J


@pytest.fixture(scope="module")
def pendulum():
    return controlarm.planar_arm(ArmParams(masses=[M], lengths=[L], inertias=[J]))


@pytest.fixture(scope="module")
def pid():
    return controlarm.pid(**controlarm.PAPER_GAINS["pid"])


def _central(f, x0, h=1e-5):
    """Central-difference Jacobian of ``f`` at ``x0``."""
    cols = []
    for j in range(x0.size):
        dx = np.zeros(x0.size)
        dx[j] = h
        cols.append((np.asarray(f(x0 + dx)) - np.asarray(f(x0 - dx))) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("q", [-2.0, 0.0, 0.7, np.pi / 2])
def test_pendulum_by_hand(pendulum, q):
    # point mass at the tip, q from the horizontal, gravity along -y:
    # (m L^2 + J) qdd + m g L cos q = tau, so d qdd / dq = m g L sin q / (m L^2 + J)
    op = operating_point(pendulum, [q])
    assert op.tau == pytest.approx([M * G * L * np.cos(q)], rel=1e-12, abs=1e-12)
    lin = linearize(pendulum, op.x, op.u)
    A = [[0.0, 1.0], [M * G * L * np.sin(q) / INERTIA, 0.0]]
    np.testing.assert_allclose(lin.A, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lin.B, [[0.0], [1.0 / INERTIA]], rtol=1e-12)
    np.testing.assert_array_equal(lin.C, np.eye(2))
    np.testing.assert_array_equal(lin.D, np.zeros((2, 1)))


def test_pendulum_away_from_rest_and_with_params(pendulum):
    # moving, with a torque that does not hold it: A depends on q only, B on the mass
    lin = linearize(pendulum, [0.3, 2.0], [1.5], params={"arm.m": 2.0})
    inertia = 2.0 * L**2 + J
    assert lin.A[1, 0] == pytest.approx(2.0 * G * L * np.sin(0.3) / inertia, rel=1e-12)
    assert lin.B[1, 0] == pytest.approx(1.0 / inertia, rel=1e-12)


def test_labels_and_timebase_are_kept(paper_arm):
    lin = linearize(paper_arm, np.zeros(6), 0.0)
    assert lin.input_labels == paper_arm.input_labels
    assert lin.output_labels == paper_arm.output_labels
    assert lin.state_labels == paper_arm.state_labels
    assert lin.name == "arm$linearized"
    assert lin.isctime()
    assert not lin.isdtime(strict=True)
    assert linearize(paper_arm, np.zeros(6), 0.0, name="P").name == "P"


def test_arm_agrees_with_control_linearize_and_central_differences(paper_arm):
    rng = np.random.default_rng(3)
    x0 = np.concatenate([rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2, 2, 3)])
    u0 = rng.uniform(-20, 20, 3)
    lin = linearize(paper_arm, x0, u0)
    fd = ct.linearize(paper_arm, x0, u0)  # forward differences, names dropped
    for ours, theirs in ((lin.A, fd.A), (lin.B, fd.B)):
        np.testing.assert_allclose(ours, theirs, atol=2e-5 * (1 + np.abs(ours).max()))
    assert fd.state_labels != lin.state_labels  # python-control names them x[i]: ours kept

    def rhs(x):
        return paper_arm.dynamics(0.0, x, u0)

    np.testing.assert_allclose(lin.A, _central(rhs, x0), atol=1e-7)
    np.testing.assert_allclose(
        lin.B, _central(lambda u: paper_arm.dynamics(0.0, x0, u), u0), atol=1e-7
    )


def test_pid_by_hand(pid):
    kp, ki, kd = (np.array(controlarm.PAPER_GAINS["pid"][k]) for k in ("kp", "ki", "kd"))
    lin = linearize(pid, np.zeros(3), np.ones(9))
    # xi' = q_ref - q; tau = kp (q_ref - q) + ki xi - kd qd; inputs q_ref, q, qd
    eye, zero = np.eye(3), np.zeros((3, 3))
    np.testing.assert_array_equal(lin.A, zero)
    np.testing.assert_array_equal(lin.B, np.hstack([eye, -eye, zero]))
    np.testing.assert_array_equal(lin.C, np.diag(ki))
    np.testing.assert_array_equal(lin.D, np.hstack([np.diag(kp), -np.diag(kp), -np.diag(kd)]))
    assert lin.state_labels == ["xi[0]", "xi[1]", "xi[2]"]
    assert lin.input_labels == pid.input_labels


def test_sampled_controller_is_discrete_and_its_quantiser_unit_gain():
    kp, ki, kd = 90.0, 2.0, 15.0
    ctrl = controlarm.discretize(controlarm.pid(kp, ki, kd, n=1), 0.01, quantization=1e-3)
    lin = linearize(ctrl, [0.4], [0.2, 0.1, 0.0])
    assert lin.dt == 0.01
    # forward Euler: z+ = z + dt (q_ref - q); the quantiser's derivative is 0 a.e.,
    # its unit-gain average keeps the loop closed
    np.testing.assert_allclose(lin.A, [[1.0]])
    np.testing.assert_allclose(lin.B, [[0.01, -0.01, 0.0]])
    np.testing.assert_allclose(lin.C, [[ki]])
    np.testing.assert_allclose(lin.D, [[kp, -kp, -kd]])


def test_closed_loop_agrees_with_control_linearize(paper_arm, pid):
    loop = controlarm.closed_loop(paper_arm, pid)
    q = np.array([0.3, -0.5, 1.0])
    op = operating_point(paper_arm, q)
    x0 = np.concatenate([op.x, op.tau / np.array(controlarm.PAPER_GAINS["pid"]["ki"])])
    lin = linearize(loop, x0, q)
    assert lin.state_labels == loop.state_labels
    assert lin.output_labels == loop.output_labels
    assert np.abs(loop.dynamics(0.0, x0, q)).max() < 1e-9  # at rest: an equilibrium
    fd = ct.linearize(loop, x0, q)
    for ours, theirs in ((lin.A, fd.A), (lin.B, fd.B), (lin.C, fd.C), (lin.D, fd.D)):
        np.testing.assert_allclose(ours, theirs, atol=2e-5 * (1 + np.abs(ours).max()))
    assert np.linalg.eigvals(lin.A).real.max() < 0  # the paper's PID holds this pose


def test_sampled_loop_agrees_with_the_simulated_sample_map(paper_arm):
    # the loop's own per-sample map (the arm integrated over the sample with the torque
    # held, 40 RK4 steps: an error of (h |lambda|)^4 / 120, below 1e-12), differentiated
    # by central differences: agreement to 1e-7
    ctrl = controlarm.pid(**controlarm.PAPER_GAINS["pid"], dt=0.01)
    loop = controlarm.closed_loop(paper_arm, ctrl)
    q = np.array([0.3, -0.5, 1.0])
    op = operating_point(paper_arm, q)
    x0 = np.concatenate([op.x, op.tau / np.array(controlarm.PAPER_GAINS["pid"]["ki"])])
    lin = linearize(loop, x0, q)
    assert lin.dt == 0.01
    assert lin.state_labels == loop.state_labels
    assert lin.input_labels == loop.input_labels
    assert lin.output_labels == loop.output_labels
    step = loop.sample_function(RK4(substeps=40), codegen=False)
    pa, pc = loop.param_vectors(None)

    def next_state(x):
        return np.asarray(step(x, q, pa, pc)[0]).ravel()

    np.testing.assert_allclose(next_state(x0), x0, atol=1e-12)  # an equilibrium
    np.testing.assert_allclose(lin.A, _central(next_state, x0, h=1e-6), atol=1e-7)
    B = _central(lambda r: np.asarray(step(x0, r, pa, pc)[0]).ravel(), q, h=1e-6)
    np.testing.assert_allclose(lin.B, B, atol=1e-7)
    with pytest.raises(ValueError, match="equilibrium"):
        linearize(loop, np.concatenate([op.x, np.zeros(3)]), q)  # gravity not held


def test_operating_point_is_the_gravity_torque(paper_arm):
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, (5, 3)):
        op = operating_point(paper_arm, q)
        np.testing.assert_allclose(op.tau, paper_arm.gravity(q), rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(op.x, np.concatenate([q, np.zeros(3)]))
        assert op.u is op.tau
        assert np.abs(paper_arm.dynamics(0.0, op.x, op.tau)).max() < 1e-10
    assert not op.tau.flags.writeable
    np.testing.assert_allclose(operating_point(paper_arm, q, params={"arm.g": 0.0}).tau, 0.0)


def test_errors_name_the_argument_and_the_value(paper_arm):
    with pytest.raises(ValueError, match=r"x0 must have 6 entries.*\(3,\)"):
        linearize(paper_arm, np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="u0 must be finite"):
        linearize(paper_arm, np.zeros(6), [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"unknown parameter key 'arm\.mass'"):
        linearize(paper_arm, np.zeros(6), 0.0, params={"arm.mass": 1.0})
    with pytest.raises(TypeError, match="StateSpace"):
        linearize(ct.ss([[0.0]], [[1.0]], [[1.0]], 0), [0.0], [0.0])
    with pytest.raises(ValueError, match="q must have 3 entries"):
        operating_point(paper_arm, [0.0, 0.0])


def test_a_quantised_law_with_a_velocity_estimator_keeps_the_estimator():
    """The quantiser is linearised as a gain of one: the law without it, estimator kept."""
    import controlarm

    pd = controlarm.pd(kp=100.0, kd=10.0, n=3)
    quantised = controlarm.discretize(pd, 0.002, quantization=1e-4, velocity_cutoff=50.0)
    plain = controlarm.discretize(pd, 0.002, velocity_cutoff=50.0)
    la = linearize(quantised, np.zeros(quantised.nstates), np.zeros(quantised.ninputs))
    lb = linearize(plain, np.zeros(plain.nstates), np.zeros(plain.ninputs))
    assert la.nstates == lb.nstates == quantised.nstates
    for m in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(la, m), getattr(lb, m))
