"""The experiments of a tuning problem: a step per link on an arm, and the arm's variants."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arm import ArmParams, UrdfArm, planar_arm

__all__ = ["ArmVariant", "Scenario", "arm_system", "arm_values", "urdf_step"]


@dataclass(frozen=True)
class ArmVariant:
    """A URDF arm with other physical parameters: the same block, other values.

    A scenario of a URDF problem (a heavier or lighter arm, a payload) and a
    Monte Carlo draw keep the arm's kinematics and change its block
    parameters (``m``, ``c``, ``I``, ``b``, ``payload``, ``g``; see
    :func:`~controlarm.urdf_arm`).

    Parameters
    ----------
    arm : UrdfArm
    values : tuple of (str, tuple of float)
        The parameters that differ, by key without the block name.
    name : str
    """

    arm: UrdfArm
    values: tuple[tuple[str, tuple[float, ...]], ...] = ()
    name: str = "variant"

    @classmethod
    def of(cls, arm: UrdfArm, values: Mapping[str, Any], name: str = "variant") -> ArmVariant:
        """The variant with ``values`` (arrays by key) in place of the arm's own."""
        items = tuple((k, tuple(float(x) for x in np.ravel(v))) for k, v in values.items())
        return cls(arm, items, name)

    @classmethod
    def scaled(
        cls, arm: UrdfArm, factor: float, payload: float = 0.0, name: str = "variant"
    ) -> ArmVariant:
        """Every link's mass and inertia times ``factor`` and ``payload`` kg more at the tip."""
        th = arm.theta_values()
        vals = {"m": th["m"] * factor, "I": th["I"] * factor, "payload": th["payload"] + payload}
        return cls.of(arm, vals, name)

    @property
    def n_links(self) -> int:
        return self.arm.n_links


def _is_urdf(arm: Any) -> bool:
    return isinstance(arm, UrdfArm | ArmVariant)


def arm_system(arm: ArmParams | UrdfArm | ArmVariant) -> Any:
    """The arm block of a problem's or a scenario's arm (named ``"arm"``)."""
    if isinstance(arm, ArmParams):
        return planar_arm(arm)
    return arm.arm if isinstance(arm, ArmVariant) else arm


def arm_values(arm: ArmParams | UrdfArm | ArmVariant) -> dict[str, np.ndarray]:
    """The arm block's parameter values, keyed ``"arm.<key>"``."""
    if isinstance(arm, ArmParams):
        return {f"arm.{k}": np.asarray(v, float) for k, v in arm.as_vectors().items()}
    base = arm.arm if isinstance(arm, ArmVariant) else arm
    vals = {f"arm.{k}": v for k, v in base.theta_values().items()}
    if isinstance(arm, ArmVariant):
        vals.update({f"arm.{k}": np.array(v) for k, v in arm.values})
    return vals


def urdf_step(arm: UrdfArm) -> Scenario:
    """The default step of a URDF arm, within its joint limits: from 0 (or the middle of
    the range where 0 is outside it) by ``min(0.5, range / 4)`` per joint, upwards unless
    that leaves the range."""
    lo, hi = np.asarray(arm.lower, float), np.asarray(arm.upper, float)
    finite = np.isfinite(lo) & np.isfinite(hi)  # continuous joints have no range
    mid = np.where(finite, 0.5 * (np.where(finite, lo, 0) + np.where(finite, hi, 0)), 0.0)
    q0 = np.where((lo <= 0) & (hi >= 0), 0.0, mid)
    span = np.where(finite, 0.25 * np.where(finite, hi - lo, 0.0), 0.5)
    amp = np.minimum(0.5, span)
    amp = np.where(q0 + amp <= hi, amp, -amp)
    return Scenario(amplitude=tuple(amp), initial=tuple(q0), name="step")


@dataclass(frozen=True)
class Scenario:
    """One step experiment: an arm, a step per link, a weight.

    Parameters
    ----------
    amplitude : tuple of float
        Step of each joint at t = 0, rad, from rest at ``initial``.
    initial : tuple of float
        Initial joint angles, rad.
    arm : ArmParams, ArmVariant or None
        The arm in this scenario (None: the problem's arm; an
        :class:`ArmVariant` of a URDF problem's arm), e.g. with a
        payload or a 10 % heavier link.
    weight : float
        Weight of this scenario's objective in a sum.
    name : str
    """

    amplitude: tuple[float, ...] = (1.0, 1.0, 1.0)
    initial: tuple[float, ...] = (0.0, 0.0, 0.0)
    arm: ArmParams | ArmVariant | None = None
    weight: float = 1.0
    name: str = "step"

    def __post_init__(self) -> None:
        amp = tuple(float(a) for a in np.ravel(self.amplitude))
        init = tuple(float(a) for a in np.ravel(self.initial))
        if len(init) == 1 and len(amp) > 1:
            init = init * len(amp)
        if len(init) != len(amp):
            raise ValueError(
                f"scenario {self.name!r}: initial has {len(init)} entries, amplitude {len(amp)}"
            )
        if any(a == 0 or not math.isfinite(a) for a in amp):
            raise ValueError(
                f"scenario {self.name!r}: every step amplitude must be finite and non-zero, "
                f"got {amp}"
            )
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise ValueError(f"scenario {self.name!r}: weight must be positive, got {self.weight}")
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "initial", init)
