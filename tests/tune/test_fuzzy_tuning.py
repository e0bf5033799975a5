"""The fuzzy PD in the tuner: its gains searched as the PD gains of its linear region,
its input clipping smoothed only near the range's ends, and a small problem tuned."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.blocks._ops import clip_c1
from controlarm.tune import TuningProblem, tune
from controlarm.tune._gains import GainCoding

from . import _small


def test_the_product_coding_inverts_and_matches_its_symbolic_form():
    coding = GainCoding.from_bounds(
        ("kp", "kd", "ku"),
        2,
        {"kp": (1.0, 3000.0), "kd": (0.1, 500.0), "ku": (1.0, 500.0)},
        scales={"kp": ("ku", 0.5), "kd": ("ku", 0.25)},
    )
    gains = {"kp": (20.0, 3.0), "kd": (1.5, 0.2), "ku": (100.0, 400.0)}
    z = coding.encode(gains)
    # by hand: the kp entries are log(0.5 ku kp), the kd entries log(0.25 ku kd)
    assert_allclose(z[0:2], np.log([0.5 * 100 * 20, 0.5 * 400 * 3]), rtol=1e-15)
    assert_allclose(z[2:4], np.log([0.25 * 100 * 1.5, 0.25 * 400 * 0.2]), rtol=1e-15)
    for k, v in coding.decode(z).items():
        assert_allclose(v, gains[k], rtol=1e-13)
    x = ca.SX.sym("x", coding.size)
    sym = coding.symbolic(x)
    f = ca.Function("g", [x], [sym["kp"], sym["kd"]])
    kp, kd = (np.array(v).ravel() for v in f(z))
    assert_allclose(kp, gains["kp"], rtol=1e-13)
    assert_allclose(kd, gains["kd"], rtol=1e-13)
    with pytest.raises(ValueError, match="product ku\\*kp"):
        GainCoding.from_bounds(("kp",), 1, {"kp": (1, 2)}, scales={"kp": ("ku", 0.5)})
    with pytest.raises(ValueError, match="factor must be positive"):
        GainCoding.from_bounds(
            ("kp", "ku"), 1, {"kp": (1, 2), "ku": (1, 2)}, scales={"kp": ("ku", 0.0)}
        )


def test_the_fuzzy_kind_bounds_its_linear_region_gains():
    # the paper's FIS is (x1 + x2) / 2 inside [-1, 1] (Table 1's rules, Ruspini triangles):
    # near rest the fuzzy PD is a PD with ku kp / 2 and ku kd / 2
    p = TuningProblem(controller="fuzzy_pd")
    coding = p.coding()
    assert coding.scales == {"kp": ("ku", pytest.approx(0.5)), "kd": ("ku", pytest.approx(0.5))}
    n = 3
    assert_allclose(np.exp(coding.upper[:n]), p.bounds.kp[1])
    assert_allclose(np.exp(coding.upper[n : 2 * n]), p.bounds.kd[1])
    assert_allclose(np.exp(coding.upper[2 * n :]), p.bounds.ku[1])
    g = coding.decode(coding.upper)
    assert_allclose(np.multiply(g["ku"], g["kd"]) / 2, p.bounds.kd[1], rtol=1e-12)
    # ku left out of the search: the products' bounds are per-link bounds of kp and kd
    fixed = TuningProblem(controller="fuzzy_pd", tunable=("kp", "kd")).coding()
    ku = controlarm.default_ku(ArmParams.paper())
    assert fixed.scales == {}
    assert_allclose(np.exp(fixed.upper[:n]), p.bounds.kp[1] / (0.5 * ku), rtol=1e-12)
    assert_allclose(np.exp(fixed.lower[n:]), p.bounds.kd[0] / (0.5 * ku), rtol=1e-12)


def test_near_rest_the_fuzzy_pd_is_the_pd_of_its_linear_region():
    kp, kd, ku = 4.0, 0.5, 200.0
    ctrl = controlarm.fuzzy_pd(kp, kd, ku=ku, n=1, tau_max=100.0)
    lin = ctrl.linearize([], [1.0, 0.9, 0.0])  # q_ref, q, qd: e = 0.1, |kp e| = 0.4 < 1
    # tau = ku (kp e - kd qd) / 2: d tau / d (q_ref, q, qd)
    assert_allclose(np.ravel(lin.D), [ku * kp / 2, -ku * kp / 2, -ku * kd / 2], rtol=1e-9)


def test_the_c1_clip_is_exact_away_from_the_corners_with_a_continuous_slope():
    x = ca.SX.sym("x")
    s = 0.3
    y = clip_c1(x, -1.0, 1.0, s)
    f = ca.Function("f", [x], [y, ca.jacobian(y, x)])
    for v in np.r_[
        np.linspace(-3, -1.31, 7), np.linspace(-0.69, 0.69, 9), np.linspace(1.31, 3, 7)
    ]:
        val, slope = (float(a) for a in f(v))
        assert val == pytest.approx(np.clip(v, -1, 1), abs=1e-15)
        assert slope == pytest.approx(0.0 if abs(v) > 1 else 1.0, abs=1e-15)
    # continuous slope through the parabolas, monotone, never past the limits
    grid = np.linspace(-1.5, 1.5, 3001)
    vals, slopes = (np.array(a).ravel() for a in f.map(grid.size)(grid))
    assert np.all(np.diff(vals) >= 0)
    assert np.all(np.abs(vals) <= 1.0)
    assert np.max(np.abs(np.diff(slopes))) < 2 * (grid[1] - grid[0]) / (2 * s) + 1e-12
    exact = clip_c1(x, -1.0, 1.0, 0.0)
    assert float(ca.Function("e", [x], [exact])(1.7)) == 1.0


def test_the_smoothed_fuzzy_pd_is_the_exact_one_near_rest():
    exact = controlarm.fuzzy_pd(4.0, 0.5, ku=200.0, n=1, tau_max=100.0)
    smooth = exact.smoothed(1.0)
    for u in ([1.0, 0.9, 0.2], [1.0, 1.05, -0.5]):  # |kp e|, |kd qd| within 0.5
        # (the torque limit's smoothing, sqrt-form, 1 N m wide, moves the torque by
        # about s^2 / (4 d) at d N m from the limits: 2e-3 N m here)
        assert_allclose(smooth.output(0, [], u), exact.output(0, [], u), atol=5e-3)
    # near the range's end they differ (the optimiser's smoothing)
    u = [1.0, 0.75, 0.0]  # kp e = 1.0: the corner
    assert abs(smooth.output(0, [], u)[0] - exact.output(0, [], u)[0]) > 1.0


def test_a_small_fuzzy_pd_problem_is_tuned():
    solver = replace(_small.FAST, max_iter=150, settling_iterations=2)
    p = _small.small("fuzzy_pd", solver=solver)
    res = tune(p, bound=False)
    assert res.success, res.message
    assert res.runs[0].status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    g = res.gains
    assert np.all(np.multiply(g["ku"], g["kp"]) / 2 <= p.bounds.kp[1] * (1 + 1e-6))
    assert np.all(np.multiply(g["ku"], g["kd"]) / 2 <= p.bounds.kd[1] * (1 + 1e-6))
    # at least as good as the start: the settling search did not lose ground
    start = res.runs[0]
    assert res.worst_settling_time <= start.worst_settling + 1e-9 or not start.holds


def test_the_report_names_what_the_search_left_at_a_bound():
    from types import SimpleNamespace

    from controlarm.tune._report import at_bounds

    pd = TuningProblem(controller="pd")
    inside = {"kp": (100.0, 200.0, 300.0), "kd": (10.0, 20.0, 30.0)}
    assert at_bounds(SimpleNamespace(problem=pd, gains=inside)) == []
    edge = {"kp": (3000.0, 200.0, 1.0), "kd": (10.0, 20.0, 30.0)}
    assert at_bounds(SimpleNamespace(problem=pd, gains=edge)) == [
        "kp (link 3) at its lower bound 1",
        "kp (link 1) at its upper bound 3000",
    ]
    fuzzy = TuningProblem(controller="fuzzy_pd")
    # ku kd / 2 = 500 on links 1 and 2: the linear region's damping at its bound
    g = {"kp": (2.0, 2.0, 2.0), "kd": (2.0, 4.0, 0.1), "ku": (500.0, 250.0, 100.0)}
    assert at_bounds(SimpleNamespace(problem=fuzzy, gains=g)) == [
        "the linear-region gain 0.5 ku kd (links 1, 2) at its upper bound 500",
        "ku (link 1) at its upper bound 500",
    ]
    assert at_bounds(SimpleNamespace(problem=None, gains=g)) == []
