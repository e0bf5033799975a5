"""The shared checks: messages that name what was wrong and what was received."""

from __future__ import annotations

import numpy as np
import pytest

from controlarm._validation import (
    as_per_link,
    check_finite,
    did_you_mean,
    reject_unknown,
)


def test_did_you_mean_suggests_the_closest_or_nothing():
    assert did_you_mean("overshot", ["overshoot", "undershoot"]) == " (did you mean 'overshoot'?)"
    assert did_you_mean("zzz", ["overshoot"]) == ""


def test_reject_unknown_names_the_key_and_the_known_ones():
    reject_unknown("parameter key", ["pid.kp"], ["pid.kp", "pid.kd"])  # fine
    with pytest.raises(ValueError, match=r"unknown parameter key 'pid\.kq' \(did you mean"):
        reject_unknown("parameter key", ["pid.kq"], ["pid.kp", "pid.kd"])
    with pytest.raises(ValueError, match="known: none"):
        reject_unknown("input", ["u"], [])


def test_check_finite():
    assert check_finite("x", 2) == 2.0
    with pytest.raises(ValueError, match="x must be finite, got nan"):
        check_finite("x", float("nan"))


def test_as_per_link_broadcasts_checks_and_names_the_entry():
    np.testing.assert_array_equal(as_per_link("kp", 2.0, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(as_per_link("kp", [1, 2, 3], 3), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="kp must have 3 entries"):
        as_per_link("kp", [1, 2], 3)
    with pytest.raises(ValueError, match="must be a number or a sequence"):
        as_per_link("kp", "111", 3)
    with pytest.raises(ValueError, match="must be a number or a sequence"):
        as_per_link("kp", {"a": 1}, 3)
    with pytest.raises(ValueError, match="kp must be a number or a sequence of numbers, got None"):
        as_per_link("kp", None, 3)  # not "kp[0] must be finite, got nan"
    with pytest.raises(ValueError, match="one entry per link"):
        as_per_link("kp", 1.0, 3, allow_scalar=False)
    with pytest.raises(ValueError, match=r"tau_max\[1\]"):
        as_per_link("tau_max", [1.0, 0.0, 1.0], 3, minimum=0, strict=True)
    np.testing.assert_array_equal(as_per_link("x", [0.0], 1, minimum=0), [0.0])
