"""What the model does not know: the family of arms that gains must hold on.

An :class:`Uncertainty` is a box of relative ranges, one factor per link and
parameter, and a payload range. A point of the box is a vector ``z`` in
``[-1, 1]^d`` (:meth:`Uncertainty.dimension`): each link's factor is
``1 + range * z``, the payload ``(z + 1) / 2`` times its range. The same box
drives the robust tuning's scenarios (its corners and the worst arms found
in it), the search for those worst arms and the certificate's sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arm import RigidArm

__all__ = ["Uncertainty"]

_FACTORS = ("mass", "length", "com", "inertia", "damping")


@dataclass(frozen=True, kw_only=True)
class Uncertainty:
    """Relative ranges of the arm's parameters, each link by its own, and a payload range.

    Parameters
    ----------
    mass, length, com, inertia, damping : float
        Each link's factor on its mass, length (the planar arm), centre of
        mass (a chain: the position of its centre in the body's frame),
        inertia and joint damping ranges over ``[1 - range, 1 + range]``,
        independently of the other links and parameters; 0 fixes it. A
        range that does not apply to the arm (``length`` on a chain,
        ``com`` on the planar arm) is ignored. Default: 10 % on masses,
        lengths, centres of mass and inertias, none on damping.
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

    mass: float = 0.1
    length: float = 0.1
    com: float = 0.1
    inertia: float = 0.1
    damping: float = 0.0
    payload: float = 0.0

    def __post_init__(self) -> None:
        for name in _FACTORS:
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool)
            if not (ok and math.isfinite(v) and 0 <= v < 0.5):
                raise ValueError(
                    f"uncertainty.{name} must be a relative range in [0, 0.5), got {v!r}"
                )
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

    # -- the box -----------------------------------------------------------------------
    def factors(self, arm: RigidArm) -> tuple[tuple[str, float], ...]:
        """The factors that apply to ``arm`` with a range above zero, in the order of ``z``."""
        own = arm.factors
        return tuple((f, getattr(self, f)) for f in _FACTORS if f in own and getattr(self, f))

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
        return arm.scaled(**kwargs, name=name)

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
            pc = "/".join(f"{100 * r * v:+.0f}" for v in z[k * n : (k + 1) * n])
            parts.append(f"{factor} {pc} %")
        if self.payload:
            parts.append(f"payload {0.5 * (z[-1] + 1) * self.payload:.3g} kg")
        return ", ".join(parts) if parts else "nominal"

    def text(self, arm: RigidArm | None = None) -> str:
        """The box in words, for reports: ``+-10 % on mass, length, inertia`` (with ``arm``,
        only the factors that apply to it)."""
        by: dict[float, list[str]] = {}
        own = _FACTORS if arm is None else arm.factors
        for f in _FACTORS:
            if getattr(self, f) and f in own:
                by.setdefault(getattr(self, f), []).append(f)
        parts = [f"+-{100 * r:g} % on {', '.join(names)}" for r, names in by.items()]
        if self.payload:
            parts.append(f"payload up to {self.payload:g} kg")
        return "; ".join(parts) if parts else "none"

    def _point(self, arm: RigidArm, z: Any) -> np.ndarray:
        d = self.dimension(arm)
        z = np.asarray(z, dtype=float).ravel()
        if z.size != d:
            raise ValueError(f"a point of this uncertainty box has {d} entries, got {z.size}")
        return np.clip(z, -1.0, 1.0)
