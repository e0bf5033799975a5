"""Rotor inertia (armature) identified: recovered where the torques separate it from the
links, held at the prior where they do not (the first joint's), written to the model file.

The reference is the arm's own inverse dynamics, whose mass matrix gains ``diag(N^2
J_m)`` (controlarm.arm._motor), with the rotor terms built by the arm, not by the
regressor.
"""

import numpy as np
import pytest

from controlarm import ArmParams, planar_arm
from controlarm.arm import sample_urdf, urdf_arm
from controlarm.identify import identify, load_model, write_model

from ._logs import log, multisine, torques

GEAR = (20.0, 15.0, 10.0)
ROTOR = (2e-4, 3e-4, 1e-3)  # reflected: 0.08, 0.0675, 0.1 kg m^2
TRUE = ArmParams.paper().replace(
    masses=(1.2, 0.8, 1.2),
    inertias=(0.4, 0.6, 0.4),
    friction=(0.3, 0.2, 0.1),
    coulomb=(0.5, 0.3, 0.2),
    rotor_inertia=ROTOR,
    gear_ratio=GEAR,
)


@pytest.fixture(scope="module")
def planar():
    true = planar_arm(TRUE)
    prior = ArmParams.paper().replace(gear_ratio=GEAR)  # CAD: no rotor inertia
    return true, identify(planar_arm(prior), log(true), rotor_inertia=True)


def test_rotors_two_and_three_recovered_the_first_held_at_the_prior(planar):
    true, result = planar
    assert result.success, result.message
    jm = result.parameters["rotor_inertia"]
    np.testing.assert_allclose(jm[1:], ROTOR[1:], rtol=1e-7)
    assert jm[0] == 0.0  # the prior's: joint 1's rotor and link 1 turn as one body
    assert np.isnan(result.std["rotor_inertia"][0])
    assert np.all(np.isfinite(result.std["rotor_inertia"][1:]))
    # link 1 takes the group: J_1 + N_1^2 J_m1 (its inertia about the joint axis)
    expected = TRUE.inertias[0] + GEAR[0] ** 2 * ROTOR[0]
    assert result.arm.arm_params.inertias[0] == pytest.approx(expected, rel=1e-7)
    np.testing.assert_allclose(result.arm.arm_params.masses, TRUE.masses, rtol=1e-7)
    np.testing.assert_allclose(result.arm.arm_params.inertias[1:], TRUE.inertias[1:], rtol=1e-7)
    # the identified arm (rotor inertia in its own model) predicts the true torques
    _, q, qd, qdd = multisine(3, duration=2.0, seed=7)
    want = torques(true, q, qd, qdd)
    np.testing.assert_allclose(torques(result.arm, q, qd, qdd), want, atol=1e-7)


def test_without_rotor_columns_the_fit_is_worse(planar):
    true, with_rotor = planar
    plain = identify(planar_arm(ArmParams.paper()), log(true))
    assert "rotor_inertia" not in plain.parameters
    assert np.max(plain.rms) > 1e3 * np.max(with_rotor.rms)


def test_a_prior_with_rotor_inertia_identifies_it_by_default():
    true = planar_arm(TRUE)
    prior = planar_arm(ArmParams.paper().replace(rotor_inertia=1e-4, gear_ratio=GEAR))
    result = identify(prior, log(true, duration=3.0))
    jm = result.parameters["rotor_inertia"]
    np.testing.assert_allclose(jm[1:], ROTOR[1:], rtol=1e-7)
    assert jm[0] == 1e-4  # held at the prior's
    with pytest.raises(ValueError, match="rotor_inertia=False, but arm"):
        identify(prior, log(true, duration=3.0), rotor_inertia=False)


def test_model_files_keep_the_rotor_inertia(tmp_path, planar):
    _, result = planar
    arm = load_model(write_model(tmp_path / "m.toml", result))
    assert arm.arm_params == result.arm.arm_params
    assert arm.arm_params.rotor_inertia[1] == pytest.approx(ROTOR[1], rel=1e-7)


def test_a_chain_with_rotors(tmp_path):
    path = sample_urdf("planar3")
    true = urdf_arm(path, b=0.2, coulomb=0.3, rotor_inertia=ROTOR, gear_ratio=GEAR)
    prior = urdf_arm(path, gear_ratio=GEAR)
    result = identify(prior, log(true, duration=2.0), rotor_inertia=True, regularization=0.0)
    assert result.success, result.message
    np.testing.assert_allclose(result.parameters["rotor_inertia"][1:], ROTOR[1:], rtol=1e-6)
    assert np.all(result.rms < 1e-7)
    arm = load_model(write_model(tmp_path / "c.toml", result, urdf=path))
    np.testing.assert_allclose(
        arm.theta_values()["rotor_inertia"], result.arm.theta_values()["rotor_inertia"]
    )
    np.testing.assert_allclose(arm.gear_ratio, GEAR)
