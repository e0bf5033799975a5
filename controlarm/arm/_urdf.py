"""Reading a fixed-base serial chain from URDF.

The XML is parsed by yourdfpy (meshes neither needed nor loaded) after a
strict XML check, and turned into a :class:`~controlarm.arm.SerialChain`: the moving joints
from the base to the tip, each with the rigid body it carries. Fixed joints
are merged: a link attached by fixed joints to a moving body adds its mass
and inertia to that body; fixed joints between two moving joints fold into
the next joint's origin. With a tip link given, the side branches of the
chain (a gripper's fingers, a second arm) are locked at their zero position
(clipped into their limits) and merged too; without one, a tree that
branches into two moving sub-chains is refused, naming the branch.

:func:`read_transmissions` reads the ``<transmission>`` elements of the same
document: a ROS ``SimpleTransmission`` gives its joint's gear ratio (the
actuator's ``<mechanicalReduction>``) and, with Drake's
``<drake:rotor_inertia value=...>`` in the actuator, the rotor's inertia; other
transmission types (differential, four-bar linkage) couple joints and are
reported in a warning, not modelled.
"""

from __future__ import annotations

import io
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._chain import LinkInertia, SerialChain
from ._spatial import Joint

__all__ = ["Transmissions", "UrdfError", "read_transmissions", "read_urdf"]

_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
_KNOWN = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}


class UrdfError(ValueError):
    """A URDF that is not a serial chain controlarm can model; the message names the element."""


def _xml_bytes(source: Any) -> tuple[bytes, str]:
    """The document's bytes and a label for messages."""
    if isinstance(source, bytes):
        return source, "the URDF text"
    if isinstance(source, str) and "<" in source:  # markup, not a file name
        return source.encode(), "the URDF text"
    if isinstance(source, str | os.PathLike):
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"URDF file not found: {str(path)!r}")
        return path.read_bytes(), str(path)
    raise TypeError(
        f"path_or_xml must be a path or the URDF's XML text, got {type(source).__name__}"
    )


def _parse(data: bytes, label: str) -> Any:
    from lxml import etree

    try:
        root = etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False))
    except etree.XMLSyntaxError as exc:
        raise UrdfError(f"{label} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise UrdfError(f"{label}: the root element must be <robot>, got <{root.tag}>")
    for joint in root.iter("joint"):
        jtype = joint.get("type")
        if joint.getparent() is root and jtype not in _KNOWN:
            raise UrdfError(
                f"joint {joint.get('name')!r} has unknown type {jtype!r} "
                f"(URDF types: {', '.join(sorted(_KNOWN))})"
            )
    try:
        import yourdfpy
    except ImportError:  # pragma: no cover - the extra is missing
        raise ImportError("urdf_arm needs yourdfpy: pip install 'controlarm[urdf]'") from None
    try:
        return yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        ).robot
    except Exception as exc:  # yourdfpy raises whatever its parsing hit
        raise UrdfError(f"{label}: yourdfpy could not read it: {exc}") from exc


def _number(value: Any, default: float) -> float:
    return default if value is None else float(value)


def _origin(T: Any) -> np.ndarray:
    return np.eye(4) if T is None else np.asarray(T, dtype=float)


def _link_inertia(link: Any) -> LinkInertia | None:
    """A link's inertia in its own frame, checked; None without ``<inertial>``."""
    inertial = link.inertial
    if inertial is None:
        return None
    mass = _number(inertial.mass, 0.0)
    if not math.isfinite(mass) or mass < 0:
        raise UrdfError(f"link {link.name!r}: mass must be non-negative and finite, got {mass}")
    inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, float)
    if not np.all(np.isfinite(inertia)):
        raise UrdfError(f"link {link.name!r}: inertia must be finite, got {inertia.tolist()}")
    if np.any(inertia != 0):
        eig = np.linalg.eigvalsh(inertia)
        if eig[0] <= 0:
            raise UrdfError(
                f"link {link.name!r}: the inertia tensor is not positive definite "
                f"(eigenvalues {np.round(eig, 12).tolist()})"
            )
    elif mass == 0:
        return None  # a massless frame
    if mass == 0:
        raise UrdfError(f"link {link.name!r}: mass is zero but its inertia is not")
    T = _origin(inertial.origin)
    return LinkInertia(mass, np.zeros(3), inertia).moved(T)


def _locked_transform(joint: Any) -> np.ndarray:
    """Pose of a joint's child in its parent with the joint held at 0 (within limits)."""
    T = _origin(joint.origin)
    if joint.type in ("fixed", "continuous", "floating", "planar"):
        return T
    lim = joint.limit
    q = 0.0
    if lim is not None:
        q = min(max(0.0, _number(lim.lower, -math.inf)), _number(lim.upper, math.inf))
    if q == 0.0:
        return T
    axis = np.asarray(joint.axis if joint.axis is not None else (1, 0, 0), float)
    axis = axis / np.linalg.norm(axis)
    J = np.eye(4)
    if joint.type == "prismatic":
        J[:3, 3] = axis * q
    else:
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        J[:3, :3] = np.eye(3) + math.sin(q) * K + (1 - math.cos(q)) * K @ K
    return T @ J


@dataclass(frozen=True)
class _Tree:
    """The URDF's links as a tree: each link's parent joint and child joints."""

    links: dict[str, Any]
    parent_of: dict[str, Any]
    children: dict[str, list[Any]]
    roots: list[str]

    def moving_below(self, link: str) -> bool:
        return any(j.type != "fixed" or self.moving_below(j.child) for j in self.children[link])


def _tree(robot: Any) -> _Tree:
    """The tree of ``robot``'s links, refusing undefined links, two parents and loops."""
    links = {link.name: link for link in robot.links}
    parent_of: dict[str, Any] = {}
    children: dict[str, list[Any]] = {name: [] for name in links}
    for joint in robot.joints:
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in links:
                raise UrdfError(f"joint {joint.name!r}: its {role} link {link!r} is not defined")
        if joint.child in parent_of:
            raise UrdfError(
                f"link {joint.child!r} is the child of two joints, "
                f"{parent_of[joint.child].name!r} and {joint.name!r}: a URDF is a tree, "
                "a closed loop cannot be modelled"
            )
        parent_of[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_of]
    reachable: set[str] = set()
    stack = list(roots)
    while stack:
        name = stack.pop()
        reachable.add(name)
        stack.extend(j.child for j in children[name])
    unreached = [name for name in links if name not in reachable]
    if unreached:
        loop = sorted(parent_of[name].name for name in unreached if name in parent_of)
        raise UrdfError(f"the joints {loop} form a loop (links {unreached} have no root)")
    return _Tree(links, parent_of, children, roots)


def _path(tree: _Tree, base_link: str, tip_link: str | None) -> tuple[list[Any], str]:
    """The joints from ``base_link`` to the tip, and the tip link.

    Without ``tip_link`` the chain is followed down while it does not branch
    into two moving sub-chains (which is refused) and ends where several fixed
    frames hang off a link, or at a leaf.
    """
    path: list[Any] = []
    if tip_link is not None:
        link = tip_link
        while link != base_link:
            if link not in tree.parent_of:
                raise UrdfError(f"tip_link {tip_link!r} is not below base_link {base_link!r}")
            path.append(tree.parent_of[link])
            link = tree.parent_of[link].parent
        path.reverse()
        return path, tip_link
    link = base_link
    children = tree.children
    while children[link]:
        moving = [j for j in children[link] if j.type != "fixed" or tree.moving_below(j.child)]
        if len(moving) > 1:
            raise UrdfError(
                f"the chain branches at link {link!r} into joints "
                f"{[j.name for j in moving]}; give tip_link= to choose one branch"
            )
        if not moving and len(children[link]) > 1:
            break  # several fixed frames: the tip is this link
        nxt = moving[0] if moving else children[link][0]
        path.append(nxt)
        link = nxt.child
    return path, link


def _subtree(tree: _Tree, on_path: set[str], link: str, T: np.ndarray) -> LinkInertia:
    """Inertia of ``link`` and everything hanging off it off the path, locked."""
    own = _link_inertia(tree.links[link])
    total = LinkInertia.zero() if own is None else own.moved(T)
    for j in tree.children[link]:
        if j.name not in on_path:  # a side branch, locked at its zero position
            total = total + _subtree(tree, on_path, j.child, T @ _locked_transform(j))
    return total


def _axis(joint: Any) -> np.ndarray:
    """A moving joint's unit axis (default x), refusing a zero one."""
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), float)
    norm = float(np.linalg.norm(axis))
    if not norm > 0:
        raise UrdfError(f"joint {joint.name!r}: axis must be non-zero, got {axis.tolist()}")
    return axis / norm


def _limits(joint: Any) -> tuple[float, float, float, float, float, float]:
    """A moving joint's lower, upper, velocity, effort, damping and friction, checked."""
    lim, dyn = joint.limit, joint.dynamics
    bounded = joint.type != "continuous" and lim is not None
    lower = _number(lim.lower, -math.inf) if bounded else -math.inf
    upper = _number(lim.upper, math.inf) if bounded else math.inf
    velocity = _number(lim.velocity, math.inf) if lim is not None else math.inf
    effort = _number(lim.effort, math.inf) if lim is not None else math.inf
    damping = _number(dyn.damping, 0.0) if dyn is not None else 0.0
    friction = _number(dyn.friction, 0.0) if dyn is not None else 0.0
    if damping < 0 or friction < 0:
        raise UrdfError(
            f"joint {joint.name!r}: damping and friction must be non-negative, "
            f"got {damping}, {friction}"
        )
    if lower > upper:
        raise UrdfError(f"joint {joint.name!r}: lower limit {lower} > upper {upper}")
    return lower, upper, velocity, effort, damping, friction


@dataclass(frozen=True)
class _Walk:
    """The moving joints of a path, with their kinematics, bodies and limits."""

    joints: list[Any]  # the URDF's moving joints, in chain order
    kin: list[Joint]
    bodies: list[LinkInertia]  # one per moving joint; empty when there is none
    limits: list[tuple[float, float, float, float, float, float]]
    tip_offset: np.ndarray


def _walk(tree: _Tree, path: list[Any]) -> _Walk:
    """Walk the path from the base: fixed joints fold into the next joint's origin
    or merge their links into the moving body before them; each moving joint
    starts a body, with the side branches hanging off its links locked."""
    on_path = {j.name for j in path}
    joints, kin, inertias, limits = [], [], [], []
    T = np.eye(4)  # pose of the current link in the current moving body's frame
    body: LinkInertia | None = None
    for joint in path:
        if joint.type in ("floating", "planar"):
            raise UrdfError(f"joint {joint.name!r}: type {joint.type!r} is not supported")
        if joint.type == "fixed":
            T = T @ _origin(joint.origin)
            if body is not None:
                body = body + _subtree(tree, on_path, joint.child, T)
            continue
        if joint.mimic is not None:
            raise UrdfError(f"joint {joint.name!r}: mimic joints are not supported on the chain")
        if body is not None:
            inertias.append(body)
        To = T @ _origin(joint.origin)
        axis = _axis(joint)
        kin.append(Joint(_MOVING[joint.type], axis, To[:3, :3].copy(), To[:3, 3].copy()))
        joints.append(joint)
        limits.append(_limits(joint))
        T = np.eye(4)
        body = _subtree(tree, on_path, joint.child, T)
    return _Walk(joints, kin, [*inertias, body] if body is not None else [], limits, T)


def read_urdf(
    source: Any, *, base_link: str | None = None, tip_link: str | None = None
) -> SerialChain:
    """Read the serial chain from ``base_link`` to ``tip_link`` of a URDF.

    Raises
    ------
    UrdfError
        On text that is not XML, an unknown or unsupported joint type, a loop
        or a link with two parents, a branch into two moving sub-chains
        without ``tip_link``, a moving body without mass, a negative mass or
        an inertia tensor that is not positive definite (an all-zero tensor
        with a positive mass is a point mass and accepted); the message names
        the link or joint.
    """
    data, label = _xml_bytes(source)
    robot = _parse(data, label)
    tree = _tree(robot)
    if base_link is None:
        if len(tree.roots) != 1:
            raise UrdfError(
                f"the URDF has {len(tree.roots)} root links {tree.roots}; give base_link="
            )
        base_link = tree.roots[0]
    for role, name in (("base_link", base_link), ("tip_link", tip_link)):
        if name is not None and name not in tree.links:
            raise UrdfError(f"{role} {name!r} is not a link of the URDF")
    path, tip_link = _path(tree, base_link, tip_link)
    walk = _walk(tree, path)
    if not walk.bodies:
        raise UrdfError(
            f"no moving joint between base_link {base_link!r} and tip link {tip_link!r}"
        )
    for joint, b in zip(walk.joints, walk.bodies, strict=True):
        if not b.mass > 0:
            raise UrdfError(
                f"link {joint.child!r}, moved by joint {joint.name!r}, has no mass: "
                "a moving link needs an <inertial> with a positive mass"
            )
    lower, upper, velocity, effort, damping, friction = (
        np.array(column) for column in zip(*walk.limits, strict=True)
    )
    return SerialChain(
        name=robot.name,
        base_link=base_link,
        tip_link=tip_link,
        joint_names=tuple(j.name for j in walk.joints),
        link_names=tuple(j.child for j in walk.joints),
        types=tuple(j.type for j in walk.joints),
        joints=tuple(walk.kin),
        bodies=tuple(walk.bodies),
        tip_offset=walk.tip_offset,
        lower=lower,
        upper=upper,
        velocity=velocity,
        effort=effort,
        damping=damping,
        friction=friction,
    )


DRAKE_NAMESPACE = "http://drake.mit.edu"
"""The namespace of Drake's URDF extensions (``xmlns:drake``)."""


@dataclass(frozen=True)
class Transmissions:
    """What a URDF's ``<transmission>`` elements say about the chain's joints.

    Attributes
    ----------
    gear_ratio : ndarray (n,)
        Each joint's ``SimpleTransmission`` reduction ``N`` (motor turns per
        joint turn, ``<mechanicalReduction>``, its magnitude); NaN where no
        transmission gives one.
    rotor_inertia : ndarray (n,)
        The rotor inertia ``J_m`` of the transmission's actuator, kg m^2 motor
        side, from Drake's ``<drake:rotor_inertia value=...>``; NaN where none.
    names : tuple of str
        The transmission read for each joint (``""``: none).
    """

    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray
    names: tuple[str, ...]

    def resolve(self, gear_ratio: Any, rotor_inertia: Any) -> tuple[Any, Any]:
        """The gear ratios and rotor inertias of an arm: the keywords where given (not
        None: they win for every joint), else the transmissions' (default 1 and 0)."""
        if gear_ratio is None:
            gear_ratio = np.where(np.isnan(self.gear_ratio), 1.0, self.gear_ratio)
        if rotor_inertia is None:
            rotor_inertia = np.where(np.isnan(self.rotor_inertia), 0.0, self.rotor_inertia)
        return gear_ratio, rotor_inertia


def _local(element: Any) -> str:
    from lxml import etree

    return str(etree.QName(element).localname)


def _namespace(element: Any) -> str | None:
    from lxml import etree

    return etree.QName(element).namespace


def _child_text(element: Any, tag: str) -> str | None:
    """The stripped text of ``element``'s first child ``tag`` (None: no such child)."""
    found = next((c for c in element if isinstance(c.tag, str) and _local(c) == tag), None)
    return None if found is None else (found.text or "").strip()


def _transmission_type(tr: Any) -> str:
    """A transmission's type: ``<type>`` (the ROS format) or the ``type`` attribute (PR2's)."""
    return _child_text(tr, "type") or tr.get("type") or ""


def _value(tr: Any, what: str, text: str | None) -> float:
    if text is None:
        return math.nan  # not given
    try:
        value = float(text)
    except ValueError:
        raise UrdfError(
            f"transmission {tr.get('name')!r}: {what} must be a number, got {text!r}"
        ) from None
    if not math.isfinite(value):
        raise UrdfError(f"transmission {tr.get('name')!r}: {what} must be finite, got {text!r}")
    return value


def _drake(act: Any, tr: Any, tag: str) -> float:
    """The ``value`` of Drake's ``<drake:tag value=...>`` in an actuator (NaN: none)."""
    found = next(
        (
            c
            for c in act
            if isinstance(c.tag, str)
            and _local(c) == tag
            and (c.prefix == "drake" or _namespace(c) == DRAKE_NAMESPACE)
        ),
        None,
    )
    return math.nan if found is None else _value(tr, f"drake:{tag}", found.get("value"))


def _simple(tr: Any) -> tuple[str, float, float, str]:
    """A ``SimpleTransmission``'s joint, reduction and rotor inertia (NaN: none), and a
    note when its ``mechanicalReduction`` and ``drake:gear_ratio`` disagree ("": none)."""
    name = tr.get("name")
    joints = [c for c in tr if isinstance(c.tag, str) and _local(c) == "joint"]
    actuators = [c for c in tr if isinstance(c.tag, str) and _local(c) == "actuator"]
    if len(joints) != 1 or len(actuators) > 1:
        raise UrdfError(
            f"transmission {name!r}: a SimpleTransmission has one joint and one actuator, "
            f"got {len(joints)} joint(s) and {len(actuators)} actuator(s)"
        )
    act = actuators[0] if actuators else tr
    # ROS: <actuator><mechanicalReduction>; the PR2 format has it in the transmission
    text = _child_text(act, "mechanicalReduction") or _child_text(tr, "mechanicalReduction")
    reduction = abs(_value(tr, "mechanicalReduction", text))
    drake_gear = _drake(act, tr, "gear_ratio")
    note = ""
    if math.isnan(reduction):
        reduction = drake_gear  # Drake's own tag (Drake ignores mechanicalReduction)
    elif not (math.isnan(drake_gear) or drake_gear == reduction):
        note = (
            f"transmission {name!r} has mechanicalReduction {reduction:g} and "
            f"drake:gear_ratio {drake_gear:g}: the mechanicalReduction is used"
        )
    if reduction == 0:
        raise UrdfError(f"transmission {name!r}: mechanicalReduction must not be zero, got 0")
    if drake_gear <= 0:
        raise UrdfError(f"transmission {name!r}: drake:gear_ratio must be > 0, got {drake_gear}")
    inertia = _drake(act, tr, "rotor_inertia")
    if inertia < 0:
        raise UrdfError(f"transmission {name!r}: drake:rotor_inertia must be >= 0, got {inertia}")
    return joints[0].get("name"), reduction, inertia, note


def read_transmissions(source: Any, joint_names: tuple[str, ...]) -> Transmissions:
    """Read the ``<transmission>`` elements of a URDF for the joints ``joint_names``.

    A ROS ``transmission_interface/SimpleTransmission`` (any type ending in
    ``SimpleTransmission``, the ``<type>`` element or PR2's ``type``
    attribute) couples one joint to one actuator: its
    ``<mechanicalReduction>`` (ROS: ``joint effort = reduction * actuator
    effort``) is the joint's gear ratio ``N`` (a negative reduction reverses
    the direction, which does not change the dynamics: its magnitude is
    taken; without it Drake's ``<drake:gear_ratio value=...>``, and a warning
    when the two disagree), and Drake's ``<drake:rotor_inertia value=...>`` in
    the actuator (ROS has no rotor-inertia tag) its rotor inertia. Other types
    (``DifferentialTransmission``, ``FourBarLinkageTransmission``, ...)
    couple joints: a ``UserWarning`` names each and its joints, and they are
    not modelled. Transmissions of joints off the chain are ignored.

    Raises
    ------
    UrdfError
        For a SimpleTransmission without exactly one joint, a reduction that
        is not a non-zero number, a negative rotor inertia, or two
        transmissions of one joint; the message names the transmission.
    """
    data, label = _xml_bytes(source)
    from lxml import etree

    root = etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False))
    n = len(joint_names)
    index = {name: i for i, name in enumerate(joint_names)}
    gear, rotor, names = np.full(n, np.nan), np.full(n, np.nan), [""] * n
    coupled = []
    for tr in root:
        if not (isinstance(tr.tag, str) and _local(tr) == "transmission"):
            continue
        kind = _transmission_type(tr)
        if not kind.endswith("SimpleTransmission"):
            joints = [c.get("name") for c in tr if isinstance(c.tag, str) and _local(c) == "joint"]
            coupled.append(f"{tr.get('name')!r} ({kind or 'no type'}, joints {joints})")
            continue
        joint, reduction, inertia, note = _simple(tr)
        if joint not in index:
            continue  # a joint off the chain (a gripper's)
        i = index[joint]
        if names[i]:
            raise UrdfError(
                f"joint {joint!r} has two transmissions, {names[i]!r} and {tr.get('name')!r}"
            )
        gear[i], rotor[i], names[i] = reduction, inertia, tr.get("name")
        if note:
            warnings.warn(f"{label}: {note} (gear_ratio= overrides it)", UserWarning, stacklevel=3)
    if coupled:
        warnings.warn(
            f"{label}: transmission(s) {', '.join(coupled)} not modelled (only "
            "SimpleTransmission is); their joints keep the gear_ratio and rotor_inertia "
            "given to urdf_arm (default 1 and 0)",
            UserWarning,
            stacklevel=3,
        )
    return Transmissions(gear, rotor, tuple(names))
