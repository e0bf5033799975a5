"""Physical parameters of a serial planar arm."""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field, fields
from typing import Any

import numpy as np

from .._validation import as_joint_values, did_you_mean
from ._friction import (
    DEFAULT_SMOOTHING_VELOCITY,
    DEFAULT_STRIBECK_VELOCITY,
    DRY_BOUNDS,
    DRY_KEYS,
    check_dry,
)
from ._limits import check_limits
from ._motor import INERTIA_KEYS, LIMIT_KEYS, MOTOR_BOUNDS, check_motor, motor_level

__all__ = ["PARAM_BOUNDS", "ArmParams"]

PARAM_BOUNDS: dict[str, tuple[float, bool]] = {
    "m": (0.0, True),
    "L": (0.0, True),
    "J": (0.0, False),
    "b": (0.0, False),
    "payload": (0.0, False),
    **DRY_BOUNDS,
    **MOTOR_BOUNDS,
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


def _per_joint_any(name: str, value: Any, n: int) -> tuple[float, ...]:
    """A per-joint field that may hold ``inf`` (none) or NaN (unknown): converted, sized;
    the field's own check (:func:`~._motor.check_motor`, ...) judges the values."""
    return tuple(float(v) for v in as_joint_values(name, value, n, allow_nan=True))


_MOTOR_FIELDS = ("rotor_inertia", "gear_ratio", "torque_constant", *LIMIT_KEYS)
_LIMIT_FIELDS = ("q_min", "q_max", "qd_max", "stop_stiffness", "stop_damping")
_PER_JOINT = ("friction", *DRY_KEYS, *_MOTOR_FIELDS, *_LIMIT_FIELDS)
"""The fields given per joint or as one value for every joint."""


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
    rotor_inertia : sequence of float or float
        Rotor inertia ``J_m`` of each joint's motor, kg m^2, motor side (>= 0):
        the joint sees ``N^2 J_m`` added to the mass matrix's diagonal.
        Default 0.
    gear_ratio : sequence of float or float
        Gear ratio ``N`` of each joint (> 0; motor turns per joint turn).
        Default 1.
    torque_constant : sequence of float or float, optional
        Motor torque constant ``K_t``, N m/A (> 0): a joint torque ``tau``
        takes the current ``tau / (N K_t)``. Default None (unknown).
    motor_max_torque : sequence of float or float
        Peak (stall) torque of each motor, N m, motor side (> 0; ``inf``:
        none, the default): the joint receives at most ``N`` times it.
    motor_max_speed : sequence of float or float
        No-load speed of each motor, rad/s, motor side (> 0; ``inf``: none,
        the default): the torque available falls linearly with the motor
        speed ``N qd`` (see :mod:`controlarm.arm._motor` for the law).
    q_min, q_max : sequence of float or float
        Joint position limits, rad (default ``-inf``, ``inf``: none): hard
        stops in ``simulate(..., joint_limits="stop")``
        (:mod:`controlarm.arm._limits`).
    qd_max : sequence of float or float
        Joint velocity limits, rad/s (> 0; default ``inf``), checked by
        :func:`~controlarm.arm._limits.limit_violations`.
    stop_stiffness, stop_damping : sequence of float or float, optional
        The stops' stiffness, N m/rad (> 0), and damping, N m s/rad (>= 0);
        default None: from the joint's inertia, critically damped at 50 Hz.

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
    rotor_inertia: tuple[float, ...] | float = 0.0
    gear_ratio: tuple[float, ...] | float = 1.0
    torque_constant: tuple[float, ...] | float | None = None
    motor_max_torque: tuple[float, ...] | float = math.inf
    motor_max_speed: tuple[float, ...] | float = math.inf
    q_min: tuple[float, ...] | float = -math.inf
    q_max: tuple[float, ...] | float = math.inf
    qd_max: tuple[float, ...] | float = math.inf
    stop_stiffness: tuple[float, ...] | float | None = None
    stop_damping: tuple[float, ...] | float | None = None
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
            *self._motor(n).items(),
            *self._limits(n).items(),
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

    def _motor(self, n: int) -> dict[str, tuple[float, ...]]:
        """The motor fields as per-link tuples, checked."""
        out = {
            key: None if value is None else _per_joint_any(key, value, n)
            for key, value in ((key, getattr(self, key)) for key in _MOTOR_FIELDS)
        }  # a torque constant not given stays None (unknown)
        check_motor({key: np.array(v) for key, v in out.items() if v is not None})
        return out  # type: ignore[return-value]

    def _limits(self, n: int) -> dict[str, tuple[float, ...]]:
        """The joint-limit fields as per-link tuples, checked."""
        out = {
            key: None if value is None else _per_joint_any(key, value, n)
            for key, value in ((key, getattr(self, key)) for key in _LIMIT_FIELDS)
        }  # stops not given stay None (the defaults, from the joint's inertia)
        check_limits(np.array(out["q_min"]), np.array(out["q_max"]))
        rules = (
            ("qd_max", True, True),
            ("stop_stiffness", True, False),
            ("stop_damping", False, False),
        )
        for key, strict, infinite in rules:
            for i, v in enumerate(out[key] or ()):
                low = v <= 0 if strict else v < 0
                if math.isnan(v) or low or (math.isinf(v) and not infinite):
                    what = ("positive" if strict else "non-negative") + (
                        " (inf: none)" if infinite else " and finite"
                    )
                    raise ValueError(f"{key}[{i}] (link {i + 1}) must be {what}, got {v}")
        return out  # type: ignore[return-value]

    @property
    def motor_level(self) -> int:
        """What the motors add to the model: 0 nothing, 1 the rotors' reflected inertia,
        2 that and a torque limit (see :func:`~controlarm.arm._motor.motor_level`)."""
        return motor_level({key: getattr(self, key) for key in (*INERTIA_KEYS, *LIMIT_KEYS)})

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
        for key in _PER_JOINT:  # tuples once validated (the fields take scalars)
            if key not in changes and values[key] is not None:
                values[key] = _uniform(values[key])  # a uniform value follows the link count
        if "static" not in changes and self.static == self.coulomb:
            values["static"] = None  # static defaulted to coulomb: it follows coulomb
        values.update(changes)
        return ArmParams(**values)

    def as_vectors(self) -> dict[str, np.ndarray]:
        """Values as the arm block's parameters: ``m``, ``L``, ``J``, ``b``, ``payload``, ``g``,
        then, for an arm with dry friction (:attr:`has_dry_friction`), ``coulomb``,
        ``static``, ``stribeck_velocity`` and ``smoothing_velocity``; then, with rotor
        inertia or a motor limit (:attr:`motor_level` 1 or 2), ``rotor_inertia`` and
        ``gear_ratio``, and with a motor limit ``motor_max_torque`` and
        ``motor_max_speed``."""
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
        level = self.motor_level
        keys = (INERTIA_KEYS if level >= 1 else ()) + (LIMIT_KEYS if level >= 2 else ())
        out.update({key: np.array(getattr(self, key)) for key in keys})
        return out
