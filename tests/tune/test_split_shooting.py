"""The shooting of a large loop (its RK4 stages calls of one right-hand side, the arm's
parameters not differentiated) is the inlined shooting's, value and gain derivatives."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm.tune._shooting as shooting
import controlarm.tune._step_requirements as step_requirements
from controlarm.tune import Requirements, Scenario, TuningProblem
from controlarm.tune._nlp import build_nlp, shooting_of

from ._small import BOUNDS, FAST, TWO


def _problem():
    return TuningProblem(
        controller="pid",
        arm=TWO,
        scenarios=(Scenario(amplitude=(0.8, -0.5), initial=(0.1, 0.2)),),
        requirements=Requirements(tau_max=30.0),
        bounds=BOUNDS,
        solver=FAST.replace(duration=0.6),
        uncertainty=None,
    )


@pytest.fixture
def both(monkeypatch):
    """The problem's shooting inlined (the threshold high) and split (the threshold 0)."""
    problem = _problem()
    out = {}
    for name, limit in (("inlined", 10**9), ("split", 0)):
        monkeypatch.setattr(shooting, "_SPLIT_INSTRUCTIONS", limit)
        out[name] = shooting_of(problem)[2]
    return out


def test_the_split_step_is_the_inlined_step(both):
    a, b = both["inlined"], both["split"]
    assert a.step.class_name() == "SXFunction"
    assert b.step.class_name() == "MXFunction"
    rng = np.random.default_rng(4)
    p = a.vector({"pid.kp": [80.0, 40.0], "pid.ki": [30.0, 10.0], "pid.kd": [9.0, 3.0]})
    for _ in range(3):
        x = rng.normal(size=a.nstates)
        u = rng.normal(size=a.step.size1_in(3))
        for got, want in zip(b.step(x, 0.1, p, u), a.step(x, 0.1, p, u), strict=True):
            assert_allclose(np.array(got), np.array(want), rtol=1e-13, atol=1e-13)
        r_b, J_b = b.residual(x, u, p)
        r_a, J_a = a.residual(x, u, p)
        assert_allclose(np.array(r_b), np.array(r_a), rtol=1e-13, atol=1e-13)
        assert_allclose(np.array(J_b), np.array(J_a), rtol=1e-13, atol=1e-13)


def test_gain_derivatives_kept_arm_derivatives_dropped(both):
    a = both["inlined"]
    p = a.vector({"pid.kp": [80.0, 40.0], "pid.ki": [30.0, 10.0], "pid.kd": [9.0, 3.0]})
    x = np.resize([0.3, -0.2, 0.5, 0.1, 0.0, 0.05], a.nstates)
    u = np.full(a.step.size1_in(3), 0.4)
    P = ca.MX.sym("p", p.size)
    jac = {}
    for name, sh in both.items():
        xn = sh.step(x, 0.0, P, u)[0]
        jac[name] = np.array(ca.Function("j", [P], [ca.jacobian(xn, P)])(p))
    gains = [
        i for k, sl in a.slices.items() if k.startswith("pid.") for i in range(sl.start, sl.stop)
    ]
    arm = [
        i for k, sl in a.slices.items() if k.startswith("arm.") for i in range(sl.start, sl.stop)
    ]
    assert_allclose(jac["split"][:, gains], jac["inlined"][:, gains], rtol=1e-12, atol=1e-14)
    assert np.abs(jac["inlined"][:, arm]).max() > 1e-6  # the arm moves the step ...
    assert np.abs(jac["split"][:, arm]).max() == 0.0  # ... not differentiated when split


def test_the_split_nlp_is_the_inlined_nlp(monkeypatch):
    """f, g and the Jacobian of g in the gains: the same up to rounding (the Newton steps'
    Jacobian held constant: exact at the root, which the steps reach)."""
    problem = _problem()
    gains = {"kp": (80.0, 40.0), "ki": (30.0, 10.0), "kd": (9.0, 3.0)}
    out = {}
    # the envelope rows on the grid for both: a large arm's at every step (the split
    # path's own, checked against DOP853 in test_envelope_rows) are more rows
    monkeypatch.setattr(step_requirements, "_envelope", lambda s: s.progress)
    for name, limit in (("inlined", 10**9), ("split", 0)):
        monkeypatch.setattr(shooting, "_SPLIT_INSTRUCTIONS", limit)
        nlp = build_nlp(problem)
        x, g = nlp.nlp["x"], nlp.nlp["g"]
        fn = ca.Function("v", [x, nlp.nlp["p"]], [nlp.nlp["f"], g, ca.jacobian(g, x)])
        z = np.zeros(x.numel())
        z[: nlp.coding.size] = nlp.coding.encode(gains)
        out[name] = [np.array(v) for v in fn(z, nlp.parameter(None, 1, 0.0))]
    for got, want in zip(out["split"], out["inlined"], strict=True):
        assert_allclose(got, want, rtol=1e-9, atol=1e-10)


def test_the_split_sampled_shooting_is_the_inlined_one(monkeypatch):
    """At a sample time: the step, the residual and the rest Jacobian the same values."""
    problem = _problem().with_changes({"sample_time": 0.004})
    shoots = {}
    for name, limit in (("inlined", 10**9), ("split", 0)):
        monkeypatch.setattr(shooting, "_SPLIT_INSTRUCTIONS", limit)
        shoots[name] = shooting_of(problem)[2]
    a, b = shoots["inlined"], shoots["split"]
    assert b.step.class_name() == "MXFunction"
    p = a.vector({"pid.kp": [80.0, 40.0], "pid.ki": [30.0, 10.0], "pid.kd": [9.0, 3.0]})
    rng = np.random.default_rng(5)
    for _ in range(2):
        x = rng.normal(size=a.nstates)
        u = rng.normal(size=a.step.size1_in(3))
        for got, want in zip(b.step(x, 0.0, p, u), a.step(x, 0.0, p, u), strict=True):
            assert_allclose(np.array(got), np.array(want), rtol=1e-12, atol=1e-13)
        for got, want in zip(b.residual(x, u, p), a.residual(x, u, p), strict=True):
            assert_allclose(np.array(got), np.array(want), rtol=1e-12, atol=1e-13)
        got, want = b.rest_jacobian(x, u, p), a.rest_jacobian(x, u, p)
        assert_allclose(np.array(got), np.array(want), rtol=1e-12, atol=1e-13)
