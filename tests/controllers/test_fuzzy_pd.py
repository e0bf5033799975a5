"""The fuzzy PD controller: its law, its defaults, closed loop, another FIS."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS
from controlarm.fuzzy import FIS, MembershipFunction, Rule, Variable, evalfis, paper_fis


def law(ctrl, q_ref, q, qd):
    return ctrl.output(0.0, [], np.concatenate([q_ref, q, qd]))


def test_law_is_scaled_saturated_pd_for_the_paper_fis():
    ctrl = controlarm.fuzzy_pd(**PAPER_GAINS["fuzzy_pd"])
    kp, kd = (np.array(PAPER_GAINS["fuzzy_pd"][k]) for k in ("kp", "kd"))
    ku = ctrl.gains["ku"]
    rng = np.random.default_rng(0)
    for _ in range(20):
        r, q, qd = rng.uniform(-0.2, 0.2, (3, 3))
        x1 = np.clip(kp * (r - q), -1, 1)
        x2 = np.clip(-kd * qd, -1, 1)
        # the paper's FIS is (x1 + x2) / 2 inside its range (a property checked in the engine)
        assert_allclose(law(ctrl, r, q, qd), ku * (x1 + x2) / 2, rtol=1e-12, atol=1e-12)
        assert_allclose(
            law(ctrl, r, q, qd), ku * evalfis(paper_fis(), np.column_stack([x1, x2])), rtol=1e-12
        )


def test_clipping_is_what_keeps_large_errors_acting():
    clipped = controlarm.fuzzy_pd(**PAPER_GAINS["fuzzy_pd"])
    raw = controlarm.fuzzy_pd(**PAPER_GAINS["fuzzy_pd"], clip_inputs=False)
    r, q, qd = np.ones(3), np.zeros(3), np.zeros(3)  # kp e = 20, 67, 65: outside [-2, 2]
    assert np.all(law(clipped, r, q, qd) > 0)
    assert_allclose(law(raw, r, q, qd), 0.0)  # no rule fires: mid-range output


def test_default_ku_holds_the_arm_in_its_worst_pose():
    p = controlarm.ArmParams.paper()
    g_max = controlarm.planar_arm(p).gravity(np.zeros(3))  # stretched horizontally
    assert_allclose(controlarm.default_ku(p), 4 * g_max, rtol=1e-12)
    assert_allclose(controlarm.default_ku(arm=controlarm.planar_arm(p)), 4 * g_max, rtol=1e-12)
    ctrl = controlarm.fuzzy_pd(**PAPER_GAINS["fuzzy_pd"])
    # error saturated, arm at rest: the torque is twice what holds the arm
    assert_allclose(law(ctrl, np.ones(3), np.zeros(3), np.zeros(3)), 2 * g_max, rtol=1e-12)


def test_closed_loop_with_simulate_and_input_output_response(paper_arm):
    import control as ct

    ctrl = controlarm.fuzzy_pd([20.0, 20.0, 20.0], [0.5, 0.5, 0.5], tau_max=100.0)
    loop = controlarm.closed_loop(paper_arm, ctrl)
    assert loop.input_labels == ["q_ref[0]", "q_ref[1]", "q_ref[2]"]
    T = np.linspace(0, 3, 301)
    ours = controlarm.simulate(loop, T, 0.5)
    ref = ct.input_output_response(
        loop, T, 0.5, solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11, "method": "LSODA"}
    )
    assert_allclose(ours.outputs[:6], ref.outputs[:6], atol=1e-4)
    assert np.all(np.abs(ours.outputs[:3, -1] - 0.5) < 0.05)  # it gets there


def test_any_two_input_fis_replaces_the_default():
    tri = [
        MembershipFunction("N", "trimf", (-2, -1, 0)),
        MembershipFunction("P", "trimf", (0, 1, 2)),
    ]
    fis = FIS(
        "two",
        "sugeno",
        inputs=(Variable("e", (-1, 1), tri), Variable("de", (-1, 1), tri)),
        outputs=(Variable("u", (-1, 1), (MembershipFunction("lin", "linear", (1.0, 0.0, 0.0)),)),),
        rules=(Rule((1, 0), (1,)), Rule((2, 0), (1,))),
    )
    ctrl = controlarm.fuzzy_pd(1.0, 1.0, ku=10.0, fis=fis, n=1)
    # linear output u = e on the (clipped) error, whichever rule fires
    assert law(ctrl, [0.3], [0.0], [0.0]) == pytest.approx(3.0)
    one_input = FIS(
        "one",
        "sugeno",
        inputs=fis.inputs[:1],
        outputs=(Variable("u", (-1, 1), (MembershipFunction("c", "constant", (1.0,)),)),),
        rules=(Rule((1,), (1,)),),
    )
    with pytest.raises(ValueError, match="two inputs and one output"):
        controlarm.fuzzy_pd(1.0, 1.0, ku=1.0, fis=one_input, n=1)
