"""URDF arms: the paper's arm reproduced, Pinocchio as the reference, invariants, errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.arm import UrdfError, sample_urdf, urdf_arm

pytest.importorskip("yourdfpy", reason="urdf_arm needs the urdf extra (yourdfpy)")
# a URDF arm's first simulation compiles C code once and says so
pytestmark = pytest.mark.filterwarnings("ignore:.*this is done once, then cached:UserWarning")

SEED = 13
N_STATES = 50


@pytest.fixture(scope="module")
def planar3():
    return urdf_arm(sample_urdf("planar3"))


@pytest.fixture(scope="module")
def arm6():
    return urdf_arm(sample_urdf("arm6"))


@pytest.fixture(scope="module")
def arm7():
    return urdf_arm(sample_urdf("arm7"), tip_link="hand")


@pytest.fixture(scope="module")
def arm7_finger():
    """Eight joints, the last prismatic: the chain to one finger, the other locked."""
    return urdf_arm(sample_urdf("arm7"), tip_link="left_finger")


def states(n, seed=SEED, count=N_STATES):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, (count, n)),
        rng.standard_normal((count, n)),
        5 * rng.standard_normal((count, n)),
    )


# -- the paper's arm ------------------------------------------------------
def test_planar3_reproduces_planar_arm(planar3):
    ref = controlarm.planar_arm()
    Q, Qd, T = states(3)
    # both are exact rigid-body models evaluated in double precision
    for method, args in [
        ("mass_matrix", (Q,)),
        ("coriolis_matrix", (Q, Qd)),
        ("coriolis_vector", (Q, Qd)),
        ("gravity", (Q,)),
        ("forward_dynamics", (Q, Qd, T)),
        ("inverse_dynamics", (Q, Qd, T)),
        ("energy", (Q, Qd)),
    ]:
        got, want = getattr(planar3, method)(*args), getattr(ref, method)(*args)
        assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.max(np.abs(want)), err_msg=method)
    # the tip and the link ends: the planar arm's (x, y) are the URDF's (x, z)
    P = planar3.joint_positions(Q[0])
    assert_allclose(P[[0, 2], 1:], ref.joint_positions(Q[0]), atol=1e-14)
    assert_allclose(planar3.tip_jacobian(Q[0])[[0, 2]], ref.tip_jacobian(Q[0]), atol=1e-14)


def test_planar3_parameters_are_the_planar_arms():
    """Payload, masses and gravity as block parameters act as ArmParams' do."""
    params = ArmParams.paper().replace(masses=(2.0, 1.5, 0.7), payload=0.4, gravity=3.0)
    ref = controlarm.planar_arm(params)
    arm = urdf_arm(sample_urdf("planar3"), payload=0.4, gravity=(0, 0, -3.0))
    Q, Qd, T = states(3, count=10)
    p = arm.block.param_vector({"arm.m": [2.0, 1.5, 0.7]})
    rhs = arm.block.update.map(len(Q))
    x = np.hstack([Q, Qd]).T
    got = np.array(rhs(0.0, x, T.T, np.tile(p[:, None], (1, len(Q)))))[3:]
    assert_allclose(got.T, ref.forward_dynamics(Q, Qd, T), rtol=1e-12, atol=1e-11)


def test_signals_names_and_limits(arm6):
    n = 6
    assert arm6.input_labels == [f"tau[{i}]" for i in range(n)]
    assert arm6.output_labels == [f"q[{i}]" for i in range(n)] + [f"qd[{i}]" for i in range(n)]
    assert arm6.state_labels == arm6.output_labels
    assert arm6.joint_names == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )
    assert arm6.base_link == "world"
    assert arm6.tip_link == "tool0"
    assert_allclose(arm6.effort_limit, [150, 150, 150, 28, 28, 28])
    assert_allclose(arm6.velocity_limit, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert_allclose(arm6.lower[:3], [-6.2832, -6.2832, -3.1416])
    assert arm6.lower[5] == -np.inf  # continuous
    assert arm6.upper[5] == np.inf
    assert_allclose(arm6.damping, [0.5, 0.5, 0.3, 0.1, 0.1, 0.05])
    assert_allclose(arm6.friction, [0.1, 0.1, 0.05, 0.02, 0.02, 0.01])
    assert_allclose(arm6.block.default_params()["arm.b"], arm6.damping)
    # the flange (0.35 kg) is merged into the last body
    assert_allclose(arm6.theta_values()["m"][-1], 0.1879 + 0.35)


# -- Pinocchio as the reference -------------------------------------------
def pinocchio_model(arm, path):
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pin) is the test reference")
    full = pin.buildModelFromUrdf(str(path))
    lock = [full.getJointId(j) for j in list(full.names)[1:] if j not in arm.joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    assert list(model.names)[1:] == list(arm.joint_names)
    return pin, model, model.createData()


def pin_q(model, q):
    """Pinocchio's configuration: (cos, sin) for a continuous joint."""
    out = []
    for joint, qi in zip(list(model.joints)[1:], q, strict=True):
        out += [np.cos(qi), np.sin(qi)] if joint.nq == 2 else [qi]
    return np.array(out)


def rel(got, want):
    return np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-300)


@pytest.mark.parametrize("which", ["arm6", "arm7", "arm7_finger"])
def test_against_pinocchio(which, request):
    arm = request.getfixturevalue(which)
    pin, model, data = pinocchio_model(arm, sample_urdf(which.split("_")[0]))
    Q, Qd, T = states(arm.n_links)
    M, Cqd, g, acc = (
        arm.mass_matrix(Q),
        arm.coriolis_vector(Q, Qd),
        arm.gravity(Q),
        arm.forward_dynamics(Q, Qd, T),
    )
    for k in range(len(Q)):
        qp = pin_q(model, Q[k])
        Mp = pin.crba(model, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        gp = pin.computeGeneralizedGravity(model, data, qp)
        hp = pin.nonLinearEffects(model, data, qp, Qd[k])
        # URDF damping is our viscous friction; Pinocchio's aba does not apply it
        ap = pin.aba(model, data, qp, Qd[k], T[k] - arm.damping * Qd[k])
        # both evaluate the same recursions in double precision
        assert rel(M[k], Mp) < 1e-9
        assert rel(g[k], gp) < 1e-9
        assert rel(Cqd[k], hp - gp) < 1e-9
        assert rel(acc[k], ap) < 1e-9
        tau = pin.rnea(model, data, qp, Qd[k], acc[k]) + arm.damping * Qd[k]
        assert rel(arm.inverse_dynamics(Q[k], Qd[k], acc[k]), tau) < 1e-9
        pin.framesForwardKinematics(model, data, qp)
        tip = data.oMf[model.getFrameId(arm.tip_link)]
        assert_allclose(arm.tip_pose(Q[k])[:3, 3], tip.translation, atol=1e-12)
        assert_allclose(arm.tip_pose(Q[k])[:3, :3], tip.rotation, atol=1e-12)
        J = pin.computeFrameJacobian(
            model, data, qp, model.getFrameId(arm.tip_link), pin.LOCAL_WORLD_ALIGNED
        )
        assert_allclose(arm.tip_jacobian(Q[k]), J, atol=1e-12)


# -- invariants -------------------------------------------------------------
@pytest.mark.parametrize("which", ["arm6", "arm7"])
def test_model_invariants(which, request):
    arm = request.getfixturevalue(which)
    n = arm.n_links
    Q, Qd, T = states(n, seed=1, count=20)
    M = arm.mass_matrix(Q)
    assert_allclose(M, M.transpose(0, 2, 1), atol=0)
    assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
    C = arm.coriolis_matrix(Q, Qd)
    assert_allclose(
        np.einsum("kij,kj->ki", C, Qd), arm.coriolis_vector(Q, Qd), rtol=1e-10, atol=1e-12
    )
    # forward and inverse dynamics are inverse to each other
    acc = arm.forward_dynamics(Q, Qd, T)
    assert_allclose(arm.inverse_dynamics(Q, Qd, acc), T, rtol=1e-10, atol=1e-10)
    # dM/dt - 2C skew-symmetric, dM/dt by central differences along qd
    h = 1e-6
    Mdot = (arm.mass_matrix(Q + h * Qd) - arm.mass_matrix(Q - h * Qd)) / (2 * h)
    S = Mdot - 2 * C
    assert_allclose(S, -S.transpose(0, 2, 1), atol=1e-6 * np.max(np.abs(M)))


def test_continuous_joint_is_periodic_and_unbounded(arm6):
    Q, Qd, T = states(6, count=5)
    shifted = Q.copy()
    shifted[:, 5] += 4 * np.pi
    assert_allclose(arm6.mass_matrix(shifted), arm6.mass_matrix(Q), atol=1e-12)
    assert_allclose(
        arm6.forward_dynamics(shifted, Qd, T),
        arm6.forward_dynamics(Q, Qd, T),
        rtol=1e-9,
        atol=1e-9,
    )
    assert arm6.chain.types[5] == "continuous"


def test_jacobian_linear_rows_are_the_tip_velocity(arm7):
    q = states(7, count=1)[0][0]
    J = arm7.tip_jacobian(q)
    h = 1e-6
    fd = np.column_stack(
        [
            (arm7.tip_pose(q + h * e)[:3, 3] - arm7.tip_pose(q - h * e)[:3, 3]) / (2 * h)
            for e in np.eye(7)
        ]
    )
    assert_allclose(J[:3], fd, atol=1e-8)


def test_fixed_joints_merge_into_their_parent(planar3):
    """Half of link 1's mass on a fixed child at the same place: the same arm."""
    xml = sample_urdf("planar3").read_text()
    split = xml.replace(
        '<link name="link1">',
        '<joint name="extra" type="fixed"><parent link="link1"/><child link="extra"/>'
        '<origin xyz="0.5 0 0" rpy="0 0 1.0"/></joint>'
        '<link name="extra"><inertial><mass value="0.5"/>'
        '<inertia ixx="0.25" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/></inertial></link>'
        '<link name="link1">',
    )
    split = re.sub(
        r'(<link name="link1">\s*<inertial>.*?<mass value=")1.0(".*?ixx=")0.5(" ixy="0" ixz="0" '
        r'iyy=")0.5(" iyz="0" izz=")0.5',
        r"\g<1>0.5\g<2>0.25\g<3>0.25\g<4>0.25",
        split,
        flags=re.S,
    )
    assert split.count('<mass value="0.5"/>') == 2
    arm = urdf_arm(split)
    Q, Qd, T = states(3, count=10)
    assert_allclose(arm.mass_matrix(Q), planar3.mass_matrix(Q), atol=1e-13)
    assert_allclose(arm.gravity(Q), planar3.gravity(Q), atol=1e-13)
    assert_allclose(arm.forward_dynamics(Q, Qd, T), planar3.forward_dynamics(Q, Qd, T), atol=1e-12)


def test_locked_side_branch_adds_its_mass(arm7):
    """The fingers are locked at zero and merged into the last body."""
    fingers = 2 * 0.015
    assert_allclose(arm7.theta_values()["m"][-1], 0.54 + 0.73 + fingers)
    to_finger = urdf_arm(sample_urdf("arm7"), tip_link="left_finger")
    assert to_finger.n_links == 8
    assert to_finger.joint_names[-1] == "left_finger_joint"


# -- through the toolbox ------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("which", ["arm6", "arm7"])
def test_audit_passes(which, request):
    """M SPD, dM/dt - 2C skew, energy conserved without input and damping."""
    result = controlarm.audit_model(request.getfixturevalue(which), n_samples=100, duration=1.0)
    assert result.ok, result.summary()
    assert result.model == "urdf"


def chain_of(n):
    """An n-joint chain with tilted joint frames, axes and inertial frames."""
    xml = '<robot name="chain"><link name="l0"/>'
    for i in range(1, n + 1):
        axis = ["0 0 1", "0 1 0", "1 0 0"][i % 3]
        xml += (
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="0.1 0.02 0.2" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/></joint>'
            f'<link name="l{i}"><inertial><origin xyz="0.05 0.01 0.1" rpy="0.3 0 0"/>'
            '<mass value="1"/><inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" '
            'izz="0.01"/></inertial></link>'
        )
    return xml + "</robot>"


def test_expression_grows_polynomially():
    """The forward dynamics grows like n^2 (CRBA) plus n^3 / 6 (the solve), no faster."""
    sizes = {n: urdf_arm(chain_of(n)).model.forward_dynamics.n_nodes() for n in (5, 10, 20)}
    assert sizes[10] / sizes[5] < 2**2.5
    assert sizes[20] / sizes[10] < 2**2.5


@pytest.mark.slow
def test_pid_loop_simulates_like_input_output_response(arm6):
    import control as ct

    n = arm6.n_links
    ctrl = controlarm.pid([400.0] * n, [100.0] * n, [40.0] * n, arm=arm6)
    loop = controlarm.closed_loop(arm6, ctrl)
    ref = np.linspace(0.1, 0.3, n)
    timepts = np.linspace(0.0, 0.15, 151)  # the step's first 0.15 s, its transient
    fast = controlarm.simulate(loop, timepts, ref, rtol=1e-10, atol=1e-12)
    slow = ct.input_output_response(
        loop,
        timepts,
        np.tile(ref[:, None], (1, len(timepts))),
        solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
    )
    assert fast.output_labels == slow.output_labels
    # both integrate to 1e-10: they agree far inside 1e-5 rad
    assert_allclose(fast.outputs[:n], slow.outputs[:n], atol=1e-6)


@pytest.mark.slow
def test_model_based_controllers_reach_the_reference(arm7):
    n = arm7.n_links
    ref = np.array([0.3, -0.4, 0.2, -1.2, 0.1, 1.5, 0.3])  # inside the joint limits
    assert np.all((arm7.lower < ref) & (ref < arm7.upper))
    timepts = np.linspace(0.0, 3.0, 301)
    ct_ctrl = controlarm.computed_torque(arm7, kp=100, kd=20)
    resp = controlarm.simulate(
        controlarm.closed_loop(arm7, ct_ctrl), timepts, np.concatenate([ref, np.zeros(2 * n)])
    )
    assert_allclose(resp.outputs[:n, -1], ref, atol=1e-4)
    gc = controlarm.gravity_compensation(arm7, controlarm.pd([200.0] * n, [20.0] * n))
    resp = controlarm.simulate(controlarm.closed_loop(arm7, gc), timepts, ref)
    assert_allclose(resp.outputs[:n, -1], ref, atol=1e-3)
    metrics = controlarm.step_metrics(resp)
    assert len(metrics.links) == n


# -- bad URDFs ------------------------------------------------------------------
def chain_xml(joint="revolute", inertial=None, extra=""):
    inertial = (
        inertial
        if inertial is not None
        else (
            '<inertial><mass value="1"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
        )
    )
    return (
        '<robot name="r"><link name="base"/>'
        f'<joint name="j1" type="{joint}"><parent link="base"/><child link="l1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" velocity="1"/></joint>'
        f'<link name="l1">{inertial}</link>{extra}</robot>'
    )


@pytest.mark.parametrize(
    ("xml", "match"),
    [
        ("this is not < xml", "not valid XML"),
        ("<robot name='r'><link name='a'></robot>", "not valid XML"),
        ("<model/>", "root element must be <robot>"),
        (chain_xml(inertial=""), "link 'l1'.*has no mass"),
        (chain_xml(inertial='<inertial><mass value="0"/></inertial>'), "link 'l1'.*has no mass"),
        (
            chain_xml(
                inertial='<inertial><mass value="-1"/>'
                '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
            ),
            "link 'l1': mass must be non-negative",
        ),
        (
            chain_xml(
                inertial='<inertial><mass value="1"/>'
                '<inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
            ),
            "link 'l1': the inertia tensor is not positive definite",
        ),
        (chain_xml(joint="hinge"), "joint 'j1' has unknown type 'hinge'"),
        (chain_xml(joint="floating"), "joint 'j1': type 'floating' is not supported"),
        (
            chain_xml(
                extra='<joint name="j2" type="fixed"><parent link="base"/>'
                '<child link="l1"/></joint>'
            ),
            "link 'l1' is the child of two joints, 'j1' and 'j2'",
        ),
        (
            chain_xml(
                extra='<link name="a"/><link name="b"/>'
                '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
                '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>'
            ),
            r"the joints \['ab', 'ba'\] form a loop",
        ),
        (
            chain_xml(
                extra='<joint name="j2" type="revolute"><parent link="l1"/>'
                '<child link="ghost"/></joint>'
            ),
            "joint 'j2': its child link 'ghost' is not defined",
        ),
    ],
)
def test_bad_urdf_is_named(xml, match):
    with pytest.raises(UrdfError, match=match):
        urdf_arm(xml)


def test_branch_without_tip_is_named():
    with pytest.raises(
        UrdfError,
        match=r"branches at link 'hand' into joints "
        r"\['left_finger_joint', 'right_finger_joint'\]; give tip_link=",
    ):
        urdf_arm(sample_urdf("arm7"))


def test_a_file_that_is_not_xml(tmp_path):
    path = tmp_path / "robot.urdf"
    path.write_text("solid cube\nendsolid\n")
    with pytest.raises(UrdfError, match=f"{re.escape(str(path))} is not valid XML"):
        urdf_arm(path)


def test_bad_arguments():
    with pytest.raises(FileNotFoundError, match=r"no_such\.urdf"):
        urdf_arm("no_such.urdf")
    with pytest.raises(UrdfError, match="tip_link 'nowhere' is not a link"):
        urdf_arm(sample_urdf("arm6"), tip_link="nowhere")
    with pytest.raises(ValueError, match="gravity must be 3 numbers"):
        urdf_arm(sample_urdf("planar3"), gravity=9.81)
    with pytest.raises(ValueError, match="payload must be finite and non-negative"):
        urdf_arm(sample_urdf("planar3"), payload=-1)
    with pytest.raises(ValueError, match=r"no sample URDF 'arm8'.*did you mean"):
        sample_urdf("arm8")
    with pytest.raises(ValueError, match=r"parameter 'arm\.m'.*must be positive"):
        urdf_arm(sample_urdf("planar3")).block.param_vector({"arm.m": [1, -1, 1]})


@pytest.mark.slow
def test_batch_over_payloads_matches_the_planar_arm(planar3):
    """Monte Carlo over a block parameter: the URDF arm's payload is the planar arm's."""
    payloads = [0.0, 0.5, 1.0]
    timepts = np.linspace(0.0, 1.0, 101)

    def loop(arm):
        return controlarm.closed_loop(arm, controlarm.pid(100.0, 20.0, 20.0, n=3))

    tol = {"rtol": 1e-10, "atol": 1e-12}
    batch = controlarm.simulate_batch(
        loop(planar3),
        timepts,
        0.5,
        params=[{"arm.payload": p} for p in payloads],
        workers=1,
        **tol,
    )
    for p, resp in zip(payloads, batch, strict=True):
        ref = controlarm.simulate(
            loop(controlarm.planar_arm(ArmParams.paper().replace(payload=p))), timepts, 0.5, **tol
        )
        # two CVODES runs at 1e-10: they agree far inside 1e-6
        assert_allclose(resp.outputs, ref.outputs, rtol=1e-7, atol=1e-7)


def test_composes_with_interconnect_and_fuzzy_pd(planar3):
    import control as ct

    ctrl = controlarm.fuzzy_pd(20.0, 5.0, ku=[120.0, 60.0, 20.0])
    loop = ct.interconnect(
        [planar3, ctrl],
        inplist=ctrl.input_labels[:3],
        outlist=planar3.output_labels,
        outputs=planar3.output_labels,
        name="loop",
    )
    resp = controlarm.simulate(loop, np.linspace(0.0, 0.5, 51), 0.2)
    assert resp.output_labels == planar3.output_labels
    assert np.all(np.isfinite(resp.outputs))


def test_meshes_are_neither_needed_nor_loaded():
    visual = (
        '<visual><geometry><mesh filename="package://nowhere/meshes/link.stl"/></geometry>'
        '</visual><collision><geometry><mesh filename="/no/such/file.dae"/></geometry>'
        "</collision>"
    )
    xml = chain_xml(
        inertial='<inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>' + visual
    )
    arm = urdf_arm(xml, gravity=(0, 0, 0))
    assert arm.joint_names == ("j1",)
    assert_allclose(arm.mass_matrix([0.3]), [[1.0]])
