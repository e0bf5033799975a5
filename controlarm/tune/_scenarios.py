"""The experiments of a tuning problem: a step per link on an arm.

A scenario's arm is an arm (a :class:`~controlarm.RigidArm`, typically the
problem's arm :meth:`~controlarm.RigidArm.scaled`, which shares its model):
the NLP builds one loop on the problem's arm and passes each scenario's
:meth:`~controlarm.RigidArm.theta_values` as that loop's arm parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import ArmParams, RigidArm, as_arm

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """One step experiment: an arm, a step per link, a weight.

    Parameters
    ----------
    amplitude : tuple of float
        Step of each joint at t = 0, rad, from rest at ``initial``.
    initial : tuple of float
        Initial joint angles, rad.
    arm : RigidArm, ArmParams or None
        The arm in this scenario (None: the problem's arm), e.g. the
        problem's arm :meth:`~controlarm.RigidArm.scaled` with a payload or
        10 % heavier links; it must share the problem's arm's model
        (:meth:`~controlarm.RigidArm.shares_model`). An ArmParams becomes
        its planar arm (:func:`~controlarm.arm.as_arm`).
    weight : float
        Weight of this scenario's objective in a sum.
    name : str
    """

    amplitude: tuple[float, ...] = (1.0, 1.0, 1.0)
    initial: tuple[float, ...] = (0.0, 0.0, 0.0)
    arm: RigidArm | ArmParams | None = None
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
        if self.arm is not None:
            object.__setattr__(self, "arm", as_arm(self.arm))

    @classmethod
    def default_for(cls, arm: RigidArm) -> Scenario:
        """The step a problem on ``arm`` takes unless told otherwise (named ``"step"``).

        Parameters
        ----------
        arm : RigidArm
            Its :meth:`~controlarm.RigidArm.default_step`: unit steps from 0
            for the planar arm, a step within the joint limits for a chain.

        Returns
        -------
        Scenario
        """
        initial, amplitude = arm.default_step()
        return cls(amplitude=amplitude, initial=initial, name="step")
