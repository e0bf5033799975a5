"""The tuner on arms read from URDF: the same problem as the planar arm it describes,
per-joint torque limits from the file, a default step within the joint limits."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.arm import sample_urdf
from controlarm.tune import Requirements, Scenario, TuningProblem, main, tune
from controlarm.tune._verify import verify_all_time

from ._small import BOUNDS, FAST, ONE

# the planar 1-link arm of the tests (1 kg at the end of a 0.5 m link, J = 0.05 kg m^2), as
# planar3.urdf writes the paper's arm: in the vertical x-z plane, turning about -y
PENDULUM = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="bob"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="2.0" effort="20" velocity="10"/>
  </joint>
  <link name="bob">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
</robot>
"""


def test_the_pendulum_urdf_is_the_planar_one_link_arm():
    urdf = controlarm.urdf_arm(PENDULUM.encode())
    planar = controlarm.planar_arm(ONE)
    for q in ([0.0], [0.7], [-1.3]):
        assert_allclose(urdf.gravity(q), planar.gravity(q), rtol=1e-12, atol=1e-12)
        assert_allclose(urdf.mass_matrix(q), planar.mass_matrix(q), rtol=1e-12)


def test_a_urdf_problem_is_verified_as_its_planar_twin():
    urdf = controlarm.urdf_arm(PENDULUM.encode())
    step = (Scenario(amplitude=(1.0,), initial=(0.0,)),)
    common = {"controller": "pd", "scenarios": step, "bounds": BOUNDS, "solver": FAST}
    a = TuningProblem(arm=urdf, requirements=Requirements(tau_max=(20.0,)), **common)
    b = TuningProblem(arm=ONE, requirements=Requirements(tau_max=20.0), **common)
    gains = {"kp": (300.0,), "kd": (20.0,)}
    va, vb = verify_all_time(a, gains), verify_all_time(b, gains)
    for ca_, cb in zip(va.checks, vb.checks, strict=True):
        assert ca_.requirement == cb.requirement
        assert_allclose(ca_.value, cb.value, rtol=1e-6, atol=1e-9)
    assert_allclose(va.equilibria[0].state, vb.equilibria[0].state, rtol=1e-9, atol=1e-12)


def test_for_urdf_takes_the_files_limits():
    arm6 = controlarm.urdf_arm(sample_urdf("arm6"))
    p = TuningProblem.for_urdf(arm6, controller="pd")
    assert_allclose(p.requirements.tau_limits(6), arm6.effort_limit)
    sc = p.scenarios[0]
    q_end = np.array(sc.initial) + np.array(sc.amplitude)
    assert np.all(arm6.lower <= q_end)
    assert np.all(q_end <= arm6.upper)
    assert np.all(np.abs(sc.amplitude) > 0)
    assert p.baseline_gains() == {}  # Table 3 is the paper's planar arm's
    robust = p.robust(0.1)
    assert [type(s.arm) for s in robust.scenarios[1:]] == [controlarm.UrdfArm] * 2
    assert all(arm6.shares_model(s.arm) for s in robust.scenarios[1:])
    heavy = robust.scenarios[1].arm.theta_values()
    assert_allclose(heavy["m"], 1.1 * arm6.theta_values()["m"])
    with pytest.raises(ValueError, match="3 entries for 6 joints"):
        TuningProblem.for_urdf(arm6, requirements=Requirements(tau_max=(1.0, 2.0, 3.0)))


@pytest.fixture(scope="module")
def tuned():
    urdf = controlarm.urdf_arm(PENDULUM.encode())
    p = TuningProblem.for_urdf(urdf, controller="pd", bounds=BOUNDS, solver=FAST, uncertainty=None)
    return p, tune(p, bound=False, monte_carlo=8)


def test_a_urdf_arm_tunes_and_its_monte_carlo_varies_its_parameters(tuned):
    p, res = tuned
    assert res.success, res.message
    assert res.bound is None  # the minimum-time bound is the planar model's
    torque = [c for c in res.checks if c.requirement.startswith("peak torque")]
    assert [c.limit for c in torque] == [20.0]  # the URDF's effort limit
    assert res.certificate.samples == 8
    # the tuned gains on the planar twin: the same verdict
    twin = TuningProblem(
        controller="pd",
        arm=ONE,
        scenarios=p.scenarios,
        requirements=Requirements(tau_max=20.0),
        bounds=BOUNDS,
        solver=FAST,
    )
    assert all(c.holds for c in verify_all_time(twin, res.gains).checks)


def test_cli_urdf_errors_are_one_line(tmp_path, capsys):
    assert main(["--urdf", str(tmp_path / "none.urdf"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "none.urdf" in err[0]
    assert main(["--urdf", str(sample_urdf("arm7")), "--quiet"]) == 2
    assert "tip_link" in capsys.readouterr().err  # the tree branches at the gripper


def test_a_urdf_arm_gets_the_longer_solves_and_no_settling_search_unless_asked():
    """A chain's defaults: 300 IPOPT iterations per solve, no settling search (the kinds'
    80 stopped 6-7 joint solves short of their velocity limits); the paper's arm keeps the
    kind's; a solver given, or settings that name a field, win."""
    urdf = str(sample_urdf("arm6"))
    p = TuningProblem.for_urdf(urdf, controller="pd")
    assert p.max_iter == 300
    assert p.solver.settling.settling_iterations == 0
    paper = TuningProblem(controller="pd")
    assert (paper.max_iter, paper.solver.settling.settling_iterations) == (80, 4)
    own = TuningProblem.for_urdf(urdf, controller="pd", solver=FAST)
    assert own.solver is FAST
    asked = TuningProblem.from_settings(
        {"urdf": urdf, "solver.settling_iterations": 2}, controller="pd"
    )
    assert (asked.max_iter, asked.solver.settling.settling_iterations) == (300, 2)


def test_a_branched_urdf_names_the_command_lines_tip_link_option(tmp_path, capsys):
    link = (
        '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
        'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )
    joint = (
        '<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>'
    )
    urdf = tmp_path / "fork.urdf"
    urdf.write_text(
        '<robot name="fork">'
        + "".join(link.format(n) for n in ("base", "a", "b"))
        + joint.format("ja", "base", "a")
        + joint.format("jb", "base", "b")
        + "</robot>"
    )
    assert main(["--urdf", str(urdf), "--controller", "pd", "--uncertainty", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "--tip-link LINK" in err[0]
