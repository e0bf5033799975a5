"""Tuning on an identified model: its arm, and the box of its estimate's deviations."""

from __future__ import annotations

import json

import pytest
from numpy.testing import assert_allclose

from controlarm.tune import TuningProblem, Uncertainty, main

MODEL = """\
format = "controlarm-model"
version = 1

[arm]
kind = "planar"
masses = [1.2]
lengths = [0.5]
inertias = [0.06]
friction = [0.2]

[std]
masses = [0.012]
inertias = [0.0012]
friction = [0.004]
"""

SMALL = (
    'controller = "pd"\n'
    "[requirements]\ntau_max = 20.0\novershoot = 2.0\n"
    "[bounds]\nkp = [1.0, 500.0]\nkd = [0.1, 50.0]\n"
    "[solver]\nduration = 2.0\ndt = 0.002\nconstraint_dt = 0.02\nsamples = 12\n"
    "starts = 1\nmax_iter = 60\nsettling_iterations = 0\n"
    "[[scenarios]]\namplitude = [1.0]\ninitial = [0.0]\n"
)


@pytest.fixture
def model(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(MODEL)
    return path


def test_the_problem_is_on_the_identified_arm_for_three_deviations_of_its_estimate(model):
    p = TuningProblem.from_settings({"model": str(model)}, controller="pd")
    assert_allclose(p.arm.theta_values()["m"], [1.2])
    assert_allclose(p.arm.theta_values()["J"], [0.06])
    # by hand: 3 * 0.012 / 1.2 = 3 %, 3 * 0.0012 / 0.06 = 6 %, 3 * 0.004 / 0.2 = 6 %
    box = p.uncertainty
    assert_allclose([box.mass, box.inertia, box.damping], [(0.03,), (0.06,), (0.06,)])
    assert (box.length, box.com, box.payload) == (0.0, 0.0, 0.0)
    nominal = TuningProblem.from_settings({"model": str(model), "uncertainty": 0})
    assert nominal.uncertainty is None
    blanket = TuningProblem.from_settings({"model": str(model), "uncertainty": 0.1})
    assert blanket.uncertainty == Uncertainty.uniform(0.1)


def test_a_model_takes_no_arm_settings_and_a_bad_model_is_named(model, tmp_path):
    with pytest.raises(ValueError, match=r"\[arm\] settings \['masses'\] do not apply"):
        TuningProblem.from_settings({"model": str(model), "arm.masses": [1.0]})
    bad = tmp_path / "bad.toml"
    bad.write_text('format = "something else"\n[arm]\nkind = "planar"\n')
    with pytest.raises(ValueError, match=r"model: .*bad\.toml: not a controlarm model"):
        TuningProblem.from_settings({"model": str(bad)})


def test_the_command_tunes_on_the_model_and_certifies_on_its_box(model, tmp_path, capsys):
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    args = ["--config", str(cfg), "--model", str(model), "--monte-carlo", "20", "--no-bound"]
    assert main([*args, "--quiet", "--format", "json"]) in (0, 1)
    out = json.loads(capsys.readouterr().out)["pd"]
    assert out["certificate"]["uncertainty"] == "+-3 % on mass; +-6 % on inertia, damping"
    assert out["certificate"]["samples"] == 20
    assert out["robust"] is not None  # tuned for the box, not the nominal arm alone
    missing = tmp_path / "none.toml"
    assert main(["--model", str(missing), "--controller", "pd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "none.toml" in err[0]
