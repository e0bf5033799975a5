"""URDF ``<transmission>`` elements: gear ratio and rotor inertia of a SimpleTransmission.

References: the mass matrix of the same URDF without transmissions (read
before transmissions were) plus ``diag(N^2 J_m)`` by hand, a one-link
inertia ``izz + m r^2`` by hand, and the torque-speed line by hand.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.arm import UrdfError
from controlarm.arm._urdf import read_transmissions

JM = 2e-5  # rotor inertia of joint 1's motor, kg m^2
M, R, IZZ = 1.2, 0.3, 0.02  # link 1: mass, centre of mass on x, inertia about it


def _urdf(transmissions: str = "") -> str:
    """Two revolute joints about z (a horizontal arm: no gravity torque), and transmissions."""
    inertial = (
        '<inertial><mass value="{m}"/><origin xyz="{r} 0 0"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    return f"""<robot name="two" xmlns:drake="http://drake.mit.edu">
  <link name="base"/>
  <link name="l1">{inertial.format(m=M, r=R, izz=IZZ)}</link>
  <link name="l2">{inertial.format(m=0.5, r=0.2, izz=0.01)}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="200" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.6 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="200" velocity="5"/></joint>
  {transmissions}
</robot>"""


def _simple(name: str, joint: str, reduction: str, extra: str = "") -> str:
    return f"""<transmission name="{name}">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="{joint}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="{name}_motor"><mechanicalReduction>{reduction}</mechanicalReduction>
      <hardwareInterface>EffortJointInterface</hardwareInterface>{extra}</actuator>
  </transmission>"""


GEARED = _urdf(
    _simple("t1", "j1", "50", f'<drake:rotor_inertia value="{JM}"/>') + _simple("t2", "j2", "20")
)
POSES = np.random.default_rng(7).uniform(-2, 2, size=(5, 2))


def test_simple_transmission_gives_gear_ratio_and_reflected_inertia():
    plain = controlarm.urdf_arm(_urdf())
    geared = controlarm.urdf_arm(GEARED)
    assert geared.gear_ratio.tolist() == [50.0, 20.0]
    assert_allclose(geared.theta_values()["rotor_inertia"], [JM, 0.0])
    for q in POSES:  # M gains diag(N^2 J_m): 50^2 J_m on joint 1, nothing on joint 2
        assert_allclose(
            geared.mass_matrix(q) - plain.mass_matrix(q),
            np.diag([50.0**2 * JM, 0.0]),
            atol=1e-14,
        )


def test_one_link_inertia_by_hand():
    xml = _urdf(_simple("t1", "j1", "50", f'<drake:rotor_inertia value="{JM}"/>'))
    xml = xml.replace('type="revolute"><parent link="l1"', 'type="fixed"><parent link="l1"')
    arm = controlarm.urdf_arm(xml)
    assert arm.joint_names == ("j1",)
    # link 1 (izz + m r^2) and link 2 fixed to it at 0.6 + 0.2 m, and the rotor 50^2 J_m
    by_hand = IZZ + M * R**2 + 0.01 + 0.5 * 0.8**2 + 50.0**2 * JM
    assert_allclose(arm.mass_matrix([0.3]), [[by_hand]], rtol=1e-13)


def test_torque_limit_is_the_motors_times_the_reduction():
    T, W0 = 0.8, 400.0  # stall torque (motor side), no-load speed (motor side)
    arm = controlarm.urdf_arm(GEARED, motor_max_torque=T, motor_max_speed=W0)
    assert_allclose(arm.effort_limit, [50 * T, 20 * T])  # below the URDF's effort 200
    qd = np.array([0.0, 0.0])
    assert_allclose(arm.applied_torque(qd, [1e3, -1e3]), [50 * T, -20 * T])
    qd = np.array([3.0, -5.0])  # motor speeds 150 and -100 rad/s
    hi = [50 * T * (1 - 50 * 3.0 / W0), 20 * T]
    lo = [-50 * T, -20 * T * (1 - 20 * 5.0 / W0)]
    assert_allclose(arm.applied_torque(qd, [1e3, 1e3]), hi, rtol=1e-14)
    assert_allclose(arm.applied_torque(qd, [-1e3, -1e3]), lo, rtol=1e-14)


def test_keywords_win_over_the_transmissions():
    arm = controlarm.urdf_arm(GEARED, gear_ratio=[10.0, 1.0])
    assert arm.gear_ratio.tolist() == [10.0, 1.0]
    plain = controlarm.urdf_arm(_urdf())
    q = POSES[0]
    assert_allclose(
        arm.mass_matrix(q) - plain.mass_matrix(q), np.diag([100 * JM, 0.0]), atol=1e-14
    )
    no_rotor = controlarm.urdf_arm(GEARED, rotor_inertia=0.0)
    assert no_rotor.gear_ratio.tolist() == [50.0, 20.0]
    assert_allclose(no_rotor.mass_matrix(q), plain.mass_matrix(q), atol=1e-15)


def test_other_formats_and_signs():
    # PR2's format: the type as an attribute, the reduction in the transmission; negative
    pr2 = """<transmission name="pr2_t" type="pr2_mechanism_model/SimpleTransmission">
      <actuator name="m"/><joint name="j2"/><mechanicalReduction>-36</mechanicalReduction>
    </transmission>"""
    tr = read_transmissions(_urdf(pr2), ("j1", "j2"))
    assert np.isnan(tr.gear_ratio[0])
    assert tr.gear_ratio[1] == 36.0
    assert tr.names == ("", "pr2_t")
    # Drake's gear ratio where there is no mechanicalReduction; both disagreeing: a warning
    drake = _simple("td", "j1", "", '<drake:gear_ratio value="36"/>').replace(
        "<mechanicalReduction></mechanicalReduction>", ""
    )
    assert read_transmissions(_urdf(drake), ("j1", "j2")).gear_ratio[0] == 36.0
    both = _simple("tb", "j1", "1", '<drake:gear_ratio value="36"/>')
    with pytest.warns(UserWarning, match="'tb' has mechanicalReduction 1 and drake:gear_ratio 36"):
        assert read_transmissions(_urdf(both), ("j1", "j2")).gear_ratio[0] == 1.0
    # a transmission of a joint off the chain (a gripper's) is ignored
    off = read_transmissions(_urdf(_simple("tf", "finger", "3")), ("j1", "j2"))
    assert np.all(np.isnan(off.gear_ratio))
    # no transmissions: the defaults, the arm as it was
    arm = controlarm.urdf_arm(_urdf())
    assert arm.gear_ratio.tolist() == [1.0, 1.0]
    assert arm.motor_level == 0


def test_coupled_transmissions_warn_and_are_not_modelled():
    diff = """<transmission name="wrist_diff">
      <type>transmission_interface/DifferentialTransmission</type>
      <actuator name="m1"><role>actuator1</role><mechanicalReduction>50</mechanicalReduction>
      </actuator>
      <actuator name="m2"><role>actuator2</role><mechanicalReduction>50</mechanicalReduction>
      </actuator>
      <joint name="j1"><role>joint1</role></joint><joint name="j2"><role>joint2</role></joint>
    </transmission>"""
    with pytest.warns(UserWarning, match=r"'wrist_diff' \(transmission_interface/Differential"):
        arm = controlarm.urdf_arm(_urdf(diff))
    assert arm.gear_ratio.tolist() == [1.0, 1.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a simple one does not warn
        controlarm.urdf_arm(GEARED)


@pytest.mark.parametrize(
    ("transmissions", "match"),
    [
        (_simple("t1", "j1", "fifty"), "transmission 't1': mechanicalReduction must be a number"),
        (_simple("t1", "j1", "0"), "mechanicalReduction must not be zero"),
        (_simple("t1", "j1", "inf"), "must be finite"),
        (
            _simple("t1", "j1", "5", '<drake:rotor_inertia value="-1"/>'),
            "drake:rotor_inertia must be >= 0",
        ),
        (_simple("t1", "j1", "5") + _simple("t1b", "j1", "6"), "two transmissions, 't1' and"),
        (_simple("t1", "j1", "5", '<drake:gear_ratio value="-2"/>'), "gear_ratio must be > 0"),
        (
            "<transmission name='t3'><type>SimpleTransmission</type><joint name='j1'/>"
            "<joint name='j2'/></transmission>",
            "one joint and one actuator",
        ),
    ],
)
def test_bad_transmissions_are_refused_by_name(transmissions, match):
    with pytest.raises(UrdfError, match=match):
        controlarm.urdf_arm(_urdf(transmissions))
