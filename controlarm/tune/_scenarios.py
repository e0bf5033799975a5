"""The experiments of a tuning problem: a step per link, a trajectory, or a torque
disturbance while holding a position, on an arm.

A scenario's arm is an arm (a :class:`~controlarm.RigidArm`, typically the
problem's arm :meth:`~controlarm.RigidArm.scaled`, which shares its model):
the NLP builds one loop on the problem's arm and passes each scenario's
:meth:`~controlarm.RigidArm.theta_values` as that loop's arm parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..arm import ArmParams, RigidArm, as_arm
from ..controllers import Reference
from ._tracking import reference_span

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """One experiment: an arm, a step per link (or a trajectory, or a disturbance), a weight.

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
    disturbance : tuple of float or None
        A torque step added at the joints at t = 0, N m, one per joint (at least
        one non-zero), while the loop holds its position: the reference stays
        at ``initial`` and the loop starts at rest at its equilibrium there
        (see :mod:`controlarm.tune._disturbance`). Its
        :class:`~controlarm.tune.DisturbanceRejection` and the torque limit are
        checked, the step's shape and its error at rest are not; its objective
        is the deviation from the held angles. ``amplitude`` is then the scale
        of its normalised signals and tolerances, 1 rad per joint (leave it
        out). A sampled controller's loop adds it to the torque it holds over
        each sample. None (default): no disturbance (with a ``payload``: zero
        torques, or a push together with the pick-up).
    payload : float or None
        A mass picked up at the tip at t = 0, kg, while the loop holds its
        position at ``initial``: the loop starts at rest at its equilibrium
        there on the arm *without* it (the scenario's ``arm``, or the
        problem's: the integrator preloaded as for a disturbance), and from
        t = 0 that arm carries ``payload`` more at the tip
        (:meth:`~controlarm.RigidArm.scaled`, :meth:`carrying`). A scenario
        that holds a position, as one with a ``disturbance`` (its
        :class:`~controlarm.tune.DisturbanceRejection` and the torque limit are
        checked on it); exact: the pick-up is at the start of the window, no
        switching in time. None (default): no pick-up (a step carrying a
        payload is a step on an arm with one: ``arm=``).

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune import Scenario
    >>> move = controlarm.waypoints([[0.0], [1.0], [0.5]], times=[0.0, 1.0, 2.0])
    >>> sc = Scenario(reference=move, name="pick")
    >>> sc.initial, sc.amplitude
    ((0.0,), (0.5,))
    >>> Scenario(disturbance=(0.0, 10.0, 0.0), initial=(0.0, 0.5, 0.0), name="push").amplitude
    (1.0, 1.0, 1.0)
    >>> lift = Scenario(payload=2.0, initial=(0.0, 0.5, 0.0), name="pick up")
    >>> lift.disturbance, lift.carrying(controlarm.planar_arm()).payload
    ((0.0, 0.0, 0.0), 2.0)
    """

    amplitude: tuple[float, ...] = (1.0, 1.0, 1.0)
    initial: tuple[float, ...] = (0.0, 0.0, 0.0)
    arm: RigidArm | ArmParams | None = None
    weight: float = 1.0
    name: str = "step"
    reference: Reference | None = None
    disturbance: tuple[float, ...] | None = None
    payload: float | None = None

    def __post_init__(self) -> None:
        amp = tuple(float(a) for a in np.ravel(self.amplitude))
        init = tuple(float(a) for a in np.ravel(self.initial))
        if self.reference is not None:
            amp, init = self._from_reference(amp, init)
        if self.payload is not None:
            init = self._picked_up(amp, init)
        if self.disturbance is not None:
            amp, init = self._held(amp, init)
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

    def _held(
        self, amp: tuple[float, ...], init: tuple[float, ...]
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """A disturbance scenario's scale (1 rad per joint) and held angles; the
        disturbance checked and stored as a tuple."""
        where = f"scenario {self.name!r}: disturbance"
        try:
            d = tuple(float(v) for v in np.ravel(np.asarray(self.disturbance, dtype=float)))
        except (TypeError, ValueError):
            raise ValueError(
                f"{where} must be torques, N m, one per joint, got {self.disturbance!r}"
            ) from None
        if not d or not all(math.isfinite(v) for v in d) or not (any(d) or self.payload):
            raise ValueError(
                f"{where} must be finite torques, N m, one per joint, at least one non-zero, "
                f"got {self.disturbance!r}"
            )
        if self.reference is not None:
            raise ValueError(f"{where} holds a position: it takes no reference")
        if amp not in (Scenario.amplitude, (1.0,) * len(d)):  # its own scale: a replace()
            raise ValueError(f"{where} holds its position: it takes no step amplitude, got {amp}")
        if init == Scenario.initial and len(d) != len(init):
            init = (0.0,) * len(d)
        if len(init) == 1:
            init = init * len(d)
        if len(init) != len(d):
            raise ValueError(f"{where} has {len(d)} entries, initial {len(init)}")
        object.__setattr__(self, "disturbance", d)
        return (1.0,) * len(d), init

    def _picked_up(self, amp: tuple[float, ...], init: tuple[float, ...]) -> tuple[float, ...]:
        """A payload scenario's held angles; the payload checked, and its disturbance zero
        torques unless given."""
        where = f"scenario {self.name!r}: payload"
        try:
            m = float(self.payload)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            m = math.nan
        if not (math.isfinite(m) and m > 0):
            raise ValueError(
                f"{where} must be a positive finite mass, kg, picked up at t = 0, "
                f"got {self.payload!r}"
            )
        if self.reference is not None:
            raise ValueError(
                f"{where} is picked up while holding a position: it takes no reference"
            )
        if self.disturbance is None:
            if amp not in (Scenario.amplitude, (1.0,) * len(init)):
                raise ValueError(
                    f"{where} is picked up while holding a position: it takes no step "
                    f"amplitude, got {amp}"
                )
            object.__setattr__(self, "disturbance", (0.0,) * len(init))  # one per joint
        object.__setattr__(self, "payload", m)
        return init

    def carrying(self, arm: RigidArm | ArmParams) -> RigidArm:
        """``arm`` as this scenario runs it from t = 0: carrying its ``payload`` at the tip
        (``arm`` itself, as a :class:`~controlarm.RigidArm`, without one).

        Parameters
        ----------
        arm : RigidArm or ArmParams
            The arm before the pick-up (the scenario's, or the problem's).

        Returns
        -------
        RigidArm
        """
        base = as_arm(arm)
        return base if self.payload is None else base.scaled(payload=self.payload)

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


def box_corners(
    scenarios: tuple[Scenario, ...], arm: RigidArm, variation: float
) -> list[Scenario]:
    """Each scenario on the two corners of the box ``+-variation`` around its arm (or
    ``arm``): every scalable quantity ``1 + variation`` times with a payload of
    ``variation`` times the last mass (heavy), and ``1 - variation`` times (light)."""
    v = float(variation)
    if not (math.isfinite(v) and 0 < v < 0.5):
        raise ValueError(f"robust variation must be in (0, 0.5), got {variation!r}")
    added = []
    for sc in scenarios:
        base = as_arm(sc.arm or arm)
        last = float(base.theta_values()["m"][-1])
        for name, f, payload in (
            (f"heavy +{100 * v:g}%", 1 + v, v * last),
            (f"light -{100 * v:g}%", 1 - v, 0.0),
        ):
            factors: dict[str, Any] = dict.fromkeys(base.scalable, f)
            scaled = base.scaled(**factors, payload=payload)
            added.append(replace(sc, arm=scaled, name=f"{sc.name}, {name}"))
    return added
