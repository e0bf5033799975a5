"""Joint limits: position stops for simulation, and the check of a response against the limits.

A joint with a position range ``[q_min, q_max]`` (``RigidArm.lower``,
``RigidArm.upper``: :class:`~controlarm.ArmParams` ``q_min``/``q_max``, a
URDF's ``<limit lower upper>``, an MJCF joint ``range``) meets a hard stop at
each end when simulated with ``simulate(..., joint_limits="stop")``: a stiff,
damped, one-sided contact (Kelvin-Voigt, clamped so that it never pulls)

.. math::

    \\tau_{stop} = -\\max(0,\\; k \\delta_+ + c \\dot q)\\,[\\delta_+ > 0]
                   + \\max(0,\\; k \\delta_- - c \\dot q)\\,[\\delta_- > 0],
    \\qquad \\delta_+ = q - q_{max},\\; \\delta_- = q_{min} - q

with the stiffness ``k`` (N m/rad) and damping ``c`` (N m s/rad) of the joint.
Defaults (:func:`stop_parameters`): the contact is a spring-damper on the
joint's own inertia ``I = M_ii(q0)`` (the mass matrix, rotor inertia
included, at the arm's rest pose ``q0``, :meth:`~controlarm.RigidArm.default_step`'s
start) with the natural frequency :data:`STOP_FREQUENCY` (50 Hz,
``omega = 2 pi 50`` rad/s) and the damping ratio :data:`STOP_DAMPING_RATIO`
(1, critical): ``k = I omega^2``, ``c = 2 zeta I omega``.

What that gives a joint of inertia ``I`` (decoupled from the others):

* held against the stop by a torque ``tau``, it penetrates ``tau / k``;
  critically damped, it reaches that without overshoot;
* hitting the stop at speed ``v`` it penetrates at most ``v / (omega e)``
  (at ``t = 1 / omega``); the clamped contact lets go when
  ``k delta + c qd = 0``, at ``t = 2 / omega``, with the speed ``e^-2 v``:
  the coefficient of restitution of the default stop is ``e^-2 = 0.135``
  (``zeta = 0``: 1, elastic);
* the stop never does positive work over a contact: the arm leaves with at
  most the energy it came with (the spring returns at most what it stored,
  the damper and the clamp only take).

The stop is a torque in the equations of motion, ``M qdd = tau - h + tau_stop``,
added by the simulator to the arm's block (the arm's own expressions are not
changed; the stiffness and damping are the arm's own, not changed by a
simulation's ``params=``); its smooth form (:func:`stop_torque` with
``smooth > 0``) is for optimisers. Stops are not implemented for sampled
loops (``NotImplementedError``). :func:`limit_violations` reports, per joint, how far a response
went beyond the position range and above the velocity limit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # _rigid imports this module: names for annotations only
    import control as ct

    from ._rigid import RigidArm

__all__ = [
    "JOINT_LIMIT_OPTIONS",
    "STOP_DAMPING_RATIO",
    "STOP_FREQUENCY",
    "LimitViolations",
    "check_limits",
    "limit_violations",
    "stop_parameters",
    "stop_torque",
    "stopped_block",
]

STOP_FREQUENCY = 50.0
"""Natural frequency of the default stop on the joint's inertia, Hz."""

STOP_DAMPING_RATIO = 1.0
"""Damping ratio of the default stop (critical: restitution ``e^-2``)."""

JOINT_LIMIT_OPTIONS = ("ignore", "stop")
"""``simulate(..., joint_limits=)``: no stops (the default), or hard stops at the limits."""


def stop_torque(
    q: Any, qd: Any, lower: Any, upper: Any, k: Any, c: Any, *, smooth: float = 0.0
) -> Any:
    """The stops' torque on the joints (see the module docstring), CasADi.

    Parameters
    ----------
    q, qd : casadi.SX (n,)
        Joint positions and velocities.
    lower, upper : array_like (n,)
        The position range (``-inf``/``inf``: no stop at that end).
    k, c : array_like (n,)
        Stiffness, N m/rad, and damping, N m s/rad, of each joint's stops.
    smooth : float
        0: exact (one-sided, clamped). Above 0, for optimisers: ``max(0, x)``
        with a continuous slope (a parabola over ``[0, s]`` on the penetration,
        ``s`` rad, and over ``[0, k s]`` on the torque) and ``[delta > 0]`` its
        slope; exactly zero inside the range, within ``k s`` of the exact form.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    # an absent end: a finite stand-in, switched off (inf - q would make NaN of 0 * inf)
    finite_lo, finite_hi = np.isfinite(lower), np.isfinite(upper)
    lo, hi = ca.DM(np.where(finite_lo, lower, 0.0)), ca.DM(np.where(finite_hi, upper, 0.0))
    k, c = ca.DM(np.asarray(k, float)), ca.DM(np.asarray(c, float))
    finite_lo, finite_hi = ca.DM(finite_lo.astype(float)), ca.DM(finite_hi.astype(float))
    over, under = q - hi, lo - q
    if smooth <= 0:
        push_hi = ca.if_else(over > 0, ca.fmax(0, k * over + c * qd), 0)
        push_lo = ca.if_else(under > 0, ca.fmax(0, k * under - c * qd), 0)
    else:
        s = smooth
        push_hi = _ramp(k * _ramp(over, s) + c * qd * _gate(over, s), k * s)
        push_lo = _ramp(k * _ramp(under, s) - c * qd * _gate(under, s), k * s)
    return finite_lo * push_lo - finite_hi * push_hi


def _ramp(x: Any, w: Any) -> Any:
    """``max(0, x)`` with a continuous slope: 0, ``x^2 / (2 w)`` on ``[0, w]``, ``x - w/2``."""
    return ca.if_else(x <= 0, 0, ca.if_else(x < w, x**2 / (2 * w), x - w / 2))


def _gate(x: Any, w: Any) -> Any:
    """``[x > 0]`` as the ramp's slope: 0, ``x / w`` on ``[0, w]``, 1."""
    return ca.fmin(ca.fmax(x / w, 0), 1)


def stop_parameters(
    arm: RigidArm,
    *,
    frequency: float = STOP_FREQUENCY,
    damping_ratio: float = STOP_DAMPING_RATIO,
) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and damping of each joint's stops: the arm's own, or the defaults.

    The defaults are ``k = I omega^2`` and ``c = 2 zeta I omega`` with
    ``omega = 2 pi frequency`` and ``I`` the diagonal of the mass matrix at
    the arm's rest pose (see the module docstring); an arm that states
    ``stop_stiffness``/``stop_damping`` (:class:`~controlarm.ArmParams`) keeps
    its values where they are given (not NaN).

    Parameters
    ----------
    arm : RigidArm
    frequency : float
        Natural frequency of the stop on the joint's inertia, Hz (> 0).
    damping_ratio : float
        Its damping ratio (>= 0).

    Returns
    -------
    k, c : ndarray (n,)
        N m/rad and N m s/rad (N/m and N s/m for a prismatic joint).
    """
    if not (math.isfinite(frequency) and frequency > 0):
        raise ValueError(f"frequency must be positive and finite (Hz), got {frequency!r}")
    if not (math.isfinite(damping_ratio) and damping_ratio >= 0):
        raise ValueError(f"damping_ratio must be non-negative and finite, got {damping_ratio!r}")
    q0 = np.array(arm.default_step()[0], float)
    inertia = np.diag(arm.mass_matrix(q0)).copy()
    omega = 2 * math.pi * frequency
    k = inertia * omega**2
    c = 2 * damping_ratio * inertia * omega
    own_k = np.asarray(getattr(arm, "stop_stiffness", np.full(arm.n_links, np.nan)), float)
    own_c = np.asarray(getattr(arm, "stop_damping", np.full(arm.n_links, np.nan)), float)
    return np.where(np.isnan(own_k), k, own_k), np.where(np.isnan(own_c), c, own_c)


def check_limits(
    lower: np.ndarray, upper: np.ndarray, *, names: Sequence[str] = ("q_min", "q_max")
) -> None:
    """Raise ``ValueError`` unless ``lower <= upper`` with no NaN, naming the joint and values."""
    for label, values in zip(names, (lower, upper), strict=True):
        for i, v in enumerate(np.asarray(values, float)):
            if math.isnan(v):
                raise ValueError(f"{label}[{i}] (joint {i + 1}) must be a number, got nan")
    bad = np.asarray(lower, float) > np.asarray(upper, float)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"{names[0]}[{i}] (joint {i + 1}) must be <= {names[1]}[{i}] = {upper[i]}, "
            f"got {lower[i]}"
        )


def _arms(sys: Any, offset: int = 0) -> list[tuple[Any, int]]:
    """The arms in a system and the index of each one's first state."""
    import control as ct

    from ._rigid import RigidArm

    if isinstance(sys, RigidArm):
        return [(sys, offset)]
    found = []
    if isinstance(sys, ct.InterconnectedSystem):
        for sub in sys.syslist:
            found += _arms(sub, offset)
            offset += sub.nstates
    return found


def _limited(arm: Any) -> bool:
    return bool(np.any(np.isfinite(arm.lower)) or np.any(np.isfinite(arm.upper)))


def stopped_block(sys: Any, block: Any) -> Any:
    """``block`` (the compiled ``sys``) with the stops of its arms' limits, or ``block``
    itself when no arm has a limit. Cached: the same system gives the same block."""
    found = [(arm, off) for arm, off in _arms(sys) if _limited(arm)]
    if not found:
        return block
    stops = tuple(
        (off, arm, *(tuple(v.tolist()) for v in (arm.lower, arm.upper, *stop_parameters(arm))))
        for arm, off in found
    )
    return _stopped(block, stops)


@functools.lru_cache(maxsize=16)
def _stopped(block: Any, stops: tuple[Any, ...]) -> Any:
    from ..blocks import SymbolicBlock
    from ._linalg import solve_spd

    t = ca.SX.sym("t")
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    p = ca.SX.sym("p", block.nparams)
    xdot = ca.SX(block.update(t, x, u, p))
    slices = block.param_slices()
    for off, arm, lower, upper, k, c in stops:
        n = arm.n_links
        theta = ca.vertcat(*[p[slices[arm.block.param_key(key)]] for key in arm.theta_values()])
        q, qd = x[off : off + n], x[off + n : off + 2 * n]
        tau = stop_torque(q, qd, lower, upper, k, c)
        M = arm.model.mass_matrix(q, theta)
        xdot[off + n : off + 2 * n] = xdot[off + n : off + 2 * n] + solve_spd(M, tau)
    update = ca.Function(
        f"{block.update.name()}_stops", [t, x, u, p], [ca.densify(xdot)], ["t", "x", "u", "p"],
        ["xdot"],
    )  # fmt: skip
    return SymbolicBlock(
        name=block.name,
        inputs=block.inputs,
        outputs=block.outputs,
        states=block.states,
        params=block.params,
        update=update,
        out=block.out,
        doc=f"{block.doc} with joint stops",
        key_prefix=block.key_prefix,
        dt=block.dt,
    )


@dataclass(frozen=True)
class LimitViolations:
    """How far a response went beyond an arm's joint limits (:func:`limit_violations`).

    Attributes
    ----------
    position : ndarray (n,)
        Per joint, the largest excursion beyond ``[lower, upper]``, rad (m);
        0 where the joint stayed within its range.
    position_time : ndarray (n,)
        When it happened, s (NaN for 0).
    velocity : ndarray (n,)
        Per joint, the largest ``|qd|`` above the velocity limit, rad/s (m/s); 0 within.
    velocity_time : ndarray (n,)
        When it happened, s (NaN for 0).
    """

    position: np.ndarray
    position_time: np.ndarray
    velocity: np.ndarray
    velocity_time: np.ndarray

    @property
    def ok(self) -> bool:
        """Whether every joint stayed within its position range and velocity limit."""
        return not (np.any(self.position > 0) or np.any(self.velocity > 0))


def _signal(response: Any, label: str) -> np.ndarray:
    for labels, values in (
        (response.output_labels, response.outputs),
        (response.state_labels, response.states),
    ):
        if label in labels:
            return np.asarray(values, float).reshape(len(labels), -1)[labels.index(label)]
    raise ValueError(
        f"the response has no signal {label!r} (outputs {list(response.output_labels)})"
    )


def _worst(excess: np.ndarray, time: np.ndarray) -> tuple[float, float]:
    i = int(np.argmax(excess))
    return (float(excess[i]), float(time[i])) if excess[i] > 0 else (0.0, math.nan)


def limit_violations(arm: RigidArm, response: ct.TimeResponseData) -> LimitViolations:
    """Per joint, the worst position excursion beyond the limits and speed over the limit.

    Parameters
    ----------
    arm : RigidArm
        Its ``lower``, ``upper`` and ``velocity_limit`` (``inf``: none; a
        URDF's ``<limit velocity>``, :class:`~controlarm.ArmParams`' ``qd_max``).
    response : control.TimeResponseData
        A response with outputs (or states) ``q[i]`` and ``qd[i]``: of the arm
        or of a closed loop around it.

    Returns
    -------
    LimitViolations

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> p = controlarm.ArmParams(masses=[1], lengths=[0.5], inertias=[0.05], q_min=[-1.0],
    ...                          q_max=[1.0], gravity=0.0)
    >>> arm = controlarm.planar_arm(p)
    >>> resp = controlarm.simulate(arm, np.linspace(0, 1, 11), 0.0, initial_state=[0.5, 1.0])
    >>> round(float(limit_violations(arm, resp).position[0]), 6)  # 0.5 + 1 rad/s * 1 s - 1
    0.5
    """
    from ._rigid import RigidArm

    if not isinstance(arm, RigidArm):
        raise TypeError(f"arm must be a RigidArm, got {type(arm).__name__}")
    time = np.asarray(response.time, float)
    n = arm.n_links
    vlim = np.asarray(getattr(arm, "velocity_limit", np.full(n, np.inf)), float)
    out = np.zeros((4, n))
    for i in range(n):
        q, qd = _signal(response, f"q[{i}]"), _signal(response, f"qd[{i}]")
        beyond = np.maximum(q - arm.upper[i], arm.lower[i] - q)
        out[0, i], out[1, i] = _worst(beyond, time)
        out[2, i], out[3, i] = _worst(np.abs(qd) - vlim[i], time)
    return LimitViolations(out[0], out[1], out[2], out[3])
