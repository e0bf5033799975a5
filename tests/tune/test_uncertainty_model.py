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
