"""What the model does not know: the family of arms that gains must hold on.

An :class:`Uncertainty` is a box of relative ranges, one factor per link and
parameter (each range one for every link or one per link), and a payload
range; :meth:`Uncertainty.from_model` makes the box of an identified model
from its standard deviations. A point of the box is a vector ``z`` in
``[-1, 1]^d`` (:meth:`Uncertainty.dimension`): each link's factor is
``1 + range * z``, the payload ``(z + 1) / 2`` times its range. The same box
drives the robust tuning's scenarios (its corners and the worst arms found
in it), the search for those worst arms and the certificate's sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..arm import RigidArm

__all__ = ["Uncertainty"]

_FACTORS = ("mass", "length", "com", "inertia", "damping", "rotor_inertia")
_ROTOR = "rotor_inertia"  # not a factor of RigidArm.scaled: applied to the values here
_CAP = 0.45  # a model's range is capped below the box's limit of 0.5

Range = float | tuple[float, ...]
"""A relative range: one for every link, or one per link."""


def _range(name: str, v: Any) -> Range:
    """``v`` as a range (a float or a tuple of floats in ``[0, 0.5)``), else ValueError."""
    values = [v] if np.ndim(v) == 0 else list(np.ravel(np.asarray(v, dtype=object)))
    ok = bool(values)
    for x in values:
        good = isinstance(x, int | float | np.floating) and not isinstance(x, bool)
        ok = ok and good and math.isfinite(x) and 0 <= x < 0.5
    if not ok:
        raise ValueError(
            f"uncertainty.{name} must be a relative range in [0, 0.5), one value or one per "
            f"link, got {v!r}"
        )
    if np.ndim(v) == 0:
        return float(v)
    return tuple(float(x) for x in values)


@dataclass(frozen=True, kw_only=True)
class Uncertainty:
    """Relative ranges of the arm's parameters, each link by its own, and a payload range.

    Parameters
    ----------
    mass, length, com, inertia, damping, rotor_inertia : float or tuple of float
        Each link's factor on its mass, length (the planar arm), centre of
        mass (a chain: the position of its centre in the body's frame),
        inertia, joint damping and its motor's rotor inertia (``J_m``, the
        reflected ``N^2 J_m`` with it) ranges over ``[1 - range, 1 + range]``,
        independently of the other links and parameters; 0 fixes it. One
        range for every link, or one per link. A range that does not apply
        to the arm (``length`` on a chain, ``com`` on the planar arm,
        ``rotor_inertia`` on an arm without rotor inertia) is ignored.
        Default: 10 % on masses, lengths, centres of mass and inertias, none
        on damping and rotor inertia.
    payload : float
        A payload at the tip of up to this many kg is added (default 0).

    Raises
    ------
    ValueError
        For a range outside ``[0, 0.5)`` or a negative payload; the message
        names it.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune import Uncertainty
    >>> box = Uncertainty(mass=0.2, length=0.0, inertia=0.0)
    >>> box.dimension(controlarm.planar_arm())
    3
    >>> box.arm_at(controlarm.planar_arm(), [1.0, 0.0, -1.0]).theta_values()["m"]
    array([1.2, 1. , 0.8])
    """

    mass: Range = 0.1
    length: Range = 0.1
    com: Range = 0.1
    inertia: Range = 0.1
    damping: Range = 0.0
    rotor_inertia: Range = 0.0
    payload: float = 0.0

    def __post_init__(self) -> None:
        for name in _FACTORS:
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        p = self.payload
        if not (isinstance(p, int | float) and math.isfinite(p) and p >= 0):
            raise ValueError(f"uncertainty.payload must be non-negative kg, got {p!r}")

    @classmethod
    def uniform(cls, variation: float) -> Uncertainty | None:
        """Every mass, length, centre of mass and inertia within ``+-variation``; None for 0."""
        v = float(variation)
        if v == 0:
            return None
        return cls(mass=v, length=v, com=v, inertia=v)

    @classmethod
    def from_model(
        cls, model: str | Path | Mapping[str, Any], *, sigmas: float = 3.0, payload: float = 0.0
    ) -> Uncertainty:
        """The box of an identified model: ``sigmas`` standard deviations of each
        identified parameter, relative to its value, per link.

        Parameters
        ----------
        model : str, path or dict
            A model file written by :func:`controlarm.identify.write_model` (or its
            parsed tables, :func:`~controlarm.identify.read_model`).
        sigmas : float
            Half-width of the box in standard deviations (default 3).
        payload : float
            A payload range, kg (default 0).

        Returns
        -------
        Uncertainty
            Per link: ``mass`` and ``inertia`` (a chain: ``com`` too, and the
            largest relative deviation of its inertia's diagonal) from the
            ``[std]`` table, ``damping`` from the viscous friction's; lengths
            are known (0); ``rotor_inertia`` from its deviations where the
            model identified it (a ``rotor_inertia`` entry in ``[std]``). A
            parameter the data do not determine (a ``nan`` standard
            deviation: a planar arm's first rotor, grouped with the first
            link's inertia) keeps the blanket 10 %; every range is capped at
            45 % (the box's factors must stay positive).
        """
        from ..identify import read_model

        doc = read_model(model) if isinstance(model, str | Path) else dict(model)
        s = float(sigmas)
        if not (math.isfinite(s) and s > 0):
            raise ValueError(f"sigmas must be a positive number, got {sigmas!r}")
        arm, std = doc.get("arm", {}), doc.get("std", {})
        ranges = _chain_ranges(arm, std, s) if arm.get("kind") == "urdf" else {}
        if not ranges:  # the planar arm: its lengths are known
            ranges = {"length": 0.0, "com": 0.0}
            for key, table in (("mass", "masses"), ("inertia", "inertias")):
                ranges[key] = _per_link(s, std.get(table), arm.get(table, []))
        if arm.get("friction") is not None:
            ranges["damping"] = _per_link(s, std.get("friction"), arm["friction"], fallback=0.0)
        if std.get(_ROTOR) is not None and arm.get(_ROTOR) is not None:
            ranges[_ROTOR] = _per_link(s, std[_ROTOR], arm[_ROTOR])
        return cls(**ranges, payload=payload)

    # -- the box -----------------------------------------------------------------------
    def ranges(self, factor: str, n: int) -> np.ndarray:
        """The range of ``factor`` for each of ``n`` links, shape (n,)."""
        r = np.atleast_1d(np.asarray(getattr(self, factor), dtype=float))
        if r.size == 1:
            return np.full(n, float(r[0]))
        if r.size != n:
            raise ValueError(f"uncertainty.{factor} has {r.size} ranges for an arm of {n} links")
        return r

    def factors(self, arm: RigidArm) -> tuple[tuple[str, np.ndarray], ...]:
        """The factors that apply to ``arm`` with a range above zero, in the order of ``z``,
        each with its range per link."""
        own, n = _own_factors(arm), arm.n_links
        out = []
        for f in _FACTORS:
            if f in own:
                r = self.ranges(f, n)
                if np.any(r > 0):
                    out.append((f, r))
        return tuple(out)

    def dimension(self, arm: RigidArm) -> int:
        """Length of a point ``z`` of the box for ``arm``: a factor per link and
        parameter with a range, then the payload if it has one."""
        return len(self.factors(arm)) * arm.n_links + (1 if self.payload else 0)

    def arm_at(self, arm: RigidArm, z: Any, *, name: str | None = None) -> RigidArm:
        """The arm at the point ``z`` of the box (``z`` in ``[-1, 1]``, clipped)."""
        z = self._point(arm, z)
        n = arm.n_links
        kwargs: dict[str, Any] = {}
        for k, (factor, r) in enumerate(self.factors(arm)):
            kwargs[factor] = 1.0 + r * z[k * n : (k + 1) * n]
        if self.payload:
            kwargs["payload"] = 0.5 * (z[-1] + 1.0) * self.payload
        rotor = kwargs.pop(_ROTOR, None)
        out = arm.scaled(**kwargs, name=name)
        if rotor is None:
            return out
        values = out.theta_values()  # the rotors scaled alike: same model, other values
        values[_ROTOR] = values[_ROTOR] * rotor
        return out._with_values(values, out.name)

    def sample(self, arm: RigidArm, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` points drawn uniformly from the box, shape ``(count, d)``."""
        return rng.uniform(-1.0, 1.0, size=(int(count), self.dimension(arm)))

    def corners(self, arm: RigidArm) -> np.ndarray:
        """Structured corners of the box, shape ``(k, d)``: everything at its top (with the
        payload), everything at its bottom, and the two mixed corners where the masses go
        against the inertias and lengths (heavy and compact, light and spread)."""
        d, n = self.dimension(arm), arm.n_links
        if d == 0:
            return np.zeros((0, 0))
        out = [np.ones(d), -np.ones(d)]
        names = [f for f, _ in self.factors(arm)]
        if "mass" in names and len(names) > 1:
            mixed = -np.ones(d)
            k = names.index("mass")
            mixed[k * n : (k + 1) * n] = 1.0
            out += [mixed, -mixed]
        if self.payload:
            for c in out:
                c[-1] = 1.0 if c[0] > 0 else -1.0
        return np.array(out)

    def describe(self, arm: RigidArm, z: Any) -> str:
        """A point of the box in words: each factor per link in % (``mass +8/-3/+10 %``)."""
        z = self._point(arm, z)
        n = arm.n_links
        parts = []
        for k, (factor, r) in enumerate(self.factors(arm)):
            pc = "/".join(
                f"{100 * ri * v:+.0f}" for ri, v in zip(r, z[k * n : (k + 1) * n], strict=True)
            )
            parts.append(f"{factor} {pc} %")
        if self.payload:
            parts.append(f"payload {0.5 * (z[-1] + 1) * self.payload:.3g} kg")
        return ", ".join(parts) if parts else "nominal"

    def text(self, arm: RigidArm | None = None) -> str:
        """The box in words, for reports: ``+-10 % on mass, length, inertia`` (with ``arm``,
        only the factors that apply to it)."""
        by: dict[Range, list[str]] = {}
        own = _FACTORS if arm is None else _own_factors(arm)
        for f in _FACTORS:
            r = getattr(self, f)
            if np.any(np.asarray(r) > 0) and f in own:
                by.setdefault(r, []).append(f)
        parts = [f"+-{_percent(r)} % on {', '.join(names)}" for r, names in by.items()]
        if self.payload:
            parts.append(f"payload up to {self.payload:g} kg")
        return "; ".join(parts) if parts else "none"

    def _point(self, arm: RigidArm, z: Any) -> np.ndarray:
        d = self.dimension(arm)
        z = np.asarray(z, dtype=float).ravel()
        if z.size != d:
            raise ValueError(f"a point of this uncertainty box has {d} entries, got {z.size}")
        return np.clip(z, -1.0, 1.0)


def _own_factors(arm: RigidArm) -> tuple[str, ...]:
    """The factors of the box that apply to ``arm``: :meth:`RigidArm.scaled`'s, and
    ``rotor_inertia`` when its model has rotor inertia (a block parameter)."""
    rotor = (_ROTOR,) if _ROTOR in arm.theta_values() else ()
    return (*arm.factors, *rotor)


def _percent(r: Range) -> str:
    if isinstance(r, tuple) and len(set(r)) == 1:
        r = r[0]
    if isinstance(r, tuple):
        return "[" + ", ".join(f"{100 * x:.3g}" for x in r) + "]"
    return f"{100 * r:g}"


def _per_link(sigmas: float, std: Any, values: Any, *, fallback: float = 0.1) -> Range:
    """The relative range of each link's value (a planar arm's table: one per link)."""
    values = list(np.ravel(values))
    stds = list(np.ravel(std)) if std is not None else [math.nan] * len(values)
    if len(stds) != len(values):
        raise ValueError(f"the model's [std] has {len(stds)} entries for {len(values)} values")
    return tuple(
        _relative(sigmas, a, v, fallback=fallback) for a, v in zip(stds, values, strict=True)
    )


def _chain_ranges(arm: Mapping[str, Any], std: Mapping[str, Any], sigmas: float) -> dict[str, Any]:
    """A chain's ranges per link: mass, centre of mass and the diagonal of its inertia."""
    links = list(arm.get("links", {}))
    own = [arm["links"][k] for k in links]
    sd = [std.get("links", {}).get(k, {}) for k in links]
    diag = [0, 3, 5]  # ixx, iyy, izz of (ixx, ixy, ixz, iyy, iyz, izz)
    out: dict[str, Any] = {"length": 0.0}
    for key in ("mass", "com", "inertia"):
        ranges = []
        for v, d in zip(own, sd, strict=True):
            value, dev = v[key], d.get(key)
            if key == "inertia":
                value = np.take(value, diag)
                dev = None if dev is None else np.take(dev, diag)
            ranges.append(_relative(sigmas, dev, value))
        out[key] = tuple(ranges)
    return out


def _relative(sigmas: float, std: Any, value: Any, *, fallback: float = 0.1) -> float:
    """``sigmas * std / |value|`` (the largest over entries), capped; ``fallback`` where
    the data do not determine it (no or ``nan`` deviation)."""
    sd = np.abs(np.ravel(np.asarray(std if std is not None else math.nan, dtype=float)))
    v = np.abs(np.ravel(np.asarray(value, dtype=float)))
    if sd.size != v.size:
        sd = np.full(v.size, math.nan)
    if not np.all(np.isfinite(sd)):
        return fallback
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(v > 0, sigmas * sd / np.where(v > 0, v, 1.0), 0.0)
    return float(min(_CAP, np.max(rel))) if rel.size else 0.0
