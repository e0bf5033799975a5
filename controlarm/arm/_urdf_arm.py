"""A serial arm read from URDF as a python-control ``NonlinearIOSystem``.

The dynamics are Featherstone's recursions in CasADi (:mod:`._spatial`)
over the chain that :func:`~._urdf.read_urdf` reads, with the physical
parameters as symbols: the block's parameters ``m`` (mass of each moving
body, fixed children merged), ``c`` (its centre of mass, 3 per body, in the
body frame), ``I`` (its inertia about the centre of mass, 6 per body:
``ixx, ixy, ixz, iyy, iyz, izz``), ``b`` (viscous joint damping), ``payload``
(a point mass at the tip) and ``g`` (the gravity vector in the base frame);
for an arm with dry friction then ``coulomb``, ``static``,
``stribeck_velocity`` and ``smoothing_velocity`` (:mod:`._friction`); for an
arm with rotor inertia or a motor limit then ``rotor_inertia`` and
``gear_ratio``, and with a motor limit ``motor_max_torque`` and
``motor_max_speed`` (:mod:`._motor`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np

from .._typing import ArrayLike, PerLink
from .._validation import as_per_link, did_you_mean
from ..blocks import SymbolicBlock
from ._chain import SerialChain
from ._friction import (
    DEFAULT_SMOOTHING_VELOCITY,
    DEFAULT_STRIBECK_VELOCITY,
    DRY_BOUNDS,
    DRY_DOCS,
    DRY_KEYS,
    check_dry,
    dry_friction,
    dry_symbols,
)
from ._model import ArmModel, finish_model
from ._motor import (
    INERTIA_KEYS,
    LIMIT_KEYS,
    MOTOR_BOUNDS,
    MOTOR_DOCS,
    joint_values,
    motor_level,
    motor_symbols,
    reflected_inertia,
)
from ._rigid import RigidArm
from ._spatial import Body, Inertia, add_inertia, crba, forward_kinematics, point_mass, rnea
from ._system import arm_block
from ._urdf import UrdfError, read_transmissions, read_urdf

__all__ = [
    "UrdfArm",
    "UrdfError",
    "friction_values",
    "sample_urdf",
    "urdf_arm",
    "urdf_model",
]

SAMPLES = ("planar3", "arm6", "arm7")


def sample_urdf(name: str) -> Path:
    """Path of a URDF shipped with controlarm.

    ``"planar3"`` is the paper's arm (reproduces :func:`~controlarm.planar_arm`),
    ``"arm6"`` a 6-joint arm (UR5-like geometry), ``"arm7"`` a 7-joint arm
    (Panda-like geometry) with a two-finger hand, read with ``tip_link="hand"``.

    Examples
    --------
    >>> from controlarm.arm import sample_urdf
    >>> sample_urdf("arm6").name
    'arm6.urdf'
    """
    if name not in SAMPLES:
        raise ValueError(
            f"no sample URDF {name!r}; choose one of {SAMPLES}{did_you_mean(name, SAMPLES)}"
        )
    return Path(str(resources.files("controlarm"))) / "data" / "urdf" / f"{name}.urdf"


_PARAM_DOCS = {
    "m": "mass of each moving body (fixed children merged), kg",
    "c": "centre of mass of each body in its frame (x, y, z per body), m",
    "I": "inertia of each body about its centre of mass (ixx, ixy, ixz, iyy, iyz, izz), kg m^2",
    "b": "viscous joint damping, N m s/rad (N s/m for prismatic joints)",
    "payload": "point mass at the tip, kg",
    "g": "gravity vector in the base frame, m/s^2",
    **DRY_DOCS,
    **MOTOR_DOCS,
}
_SYM = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def theta_symbols(n: int, dry: bool = False, motor: int = 0) -> dict[str, ca.SX]:
    """Symbols of a URDF arm's physical parameters (see the module docstring)."""
    theta = {
        "m": ca.SX.sym("m", n),
        "c": ca.SX.sym("c", 3 * n),
        "I": ca.SX.sym("I", 6 * n),
        "b": ca.SX.sym("b", n),
        "payload": ca.SX.sym("payload", 1),
        "g": ca.SX.sym("g", 3),
    }
    theta = theta | dry_symbols(n) if dry else theta
    return theta | motor_symbols(n, motor)


def theta_values(
    chain: SerialChain,
    gravity: ArrayLike,
    payload: float,
    friction: dict[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """The chain's numbers keyed as :func:`theta_symbols`; ``friction``: ``b`` (default
    the chain's damping) and, for dry friction, the :data:`~._friction.DRY_KEYS`."""
    friction = dict(friction or {})
    values = {
        "m": np.array([b.mass for b in chain.bodies]),
        "c": np.concatenate([b.com for b in chain.bodies]),
        "I": np.concatenate([[b.inertia[i, j] for i, j in _SYM] for b in chain.bodies]),
        "b": np.array(friction.pop("b", chain.damping), dtype=float),
        "payload": np.array([float(payload)]),
        "g": np.array(gravity, dtype=float),
    }
    keys = (*DRY_KEYS, *INERTIA_KEYS, *LIMIT_KEYS)  # friction may carry the motor's too
    return values | {k: np.array(friction[k], dtype=float) for k in keys if k in friction}


def _inertias(chain: SerialChain, theta: dict[str, ca.SX]) -> list[Inertia]:
    n = chain.n
    out = []
    for i in range(n):
        v = theta["I"][6 * i : 6 * i + 6]
        Ic = ca.vertcat(
            ca.horzcat(v[0], v[1], v[2]),
            ca.horzcat(v[1], v[3], v[4]),
            ca.horzcat(v[2], v[4], v[5]),
        )
        out.append(Body(theta["m"][i], theta["c"][3 * i : 3 * i + 3], Ic).spatial())
    tip = ca.DM(chain.tip_offset[:3, 3])
    out[-1] = add_inertia(out[-1], point_mass(theta["payload"], tip))
    return out


def _christoffel(M: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """``C`` with ``C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i``."""
    n = q.numel()
    J = ca.jacobian(ca.vec(M), q)  # row k + n j holds dM_kj / dq
    C = ca.SX(n, n)
    for k in range(n):
        for j in range(n):
            c = ca.SX(0)
            for i in range(n):
                c = c + 0.5 * (J[k + n * j, i] + J[k + n * i, j] - J[i + n * j, k]) * qd[i]
            C[k, j] = c
    return C


def urdf_model(
    chain: SerialChain, dry: bool = False, motor: int = 0
) -> tuple[ArmModel, ca.Function]:
    """The symbolic model of a chain, and its tip pose ``(q, theta) -> T`` (4 x 4).

    Returns an :class:`ArmModel` of kind ``"urdf"`` whose ``joint_positions``
    are the origins of the moving joints and the tip, in the base frame
    (3 x (n + 1)), and whose ``tip_jacobian`` is the geometric Jacobian of the
    tip in the base frame, linear velocity rows first (6 x n). With ``dry``
    the joints have the smooth dry friction of :mod:`._friction` (and its
    parameters); without it the model is the viscous one. With ``motor``
    (:func:`~._motor.motor_level` 1 or 2) the motor parameters and the rotors'
    reflected inertia: ``M = crba + diag(N^2 J_m)``, ``N^2 J_m qdd`` in the
    inverse dynamics and ``1/2 N^2 J_m qd^2`` in the energy.
    """
    n = chain.n
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    theta = theta_symbols(n, dry, motor)
    th = ca.vertcat(*theta.values())
    inertias = _inertias(chain, theta)
    joints = chain.joints
    zero = ca.SX.zeros(n)
    M = M_links = crba(joints, inertias, q)
    if motor:  # the rotors' reflected inertia: a constant diagonal, no bias terms
        M = M_links + reflected_inertia(theta)
    Cqd = rnea(joints, inertias, q, qd, zero, None)
    g = rnea(joints, inertias, q, zero, zero, theta["g"])
    h = rnea(joints, inertias, q, qd, zero, theta["g"])
    poses = forward_kinematics(joints, q)
    Rt = chain.tip_offset[:3, :3]
    tip_R = poses[-1][0] @ ca.DM(Rt)
    tip_p = poses[-1][1] + poses[-1][0] @ ca.DM(chain.tip_offset[:3, 3])
    potential = -theta["payload"] * ca.dot(theta["g"], tip_p)
    for i, (R, p) in enumerate(poses):
        potential = potential - theta["m"][i] * ca.dot(
            theta["g"], p + R @ theta["c"][3 * i : 3 * i + 3]
        )
    energy = 0.5 * ca.dot(qd, M @ qd) + potential
    positions = ca.horzcat(*[p for _, p in poses], tip_p)
    # geometric Jacobian: d tip / dq, and the angular velocity per joint rate
    ang = []
    for i, joint in enumerate(joints):
        R = poses[i][0]
        ang.append(R @ ca.DM(joint.axis) if joint.kind == "revolute" else ca.SX.zeros(3))
    jac = ca.vertcat(ca.jacobian(tip_p, q), ca.horzcat(*ang))
    C = _christoffel(M_links, q, qd)
    # dry friction rides in the bias and the inverse dynamics, beside finish_model's b qd
    tau_dry = dry_friction(qd, theta) if dry else ca.SX.zeros(n)
    rotor = reflected_inertia(theta) if motor else None

    def inverse(qdd: ca.SX) -> ca.SX:
        tau = rnea(joints, inertias, q, qd, qdd, theta["g"])
        tau = tau + tau_dry if dry else tau
        return tau if rotor is None else tau + rotor @ qdd

    model = finish_model(
        n=n,
        kind="urdf",
        q=q,
        qd=qd,
        theta=theta,
        M=M,
        Cqd=Cqd,
        g=g,
        C=C,
        energy=energy,
        positions=positions,
        spd=True,
        bias=h + tau_dry if dry else h,  # C qd + g in one RNEA pass
        inverse=inverse,
        jacobian=jac,
    )
    fn = ca.Function
    pose = ca.vertcat(ca.horzcat(tip_R, tip_p), ca.DM([[0, 0, 0, 1]]))
    return model, fn("T", [q, th], [pose], ["q", "theta"], ["T"])


def _arm_block(
    model: ArmModel, defaults: dict[str, np.ndarray], name: str, doc: str
) -> SymbolicBlock:
    return arm_block(
        model,
        theta_symbols(model.n, "coulomb" in defaults, motor_level(defaults)),
        defaults,
        name=name,
        doc=doc,
        docs=_PARAM_DOCS,
        bounds={
            "m": (0.0, True),
            "b": (0.0, False),
            "payload": (0.0, False),
            **DRY_BOUNDS,
            **MOTOR_BOUNDS,
        },
    )


class UrdfArm(RigidArm):
    """A serial arm read from a robot description as a ``control.NonlinearIOSystem``.

    Created by :func:`urdf_arm` (or :func:`~controlarm.mjcf_arm`); see there
    for the signals. The numeric methods are :class:`RigidArm`'s, with the
    parameters the arm was built with (:meth:`theta_values`); a
    :meth:`~RigidArm.scaled` arm shares this one's chain and model.

    Parameters
    ----------
    chain : SerialChain
        The chain read by :func:`~controlarm.arm._urdf.read_urdf` (or another reader).
    gravity : sequence of 3 floats
        Gravity vector in the base frame, m/s^2 (the default of ``"<name>.g"``).
    payload : float
        Point mass at the tip, kg (the default of ``"<name>.payload"``).
    name : str
        System name.
    friction : dict of str to array_like, optional
        The joints' friction where not the chain's (:func:`friction_values`
        makes it): ``b`` (default the chain's damping) and, for dry friction,
        ``coulomb``, ``static``, ``stribeck_velocity`` and
        ``smoothing_velocity`` (default none: the viscous model); then the
        motor's block values, ``rotor_inertia`` and ``gear_ratio`` and, with a
        motor limit, ``motor_max_torque`` and ``motor_max_speed``
        (:func:`~controlarm.arm._motor.joint_values` makes them).
    joints : dict of str to array_like, optional
        What is not a block parameter: ``q_min``, ``q_max`` (default the
        chain's ``lower``, ``upper``), ``gear_ratio`` and ``torque_constant``
        (for :meth:`~RigidArm.motor_current`), ``stop_stiffness``,
        ``stop_damping`` (default NaN: :func:`~controlarm.arm._limits.stop_parameters`).

    Attributes
    ----------
    chain : SerialChain
        What was read from the URDF.
    model : ArmModel
        The symbolic model (CasADi functions of ``(..., theta)``).
    n_links : int
        Number of moving joints.
    joint_names : tuple of str
        The URDF's names of the moving joints, in chain order from the base.
    link_names : tuple of str
        The link each joint moves.
    base_link, tip_link : str
    lower, upper : ndarray (n,)
        Joint position limits, rad or m (``-inf``/``inf`` for continuous joints).
    velocity_limit, effort_limit : ndarray (n,)
        From ``<limit>`` (``inf`` where absent); the effort limit at most
        ``gear_ratio * motor_max_torque`` where a motor limit is given.
    gear_ratio, torque_constant, stop_stiffness, stop_damping : ndarray (n,)
        As given to :func:`urdf_arm` (NaN: not given); the gear ratio, when not
        given, the URDF's ``SimpleTransmission`` reduction (else 1).
    damping, friction : ndarray (n,)
        From ``<dynamics>``, as read: the damping is the block's ``b`` (unless
        overridden), the friction its ``coulomb`` when :func:`urdf_arm` is
        told ``coulomb="urdf"``.
    """

    kind = "chain"
    scalable = ("mass", "inertia")
    _kept = (
        "chain",
        "_tip_pose",
        "joint_names",
        "link_names",
        "base_link",
        "tip_link",
        *RigidArm._kept,  # the limits and the motors, as every arm
        "damping",
        "friction",
    )
    _factor_keys = MappingProxyType({"mass": "m", "inertia": "I", "com": "c", "damping": "b"})

    def __init__(
        self,
        chain: SerialChain,
        gravity: ArrayLike,
        payload: float,
        name: str,
        *,
        friction: dict[str, np.ndarray] | None = None,
        joints: dict[str, np.ndarray] | None = None,
    ):
        self.chain = chain
        values = theta_values(chain, gravity, payload, friction)
        model, self._tip_pose = urdf_model(chain, "coulomb" in values, motor_level(values))
        self.joint_names = chain.joint_names
        self.link_names = chain.link_names
        self.base_link = chain.base_link
        self.tip_link = chain.tip_link
        self._set_joints(chain, values, joints or {})
        self.damping, self.friction = chain.damping.copy(), chain.friction.copy()
        doc = (
            f"{chain.n}-joint arm {chain.name!r} from URDF ({chain.base_link} to {chain.tip_link})"
        )
        super().__init__(model, values, _arm_block(model, values, name, doc))

    def _set_joints(
        self, chain: SerialChain, values: dict[str, np.ndarray], joints: dict[str, np.ndarray]
    ) -> None:
        """Limits and motor constants: the chain's, or ``joints``' (:func:`joint_values`)."""
        n = chain.n
        self.lower = np.array(joints.get("q_min", chain.lower), dtype=float)
        self.upper = np.array(joints.get("q_max", chain.upper), dtype=float)
        self.velocity_limit = chain.velocity.copy()
        self.gear_ratio = np.array(values.get("gear_ratio", joints.get("gear_ratio", np.ones(n))))
        self.effort_limit = chain.effort.copy()
        if "motor_max_torque" in values:  # the joint sees N times the motor's torque
            self.effort_limit = np.fmin(
                self.effort_limit, self.gear_ratio * values["motor_max_torque"]
            )
        for key in ("torque_constant", "stop_stiffness", "stop_damping"):
            setattr(self, key, np.array(joints.get(key, np.full(n, np.nan)), dtype=float))

    def _structure(self) -> tuple[Any, ...]:
        return (self.model, self.chain)

    def tip_pose(self, q: ArrayLike) -> np.ndarray:
        """Homogeneous pose of the tip link in the base frame, (4, 4)."""
        return self._eval(self._tip_pose, q, matrix=True)


def urdf_arm(
    path_or_xml: str | os.PathLike | bytes,
    *,
    name: str = "arm",
    base_link: str | None = None,
    tip_link: str | None = None,
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    payload: float = 0.0,
    b: PerLink | None = None,
    coulomb: PerLink | str | None = None,
    static: PerLink | None = None,
    stribeck_velocity: PerLink = DEFAULT_STRIBECK_VELOCITY,
    smoothing_velocity: PerLink = DEFAULT_SMOOTHING_VELOCITY,
    rotor_inertia: PerLink | None = None,
    gear_ratio: PerLink | None = None,
    torque_constant: PerLink | None = None,
    motor_max_torque: PerLink = math.inf,
    motor_max_speed: PerLink = math.inf,
    q_min: PerLink | None = None,
    q_max: PerLink | None = None,
) -> UrdfArm:
    """Create a fixed-base serial arm from a URDF as a ``NonlinearIOSystem``.

    Revolute, continuous and prismatic joints move; fixed joints are merged
    into their parent's inertia; meshes are neither needed nor loaded. The
    equations of motion ``M(q) qdd + C(q, qd) qd + g(q) + B qd = tau`` come
    from Featherstone's composite-rigid-body and recursive Newton-Euler
    algorithms written in CasADi, with the forward dynamics a written-out
    ``L D L'`` solve.

    Parameters
    ----------
    path_or_xml : str, path or bytes
        A URDF file, or its XML text.
    name : str
        System name; its parameters are keyed ``"<name>.m"``, ``"<name>.c"``,
        ``"<name>.I"``, ``"<name>.b"``, ``"<name>.payload"``, ``"<name>.g"``
        and can be changed per simulation (Monte Carlo over masses).
    base_link : str, optional
        The fixed base; default the URDF's root link.
    tip_link : str, optional
        The end of the chain; needed when the tree branches into several
        moving sub-chains (the other branches are then locked at zero and
        merged). Default: the end of the only chain, through fixed joints.
    gravity : sequence of 3 floats
        Gravity vector in the base frame, m/s^2.
    payload : float
        Point mass at the tip link's origin, kg (>= 0).
    b : float or sequence of float, optional
        Viscous friction per joint, N m s/rad (N s/m prismatic), >= 0;
        default the URDF's ``<dynamics damping=...>``.
    coulomb : "urdf", float or sequence of float, optional
        Coulomb friction per joint, N m (N), >= 0. ``"urdf"``: the URDF's
        ``<dynamics friction=...>`` (as :attr:`UrdfArm.friction`). Default
        None: none, so that an arm read from a URDF with ``friction``
        attributes behaves as before dry friction was modelled.
    static : float or sequence of float, optional
        Breakaway friction per joint, >= ``coulomb``; default ``coulomb``.
    stribeck_velocity, smoothing_velocity : float or sequence of float
        Stribeck velocity and the smooth form's width per joint, rad/s (m/s),
        > 0 (see :class:`~controlarm.ArmParams`).
    rotor_inertia, gear_ratio : float or sequence of float, optional
        Rotor inertia ``J_m`` per joint, kg m^2 motor side (>= 0), and gear
        ratio ``N`` (> 0): the mass matrix gains ``diag(N^2 J_m)``
        (:mod:`controlarm.arm._motor`). Default: the URDF's
        ``SimpleTransmission``'s ``<mechanicalReduction>`` and Drake's
        ``<drake:rotor_inertia>`` (:func:`~._urdf.read_transmissions`), else
        1 and 0; given, they win for every joint.
    torque_constant : float or sequence of float, optional
        Motor torque constant, N m/A (> 0), for :meth:`~RigidArm.motor_current`.
    motor_max_torque, motor_max_speed : float or sequence of float
        Stall torque, N m, and no-load speed, rad/s, of each motor, motor
        side (> 0; ``inf``, the default: none): the joint torque is saturated
        to the motor's torque-speed line times ``N``; ``effort_limit`` becomes
        at most ``N * motor_max_torque``.
    q_min, q_max : float or sequence of float, optional
        Joint position limits overriding the URDF's ``<limit lower upper>``
        (``-inf``/``inf``: none); the stops of ``simulate(...,
        joint_limits="stop")``.

    Returns
    -------
    UrdfArm
        Inputs ``tau[i]``; outputs ``q[i]`` then ``qd[i]``; states ``q[i]``
        then ``qd[i]``; ``i`` from 0 in chain order (``joint_names``).

    Raises
    ------
    UrdfError
        (a ``ValueError``) for a URDF that is not XML or not a modellable
        serial chain, naming the element; see :func:`read_urdf`.
    ValueError
        For a negative ``b`` or ``coulomb``, ``static`` below ``coulomb``, a
        velocity that is not positive or a wrong number of entries; the
        message names the argument, the joint and the value.

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.urdf_arm(controlarm.arm.sample_urdf("planar3"))
    >>> arm.joint_names
    ('joint1', 'joint2', 'joint3')
    >>> arm.gravity([0, 0, 0]).round(3)
    array([29.43 , 14.715,  4.905])
    """
    payload = checked_options(name, payload)
    gvec = checked_gravity(gravity)
    chain = read_urdf(path_or_xml, base_link=base_link, tip_link=tip_link)
    gear_ratio, rotor_inertia = read_transmissions(path_or_xml, chain.joint_names).resolve(
        gear_ratio, rotor_inertia
    )
    friction = friction_values(
        chain,
        b=b,
        coulomb=coulomb,
        static=static,
        stribeck_velocity=stribeck_velocity,
        smoothing_velocity=smoothing_velocity,
    )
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
    return UrdfArm(chain, gvec, payload, name, friction=friction | motor, joints=joints)


def friction_values(
    chain: SerialChain,
    *,
    b: PerLink | None = None,
    coulomb: PerLink | str | None = None,
    static: PerLink | None = None,
    stribeck_velocity: PerLink = DEFAULT_STRIBECK_VELOCITY,
    smoothing_velocity: PerLink = DEFAULT_SMOOTHING_VELOCITY,
) -> dict[str, np.ndarray]:
    """A reader's friction overrides as :class:`UrdfArm`'s ``friction`` (see :func:`urdf_arm`).

    ``b`` and, when some joint has dry friction, the :data:`~._friction.DRY_KEYS`;
    an arm without dry friction gets none of them (its model stays the viscous one).
    """
    n = chain.n

    def per_joint(label: str, value: Any, minimum: float = 0.0, strict: bool = False):
        return as_per_link(label, value, n, minimum=minimum, strict=strict)

    out = {"b": per_joint("b", chain.damping if b is None else b)}
    if isinstance(coulomb, str):
        if coulomb != "urdf":
            raise ValueError(f"coulomb must be 'urdf' or numbers (one per joint), got {coulomb!r}")
        coulomb = chain.friction
    fc = per_joint("coulomb", 0.0 if coulomb is None else coulomb)
    fs = fc if static is None else per_joint("static", static)
    vs = per_joint("stribeck_velocity", stribeck_velocity, strict=True)
    eps = per_joint("smoothing_velocity", smoothing_velocity, strict=True)
    check_dry(fc, fs, vs, eps)
    if np.any(fc > 0) or np.any(fs > 0):
        out |= dict(zip(DRY_KEYS, (fc, fs, vs, eps), strict=True))
    return out


def checked_options(name: Any, payload: Any) -> float:
    """A reader's ``name`` and ``payload`` (returned as a float), checked as every arm
    reader checks them; the message names the one that is wrong."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    try:
        payload = float(payload)
    except (TypeError, ValueError):
        raise ValueError(f"payload must be a number, got {payload!r}") from None
    if not math.isfinite(payload) or payload < 0:
        raise ValueError(f"payload must be finite and non-negative, got {payload}")
    return payload


def checked_gravity(gravity: Any) -> np.ndarray:
    """A reader's ``gravity`` as a finite 3-vector; the message says what was given."""
    try:
        gvec = np.array(gravity, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"gravity must be 3 numbers (a vector), got {gravity!r}") from None
    if not np.all(np.isfinite(gvec)):
        raise ValueError(f"gravity must be finite, got {gvec.tolist()}")
    return gvec
