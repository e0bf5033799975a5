"""The Fourier excitation reference, and identification from a simulated closed loop."""

import numpy as np
import pytest

import controlarm
from controlarm import ArmParams, planar_arm
from controlarm.identify import fourier_reference, identify


def test_fourier_reference_is_periodic_bounded_and_its_derivatives_agree():
    ref = fourier_reference(2, period=2.0, harmonics=3, amplitude=[0.4, 0.2], q0=[0.1, -0.3])
    t = np.linspace(0, 4, 4001)
    q, qd, qdd = ref.evaluate(t)
    np.testing.assert_allclose(q[:, 0], q[:, 2000], atol=1e-12)  # period 2 s
    assert np.all(np.abs(q - np.array([[0.1], [-0.3]])) <= np.array([[0.4], [0.2]]) + 1e-12)
    np.testing.assert_allclose(np.gradient(q, t, axis=1)[:, 5:-5], qd[:, 5:-5], atol=1e-4)
    np.testing.assert_allclose(np.gradient(qd, t, axis=1)[:, 5:-5], qdd[:, 5:-5], atol=1e-3)


def test_fourier_reference_messages():
    with pytest.raises(ValueError, match="n must be a positive integer"):
        fourier_reference(0)
    with pytest.raises(ValueError, match="period must be positive"):
        fourier_reference(2, period=-1.0)
    with pytest.raises(ValueError, match="harmonics must be a positive integer"):
        fourier_reference(2, harmonics=0)


def test_identified_from_a_simulated_closed_loop_to_1e_8():
    # the paper's arm with other masses and smooth dry friction, tracking the reference
    # under PD control in controlarm.simulate; qdd from the arm's forward dynamics at the
    # samples, so that the log is exact whatever the integrator's error
    true = planar_arm(ArmParams.paper().replace(masses=(1.2, 0.8, 1.1), friction=0.2, coulomb=0.3))
    ref = fourier_reference(3, period=4.0, harmonics=4, amplitude=0.6)
    loop = controlarm.closed_loop(true, controlarm.pd(kp=[200, 150, 100], kd=[40, 30, 20]))
    t = np.linspace(0, 4, 801)
    response = controlarm.simulate(
        loop, t, ref.inputs_for(loop, t), friction="smooth", codegen=False
    )
    out = dict(zip(response.output_labels, response.outputs, strict=True))
    q, qd, tau = (np.stack([out[f"{s}[{i}]"] for i in range(3)], 1) for s in ("q", "qd", "tau"))
    log = {"t": t, "q": q, "qd": qd, "qdd": true.forward_dynamics(q, qd, tau), "tau": tau}
    result = identify(planar_arm(), log, friction="smooth")
    np.testing.assert_allclose(result.arm.arm_params.masses, (1.2, 0.8, 1.1), atol=1e-8)
    np.testing.assert_allclose(result.arm.arm_params.friction, 0.2, atol=1e-8)
    np.testing.assert_allclose(result.arm.arm_params.coulomb, 0.3, atol=1e-8)
