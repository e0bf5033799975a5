"""The experiments of a tuning problem: a step per link, or a trajectory, on an arm.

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
from ..controllers import Reference
from ._tracking import reference_span

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """One experiment: an arm, a step per link (or a trajectory), a weight.

    Parameters
    ----------
    amplitude : tuple of float
        Step of each joint at t = 0, rad, from rest at ``initial``. With a
        ``reference``: its end minus its start (derived when left out).
    initial : tuple of float
        Initial joint angles, rad. With a ``reference``: its start (derived
        when left out).
    arm : RigidArm, ArmParams or None
        The arm in this scenario (None: the problem's arm), e.g. the
        problem's arm :meth:`~controlarm.RigidArm.scaled` with a payload or
        10 % heavier links; it must share the problem's arm's model
        (:meth:`~controlarm.RigidArm.shares_model`). An ArmParams becomes
        its planar arm (:func:`~controlarm.arm.as_arm`).
    weight : float
        Weight of this scenario's objective in a sum.
    name : str
    reference : Reference or None
        A trajectory the controller follows in this scenario instead of the
        problem's step or quintic move, in the NLP and in the verification,
        e.g. :func:`controlarm.waypoints`; the loop starts at rest at its
        start, and its objective is the error to it. Its
        :class:`~controlarm.tune.TrackingError` is checked, the step's shape
        (overshoot, undershoot, rise, settling) is not. Every joint must end
        somewhere other than where it starts (``amplitude`` normalises the
        progress). None (default): the step.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune import Scenario
    >>> move = controlarm.waypoints([[0.0], [1.0], [0.5]], times=[0.0, 1.0, 2.0])
    >>> sc = Scenario(reference=move, name="pick")
    >>> sc.initial, sc.amplitude
    ((0.0,), (0.5,))
    """

    amplitude: tuple[float, ...] = (1.0, 1.0, 1.0)
    initial: tuple[float, ...] = (0.0, 0.0, 0.0)
    arm: RigidArm | ArmParams | None = None
    weight: float = 1.0
    name: str = "step"
    reference: Reference | None = None

    def __post_init__(self) -> None:
        amp = tuple(float(a) for a in np.ravel(self.amplitude))
        init = tuple(float(a) for a in np.ravel(self.initial))
        if self.reference is not None:
            amp, init = self._from_reference(amp, init)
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

    def _from_reference(
        self, amp: tuple[float, ...], init: tuple[float, ...]
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The amplitude and initial angles of the trajectory; given ones must agree."""
        try:
            start, end, _ = reference_span(self.reference)
        except ValueError as exc:
            raise ValueError(f"scenario {self.name!r}: {exc}") from None
        still = [i + 1 for i, d in enumerate(end - start) if d == 0]
        if still:
            raise ValueError(
                f"scenario {self.name!r}: the reference ends where it starts on link(s) "
                f"{still}; each joint's end minus its start normalises its progress"
            )
        own = (tuple(float(v) for v in end - start), tuple(float(v) for v in start))
        defaults = (Scenario.amplitude, Scenario.initial)
        for name, given, derived, default in zip(
            ("amplitude", "initial"), (amp, init), own, defaults, strict=True
        ):
            if given != default and not (
                len(given) == len(derived) and np.allclose(given, derived, rtol=1e-9, atol=1e-12)
            ):
                raise ValueError(
                    f"scenario {self.name!r}: {name} must be the reference's "
                    f"{'end minus its start' if name == 'amplitude' else 'start'} "
                    f"{derived} (or left out), got {given}"
                )
        return own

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
