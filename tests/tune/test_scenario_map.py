"""Scenarios that differ only in their arm are one mapped call: the same NLP as one graph each."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm.tune._nlp as nlp_module
from controlarm.tune import SolverOptions, TuningProblem
from controlarm.tune._nlp import build_nlp

SMALL = SolverOptions(duration=0.6, dt=0.002, constraint_dt=0.05)


def _values(problem):
    nlp = build_nlp(problem)
    x = nlp.coding.encode(problem.baseline_gains())
    x = np.r_[x, np.full(nlp.lbx.size - x.size, 0.3)]
    p = nlp.parameter(0.4, len(problem.scenarios), 0.01)
    x_, p_ = nlp.nlp["x"], nlp.nlp["p"]
    f = ca.Function(
        "f",
        [x_, p_],
        [nlp.nlp["f"], nlp.nlp["g"], ca.jacobian(nlp.nlp["g"], x_), ca.gradient(nlp.nlp["f"], x_)],
    )
    final = np.array(nlp.final(x[: nlp.lbx.size])).ravel()
    return nlp.constraint_names, [np.array(v) for v in f(x, p)], final


@pytest.mark.parametrize(("controller", "sample_time"), [("pd", None), ("pd", 0.004)])
def test_mapped_scenarios_give_the_nlp_of_one_graph_each(monkeypatch, controller, sample_time):
    problem = TuningProblem(controller=controller, sample_time=sample_time, solver=SMALL)
    problem = problem.robust(0.1)  # three scenarios, one step: one group
    assert len(nlp_module._arm_groups(problem.scenarios)) == 1
    names, mapped, final = _values(problem)
    monkeypatch.setattr(nlp_module, "_arm_groups", lambda scenarios: {})
    names_one, each, final_one = _values(problem)
    assert names == names_one
    for a, b in zip(mapped, each, strict=True):
        assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert_allclose(final, final_one, rtol=1e-12, atol=1e-12)


def test_the_arms_of_a_group_are_parameters_swapped_without_rebuilding():
    problem = TuningProblem(controller="pd", solver=SMALL).robust(0.1)
    nlp = build_nlp(problem)
    assert nlp.arm_slots == (0, 1, 2)
    other = problem.arm.scaled(mass=[1.05, 0.9, 1.1], length=0.95)
    swapped = nlp.with_arms({2: other})
    sc = list(problem.scenarios)
    sc[2] = replace(sc[2], arm=other)
    rebuilt = build_nlp(replace(problem, scenarios=tuple(sc)))
    x = nlp.coding.encode(problem.baseline_gains())
    x = np.r_[x, np.zeros(nlp.lbx.size - x.size)]
    p = swapped.parameter(0.4, 3, 0.01)
    assert_allclose(p, rebuilt.parameter(0.4, 3, 0.01), rtol=0)
    for a, b in zip(swapped.evaluate(x, p), rebuilt.evaluate(x, p), strict=True):
        assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)
    # the third scenario really changed
    before = np.array(nlp.evaluate(x, nlp.parameter(0.4, 3, 0.01))[1])
    assert np.max(np.abs(before - np.array(rebuilt.evaluate(x, p)[1]))) > 1e-3
    with pytest.raises(ValueError, match="scenario 5 is not an arm slot"):
        nlp.with_arms({5: other})
