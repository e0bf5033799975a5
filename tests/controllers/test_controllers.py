"""PD, PID, model-based controllers and references: laws, options, errors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS


def law(ctrl, q_ref, q, qd, x=None, params=None):
    """Output of a controller block at one point, through python-control."""
    u = np.concatenate([q_ref, q, qd])
    x = np.zeros(ctrl.nstates) if x is None else x
    return ctrl.output(0.0, x, u, params=params)


def test_pid_default_is_textbook_law_with_derivative_on_measurement():
    ctrl = controlarm.pid(**PAPER_GAINS["pid"])
    kp, ki, kd = (np.array(PAPER_GAINS["pid"][k]) for k in ("kp", "ki", "kd"))
    rng = np.random.default_rng(0)
    for _ in range(5):
        r, q, qd, xi = rng.normal(size=(4, 3))
        assert_allclose(law(ctrl, r, q, qd, xi), kp * (r - q) + ki * xi - kd * qd, rtol=1e-14)
        # the integrator integrates the error
        assert_allclose(ctrl.dynamics(0, xi, np.concatenate([r, q, qd])), r - q, rtol=1e-14)
    assert ctrl.state_labels == ["xi[0]", "xi[1]", "xi[2]"]


def test_pd_law_and_presets():
    ctrl = controlarm.pd(**PAPER_GAINS["pd"])
    kp, kd = (np.array(PAPER_GAINS["pd"][k]) for k in ("kp", "kd"))
    r, q, qd = np.array([1.0, 0.5, -0.2]), np.array([0.1, 0.2, 0.3]), np.array([1.0, -1, 2])
    assert_allclose(law(ctrl, r, q, qd), kp * (r - q) - kd * qd, rtol=1e-14)
    assert ctrl.nstates == 0
    assert PAPER_GAINS["pid"]["kp"] == (90.0, 100.0, 75.0)
    assert PAPER_GAINS["pd"]["kd"] == (21.999, 13.799, 8.549)
    with pytest.raises(TypeError):
        PAPER_GAINS["pid"]["kp"] = (1, 2, 3)  # read-only presets


def test_paper_gains_are_read_only_presets_keyed_by_factory():
    assert list(PAPER_GAINS) == ["pid", "pd", "fuzzy_pd"]
    assert len(PAPER_GAINS) == 3
    assert PAPER_GAINS.get("flc") is None
    assert PAPER_GAINS["fuzzy_pd"] == {"kp": (20.0, 67.0, 65.0), "kd": (9.275, 13.275, 11.975)}
    with pytest.raises(KeyError, match="'nope'"):
        PAPER_GAINS["nope"]
    with pytest.raises(TypeError):
        PAPER_GAINS["pd"] = {}  # read-only: no item assignment
    with pytest.raises(AttributeError, match="read-only"):
        PAPER_GAINS._gains = {}
    ctrl = controlarm.fuzzy_pd(**PAPER_GAINS["fuzzy_pd"])
    assert sorted(ctrl.params) == ["fuzzy_pd.kd", "fuzzy_pd.kp", "fuzzy_pd.ku"]


def test_derivative_on_error_filter_and_setpoint_weight():
    ctrl = controlarm.pid(
        10.0, 2.0, 3.0, n=2, derivative="error", filter_time=0.05, setpoint_weight=0.5
    )
    r, q, qd = np.array([1.0, 2.0]), np.array([0.2, 0.1]), np.array([5.0, 5.0])
    xi, xf = np.array([0.3, -0.1]), np.array([0.4, 0.2])
    e = r - q
    expected = 10 * (0.5 * r - q) + 2 * xi + 3 * (e - xf) / 0.05  # qd is not used
    assert_allclose(law(ctrl, r, q, qd, np.r_[xi, xf]), expected, rtol=1e-14)
    dx = ctrl.dynamics(0, np.r_[xi, xf], np.r_[r, q, qd])
    assert_allclose(dx, np.r_[e, (e - xf) / 0.05], rtol=1e-14)


def test_torque_limit_and_anti_windup_laws():
    ctrl = controlarm.pid(100.0, 50.0, 1.0, n=1, tau_max=20.0, anti_windup="conditional")
    # saturated and the error pushes further out: the integrator holds
    assert law(ctrl, [1.0], [0.0], [0.0], [0.0]) == pytest.approx(20.0)
    assert ctrl.dynamics(0, [0.0], [1.0, 0.0, 0.0]) == pytest.approx(0.0)
    # saturated but the error now pulls back: it integrates again
    assert ctrl.dynamics(0, [10.0], [-0.01, 0.0, 0.0]) == pytest.approx(-0.01)
    # unsaturated: plain integration
    assert ctrl.dynamics(0, [0.0], [0.01, 0.0, 0.0]) == pytest.approx(0.01)
    bc = controlarm.pid(
        100.0, 50.0, 1.0, n=1, tau_max=20.0, anti_windup="back-calculation", kb=0.1
    )
    # u = 100, tau = 20: xi' = e + kb (tau - u) = 1 - 8
    assert bc.dynamics(0, [0.0], [1.0, 0.0, 0.0]) == pytest.approx(1.0 + 0.1 * (20 - 100))


def test_gravity_compensation_adds_g(paper_arm):
    q = np.array([0.3, -0.2, 0.5])
    g = paper_arm.gravity(q)
    alone = controlarm.gravity_compensation(paper_arm)
    assert_allclose(law(alone, q, q, np.zeros(3)), g, rtol=1e-13)
    pdg = controlarm.gravity_compensation(paper_arm, controlarm.pd(50.0, 5.0, n=3))
    assert_allclose(law(pdg, q + 0.1, q, np.zeros(3)), 5.0 + g, rtol=1e-13)
    assert pdg.options["gravity_compensation"]
    # the same feed-forward given to the factory as arm=
    direct = controlarm.pd(50.0, 5.0, n=3, arm=paper_arm)
    assert direct.options["gravity_compensation"] is True
    assert_allclose(law(direct, q + 0.1, q, np.zeros(3)), 5.0 + g, rtol=1e-13)
    pidg = controlarm.pid(50.0, 0.0, 5.0, n=3, arm=paper_arm.arm_params)
    assert_allclose(law(pidg, q + 0.1, q, np.zeros(3), np.zeros(3)), 5.0 + g, rtol=1e-13)


def test_gravity_compensation_takes_pd_and_pid_only(paper_arm):
    # a fuzzy_pd's arm= sets its default output gain, not a feed-forward: no silent rebuild
    fuzzy = controlarm.fuzzy_pd(20.0, 10.0, n=3)
    with pytest.raises(TypeError, match="cannot take a gravity feed-forward"):
        controlarm.gravity_compensation(paper_arm, fuzzy)
    with pytest.raises(TypeError, match="got str"):
        controlarm.gravity_compensation(paper_arm, "pd")


def test_computed_torque_law(paper_arm):
    ctc = controlarm.computed_torque(paper_arm, kp=100.0, kd=20.0)
    rng = np.random.default_rng(4)
    r, rd, rdd, q, qd = rng.normal(size=(5, 3))
    tau = ctc.output(0, [], np.concatenate([r, rd, rdd, q, qd]))
    v = rdd + 100 * (r - q) + 20 * (rd - qd)
    assert_allclose(tau, paper_arm.inverse_dynamics(q, qd, v), rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"kp": [1, 2], "ki": [1, 2, 3], "kd": 1}, ValueError, r"one entry per link.*kp has 2"),
        ({"kp": 1, "ki": 1, "kd": 1}, ValueError, "give n"),
        ({"kp": [1, -2, 3], "ki": 0, "kd": 0}, ValueError, r"kp\[1\] \(link 2\) must be non-neg"),
        (
            {"kp": [1, 2, 3], "ki": 0, "kd": 0, "derivative": "err"},
            ValueError,
            r"derivative must be one of .*did you mean 'error'",
        ),
        (
            {"kp": [1] * 3, "ki": 0, "kd": 0, "anti_windup": "conditional"},
            ValueError,
            "needs a torque limit",
        ),
        (
            {"kp": [1] * 3, "ki": 0, "kd": 0, "tau_max": [1, 0, 1]},
            ValueError,
            r"tau_max\[1\] \(link 2\) must be positive",
        ),
        ({"kp": [1] * 3, "ki": 0, "kd": 0, "kb": 1}, ValueError, "back-calculation"),
        ({"kp": [1] * 3, "ki": 0, "kd": 0, "kq": 1}, TypeError, "kq"),
    ],
)
def test_pid_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        controlarm.pid(**kwargs)


def test_references_values_and_derivatives():
    T = np.linspace(0, 3, 3001)
    st = controlarm.step([1.0, -0.5], step_time=[0.0, 1.0])
    q, qd, qdd = st.evaluate(T)
    assert_allclose(q[0], 1.0)
    assert_allclose(q[1], np.where(T >= 1.0, -0.5, 0.0))
    assert np.all(qd == 0)
    assert np.all(qdd == 0)
    rp = controlarm.ramp(2.0, start_time=1.0, n=1)
    assert_allclose(rp(T)[0], np.where(T > 1, 2 * (T - 1), 0), atol=1e-12)
    qu = controlarm.quintic([0.0, 1.0], [1.0, -1.0], t0=0.5, tf=2.5)
    q, qd, qdd = qu.evaluate(T)
    assert_allclose(q[:, T <= 0.5], [[0.0], [1.0]] * np.ones((1, (T <= 0.5).sum())))
    assert_allclose(q[:, -1], [1.0, -1.0])
    # derivatives against finite differences of the position (independent check)
    assert_allclose(np.gradient(q, T, axis=1)[:, 5:-5], qd[:, 5:-5], atol=1e-5)
    assert_allclose(np.gradient(qd, T, axis=1)[:, 5:-5], qdd[:, 5:-5], atol=1e-2)  # h * jerk
    assert abs(qd[0, 0]) < 1e-12
    assert abs(qdd[0, -1]) < 1e-12
    with pytest.raises(ValueError, match="tf must be later than t0"):
        controlarm.quintic(0, 1, t0=1.0, tf=1.0)
    with pytest.raises(ValueError, match="same length"):
        controlarm.step([1, 2], step_time=[0, 0, 0])


def test_reference_system_block():
    ref = controlarm.quintic(0.0, 1.0, t0=0.0, tf=1.0, n=2).system(name="traj")
    assert ref.ninputs == 0
    assert ref.output_labels[:2] == ["q_ref[0]", "q_ref[1]"]
    assert_allclose(ref.output(0.5, [], []), [0.5, 0.5, 1.875, 1.875, 0, 0], atol=1e-12)


def test_saturation_block():
    sat = controlarm.saturation([1.0, 2.0])
    assert_allclose(sat.output(0, [], [5.0, -5.0]), [1.0, -2.0])
    assert_allclose(sat.output(0, [], [0.5, -1.5]), [0.5, -1.5])
    assert_allclose(sat.output(0, [], [5.0, 5.0], params={"sat.tau_max": [3.0, 3.0]}), [3, 3])
    assert_allclose(controlarm.saturation(tau_max=2.0, n=2).output(0, [], [5.0, -5.0]), [2, -2])


@pytest.mark.parametrize(
    "make",
    [
        lambda: controlarm.pd(50.0, 10.0, n=3, tau_max=40.0),
        lambda: controlarm.pid(50.0, 1.0, 10.0, n=3, tau_max=40.0),
        lambda: controlarm.fuzzy_pd(20.0, 10.0, n=3, tau_max=40.0),
        lambda: controlarm.computed_torque(controlarm.planar_arm(), 100.0, 20.0, tau_max=40.0),
    ],
    ids=["pd", "pid", "fuzzy_pd", "computed_torque"],
)
def test_options_say_saturation(make):
    ctrl = make()
    assert ctrl.options["saturation"] is True
    assert ctrl.with_options(tau_max=None).options["saturation"] is False


def test_smoothed_controller_is_close_but_differentiable():
    exact = controlarm.pid(100.0, 50.0, 1.0, n=1, tau_max=20.0, anti_windup="conditional")
    smooth = exact.smoothed(0.5)
    for v in (-2.0, -0.1, 0.0, 0.05, 0.3, 3.0):
        a = law(exact, [v], [0.0], [0.0], [0.0])
        b = law(smooth, [v], [0.0], [0.0], [0.0])
        assert abs(a - b) <= 0.5  # within the smoothing width
    assert exact.options == smooth.options


# -- one view of every controller's gains -------------------------------------------------


@pytest.mark.parametrize(
    ("make", "tunable"),
    [
        (lambda arm: controlarm.pd([1, 2, 3], [4, 5, 6]), ("kp", "kd")),
        (lambda arm: controlarm.pid([1, 2, 3], 7, [4, 5, 6]), ("kp", "ki", "kd")),
        (
            lambda arm: controlarm.fuzzy_pd([1, 2, 3], [4, 5, 6], ku=[8, 9, 10]),
            ("kp", "kd", "ku"),
        ),
        (lambda arm: controlarm.computed_torque(arm, [1, 2, 3], [4, 5, 6]), ("kp", "kd")),
        # a gravity-compensation wrapper shows the gains of the controller it wraps
        (
            lambda arm: controlarm.gravity_compensation(
                arm, controlarm.pid([1, 2, 3], 7, [4, 5, 6])
            ),
            ("kp", "ki", "kd"),
        ),
        (
            lambda arm: controlarm.gravity_compensation(
                arm, controlarm.pd([1, 2, 3], [4, 5, 6], tau_max=50.0), name="gpd"
            ),
            ("kp", "kd"),
        ),
        (lambda arm: controlarm.gravity_compensation(arm), ()),
    ],
    ids=["pd", "pid", "fuzzy_pd", "computed_torque", "gravity+pid", "gravity+pd", "gravity"],
)
def test_gains_view_is_uniform(paper_arm, make, tunable):
    ctrl = make(paper_arm)
    assert ctrl.tunable == tunable
    gains = ctrl.gains
    assert list(gains) == list(tunable)
    expected = {"kp": [1, 2, 3], "ki": [7, 7, 7], "kd": [4, 5, 6], "ku": [8, 9, 10]}
    for key, value in gains.items():
        assert isinstance(value, np.ndarray)
        assert value.shape == (ctrl.n_links,)
        assert_allclose(value, expected[key], rtol=0)
        # the same values python-control sees as the block's parameter defaults
        assert_allclose(ctrl.params[ctrl.block.param_key(key)], value, rtol=0)
    # only gains: structural and model parameters are left out
    assert not {"tau_max", "setpoint_weight", "model_m"} & set(gains)


def test_gains_view_is_read_only_and_follows_rebuilds():
    ctrl = controlarm.pd([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    gains = ctrl.gains
    with pytest.raises(ValueError, match="read-only"):
        gains["kp"][0] = 100.0
    gains["kp"] = np.zeros(3)  # a fresh dict each time: changing it changes nothing
    assert_allclose(ctrl.gains["kp"], [1, 2, 3])
    with pytest.raises(AttributeError):
        ctrl.gains = {}
    with pytest.raises(AttributeError):
        ctrl.tunable = ("kp",)
    assert_allclose(ctrl.with_options(kp=9.0).gains["kp"], [9, 9, 9])
    assert ctrl.smoothed(0.1).tunable == ("kp", "kd")


def test_ku_is_read_from_gains():
    ctrl = controlarm.fuzzy_pd(**PAPER_GAINS["fuzzy_pd"])
    assert_allclose(ctrl.gains["ku"], controlarm.default_ku(), rtol=1e-15)
    assert_allclose(ctrl.with_options(ku=5.0).gains["ku"], [5.0, 5.0, 5.0], rtol=0)
    assert not hasattr(ctrl, "ku")


def test_default_names_are_the_factories():
    arm = controlarm.planar_arm()
    assert controlarm.fuzzy_pd(20.0, 10.0, n=3).name == "fuzzy_pd"
    assert controlarm.computed_torque(arm, 100.0, 20.0).name == "computed_torque"
    assert "fuzzy_pd.kp" in controlarm.fuzzy_pd(20.0, 10.0, n=3).params
    assert "computed_torque.kp" in controlarm.computed_torque(arm, 100.0, 20.0).params


def test_tunable_keys_must_be_parameters_of_the_block():
    pd = controlarm.pd(1.0, 2.0, n=2)
    with pytest.raises(ValueError, match=r"tunable parameter\(s\) \['kq'\] are not parameters"):
        controlarm.ControllerIOSystem(pd.block, 2, {}, lambda **ch: pd, tunable=("kp", "kq"))
