"""Motors and gears: reflected inertia, the torque-speed limit, overrides, zero is no change."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import controlarm
from controlarm import ArmParams
from controlarm.arm import mjcf_arm, sample_urdf, urdf_arm
from controlarm.arm._motor import motor_torque

ONE = {"masses": [1.0], "lengths": [0.5], "inertias": [0.05]}
RTOL, ATOL = 1e-11, 1e-13  # the ODE's tolerances in these tests


def _serialised(arm):
    fns = [arm.block.update, arm.block.out] + [
        getattr(arm.model, f)
        for f in ("forward_dynamics", "inverse_dynamics", "energy", "mass_matrix")
    ]
    return [f.serialize() for f in fns]


def test_zero_motor_parameters_leave_the_expressions_bit_identical():
    plain = controlarm.planar_arm(ArmParams(**ONE, friction=[0.1]))
    # a gear without rotor inertia or motor limit changes nothing in the dynamics
    zero = ArmParams(**ONE, friction=[0.1], rotor_inertia=0.0, gear_ratio=5.0, torque_constant=0.1)
    arm = controlarm.planar_arm(zero)
    assert zero.motor_level == 0
    assert arm.motor_level == 0
    assert _serialised(arm) == _serialised(plain)
    assert list(zero.as_vectors()) == ["m", "L", "J", "b", "payload", "g"]
    chain = urdf_arm(sample_urdf("arm6"))
    geared = urdf_arm(sample_urdf("arm6"), gear_ratio=100.0, motor_max_torque=math.inf)
    assert _serialised(geared) == _serialised(chain)
    assert _serialised(controlarm.planar_arm()) == _serialised(
        controlarm.planar_arm(ArmParams.paper().replace(gear_ratio=3.0))
    )


def test_reflected_inertia_is_exactly_a_constant_diagonal():
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (20, 3))
    qd, qdd = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    jm, gear = np.array([2e-4, 1e-4, 5e-5]), np.array([100.0, 80.0, 50.0])
    plain = controlarm.planar_arm()
    arm = controlarm.planar_arm(ArmParams.paper().replace(rotor_inertia=jm, gear_ratio=gear))
    reflected = gear**2 * jm
    assert_array_equal(arm.mass_matrix(q), plain.mass_matrix(q) + np.diag(reflected))
    assert_allclose(
        arm.inverse_dynamics(q, qd, qdd), plain.inverse_dynamics(q, qd, qdd) + reflected * qdd
    )
    assert_allclose(arm.energy(q, qd), plain.energy(q, qd) + 0.5 * (reflected * qd**2).sum(1))
    assert_allclose(arm.coriolis_matrix(q[0], qd[0]), plain.coriolis_matrix(q[0], qd[0]))
    # the chain model: the same diagonal
    q6 = rng.uniform(-1, 1, (10, 6))
    chain = urdf_arm(sample_urdf("arm6"))
    geared = urdf_arm(sample_urdf("arm6"), rotor_inertia=1e-4, gear_ratio=[100] * 3 + [50] * 3)
    r6 = np.array([100.0] * 3 + [50.0] * 3) ** 2 * 1e-4
    assert_array_equal(geared.mass_matrix(q6), chain.mass_matrix(q6) + np.diag(r6))
    # forward dynamics invert the inverse ones with the rotors
    tau = geared.inverse_dynamics(q6[0], qd[0].repeat(2), qdd[0].repeat(2))
    assert_allclose(geared.forward_dynamics(q6[0], qd[0].repeat(2), tau), qdd[0].repeat(2))


def _period(t, x):
    """Mean period from the upward zero crossings of x (linearly interpolated)."""
    i = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    return (tc[-1] - tc[0]) / (tc.size - 1)


def test_geared_pendulum_swings_at_the_analytic_frequency():
    m, L, J, jm, N, g = 1.0, 0.5, 0.05, 1e-4, 50.0, 9.81
    p = ArmParams(masses=[m], lengths=[L], inertias=[J], rotor_inertia=jm, gear_ratio=N)
    arm = controlarm.planar_arm(p)
    omega = math.sqrt(m * g * L / (m * L**2 + J + N**2 * jm))
    T0 = 2 * math.pi / omega
    a = 1e-4  # small amplitude: the period's amplitude correction a^2/16 is 6e-10
    t = np.linspace(0, 5 * T0, 5001)
    resp = controlarm.simulate(arm, t, 0.0, [-math.pi / 2 + a, 0.0], rtol=RTOL, atol=ATOL)
    period = _period(t, resp.states[0] + math.pi / 2)
    assert period == pytest.approx(T0, rel=1e-7)
    # without the rotor it is visibly faster
    bare = math.sqrt(m * g * L / (m * L**2 + J))
    assert omega < 0.8 * bare


def test_torque_speed_law_at_the_joint():
    p = ArmParams(**ONE, gravity=0.0, gear_ratio=10.0, motor_max_torque=0.5, motor_max_speed=100.0)
    arm = controlarm.planar_arm(p)
    N, T, w0 = 10.0, 0.5, 100.0
    assert_allclose(arm.effort_limit, [N * T])
    qd = np.array([-30.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 25.0])[:, None]  # joint speeds
    w = N * qd[:, 0]
    hi = N * T * np.clip(1 - w / w0, -1, 1)
    lo = -N * T * np.clip(1 + w / w0, -1, 1)
    big = np.full((qd.shape[0], 1), 1e3)
    assert_allclose(arm.applied_torque(qd, big)[:, 0], hi)
    assert_allclose(arm.applied_torque(qd, -big)[:, 0], lo)
    assert_allclose(arm.applied_torque(qd, 0.1 * np.ones_like(qd))[1:5, 0], 0.1)  # within
    # the smooth form: close to the exact away from the corners, smooth at rest
    smooth = arm.applied_torque(qd, big, smooth=1e-3)[:, 0]
    assert_allclose(smooth, hi, atol=2e-3 * N * T)
    import casadi as ca

    tau, v = ca.SX.sym("tau"), ca.SX.sym("v")
    theta = {"gear_ratio": N, "motor_max_torque": T, "motor_max_speed": w0}
    expr = motor_torque(tau, v, theta, smooth=1e-2)
    grad = ca.Function("g", [tau, v], [ca.jacobian(expr, ca.vertcat(tau, v))])
    assert np.all(np.isfinite(np.array(grad(5.0, 0.0))))


def test_full_command_reaches_the_no_load_speed():
    N, T, w0, Jl = 10.0, 0.5, 100.0, 0.3
    p = ArmParams(
        **ONE, gravity=0.0, rotor_inertia=1e-3, gear_ratio=N, motor_max_torque=T,
        motor_max_speed=w0,
    )  # fmt: skip
    arm = controlarm.planar_arm(p)
    J = Jl + N**2 * 1e-3  # m L^2 + J + N^2 J_m
    tc = J * w0 / (N**2 * T)  # J qd' = N T (1 - N qd / w0)
    t = np.linspace(0, 12 * tc, 241)
    resp = controlarm.simulate(arm, t, 1e3, [0.0, 0.0], rtol=RTOL, atol=ATOL)
    qd = resp.states[1]
    assert_allclose(qd, w0 / N * (1 - np.exp(-t / tc)), rtol=1e-7, atol=1e-9)
    assert qd[-1] == pytest.approx(w0 / N, rel=1e-5)


def test_motor_current_and_scaled_arms_keep_the_motor():
    p = ArmParams(**ONE, gear_ratio=20.0, torque_constant=0.05, rotor_inertia=1e-4)
    arm = controlarm.planar_arm(p)
    assert_allclose(arm.motor_current([2.0]), [2.0])  # 2 / (20 * 0.05)
    heavy = arm.scaled(mass=2.0)
    assert heavy.shares_model(arm)
    assert heavy.arm_params.rotor_inertia == (1e-4,)
    assert heavy.arm_params.torque_constant == (0.05,)
    with pytest.raises(ValueError, match="torque_constant of joint 1"):
        controlarm.planar_arm(ArmParams(**ONE)).motor_current([1.0])
    import pickle

    back = pickle.loads(pickle.dumps(arm))
    assert_array_equal(back.mass_matrix([0.3]), arm.mass_matrix([0.3]))


def test_mjcf_armature_is_the_reflected_inertia():
    pytest.importorskip("mujoco")
    xml = """<mujoco model="p"><worldbody><body name="link">
      <joint name="hinge" axis="0 1 0" armature="0.2"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
    </body></worldbody></mujoco>"""
    with pytest.warns(UserWarning, match="armature"):
        bare = mjcf_arm(xml)
    arm = mjcf_arm(xml, rotor_inertia="mjcf", gear_ratio=10.0)  # no warning (filterwarnings)
    assert_allclose(arm.theta_values()["rotor_inertia"], [0.2 / 100])
    assert_array_equal(arm.mass_matrix([0.4]), bare.mass_matrix([0.4]) + 0.2)
    with pytest.raises(ValueError, match=r"rotor_inertia must be 'mjcf'.*'urdf'"):
        mjcf_arm(xml, rotor_inertia="urdf")


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"rotor_inertia": -1.0}, r"rotor_inertia\[0\] \(joint 1\) must be non-negative.*-1"),
        ({"gear_ratio": 0.0}, r"gear_ratio\[0\] \(joint 1\) must be positive.*got 0"),
        ({"gear_ratio": math.inf}, r"gear_ratio\[0\].*finite.*inf"),
        ({"motor_max_torque": -2.0}, r"motor_max_torque\[0\].*positive.*-2"),
        ({"motor_max_speed": 10.0}, r"motor_max_speed\[0\].*10.0 needs a finite motor_max_torque"),
        ({"torque_constant": 0.0}, r"torque_constant\[0\].*positive.*got 0"),
        ({"rotor_inertia": [1.0, 2.0]}, r"rotor_inertia must have 1 entries.*\(2,\)"),
        ({"gear_ratio": "10"}, r"gear_ratio must be a number.*'10'"),
    ],
)
def test_bad_values_name_the_parameter_and_the_value(changes, match):
    with pytest.raises(ValueError, match=match):
        ArmParams(**ONE, **changes)


def test_bad_overrides_name_the_parameter():
    with pytest.raises(ValueError, match=r"gear_ratio must have 6 entries.*\(2,\)"):
        urdf_arm(sample_urdf("arm6"), gear_ratio=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"rotor_inertia\[2\] \(joint 3\).*-0.1"):
        urdf_arm(sample_urdf("arm6"), rotor_inertia=[0, 0, -0.1, 0, 0, 0])
    arm = controlarm.planar_arm(ArmParams(**ONE, rotor_inertia=1e-4, gear_ratio=10.0))
    with pytest.raises(ValueError, match=r"'arm.gear_ratio'.*positive.*-1"):
        controlarm.simulate(arm, [0, 0.1], params={"arm.gear_ratio": -1.0})
    with pytest.raises(ValueError, match="no motor terms"):
        controlarm.planar_arm(ArmParams.paper().replace(rotor_inertia=1e-4), model="paper")
