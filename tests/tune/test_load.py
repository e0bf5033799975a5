"""Results that load back: gains.toml and report.json hold each controller whole, and
load_controller rebuilds the exact controller that was verified."""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.tune import load_controller, main
from controlarm.tune._cli import _problem
from controlarm.tune._load import _planar_params, controller_record
from controlarm.tune._report import gains_toml
from controlarm.tune._settings import read_settings
from controlarm.tune._verify import exact_loops, gain_params, scenario_inputs

from ._small import ONE, small

SMALL_TOML = (
    "uncertainty = 0\n"  # the model alone: what these tests check is not the robust rounds
    "[arm]\nmasses = [1.0]\nlengths = [0.5]\ninertias = [0.05]\n"
    "[requirements]\ntau_max = 20.0\n"
    "[bounds]\nkp = [1.0, 500.0]\nki = [0.1, 500.0]\nkd = [0.1, 50.0]\n"
    "[solver]\nduration = 2.0\ndt = 0.002\nconstraint_dt = 0.02\nsamples = 12\n"
    "starts = 1\nmax_iter = 60\nsettling_iterations = 1\n"
    "[[scenarios]]\namplitude = [1.0]\ninitial = [0.0]\n"
)

GAINS = {"kp": (50.0,), "ki": (20.0,), "kd": (4.0,), "ku": (20.0,)}


def _result(problem, gains=None):
    """A result as the tuner returns it, for writing: no tuning."""
    gains = gains or {k: GAINS[k] for k in problem.gain_keys}
    return SimpleNamespace(
        problem=problem,
        gains=gains,
        success=True,
        status="ok",
        message="",
        controller=problem.name,
    )


def _write(tmp_path, results):
    path = tmp_path / "gains.toml"
    path.write_text(gains_toml(results))
    return path


PROBLEMS = {
    "pd": lambda: small("pd"),
    "pd_gc": lambda: replace(small("pd"), gravity_compensation=True),
    "pid_quintic_2ms": lambda: replace(
        small("pid"),
        reference="quintic",
        reference_time=1.5,
        derivative="error",
        sample_time=0.002,
    ),
    "fuzzy_pd": lambda: small("fuzzy_pd"),
}


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_a_written_result_loads_back_as_the_same_controller(tmp_path, name):
    problem = PROBLEMS[name]()
    assert problem.name == name
    res = _result(problem)
    path = _write(tmp_path, [res])
    loaded = load_controller(path, name)
    ref = problem.controller_for(res.gains)
    assert loaded.kind == problem.kind.name
    assert type(loaded.controller) is type(ref)
    assert loaded.controller.params.keys() == ref.params.keys()
    for key, value in ref.params.items():
        assert_allclose(loaded.controller.params[key], value, rtol=0, atol=0)
    assert loaded.controller.options == ref.options
    assert getattr(loaded.controller, "dt", None) == getattr(ref, "dt", None)
    assert _planar_params(loaded.arm) == _planar_params(problem.arm)
    assert loaded.structure["reference"] == problem.reference
    assert loaded.structure["sample_time"] == problem.sample_time
    for key, value in problem.structure().items():
        assert loaded.structure[key] == value
    assert loaded.reference == problem.reference_for(problem.scenarios[0])
    # the table keeps the gains where they were read before, beside the structure
    table = tomllib.loads(path.read_text())[name]
    assert table["kp"] == list(res.gains["kp"])
    assert table["tau_max"] == [20.0]
    assert table["arm"]["type"] == "planar"
    # report.json holds the same record under "controller"
    js = tmp_path / "report.json"
    js.write_text(json.dumps({name: {"controller": controller_record(res)}}))
    again = load_controller(js, name)
    assert again.gains == loaded.gains
    assert again.structure == loaded.structure


def test_load_errors_say_what_is_wrong(tmp_path):
    path = _write(tmp_path, [_result(small("pd")), _result(small("pid"))])
    with pytest.raises(FileNotFoundError, match="no such results file"):
        load_controller(tmp_path / "missing.toml", "pd")
    with pytest.raises(ValueError, match=r"no controller 'pi'.*\['pd', 'pid'\]"):
        load_controller(path, "pi")
    other = ONE.replace(masses=[1.5])
    with pytest.raises(ValueError, match="tuned for a different arm: sha256"):
        load_controller(path, "pd", arm=other)
    assert _planar_params(load_controller(path, "pd", arm=ONE).arm) == ONE
    text = path.read_text().replace("masses = [1.0]", "masses = [1.25]", 1)
    (tmp_path / "edited.toml").write_text(text)
    with pytest.raises(ValueError, match="tuned for a different arm"):
        load_controller(tmp_path / "edited.toml", "pd")
    (tmp_path / "old.toml").write_text("[pd]\nkp = [1.0]\nkd = [1.0]\n")
    with pytest.raises(ValueError, match="gains only"):
        load_controller(tmp_path / "old.toml", "pd")


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """The command line's run of a small problem (the quintic PID) to an --out directory."""
    tmp = tmp_path_factory.mktemp("load")
    cfg = tmp / "small.toml"
    cfg.write_text(SMALL_TOML)
    out = tmp / "out"
    argv = ["--config", str(cfg), "--controller", "pid_quintic", "--monte-carlo", "0"]
    argv += ["--no-bound", "--quiet", "--out", str(out), "--set", "reference_time=1.0"]
    code = main(argv)
    assert code in (0, 1)  # the files are written either way
    return read_settings(cfg), out


def test_every_tuned_controller_loads_and_simulates_as_it_was_verified(tuned):
    settings, out = tuned
    names = list(tomllib.loads((out / "gains.toml").read_text()))
    assert names == ["pid_quintic"]
    for name in names:
        loaded = load_controller(out / "gains.toml", name)
        assert loaded.structure["reference"] == "quintic"
        assert loaded.structure["reference_time"] == 1.0
        assert loaded.structure["derivative"] == "error"
        assert loaded.structure["anti_windup"] == "conditional"
        # the tuner's own verification: its problem, exact loop and inputs, the tuned
        # gains as parameters
        problem = _problem(name, {**settings, "reference_time": 1.0})
        ctrl, loops = exact_loops(problem)
        params = gain_params(ctrl, loaded.gains)
        T = np.linspace(0.0, 3.0, 3001)
        for k, sc in enumerate(problem.scenarios):
            x0 = np.zeros(loops[k].nstates)
            x0[: len(sc.initial)] = sc.initial
            want = controlarm.simulate(loops[k], T, scenario_inputs(problem, sc, T), x0, params)
            loop = loaded.closed_loop()
            got = controlarm.simulate(
                loop, T, loaded.references[k].inputs_for(loop, T), loaded.initial_state(k)
            )
            assert got.output_labels == want.output_labels
            assert_allclose(got.outputs, want.outputs, rtol=0, atol=1e-9)
        # report.json holds the same controller
        again = load_controller(out / "report.json", name)
        assert again.gains == loaded.gains


def test_the_planar_arm_and_the_requirements_are_in_the_file(tuned):
    _, out = tuned
    table = tomllib.loads((out / "gains.toml").read_text())["pid_quintic"]
    assert table["arm"]["masses"] == [1.0]
    assert table["requirements"]["tau_max"] == 20.0
    assert table["scenarios"][0]["amplitude"] == [1.0]
    assert len(table["arm"]["sha256"]) == 64
    arm = ArmParams(masses=[1.0], lengths=[0.5], inertias=[0.05])
    assert _planar_params(load_controller(out / "gains.toml", "pid_quintic").arm) == arm


def test_gains_tuned_on_an_identified_chain_load_through_its_model_file(tmp_path):
    from controlarm.arm import sample_urdf, urdf_arm
    from controlarm.identify import identify, load_model, write_model
    from controlarm.tune import TuningProblem

    from ..identify._logs import log

    urdf = sample_urdf("planar3")
    true = urdf_arm(urdf, b=0.1, coulomb=0.2).scaled(mass=1.1)
    model = write_model(
        tmp_path / "model.toml", identify(urdf_arm(urdf), log(true, duration=3.0)), urdf=urdf
    )
    problem = replace(
        TuningProblem.for_urdf(load_model(model), controller="pd"), gravity_compensation=True
    )
    result = _result(problem, {"kp": (50.0, 40.0, 30.0), "kd": (4.0, 3.0, 2.0)})
    path = tmp_path / "gains.toml"
    path.write_text(gains_toml([result], urdf=urdf, model=model))
    rec = tomllib.loads(path.read_text())[problem.name]["arm"]
    assert rec["model"] == str(model.resolve())
    loaded = load_controller(path, problem.name)  # no arm=: the model file, over the URDF
    for key in ("m", "c", "I", "b", "coulomb"):  # the identified values, not the CAD ones
        assert_allclose(loaded.arm.theta_values()[key], problem.arm.theta_values()[key])
    assert not np.allclose(loaded.arm.theta_values()["m"], urdf_arm(urdf).theta_values()["m"])
    # without the model's entry the record is the CAD URDF's, whose arm is another one
    cad_only = tmp_path / "cad.toml"
    cad_only.write_text(gains_toml([result], urdf=urdf))
    with pytest.raises(ValueError, match="tuned for a different arm: sha256"):
        load_controller(cad_only, problem.name)
    model.write_text(model.read_text().replace("[std]", "# edited\n[std]", 1))
    with pytest.raises(ValueError, match=r"the model file .*model\.toml' has changed"):
        load_controller(path, problem.name)
