"""Physical parameters of a serial planar arm."""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field, fields
from typing import Any

import numpy as np

from .._validation import did_you_mean
from ._friction import (
    DEFAULT_SMOOTHING_VELOCITY,
    DEFAULT_STRIBECK_VELOCITY,
    DRY_BOUNDS,
    DRY_KEYS,
    check_dry,
)

__all__ = ["PARAM_BOUNDS", "ArmParams"]

PARAM_BOUNDS: dict[str, tuple[float, bool]] = {
    "m": (0.0, True),
    "L": (0.0, True),
    "J": (0.0, False),
    "b": (0.0, False),
    "payload": (0.0, False),
    **DRY_BOUNDS,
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


def _per_joint(name: str, value: Any, n: int, *, positive: bool = False) -> tuple[float, ...]:
    """A per-link field given per link or as one scalar for every link, checked."""
    scalar = np.ndim(value) == 0 and not isinstance(value, str | bytes)  # "1" is no number
    values = _per_link(name, (value,) * n if scalar else value, positive=positive)
    if len(values) != n:
        raise ValueError(
            f"{name} must have {n} entries (one per link, as lengths), got {len(values)}"
        )
    return values


def _uniform(values: tuple[float, ...]) -> float | tuple[float, ...]:
    """One value for a field equal on every link (it then follows the link count)."""
    return values[0] if len(set(values)) == 1 else values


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
    coulomb : sequence of float or float
        Coulomb (sliding) friction level at each joint, N m (>= 0); a scalar
        applies to every joint. Default 0.
    static : sequence of float or float, optional
        Static (breakaway) friction level at each joint, N m (>= ``coulomb``);
        default equal to ``coulomb`` (no Stribeck effect).
    stribeck_velocity : sequence of float or float
        Stribeck velocity ``v_s`` at each joint, rad/s (> 0): the dry friction
        is ``coulomb + (static - coulomb) exp(-(qd / v_s)**2)`` in the
        direction opposing the motion. Default 0.1 rad/s.
    smoothing_velocity : sequence of float or float
        Width ``eps`` of the smooth form, rad/s (> 0): ``sign(qd)`` is
        ``tanh(qd / eps)`` in the arm's block (the tuner, python-control,
        ``simulate(..., friction="smooth")``). Default 0.01 rad/s.

    Notes
    -----
    Joint friction is ``b qd + (F_c + (F_s - F_c) exp(-(qd/v_s)^2)) sign(qd)``
    with ``b`` = ``friction`` (viscous), ``F_c`` = ``coulomb`` and ``F_s`` =
    ``static`` (see :mod:`controlarm.arm._friction`). With every ``coulomb``
    and ``static`` zero (the default) the arm has no dry friction, and its
    model and block are exactly the viscous ones: no parameters
    ``coulomb``, ... and no zero terms. :func:`~controlarm.simulate`
    simulates an arm with dry friction by exact stick-slip unless told
    ``friction="smooth"``.

    Raises
    ------
    ValueError
        On a non-positive mass or length, a negative inertia, friction,
        coulomb or payload, ``static`` below ``coulomb``, a non-positive
        Stribeck or smoothing velocity, NaN or infinity, or per-link
        sequences of different lengths; the message names the field, the
        link and the value.

    Examples
    --------
    >>> from controlarm import ArmParams
    >>> p = ArmParams.paper()
    >>> p.n_links, p.masses
    (3, (1.0, 1.0, 1.0))
    >>> ArmParams(masses=[1, 2], lengths=[0.5, 0.4], inertias=[0.1, 0.1]).n_links
    2
    >>> p = ArmParams(masses=[1], lengths=[0.5], inertias=[0.05], coulomb=[0.8], static=[1.0])
    >>> p.has_dry_friction, p.stribeck_velocity
    (True, (0.1,))
    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    inertias: tuple[float, ...]
    _: KW_ONLY
    gravity: float = 9.81
    friction: tuple[float, ...] | float = 0.0
    payload: float = 0.0
    coulomb: tuple[float, ...] | float = 0.0
    static: tuple[float, ...] | float | None = None
    stribeck_velocity: tuple[float, ...] | float = DEFAULT_STRIBECK_VELOCITY
    smoothing_velocity: tuple[float, ...] | float = DEFAULT_SMOOTHING_VELOCITY
    _n: int = field(init=False, repr=False, compare=False, default=0)

    def __post_init__(self) -> None:
        lengths = _per_link("lengths", self.lengths, positive=True)
        n = len(lengths)
        if n < 1:
            raise ValueError("lengths must have at least one entry (one per link), got none")
        masses = _per_link("masses", self.masses, positive=True)
        inertias = _per_link("inertias", self.inertias, positive=False)
        friction = _per_joint("friction", self.friction, n)  # a scalar applies to every joint
        for label, seq in (("masses", masses), ("inertias", inertias)):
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
            *self._dry(n).items(),
            ("_n", n),
        ):
            object.__setattr__(self, name, value)

    def _dry(self, n: int) -> dict[str, tuple[float, ...]]:
        """The dry-friction fields as per-link tuples, checked."""
        coulomb = _per_joint("coulomb", self.coulomb, n)
        static = coulomb if self.static is None else _per_joint("static", self.static, n)
        vs = _per_joint("stribeck_velocity", self.stribeck_velocity, n, positive=True)
        eps = _per_joint("smoothing_velocity", self.smoothing_velocity, n, positive=True)
        check_dry(np.array(coulomb), np.array(static), np.array(vs), np.array(eps))
        return dict(zip(DRY_KEYS, (coulomb, static, vs, eps), strict=True))

    @property
    def has_dry_friction(self) -> bool:
        """Whether some joint has dry friction (a ``coulomb`` or ``static`` above zero)."""
        return any(v > 0 for v in (*self.coulomb, *self.static))  # type: ignore[misc]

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
        for key in ("friction", *DRY_KEYS):  # tuples once validated (the fields take scalars)
            if key not in changes:
                values[key] = _uniform(values[key])  # a uniform value follows the link count
        if "static" not in changes and self.static == self.coulomb:
            values["static"] = None  # static defaulted to coulomb: it follows coulomb
        values.update(changes)
        return ArmParams(**values)

    def as_vectors(self) -> dict[str, np.ndarray]:
        """Values as the arm block's parameters: ``m``, ``L``, ``J``, ``b``, ``payload``, ``g``,
        then, for an arm with dry friction (:attr:`has_dry_friction`), ``coulomb``,
        ``static``, ``stribeck_velocity`` and ``smoothing_velocity``."""
        out = {
            "m": np.array(self.masses),
            "L": np.array(self.lengths),
            "J": np.array(self.inertias),
            "b": np.array(self.friction),
            "payload": np.array([self.payload]),
            "g": np.array([self.gravity]),
        }
        if self.has_dry_friction:
            out.update({key: np.array(getattr(self, key)) for key in DRY_KEYS})
        return out
