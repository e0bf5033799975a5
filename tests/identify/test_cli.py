"""``python -m controlarm.identify``: the table, the model file and the exit codes."""

import numpy as np
import pytest

from controlarm import ArmParams, planar_arm
from controlarm.identify import _cli as cli
from controlarm.identify import load_model, write_log

from ._logs import log

TRUE = ArmParams.paper().replace(masses=(1.1, 0.9, 1.0), friction=0.2, coulomb=0.3)


@pytest.fixture(scope="module")
def log_file(tmp_path_factory):
    return write_log(
        tmp_path_factory.mktemp("logs") / "log.csv", log(planar_arm(TRUE), duration=3.0)
    )


def test_identifies_prints_the_table_and_writes_the_model(tmp_path, log_file, capsys):
    out = tmp_path / "model.toml"
    assert cli.main([str(log_file), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "masses[0]" in text
    assert "torque rms" in text
    np.testing.assert_allclose(load_model(out).arm_params.masses, TRUE.masses, atol=1e-8)
    assert cli.main([str(log_file), "--out", str(out)]) == 2  # exists, no --force
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "pass --force" in err
    args = [str(log_file), "--out", str(out), "--force", "--format", "json"]
    assert cli.main([*args, "--validate", str(log_file)]) == 0
    assert '"validation_rms": [' in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.csv", "--out", "m.toml"], "no such file"),
        (["LOG", "--out", "m.toml", "--urdf", "nope.urdf"], "--urdf: no such file"),
        (["LOG"], "required: --out"),
        (["LOG", "--out", "m.toml", "--friction", "dry"], "invalid choice"),
    ],
)
def test_bad_usage_is_one_line_and_exit_code_2(tmp_path, log_file, capsys, args, message):
    args = [str(log_file) if a == "LOG" else a for a in args]
    args = [str(tmp_path / a) if a.endswith(".toml") else a for a in args]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m controlarm.identify: error:")
    assert message in err
    assert err.count("\n") == 1
    assert not (tmp_path / "m.toml").exists()


def test_bad_log_content_is_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q[0],q[1],q[2],tau[0],tau[1],tau[2]\n0,0,0,0,1,1,1\n")
    assert cli.main([str(bad), "--out", str(tmp_path / "m.toml")]) == 2
    assert "at least 20 samples" in capsys.readouterr().err


def test_a_fit_that_does_not_converge_is_exit_code_1(tmp_path, log_file, monkeypatch):
    real = cli.identify

    def failing(*args, **kwargs):
        import dataclasses

        return dataclasses.replace(
            real(*args, **kwargs), success=False, message="Maximum_Iterations_Exceeded"
        )

    monkeypatch.setattr(cli, "identify", failing)
    out = tmp_path / "model.toml"
    assert cli.main([str(log_file), "--out", str(out)]) == 1
    assert "success = false" in out.read_text()


def test_a_urdf_arm_from_the_command_line(tmp_path, capsys):
    from controlarm.arm import sample_urdf, urdf_arm

    path = sample_urdf("planar3")
    true = urdf_arm(path, b=0.1, coulomb=0.2).scaled(mass=1.1)
    log_file = write_log(tmp_path / "log.csv", log(true, duration=3.0))
    out = tmp_path / "model.toml"
    assert cli.main([str(log_file), "--urdf", str(path), "--out", str(out)]) == 0
    assert "mass[0]" in capsys.readouterr().out
    arm = load_model(out)
    assert arm.joint_names == true.joint_names
    np.testing.assert_allclose(arm.theta_values()["b"], 0.1, atol=1e-6)


def test_help_is_exit_code_0(capsys):
    assert cli.main(["--help"]) == 0
    assert "--urdf" in capsys.readouterr().out


def test_rotor_inertia_from_the_command_line(tmp_path, capsys):
    geared = TRUE.replace(rotor_inertia=(2e-4, 3e-4, 1e-3), gear_ratio=(20.0, 15.0, 10.0))
    path = write_log(tmp_path / "geared.csv", log(planar_arm(geared), duration=3.0))
    out = tmp_path / "model.toml"
    args = [str(path), "--out", str(out), "--rotor-inertia", "--gear-ratio", "20", "15", "10"]
    assert cli.main(args) == 0
    assert "rotor_inertia[1]" in capsys.readouterr().out
    arm = load_model(out)
    np.testing.assert_allclose(arm.arm_params.rotor_inertia[1:], (3e-4, 1e-3), rtol=1e-6)
    np.testing.assert_allclose(arm.arm_params.gear_ratio, (20.0, 15.0, 10.0))


def test_a_branched_urdf_is_identified_along_the_tip_link_it_is_given(tmp_path, capsys):
    from controlarm.arm import sample_urdf, urdf_arm

    # planar3 with a second branch off link 2 (a small camera on its own joint)
    text = sample_urdf("planar3").read_text()
    camera = (
        '<joint name="camera_joint" type="revolute"><parent link="link2"/>'
        '<child link="camera"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<link name="camera"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" '
        'ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
    )
    urdf = tmp_path / "forked.urdf"
    urdf.write_text(text.replace("</robot>", camera + "</robot>"))
    true = urdf_arm(urdf, tip_link="tip", b=0.1, coulomb=0.2).scaled(mass=1.1)
    log_file = write_log(tmp_path / "log.csv", log(true, duration=3.0))
    out = tmp_path / "model.toml"
    assert cli.main([str(log_file), "--urdf", str(urdf), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "--tip-link LINK" in err[0]
    assert not out.exists()
    args = [str(log_file), "--urdf", str(urdf), "--tip-link", "tip", "--out", str(out)]
    assert cli.main(args) == 0
    arm = load_model(out)  # the file's own chain ends: no tip_link needed to read it
    assert (arm.base_link, arm.tip_link) == (true.base_link, "tip")
    assert arm.joint_names == true.joint_names
    np.testing.assert_allclose(arm.theta_values()["b"], 0.1, atol=1e-6)
