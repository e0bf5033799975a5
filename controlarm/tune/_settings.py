"""Settings of a tuning problem: TOML files and dotted overrides (``requirements.undershoot``)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from .._validation import did_you_mean
from ..arm import RigidArm
from ._scenarios import Scenario

__all__ = ["read_settings", "scenarios_from_tables"]

_SECTIONS = ("arm", "requirements", "bounds", "solver", "uncertainty")
_TOP = (
    "controller",
    "urdf",
    "urdf_tip_link",
    "gravity_compensation",
    "anti_windup",
    "reference",
    "reference_time",
    "derivative",
    "sample_time",
)
_SCENARIO_ARM = ("payload", "mass_scale")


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

    ``payload`` is the scenario arm's payload at the tip, kg; ``mass_scale``
    multiplies every link's mass, and a chain's inertias with them (a
    heavier body of the same shape; the planar arm's ``J`` stays, as its
    point masses carry the mass).
    """
    if not isinstance(tables, list) or not all(isinstance(s, dict) for s in tables):
        raise ValueError("config [[scenarios]] must be an array of tables")
    known = {f.name for f in fields(Scenario)} - {"arm"}
    built = []
    for k, table in enumerate(tables):
        s = dict(table)
        bad = set(s) - known - set(_SCENARIO_ARM)
        if bad:
            raise ValueError(
                f"scenario {k + 1}: unknown key(s) {sorted(bad)}; "
                f"known: {sorted(known | set(_SCENARIO_ARM))}"
            )
        s.setdefault("name", f"scenario {k + 1}")
        own = arm
        if "payload" in s or "mass_scale" in s:
            payload = _number(k, "payload", s.pop("payload", arm.payload), 0.0, "non-negative")
            scale = _number(k, "mass_scale", s.pop("mass_scale", 1.0), 0.0, "positive")
            inertia = 1.0 if arm.kind == "planar" else scale
            own = arm.scaled(mass=scale, inertia=inertia, payload=payload - arm.payload)
        built.append(Scenario(**s, arm=own if own != arm else None))
    return tuple(built)


def _number(k: int, key: str, value: Any, low: float, words: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and (x > low if words == "positive" else x >= low)):
        raise ValueError(f"scenario {k + 1}: {key} must be a {words} number, got {value!r}")
    return x
