"""A large arm's NLP made small in C (:mod:`controlarm.tune._compact`, the Jacobian
products of :mod:`controlarm.tune._shooting`) is the NLP it was: the same objective,
constraints, gradient and constraint Jacobian at random points, on a small arm forced
onto the URDF arms' path; the constants moved to parameters get their values."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_array_equal

import controlarm.tune._compact as compact
import controlarm.tune._shooting as shooting
from controlarm.tune import TuningProblem
from controlarm.tune._compact import WindowConstants
from controlarm.tune._nlp import build_nlp

from ._small import FAST
from .test_split_shooting import _problem as split_problem


def _problem() -> TuningProblem:
    # test_split_shooting's step (unequal amplitudes from a non-zero start: no constant
    # over the window is uniform; CasADi writes a uniform one as one number, a constant)
    return replace(split_problem(), solver=FAST.replace(duration=0.6, constraint_dt=0.01))


def _clear_caches() -> None:
    for fn in (shooting._split_rhs, shooting._split_jacobian, shooting._split_arm_rhs):
        fn.cache_clear()


def _values(nlp, points):
    """f, g, grad f and the Jacobian of g (dense) at each point, at the NLP's parameters."""
    x, p, f, g = nlp.nlp["x"], nlp.nlp["p"], nlp.nlp["f"], nlp.nlp["g"]
    fn = ca.Function("v", [x, p], [f, g, ca.gradient(f, x), ca.densify(ca.jacobian(g, x))])
    par = nlp.parameter(None, 1, 0.02)
    return [[np.array(v) for v in fn(z, par)] for z in points]


@pytest.fixture(scope="module", params=[None, 0.004], ids=["continuous", "sampled"])
def nlps(request):
    """The problem's NLP on the split path (the threshold 0), compact and as before;
    continuous, and at a sample time (the arm's right-hand side in the substeps)."""
    problem = _problem()
    if request.param is not None:
        problem = problem.with_changes({"sample_time": request.param})
    mp = pytest.MonkeyPatch()
    mp.setattr(shooting, "_SPLIT_INSTRUCTIONS", 0)
    mp.setattr(compact, "WINDOW_MIN", 100)  # the small arm's window is short
    mp.setattr(compact, "NEARLY_DENSE", 0.9)  # its constant rows (t = 0) a larger share
    out = {}
    try:
        for name, on in (("before", False), ("compact", True)):
            mp.setattr(shooting, "_JACOBIAN_PRODUCTS", on)
            mp.setattr(compact, "DENSE_JACOBIAN", on)
            mp.setattr(compact, "WINDOW_PARAMETERS", on)
            _clear_caches()
            out[name] = build_nlp(problem)
    finally:
        mp.undo()
        _clear_caches()
    return out


def test_the_compact_nlp_is_the_nlp_before(nlps):
    before, now = nlps["before"], nlps["compact"]
    rng = np.random.default_rng(24)
    lo, hi = before.lbx, before.ubx
    points = [lo + (hi - lo) * rng.uniform(0.2, 0.8, lo.size) for _ in range(3)]
    want = _values(before, points)
    got = _values(now, points)
    # a sampled loop's stability rows square the rest Jacobian 2^20 times: their
    # rounding grows by up to that factor
    guard = np.array(["stability" in name for name in before.constraint_names])
    loose = 2.0**shooting._SQUARINGS * np.finfo(float).eps
    for w, v in zip(want, got, strict=True):
        for k, (a, b) in enumerate(zip(w, v, strict=True)):  # f, g, grad f, jac g
            assert_array_equal(np.isnan(a), np.isnan(b))  # the stability barrier's NaN
            a, b = np.nan_to_num(a), np.nan_to_num(b)
            rows = ~guard if k in (1, 3) else slice(None)
            scale = max(np.abs(a[rows]).max(), 1e-300)
            assert np.abs(b[rows] - a[rows]).max() <= 1e-12 * scale
            if k in (1, 3) and guard.any():
                assert np.abs(b[guard] - a[guard]).max() <= loose * np.abs(a[guard]).max()
    assert np.abs(np.array(want[0][3])).max() > 0.0  # the Jacobians are not vacuous


def test_the_jacobian_is_dense_and_the_window_constants_are_parameters(nlps):
    before, now = nlps["before"], nlps["compact"]
    x = before.nlp["x"]
    sp0 = ca.jacobian_sparsity(before.nlp["g"], x)
    sp1 = ca.jacobian_sparsity(now.nlp["g"], now.nlp["x"])
    assert sp0.nnz() < sp0.numel()  # the rows at t = 0 depend on no gain ...
    assert sp1.nnz() == sp1.numel()  # ... and now on all, by an exact zero
    # the right-hand side's derivatives: products with its Jacobian, a forward sweep before
    called = {}
    for name, nlp in nlps.items():
        xs, g = nlp.nlp["x"], nlp.nlp["g"]
        jac = ca.Function("j", [xs, nlp.nlp["p"]], [ca.jacobian(g, xs)])
        called[name] = {f.name() for f in jac.find_functions()}
    rhs = {"jac_loop_rhs", "jac_arm_rhs"}
    assert called["compact"] & rhs
    assert not called["before"] & rhs
    assert before.window_values.size == 0
    extra = now.nlp["p"].numel() - before.nlp["p"].numel()
    assert extra == now.window_values.size > 0
    # the reference inputs over the window among them: each joint's q_ref = q0 + a,
    # held at every step (N = 0.6 s / the step: 2 ms, or the sample time)
    N = round(0.6 / now.step)
    ref = np.tile(np.array([0.1 + 0.8, 0.2 - 0.5])[:, None], (1, N)).ravel(order="F")
    blocks = [now.window_values[k : k + ref.size] for k in range(0, extra - ref.size + 1, N)]
    assert any(np.array_equal(b, ref) for b in blocks)


def test_the_parameters_are_what_the_nlp_reads(nlps):
    """Other values in the window's parameters give another objective: the constants are
    read from ``p``, not from the graph."""
    now = nlps["compact"]
    fn = ca.Function("f", [now.nlp["x"], now.nlp["p"]], [now.nlp["f"]])
    par = now.parameter(None, 1, 0.02)
    # a point inside the sampled loop's stable region (f is NaN outside)
    z, f0 = next(
        (z, float(fn(z, par)))
        for c in (0.5, 0.3, 0.7, 0.2)
        if np.isfinite(float(fn(z := now.lbx + c * (now.ubx - now.lbx), par)))
    )
    wrong = par.copy()
    wrong[-now.window_values.size :] *= 1.1
    assert abs(float(fn(z, wrong)) - f0) > 1e-3 * abs(f0)


def test_window_constants_by_hand():
    t = np.arange(5) * 0.1
    weights = np.tile(t, (3, 1))  # the ITAE's time weights, 3 joints
    w = WindowConstants(True)
    small, uniform = np.ones((2, 2)) * [[1.0], [2.0]], np.full((3, 5), 7.0)
    mp = pytest.MonkeyPatch()
    mp.setattr(compact, "WINDOW_MIN", 10)
    try:
        sym = w(ca.DM(weights))
        assert w(small) is small
        assert w(uniform) is uniform
    finally:
        mp.undo()
    assert isinstance(sym, ca.MX)
    assert sym.is_symbolic()
    assert sym.shape == (3, 5)
    assert_array_equal(w.values(), np.repeat(t, 3))  # column-major: t_0 three times, ...
    back = ca.Function("b", [], [w.substituted(2 * sym)])()["o0"]
    assert_array_equal(np.array(back), 2 * weights)
    off = WindowConstants(False)
    assert off(weights) is weights
    assert off.values().size == 0
    with pytest.raises(ValueError, match=r"value must be a matrix \(2-D\), got shape \(5,\)"):
        w(t)
