"""Joint dry friction in the arm: the law, its parameters, the URDF, and no change without it."""

from __future__ import annotations

import hashlib
import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.arm import sample_urdf, urdf_arm

ONE = {"masses": [1.0], "lengths": [0.5], "inertias": [0.05]}

# sha256 (first 16 hex digits) of the serialised functions of arms without dry friction,
# recorded before dry friction was added (CasADi 3.8.2): the block's update and output,
# the model's forward and inverse dynamics, energy and mass matrix
BEFORE = {
    "paper": ["ce9b2600004a7fcb", "24a3744cc85413ac", "319c176390232d5f", "6b187be59fd7369e",
              "728bfe51e4f77e04", "56ad14aa503838db"],
    "one": ["af69e929df8999ff", "7408766daffafc2e", "89dad3bdc9e1faf7", "e37c8ba1b95362e7",
            "ce6f106cec7ba6b3", "80475f0fe571a54b"],
    "urdf6": ["45f3210675959f53", "c74a804b11b4ee7d", "17c6e8a1630e9173", "8d79247630f97db1",
              "d61399f90e349d69", "acd67950e2b43110"],
    "printed": ["a25199fed6a6bb13", "24a3744cc85413ac", "708efed00a70e18c", "f54cf7b021d6bc06",
                "7ab20512bfb8ef97", "b20445c362d20042"],
}  # fmt: skip
LOOP_BEFORE = "e7c28db9532a46f8"  # the paper's arm in the paper's PID loop, compiled


def _digests(arm):
    fns = [arm.block.update, arm.block.out] + [
        getattr(arm.model, f)
        for f in ("forward_dynamics", "inverse_dynamics", "energy", "mass_matrix")
    ]
    return [hashlib.sha256(f.serialize().encode()).hexdigest()[:16] for f in fns]


def _frictionless():
    return {
        "paper": controlarm.planar_arm(),
        "one": controlarm.planar_arm(ArmParams(**ONE, friction=[0.1])),
        "urdf6": urdf_arm(sample_urdf("arm6")),
        "printed": controlarm.planar_arm(model="paper"),
    }


needs_recorded_casadi = pytest.mark.skipif(
    ca.__version__ != "3.8.2", reason="digests recorded with CasADi 3.8.2"
)


@needs_recorded_casadi
def test_frictionless_arms_have_exactly_the_expressions_they_had():
    for key, arm in _frictionless().items():
        assert _digests(arm) == BEFORE[key], key
    # explicit zeros are no dry friction either: the same model, the same block
    zero = ArmParams(**ONE, friction=[0.1], coulomb=0.0, static=0.0, stribeck_velocity=0.3)
    assert _digests(controlarm.planar_arm(zero)) == BEFORE["one"]
    assert not zero.has_dry_friction
    assert list(zero.as_vectors()) == ["m", "L", "J", "b", "payload", "g"]


@needs_recorded_casadi
def test_frictionless_closed_loop_compiles_to_the_same_function():
    from controlarm.blocks import compile_system

    loop = controlarm.closed_loop(
        controlarm.planar_arm(), controlarm.pid(**controlarm.PAPER_GAINS["pid"])
    )
    digest = hashlib.sha256(compile_system(loop).update.serialize().encode()).hexdigest()
    assert digest[:16] == LOOP_BEFORE


def test_defaults_and_block_parameters():
    p = ArmParams(**ONE, coulomb=[0.8])
    assert p.static == (0.8,)
    assert p.stribeck_velocity == (0.1,)
    assert p.smoothing_velocity == (0.01,)
    assert p.has_dry_friction
    arm = controlarm.planar_arm(ArmParams(**ONE, coulomb=[0.8], static=[1.0]))
    params = arm.block.default_params()
    for key, value in (("coulomb", 0.8), ("static", 1.0), ("stribeck_velocity", 0.1)):
        assert_allclose(params[f"arm.{key}"], [value])
    assert arm.has_dry_friction
    assert not controlarm.planar_arm().has_dry_friction
    # scalars apply to every joint; replace keeps static following coulomb
    q = ArmParams.paper().replace(coulomb=0.5)
    assert q.coulomb == q.static == (0.5,) * 3
    assert q.replace(coulomb=0.7).static == (0.7,) * 3
    assert q.replace(static=0.9).replace(coulomb=0.6).static == (0.9,) * 3
    # a scaled arm keeps its friction and its model
    heavy = arm.scaled(mass=2.0)
    assert heavy.arm_params.static == (1.0,)
    assert heavy.shares_model(arm)


def test_friction_law_smooth_and_exact():
    b, fc, fs, vs, eps = 0.2, 0.8, 1.0, 0.1, 0.01
    p = ArmParams(**ONE, friction=b, coulomb=fc, static=fs, smoothing_velocity=eps)
    arm = controlarm.planar_arm(p)
    qd = np.array([[-0.3], [-0.05], [0.0], [0.004], [0.05], [2.0]])
    level = fc + (fs - fc) * np.exp(-((qd / vs) ** 2))  # an independent reference
    exact = b * qd + level * np.sign(qd)
    assert_allclose(arm.friction_torque(qd, form="exact"), exact, rtol=1e-14)
    assert_allclose(arm.friction_torque(qd), b * qd + level * np.tanh(qd / eps), rtol=1e-14)
    # the model's dynamics carry the smooth form: inverse(forward(tau)) is tau
    q, v, tau = np.array([0.3]), np.array([0.004]), np.array([2.0])
    qdd = arm.forward_dynamics(q, v, tau)
    assert_allclose(arm.inverse_dynamics(q, v, qdd), tau, rtol=1e-12)
    m_l2_j = 1.0 * 0.5**2 + 0.05
    expected = (tau - 9.81 * 0.5 * math.cos(0.3) - arm.friction_torque(v)) / m_l2_j
    assert_allclose(qdd, expected, rtol=1e-12)
    with pytest.raises(ValueError, match="form must be one of"):
        arm.friction_torque([0.1], form="sign")


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"coulomb": [-0.1]}, r"coulomb\[0\] \(link 1\) must be non-negative, got -0.1"),
        ({"coulomb": [0.8], "static": [0.5]}, r"static\[0\].*>= coulomb\[0\] = 0.8.*got 0.5"),
        ({"coulomb": [0.8, 0.8]}, r"coulomb must have 1 entries .*got 2"),
        ({"static": [1, 2, 3]}, r"static must have 1 entries .*got 3"),
        ({"coulomb": 0.8, "stribeck_velocity": 0.0}, r"stribeck_velocity\[0\].*positive, got 0"),
        ({"coulomb": 0.8, "smoothing_velocity": -1}, r"smoothing_velocity\[0\].*got -1"),
        ({"coulomb": "0.8"}, r"coulomb must be a sequence of numbers.*'0.8'"),
        ({"static": [math.nan]}, r"static\[0\] \(link 1\) must be finite, got nan"),
    ],
)
def test_bad_values_name_the_parameter_and_the_value(changes, match):
    with pytest.raises(ValueError, match=match):
        ArmParams(**ONE, **changes)


def test_overrides_are_checked_and_the_printed_model_refuses_dry_friction():
    arm = controlarm.planar_arm(ArmParams(**ONE, coulomb=[0.8]))
    with pytest.raises(ValueError, match=r"'arm.coulomb'.*non-negative.*-1.0"):
        arm.block.param_vector({"arm.coulomb": -1.0})
    with pytest.raises(ValueError, match=r"'arm.stribeck_velocity'.*positive"):
        arm.block.param_vector({"arm.stribeck_velocity": 0.0})
    with pytest.raises(ValueError, match="model='paper' has no dry friction"):
        controlarm.planar_arm(ArmParams.paper().replace(coulomb=0.1), model="paper")
    # a frictionless arm has no dry-friction parameters to override
    with pytest.raises(ValueError, match=r"unknown parameter key 'arm\.coulomb'"):
        controlarm.planar_arm().block.param_vector({"arm.coulomb": 1.0})


def test_urdf_friction_is_read_into_coulomb_on_request():
    arm6 = urdf_arm(sample_urdf("arm6"))  # default: the URDF's friction is not modelled
    assert not arm6.has_dry_friction
    assert "arm.coulomb" not in arm6.block.param_keys
    read = urdf_arm(sample_urdf("arm6"), coulomb="urdf", static=0.2, b=0.0)
    values = read.theta_values()
    assert_allclose(values["coulomb"], [0.1, 0.1, 0.05, 0.02, 0.02, 0.01])
    assert_allclose(values["coulomb"], read.friction)  # <dynamics friction=...>
    assert_allclose(values["static"], [0.2] * 6)
    assert_allclose(values["b"], 0.0)
    assert_allclose(urdf_arm(sample_urdf("arm6")).theta_values()["b"], arm6.damping)
    assert read.has_dry_friction
    assert read.shares_model(read.scaled(mass=1.1))
    q, qd, tau = np.zeros(6), np.full(6, 0.3), np.ones(6)
    assert_allclose(
        read.inverse_dynamics(q, qd, read.forward_dynamics(q, qd, tau)), tau, atol=1e-10
    )
    # the planar URDF with friction is the planar arm with friction
    planar = urdf_arm(sample_urdf("planar3"), coulomb=[0.3, 0.2, 0.1], static=0.4)
    ref = controlarm.planar_arm(ArmParams.paper().replace(coulomb=[0.3, 0.2, 0.1], static=0.4))
    Q, Qd = np.array([0.2, -0.4, 0.7]), np.array([0.05, -0.02, 0.3])
    assert_allclose(planar.forward_dynamics(Q, Qd, tau[:3]), ref.forward_dynamics(Q, Qd, tau[:3]))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"coulomb": "mjcf"}, r"coulomb must be 'urdf' or numbers.*'mjcf'"),
        ({"coulomb": -0.1}, r"coulomb\[0\] \(link 1\) must be non-negative, got -0.1"),
        ({"coulomb": 0.3, "static": 0.2}, r"static\[0\].*>= coulomb\[0\] = 0.3.*got 0.2"),
        ({"coulomb": [0.1, 0.2]}, r"coulomb must have 3 entries.*got 2"),
        ({"b": -1.0}, r"b\[0\] \(link 1\) must be non-negative, got -1.0"),
        ({"coulomb": 0.1, "stribeck_velocity": 0}, r"stribeck_velocity\[0\].*positive"),
    ],
)
def test_urdf_overrides_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        urdf_arm(sample_urdf("planar3"), **kwargs)
