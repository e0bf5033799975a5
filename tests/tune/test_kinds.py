"""The controller-kind contract: build from explicit arguments, declared options and
bounds, one default problem per kind from Python and the command line."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.tune import KINDS, Bounds, Requirements, TuningProblem, tune
from controlarm.tune._cli import _START, ALL, STRUCTURES, _problem
from controlarm.tune._gains import DEFAULT_BOUNDS
from controlarm.tune._kinds import option_error

from ._small import ONE, small

GAINS = {"kp": (50.0,), "ki": (5.0,), "kd": (4.0,), "ku": (20.0,)}


@pytest.mark.parametrize("name", list(KINDS))
def test_a_kind_builds_from_explicit_arguments_as_its_problem_does(name):
    kind = KINDS[name]
    problem = replace(small(name), sample_time=0.002)
    gains = {k: GAINS[k] for k in kind.gains}
    built = kind.build(ONE, gains, tau_max=20.0, sample_time=0.002, **problem.structure())
    ref = problem.controller_for(gains)
    assert type(built) is type(ref)
    assert built.dt == ref.dt == 0.002
    assert built.params.keys() == ref.params.keys()
    for key, value in ref.params.items():
        assert_allclose(built.params[key], value, rtol=0, atol=0)
    assert built.options == ref.options


def test_a_kind_declares_its_structure_options_and_rejects_others():
    assert set(KINDS["pd"].options) == {"derivative", "filter_time", "gravity_compensation"}
    assert set(KINDS["pid"].options) == {*KINDS["pd"].options, "anti_windup"}
    assert KINDS["fuzzy_pd"].options == {}
    gains = {k: GAINS[k] for k in KINDS["fuzzy_pd"].gains}
    with pytest.raises(TypeError, match=r"takes the structure options \(\), got 'derivative'"):
        KINDS["fuzzy_pd"].build(ONE, gains, tau_max=20.0, derivative="error")
    with pytest.raises(TypeError, match=r"got 'anti_windp'.*anti_windup"):
        KINDS["pid"].structure(anti_windp="none")
    with pytest.raises(ValueError, match=r"missing \['ki'\]"):
        KINDS["pid"].build(ONE, {"kp": (1.0,), "kd": (1.0,)}, tau_max=20.0)
    pid = KINDS["pid"].build(ONE, GAINS, tau_max=20.0, derivative="error", filter_time=0.02)
    assert pid.options["derivative"] == "error"
    assert_allclose(pid.params["pid.filter_time"], [0.02])
    assert pid.options["anti_windup"] == "conditional"  # the kind's own value


def test_the_problem_asks_the_kind_which_options_it_refuses():
    assert option_error(KINDS["pd"], "derivative", "error") is None
    why = option_error(KINDS["fuzzy_pd"], "derivative", "error")
    assert why.startswith("derivative='error' is for the pd and pid kinds")
    with pytest.raises(ValueError, match="gravity_compensation=True is for the pd and pid"):
        TuningProblem(controller="fuzzy_pd", gravity_compensation=True)
    # an option a kind neither takes nor refuses does not apply to it: no error
    assert small("pd").anti_windup == "conditional"
    replace(small("pd"), anti_windup="none")


def test_bounds_are_a_mapping_with_keywords_attributes_and_kind_defaults():
    b = Bounds(kp=(1, 10))
    assert dict(b) == {"kp": (1.0, 10.0)}
    assert b.kp == b["kp"] == (1.0, 10.0)
    assert b.kd == DEFAULT_BOUNDS["kd"]  # the shared default, read as an attribute
    assert Bounds({"kp": (1, 10)}, kd=(0.1, 2)) == Bounds(kd=(0.1, 2), kp=(1, 10))
    assert replace(b, integral_time=None).integral_time is None
    assert b.replace(ku=(2, 3))["ku"] == (2.0, 3.0)
    with pytest.raises(AttributeError, match="'kq'"):
        _ = b.kq
    # a kind's gain without bounds gets the kind's default
    p = replace(small("fuzzy_pd"), bounds=Bounds(kp=(1.0, 100.0)))
    coding = p.coding()
    assert_allclose(np.exp(coding.upper[-1]), KINDS["fuzzy_pd"].bounds["ku"][1])
    assert_allclose(np.exp(coding.upper[0]), 100.0)
    # a bound for no gain of the problem nor of a kind names it
    with pytest.raises(ValueError, match="bounds for 'kq'"):
        replace(small("pd"), bounds=Bounds(kq=(1.0, 2.0)))
    with pytest.raises(ValueError, match=r"bounds for 'kpp'.*kp"):
        small("pd").with_changes({"bounds.kpp": (1.0, 2.0)})
    assert small("pd").with_changes({"bounds.kp": [2.0, 20.0]}).bounds.kp == (2.0, 20.0)
    # a controller system's own parameter takes bounds under its name
    own = controlarm.pd(10.0, 1.0, n=1, tau_max=20.0, setpoint_weight=0.5)
    sys_problem = replace(
        small("pd"),
        controller=own,
        tunable=("kp", "setpoint_weight"),
        bounds=Bounds(setpoint_weight=(0.1, 1.0)),
    )
    assert_allclose(np.exp(sys_problem.coding().upper), [3000.0, 1.0])
    with pytest.raises(ValueError, match="no bounds for gain 'setpoint_weight'"):
        replace(sys_problem, bounds=Bounds())


def test_the_pid_integral_time_coding_is_declared_on_the_kind():
    assert KINDS["pid"].ratios == {"ki": ("kp", "integral_time")}
    p = small("pid")
    assert p.coding().ratios == {"ki": "kp"}
    assert replace(p, bounds=p.bounds.replace(integral_time=None)).coding().ratios == {}


@pytest.mark.parametrize("name", list(KINDS))
def test_one_default_problem_per_kind_from_python_and_the_command_line(name):
    assert TuningProblem(controller=name) == _problem(name, {})
    assert TuningProblem(controller=name) == TuningProblem.from_settings({}, controller=name)


def test_the_pids_default_problem_from_python_asks_for_no_offset_and_given_ones_win():
    assert TuningProblem(controller="pid").requirements.steady_state_error == 0.1
    assert TuningProblem(controller="pd").requirements.steady_state_error is None
    given = TuningProblem(controller="pid", requirements=Requirements(undershoot=10.0))
    assert given.requirements.steady_state_error is None
    assert given.requirements.undershoot == 10.0
    own = controlarm.pid(10.0, 1.0, 1.0, n=3, tau_max=100.0)
    assert TuningProblem(controller=own, tunable=("kp",)).requirements == Requirements()
    # a URDF problem: the kind's default problem at the URDF's effort limits
    urdf = TuningProblem.for_urdf(controlarm.arm.sample_urdf("arm6"), controller="pid")
    assert urdf.requirements.steady_state_error == 0.1
    assert urdf.requirements.tau_max == (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)


def test_the_command_lines_kinds_come_from_the_registry():
    assert (*KINDS, *STRUCTURES) == ALL
    assert sorted(_START.values()) == list(range(len(ALL)))
    costliest = max(KINDS.values(), key=lambda k: k.effort)
    assert min(_START, key=_START.get) == costliest.name


def test_sampled_and_reference_reading_systems_are_problems():
    sampled = controlarm.discretize(controlarm.pd(50.0, 5.0, n=1, tau_max=20.0), 0.002)
    p = replace(small("pd"), controller=sampled, tunable=("kp", "kd"))
    assert p.controller_for() is sampled
    assert p.name == "pd"
    ct = controlarm.computed_torque(ArmParams.paper(), 100.0, 20.0, tau_max=100.0)
    q = TuningProblem(controller=ct, tunable=("kp", "kd"))
    assert q.gain_keys == ("kp", "kd")
    ref = q.reference_for(q.scenarios[0])
    assert ref.kind == "step"
    quintic = replace(q, reference="quintic", reference_time=1.5).reference_for(q.scenarios[0])
    _, qd, _ = quintic.evaluate([0.75])
    assert qd.max() > 0  # the move's rate, which computed torque reads as qd_ref


def test_a_sampled_controller_system_is_tuned_at_its_own_sample_time():
    sampled = controlarm.discretize(controlarm.pd(50.0, 5.0, n=1, tau_max=20.0), 0.002)
    problem = replace(small("pd"), controller=sampled, tunable=("kp", "kd"))
    res = tune(problem, bound=False, monte_carlo=0)
    assert res.success, res.message
    # independently: the sampled loop with the tuned gains as its parameters
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), sampled)
    params = {f"pd.{k}": v for k, v in res.gains.items()}
    resp = controlarm.simulate(loop, np.linspace(0, 2, 1001), 1.0, params=params)
    assert resp.outputs[0].max() <= 1.0 + 0.02 + 1e-6


def test_a_controller_reading_qd_ref_and_qdd_ref_is_tuned_on_its_whole_reference():
    ct = controlarm.computed_torque(controlarm.planar_arm(ONE), 50.0, 10.0, tau_max=20.0)
    problem = replace(
        small("pd"),
        controller=ct,
        tunable=("kp", "kd"),
        reference="quintic",
        reference_time=0.5,
        bounds=Bounds(kp=(1.0, 2000.0), kd=(0.1, 200.0)),
    )
    res = tune(problem, bound=False, monte_carlo=0)
    assert res.success, res.message
    # independently: the loop fed the quintic's q_ref, qd_ref and qdd_ref by label, 10 s
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ct)
    assert set(loop.input_labels) == {"q_ref[0]", "qd_ref[0]", "qdd_ref[0]"}
    t = np.linspace(0, 10, 10001)
    u = controlarm.quintic([0.0], [1.0], t0=0.0, tf=0.5).inputs_for(loop, t)
    params = {f"computed_torque.{k}": v for k, v in res.gains.items()}
    y = controlarm.simulate(loop, t, u, params=params).outputs[0]
    assert y.max() <= 1.0 + 0.02 + 1e-6
    assert abs(y[-1] - 1.0) <= 1e-4
