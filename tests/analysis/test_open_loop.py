"""The open-loop response of a URDF arm: released at rest, it falls under gravity alone."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import controlarm

pytest.importorskip("yourdfpy")

#: Where the arm is let go: inside arm6's joint limits, nothing aligned with gravity.
Q0 = np.array([0.3, -0.8, 1.0, -0.5, 0.7, 0.2])


def _arm6(damped: bool):
    xml = controlarm.arm.sample_urdf("arm6").read_text()
    if not damped:
        xml = re.sub(r"<dynamics[^>]*/>", "", xml)
    return controlarm.urdf_arm(xml)


@pytest.fixture(scope="module")
def frictionless():
    arm = _arm6(damped=False)
    assert np.all(arm.damping == 0)
    return arm, controlarm.open_loop_response(arm, duration=0.5, dt=0.002, initial_angles=Q0)


def _states(resp, n=6):
    return resp.outputs[:n].T, resp.outputs[n : 2 * n].T


def test_labels_and_release_at_rest(frictionless):
    _, resp = frictionless
    assert resp.output_labels == [*(f"q[{i}]" for i in range(6)), *(f"qd[{i}]" for i in range(6))]
    assert resp.time[-1] == pytest.approx(0.5)
    q, qd = _states(resp)
    assert_allclose(q[0], Q0)
    assert_allclose(qd[0], 0.0)
    assert np.max(np.abs(q[-1] - Q0)) > 0.5  # it fell


def test_energy_is_conserved_without_friction(frictionless):
    arm, resp = frictionless
    q, qd = _states(resp)
    E = arm.energy(q, qd)
    kinetic = E - arm.energy(q, np.zeros_like(qd))
    assert kinetic.max() > 10.0  # joules gained from the fall: the check means something
    # simulate's default tolerances (rtol 1e-8, atol 1e-10) over 0.5 s of fall
    assert np.max(np.abs(E - E[0])) < 1e-6 * kinetic.max()


def test_matches_an_independent_integration_of_forward_dynamics(frictionless):
    arm, resp = frictionless

    def rhs(_t, x):
        return np.concatenate([x[6:], arm.forward_dynamics(x[:6], x[6:], np.zeros(6))])

    ref = solve_ivp(
        rhs,
        (0.0, 0.5),
        np.concatenate([Q0, np.zeros(6)]),
        method="DOP853",
        t_eval=resp.time,
        rtol=1e-11,
        atol=1e-12,
    )
    assert ref.success, ref.message
    # simulate's default tolerances (rtol 1e-8): measured 2e-7 rad and 5e-6 rad/s, on
    # velocities up to 19 rad/s (over a second the falling wrist reaches 90 rad/s and the
    # two integrations part by 1e-3: the fall is chaotic, so the check stops at 0.5 s)
    assert_allclose(resp.outputs[:6], ref.y[:6], atol=2e-6)
    assert_allclose(resp.outputs[6:], ref.y[6:], atol=5e-5)


def test_damping_dissipates_what_it_should():
    """E(t) - E(0) = -int qd' B qd dt: the URDF's joint damping is the only loss."""
    arm = _arm6(damped=True)
    assert np.all(arm.damping > 0)
    resp = controlarm.open_loop_response(arm, duration=1.0, dt=0.001, initial_angles=Q0)
    q, qd = _states(resp)
    E = arm.energy(q, qd)
    power = np.sum(arm.damping * qd**2, axis=1)
    lost = np.concatenate([[0.0], np.cumsum((power[1:] + power[:-1]) / 2 * np.diff(resp.time))])
    assert lost[-1] > 1.0  # joules: damping matters over this fall
    assert_allclose(E - E[0], -lost, atol=1e-3 * lost[-1])
    assert np.all(np.diff(E) <= 1e-9)  # never gains energy


def test_default_release_is_the_zero_pose():
    arm = _arm6(damped=True)
    resp = controlarm.open_loop_response(arm, duration=0.1, dt=0.01)
    assert_allclose(resp.outputs[:, 0], 0.0)
    with pytest.raises(ValueError, match="initial_angles must be a number or 6 numbers"):
        controlarm.open_loop_response(arm, duration=0.1, initial_angles=[0.1, 0.2])
    with pytest.raises(TypeError, match="a UrdfArm is accepted too"):
        controlarm.open_loop_response("arm6.urdf")
