"""Settings of a tuning problem: TOML files and dotted overrides (``requirements.undershoot``)."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from .._validation import did_you_mean
from ..arm import RigidArm
from ..simulation import Sensors, Timing
from ._gains import Bounds
from ._options import OWNER, SolverOptions
from ._scenarios import Scenario
from ._uncertainty import Uncertainty

__all__ = ["changed_fields", "read_settings", "scenarios_from_tables"]

_SECTIONS = ("arm", "requirements", "bounds", "solver", "uncertainty", "sensors", "timing")
_TOP = (
    "controller",
    "model",
    "urdf",
    "urdf_tip_link",
    "gravity_compensation",
    "anti_windup",
    "reference",
    "reference_time",
    "derivative",
    "sample_time",
    "tunable",
    "fis_radius",
    "fis_symmetric",
)
_SCENARIO_ARM = ("payload", "mass_scale")
_EFFECTS = {"sensors": Sensors, "timing": Timing}  # a sampled loop's, in [sensors], [timing]
_SCENARIO_TRAJECTORY = ("waypoints", "times", "v_max", "a_max", "profile")


def read_settings(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration into dotted settings (``{"requirements.undershoot": 10}``)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ValueError(f"config file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"config file {str(path)!r} is a directory") from None
    except UnicodeDecodeError:
        raise ValueError(f"config file {str(path)!r} is not a text file") from None
    except OSError as exc:
        raise ValueError(f"config file {str(path)!r} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    settings: dict[str, Any] = {}
    for key, value in data.items():
        if key == "uncertainty" and not isinstance(value, dict):  # a number: uniform
            settings[key] = value
        elif key in _SECTIONS:
            if not isinstance(value, dict):
                raise ValueError(f"config [{key}] must be a table")
            for k, v in value.items():
                settings[f"{key}.{k}"] = v
        elif key == "scenarios" or key in _TOP:
            settings[key] = value
        else:
            known = sorted([*_SECTIONS, "scenarios", *_TOP])
            raise ValueError(f"config: unknown key {key!r}{did_you_mean(key, known)}")
    return settings


def scenarios_from_tables(tables: Any, arm: RigidArm) -> tuple[Scenario, ...]:
    """Scenarios from TOML tables; ``payload`` and ``mass_scale`` change the scenario's arm.

    ``payload`` is the scenario arm's payload at the tip, kg; in a table that holds a
    position (one with ``disturbance``, or with neither ``amplitude`` nor ``waypoints``)
    it is the mass picked up at the tip at t = 0 (:attr:`Scenario.payload
    <controlarm.tune.Scenario.payload>`: the loop starts at rest at ``initial`` on the arm
    without it; for a step from rest the two are the same run); ``mass_scale``
    multiplies every link's mass, and a chain's inertias with them (a
    heavier body of the same shape; the planar arm's ``J`` stays, as its
    point masses carry the mass). ``waypoints`` (a list of joint-angle lists), with
    ``times`` or ``v_max`` and ``a_max`` and optionally ``profile``, is the scenario's
    trajectory (:func:`controlarm.waypoints`).
    """
    if not isinstance(tables, list) or not all(isinstance(s, dict) for s in tables):
        raise ValueError("config [[scenarios]] must be an array of tables")
    known = {f.name for f in fields(Scenario)} - {"arm", "reference"}
    extras = {*_SCENARIO_ARM, *_SCENARIO_TRAJECTORY}
    built = []
    for k, table in enumerate(tables):
        s = dict(table)
        bad = set(s) - known - extras
        if bad:
            raise ValueError(
                f"scenario {k + 1}: unknown key(s) {sorted(bad)}; known: {sorted(known | extras)}"
            )
        s.setdefault("name", f"scenario {k + 1}")
        path = {key: s.pop(key) for key in _SCENARIO_TRAJECTORY if key in s}
        if path:
            s["reference"] = _trajectory(k, path)
        holds = "disturbance" in s or not ({"amplitude", "reference"} & set(s))
        if "payload" in s and holds:  # picked up at t = 0 while holding ``initial``
            s["payload"] = _number(k, "payload", s["payload"], 0.0, "positive")
        own = arm
        if ("payload" in s and not holds) or "mass_scale" in s:
            carried = s.pop("payload", arm.payload) if not holds else arm.payload
            payload = _number(k, "payload", carried, 0.0, "non-negative")
            scale = _number(k, "mass_scale", s.pop("mass_scale", 1.0), 0.0, "positive")
            inertia = 1.0 if arm.kind == "planar" else scale
            own = arm.scaled(mass=scale, inertia=inertia, payload=payload - arm.payload)
        built.append(Scenario(**s, arm=own if own != arm else None))
    return tuple(built)


def _trajectory(k: int, path: dict[str, Any]) -> Any:
    """A scenario table's ``waypoints`` (and ``times``, ``v_max``, ...) as a Reference."""
    from ..controllers import waypoints

    if "waypoints" not in path:
        raise ValueError(
            f"scenario {k + 1}: {sorted(path)} describe a trajectory, which needs waypoints"
        )
    try:
        return waypoints(path.pop("waypoints"), **path)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"scenario {k + 1}: waypoints: {exc}") from None


def _number(k: int, key: str, value: Any, low: float, words: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and (x > low if words == "positive" else x >= low)):
        raise ValueError(f"scenario {k + 1}: {key} must be a {words} number, got {value!r}")
    return x


def changed_fields(problem: Any, changes: Mapping[str, Any]) -> dict[str, Any]:
    """The fields of a problem that dotted overrides (``{"requirements.undershoot": 10}``)
    change, with their new values; every key and value checked."""
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    names = {f.name for f in fields(problem)}
    for key, value in changes.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise ValueError(f"unknown setting {key!r}{did_you_mean(head, names)}")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    for head, sub in nested.items():
        obj = getattr(problem, head)
        if head == "uncertainty":  # "uncertainty = 0" first, then its fields
            given = top.pop("uncertainty", obj)
            if isinstance(given, int | float) and not isinstance(given, bool):
                given = Uncertainty.uniform(given)
            none = Uncertainty(mass=0, length=0, com=0, inertia=0)
            obj = given if given is not None else none
        if head == "arm":  # a planar arm's fields are its ArmParams'
            obj = getattr(obj, "arm_params", obj)
        if head in _EFFECTS and obj is None:  # none yet: the fields given over the defaults
            obj = _EFFECTS[head]()
        if not hasattr(obj, "__dataclass_fields__"):
            raise ValueError(f"setting {head!r} has no fields")
        if head == "solver":  # flat names, or by concern ("solver.search.seed")
            sub = _solver_keys(sub)
        known = set(SolverOptions.keys()) if head == "solver" else _init_names(obj)
        for k in sub:
            if k not in known and not isinstance(obj, Bounds):  # bounds: checked by name
                raise ValueError(f"unknown setting '{head}.{k}'{did_you_mean(k, known)}")
        top[head] = obj.replace(**sub) if head == "arm" else replace(obj, **sub)
    return top


def _init_names(obj: Any) -> set[str]:
    return {f.name for f in fields(obj) if f.init}


def _solver_keys(sub: dict[str, Any]) -> dict[str, Any]:
    """``{"search.seed": 3}`` as ``{"seed": 3}``: every option's name is unique across concerns."""
    flat: dict[str, Any] = {}
    for k, v in sub.items():
        concern, dot, name = k.partition(".")
        if dot:
            if OWNER.get(name) != concern:
                raise ValueError(f"unknown setting 'solver.{k}'")
            k = name
        flat[k] = v
    return flat
