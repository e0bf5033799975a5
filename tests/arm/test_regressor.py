"""The inverse-dynamics regressor: Y @ pi is the arm's inverse dynamics, Pinocchio's
regressor column by column, and the planar arm's base parameters derived by hand.

Tolerances: ``Y`` and ``arm.inverse_dynamics`` are two exact derivations of one
model evaluated in double precision (different expression graphs), so they
agree to round-off, about ``1e-15`` relative to the largest torque; ``1e-10``
(the issue's figure) leaves five orders of margin and still fails on any
wrong term (a missing Coriolis term or a wrong lever arm is of order one).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.arm import (
    base_parameters,
    parameter_names,
    parameter_vector,
    regressor,
    sample_urdf,
    urdf_arm,
)

SEED = 26
RTOL = 1e-10  # relative to the largest torque: see the module docstring


@pytest.fixture(scope="module")
def paper():
    return controlarm.planar_arm()


@pytest.fixture(scope="module")
def odd_planar():
    """Unequal links, friction, a payload and other gravity: nothing cancels by symmetry."""
    params = ArmParams(
        masses=(2.0, 1.3, 0.7),
        lengths=(0.4, 0.3, 0.2),
        inertias=(0.2, 0.1, 0.05),
        friction=(0.5, 0.3, 0.1),
        payload=0.25,
        gravity=9.0,
    )
    return controlarm.planar_arm(params)


@pytest.fixture(scope="module")
def arm6():
    pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")
    return urdf_arm(sample_urdf("arm6"), payload=0.3)


@pytest.fixture(scope="module")
def arm7():
    pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")
    return urdf_arm(sample_urdf("arm7"), tip_link="hand")


def states(n, count=40, seed=SEED):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, (count, n)),
        2 * rng.standard_normal((count, n)),
        5 * rng.standard_normal((count, n)),
    )


def assert_torques(got, want):
    assert_allclose(got, want, rtol=0, atol=RTOL * np.max(np.abs(want)))


# -- Y @ pi is the inverse dynamics ----------------------------------------------
@pytest.mark.parametrize("which", ["paper", "odd_planar", "arm6", "arm7"])
def test_regressor_reproduces_inverse_dynamics(which, request):
    arm = request.getfixturevalue(which)
    Q, Qd, Qdd = states(arm.n_links)
    Y = regressor(arm, Q, Qd, Qdd)
    assert Y.shape == (len(Q), arm.n_links, 11 * arm.n_links)
    assert_torques(Y @ parameter_vector(arm), arm.inverse_dynamics(Q, Qd, Qdd))
    # one point at a time is the same function
    assert_allclose(regressor(arm, Q[3], Qd[3], Qdd[3]), Y[3], rtol=0, atol=0)


def test_stacked_rows_are_sample_major(paper):
    Q, Qd, Qdd = states(3, count=7)
    W = regressor(paper, Q, Qd, Qdd, stacked=True)
    assert W.shape == (21, 33)
    assert_allclose(W, regressor(paper, Q, Qd, Qdd).reshape(21, 33), rtol=0, atol=0)
    tau = paper.inverse_dynamics(Q, Qd, Qdd)
    assert_torques(W @ parameter_vector(paper), tau.reshape(-1))


def test_many_samples_cross_the_chunks(paper):
    """More samples than one mapped call takes (256), with a remainder: every row is right."""
    Q, Qd, Qdd = states(3, count=600)
    Y = regressor(paper, Q, Qd, Qdd)
    assert_torques(Y @ parameter_vector(paper), paper.inverse_dynamics(Q, Qd, Qdd))
    assert_allclose(Y[-1], regressor(paper, Q[-1], Qd[-1], Qdd[-1]), rtol=0, atol=0)


def test_a_single_point_broadcasts_against_a_batch(paper):
    Q, Qd, Qdd = states(3, count=5)
    Y = regressor(paper, Q, Qd[0], Qdd)
    assert_allclose(Y[2], regressor(paper, Q[2], Qd[0], Qdd[2]), rtol=0, atol=0)


@settings(max_examples=20, deadline=None)
@given(
    mass=st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3),
    inertia=st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3),
    length=st.lists(st.floats(0.3, 3.0), min_size=3, max_size=3),
    payload=st.floats(0.0, 2.0),
)
def test_planar_parameters_follow_the_arm(paper, mass, inertia, length, payload):
    """Y depends on the lengths, pi on the masses and inertias: both follow a scaled arm."""
    arm = paper.scaled(mass=mass, inertia=inertia, length=length, payload=payload)
    Q, Qd, Qdd = states(3, count=5)
    assert_torques(
        regressor(arm, Q, Qd, Qdd) @ parameter_vector(arm), arm.inverse_dynamics(Q, Qd, Qdd)
    )


@settings(max_examples=15, deadline=None)
@given(
    factors=st.lists(st.floats(0.5, 2.0), min_size=4, max_size=4),
    payload=st.floats(0.0, 1.0),
)
def test_chain_parameters_follow_the_arm(arm6, factors, payload):
    mass, com, inertia, damping = factors
    arm = arm6.scaled(mass=mass, com=com, inertia=inertia, damping=damping, payload=payload)
    Q, Qd, Qdd = states(6, count=5)
    assert_torques(
        regressor(arm, Q, Qd, Qdd) @ parameter_vector(arm), arm.inverse_dynamics(Q, Qd, Qdd)
    )


def test_mjcf_arm(arm6):
    pytest.importorskip("mujoco", reason="mjcf_arm needs the mjcf extra (mujoco)")
    arm = controlarm.arm.mjcf_arm(sample_urdf("arm6"))
    Q, Qd, Qdd = states(6, count=10)
    assert_torques(
        regressor(arm, Q, Qd, Qdd) @ parameter_vector(arm), arm.inverse_dynamics(Q, Qd, Qdd)
    )


# -- the parameters ------------------------------------------------------------------
def test_names_and_the_planar_vector(odd_planar):
    names = parameter_names(odd_planar)
    assert names[:10] == tuple(
        f"link1.{p}" for p in ("m", "mx", "my", "mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
    )
    assert names[30:] == ("joint1.b", "joint2.b", "joint3.b")
    pi = dict(zip(names, parameter_vector(odd_planar), strict=True))
    # link 3 carries the payload at its end: 0.95 kg at 0.2 m, J = 0.05 as a lamina
    assert pi["link3.m"] == pytest.approx(0.95)
    assert pi["link3.mx"] == pytest.approx(0.95 * 0.2)
    assert pi["link3.Izz"] == pytest.approx(0.05 + 0.95 * 0.2**2)
    assert pi["link3.Iyy"] == pytest.approx(0.025 + 0.95 * 0.2**2)
    assert pi["link3.Ixx"] == pytest.approx(0.025)
    assert pi["link2.my"] == pi["link2.mz"] == pi["link2.Ixy"] == 0
    assert [pi[f"joint{i}.b"] for i in (1, 2, 3)] == [0.5, 0.3, 0.1]
    assert parameter_names(ArmParams.paper()) == parameter_names(controlarm.planar_arm())


def test_out_of_plane_columns_are_zero(odd_planar):
    """Only m, mx, my, Izz of a planar link move its torques (link 1's mass: its origin
    is fixed)."""
    Y = regressor(odd_planar, *states(3, count=10), stacked=True)
    zero = [0] + [10 * i + k for i in range(3) for k in (3, 4, 5, 6, 7, 8)]
    assert np.all(Y[:, zero] == 0)
    assert np.all(np.linalg.norm(Y[:, [k for k in range(33) if k not in zero]], axis=0) > 0.1)


# -- Pinocchio ---------------------------------------------------------------------------
# Pinocchio's dynamic parameters are [m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] about the
# joint frame's origin: ours with Ixz and Iyy swapped
PIN_ORDER = [0, 1, 2, 3, 4, 5, 7, 6, 8, 9]


@pytest.mark.parametrize(("which", "urdf"), [("arm6", "arm6"), ("arm7", "arm7")])
def test_against_pinocchio(which, urdf, request):
    """Column by column after the order is aligned, and torques with the URDF's damping."""
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pin) is the test reference")
    arm = request.getfixturevalue(which)
    full = pin.buildModelFromUrdf(str(sample_urdf(urdf)))
    # arm7 ends at the hand: its fingers are locked (at 0) and merged, in both
    lock = [full.getJointId(j) for j in list(full.names)[1:] if j not in arm.joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = model.createData()
    assert list(model.names)[1:] == list(arm.joint_names)
    n = arm.n_links
    cols = np.concatenate([10 * i + np.array(PIN_ORDER) for i in range(n)])
    # the same parameters: Pinocchio's inertias are the URDF's (without our payload)
    plain = arm.scaled(payload=-arm.payload)
    pin_pi = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, n + 1)])
    assert_allclose(parameter_vector(plain)[: 10 * n], pin_pi[cols], rtol=0, atol=1e-12)
    Q, Qd, Qdd = states(n, count=20)
    Y = regressor(arm, Q, Qd, Qdd)
    for k in range(len(Q)):
        qp = np.concatenate(
            [
                [np.cos(qi), np.sin(qi)] if j.nq == 2 else [qi]
                for j, qi in zip(list(model.joints)[1:], Q[k], strict=True)
            ]
        )
        Yp = pin.computeJointTorqueRegressor(model, data, qp, Qd[k], Qdd[k])
        scale = np.max(np.abs(Yp))
        assert_allclose(Y[k][:, : 10 * n], Yp[:, cols], rtol=0, atol=1e-12 * scale)
        assert_allclose(Y[k][:, 10 * n :], np.diag(Qd[k]), rtol=0, atol=0)
        tau = pin.rnea(model, data, qp, Qd[k], Qdd[k]) + plain.damping * Qd[k]
        assert_torques(Y[k] @ parameter_vector(plain), tau)


# -- base parameters -------------------------------------------------------------------
def hand_base(arm, gravity=True):
    """The planar arm's base parameters, derived by hand (Khalil & Dombre, ch. 12).

    Joint ``j + 1`` turns about an axis parallel to joint ``j``'s, its origin at
    ``(L_j, 0, 0)`` of frame ``j``. Of link ``j + 1``'s parameters, its mass does
    not change with ``q_{j+1}``, so it acts as a point mass at that origin, part
    of link ``j``: ``m_j += m_{j+1}``, ``mx_j += L_j m_{j+1}``, ``Izz_j += L_j^2
    m_{j+1}``. From the tip back, with ``M_j = m_{j+1} + ... + m_n``:

        ``Izz_j + L_j^2 M_j``, ``mx_j + L_j M_j``, ``my_j``, ``b_j``

    and the accumulated mass of link 1 moves nothing (its origin is fixed):
    ``3 n`` inertial base parameters. Without gravity link 1's ``mx`` and
    ``my`` move nothing either (it turns about a fixed axis): ``3 n - 2``.
    The out-of-plane ``mz, Ixx, Ixy, Ixz, Iyy, Iyz`` never enter.
    """
    names = parameter_names(arm)
    index = {name: k for k, name in enumerate(names)}
    L = arm.arm_params.lengths
    n = arm.n_links
    rows = []
    for j in range(1, n + 1):
        beyond = np.zeros(len(names))
        for k in range(j + 1, n + 1):
            beyond[index[f"link{k}.m"]] = 1.0
        for key, lever in (("Izz", L[j - 1] ** 2), ("mx", L[j - 1]), ("my", 0.0)):
            if j == 1 and key != "Izz" and not gravity:
                continue
            row = lever * beyond
            row[index[f"link{j}.{key}"]] = 1.0
            rows.append(row)
    for j in range(1, n + 1):
        row = np.zeros(len(names))
        row[index[f"joint{j}.b"]] = 1.0
        rows.append(row)
    return np.array(rows)


def same_row_space(A, B):
    rank = np.linalg.matrix_rank
    return rank(A) == rank(B) == rank(np.vstack([A, B]))


@pytest.mark.parametrize("which", ["paper", "odd_planar"])
def test_planar_base_parameters_are_the_hand_derived(which, request):
    arm = request.getfixturevalue(which)
    base = base_parameters(arm, samples=60, seed=1)
    P = hand_base(arm)
    assert base.rank == len(P) == 12
    assert same_row_space(base.mapping, P)
    # the hand's unidentifiable directions move no torque, on states the QR never saw
    W = regressor(arm, *states(3, count=30, seed=99), stacked=True)
    null = np.linalg.svd(P)[2][len(P) :].T
    assert np.max(np.abs(W @ null)) <= 1e-10 * np.max(np.abs(W))
    # parameters that move nothing at all: m_1, and the out-of-plane six of every link
    expected = {"link1.m"} | {
        f"link{i}.{p}" for i in (1, 2, 3) for p in ("mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz")
    }
    assert {base.parameter_names[k] for k in base.no_effect} == expected


def test_paper_arm_grouping_reads_as_derived(paper):
    """A group's column is its first from the base, inertia and first moment before the
    mass: the masses are the regrouped ones, and the names read as the hand derivation."""
    base = base_parameters(paper)
    assert set(base.names) == {
        "link1.Izz + 0.25*link2.m + 0.25*link3.m",
        "link1.mx + 0.5*link2.m + 0.5*link3.m",
        "link1.my",
        "link2.Izz + 0.25*link3.m",
        "link2.mx + 0.5*link3.m",
        "link2.my",
        "link3.Izz",
        "link3.mx",
        "link3.my",
        "joint1.b",
        "joint2.b",
        "joint3.b",
    }


def test_horizontal_planar_arm_loses_link_1s_first_moment(odd_planar):
    arm = odd_planar.scaled(name="flat")
    flat = controlarm.planar_arm(arm.arm_params.replace(gravity=0.0))
    base = base_parameters(flat)
    P = hand_base(flat, gravity=False)
    assert base.rank == len(P) == 10
    assert same_row_space(base.mapping, P)


def parse(name):
    """``"a + 0.5*b - c"`` as ``{"a": 1, "b": 0.5, "c": -1}``."""
    terms = {}
    for sign, coef, key in re.findall(r"([+-]?)\s*(?:([\d.e+-]+)\*)?([\w.]+)", name):
        terms[key] = (-1 if sign == "-" else 1) * (float(coef) if coef else 1.0)
    return terms


# 3 per planar link; a UR-type arm 36, a Panda-type arm 43 (as published); plus friction
@pytest.mark.parametrize(("which", "count"), [("odd_planar", 12), ("arm6", 42), ("arm7", 50)])
def test_base_regressor_is_full_rank_and_reproduces_torques(which, count, request):
    arm = request.getfixturevalue(which)
    base = base_parameters(arm)
    assert base.rank == count
    pi = parameter_vector(arm)
    Q, Qd, Qdd = states(arm.n_links, count=60, seed=7)  # not the states the QR saw
    Yb = base.regressor(Q, Qd, Qdd, stacked=True)
    assert Yb.shape == (60 * arm.n_links, base.rank)
    assert np.linalg.matrix_rank(Yb) == base.rank
    tau = arm.inverse_dynamics(Q, Qd, Qdd).reshape(-1)
    assert_torques(Yb @ base.base_values(pi), tau)
    # mapping back: a full vector with the base values gives the same torques
    full = base.full_values(base.base_values(pi))
    assert_allclose(base.mapping @ full, base.base_values(pi), rtol=0, atol=1e-12)
    assert_torques(regressor(arm, Q, Qd, Qdd, stacked=True) @ full, tau)
    # each name is its mapping row (coefficients to 6 digits)
    for name, row in zip(base.names, base.mapping, strict=True):
        want = {base.parameter_names[k]: v for k, v in enumerate(row) if v != 0}
        got = parse(name)
        assert got.keys() == want.keys(), name
        assert_allclose([got[k] for k in want], list(want.values()), rtol=1e-5)
    # the rank decision has a margin of many orders on both sides of rtol = 1e-8
    assert base.diagonal[base.rank - 1] > 1e-4
    assert base.diagonal[base.rank] < 1e-12


def test_base_parameters_do_not_depend_on_the_draw(arm6):
    """The grouping is structural and the column that stands for a group is chosen in a
    fixed order: two draws give the same base parameters (K to round-off)."""
    a = base_parameters(arm6, seed=1)
    b = base_parameters(arm6, samples=40, seed=2)
    assert a.rank == b.rank == 36 + 6  # the known count of a UR-type arm, plus friction
    assert_allclose(a.independent, b.independent, rtol=0, atol=0)
    assert_allclose(a.mapping, b.mapping, rtol=0, atol=1e-10)


def test_base_parameters_result_is_frozen(paper):
    base = base_parameters(paper)
    with pytest.raises(AttributeError):
        base.rank = 3
    with pytest.raises(ValueError, match="read-only"):
        base.mapping[0, 0] = 2.0


# -- errors --------------------------------------------------------------------------------
def test_errors_name_the_argument(paper):
    q = np.zeros(3)
    with pytest.raises(ValueError, match=r"qd must have shape \(3,\) or \(N, 3\), got \(2,\)"):
        regressor(paper, q, np.zeros(2), q)
    with pytest.raises(ValueError, match="qdd must be finite"):
        regressor(paper, q, q, [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"same length N, got \[4, 5\]"):
        regressor(paper, np.zeros((4, 3)), np.zeros((5, 3)), q)
    with pytest.raises(ValueError, match="model='paper'"):
        regressor(controlarm.planar_arm(model="paper"), q, q, q)
    with pytest.raises(TypeError, match="got str"):
        parameter_vector("arm")
    with pytest.raises(ValueError, match=r"samples must be at least 11 \(33 parameters\), got 5"):
        base_parameters(paper, samples=5)
    with pytest.raises(TypeError, match=r"seed must be an integer, got 1\.5"):
        base_parameters(paper, seed=1.5)
    with pytest.raises(ValueError, match="rtol must be a number in"):
        base_parameters(paper, rtol=0)
    base = base_parameters(paper)
    with pytest.raises(ValueError, match=r"pi must have shape \(33,\), got \(3,\)"):
        base.base_values(q)
    with pytest.raises(ValueError, match=r"pi_base must have shape \(12,\)"):
        base.full_values(q)


def test_terms_the_regressor_does_not_model_are_refused(paper, monkeypatch):
    """A friction term another part adds (non-zero) is named, not silently dropped."""
    arm = paper.scaled(name="rough")
    values = {**arm.theta_values(), "coulomb": np.array([0.0, 0.2, 0.0])}
    monkeypatch.setattr(arm, "theta_values", lambda: values)
    with pytest.raises(NotImplementedError, match=r"coulomb=\[0.0, 0.2, 0.0\]"):
        regressor(arm, np.zeros(3), np.zeros(3), np.zeros(3))
    values["coulomb"] = np.zeros(3)  # zero: nothing to model
    assert regressor(arm, np.zeros(3), np.zeros(3), np.zeros(3)).shape == (3, 33)


def test_the_urdf_of_the_paper_arm_has_its_base_parameters(paper):
    """planar3.urdf is the paper's arm turning about -y (its z is the plane's y): its
    base parameters are the paper arm's, Iyy for Izz (a check of both frame conventions)."""
    pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")
    urdf = urdf_arm(sample_urdf("planar3"))
    a, b = base_parameters(paper), base_parameters(urdf)
    va = dict(zip(a.names, a.base_values(parameter_vector(paper)), strict=True))
    vb = dict(zip(b.names, b.base_values(parameter_vector(urdf)), strict=True))
    renamed = {k.replace("Iyy", "Izz").replace("mz", "my"): v for k, v in vb.items()}
    assert renamed.keys() == va.keys()
    assert_allclose([renamed[k] for k in va], list(va.values()), rtol=1e-12, atol=1e-12)


def test_the_arm_method_is_the_function(paper):
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.normal(size=(3, 5, 3))
    assert_allclose(paper.regressor(q, qd, qdd), regressor(paper, q, qd, qdd), rtol=0, atol=0)
    tau = paper.regressor(q[0], qd[0], qdd[0]) @ parameter_vector(paper)
    assert_allclose(tau, paper.inverse_dynamics(q[0], qd[0], qdd[0]), atol=1e-10)


# -- rotor inertia (armature) ------------------------------------------------------------
GEARS = np.array([20.0, 15.0, 10.0])
ROTORS = np.array([2e-4, 3e-4, 1e-3])


@pytest.fixture(scope="module")
def geared():
    params = ArmParams.paper().replace(rotor_inertia=tuple(ROTORS), gear_ratio=tuple(GEARS))
    return controlarm.planar_arm(params)


def test_rotor_columns_are_n_squared_qdd_and_the_torques_the_arm_s(geared):
    """The arm's mass matrix gains diag(N^2 J_m): Y's last n columns are N_i^2 qdd_i."""
    Q, Qd, Qdd = states(3)
    Y = regressor(geared, Q, Qd, Qdd)
    assert Y.shape == (len(Q), 3, 36)
    assert parameter_names(geared)[33:] == tuple(f"joint{i}.rotor_inertia" for i in (1, 2, 3))
    for k in (0, 5):
        assert_allclose(Y[k][:, 33:], np.diag(GEARS**2 * Qdd[k]), rtol=1e-15, atol=0)
    assert_torques(Y @ parameter_vector(geared), geared.inverse_dynamics(Q, Qd, Qdd))
    # the links' columns are the arm without rotors'
    assert_allclose(Y[:, :, :33], regressor(controlarm.planar_arm(), Q, Qd, Qdd), atol=1e-12)


def test_rotors_on_a_chain_and_with_a_motor_limit(arm6):
    geared = urdf_arm(
        sample_urdf("arm6"), rotor_inertia=1e-4, gear_ratio=50.0, motor_max_torque=2.0
    )
    Q, Qd, Qdd = states(6, count=10)
    Y = regressor(geared, Q, Qd, Qdd)
    assert Y.shape == (10, 6, 72)
    # the motor's torque limit saturates the command; the inverse dynamics do not see it
    assert_torques(Y @ parameter_vector(geared), geared.inverse_dynamics(Q, Qd, Qdd))


def test_rotor_option(paper, geared):
    assert len(parameter_names(paper, rotor_inertia=True)) == 36
    pi = parameter_vector(paper, rotor_inertia=True)
    assert_allclose(pi[33:], 0.0)
    Q, Qd, Qdd = states(3, count=5)
    Y = regressor(paper, Q, Qd, Qdd, rotor_inertia=True)
    assert_torques(Y @ pi, paper.inverse_dynamics(Q, Qd, Qdd))  # N = 1: columns qdd
    assert_allclose(Y[:, :, 33:], np.einsum("ki,ij->kij", Qdd, np.eye(3)), rtol=0, atol=0)
    with pytest.raises(ValueError, match="rotor_inertia=False, but arm 'arm' has"):
        regressor(geared, Q, Qd, Qdd, rotor_inertia=False)
    with pytest.raises(TypeError, match="rotor_inertia must be True, False or None"):
        parameter_names(paper, rotor_inertia="yes")


def test_planar_base_parameters_with_rotors_by_hand(geared):
    """Joint 1's rotor turns with qdd_1 alone, as link 1's inertia about the fixed axis:
    they group (``link1.Izz + N_1^2 J_m1``); the other rotors' columns, qdd_i on joint i
    alone, are no link's (link i's Izz moves every joint up to i): two more base
    parameters, 14."""
    base = base_parameters(geared)
    assert base.rank == 14
    names = parameter_names(geared)
    index = {name: k for k, name in enumerate(names)}
    P = np.hstack([hand_base(controlarm.planar_arm()), np.zeros((12, 3))])
    P[0, index["joint1.rotor_inertia"]] = GEARS[0] ** 2  # the row of link1.Izz
    rotors = np.zeros((2, 36))
    rotors[0, index["joint2.rotor_inertia"]] = rotors[1, index["joint3.rotor_inertia"]] = 1.0
    assert same_row_space(base.mapping, np.vstack([P, rotors]))
    assert "joint2.rotor_inertia" in base.names
    assert "joint3.rotor_inertia" in base.names
    group = next(name for name in base.names if "joint1.rotor_inertia" in name)
    assert parse(group)["joint1.rotor_inertia"] == pytest.approx(GEARS[0] ** 2, rel=1e-6)
