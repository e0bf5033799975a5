"""One word for one thing: every old spelling of a public name is rejected, naming the new one.

The torque limit is ``tau_max``, the arm is ``arm`` (``params`` is a parameter
dict, as in python-control).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.plotting import plot_torques

# (call with the old keyword, the function's name, old keyword, new keyword)
OLD_KEYWORDS = [
    (lambda: controlarm.saturation(limit=100.0, n=3), "saturation", "limit", "tau_max"),
    (lambda: plot_torques({}, limits=40.0), "plot_torques", "limits", "tau_max"),
    (lambda: controlarm.pd(50.0, 10.0, n=3, gravity=None), "pd", "gravity", "arm"),
    (lambda: controlarm.pid(50.0, 1.0, 10.0, n=3, gravity=None), "pid", "gravity", "arm"),
    (
        lambda: controlarm.pd(50.0, 10.0, n=3).with_options(gravity=None),
        "with_options",
        "gravity",
        "arm",
    ),
    (lambda: controlarm.default_ku(params=None), "default_ku", "params", "arm"),
    (
        lambda: controlarm.open_loop_response(params=None),
        "open_loop_response",
        "params",
        "arm",
    ),
]


@pytest.mark.parametrize(
    ("call", "function", "old", "new"),
    OLD_KEYWORDS,
    ids=[f"{f}-{old}" for _, f, old, _ in OLD_KEYWORDS],
)
def test_old_keyword_is_rejected_naming_the_new_one(call, function, old, new):
    with pytest.raises(
        TypeError, match=rf"{function}\(\) got the old keyword '{old}'; it is now '{new}'"
    ):
        call()


def test_arm_is_a_system_or_its_params(paper_arm):
    params = paper_arm.arm_params
    assert_allclose(controlarm.default_ku(paper_arm), controlarm.default_ku(params), rtol=0)
    a = controlarm.open_loop_response(paper_arm, duration=0.2, dt=0.01)
    b = controlarm.open_loop_response(arm=params, duration=0.2, dt=0.01)
    assert_allclose(a.outputs, b.outputs, rtol=0, atol=0)
    with pytest.raises(TypeError, match="arm must be a PlanarArm or ArmParams, got dict"):
        controlarm.open_loop_response({"m": 1.0})
    with pytest.raises(TypeError, match="arm must be a PlanarArm or ArmParams, got dict"):
        controlarm.default_ku({"m": 1.0})


def test_gravity_feed_forward_is_arm(paper_arm):
    q = np.array([0.3, -0.2, 0.5])
    ctrl = controlarm.pd(50.0, 5.0, n=3, arm=paper_arm)
    assert ctrl.options["gravity_compensation"] is True
    u = np.concatenate([q, q, np.zeros(3)])
    assert_allclose(ctrl.output(0.0, [], u), paper_arm.gravity(q), rtol=1e-13)


# -- names are the factories': "fuzzy_pd" (the paper's FLC), "computed_torque" -------------


def test_paper_gains_are_keyed_by_factory_and_name_the_new_key():
    gains = controlarm.PAPER_GAINS
    assert list(gains) == ["pid", "pd", "fuzzy_pd"]
    assert len(gains) == 3
    assert "flc" not in gains
    assert gains.get("flc") is None
    assert gains["fuzzy_pd"] == {"kp": (20.0, 67.0, 65.0), "kd": (9.275, 13.275, 11.975)}
    with pytest.raises(KeyError, match=r"PAPER_GAINS\['flc'\] is now PAPER_GAINS\['fuzzy_pd'\]"):
        gains["flc"]
    with pytest.raises(KeyError, match="'nope'"):
        gains["nope"]
    with pytest.raises(TypeError):
        gains["pd"] = {}  # read-only: no item assignment
    with pytest.raises(TypeError):
        gains["pd"]["kp"] = (1.0, 2.0, 3.0)
    with pytest.raises(AttributeError, match="read-only"):
        gains._gains = {}
    ctrl = controlarm.fuzzy_pd(**gains["fuzzy_pd"])
    assert sorted(ctrl.params) == ["fuzzy_pd.kd", "fuzzy_pd.kp", "fuzzy_pd.ku"]


def test_tuning_problem_flc_is_now_fuzzy_pd():
    from controlarm.tune import CONTROLLERS, KINDS, TuningProblem

    assert CONTROLLERS == ("pd", "pid", "fuzzy_pd")
    assert KINDS["fuzzy_pd"].name == "fuzzy_pd"
    assert KINDS["fuzzy_pd"].label == "FLC"  # the paper's word, in reports
    assert TuningProblem(controller="fuzzy_pd").label == "FLC"
    with pytest.raises(ValueError, match="controller 'flc' is now 'fuzzy_pd'"):
        TuningProblem(controller="flc")
    with pytest.raises(ValueError, match="controller 'flc' is now 'fuzzy_pd'"):
        TuningProblem.from_settings({"controller": "flc"})


def test_tune_command_controller_flc_is_a_one_line_usage_error(capsys):
    from controlarm.tune import main

    assert main(["--controller", "flc"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("python -m controlarm.tune: error: ")
    assert "'flc' is now 'fuzzy_pd'" in err


def test_tune_command_config_controller_flc_is_a_usage_error(tmp_path, capsys):
    from controlarm.tune import main

    config = tmp_path / "old.toml"
    config.write_text('controller = "flc"\n')
    assert main(["--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "'flc' is now 'fuzzy_pd'" in err


def test_tuner_results_are_named_by_kind(tmp_path):
    from controlarm.tune import TuningProblem
    from controlarm.tune._cli import _outputs

    problem = TuningProblem(controller="fuzzy_pd")
    assert problem.name == "fuzzy_pd"  # gains.toml table, report.json key
    assert problem.label == "FLC"  # report headings
    assert tmp_path / "response_fuzzy_pd.png" in _outputs(tmp_path, [problem.name])
    assert problem.controller_for().name == "fuzzy_pd"
    assert "fuzzy_pd.ku" in problem.controller_for().params
