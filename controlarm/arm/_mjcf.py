"""Reading a fixed-base serial chain from a MuJoCo model (MJCF).

The file is compiled by MuJoCo itself (``mujoco.MjModel.from_xml_path``), so
includes, defaults, ``fromto`` geometry, inertia from geoms and every other
compiler setting mean what MuJoCo means; the chain is then read from the
compiled model's arrays into the same :class:`~controlarm.arm.SerialChain`
that :func:`~controlarm.urdf_arm` builds from URDF. Hinge joints are
revolute, slide joints prismatic; a body without a joint is merged into its
parent, as the URDF reader merges fixed joints. With a tip body given, the
side branches hanging off the chain are locked at ``q = 0`` (clipped into
their range) and merged, and whatever hangs off the fixed base (a floor, a
free object) is left out.

The chain's frame of a moving body is its joint's frame: the MuJoCo body
frame moved to the joint's anchor, turned by the joint's ``ref`` so that the
chain's ``q`` is MuJoCo's ``qpos``.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._typing import PerLink
from ._chain import LinkInertia, SerialChain
from ._motor import joint_values
from ._spatial import Joint
from ._urdf import UrdfError
from ._urdf_arm import UrdfArm, checked_gravity, checked_options

__all__ = ["MjcfError", "mjcf_arm", "read_mjcf"]

# mjtJoint values (part of MuJoCo's model format); the other enums are read from mujoco
_FREE, _BALL, _SLIDE, _HINGE = 0, 1, 2, 3
_KIND = {_FREE: "free", _BALL: "ball", _SLIDE: "slide", _HINGE: "hinge"}


class MjcfError(UrdfError):
    """A MuJoCo model that is not a serial chain controlarm can model; names the body or joint."""


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError:
        raise ImportError("mjcf_arm needs mujoco: pip install 'controlarm[mjcf]'") from None
    return mujoco


def _compile(source: Any) -> tuple[Any, str]:
    """The compiled ``MjModel`` and a label for messages."""
    if hasattr(source, "body_parentid"):  # already an MjModel
        return source, "the MjModel"
    mujoco = _mujoco()
    if isinstance(source, bytes):
        source = source.decode()
    if isinstance(source, str) and "<" in source:  # markup, not a file name
        label, compile_ = "the MJCF text", mujoco.MjModel.from_xml_string
    elif isinstance(source, str | os.PathLike):
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"MJCF file not found: {str(path)!r}")
        label, compile_, source = str(path), mujoco.MjModel.from_xml_path, str(path)
    else:
        raise TypeError(
            "path_or_xml must be a path, the MJCF's XML text or a mujoco.MjModel, "
            f"got {type(source).__name__}"
        )
    try:
        return compile_(source), label
    except ValueError as exc:  # MuJoCo's parser and compiler errors
        raise MjcfError(f"{label}: MuJoCo could not compile it: {str(exc).strip()}") from None


def _rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _motion(kind: int, axis: np.ndarray, q: float) -> np.ndarray:
    """Pose of a joint's moved frame in its frame at ``q``: a turn or a shift along ``axis``."""
    if kind == _SLIDE:
        return _pose(p=axis * q)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return _pose(np.eye(3) + math.sin(q) * K + (1 - math.cos(q)) * K @ K)


class _Model:
    """The compiled model's tree, with names for messages."""

    def __init__(self, m: Any):
        mujoco = _mujoco()
        self.m = m
        self.nbody = int(m.nbody)
        self.children: list[list[int]] = [[] for _ in range(self.nbody)]
        for b in range(1, self.nbody):
            self.children[int(m.body_parentid[b])].append(b)

        def name(obj: Any, i: int, prefix: str) -> str:
            return mujoco.mj_id2name(m, obj, i) or f"{prefix}{i}"

        self.body = [name(mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in range(self.nbody)]
        self.joint = [name(mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in range(m.njnt)]
        self.name_of_model = m.names.split(b"\0", 1)[0].decode() or "mjcf"
        self.joint_transmissions = {
            int(mujoco.mjtTrn.mjTRN_JOINT),
            int(mujoco.mjtTrn.mjTRN_JOINTINPARENT),
        }
        self.gain_fixed = int(mujoco.mjtGain.mjGAIN_FIXED)
        self.bias_none = int(mujoco.mjtBias.mjBIAS_NONE)
        self.gravity_disabled = bool(m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY))

    def joints(self, b: int) -> list[int]:
        adr, num = int(self.m.body_jntadr[b]), int(self.m.body_jntnum[b])
        return list(range(adr, adr + num))

    def check_joints(self, b: int) -> None:
        """Refuse a free or ball joint on body ``b``, naming both."""
        for j in self.joints(b):
            kind = int(self.m.jnt_type[j])
            if kind in (_FREE, _BALL):
                raise MjcfError(
                    f"body {self.body[b]!r} has a {_KIND[kind]} joint {self.joint[j]!r}: "
                    "controlarm models fixed-base serial chains of hinge and slide joints"
                )

    def moving_below(self, b: int) -> bool:
        return any(self.m.body_jntnum[c] > 0 or self.moving_below(c) for c in self.children[b])

    def placement(self, b: int) -> np.ndarray:
        """Pose of body ``b`` in its parent with its joints at their ``ref`` (``qpos0``)."""
        return _pose(_rotation(self.m.body_quat[b]), self.m.body_pos[b])

    def anchor(self, j: int) -> np.ndarray:
        return _pose(p=np.asarray(self.m.jnt_pos[j], float))

    def ref(self, j: int) -> float:
        """The joint's ``qpos0``: its value in the model as written (``ref``)."""
        return float(self.m.qpos0[self.m.jnt_qposadr[j]])

    def axis(self, j: int) -> np.ndarray:
        axis = np.asarray(self.m.jnt_axis[j], float)
        return axis / np.linalg.norm(axis)

    def locked(self, b: int) -> np.ndarray:
        """Pose of body ``b`` in its parent with each joint held at 0, clipped into its range."""
        T = self.placement(b)
        for j in self.joints(b):
            q = 0.0
            if self.m.jnt_limited[j]:
                q = min(max(0.0, float(self.m.jnt_range[j, 0])), float(self.m.jnt_range[j, 1]))
            move = _motion(int(self.m.jnt_type[j]), self.axis(j), q - self.ref(j))
            T = T @ self.anchor(j) @ move @ np.linalg.inv(self.anchor(j))
        return T

    def inertia(self, b: int) -> LinkInertia:
        """Body ``b``'s own inertia in its frame."""
        mass = float(self.m.body_mass[b])
        if mass == 0:
            return LinkInertia.zero()
        R = _rotation(self.m.body_iquat[b])
        Ic = R @ np.diag(np.asarray(self.m.body_inertia[b], float)) @ R.T
        return LinkInertia(mass, np.asarray(self.m.body_ipos[b], float).copy(), Ic)

    def effort(self, j: int) -> float:
        """Largest generalized force the actuators can put on joint ``j`` (``inf`` unbounded)."""
        m = self.m
        total, found = 0.0, False
        for a in range(m.nu):
            if int(m.actuator_trntype[a]) not in self.joint_transmissions:
                continue
            if int(m.actuator_trnid[a, 0]) != j:
                continue
            found = True
            bound = math.inf  # on the actuator's scalar force
            if m.actuator_forcelimited[a]:
                bound = float(np.max(np.abs(m.actuator_forcerange[a])))
            motor = (
                int(m.actuator_gaintype[a]) == self.gain_fixed
                and int(m.actuator_biastype[a]) == self.bias_none
            )
            if motor and m.actuator_ctrllimited[a]:  # force = gain * ctrl
                ctrl = float(np.max(np.abs(m.actuator_ctrlrange[a])))
                bound = min(bound, abs(float(m.actuator_gainprm[a, 0])) * ctrl)
            total += abs(float(m.actuator_gear[a, 0])) * bound
        limit = total if found else math.inf
        if m.jnt_actfrclimited[j]:
            limit = min(limit, float(np.max(np.abs(m.jnt_actfrcrange[j]))))
        return limit


def _not_modelled(
    tree: _Model, bodies: list[int], joints: list[int], armature: bool = False
) -> list[str]:
    """What MuJoCo would apply on the chain that the arm does not model, by name."""
    m = tree.m
    dofs = [int(m.jnt_dofadr[j]) for j in joints]

    def on_joints(values: Any, by_dof: bool = True) -> list[str]:
        return [
            tree.joint[j]
            for j, d in zip(joints, dofs, strict=True)
            if np.any(values[d if by_dof else j])
        ]

    actuated = [
        a
        for a in range(m.nu)
        if int(m.actuator_trntype[a]) in tree.joint_transmissions
        and int(m.actuator_trnid[a, 0]) in joints
    ]
    checks = [
        ("armature", [] if armature else on_joints(m.dof_armature)),
        ("stiffness", on_joints(m.jnt_stiffness, by_dof=False)),
        ("gravcomp", [tree.body[b] for b in bodies if m.body_gravcomp[b]]),
    ]
    for field, what in (
        ("dof_dampingpoly", "polynomial damping"),  # the fields of newer MuJoCo versions
        ("jnt_stiffnesspoly", "polynomial stiffness"),
        ("actuator_armature", "actuator armature"),
        ("actuator_damping", "actuator damping"),
    ):
        values = getattr(m, field, None)
        if values is None:
            continue
        if field.startswith("actuator_"):
            where = [
                tree.joint[int(m.actuator_trnid[a, 0])] for a in actuated if np.any(values[a])
            ]
        else:
            where = on_joints(values, by_dof=field.startswith("dof_"))
        checks.append((what, where))
    notes = [f"{what} on {where}" for what, where in checks if where]
    if m.neq:
        notes.append(f"the model's {m.neq} equality constraints")
    return notes


def _path(tree: _Model, label: str, tip_link: str | None) -> tuple[list[int], str]:
    """The bodies from the world to the tip (the world not included), and the tip's name.

    Without ``tip_link`` every joint of the model is checked, and the chain is
    followed down while it does not branch into two moving sub-chains (which
    is refused); it ends where several fixed bodies hang off a body, or at a
    leaf.
    """
    m = tree.m
    if tip_link is not None:
        if not isinstance(tip_link, str):
            raise TypeError(f"tip_link must be a body name (str), got {type(tip_link).__name__}")
        if tip_link not in tree.body:
            raise MjcfError(f"tip_link {tip_link!r} is not a body of {label}")
        b = tree.body.index(tip_link)
        path = []
        while b != 0:
            path.append(b)
            b = int(m.body_parentid[b])
        path.reverse()
        return path, tip_link
    for b in range(1, tree.nbody):
        tree.check_joints(b)
    path, b = [], 0
    while tree.children[b]:
        moving = [c for c in tree.children[b] if m.body_jntnum[c] > 0 or tree.moving_below(c)]
        if len(moving) > 1:
            raise MjcfError(
                f"the chain branches at body {tree.body[b]!r} into bodies "
                f"{[tree.body[c] for c in moving]}; give tip_link= to choose one branch"
            )
        if not moving and len(tree.children[b]) > 1:
            break  # several fixed bodies: the tip is this body
        b = moving[0] if moving else tree.children[b][0]
        path.append(b)
    return path, tree.body[b]


def _subtree(
    tree: _Model, on_path: set[int], b: int, T: np.ndarray, bodies: list[int]
) -> LinkInertia:
    """Inertia of body ``b`` and what hangs off it off the path, locked, seen from ``T``;
    appends every body merged to ``bodies``."""
    bodies.append(b)
    total = tree.inertia(b).moved(T)
    for c in tree.children[b]:
        if c not in on_path:
            tree.check_joints(c)
            total = total + _subtree(tree, on_path, c, T @ tree.locked(c), bodies)
    return total


def _joint_row(tree: _Model, j: int) -> tuple[str, float, float, float, float, float]:
    """Joint ``j``'s URDF-style type, lower and upper limits, effort limit, damping, friction."""
    m = tree.m
    prismatic = int(m.jnt_type[j]) == _SLIDE
    limited = bool(m.jnt_limited[j])
    return (
        "prismatic" if prismatic else "revolute" if limited else "continuous",
        float(m.jnt_range[j, 0]) if limited else -math.inf,
        float(m.jnt_range[j, 1]) if limited else math.inf,
        tree.effort(j),
        float(m.dof_damping[m.jnt_dofadr[j]]),
        float(m.dof_frictionloss[m.jnt_dofadr[j]]),
    )


@dataclass(frozen=True)
class _Walk:
    """The moving joints of a path, with their kinematics, bodies and limits."""

    names: list[str]  # of the joints, in chain order
    links: list[str]  # the body each one moves
    kin: list[Joint]
    bodies: list[LinkInertia]  # one per joint; empty when there is none
    rows: list[tuple[str, float, float, float, float, float]]  # from _joint_row
    moved: list[int]  # every body that moves with the chain
    tip_offset: np.ndarray


def _walk(tree: _Model, path: list[int]) -> _Walk:
    """Walk the path from the world: a body without a joint merges into the body
    before it; each joint starts a body in its frame (at its anchor, turned back
    by ``ref``), with the side branches hanging off it locked."""
    m = tree.m
    on_path = set(path)
    names, links, kin, inertias, rows = [], [], [], [], []
    moved: list[int] = []
    T = np.eye(4)  # pose of the current MuJoCo body in the current chain body's frame
    body: LinkInertia | None = None
    for b in path:
        tree.check_joints(b)
        jnts = tree.joints(b)
        if len(jnts) > 1:
            raise MjcfError(
                f"body {tree.body[b]!r} on the chain has {len(jnts)} joints "
                f"{[tree.joint[j] for j in jnts]}: a serial chain needs one joint per body"
            )
        if not jnts:
            T = T @ tree.placement(b)
            if body is not None:
                body = body + _subtree(tree, on_path, b, T, moved)
            continue
        (j,) = jnts
        if body is not None:
            inertias.append(body)
        kind, axis = int(m.jnt_type[j]), tree.axis(j)
        # the joint's frame: at its anchor, turned back by ref so that q is qpos
        To = T @ tree.placement(b) @ tree.anchor(j) @ _motion(kind, axis, -tree.ref(j))
        kin.append(
            Joint(
                "prismatic" if kind == _SLIDE else "revolute",
                axis,
                To[:3, :3].copy(),
                To[:3, 3].copy(),
            )
        )
        names.append(tree.joint[j])
        links.append(tree.body[b])
        rows.append(_joint_row(tree, j))
        T = np.linalg.inv(tree.anchor(j))
        body = _subtree(tree, on_path, b, T, moved)
    bodies = [*inertias, body] if body is not None else []
    return _Walk(names, links, kin, bodies, rows, moved, T)


def read_mjcf(source: Any, *, tip_link: str | None = None) -> tuple[SerialChain, np.ndarray]:
    """Read the serial chain from the world to ``tip_link`` of a MuJoCo model.

    Returns the chain and MuJoCo's gravity vector (zero when the model
    disables gravity). Warns, naming the joints, when the chain has armature,
    joint stiffness or gravity compensation, which the arm does not model.

    Raises
    ------
    MjcfError
        On a model MuJoCo cannot compile, a free or ball joint, a body with
        several joints on the chain, a tree that branches into two moving
        sub-chains without ``tip_link``, an unknown ``tip_link`` or a moving
        body without mass; the message names the body or joint.
    """
    chain, gravity, _ = _read(source, tip_link, armature=False)
    return chain, gravity


def _read(
    source: Any, tip_link: str | None, *, armature: bool
) -> tuple[SerialChain, np.ndarray, np.ndarray]:
    """:func:`read_mjcf`, and the chain's joints' ``armature`` (modelled with ``armature``:
    no warning for it)."""
    m, label = _compile(source)
    tree = _Model(m)
    path, tip_link = _path(tree, label, tip_link)
    walk = _walk(tree, path)
    if not walk.bodies:
        raise MjcfError(f"no hinge or slide joint between the world and body {tip_link!r}")
    for joint_name, link_name, inertia in zip(walk.names, walk.links, walk.bodies, strict=True):
        if not inertia.mass > 0:
            raise MjcfError(
                f"body {link_name!r}, moved by joint {joint_name!r}, has no mass "
                "(with the bodies merged into it)"
            )
    joint_ids = [tree.joint.index(n) for n in walk.names]
    notes = _not_modelled(tree, walk.moved, joint_ids, armature)
    if notes:
        warnings.warn(
            f"{label}: not modelled by the arm, so its dynamics differ from MuJoCo's: "
            + "; ".join(notes),
            UserWarning,
            stacklevel=3,
        )
    types, lower, upper, effort, damping, friction = zip(*walk.rows, strict=True)
    chain = SerialChain(
        name=tree.name_of_model,
        base_link=tree.body[0],
        tip_link=tip_link,
        joint_names=tuple(walk.names),
        link_names=tuple(walk.links),
        types=tuple(types),
        joints=tuple(walk.kin),
        bodies=tuple(walk.bodies),
        tip_offset=walk.tip_offset,
        lower=np.array(lower),
        upper=np.array(upper),
        velocity=np.full(len(walk.names), math.inf),
        effort=np.array(effort),
        damping=np.array(damping),
        friction=np.array(friction),
    )
    gravity = np.zeros(3) if tree.gravity_disabled else np.array(m.opt.gravity, dtype=float)
    arm = np.array([float(m.dof_armature[m.jnt_dofadr[j]]) for j in joint_ids])
    return chain, gravity, arm


def mjcf_arm(
    path_or_xml: str | os.PathLike | bytes | Any,
    *,
    name: str = "arm",
    tip_link: str | None = None,
    gravity: Sequence[float] | None = None,
    payload: float = 0.0,
    rotor_inertia: PerLink | str = 0.0,
    gear_ratio: PerLink = 1.0,
    torque_constant: PerLink | None = None,
    motor_max_torque: PerLink = math.inf,
    motor_max_speed: PerLink = math.inf,
    q_min: PerLink | None = None,
    q_max: PerLink | None = None,
) -> UrdfArm:
    """Create a fixed-base serial arm from a MuJoCo model as a ``NonlinearIOSystem``.

    MuJoCo compiles the file (so includes, ``<default>`` classes, ``fromto``
    geometry and inertia from geoms mean what they mean in MuJoCo), and the
    chain is read from the compiled model: hinge joints are revolute, slide
    joints prismatic, bodies without a joint are merged into their parent.
    The arm is the same :class:`~controlarm.UrdfArm` that :func:`urdf_arm`
    returns, with ``M(q) qdd + C(q, qd) qd + g(q) + B qd = tau``, ``B`` from
    the joints' ``damping``; ``q`` is MuJoCo's ``qpos``.

    Parameters
    ----------
    path_or_xml : str, path, bytes or mujoco.MjModel
        An MJCF file (or any file MuJoCo compiles, a URDF too), its XML text,
        or a compiled model.
    name : str
        System name; its parameters are keyed ``"<name>.m"``, ``"<name>.c"``,
        ``"<name>.I"``, ``"<name>.b"``, ``"<name>.payload"``, ``"<name>.g"``.
    tip_link : str, optional
        The body at the end of the chain; needed when the tree branches into
        several moving sub-chains (the branches off the chain are then locked
        at ``q = 0``, clipped into their range, and merged; bodies off the
        fixed base, such as free objects of a scene, are left out). Default:
        the end of the only chain, through bodies without joints.
    gravity : sequence of 3 floats, optional
        Gravity vector in the world frame, m/s^2; default the model's
        ``<option gravity>`` (zero when the model disables gravity).
    payload : float
        Point mass at the tip body's origin, kg (>= 0).
    rotor_inertia : "mjcf", float or sequence of float
        Rotor inertia ``J_m`` per joint, kg m^2 motor side (>= 0; default 0).
        ``"mjcf"``: from the joints' ``armature``, which is the reflected
        inertia ``N^2 J_m``: ``J_m = armature / gear_ratio^2``, so that the
        mass matrix gains exactly ``diag(armature)`` (and no warning for it).
    gear_ratio, torque_constant, motor_max_torque, motor_max_speed : optional
        As :func:`~controlarm.urdf_arm` takes them (:mod:`controlarm.arm._motor`).
    q_min, q_max : float or sequence of float, optional
        Position limits overriding the joints' ``range``.

    Returns
    -------
    UrdfArm
        Inputs ``tau[i]``; outputs ``q[i]`` then ``qd[i]``; states ``q[i]``
        then ``qd[i]``; ``i`` from 0 in chain order (``joint_names``, the
        MJCF joint names). Joint ranges give ``lower``/``upper``; actuators on
        a joint give ``effort_limit`` (``gear`` times ``forcerange``, or times
        ``ctrlrange`` and the gain for a motor, capped by the joint's
        ``actuatorfrcrange``); ``frictionloss`` is kept as ``friction``, not
        modelled; MJCF has no velocity limit (``inf``).

    Raises
    ------
    MjcfError
        (a :class:`~controlarm.arm.UrdfError`) for a model MuJoCo cannot
        compile or that is not a fixed-base serial chain of hinge and slide
        joints (a free or ball joint, two joints on one body of the chain, a
        branch without ``tip_link``), naming the body or joint.
    FileNotFoundError
        When the file does not exist.
    ImportError
        Without the ``mujoco`` package (``pip install 'controlarm[mjcf]'``).

    Warns
    -----
    UserWarning
        When the chain has armature (unless ``rotor_inertia="mjcf"``), joint
        stiffness or gravity compensation: MuJoCo applies them, the arm does
        not model them.

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.mjcf_arm('''
    ... <mujoco model="pendulum">
    ...   <worldbody>
    ...     <body name="link">
    ...       <joint name="hinge" axis="0 1 0" damping="0.1"/>
    ...       <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
    ...     </body>
    ...   </worldbody>
    ... </mujoco>''')
    >>> arm.joint_names, arm.damping
    (('hinge',), array([0.1]))
    >>> arm.gravity([0.5]).round(4)
    array([1.1758])
    """
    payload = checked_options(name, payload)
    gvec = None if gravity is None else checked_gravity(gravity)  # None: the model's
    from_mjcf = isinstance(rotor_inertia, str)
    if from_mjcf and rotor_inertia != "mjcf":
        raise ValueError(
            f"rotor_inertia must be 'mjcf' or numbers (one per joint), got {rotor_inertia!r}"
        )
    chain, model_gravity, armature = _read(path_or_xml, tip_link, armature=from_mjcf)
    if from_mjcf:  # armature = N^2 J_m (the gear ratio checked first)
        rotor_inertia = armature / joint_values(chain, gear_ratio=gear_ratio)[1]["gear_ratio"] ** 2
    motor, joints = joint_values(
        chain,
        rotor_inertia=rotor_inertia,
        gear_ratio=gear_ratio,
        torque_constant=torque_constant,
        motor_max_torque=motor_max_torque,
        motor_max_speed=motor_max_speed,
        q_min=q_min,
        q_max=q_max,
    )
    friction = {"b": chain.damping} | motor
    gvec = model_gravity if gvec is None else gvec
    return UrdfArm(chain, gvec, payload, name, friction=friction, joints=joints)
