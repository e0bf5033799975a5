"""Physical parameters of a serial planar arm."""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field, fields
from typing import Any

import numpy as np

from .._validation import did_you_mean

__all__ = ["PARAM_BOUNDS", "ArmParams"]

PARAM_BOUNDS: dict[str, tuple[float, bool]] = {
    "m": (0.0, True),
    "L": (0.0, True),
    "J": (0.0, False),
    "b": (0.0, False),
    "payload": (0.0, False),
}
"""Bounds ``(minimum, strict)`` of the arm block's parameters, as ArmParams checks them.

Overrides through ``params=`` are held to the same bounds (``g`` is any finite value).
"""


def _per_link(name: str, value: Any, *, positive: bool) -> tuple[float, ...]:
    # value is the user's input, anything: what is not a sequence of numbers is reported
    if isinstance(value, str | bytes):
        # a string iterates over its characters: "111" would be three 1.0 masses
        raise ValueError(f"{name} must be a sequence of numbers, one per link, got {value!r}")
    try:
        values = tuple(float(v) for v in value)
    except TypeError:
        raise ValueError(
            f"{name} must be a sequence with one value per link, got {value!r}"
        ) from None
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise ValueError(f"{name}[{i}] (link {i + 1}) must be finite, got {v}")
        if positive and v <= 0:
            raise ValueError(f"{name}[{i}] (link {i + 1}) must be positive, got {v}")
        if not positive and v < 0:
            raise ValueError(f"{name}[{i}] (link {i + 1}) must be non-negative, got {v}")
    return values


@dataclass(frozen=True)
class ArmParams:
    """Parameters of a serial planar arm moving in a vertical plane.

    Link ``i`` has length ``lengths[i]`` and a point mass ``masses[i]`` at its
    distal end; its rotational inertia ``inertias[i]`` enters the kinetic
    energy as ``1/2 J_i (qd_1 + ... + qd_i)**2``. Joint angles are relative,
    ``q[0]`` measured from the horizontal; gravity acts along ``-y``. The
    number of links is ``len(lengths)``.

    Parameters
    ----------
    masses : sequence of float
        Point mass at the end of each link, kg (> 0).
    lengths : sequence of float
        Link lengths, m (> 0).
    inertias : sequence of float
        Rotational inertia of each link, kg m^2 (>= 0).
    gravity : float
        Gravitational acceleration, m/s^2 (finite; 0 for a horizontal arm).
    friction : sequence of float or float
        Viscous friction at each joint, N m s/rad (>= 0); a scalar applies to
        every joint. Default 0.
    payload : float
        Extra point mass at the tip, kg (>= 0). Default 0.

    Raises
    ------
    ValueError
        On a non-positive mass or length, a negative inertia, friction or
        payload, NaN or infinity, or per-link sequences of different lengths;
        the message names the field, the link and the value.

    Examples
    --------
    >>> from controlarm import ArmParams
    >>> p = ArmParams.paper()
    >>> p.n_links, p.masses
    (3, (1.0, 1.0, 1.0))
    >>> ArmParams(masses=[1, 2], lengths=[0.5, 0.4], inertias=[0.1, 0.1]).n_links
    2
    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    inertias: tuple[float, ...]
    _: KW_ONLY
    gravity: float = 9.81
    friction: tuple[float, ...] | float = 0.0
    payload: float = 0.0
    _n: int = field(init=False, repr=False, compare=False, default=0)

    def __post_init__(self) -> None:
        lengths = _per_link("lengths", self.lengths, positive=True)
        n = len(lengths)
        if n < 1:
            raise ValueError("lengths must have at least one entry (one per link), got none")
        masses = _per_link("masses", self.masses, positive=True)
        inertias = _per_link("inertias", self.inertias, positive=False)
        given = self.friction  # a scalar applies to every joint
        friction = _per_link(
            "friction", (given,) * n if np.ndim(given) == 0 else given, positive=False
        )
        for label, seq in (("masses", masses), ("inertias", inertias), ("friction", friction)):
            if len(seq) != n:
                raise ValueError(
                    f"{label} must have {n} entries (one per link, as lengths), got {len(seq)}"
                )
        try:
            gravity = float(self.gravity)
            payload = float(self.payload)
        except (TypeError, ValueError):
            raise ValueError(
                f"gravity and payload must be numbers, got {self.gravity!r}, {self.payload!r}"
            ) from None
        if not math.isfinite(gravity):
            raise ValueError(f"gravity must be finite, got {gravity}")
        if not math.isfinite(payload) or payload < 0:
            raise ValueError(f"payload must be finite and non-negative, got {payload}")
        for name, value in (
            ("masses", masses),
            ("lengths", lengths),
            ("inertias", inertias),
            ("friction", friction),
            ("gravity", gravity),
            ("payload", payload),
            ("_n", n),
        ):
            object.__setattr__(self, name, value)

    @property
    def n_links(self) -> int:
        """Number of links."""
        return self._n

    @classmethod
    def paper(cls) -> ArmParams:
        """Table 2 of the paper: 1 kg, 0.5 m and 0.5 kg m^2 per link, g = 9.81."""
        return cls(
            masses=(1.0, 1.0, 1.0),
            lengths=(0.5, 0.5, 0.5),
            inertias=(0.5, 0.5, 0.5),
            gravity=9.81,
        )

    def replace(self, **changes: object) -> ArmParams:
        """Return a copy with some fields changed (validated again)."""
        known = {f.name for f in fields(self) if f.init}
        for key in changes:
            if key not in known:
                raise ValueError(f"unknown ArmParams field {key!r}{did_you_mean(key, known)}")
        values = {name: getattr(self, name) for name in known}
        friction = self.friction  # a tuple once validated (the field also takes a scalar)
        if "friction" not in changes and isinstance(friction, tuple) and len(set(friction)) == 1:
            values["friction"] = friction[0]  # uniform friction follows the link count
        values.update(changes)
        return ArmParams(**values)

    def as_vectors(self) -> dict[str, np.ndarray]:
        """Values as the arm block's parameters: ``m``, ``L``, ``J``, ``b``, ``payload``, ``g``."""
        return {
            "m": np.array(self.masses),
            "L": np.array(self.lengths),
            "J": np.array(self.inertias),
            "b": np.array(self.friction),
            "payload": np.array([self.payload]),
            "g": np.array([self.gravity]),
        }
