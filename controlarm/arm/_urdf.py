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
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ._chain import LinkInertia, SerialChain
from ._spatial import Joint

__all__ = ["UrdfError", "read_urdf"]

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
    if base_link is None:
        if len(roots) != 1:
            raise UrdfError(f"the URDF has {len(roots)} root links {roots}; give base_link=")
        base_link = roots[0]
    for role, name in (("base_link", base_link), ("tip_link", tip_link)):
        if name is not None and name not in links:
            raise UrdfError(f"{role} {name!r} is not a link of the URDF")

    def moving_below(link: str) -> bool:
        return any(j.type != "fixed" or moving_below(j.child) for j in children[link])

    # the path of joints from the base to the tip
    path: list[Any] = []
    if tip_link is not None:
        link = tip_link
        while link != base_link:
            if link not in parent_of:
                raise UrdfError(f"tip_link {tip_link!r} is not below base_link {base_link!r}")
            path.append(parent_of[link])
            link = parent_of[link].parent
        path.reverse()
    else:
        link = base_link
        while children[link]:
            moving = [j for j in children[link] if j.type != "fixed" or moving_below(j.child)]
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
        tip_link = link
    on_path = {j.name for j in path}

    def subtree(link: str, T: np.ndarray) -> LinkInertia:
        """Inertia of ``link`` and everything hanging off it off the path, locked."""
        own = _link_inertia(links[link])
        total = LinkInertia.zero() if own is None else own.moved(T)
        for j in children[link]:
            if j.name not in on_path:  # a side branch, locked at its zero position
                total = total + subtree(j.child, T @ _locked_transform(j))
        return total

    names, bodies_links, types, kin, inertias = [], [], [], [], []
    lower, upper, velocity, effort, damping, friction = [], [], [], [], [], []
    T = np.eye(4)  # pose of the current link in the current moving body's frame
    body: LinkInertia | None = None
    for joint in path:
        if joint.type in ("floating", "planar"):
            raise UrdfError(f"joint {joint.name!r}: type {joint.type!r} is not supported")
        if joint.type == "fixed":
            T = T @ _origin(joint.origin)
            if body is not None:
                body = body + subtree(joint.child, T)
            continue
        if joint.mimic is not None:
            raise UrdfError(f"joint {joint.name!r}: mimic joints are not supported on the chain")
        if body is not None:
            inertias.append(body)
        To = T @ _origin(joint.origin)
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), float)
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            raise UrdfError(f"joint {joint.name!r}: axis must be non-zero, got {axis.tolist()}")
        kin.append(Joint(_MOVING[joint.type], axis / norm, To[:3, :3].copy(), To[:3, 3].copy()))
        names.append(joint.name)
        bodies_links.append(joint.child)
        types.append(joint.type)
        lim, dyn = joint.limit, joint.dynamics
        bounded = joint.type != "continuous" and lim is not None
        lower.append(_number(lim.lower, -math.inf) if bounded else -math.inf)
        upper.append(_number(lim.upper, math.inf) if bounded else math.inf)
        velocity.append(_number(lim.velocity, math.inf) if lim is not None else math.inf)
        effort.append(_number(lim.effort, math.inf) if lim is not None else math.inf)
        damping.append(_number(dyn.damping, 0.0) if dyn is not None else 0.0)
        friction.append(_number(dyn.friction, 0.0) if dyn is not None else 0.0)
        if damping[-1] < 0 or friction[-1] < 0:
            raise UrdfError(
                f"joint {joint.name!r}: damping and friction must be non-negative, "
                f"got {damping[-1]}, {friction[-1]}"
            )
        if lower[-1] > upper[-1]:
            raise UrdfError(f"joint {joint.name!r}: lower limit {lower[-1]} > upper {upper[-1]}")
        T = np.eye(4)
        body = subtree(joint.child, T)
    if body is None:
        raise UrdfError(
            f"no moving joint between base_link {base_link!r} and tip link {tip_link!r}"
        )
    inertias.append(body)
    for joint_name, link_name, b in zip(names, bodies_links, inertias, strict=True):
        if not b.mass > 0:
            raise UrdfError(
                f"link {link_name!r}, moved by joint {joint_name!r}, has no mass: "
                "a moving link needs an <inertial> with a positive mass"
            )
    return SerialChain(
        name=robot.name,
        base_link=base_link,
        tip_link=tip_link,
        joint_names=tuple(names),
        link_names=tuple(bodies_links),
        types=tuple(types),
        joints=tuple(kin),
        bodies=tuple(inertias),
        tip_offset=T,
        lower=np.array(lower),
        upper=np.array(upper),
        velocity=np.array(velocity),
        effort=np.array(effort),
        damping=np.array(damping),
        friction=np.array(friction),
    )
