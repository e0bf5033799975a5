"""Motors and gears at the joints, defined once: reflected inertia and the torque-speed limit.

Joint ``i`` is driven through a gear of ratio ``N`` (``gear_ratio``: motor
turns per joint turn, default 1) by a motor whose rotor has the inertia
``J_m`` (``rotor_inertia``, kg m^2, on the motor side). Seen from the joint:

* **reflected inertia**: the rotor spins at ``N qd`` and adds the kinetic
  energy ``1/2 N^2 J_m qd^2``: the mass matrix gains the constant diagonal
  ``N^2 J_m`` (exactly: ``M = M_links + diag(N^2 J_m)``), and nothing else
  (the rotor's gyroscopic coupling with the moving links is neglected, as in
  the usual reduced model of a geared arm, Spong's). MuJoCo's ``armature``
  is this reflected inertia ``N^2 J_m``.
* **torque-speed limit**: a motor of peak (stall) torque ``T`` (``motor_max_torque``,
  N m, motor side) and no-load speed ``w_0`` (``motor_max_speed``, rad/s,
  motor side) can give, at the motor speed ``w = N qd``, a torque in
  ``[lo(w), hi(w)]`` with

  .. math::

      hi(w) = T\\,\\mathrm{clip}(1 - w / w_0, -1, 1), \\qquad
      lo(w) = -T\\,\\mathrm{clip}(1 + w / w_0, -1, 1)

  the DC motor's line at full voltage (the torque falls linearly with
  speed, to zero at the no-load speed and braking beyond it) capped by the
  current limit at the stall torque. The torque the joint receives is the
  command saturated to the limit seen at the joint, ``N`` times the
  motor's: ``tau_joint = clip(tau, N lo(N qd), N hi(N qd))``. Without
  ``motor_max_speed`` (``inf``) the limit is the constant ``N T``; without
  ``motor_max_torque`` (``inf``) there is none.

The arm's input ``tau[i]`` is the command; a closed loop's output ``tau[i]``
is the controller's command too, and :meth:`~controlarm.RigidArm.applied_torque`
gives what the joint receives. A joint-torque command ``tau`` asks the motor
for the current ``tau / (N K_t)`` (``torque_constant`` ``K_t``, N m/A);
``controlarm.controllers._current`` makes a controller output that current
and a drive block turn it back into the joint torque through
:func:`motor_torque`. A URDF's ``SimpleTransmission`` gives ``N`` (and
Drake's ``<drake:rotor_inertia>`` ``J_m``): see
:func:`~controlarm.arm._urdf.read_transmissions`.

Two forms: **exact** (``clip`` by ``fmin``/``fmax``: the arm's block, every
simulation) and **smooth** (:func:`motor_torque` with ``smooth > 0``: the
corners rounded, for optimisers). An arm without rotor inertia and without a
motor limit has none of these parameters: its model is the one it had.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from .._validation import as_joint_values
from ..blocks._ops import clip
from ._limits import check_limits

__all__ = [
    "INERTIA_KEYS",
    "LIMIT_KEYS",
    "MOTOR_BOUNDS",
    "MOTOR_DOCS",
    "check_motor",
    "joint_values",
    "motor_function",
    "motor_level",
    "motor_symbols",
    "motor_torque",
    "reflected_inertia",
]

INERTIA_KEYS = ("rotor_inertia", "gear_ratio")
"""Block parameters of an arm with rotor inertia (or a motor limit), after the friction ones."""

LIMIT_KEYS = ("motor_max_torque", "motor_max_speed")
"""Block parameters of an arm with a motor torque limit, after :data:`INERTIA_KEYS`."""

MOTOR_DOCS = {
    "rotor_inertia": "rotor inertia J_m per joint (motor side), kg m^2",
    "gear_ratio": "gear ratio N per joint (motor turns per joint turn)",
    "motor_max_torque": "peak (stall) motor torque per joint (motor side), N m; inf: none",
    "motor_max_speed": "no-load motor speed per joint (motor side), rad/s; inf: none",
}
MOTOR_BOUNDS: dict[str, tuple[float, bool]] = {
    "rotor_inertia": (0.0, False),
    "gear_ratio": (0.0, True),
    "motor_max_torque": (0.0, True),
    "motor_max_speed": (0.0, True),
}


def motor_level(values: Mapping[str, Any]) -> int:
    """What an arm's motors add: 0 nothing, 1 reflected inertia, 2 inertia and a torque limit.

    ``values`` holds ``rotor_inertia`` and ``motor_max_torque``/``motor_max_speed``
    per joint (any missing: none).
    """
    limited = any(
        key in values and bool(np.any(np.isfinite(np.asarray(values[key], float))))
        for key in LIMIT_KEYS
    )
    if limited:
        return 2
    jm = values.get("rotor_inertia")
    return int(jm is not None and bool(np.any(np.asarray(jm, float) > 0)))


def motor_symbols(n: int, level: int) -> dict[str, ca.SX]:
    """Symbols of the motor parameters of ``n`` joints at ``level`` (:func:`motor_level`)."""
    keys = (INERTIA_KEYS if level >= 1 else ()) + (LIMIT_KEYS if level >= 2 else ())
    return {key: ca.SX.sym(key, n) for key in keys}


def reflected_inertia(theta: Mapping[str, Any]) -> Any:
    """``diag(N^2 J_m)``, the rotors' inertia seen at the joints."""
    return ca.diag(theta["gear_ratio"] ** 2 * theta["rotor_inertia"])


def motor_torque(tau: Any, qd: Any, theta: Mapping[str, Any], *, smooth: float = 0.0) -> Any:
    """The joint torque the motors give for the command ``tau`` at the joint speeds ``qd``.

    ``clip(tau, N lo(N qd), N hi(N qd))`` (see the module docstring); a model
    whose parameters have no motor limit returns ``tau`` itself.

    Parameters
    ----------
    tau, qd : casadi.SX (n,)
        Commanded joint torques, N m, and joint speeds, rad/s.
    theta : mapping
        The arm's parameters by key: ``gear_ratio``, ``motor_max_torque``,
        ``motor_max_speed``.
    smooth : float
        0 (default): the exact ``clip``. Above 0: the smooth form, every
        ``min``/``max`` replaced by :func:`~controlarm.blocks._ops.smooth_min`'s
        hyperbola, of width ``smooth`` on the normalised speed line and
        ``smooth * N T`` on the torque (joints with ``T = inf`` pass ``tau``
        unchanged).
    """
    if "motor_max_torque" not in theta:
        return tau
    N, T, w0 = theta["gear_ratio"], theta["motor_max_torque"], theta["motor_max_speed"]
    w = N * qd
    if smooth <= 0:
        hi = N * T * ca.fmin(ca.fmax(1 - w / w0, -1), 1)
        lo = -N * T * ca.fmin(ca.fmax(1 + w / w0, -1), 1)
        return ca.fmin(ca.fmax(tau, lo), hi)
    limit = N * T
    hi = clip(1 - w / w0, -1, 1, smooth)
    lo = -clip(1 + w / w0, -1, 1, smooth)
    scaled = clip(tau / limit, lo, hi, smooth) * limit
    return ca.if_else(math.inf > T, scaled, tau)


def check_motor(values: Mapping[str, np.ndarray], *, prefix: str = "") -> None:
    """Raise ``ValueError`` for motor values that make no sense, naming the parameter.

    ``rotor_inertia >= 0`` and finite; ``gear_ratio > 0`` and finite;
    ``motor_max_torque`` and ``motor_max_speed`` ``> 0`` (``inf``: none), and
    no speed limit on a joint without a torque limit; ``torque_constant > 0``
    and finite where given (NaN: unknown).
    """
    rules = {
        "rotor_inertia": (False, False),  # (strict, infinite allowed)
        "gear_ratio": (True, False),
        "motor_max_torque": (True, True),
        "motor_max_speed": (True, True),
        "torque_constant": (True, False),
    }
    for key, (strict, infinite) in rules.items():
        if key not in values:
            continue
        for i, v in enumerate(np.asarray(values[key], float)):
            if key == "torque_constant" and math.isnan(v):
                continue  # unknown
            bad = math.isnan(v) or (v <= 0 if strict else v < 0)
            bad = bad or (math.isinf(v) and not (infinite and v > 0))
            if bad:
                what = "positive" if strict else "non-negative"
                what += " (inf: none)" if infinite else " and finite"
                raise ValueError(f"{prefix}{key}[{i}] (joint {i + 1}) must be {what}, got {v}")
    if "motor_max_speed" in values:
        T = np.asarray(values["motor_max_torque"], float)
        w0 = np.asarray(values["motor_max_speed"], float)
        bad = np.isinf(T) & np.isfinite(w0)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(
                f"{prefix}motor_max_speed[{i}] (joint {i + 1}) = {w0[i]} needs a finite "
                f"{prefix}motor_max_torque[{i}] (the torque-speed line starts at the stall "
                "torque), got inf"
            )


@functools.lru_cache(maxsize=64)
def motor_function(sizes: tuple[tuple[str, int], ...], n: int, smooth: float) -> ca.Function:
    """``(qd, tau, theta) -> tau_joint`` (:func:`motor_torque`) for a model whose parameters
    have these keys and sizes, in the order of its ``theta``."""
    qd, tau = ca.SX.sym("qd", n), ca.SX.sym("tau", n)
    theta = {key: ca.SX.sym(key, size) for key, size in sizes}
    out = motor_torque(tau, qd, theta, smooth=smooth)
    th = ca.vertcat(*theta.values())
    return ca.Function("motor", [qd, tau, th], [out], ["qd", "tau", "theta"], ["tau_joint"])


def joint_values(
    chain: Any,
    *,
    rotor_inertia: Any = 0.0,
    gear_ratio: Any = 1.0,
    torque_constant: Any = None,
    motor_max_torque: Any = math.inf,
    motor_max_speed: Any = math.inf,
    q_min: Any = None,
    q_max: Any = None,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """A reader's motor and limit overrides (see :func:`~controlarm.urdf_arm`), checked.

    Returns the motor's block values (only those its :func:`motor_level`
    needs: none for an arm without rotor inertia and motor limit) and
    :class:`~controlarm.UrdfArm`'s ``joints`` (the limits and constants that are not block
    parameters).
    """
    n = chain.n
    given = {
        "rotor_inertia": rotor_inertia,
        "gear_ratio": gear_ratio,
        "motor_max_torque": motor_max_torque,
        "motor_max_speed": motor_max_speed,
    }
    if torque_constant is not None:
        given["torque_constant"] = torque_constant
    values = {key: as_joint_values(key, value, n) for key, value in given.items()}
    check_motor(values)
    joints = {"gear_ratio": values["gear_ratio"]}
    if "torque_constant" in values:
        joints["torque_constant"] = values["torque_constant"]
    lo = chain.lower if q_min is None else as_joint_values("q_min", q_min, n)
    hi = chain.upper if q_max is None else as_joint_values("q_max", q_max, n)
    check_limits(lo, hi)
    joints |= {"q_min": np.asarray(lo, float), "q_max": np.asarray(hi, float)}
    level = motor_level(values)
    keys = (INERTIA_KEYS if level >= 1 else ()) + (LIMIT_KEYS if level >= 2 else ())
    return {key: values[key] for key in keys}, joints
