"""identify(): recovery of known arms, the noisy case of issue 26, the consistency constraint."""

import numpy as np
import pytest

import controlarm
from controlarm import ArmParams, planar_arm
from controlarm.arm import base_parameters, parameter_vector, sample_urdf, urdf_arm
from controlarm.identify import identify

from ._logs import log, multisine, torques

TRUE = ArmParams.paper().replace(
    masses=(1.2, 0.8, 1.2),
    inertias=(0.4, 0.6, 0.4),
    friction=(0.3, 0.2, 0.1),
    coulomb=(0.5, 0.3, 0.2),
)
OFFSET = np.array([0.05, -0.02, 0.01])


@pytest.fixture(scope="module")
def exact():
    true = planar_arm(TRUE)
    return true, identify(planar_arm(), log(true, offset=OFFSET))


def test_noise_free_recovery_to_1e_8(exact):
    _true, result = exact
    assert result.success, result.message
    p = result.arm.arm_params
    np.testing.assert_allclose(p.masses, TRUE.masses, rtol=0, atol=1e-8)
    np.testing.assert_allclose(p.inertias, TRUE.inertias, rtol=0, atol=1e-8)
    np.testing.assert_allclose(p.friction, TRUE.friction, rtol=0, atol=1e-8)
    np.testing.assert_allclose(p.coulomb, TRUE.coulomb, rtol=0, atol=1e-8)
    np.testing.assert_allclose(result.parameters["offset"], OFFSET, rtol=0, atol=1e-8)
    assert np.all(result.rms < 1e-8)
    # the least-squares base estimate is the true arm's base parameters
    base = base_parameters(planar_arm(TRUE.replace(coulomb=0.0, static=None)))
    expected = np.concatenate(
        [
            base.base_values(parameter_vector(TRUE.replace(coulomb=0.0, static=None))),
            TRUE.coulomb,
            OFFSET,
        ]
    )
    np.testing.assert_allclose(result.base_values, expected, rtol=0, atol=1e-8)
    np.testing.assert_allclose(result.consistent_base, expected, rtol=0, atol=1e-8)


def test_result_names_and_full_parameters(exact):
    _true, result = exact
    n = 3
    assert result.base_names[-2 * n :] == (
        "joint1.coulomb", "joint2.coulomb", "joint3.coulomb",
        "joint1.offset", "joint2.offset", "joint3.offset",
    )  # fmt: skip
    assert len(result.parameter_names) == result.full_values.size == 13 * n
    pi = parameter_vector(planar_arm(TRUE.replace(coulomb=0.0, static=None)))
    np.testing.assert_allclose(result.full_values[: 11 * n], pi, atol=1e-8)
    assert result.samples == 1500
    assert result.cutoff is None
    assert len(result.sha256) == 64
    assert set(result.std) == set(result.parameters)
    assert np.all(np.isfinite(result.std["masses"]))


def test_predict_matches_the_true_torques(exact):
    true, result = exact
    _, q, qd, qdd = multisine(3, duration=2.0, seed=7)
    np.testing.assert_allclose(
        result.predict(q, qd, qdd), torques(true, q, qd, qdd, OFFSET), atol=1e-8
    )


def test_stribeck_static_level_with_a_known_velocity():
    true = planar_arm(TRUE.replace(static=(0.7, 0.4, 0.3), stribeck_velocity=0.2))
    result = identify(planar_arm(), log(true, offset=OFFSET), stribeck_velocity=0.2)
    np.testing.assert_allclose(result.arm.arm_params.static, (0.7, 0.4, 0.3), atol=1e-8)
    np.testing.assert_allclose(result.arm.arm_params.coulomb, TRUE.coulomb, atol=1e-8)


def test_chain_torques_recovered_and_unseen_masses_marked():
    path = sample_urdf("planar3")
    true = urdf_arm(path, b=0.2, coulomb=0.3).scaled(mass=1.2, inertia=0.8)
    result = identify(urdf_arm(path), log(true, duration=4.0), regularization=0.0)
    assert result.success
    assert np.all(result.rms < 1e-8)
    np.testing.assert_allclose(result.parameters["friction"], 0.2, atol=1e-8)
    np.testing.assert_allclose(result.parameters["coulomb"], 0.3, atol=1e-8)
    # a chain's link masses are not determined one by one (only with their first moments)
    assert np.isnan(result.std["mass"][0])
    _, q, qd, qdd = multisine(3, duration=1.0, seed=3)
    identified = result.arm
    np.testing.assert_allclose(
        torques(identified, q, qd, qdd), torques(true, q, qd, qdd), atol=1e-7
    )


def _noisy_log(true, seed, *, duration=20.0, rate=250.0, noise=0.02, bits=16):
    rng = np.random.default_rng(seed)
    t, q, qd, qdd = multisine(3, duration=duration, rate=rate, harmonics=5, base=0.1, seed=seed)
    step = 2 * np.pi / 2**bits
    tau = torques(true, q, qd, qdd) + noise * rng.standard_normal(q.shape)
    return {"t": t, "q": np.round(q / step) * step, "tau": tau}


def test_noisy_quantised_log_of_a_perturbed_arm_issue_26():
    # the paper's arm with masses and inertias moved 20 %, viscous and Coulomb friction;
    # a 16-bit encoder, torque noise 0.02 N m; qd and qdd estimated by filtering
    true = planar_arm(TRUE.replace(masses=(1.2, 0.8, 1.2), inertias=(0.4, 0.6, 0.4)))
    result = identify(planar_arm(), _noisy_log(true, 2))
    assert result.success
    assert result.cutoff is not None
    p = result.arm.arm_params
    np.testing.assert_allclose(p.masses, TRUE.masses, rtol=0.02)
    np.testing.assert_allclose(p.friction, TRUE.friction, rtol=0.05)
    np.testing.assert_allclose(p.coulomb, TRUE.coulomb, rtol=0.05)
    # an unseen trajectory: the prediction error is within the noise
    _, q, qd, qdd = multisine(3, duration=5.0, harmonics=5, base=0.1, seed=11)
    error = result.predict(q, qd, qdd) - torques(true, q, qd, qdd)
    rng = np.random.default_rng(5)
    measured = error - 0.02 * rng.standard_normal(error.shape)
    assert np.all(np.sqrt(np.mean(measured**2, axis=0)) < 1.2 * 0.02)
    # a validation log filtered as the identification log was: its residual is the noise
    # within the cut-off (result.noise, about 0.003 N m here) plus the model's error on
    # a new trajectory (about 0.0015 N m): 1.0 to 1.5 times the first
    unseen = _noisy_log(true, 12, duration=10.0)
    assert np.all(result.validation_rms(unseen) < 2.0 * result.noise)


def test_consistency_constraint_where_least_squares_gives_a_negative_mass():
    light = planar_arm(TRUE.replace(masses=(1.0, 1.0, 0.005), friction=0.0, coulomb=0.0))
    data = _noisy_log(light, 2, duration=3.0, rate=200.0, noise=1.0)
    result = identify(planar_arm(), data)
    k = result.base_names.index("link3.mx")
    assert result.base_values[k] < 0  # plain least squares: m3 = link3.mx / L3 < 0
    assert result.success
    assert min(result.arm.arm_params.masses) > 0
    assert result.consistent_base[k] > 0
    assert min(result.parameters["friction"]) >= 0
    assert min(result.parameters["coulomb"]) >= 0


def test_current_with_a_torque_constant():
    true = planar_arm(TRUE)
    data = log(true, duration=3.0)
    kt = np.array([2.0, 1.5, 0.5])
    data["current"] = data.pop("tau") / kt
    result = identify(planar_arm(), {**data, "torque_constant": kt})
    np.testing.assert_allclose(result.arm.arm_params.masses, TRUE.masses, atol=1e-8)


def test_the_package_is_callable_as_identify():
    true = planar_arm(TRUE)
    result = controlarm.identify(planar_arm(), log(true, duration=3.0))  # type: ignore[operator]
    np.testing.assert_allclose(result.arm.arm_params.masses, TRUE.masses, atol=1e-8)


def test_friction_columns_are_the_arm_friction_law():
    from controlarm.identify._estimate import columns

    arm = planar_arm(TRUE.replace(static=(0.7, 0.4, 0.3), stribeck_velocity=0.2))
    qd = np.random.default_rng(0).normal(0, 0.3, (50, 3))
    level = np.concatenate([arm.arm_params.coulomb, arm.arm_params.static])
    for form in ("exact", "smooth"):
        cols = columns(arm, form, np.full(3, 0.01), np.full(3, 0.2))
        W = cols.matrix(np.zeros((50, 3)), qd, np.zeros((50, 3)))
        dry = W[:, :, cols.base.rank : cols.base.rank + 6] @ level
        viscous = qd * np.array(arm.arm_params.friction)
        np.testing.assert_allclose(dry, arm.friction_torque(qd, form=form) - viscous, atol=1e-12)


def test_stribeck_velocity_by_search():
    true = planar_arm(TRUE.replace(static=(0.8, 0.5, 0.4), stribeck_velocity=0.15))
    result = identify(planar_arm(), log(true, duration=4.0), stribeck_velocity="search")
    np.testing.assert_allclose(result.stribeck_velocity, 0.15, rtol=1e-3)
    np.testing.assert_allclose(result.arm.arm_params.static, (0.8, 0.5, 0.4), rtol=1e-3)


def test_a_known_payload_is_kept_and_the_masses_are_the_links():
    true = planar_arm(TRUE.replace(payload=0.3))
    result = identify(planar_arm(ArmParams.paper().replace(payload=0.3)), log(true, duration=3.0))
    assert result.arm.arm_params.payload == 0.3
    np.testing.assert_allclose(result.arm.arm_params.masses, TRUE.masses, atol=1e-8)
