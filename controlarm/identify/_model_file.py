"""The model file: an identified arm as TOML, written atomically and read back as an arm.

Layout (every number a TOML float, ``nan`` for a standard deviation the
data do not determine)::

    format = "controlarm-model"
    version = 1

    [arm]                      # the planar arm: ArmParams's fields
    kind = "planar"
    masses = [1.2, 0.9, 0.7]
    lengths = [0.5, 0.5, 0.5]
    inertias = [...]
    gravity = 9.81
    friction = [...]           # viscous b per joint (ArmParams's "friction")
    payload = 0.0
    coulomb = [...]
    static = [...]
    stribeck_velocity = [...]
    smoothing_velocity = [...]

    [std]                      # the same keys, identified ones only
    masses = [...]

    [identification]
    sha256 = "..."             # the data's (IdentificationData.sha256)
    samples = 2000
    offset = [...]             # torque offset per joint, N m (no arm model has one)
    rms = [...]                # torque residual per joint, N m
    ...

A chain (``kind = "urdf"``) has ``urdf`` (the file, when given), ``base_link``
and ``tip_link`` (the chain's ends in that file, which a branched URDF needs), ``gravity``
(3), ``payload``, the friction keys and, with rotor inertia,
``rotor_inertia`` and ``gear_ratio`` in ``[arm]``, and one table per link,
``[arm.links.<link name>]`` with ``mass``, ``com`` (3, link frame) and
``inertia`` (6: ``ixx, ixy, ixz, iyy, iyz, izz`` about the centre of mass),
mirrored in ``[std.links.<link name>]``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .._cli import write_atomic
from ..arm import ArmParams, LinkInertia, PlanarArm, RigidArm, UrdfArm, planar_arm, urdf_arm
from ..arm._motor import joint_values
from ..arm._urdf_arm import friction_values
from ._identify import IdentificationResult

__all__ = ["load_model", "read_model", "write_model"]

FORMAT = "controlarm-model"
_DRY = ("coulomb", "static", "stribeck_velocity", "smoothing_velocity")


def _value(v: Any) -> str:
    """A TOML value: a string, bool, int, float (``nan``/``inf`` as TOML has them) or list."""
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        x = float(v)
        return "nan" if math.isnan(x) else repr(x)
    return "[" + ", ".join(_value(x) for x in np.asarray(v).ravel().tolist()) + "]"


def _table(name: str, values: dict[str, Any]) -> list[str]:
    lines = [f"[{name}]"]
    lines += [f"{key} = {_value(v)}" for key, v in values.items() if v is not None]
    return [*lines, ""]


def _quoted(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else _value(key)


def _arm_tables(result: IdentificationResult, urdf: str | None) -> list[str]:
    arm, v, s = result.arm, result.parameters, result.std
    theta = arm.theta_values()
    friction = {k: theta[k] for k in _DRY if k in theta}
    if isinstance(arm, PlanarArm):
        p = arm.arm_params
        fields = {f.name: getattr(p, f.name) for f in dataclasses.fields(p) if f.init}
        lines = _table("arm", {"kind": "planar", **fields})
        keys = ("masses", "inertias", "friction", "coulomb", "static", "rotor_inertia")
        return lines + _table("std", {k: s[k] for k in keys if k in s} | {"offset": s["offset"]})
    table = {"kind": "urdf", "urdf": urdf, "base_link": arm.base_link, "tip_link": arm.tip_link}
    table |= {"gravity": theta["g"], "payload": arm.payload}
    table |= {"friction": theta["b"], **friction}
    if "rotor_inertia" in theta:
        table |= {"rotor_inertia": theta["rotor_inertia"], "gear_ratio": theta["gear_ratio"]}
    lines = _table("arm", table)
    std_keys = ("friction", "coulomb", "static", "rotor_inertia", "offset")
    stds: dict[str, Any] = {k: s[k] for k in std_keys if k in s}
    std_lines = _table("std", stds)
    for i, link in enumerate(arm.link_names):
        per = {"mass": float(v["mass"][i]), "com": v["com"][3 * i : 3 * i + 3]}
        per["inertia"] = v["inertia"][6 * i : 6 * i + 6]
        lines += _table(f"arm.links.{_quoted(link)}", per)
        sd = {"mass": float(s["mass"][i]), "com": s["com"][3 * i : 3 * i + 3]}
        sd["inertia"] = s["inertia"][6 * i : 6 * i + 6]
        std_lines += _table(f"std.links.{_quoted(link)}", sd)
    return lines + std_lines


def write_model(
    path: str | os.PathLike,
    result: IdentificationResult,
    *,
    force: bool = False,
    urdf: str | os.PathLike | None = None,
) -> Path:
    """Write an identification result as a TOML model file (module docstring).

    Parameters
    ----------
    path : str or path
        The file; written through a temporary file (it appears whole or not at all).
    result : IdentificationResult
    force : bool
        Replace an existing file (default: ``FileExistsError``).
    urdf : str or path, optional
        The URDF a chain was read from, recorded as ``urdf`` for :func:`load_model`.

    Returns
    -------
    Path
    """
    if not isinstance(result, IdentificationResult):
        raise TypeError(f"result must be an IdentificationResult, got {type(result).__name__}")
    ident = {
        "sha256": result.sha256,
        "samples": result.samples,
        "success": result.success,
        "message": result.message,
        "cutoff": result.cutoff,
        "offset": result.parameters["offset"],
        "rms": result.rms,
        "noise": result.noise,
        "condition": result.condition,
        "stribeck_velocity": result.stribeck_velocity,
        "base_names": list(result.base_names),
        "base_values": result.base_values,
        "base_std": result.base_std,
    }
    text = [
        "# an arm identified from data by controlarm.identify; read it with load_model",
        f'format = "{FORMAT}"',
        "version = 1",
        "",
        *_arm_tables(result, None if urdf is None else str(urdf)),
        *_table("identification", ident),
    ]
    p = Path(path)
    write_atomic(p, "\n".join(text), force=force)
    return p


def read_model(path: str | os.PathLike) -> dict[str, Any]:
    """The model file's tables, checked to be a controlarm model.

    Parameters
    ----------
    path : str or path
        A file written by :func:`write_model`.

    Returns
    -------
    dict
        The parsed TOML: ``format``, ``version``, ``arm``, ``std``, ``identification``.

    Raises
    ------
    ValueError
        For a file that cannot be read, is not TOML, or is not a controlarm model.
    """
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ValueError(f"cannot read the model {str(p)!r}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not TOML ({exc})") from None
    if doc.get("format") != FORMAT or not isinstance(doc.get("arm"), dict):
        raise ValueError(f"{p}: not a controlarm model (format = {doc.get('format')!r})")
    kind = doc["arm"].get("kind")
    if kind not in ("planar", "urdf"):
        raise ValueError(f"{p}: [arm] kind must be 'planar' or 'urdf', got {kind!r}")
    return doc


def load_model(
    path: str | os.PathLike, *, urdf: str | os.PathLike | None = None, name: str = "arm"
) -> RigidArm:
    """The arm a model file describes.

    Parameters
    ----------
    path : str or path
        A file written by :func:`write_model`.
    urdf : str or path, optional
        For a chain: the URDF whose link values the file overrides (default
        the file's ``urdf``, relative to the model file's directory).
    name : str
        The arm's system name.

    Returns
    -------
    RigidArm
        :func:`~controlarm.planar_arm` of the ``[arm]`` table's
        :class:`~controlarm.ArmParams`, or :func:`~controlarm.urdf_arm` of the
        URDF with the file's friction and per-link masses, centres of mass and
        inertias.
    """
    doc = read_model(path)
    table = {k: v for k, v in doc["arm"].items() if k != "kind"}
    if doc["arm"]["kind"] == "planar":
        if "b" in table:  # the block's name for the viscous friction
            table["friction"] = table.pop("b")
        try:
            return planar_arm(ArmParams(**table), name=name)
        except TypeError as exc:
            raise ValueError(f"{path}: [arm] {exc}") from None
    source = urdf if urdf is not None else table.get("urdf")
    if source is None:
        raise ValueError(f"{path}: a urdf model needs its URDF (urdf= or the file's 'urdf' key)")
    source = Path(path).parent / source if urdf is None else Path(source)
    friction = {k: table[k] for k in _DRY if k in table}
    base = urdf_arm(  # the chain's ends: older files have none (the URDF's own)
        source,
        name=name,
        gravity=table["gravity"],
        payload=table["payload"],
        base_link=table.get("base_link"),
        tip_link=table.get("tip_link"),
    )
    links = table.get("links", {})
    missing = [link for link in base.link_names if link not in links]
    if missing:
        raise ValueError(f"{path}: no [arm.links.{missing[0]}] table for the URDF's link")
    bodies = []
    for link in base.link_names:
        v = links[link]
        i6 = np.asarray(v["inertia"], float)
        Ic = i6[[0, 1, 2, 1, 3, 4, 2, 4, 5]].reshape(3, 3)
        bodies.append(LinkInertia(float(v["mass"]), np.asarray(v["com"], float), Ic))
    chain = dataclasses.replace(base.chain, bodies=tuple(bodies))
    values = friction_values(chain, b=table["friction"], **friction)
    motor, joints = joint_values(
        chain,
        rotor_inertia=table.get("rotor_inertia", 0.0),
        gear_ratio=table.get("gear_ratio", 1.0),
    )
    return UrdfArm(
        chain, table["gravity"], table["payload"], name, friction=values | motor, joints=joints
    )
