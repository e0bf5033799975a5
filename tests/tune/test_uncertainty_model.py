"""Uncertainty boxes per link, and the box of an identified model from its deviations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.tune import Uncertainty


def test_a_range_per_link_scales_each_link_by_its_own():
    arm = controlarm.planar_arm()
    box = Uncertainty(mass=(0.05, 0.1, 0.2), length=0.0, inertia=0.0)
    assert box.dimension(arm) == 3
    top = box.arm_at(arm, [1.0, 1.0, 1.0])
    assert_allclose(top.theta_values()["m"], arm.theta_values()["m"] * [1.05, 1.1, 1.2])
    assert box.describe(arm, [1.0, 1.0, 1.0]) == "mass +5/+10/+20 %"
    assert box.text(arm) == "+-[5, 10, 20] % on mass"


def test_ranges_per_link_must_fit_the_arm_and_the_box():
    with pytest.raises(ValueError, match=r"uncertainty\.mass .*\(0\.1, 0\.6\)"):
        Uncertainty(mass=(0.1, 0.6))
    with pytest.raises(ValueError, match="2 ranges for an arm of 3 links"):
        Uncertainty(mass=(0.1, 0.2)).dimension(controlarm.planar_arm())


PLANAR = {
    "format": "controlarm-model",
    "arm": {
        "kind": "planar",
        "masses": [1.0, 2.0, 3.0],
        "lengths": [0.5, 0.5, 0.5],
        "inertias": [0.1, 0.2, 0.4],
        "friction": [0.5, 0.5, 0.0],
    },
    "std": {
        "masses": [0.01, 0.1, math.nan],
        "inertias": [0.001, 1.0, 0.004],
        "friction": [0.05, math.nan, 0.01],
    },
}


def test_the_box_of_a_model_is_sigmas_deviations_relative_to_each_value():
    box = Uncertainty.from_model(PLANAR, sigmas=3.0)
    # by hand: 3 * std / value; nan keeps the blanket 10 % (mass) or none (friction);
    # a deviation above the box's limit is capped at 45 %; a zero value has no range
    assert_allclose(box.mass, (0.03, 0.15, 0.1))
    assert_allclose(box.inertia, (0.03, 0.45, 0.03))
    assert_allclose(box.damping, (0.3, 0.0, 0.0))
    assert box.length == 0.0
    arm = controlarm.planar_arm(
        controlarm.ArmParams(masses=[1, 2, 3], lengths=[0.5] * 3, inertias=[0.1, 0.2, 0.4])
    )
    worst = box.arm_at(arm, np.ones(box.dimension(arm)))
    assert_allclose(worst.theta_values()["m"], [1.03, 2.3, 3.3])


def test_the_box_of_a_chain_model_per_link():
    doc = {
        "format": "controlarm-model",
        "arm": {
            "kind": "urdf",
            "links": {
                "a": {"mass": 2.0, "com": [0.0, 0.0, 0.1], "inertia": [1, 0, 0, 2, 0, 4]},
                "b": {"mass": 1.0, "com": [0.1, 0.0, 0.0], "inertia": [1, 0, 0, 1, 0, 1]},
            },
        },
        "std": {
            "links": {
                "a": {
                    "mass": 0.02,
                    "com": [0.0, 0.0, 0.001],
                    "inertia": [0.01, 0, 0, 0.1, 0, 0.1],
                },
                "b": {"mass": 0.01, "com": [0.0, 0.0, 0.0], "inertia": [0.0] * 6},
            }
        },
    }
    box = Uncertainty.from_model(doc, sigmas=2.0)
    assert_allclose(box.mass, (0.02, 0.02))
    assert_allclose(box.com, (0.02, 0.0))
    assert_allclose(box.inertia, (0.1, 0.0))  # the largest of the diagonal's 2 std / value


def test_bad_sigmas_are_refused_by_name():
    with pytest.raises(ValueError, match="sigmas must be a positive number, got -1"):
        Uncertainty.from_model(PLANAR, sigmas=-1)


def _geared_arm(rotor=(0.002, 0.003, 0.001), gear=(20.0, 15.0, 10.0)):
    params = controlarm.ArmParams.paper().replace(rotor_inertia=rotor, gear_ratio=gear)
    return controlarm.planar_arm(params)


def test_rotor_inertia_ranges_scale_the_reflected_inertia_alone():
    arm = _geared_arm()
    box = Uncertainty(mass=0.0, length=0.0, inertia=0.0, rotor_inertia=(0.1, 0.2, 0.3))
    assert box.dimension(arm) == 3
    z = np.array([1.0, -1.0, 0.5])
    scaled = box.arm_at(arm, z)
    assert scaled.shares_model(arm)
    f = 1 + np.array([0.1, 0.2, 0.3]) * z
    assert_allclose(scaled.theta_values()["rotor_inertia"], [0.002, 0.003, 0.001] * f)
    assert tuple(scaled.arm_params.rotor_inertia) == tuple(scaled.theta_values()["rotor_inertia"])
    # by hand: the rotors add diag(N^2 J_m) to the mass matrix and nothing else
    q = np.random.default_rng(3).uniform(-2, 2, 3)
    gear2 = np.array([20.0, 15.0, 10.0]) ** 2
    extra = np.diag(gear2 * np.array([0.002, 0.003, 0.001]) * (f - 1))
    assert_allclose(scaled.mass_matrix(q) - arm.mass_matrix(q), extra, atol=1e-12)
    assert_allclose(scaled.gravity(q), arm.gravity(q), atol=1e-12)
    assert box.describe(arm, z) == "rotor_inertia +10/-20/+15 %"
    assert box.text(arm) == "+-[10, 20, 30] % on rotor_inertia"


def test_rotor_inertia_is_ignored_on_an_arm_without_rotors():
    box = Uncertainty(mass=0.1, length=0.0, inertia=0.0, rotor_inertia=0.2)
    arm = controlarm.planar_arm()  # no rotor inertia: not a parameter of its model
    assert box.dimension(arm) == 3
    assert "rotor_inertia" not in box.arm_at(arm, np.ones(3)).theta_values()
    with pytest.raises(ValueError, match=r"uncertainty\.rotor_inertia .*0\.7"):
        Uncertainty(rotor_inertia=0.7)


def test_a_model_with_identified_rotor_inertia_gets_its_range(tmp_path):
    from controlarm.identify import fourier_reference, identify, load_model, write_model

    true = _geared_arm(rotor=(0.002, 0.003, 0.004))
    exc = fourier_reference(3, period=4.0, harmonics=3, seed=0)
    t = np.arange(0.0, 8.0, 2e-3)
    q, qd, qdd = (v.T for v in exc.evaluate(t))
    tau = true.inverse_dynamics(q, qd, qdd)
    noisy = tau + 0.01 * np.random.default_rng(5).standard_normal(tau.shape)
    res = identify(
        _geared_arm(rotor=(0.001,) * 3),
        {"t": t, "q": q, "qd": qd, "qdd": qdd, "tau": noisy},
        rotor_inertia=True,
    )
    path = write_model(tmp_path / "model.toml", res)
    box = Uncertainty.from_model(path, sigmas=3.0)
    jm, sd = res.parameters["rotor_inertia"], res.std["rotor_inertia"]
    # the planar arm's first rotor is grouped with link 1's inertia (nan: the blanket
    # 10 %); the others are base parameters of their own: 3 std relative to the value
    assert math.isnan(sd[0])
    assert np.all(np.isfinite(sd[1:]))
    assert_allclose(box.rotor_inertia, (0.1, *(3 * sd[1:] / jm[1:])), rtol=1e-9)
    assert_allclose(jm[1:], [0.003, 0.004], rtol=0.05)  # near the true rotors
    arm = load_model(path)
    top = box.arm_at(arm, np.ones(box.dimension(arm)))
    assert_allclose(
        top.theta_values()["rotor_inertia"], jm * (1 + np.array(box.rotor_inertia)), rtol=1e-12
    )
