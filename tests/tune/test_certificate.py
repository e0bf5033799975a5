"""The certificate's statistics and the uncertainty box, against formulas by hand."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

import controlarm
from controlarm.tune import Certificate, TuningProblem, Uncertainty, failure_bound


@pytest.mark.parametrize("samples", [1, 20, 300, 1000])
def test_no_failure_bound_is_one_minus_alpha_to_the_one_over_n(samples):
    # P(0 failures) = (1 - p)^N = alpha  <=>  p = 1 - alpha^(1/N)
    assert_allclose(failure_bound(0, samples), 1 - 0.05 ** (1 / samples), rtol=1e-10)


@pytest.mark.parametrize(("k", "n"), [(1, 300), (4, 300), (17, 50), (49, 50)])
def test_the_bound_is_where_k_or_fewer_failures_have_probability_alpha(k, n):
    p = failure_bound(k, n, 0.95)
    assert_allclose(stats.binom.cdf(k, n, p), 0.05, rtol=1e-8)
    assert p > k / n  # above the observed rate
    assert failure_bound(k, n, 0.99) > p  # more confidence, a wider bound


def test_bound_edges_and_bad_input():
    assert failure_bound(5, 5) == 1.0
    assert round(failure_bound(0, 300) * 100, 1) == 1.0  # "below 1.0 %" for 0 of 300
    with pytest.raises(ValueError, match="need 0 <= failures <= samples"):
        failure_bound(4, 3)
    with pytest.raises(ValueError, match="confidence must be in"):
        failure_bound(0, 3, 1.0)


def test_certificate_text_states_the_claim():
    c = Certificate(
        samples=300,
        failures=0,
        confidence=0.95,
        bound=failure_bound(0, 300),
        seed=0,
        uncertainty="+-10 % on mass",
        horizon=30.0,
    )
    assert c.text().startswith("0 of 300 arms (+-10 % on mass) failed: with 95 % confidence")
    assert c.text().endswith("below 1.0 %")
    assert c.fraction == 1.0


def test_the_box_points_map_to_factors_and_back():
    arm = controlarm.planar_arm()
    box = Uncertainty(mass=0.2, length=0.1, inertia=0.0, payload=0.5)
    assert box.dimension(arm) == 3 + 3 + 1
    z = np.array([1, -1, 0.5, 0, 1, -1, 1.0])
    a = box.arm_at(arm, z)
    v, v0 = a.theta_values(), arm.theta_values()
    assert_allclose(v["m"], v0["m"] * [1.2, 0.8, 1.1])
    assert_allclose(v["L"], v0["L"] * [1.0, 1.1, 0.9])
    assert_allclose(v["J"], v0["J"])
    assert_allclose(v["payload"], [0.5])
    assert "mass +20/-20/+10 %" in box.describe(arm, z)
    # corners: all up (with the payload), all down, and masses against the rest
    C = box.corners(arm)
    assert C.shape == (4, 7)
    assert np.all(np.abs(C) == 1.0)
    rng = np.random.default_rng(0)
    Z = box.sample(arm, rng, 200)
    assert Z.shape == (200, 7)
    assert np.all(np.abs(Z) <= 1.0)
    # a chain has centres of mass instead of lengths
    chain = controlarm.urdf_arm(controlarm.arm.sample_urdf("arm6"))
    assert [f for f, _ in Uncertainty().factors(chain)] == ["mass", "com", "inertia"]
    assert Uncertainty().dimension(chain) == 18
    moved = Uncertainty().arm_at(chain, np.r_[np.zeros(6), np.ones(6), np.zeros(6)])
    assert_allclose(moved.theta_values()["c"], 1.1 * chain.theta_values()["c"])


def test_the_problem_takes_its_uncertainty_from_python_toml_and_settings(tmp_path):
    assert TuningProblem().uncertainty == Uncertainty()
    assert TuningProblem(uncertainty=0).uncertainty is None
    assert TuningProblem(uncertainty=0.2).uncertainty == Uncertainty.uniform(0.2)
    p = TuningProblem().with_changes({"uncertainty.payload": 0.3, "uncertainty.mass": 0.05})
    assert p.uncertainty == Uncertainty(mass=0.05, payload=0.3)
    cfg = tmp_path / "u.toml"
    cfg.write_text('controller = "pd"\n[uncertainty]\nmass = 0.2\ninertia = 0\n')
    assert TuningProblem.from_toml(cfg).uncertainty == Uncertainty(mass=0.2, inertia=0.0)
    cfg.write_text('controller = "pd"\nuncertainty = 0\n')
    assert TuningProblem.from_toml(cfg).uncertainty is None
    with pytest.raises(ValueError, match=r"uncertainty\.mass must be a relative range"):
        Uncertainty(mass=0.7)
    with pytest.raises(ValueError, match="uncertainty must be a relative range"):
        TuningProblem(uncertainty=math.inf)
