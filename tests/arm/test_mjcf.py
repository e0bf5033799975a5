"""MJCF arms: MuJoCo itself as the reference, the URDF of the same arm, errors."""

from __future__ import annotations

import copy
import re
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.arm import MjcfError, UrdfError, mjcf_arm, sample_urdf, urdf_arm

mujoco = pytest.importorskip("mujoco", reason="mjcf_arm needs the mjcf extra (mujoco)")
pytest.importorskip("yourdfpy", reason="the URDF comparisons need the urdf extra (yourdfpy)")
pytestmark = pytest.mark.filterwarnings("ignore:.*this is done once, then cached:UserWarning")

SEED = 29
N_STATES = 50
RTOL = 1e-9  # both sides evaluate exact rigid-body recursions in double precision

# Written by hand: <default> classes, capsules by fromto (inertia from the geoms),
# joint anchors off the body origin, a ref on a hinge and on a slide, a body without
# a joint inside the chain (merged), one on the base, one at the tip, armature
# (not modelled: warned), motors and a position servo for the effort limits.
HANDMADE = """
<mujoco model="handmade">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option gravity="0.3 -0.2 -9.81"/>
  <default>
    <joint damping="0.2" frictionloss="0.05" armature="0.01"/>
    <geom type="capsule" density="1000"/>
    <default class="big">
      <geom size="0.05"/>
      <joint damping="0.5"/>
    </default>
    <default class="small">
      <geom size="0.03"/>
    </default>
  </default>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body name="pedestal" pos="0 0 0.1" euler="0 0 15">
      <geom class="big" fromto="0 0 0 0 0 0.2"/>
      <body name="link1" pos="0 0 0.2">
        <joint name="j1" class="big" axis="0 0 1" range="-170 170"/>
        <geom class="big" fromto="0 0 0 0.3 0 0.1"/>
        <body name="link2" pos="0.3 0 0.1" quat="0.9 0.1 0.3 0.2">
          <joint name="j2" axis="0 1 0.2" pos="0.02 0.01 0" ref="20"/>
          <geom class="small" fromto="0 0 0 0 0 0.35"/>
          <body name="bracket" pos="0 0 0.35" euler="30 0 0">
            <geom type="box" size="0.03 0.04 0.05" pos="0.02 0 0"/>
            <body name="slider" pos="0 0.05 0">
              <joint name="j3" type="slide" axis="1 0 0.5" range="-0.1 0.2" ref="0.03"/>
              <geom class="small" fromto="-0.1 0 0 0.1 0 0"/>
              <body name="wrist" pos="0.1 0 0" euler="0 90 0">
                <joint name="j4" axis="1 0 0" pos="0 0 0.01"/>
                <geom type="sphere" size="0.04" pos="0.03 0.01 0"/>
                <geom class="small" fromto="0 0 0 0.1 0.02 0"/>
                <body name="tool" pos="0.12 0 0" euler="0 0 45"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" gear="50" ctrlrange="-2 2"/>
    <motor joint="j2" gear="20" ctrlrange="-1 1" forcerange="-0.5 0.5"/>
    <position joint="j3" kp="100" forcerange="-30 30"/>
    <motor joint="j4" ctrlrange="-3 3"/>
  </actuator>
</mujoco>
"""
HANDMADE_JOINTS = ("j1", "j2", "j3", "j4")
HANDMADE_EFFORT = (100.0, 10.0, 30.0, 3.0)


def with_body(xml, inside, body):
    """``xml`` with ``body`` (MJCF text) added inside the body named ``inside``."""
    return re.sub(rf'(<body name="{inside}"[^>]*>)', rf"\1{body}", xml, count=1)


FINGERS = """
<body name="finger_a" pos="0.05 0.02 0">
  <joint name="fa" type="slide" axis="0 1 0" range="0.01 0.04"/>
  <geom class="small" fromto="0 0 0 0.06 0 0"/>
</body>
<body name="finger_b" pos="0.05 -0.02 0">
  <joint name="fb" axis="0 0 1" range="-30 30"/>
  <geom class="small" fromto="0 0 0 0.06 0 0"/>
</body>
"""


def compile_xml(xml):
    return mujoco.MjModel.from_xml_string(xml)


def rel(got, want):
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-300))


def states(n, seed=SEED, count=N_STATES):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, (count, n)),
        rng.standard_normal((count, n)),
        5 * rng.standard_normal((count, n)),
    )


def reference_model(model):
    """MuJoCo's model with what the arm does not model switched off.

    No armature; no constraints (joint limits, friction loss, contacts); no
    actuators (their forces would add to the applied torque). Damping stays:
    the arm models it as ``B qd``, MuJoCo as a passive force.
    """
    m = copy.deepcopy(model)
    m.dof_armature[:] = 0
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(
        mujoco.mjtDisableBit.mjDSBL_ACTUATION
    )
    return m


def mujoco_dynamics(model, arm, Q, Qd, T):
    """M, qfrc_bias and qacc of MuJoCo on the arm's joints, the others held at the lock.

    With the joints off the chain at their locked value and at rest, the chain's
    rows of M and of the bias are those of the arm with those joints locked; the
    acceleration is comparable only when every joint is on the chain.
    """
    m = reference_model(model)
    d = mujoco.MjData(m)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in arm.joint_names]
    qadr, vadr = m.jnt_qposadr[ids], m.jnt_dofadr[ids]
    q_lock = np.zeros(m.nq)
    for j in range(m.njnt):
        if m.jnt_limited[j]:
            q_lock[m.jnt_qposadr[j]] = np.clip(0.0, *m.jnt_range[j])
    Ms, bias, acc = [], [], []
    for q, qd, tau in zip(Q, Qd, T, strict=True):
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q_lock, 0.0, 0.0
        d.qpos[qadr], d.qvel[vadr], d.qfrc_applied[vadr] = q, qd, tau
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        if hasattr(d, "qM"):  # MuJoCo 3
            mujoco.mj_fullM(m, M, d.qM)
        else:
            mujoco.mj_fullM(m, d, M)
        Ms.append(M[np.ix_(vadr, vadr)])
        bias.append(d.qfrc_bias[vadr].copy())
        acc.append(d.qacc[vadr].copy())
    return np.array(Ms), np.array(bias), np.array(acc), m.nv == arm.n_links


def compare_with_mujoco(arm, model):
    """Largest relative errors of M, bias and forward dynamics against MuJoCo."""
    Q, Qd, T = states(arm.n_links)
    # a prismatic joint's q in metres: keep it within a reach of the range
    Q = np.where(np.isin(arm.chain.types, ["prismatic"]), 0.1 * Q, Q)
    M, bias, acc, complete = mujoco_dynamics(model, arm, Q, Qd, T)
    errors = {
        "M": rel(arm.mass_matrix(Q), M),
        "bias": rel(arm.coriolis_vector(Q, Qd) + arm.gravity(Q), bias),
    }
    if complete:
        errors["qacc"] = rel(arm.forward_dynamics(Q, Qd, T), acc)
    return errors


def urdf_for_mujoco(name, **compiler):
    """A sample URDF with a ``<mujoco><compiler/>`` element for MuJoCo's URDF import."""
    opts = " ".join(f'{k}="{v}"' for k, v in {"discardvisual": "true", **compiler}.items())
    text = sample_urdf(name).read_text()
    return re.sub(r"(<robot[^>]*>)", rf"\1<mujoco><compiler {opts}/></mujoco>", text, count=1)


def full_precision(path, model):
    """Rewrite the numbers of a saved MJCF from the compiled model, in full precision.

    ``mj_saveLastXML`` prints six significant digits (the inertia's principal
    axes of a URDF's full tensor lose about 1e-6); the model it was saved from
    holds the doubles.
    """

    def put(element, key, values):
        element.set(key, " ".join(repr(float(v)) for v in np.atleast_1d(values)))

    tree = ET.parse(path)
    for body in tree.iter("body"):
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body.get("name"))
        put(body, "pos", model.body_pos[b])
        put(body, "quat", model.body_quat[b])
        inertial = body.find("inertial")
        if inertial is not None:
            put(inertial, "pos", model.body_ipos[b])
            put(inertial, "quat", model.body_iquat[b])
            put(inertial, "mass", model.body_mass[b])
            put(inertial, "diaginertia", model.body_inertia[b])
        for joint in body.findall("joint"):
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint.get("name"))
            put(joint, "pos", model.jnt_pos[j])
            put(joint, "axis", model.jnt_axis[j])
            if model.jnt_limited[j]:
                put(joint, "range", model.jnt_range[j])
    tree.write(path)


def saved_mjcf(tmp_path, name, precise=True, **compiler):
    """The MJCF MuJoCo writes for a sample URDF (its file, and the compiled URDF)."""
    model = compile_xml(urdf_for_mujoco(name, **compiler))
    path = tmp_path / f"{name}.xml"
    mujoco.mj_saveLastXML(str(path), model)
    if precise:
        full_precision(path, model)
    return path, model


# -- 1. against MuJoCo --------------------------------------------------------------
@pytest.fixture(scope="module")
def handmade():
    with pytest.warns(UserWarning, match=r"armature on \['j1', 'j2', 'j3', 'j4'\]"):
        return mjcf_arm(HANDMADE)


def test_handmade_arm_reads_as_written(handmade):
    assert isinstance(handmade, controlarm.UrdfArm)
    assert handmade.joint_names == HANDMADE_JOINTS
    assert handmade.link_names == ("link1", "link2", "slider", "wrist")
    assert handmade.chain.types == ("revolute", "continuous", "prismatic", "continuous")
    assert (handmade.base_link, handmade.tip_link, handmade.chain.name) == (
        "world",
        "tool",
        "handmade",
    )
    assert handmade.input_labels == [f"tau[{i}]" for i in range(4)]
    assert handmade.output_labels == [f"q[{i}]" for i in range(4)] + [f"qd[{i}]" for i in range(4)]
    assert_allclose(handmade.lower, [np.radians(-170), -np.inf, -0.1, -np.inf])
    assert_allclose(handmade.upper, [np.radians(170), np.inf, 0.2, np.inf])
    assert_allclose(handmade.damping, [0.5, 0.2, 0.2, 0.2])
    assert_allclose(handmade.friction, [0.05] * 4)
    # gear x ctrlrange, gear x forcerange (the smaller), a servo's forcerange, gain 1
    assert_allclose(handmade.effort_limit, HANDMADE_EFFORT)
    assert np.all(np.isinf(handmade.velocity_limit))
    assert_allclose(handmade.theta_values()["g"], [0.3, -0.2, -9.81])


def test_handmade_arm_against_mujoco(handmade):
    errors = compare_with_mujoco(handmade, compile_xml(HANDMADE))
    assert max(errors.values()) < RTOL, errors


def test_handmade_kinematics_against_mujoco(handmade):
    """q is qpos (refs included): the tip body's pose is MuJoCo's ``xpos``, ``xmat``."""
    m = reference_model(compile_xml(HANDMADE))
    d = mujoco.MjData(m)
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool")
    Q, _, _ = states(4, count=10)
    for q in Q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T = handmade.tip_pose(q)
        assert_allclose(T[:3, 3], d.xpos[tip], atol=1e-12)
        assert_allclose(T[:3, :3], d.xmat[tip].reshape(3, 3), atol=1e-12)


def test_locked_side_branch_against_mujoco():
    """Fingers off the chain are locked at 0 clipped into their range, and merged."""
    xml = with_body(HANDMADE, "wrist", FINGERS)
    with pytest.raises(MjcfError, match=r"branches at body 'wrist' into bodies \['finger_a'"):
        mjcf_arm(xml)
    with pytest.warns(UserWarning, match="armature"):
        arm = mjcf_arm(xml, tip_link="tool")
    assert arm.joint_names == HANDMADE_JOINTS
    with pytest.warns(UserWarning, match="armature"):
        plain = mjcf_arm(HANDMADE)
    assert arm.chain.bodies[-1].mass > plain.chain.bodies[-1].mass
    errors = compare_with_mujoco(arm, compile_xml(xml))
    assert max(errors.values()) < RTOL, errors
    # the chain to a finger: five joints, the other finger locked
    with pytest.warns(UserWarning, match="armature"):
        to_finger = mjcf_arm(xml, tip_link="finger_a")
    assert to_finger.joint_names == (*HANDMADE_JOINTS, "fa")
    errors = compare_with_mujoco(to_finger, compile_xml(xml))
    assert max(errors.values()) < RTOL, errors


def test_objects_off_the_base_are_left_out():
    """A free object in the scene: refused without tip_link, left out with it."""
    box = (
        '<body name="box" pos="0.5 0 0.1"><freejoint name="box_free"/>'
        '<geom type="sphere" size=".05"/></body>'
    )
    xml = HANDMADE.replace("<worldbody>", f"<worldbody>{box}")
    with pytest.raises(MjcfError, match="body 'box' has a free joint 'box_free'"):
        mjcf_arm(xml)
    with pytest.warns(UserWarning, match="armature"):
        arm = mjcf_arm(xml, tip_link="tool")
    assert arm.joint_names == HANDMADE_JOINTS
    errors = compare_with_mujoco(arm, compile_xml(xml))
    assert max(errors.values()) < RTOL, errors


@pytest.mark.parametrize(
    ("name", "tip", "compiler"),
    [
        ("planar3", None, {"fusestatic": "false"}),
        ("arm6", None, {"fusestatic": "false"}),
        ("arm6", None, {}),  # MuJoCo's default: static bodies fused by the compiler
        # arm7's inertias break the triangle inequality, which MuJoCo refuses unbalanced
        ("arm7", "hand", {"fusestatic": "false", "balanceinertia": "true"}),
    ],
    ids=["planar3", "arm6", "arm6-fused", "arm7-balanced"],
)
def test_arms_from_the_sample_urdfs_against_mujoco(tmp_path, name, tip, compiler):
    """The MJCF MuJoCo writes for each sample URDF, read as written (six digits)."""
    path, _ = saved_mjcf(tmp_path, name, precise=False, **compiler)
    arm = mjcf_arm(path, tip_link=tip)
    errors = compare_with_mujoco(arm, mujoco.MjModel.from_xml_path(str(path)))
    assert max(errors.values()) < RTOL, errors


# -- 2. against the URDF of the same arm --------------------------------------------
@pytest.mark.parametrize("name", ["planar3", "arm6"])
def test_mjcf_of_a_urdf_is_the_urdf_arm(tmp_path, name):
    """MuJoCo's MJCF of a URDF (static bodies kept, numbers in full precision)."""
    path, _ = saved_mjcf(tmp_path, name, fusestatic="false")
    arm, ref = mjcf_arm(path), urdf_arm(sample_urdf(name))
    assert arm.joint_names == ref.joint_names
    assert (arm.tip_link, arm.link_names) == (ref.tip_link, ref.link_names)
    for attr in ("lower", "upper", "effort_limit", "damping", "friction"):
        assert_allclose(getattr(arm, attr), getattr(ref, attr), rtol=1e-15, err_msg=attr)
    Q, Qd, T = states(arm.n_links)
    errors = {
        "M": rel(arm.mass_matrix(Q), ref.mass_matrix(Q)),
        "bias": rel(
            arm.coriolis_vector(Q, Qd) + arm.gravity(Q),
            ref.coriolis_vector(Q, Qd) + ref.gravity(Q),
        ),
        "g": rel(arm.gravity(Q), ref.gravity(Q)),
        "qacc": rel(arm.forward_dynamics(Q, Qd, T), ref.forward_dynamics(Q, Qd, T)),
    }
    assert max(errors.values()) < RTOL, errors
    assert_allclose(arm.tip_pose(Q[0]), ref.tip_pose(Q[0]), atol=1e-12)


def test_six_digit_mjcf_is_the_urdf_arm_to_six_digits(tmp_path):
    """As ``mj_saveLastXML`` writes it: the inertias' axes are rounded to 6 digits."""
    path, _ = saved_mjcf(tmp_path, "arm6", precise=False)
    arm, ref = mjcf_arm(path), urdf_arm(sample_urdf("arm6"))
    Q, _, _ = states(6)
    assert rel(arm.mass_matrix(Q), ref.mass_matrix(Q)) < 1e-6
    assert rel(arm.gravity(Q), ref.gravity(Q)) < 1e-6


def test_a_urdf_compiled_by_mujoco():
    """mjcf_arm reads what MuJoCo compiles, a URDF too; MuJoCo fuses its static links."""
    arm = mjcf_arm(sample_urdf("arm6"))
    ref = urdf_arm(sample_urdf("arm6"))
    Q, _, _ = states(6)
    assert rel(arm.mass_matrix(Q), ref.mass_matrix(Q)) < RTOL
    assert arm.tip_link == "wrist_3_link"  # tool0 became a frame


# -- downstream ---------------------------------------------------------------------
def test_an_mjcf_arm_closes_a_loop(handmade):
    loop = controlarm.closed_loop(handmade, controlarm.pd(20.0, 5.0, n=4))
    assert loop.input_labels == [f"q_ref[{i}]" for i in range(4)]
    timepts = np.linspace(0.0, 0.2, 21)
    resp = controlarm.simulate(loop, timepts, np.full((4, timepts.size), 0.1))
    assert resp.outputs.shape == (12, timepts.size)
    assert np.all(np.isfinite(resp.outputs))


def test_model_invariants(handmade):
    Q, Qd, T = states(4, seed=3, count=10)
    M = handmade.mass_matrix(Q)
    assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
    acc = handmade.forward_dynamics(Q, Qd, T)
    assert_allclose(handmade.inverse_dynamics(Q, Qd, acc), T, rtol=1e-10, atol=1e-10)


def test_gravity_payload_and_an_mjmodel():
    model = reference_model(compile_xml(HANDMADE))
    arm = mjcf_arm(model, gravity=(0, 0, -3.0), payload=0.2, name="robot")
    assert arm.name == "robot"
    assert_allclose(arm.theta_values()["g"], [0, 0, -3.0])
    assert_allclose(arm.theta_values()["payload"], [0.2])
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    assert_allclose(mjcf_arm(model).gravity(np.ones(4)), 0, atol=0)


# -- 3. errors ----------------------------------------------------------------------
def arm_with_joint(joint, base='<joint name="j1"/>'):
    return (
        f'<mujoco><worldbody><body name="b1">{base}<geom size=".1"/>'
        f'<body name="b2" pos="0 0 1">{joint}<geom size=".1"/></body>'
        "</body></worldbody></mujoco>"
    )


@pytest.mark.parametrize(
    ("xml", "match"),
    [
        (  # a floating base (MuJoCo allows free joints on top-level bodies only)
            arm_with_joint("<joint/>", base='<freejoint name="f"/>'),
            "body 'b1' has a free joint 'f'",
        ),
        (arm_with_joint('<joint name="s" type="ball"/>'), "body 'b2' has a ball joint 's'"),
        (
            arm_with_joint('<joint name="a"/><joint name="b" axis="1 0 0"/>'),
            r"body 'b2' on the chain has 2 joints \['a', 'b'\]",
        ),
        (
            "<mujoco><worldbody><body name='b'><joint type='bad'/></body></worldbody></mujoco>",
            "the MJCF text: MuJoCo could not compile it: XML Error: invalid keyword: 'bad'",
        ),
        ("<mujoco><worldbody/></mujoco>", "no hinge or slide joint between the world and body"),
    ],
)
def test_bad_model_is_named(xml, match):
    with pytest.raises(MjcfError, match=match):
        mjcf_arm(xml)


def test_branch_without_tip_is_named():
    xml = (
        '<mujoco><worldbody><body name="trunk"><joint name="j0"/><geom size=".1"/>'
        '<body name="left"><joint name="jl"/><geom size=".1"/></body>'
        '<body name="right"><joint name="jr"/><geom size=".1"/></body>'
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(
        MjcfError,
        match=r"branches at body 'trunk' into bodies \['left', 'right'\]; give tip_link=",
    ):
        mjcf_arm(xml)
    assert mjcf_arm(xml, tip_link="right").joint_names == ("j0", "jr")


def test_what_is_not_modelled_is_named():
    xml = arm_with_joint(
        '<joint name="j2" stiffness="3"/>', base='<joint name="j1" armature="0.1"/>'
    ).replace("</worldbody>", '</worldbody><equality><joint joint1="j1" joint2="j2"/></equality>')
    with pytest.warns(UserWarning, match="not modelled") as caught:
        mjcf_arm(xml)
    message = str(caught[0].message)
    for part in ("armature on ['j1']", "stiffness on ['j2']", "1 equality constraints"):
        assert part in message
    assert caught[0].filename == __file__  # points at the caller


def test_without_mujoco_the_extra_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"pip install 'controlarm\[mjcf\]'"):
        mjcf_arm(arm_with_joint(""))


def test_bad_arguments(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"MJCF file not found: .*no_such\.xml"):
        mjcf_arm(tmp_path / "no_such.xml")
    with pytest.raises(MjcfError, match="tip_link 'nowhere' is not a body"):
        mjcf_arm(arm_with_joint(""), tip_link="nowhere")
    with pytest.raises(UrdfError):  # MjcfError is a UrdfError (and a ValueError)
        mjcf_arm(arm_with_joint(""), tip_link="nowhere")
    with pytest.raises(TypeError, match="unexpected keyword argument 'gravty'"):
        mjcf_arm(arm_with_joint(""), gravty=(0, 0, -1))
    with pytest.raises(TypeError, match="path_or_xml must be a path"):
        mjcf_arm(3.0)
    with pytest.raises(ValueError, match="payload must be finite and non-negative"):
        mjcf_arm(arm_with_joint(""), payload=-1)
    with pytest.raises(ValueError, match="gravity must be 3 numbers"):
        mjcf_arm(arm_with_joint(""), gravity=(0, 1))
