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


# -- the default output gain of a URDF arm -------------------------------------------


@pytest.fixture(scope="module")
def arm6():
    pytest.importorskip("yourdfpy")
    return controlarm.urdf_arm(controlarm.arm.sample_urdf("arm6"))


def _planar3_xml(**subs):
    xml = controlarm.arm.sample_urdf("planar3").read_text()
    for old, new in subs.items():
        xml = xml.replace(old, new)
    return xml


def test_urdf_default_ku_is_the_planar_rule_on_the_papers_arm():
    pytest.importorskip("yourdfpy")
    from controlarm.controllers._fuzzy_pd import _gravity_envelope

    urdf = controlarm.urdf_arm(controlarm.arm.sample_urdf("planar3"))
    planar = controlarm.planar_arm()
    # the search finds the stretched pose, where the closed form puts the worst torque
    assert_allclose(_gravity_envelope(urdf), planar.gravity(np.zeros(3)), rtol=1e-9)
    ku = controlarm.default_ku(urdf)
    assert urdf.effort_limit.tolist() == [100.0, 100.0, 100.0]
    # 4 x 29.43 = 117.72 N m is above the URDF's 100 N m effort limit: capped
    assert_allclose(ku, [100.0, *controlarm.default_ku(planar)[1:]], rtol=1e-9)


def test_urdf_default_ku_bounds_gravity_over_the_joint_range(arm6):
    from controlarm.controllers._fuzzy_pd import _gravity_envelope, _joint_box

    G = _gravity_envelope(arm6)
    lower, upper = _joint_box(arm6)
    assert_allclose(lower[-1], -np.pi)  # the continuous wrist: one turn
    rng = np.random.default_rng(12345)  # other poses than the envelope's own samples
    Q = lower + (upper - lower) * rng.random((5000, 6))
    g = np.abs(arm6.gravity(Q))
    assert np.all(g <= G * (1 + 1e-9) + 1e-12)  # nowhere above the envelope
    assert G[0] < 1e-12  # the base turns about the vertical: gravity never loads it
    assert np.all(g.max(axis=0)[1:] >= 0.95 * G[1:])  # and the envelope is not loose
    ku = controlarm.default_ku(arm6)
    carried = np.maximum.accumulate(G[::-1])[::-1]
    assert_allclose(ku, np.minimum(4 * carried, arm6.effort_limit), rtol=1e-12)
    assert np.all(ku <= arm6.effort_limit)
    assert ku[0] == ku[1] == 150.0  # the unloaded base gets the shoulder's gain, capped
    assert np.all(ku > 0)


def test_urdf_default_ku_without_gravity_is_the_effort_limit():
    pytest.importorskip("yourdfpy")
    weightless = controlarm.urdf_arm(_planar3_xml(), gravity=(0.0, 0.0, 0.0))
    assert_allclose(controlarm.default_ku(weightless), weightless.effort_limit)
    unlimited = controlarm.urdf_arm(_planar3_xml(**{'effort="100"': ""}), gravity=(0, 0, 0))
    assert np.all(np.isinf(unlimited.effort_limit))
    with pytest.raises(ValueError, match="give ku: gravity never loads joint 'joint1'"):
        controlarm.default_ku(unlimited)
    # with gravity and no effort limits: four times the gravity envelope, uncapped
    free = controlarm.urdf_arm(_planar3_xml(**{'effort="100"': ""}))
    assert_allclose(controlarm.default_ku(free), controlarm.default_ku(), rtol=1e-9)


def test_fuzzy_pd_on_a_urdf_arm_holds_it_against_gravity(arm6):
    ctrl = controlarm.fuzzy_pd(5.0, 0.5, arm=arm6)  # scalar gains: n from the arm
    assert_allclose(ctrl.gains["ku"], controlarm.default_ku(arm6), rtol=1e-15)
    loop = controlarm.closed_loop(arm6, ctrl)
    assert loop.input_labels == [f"q_ref[{i}]" for i in range(6)]
    ref = np.array([0.5, -0.5, 0.8, -0.6, 0.5, 1.0])
    resp = controlarm.simulate(loop, np.linspace(0.0, 3.0, 301), ref)
    q, qd, tau = (resp.outputs[6 * k : 6 * k + 6, -1] for k in range(3))
    assert_allclose(qd, 0.0, atol=1e-4)  # at rest after 3 s
    # quasi-static: the torque balances gravity, and it is the fuzzy PD's ku (x1 + x2) / 2
    assert_allclose(tau, arm6.gravity(q), atol=1e-3)
    x1, x2 = np.clip(5.0 * (ref - q), -1, 1), np.clip(-0.5 * qd, -1, 1)
    assert_allclose(tau, ctrl.gains["ku"] * (x1 + x2) / 2, rtol=1e-9, atol=1e-9)
    assert np.all(np.abs(tau) <= arm6.effort_limit)
