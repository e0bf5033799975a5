"""RigidArm: one base for both kinds, scaled and perturbed arms, values by key, as_arm."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from lxml import etree
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams, PlanarArm, RigidArm, UrdfArm
from controlarm.arm import as_arm, sample_urdf, urdf_arm
from controlarm.blocks import compile_system
from controlarm.simulation import RUNNERS

pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")
pytestmark = pytest.mark.filterwarnings("ignore:.*this is done once, then cached:UserWarning")

SEED = 7
NUMERIC = (
    "mass_matrix",
    "coriolis_matrix",
    "coriolis_vector",
    "gravity",
    "forward_dynamics",
    "inverse_dynamics",
    "energy",
    "joint_positions",
    "tip_jacobian",
)


@pytest.fixture(scope="module")
def arm6():
    return urdf_arm(sample_urdf("arm6"))


@pytest.fixture(scope="module")
def planar():
    return controlarm.planar_arm(
        ArmParams(masses=[1.0, 2.0, 0.5], lengths=[0.5, 0.4, 0.3], inertias=[0.2, 0.1, 0.05])
    )


def _poses(n: int, k: int = 5) -> np.ndarray:
    return np.random.default_rng(SEED).uniform(-np.pi, np.pi, (k, n))


def test_both_kinds_are_one_rigid_arm_with_the_methods_written_once(planar, arm6):
    assert "RigidArm" in controlarm.__all__
    assert "RigidArm" in controlarm.arm.__all__
    assert controlarm.RigidArm is controlarm.arm.RigidArm
    for arm in (planar, arm6):
        assert isinstance(arm, RigidArm)
        for name in NUMERIC:
            assert getattr(type(arm), name) is getattr(RigidArm, name), name
    assert (planar.kind, arm6.kind) == ("planar", "chain")
    assert planar.scalable == ("mass", "inertia", "length")
    assert arm6.scalable == ("mass", "inertia")
    assert_allclose(planar.effort_limit, np.inf)
    assert_allclose(arm6.effort_limit, arm6.chain.effort)


def test_theta_values_round_trip(planar, arm6):
    p = planar.arm_params
    assert list(planar.theta_values()) == ["m", "L", "J", "b", "payload", "g"]
    for k, v in p.as_vectors().items():
        assert_allclose(planar.theta_values()[k], v, rtol=0)
    assert list(arm6.theta_values()) == ["m", "c", "I", "b", "payload", "g"]
    for arm in (planar, arm6):
        values = arm.theta_values()
        # keyed with the block's name they are the block's parameters, in the model's order
        keyed = {f"{arm.name}.{k}": v for k, v in values.items()}
        assert_allclose(arm.block.param_vector(keyed), arm.theta, rtol=0)
        assert_allclose(np.concatenate(list(values.values())), arm.theta, rtol=0)
        values["m"][:] = -1.0  # a copy: the arm keeps its own
        assert np.all(arm.theta_values()["m"] > 0)
        same = arm.scaled()  # every factor 1, no payload: the same arm
        assert same == arm
        assert hash(same) == hash(arm)
        assert same is not arm
        for k, v in arm.theta_values().items():
            assert_allclose(same.theta_values()[k], v, rtol=0)


def test_scaled_planar_arm_changes_what_is_asked_and_nothing_else(planar):
    f = np.array([1.1, 0.9, 1.3])
    arm = planar.scaled(mass=f, inertia=0.5, length=2.0, payload=0.25, name="heavy")
    assert type(arm) is PlanarArm
    assert arm.name == "heavy"
    assert arm.model is planar.model
    before, after = planar.theta_values(), arm.theta_values()
    assert_allclose(after["m"], before["m"] * f, rtol=1e-15)
    assert_allclose(after["J"], before["J"] * 0.5, rtol=1e-15)
    assert_allclose(after["L"], before["L"] * 2.0, rtol=1e-15)
    assert_allclose(after["payload"], before["payload"] + 0.25, rtol=1e-15)
    for k in ("b", "g"):
        assert_allclose(after[k], before[k], rtol=0)
    p = arm.arm_params  # the planar arm's parameters follow its values
    assert_allclose(p.masses, after["m"], rtol=0)
    assert p.payload == 0.25
    assert p.gravity == planar.arm_params.gravity
    for k, v in after.items():  # the block's defaults are the scaled values, keyed by name
        assert_allclose(arm.params[f"heavy.{k}"], v, rtol=0)


@pytest.mark.parametrize("f", [0.6, 1.7])
def test_mass_and_inertia_scaled_by_f_scale_the_inertia_matrix_and_gravity_by_f(planar, f):
    """Independent of the code: M and g are linear in the masses and inertias."""
    arm = planar.scaled(mass=f, inertia=f)
    for q in _poses(3):
        assert_allclose(arm.mass_matrix(q), f * planar.mass_matrix(q), rtol=1e-12)
        assert_allclose(arm.gravity(q), f * planar.gravity(q), rtol=1e-12, atol=1e-12)


def _edited(xml: bytes, factor: float) -> bytes:
    """The URDF with every link's mass and inertia times ``factor``."""
    root = etree.fromstring(xml)
    for inertial in root.iter("inertial"):
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", repr(factor * float(mass.get("value"))))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key, value in inertia.attrib.items():
                inertia.set(key, repr(factor * float(value)))
    return etree.tostring(root)


def test_a_scaled_urdf_arm_is_the_arm_of_the_edited_file(arm6):
    f = 1.3
    scaled = arm6.scaled(mass=f, inertia=f)
    edited = urdf_arm(_edited(sample_urdf("arm6").read_bytes(), f))
    for k, v in edited.theta_values().items():
        assert_allclose(scaled.theta_values()[k], v, rtol=1e-12, atol=1e-15, err_msg=k)
    for q in _poses(6):
        qd = np.linspace(-1, 1, 6)
        assert_allclose(scaled.mass_matrix(q), edited.mass_matrix(q), rtol=1e-10, atol=1e-12)
        assert_allclose(scaled.gravity(q), edited.gravity(q), rtol=1e-10, atol=1e-10)
        assert_allclose(
            scaled.coriolis_vector(q, qd), edited.coriolis_vector(q, qd), rtol=1e-10, atol=1e-10
        )


def test_scaled_urdf_arm_changes_what_is_asked_and_shares_the_model(arm6):
    f = np.linspace(0.8, 1.3, 6)
    arm = arm6.scaled(mass=f, inertia=2.0, payload=0.4)
    assert type(arm) is UrdfArm
    assert arm.name == arm6.name
    assert arm.model is arm6.model
    assert arm.chain is arm6.chain
    assert arm.block.update is arm6.block.update
    assert arm.block.out is arm6.block.out
    assert arm6.shares_model(arm)
    assert arm != arm6
    before, after = arm6.theta_values(), arm.theta_values()
    assert_allclose(after["m"], before["m"] * f, rtol=1e-15)
    assert_allclose(after["I"], before["I"] * 2.0, rtol=1e-15)
    assert_allclose(after["payload"], before["payload"] + 0.4, rtol=1e-15)
    for k in ("c", "b", "g"):
        assert_allclose(after[k], before[k], rtol=0)
    assert_allclose(arm.effort_limit, arm6.effort_limit, rtol=0)
    assert arm.joint_names == arm6.joint_names
    with pytest.raises(ValueError, match=r"^length: .*got length=1\.1"):
        arm6.scaled(length=1.1)
    assert arm6.scaled(length=1.0) == arm6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mass": 0.0}, "mass must be positive and finite"),
        ({"inertia": [1.0, 2.0]}, r"inertia must be a number or 3 numbers \(one per link\)"),
        ({"length": np.nan}, "length must be positive and finite"),
        ({"payload": -0.1}, "payload must be finite and leave"),
        ({"name": ""}, "name must be a non-empty string"),
    ],
)
def test_scaled_rejects_bad_factors_naming_them(planar, kwargs, message):
    with pytest.raises(ValueError, match=message):
        planar.scaled(**kwargs)


def test_a_scaled_arm_runs_in_the_loop_compiled_for_its_original():
    """Its values as the loop's parameters: the same compiled block and runner, and the
    response of the loop built on the scaled arm itself."""
    arm = urdf_arm(sample_urdf("planar3"))
    heavy = arm.scaled(mass=1.2, inertia=1.2, payload=0.3)
    ctrl = controlarm.pd(200.0, 20.0, n=3)
    loop = controlarm.closed_loop(arm, ctrl)
    T = np.linspace(0.0, 0.5, 51)
    controlarm.simulate(loop, T, 0.5, codegen=False)
    block, kept = compile_system(loop), len(RUNNERS)
    params = {f"arm.{k}": v for k, v in heavy.theta_values().items()}
    shared = controlarm.simulate(loop, T, 0.5, params=params, codegen=False)
    assert compile_system(loop) is block
    assert len(RUNNERS) == kept
    own = controlarm.simulate(controlarm.closed_loop(heavy, ctrl), T, 0.5, codegen=False)
    assert_allclose(shared.outputs, own.outputs, rtol=1e-9, atol=1e-12)


def test_perturbed_draws_each_scalable_factor_per_link_then_the_payload(planar, arm6):
    v = 0.1
    for arm in (planar, arm6):
        rng = np.random.default_rng(3)
        draw = arm.perturbed(np.random.default_rng(3), v)
        n = arm.n_links
        factors = {k: rng.uniform(1 - v, 1 + v, n) for k in arm.scalable}
        payload = rng.uniform(0, v * arm.theta_values()["m"][-1])
        assert draw == arm.scaled(**factors, payload=payload)
        assert arm.shares_model(draw)
    with pytest.raises(ValueError, match="variation must be in"):
        planar.perturbed(np.random.default_rng(0), 1.5)


def test_as_arm_is_the_one_conversion(planar):
    p = ArmParams.paper()
    arm = as_arm(p)
    assert type(arm) is PlanarArm
    assert arm.name == "arm"
    assert arm.arm_params == p
    assert arm == controlarm.planar_arm(p)
    assert hash(arm) == hash(controlarm.planar_arm(p))
    assert as_arm(planar) is planar
    with pytest.raises(TypeError, match="arm must be a PlanarArm or ArmParams, got dict"):
        as_arm({"m": 1.0})


def test_default_steps(planar, arm6):
    assert planar.default_step() == ((0.0,) * 3, (1.0,) * 3)
    q0, amp = arm6.default_step()
    q_end = np.array(q0) + np.array(amp)
    assert np.all((arm6.lower <= q_end) & (q_end <= arm6.upper))
    assert np.all(np.abs(amp) > 0)


def test_a_tuning_problem_keeps_its_arms_as_arms():
    from controlarm.tune import Scenario, TuningProblem

    p = TuningProblem(controller="pd")
    assert type(p.arm) is PlanarArm
    assert p.arm.arm_params == ArmParams.paper()
    assert p == TuningProblem(controller="pd")
    assert hash(p) == hash(TuningProblem(controller="pd"))
    sc = Scenario(arm=ArmParams.paper().replace(payload=1.0))
    assert type(sc.arm) is PlanarArm
    assert sc.arm.payload == 1.0
    robust = p.robust(0.1)
    heavy = robust.scenarios[1].arm.arm_params
    base = ArmParams.paper()
    assert_allclose(heavy.masses, np.array(base.masses) * 1.1)
    assert_allclose(heavy.lengths, np.array(base.lengths) * 1.1)
    assert_allclose(heavy.inertias, np.array(base.inertias) * 1.1)
    assert heavy.payload == pytest.approx(0.1 * base.masses[-1])
    assert robust.scenarios[2].arm.arm_params.payload == 0.0
    other = controlarm.urdf_arm(sample_urdf("planar3"))
    with pytest.raises(ValueError, match="must share the problem's arm's model"):
        TuningProblem(controller="pd", scenarios=(Scenario(arm=other),))
    assert p.with_changes({"arm.masses": [2.0, 1.0, 1.0]}).arm.arm_params.masses == (2.0, 1, 1)


def test_arms_pickle_as_their_model_block_and_values():
    # the python-control system's buffers do not pickle; an arm travels as its model,
    # block and values, and arms of one model still share it after the round trip
    planar = controlarm.planar_arm()
    chain = controlarm.urdf_arm(controlarm.arm.sample_urdf("arm6"))
    arms = (planar, planar.scaled(mass=1.1, payload=0.2), chain, chain.scaled(inertia=0.9))
    back = pickle.loads(pickle.dumps(arms))
    rng = np.random.default_rng(3)
    for a, b in zip(arms, back, strict=True):
        assert type(a) is type(b)
        assert b.name == a.name
        q, qd = rng.normal(size=a.n_links), rng.normal(size=a.n_links)
        assert np.array_equal(b.mass_matrix(q), a.mass_matrix(q))
        assert np.array_equal(b.coriolis_vector(q, qd), a.coriolis_vector(q, qd))
        assert b.theta_values().keys() == a.theta_values().keys()
    assert back[0].shares_model(back[1])
    assert back[2].shares_model(back[3])
    assert back[2].joint_names == chain.joint_names
    assert back[1].arm_params == arms[1].arm_params


def test_com_and_damping_factors_scale_what_they_name(arm6, planar):
    f = np.linspace(0.9, 1.1, 6)
    arm = arm6.scaled(com=f, damping=2.0)
    before, after = arm6.theta_values(), arm.theta_values()
    assert_allclose(after["c"], before["c"] * np.repeat(f, 3), rtol=1e-15)
    assert_allclose(after["b"], before["b"] * 2.0, rtol=1e-15)
    for k in ("m", "I", "payload", "g"):
        assert_allclose(after[k], before[k], rtol=0)
    # gravity is linear in each body's first moment m c: with every centre of mass scaled
    # by one factor and the payload (which sits at the tip, not at a centre) zero, the
    # gravity torque is the first moments' share scaled by it
    q = np.linspace(-0.7, 0.9, 6)
    uniform = arm6.scaled(com=1.2)
    assert_allclose(
        uniform.gravity(q) - arm6.gravity(q),
        0.2 * _first_moment_gravity(arm6, q),
        rtol=1e-9,
        atol=1e-9,
    )
    with pytest.raises(ValueError, match=r"^com: a planar arm's coms .*got com=1\.1"):
        planar.scaled(com=1.1)
    assert_allclose(
        planar.scaled(damping=3.0).theta_values()["b"], 3.0 * planar.theta_values()["b"]
    )


def _first_moment_gravity(arm, q):
    """The gravity torque's part from the bodies' first moments: with the centres of mass at
    their joints' origins (c = 0) only the bodies' masses at the frames' origins remain."""
    at_origin = arm.scaled(com=1e-12)
    return arm.gravity(q) - at_origin.gravity(q)
