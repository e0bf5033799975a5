"""fit: recovering a known Sugeno FIS, imitating a saturated PD torque surface on
held-out points, constraints kept through the solve, symmetry, regularisation,
Mamdani support and clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm.fuzzy as fz
from controlarm.fuzzy import FIS, MembershipFunction, Rule, Variable
from tests.fuzzy.test_parameters import gauss_fis

MF = MembershipFunction
GRID_12 = np.array([[a, b] for a in np.linspace(-1, 1, 12) for b in np.linspace(-1, 1, 12)])
GRID_15 = np.array([[a, b] for a in np.linspace(-1, 1, 15) for b in np.linspace(-1, 1, 15)])
HELD_OUT = np.random.default_rng(5).uniform(-1, 1, (400, 2))
KP, KD = 1.5, 0.8


def torque(x: np.ndarray) -> np.ndarray:
    """A PD law saturated by tanh, on normalised e and de: not linear, not a FIS."""
    return np.tanh(KP * x[:, 0] + KD * x[:, 1])


def first_order_pd(kind: str = "trimf") -> FIS:
    """N/Z/P on each input, one linear consequent per rule (ANFIS's form).

    ``trimf``: the paper's triangles; ``gbellmf``: ANFIS's bells on the same peaks.
    """
    shapes = {
        "trimf": ([-2, -1, 0], [-1, 0, 1], [0, 1, 2]),
        "gbellmf": ([0.5, 2, -1], [0.5, 2, 0], [0.5, 2, 1]),
    }[kind]

    def var(name: str) -> Variable:
        return Variable(
            name, (-1, 1), [MF(t, kind, p) for t, p in zip("NZP", shapes, strict=True)]
        )

    outs = [MF(f"r{i}{j}", "linear", [0, 0, (i + j - 2) / 2]) for i in range(3) for j in range(3)]
    rules = [Rule([i + 1, j + 1], [3 * i + j + 1]) for i in range(3) for j in range(3)]
    return FIS("pd1", "sugeno", [var("e"), var("de")], [Variable("u", (-1, 1), outs)], rules)


def test_recovers_a_known_sugeno_fis_from_noise_free_samples():
    truth = gauss_fis()  # smooth Gaussians, nine distinct constants: locally identifiable
    spec = fz.fis_parameters(truth)
    rng = np.random.default_rng(0)
    start = fz.with_parameters(
        truth, spec.values * (1 + 0.05 * rng.standard_normal(len(spec))), spec=spec
    )
    res = fz.fit(start, GRID_12, fz.evalfis(truth, GRID_12))
    assert res.success, res.message
    assert res.status == "Solve_Succeeded"
    assert res.rms_start > 1e-2  # the start was really off
    # the Jacobian's condition number at the truth is ~1.5e3, so an RMS of ~1e-11
    # bounds the parameter error well below 1e-6 (measured: ~7e-9)
    assert np.abs(res.parameters - spec.values).max() < 1e-6
    assert res.rms < 1e-9
    assert res.constraint_violation == 0
    assert res.iterations < 50


def test_fits_a_saturated_pd_torque_surface_within_one_percent_on_held_out_points():
    start = first_order_pd("gbellmf")
    res = fz.fit(start, GRID_12, torque(GRID_12))
    assert res.success, res.message
    err = fz.evalfis(res.fis, HELD_OUT) - torque(HELD_OUT)
    rms = np.sqrt(np.mean(err**2))
    peak = np.abs(torque(HELD_OUT)).max()
    assert rms < 0.01 * peak, (rms, peak)  # measured: about 0.07 % of the peak torque
    start_err = fz.evalfis(start, HELD_OUT) - torque(HELD_OUT)
    assert rms < 0.01 * np.sqrt(np.mean(start_err**2))
    assert res.constraint_violation <= 1e-9
    centres = [[mf.params[2] for mf in var.mfs] for var in res.fis.inputs]
    assert all(c == sorted(c) for c in centres)  # peaks still ordered


def test_triangles_stay_ordered_overlapping_and_covering_through_a_fit():
    start = first_order_pd("trimf")
    res = fz.fit(start, GRID_12, torque(GRID_12))
    assert res.success, res.message  # "Stalled" at a kink of the triangles, or converged
    err = fz.evalfis(res.fis, HELD_OUT) - torque(HELD_OUT)
    start_err = fz.evalfis(start, HELD_OUT) - torque(HELD_OUT)
    assert np.sqrt(np.mean(err**2)) < 0.05 * np.sqrt(np.mean(start_err**2))  # measured: 0.03
    assert res.constraint_violation <= 1e-9
    moved = np.abs(res.parameters - res.spec.values)[: 2 * 9].max()
    assert moved > 0.1  # the MFs did move, so the checks below could fail
    xs = np.linspace(-1, 1, 401)
    for var in res.fis.inputs:
        for mf in var.mfs:
            a, b, c = mf.params
            assert a < b < c
        peaks = [mf.params[1] for mf in var.mfs]
        assert peaks == sorted(peaks)
        assert var.mfs[0].params[0] < -1  # the outer supports reach past the ends
        assert var.mfs[2].params[2] > 1
        mus = np.array([fz.evalmf(xs, mf.params, mf.type) for mf in var.mfs])
        assert mus.max(axis=0).min() > 0


def test_consequents_alone_are_a_linear_least_squares_solved_exactly():
    paper = fz.paper_fis()
    target = fz.with_parameters(
        paper, [-1.2, -0.7, 0.1, 0.4, 1.1], spec=fz.fis_parameters(paper, mf=False)
    )
    res = fz.fit(paper, GRID_12, fz.evalfis(target, GRID_12), mf=False)
    assert res.success
    assert_allclose(res.parameters, [-1.2, -0.7, 0.1, 0.4, 1.1], rtol=0, atol=1e-9)
    assert res.fis.inputs == paper.inputs  # the MFs were not touched


def test_symmetric_fit_is_exactly_antisymmetric():
    res = fz.fit(fz.paper_fis(), GRID_12, torque(GRID_12), symmetric=True, max_iter=40)
    assert len(res.parameters) == 10
    assert res.rms < 0.5 * res.rms_start
    assert_allclose(fz.evalfis(res.fis, -HELD_OUT), -fz.evalfis(res.fis, HELD_OUT), atol=1e-15)


def test_regularization_keeps_the_fis_near_its_start():
    start = first_order_pd("gbellmf")  # consequents only: a convex problem, fast
    x, y = GRID_12, torque(GRID_12)
    free = fz.fit(start, x, y, mf=False)
    held = fz.fit(start, x, y, mf=False, regularization=1.0)
    p0 = free.spec.values
    assert np.linalg.norm(held.parameters - p0) < 0.5 * np.linalg.norm(free.parameters - p0)
    assert free.rms < held.rms < held.rms_start
    # the consequents enter linearly, y = Phi p, so the documented objective
    # J = 1/2 mean(((Phi p - y) / w)^2) + lam/2 mean(((p - p0) / s)^2) (w = s = 2, the
    # output range's width) has its minimum where the normal equations hold
    spec = held.spec
    phi = np.column_stack(
        [
            fz.evalfis(fz.with_parameters(start, np.eye(len(spec))[k], spec=spec), x)
            for k in range(len(spec))
        ]
    )
    m, n, lam = len(x), len(spec), 1.0
    lhs = phi.T @ phi / (m * 4) + lam / (n * 4) * np.eye(n)
    rhs = phi.T @ y / (m * 4) + lam / (n * 4) * p0
    assert_allclose(held.parameters, np.linalg.solve(lhs, rhs), rtol=0, atol=1e-9)  # got 1e-15


def test_mamdani_centroid_fits_its_input_mfs_and_other_cases_say_why_not():
    e = Variable("e", (-1, 1), [MF("n", "trimf", [-2, -1, 1]), MF("p", "trimf", [-1, 1, 2])])
    u = Variable("u", (-1, 1), [MF("n", "trimf", [-2, -1, 1]), MF("p", "trimf", [-1, 1, 2])])
    fis = FIS("m", "mamdani", [e], [u], [Rule([1], [1]), Rule([2], [2])])
    spec = fz.fis_parameters(fis, rules=False)
    target = fz.with_parameters(
        fis, spec.values + np.array([0, 0.2, 0.1, -0.3, 0.1, 0]), spec=spec
    )
    xs = np.linspace(-1, 1, 41)
    res = fz.fit(fis, xs, fz.evalfis(target, xs), rules=False, max_iter=50)
    assert res.rms < 0.2 * res.rms_start
    with pytest.raises(ValueError, match="needs rules=False: the engine samples its output MFs"):
        fz.fit(fis, xs, fz.evalfis(target, xs))
    mom = FIS("m", "mamdani", [e], [u], fis.rules, defuzz_method="mom")
    with pytest.raises(ValueError, match="defuzz_method='mom' picks a grid point"):
        fz.fit(mom, xs, np.zeros(41), rules=False)


def test_bad_samples_and_options_are_refused_clearly():
    fis = fz.paper_fis()
    x = GRID_12
    with pytest.raises(ValueError, match=r"x must have shape \(N, 2\)"):
        fz.fit(fis, x[:, :1], np.zeros(len(x)))
    with pytest.raises(ValueError, match=r"y must have shape \(144,\) or \(144, 1\)"):
        fz.fit(fis, x, np.zeros(10))
    with pytest.raises(ValueError, match="must be finite"):
        fz.fit(fis, x, np.full(len(x), np.nan))
    with pytest.raises(ValueError, match="regularization must be a number >= 0, got -1"):
        fz.fit(fis, x, np.zeros(len(x)), regularization=-1)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 1, got 0"):
        fz.fit(fis, x, np.zeros(len(x)), max_iter=0)
    with pytest.raises(ValueError, match="spec was built with mf=False"):
        fz.fit(fis, x, np.zeros(len(x)), spec=fz.fis_parameters(fis, mf=False))


def test_result_reads_like_an_optimize_result():
    res = fz.fit(fz.paper_fis(), GRID_12, torque(GRID_12), mf=False)
    assert res.success is True
    assert res.status == "Solve_Succeeded"
    assert "IPOPT: Solve_Succeeded after" in res.message
    assert res.iterations >= 1
    assert res.wall_time > 0
    assert res.objective >= 0
    assert res.spec.names == fz.fis_parameters(fz.paper_fis(), mf=False).names
    assert_allclose(
        res.rms, np.sqrt(np.mean((fz.evalfis(res.fis, GRID_12) - torque(GRID_12)) ** 2))
    )


def test_a_fitted_fis_round_trips_through_a_fis_file(tmp_path):
    res = fz.fit(first_order_pd("gbellmf"), GRID_12, torque(GRID_12), max_iter=15)
    back = fz.read_fis(fz.write_fis(res.fis, tmp_path / "fitted.fis"))
    assert back == res.fis
    assert fz.fis_parameters(back).values.tobytes() == res.parameters.tobytes()  # bit-equal
    assert_allclose(fz.evalfis(back, HELD_OUT), fz.evalfis(res.fis, HELD_OUT), rtol=0, atol=1e-12)
