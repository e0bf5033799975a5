"""The planar arm: physics invariants, an independent model, labels, errors."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import controlarm
from controlarm import ArmParams
from tests._sympy_arm import sympy_arm3


def random_params(n: int, rng: np.random.Generator) -> ArmParams:
    return ArmParams(
        masses=rng.uniform(0.5, 2.0, n),
        lengths=rng.uniform(0.2, 1.0, n),
        inertias=rng.uniform(0.0, 0.5, n),
        gravity=9.81,
    )


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_mass_matrix_spd_and_skew_symmetry(n):
    rng = np.random.default_rng(n)
    arm = controlarm.planar_arm(random_params(n, rng))
    Q = rng.uniform(-np.pi, np.pi, (40, n))
    Qd = rng.normal(size=(40, n))
    M = arm.mass_matrix(Q)
    assert_allclose(M, M.transpose(0, 2, 1), atol=1e-14)
    assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
    # dM/dt by central differences along qd (an independent derivative)
    eps = 1e-6
    Mdot = (arm.mass_matrix(Q + eps * Qd) - arm.mass_matrix(Q - eps * Qd)) / (2 * eps)
    N = Mdot - 2 * arm.coriolis_matrix(Q, Qd)
    assert_allclose(N + N.transpose(0, 2, 1), 0, atol=1e-7)
    # C qd from the matrix equals the vector form
    Cqd = np.einsum("kij,kj->ki", arm.coriolis_matrix(Q, Qd), Qd)
    assert_allclose(Cqd, arm.coriolis_vector(Q, Qd), atol=1e-12)


def test_matches_independent_sympy_model():
    rng = np.random.default_rng(7)
    p = random_params(3, rng).replace(friction=0.0)
    arm = controlarm.planar_arm(p)
    ref = sympy_arm3()
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.normal(size=3)
        args = (q, qd, p.masses, p.lengths, p.inertias, p.gravity)
        assert_allclose(arm.mass_matrix(q), ref["M"](*args), atol=1e-12, rtol=1e-12)
        assert_allclose(arm.coriolis_vector(q, qd), ref["h"](*args).ravel(), atol=1e-12)
        assert_allclose(arm.gravity(q), ref["G"](*args).ravel(), atol=1e-12, rtol=1e-12)
        assert_allclose(arm.energy(q, qd), ref["E"](*args), atol=1e-12, rtol=1e-12)


def test_paper_gravity_terms_reproduced(paper_arm):
    # eqs. (15)-(17) of the paper, typed from the print
    rng = np.random.default_rng(3)
    m, L, g = 1.0, 0.5, 9.81
    for q in rng.uniform(-np.pi, np.pi, (10, 3)):
        c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
        g1 = m * L * g * c1 + m * g * (L * c1 + L * c12) + m * g * (L * c1 + L * c12 + L * c123)
        g2 = m * g * L * c12 + m * g * (L * c12 + L * c123)
        g3 = m * L * g * c123
        assert_allclose(paper_arm.gravity(q), [g1, g2, g3], rtol=1e-13)


@pytest.mark.parametrize("n", [1, 3])
def test_forward_and_inverse_dynamics_are_inverse(n):
    rng = np.random.default_rng(10 + n)
    arm = controlarm.planar_arm(random_params(n, rng).replace(friction=rng.uniform(0, 1, n)))
    Q, Qd, Tau = (rng.normal(size=(30, n)) for _ in range(3))
    Qdd = arm.forward_dynamics(Q, Qd, Tau)
    assert_allclose(arm.inverse_dynamics(Q, Qd, Qdd), Tau, atol=1e-10)
    tau = arm.inverse_dynamics(Q[0], Qd[0], Qdd[0])
    assert tau.shape == (n,)


def test_gravity_torque_holds_arm_still(paper_arm):
    rng = np.random.default_rng(5)
    timepts = np.linspace(0, 2, 201)
    for q0 in rng.uniform(-np.pi, np.pi, (3, 3)):
        tau = paper_arm.gravity(q0)
        resp = controlarm.simulate(paper_arm, timepts, tau, np.r_[q0, 0, 0, 0])
        assert_allclose(resp.states[:3], np.repeat(q0[:, None], 201, axis=1), atol=1e-7)
        assert_allclose(paper_arm.forward_dynamics(q0, np.zeros(3), tau), 0, atol=1e-12)


def test_energy_conserved_without_friction_and_decreasing_with_it():
    timepts = np.linspace(0, 4, 801)
    p = ArmParams.paper()
    for friction, check in ((0.0, "conserved"), (0.3, "decreasing")):
        arm = controlarm.planar_arm(p.replace(friction=friction))
        resp = controlarm.simulate(
            arm, timepts, 0, [0.3, -0.2, 0.1, 0, 0, 0], rtol=1e-10, atol=1e-12
        )
        X = resp.states
        E = arm.energy(X[:3].T, X[3:].T)
        V = arm.energy(X[:3].T, np.zeros((801, 3)))
        scale = np.ptp(V)
        assert scale > 1.0  # the arm really fell
        if check == "conserved":
            # CVODES at rtol 1e-10 keeps the energy to well within 1e-6 of the exchange
            assert np.max(np.abs(E - E[0])) < 1e-6 * scale
        else:
            assert np.all(np.diff(E) <= 1e-7 * scale)
            assert E[-1] < E[0] - 0.1 * scale


def test_labels_and_shapes(paper_arm):
    assert isinstance(paper_arm, ct.NonlinearIOSystem)
    assert paper_arm.input_labels == ["tau[0]", "tau[1]", "tau[2]"]
    assert paper_arm.output_labels == ["q[0]", "q[1]", "q[2]", "qd[0]", "qd[1]", "qd[2]"]
    assert paper_arm.state_labels == paper_arm.output_labels
    assert paper_arm.name == "arm"
    assert set(paper_arm.params) == {f"arm.{k}" for k in ("m", "L", "J", "b", "payload", "g")}
    five = controlarm.planar_arm(random_params(5, np.random.default_rng(0)), name="big")
    assert five.ninputs == 5
    assert five.noutputs == 10
    assert five.nstates == 10
    assert five.mass_matrix(np.zeros(5)).shape == (5, 5)
    assert five.tip_jacobian(np.zeros(5)).shape == (2, 5)
    assert five.joint_positions([0.0] * 5).shape == (2, 5)
    # lists accepted, arrays returned
    assert isinstance(paper_arm.gravity([0, 0, 0]), np.ndarray)


def test_tip_jacobian_matches_finite_differences(paper_arm):
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, 3)
    eps = 1e-6
    fd = np.column_stack(
        [
            (
                paper_arm.joint_positions(q + eps * e)[:, -1]
                - paper_arm.joint_positions(q - eps * e)[:, -1]
            )
            / (2 * eps)
            for e in np.eye(3)
        ]
    )
    assert_allclose(paper_arm.tip_jacobian(q), fd, atol=1e-8)


def test_input_output_response_agrees_with_solve_ivp(paper_arm):
    ref = sympy_arm3()
    p = ArmParams.paper()
    tau = np.array([20.0, 5.0, 1.0])

    def rhs(t, x):
        q, qd = x[:3], x[3:]
        args = (q, qd, p.masses, p.lengths, p.inertias, p.gravity)
        qdd = np.linalg.solve(
            ref["M"](*args), tau - ref["h"](*args).ravel() - ref["G"](*args).ravel()
        )
        return np.r_[qd, qdd]

    timepts = np.linspace(0, 1.5, 151)
    x0 = [0.1, 0.2, -0.3, 0, 0, 0]
    sol = solve_ivp(rhs, (0, 1.5), x0, t_eval=timepts, rtol=1e-10, atol=1e-12)
    resp = ct.input_output_response(
        paper_arm,
        timepts,
        np.repeat(tau[:, None], 151, axis=1),
        x0,
        solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
    )
    assert_allclose(resp.states, sol.y, atol=1e-7)
    ours = controlarm.simulate(paper_arm, timepts, tau, x0, rtol=1e-10, atol=1e-12)
    assert_allclose(ours.states, sol.y, atol=1e-7)


def test_arm_composes_with_interconnect(paper_arm):
    # a python-control static gain as a PD controller, wired by signal name
    n = 3
    K = ct.ss(
        [],
        [],
        [],
        np.hstack([np.diag([200.0] * n), -np.diag([200.0] * n), -np.diag([40.0] * n)]),
        inputs=[f"q_ref[{i}]" for i in range(n)]
        + [f"q[{i}]" for i in range(n)]
        + [f"qd[{i}]" for i in range(n)],
        outputs=[f"tau[{i}]" for i in range(n)],
        name="K",
    )
    loop = ct.interconnect(
        [paper_arm, K],
        inputs=[f"q_ref[{i}]" for i in range(n)],
        outputs=[f"q[{i}]" for i in range(n)],
    )
    timepts = np.linspace(0, 3, 301)
    r1 = ct.input_output_response(loop, timepts, 0.5, 0)
    r2 = controlarm.simulate(loop, timepts, 0.5, 0)
    assert_allclose(r1.outputs, r2.outputs, atol=1e-4)
    assert r2.output_labels == r1.output_labels
    # a PD without gravity compensation leaves a steady-state error below the set-point
    assert np.all(r2.outputs[:, -1] < 0.5)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"masses": [1, 0, 1]}, r"masses\[1\] \(link 2\) must be positive, got 0"),
        ({"lengths": [0.5, -0.5, 0.5]}, r"lengths\[1\] \(link 2\) must be positive, got -0.5"),
        ({"inertias": [0.5, 0.5, -1]}, r"inertias\[2\] \(link 3\) must be non-negative"),
        ({"friction": [0, -0.1, 0]}, r"friction\[1\] \(link 2\) must be non-negative"),
        ({"masses": [1, float("nan"), 1]}, r"masses\[1\] \(link 2\) must be finite, got nan"),
        ({"lengths": [0.5, float("inf"), 0.5]}, r"lengths\[1\] .* finite, got inf"),
        ({"masses": [1, 1]}, r"masses must have 3 entries .*got 2"),
        ({"inertias": [0.5] * 4}, r"inertias must have 3 entries .*got 4"),
        ({"gravity": float("nan")}, r"gravity must be finite, got nan"),
        ({"payload": -1.0}, r"payload must be finite and non-negative, got -1.0"),
        ({"lengths": []}, r"at least one entry"),
        ({"masses": "111"}, r"masses must be a sequence of numbers, one per link, got '111'"),
        ({"inertias": b"000"}, r"inertias must be a sequence of numbers"),
    ],
)
def test_bad_params_are_rejected(changes, match):
    with pytest.raises(ValueError, match=match):
        ArmParams.paper().replace(**changes)


def test_bad_factory_arguments():
    with pytest.raises(ValueError, match=r"model must be one of .*got 'lagrnge'.*'lagrange'"):
        controlarm.planar_arm(model="lagrnge")
    with pytest.raises(ValueError, match="3-link"):
        controlarm.planar_arm(ArmParams(masses=[1], lengths=[1], inertias=[0]), model="paper")
    with pytest.raises(TypeError, match="ArmParams"):
        controlarm.planar_arm({"masses": [1]})
    with pytest.raises(TypeError):
        controlarm.planar_arm(nmae="x")
    with pytest.raises(ValueError, match=r"unknown ArmParams field 'mass'.*'masses'"):
        ArmParams.paper().replace(mass=[1, 1, 1])
    arm = controlarm.planar_arm()
    with pytest.raises(ValueError, match=r"q must have shape \(3,\)"):
        arm.mass_matrix([0, 0])


def test_paper_table2():
    p = ArmParams.paper()
    assert p.n_links == 3
    assert p.masses == (1.0,) * 3
    assert p.lengths == (0.5,) * 3
    assert p.inertias == (0.5,) * 3
    assert p.gravity == 9.81
    assert p.friction == (0.0,) * 3
    assert p.payload == 0.0
    with pytest.raises(AttributeError):
        p.gravity = 1.0  # frozen


def test_payload_adds_tip_mass():
    p = ArmParams.paper()
    heavy = controlarm.planar_arm(p.replace(payload=2.0))
    same = controlarm.planar_arm(p.replace(masses=(1.0, 1.0, 3.0)))
    q = np.array([0.3, -0.4, 0.5])
    assert_allclose(heavy.mass_matrix(q), same.mass_matrix(q), rtol=1e-14)
    assert_allclose(heavy.gravity(q), same.gravity(q), rtol=1e-14)


def test_solve_spd_is_a_linear_solve():
    import casadi as ca

    from controlarm.arm._linalg import solve_spd

    rng = np.random.default_rng(7)
    for n in (1, 2, 4, 9):
        A = rng.normal(size=(n, n))
        M = A @ A.T + n * np.eye(n)
        b = rng.normal(size=n)
        Ms, bs = ca.SX.sym("M", n, n), ca.SX.sym("b", n)
        f = ca.Function("f", [Ms, bs], [solve_spd(Ms, bs)])
        assert_allclose(np.array(f(M, b)).ravel(), np.linalg.solve(M, b), rtol=1e-12)


@pytest.mark.parametrize("n", [7, 10])
def test_dynamics_of_a_long_arm_stay_small(n):
    # what the simulator compiles is the forward dynamics and its Jacobian (for CVODES);
    # an expanded symbolic solve made them grow about as n^4 (7 links: 18,656 operations
    # for qdd, 10 links: minutes of C compiler); an LDL^T solve and C qd from the
    # Lagrangian's derivatives keep them near n^3
    import casadi as ca

    from controlarm.arm import lagrange_model
    from controlarm.arm._lagrange import theta_symbols

    model = lagrange_model(n)
    fd = model.forward_dynamics
    assert fd.n_instructions() < 5 * n**3  # 10 links: 3,400 (68,116 before)
    q, qd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "tau"))
    th = ca.vertcat(*theta_symbols(n).values())
    qdd = fd(q, qd, tau, th)
    jac = ca.Function("j", [q, qd, tau, th], [ca.jacobian(qdd, ca.vertcat(q, qd))])
    assert jac.n_instructions() < 60 * n**3  # 10 links: 47,705 (941,093 before)


@pytest.mark.filterwarnings("ignore::controlarm.blocks._codegen.CodegenNotice")
def test_a_seven_link_loop_compiles_and_agrees_with_the_virtual_machine(tmp_path, monkeypatch):
    from controlarm.blocks import _codegen

    if _codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")
    monkeypatch.setattr(_codegen, "CACHE_DIR", tmp_path)
    n = 7
    arm = controlarm.planar_arm(ArmParams(masses=[1.0] * n, lengths=[0.5] * n, inertias=[0.1] * n))
    loop = controlarm.closed_loop(arm, controlarm.pid(kp=[50.0] * n, ki=[10.0] * n, kd=[20.0] * n))
    T = np.linspace(0, 1, 101)
    c = controlarm.simulate(loop, T, 0.5, rtol=1e-10, atol=1e-10)
    vm = controlarm.simulate(loop, T, 0.5, rtol=1e-10, atol=1e-10, codegen=False)
    assert_allclose(c.outputs, vm.outputs, atol=1e-7)
