"""Joint friction, defined once: viscous, Coulomb and Stribeck, smooth and exact.

The friction torque of joint ``i`` at velocity ``qd`` is

.. math::

    \\tau_f(\\dot q) = b \\dot q + \\bigl(F_c + (F_s - F_c)\\,
    e^{-(\\dot q / v_s)^2}\\bigr)\\,\\mathrm{sign}(\\dot q)

with ``b`` the viscous friction, ``F_c`` the Coulomb level (``coulomb``),
``F_s >= F_c`` the breakaway (static) level (``static``) and ``v_s`` the
Stribeck velocity (``stribeck_velocity``): the dry part falls from ``F_s``
at rest to ``F_c`` while sliding. It has two forms:

* **smooth** (the arm's block, the tuning NLP, ``simulate(...,
  friction="smooth")``): ``sign`` replaced by ``tanh(qd / eps)`` with the
  regularisation width ``eps`` (``smoothing_velocity``, default
  :data:`DEFAULT_SMOOTHING_VELOCITY`); it never sticks exactly: held below
  breakaway, a joint creeps at about ``eps * atanh(|tau| / F_s)``;
* **exact** (:func:`~controlarm.simulate`'s default for an arm with dry
  friction): while a joint moves, ``sign(qd)``; at rest it sticks, the
  friction being whatever torque holds it, as long as that stays within
  ``+-F_s`` (see :mod:`controlarm.simulation._stickslip`).

An arm without dry friction (every ``coulomb`` and ``static`` zero) has none
of these parameters: its model is the viscous one, ``b * qd``, expression
for expression (:func:`joint_friction`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "DEFAULT_SMOOTHING_VELOCITY",
    "DEFAULT_STRIBECK_VELOCITY",
    "DRY_KEYS",
    "FORMS",
    "check_dry",
    "dry_friction",
    "dry_level",
    "dry_symbols",
    "friction_function",
    "has_dry",
    "joint_friction",
]

DEFAULT_STRIBECK_VELOCITY = 0.1
"""Default Stribeck velocity ``v_s``, rad/s (m/s for a prismatic joint)."""

DEFAULT_SMOOTHING_VELOCITY = 0.01
"""Default regularisation width ``eps`` of the smooth form, rad/s (m/s): ``tanh(qd / eps)``
reaches 0.76 of the dry level at ``qd = eps``, 0.995 at ``3 eps``."""

DRY_KEYS = ("coulomb", "static", "stribeck_velocity", "smoothing_velocity")
"""The dry-friction parameters of an arm's block (one value per joint), in this order,
after the model's other parameters; present only when some joint has dry friction."""

DRY_DOCS = {
    "coulomb": "Coulomb (sliding) friction level per joint, N m",
    "static": "static (breakaway) friction level per joint, >= coulomb, N m",
    "stribeck_velocity": "Stribeck velocity per joint, rad/s",
    "smoothing_velocity": "width eps of the smooth form tanh(qd / eps) per joint, rad/s",
}
DRY_BOUNDS: dict[str, tuple[float, bool]] = {
    "coulomb": (0.0, False),
    "static": (0.0, False),
    "stribeck_velocity": (0.0, True),
    "smoothing_velocity": (0.0, True),
}

FORMS = ("smooth", "exact")
"""The forms of the friction law: ``"smooth"`` (``tanh``) and ``"exact"`` (``sign``)."""


def dry_symbols(n: int) -> dict[str, ca.SX]:
    """Symbols of the dry-friction parameters of ``n`` joints, keyed as :data:`DRY_KEYS`."""
    return {key: ca.SX.sym(key, n) for key in DRY_KEYS}


def dry_level(qd: Any, values: Mapping[str, Any]) -> Any:
    """The dry friction's magnitude at velocity ``qd``: ``F_c + (F_s - F_c) exp(-(qd/v_s)^2)``.

    ``F_s`` at rest, falling to ``F_c`` as the joint slides (the Stribeck effect).
    """
    fc, fs, vs = values["coulomb"], values["static"], values["stribeck_velocity"]
    return fc + (fs - fc) * ca.exp(-((qd / vs) ** 2))


def dry_friction(
    qd: Any, values: Mapping[str, Any], *, form: str = "smooth", direction: Any = None
) -> Any:
    """The dry part of the friction torque: :func:`dry_level` times ``sign(qd)``.

    Parameters
    ----------
    qd : casadi.SX
        Joint velocities.
    values : mapping
        ``coulomb``, ``static``, ``stribeck_velocity`` and (smooth form)
        ``smoothing_velocity``, each per joint.
    form : {"smooth", "exact"}
        ``"smooth"``: ``sign`` replaced by ``tanh(qd / smoothing_velocity)``;
        ``"exact"``: ``sign(qd)``, or ``direction`` where given.
    direction : casadi.SX, optional
        The exact form's direction of sliding per joint (``+-1``; 0 for a
        joint at rest); the stick-slip simulation gives it, so that a joint
        breaking away from rest meets ``F_s`` in the direction it moves.
    """
    level = dry_level(qd, values)
    if form == "smooth":
        return level * ca.tanh(qd / values["smoothing_velocity"])
    if form == "exact":
        return level * (ca.sign(qd) if direction is None else direction)
    raise ValueError(f"form must be one of {FORMS}, got {form!r}")


def joint_friction(qd: Any, theta: Mapping[str, Any], *, form: str = "smooth") -> Any:
    """The friction torque of the joints: ``b * qd`` plus the dry part where the model has one.

    A model whose parameters ``theta`` have no dry-friction keys (an arm
    without dry friction) gets ``theta["b"] * qd`` and nothing else: the very
    expression of the viscous model, so that its functions, and the tuning
    problems built on them, are unchanged.
    """
    viscous = theta["b"] * qd
    if "coulomb" not in theta:
        return viscous
    return viscous + dry_friction(qd, theta, form=form)


@functools.lru_cache(maxsize=64)
def friction_function(sizes: tuple[tuple[str, int], ...], n: int, form: str) -> ca.Function:
    """``(qd, theta) -> tau_f`` for a model whose parameters have these keys and sizes.

    Parameters
    ----------
    sizes : tuple of (str, int)
        The model's parameter keys and sizes, in the order of its ``theta``.
    n : int
        Number of joints.
    form : {"smooth", "exact"}
    """
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    qd = ca.SX.sym("qd", n)
    theta = {key: ca.SX.sym(key, size) for key, size in sizes}
    tau = joint_friction(qd, theta, form=form)
    th = ca.vertcat(*theta.values())
    return ca.Function("friction", [qd, th], [tau], ["qd", "theta"], ["tau_f"])


def check_dry(
    coulomb: np.ndarray,
    static: np.ndarray,
    stribeck_velocity: np.ndarray,
    smoothing_velocity: np.ndarray,
    *,
    prefix: str = "",
) -> None:
    """Raise ``ValueError`` unless ``0 <= coulomb <= static`` and both velocities are > 0.

    The vectors are per joint, already finite; the message names the
    parameter (``prefix`` + its name), the joint and the values received.
    """
    checks = (
        ("coulomb", coulomb, False),
        ("static", static, False),
        ("stribeck_velocity", stribeck_velocity, True),
        ("smoothing_velocity", smoothing_velocity, True),
    )
    for name, values, strict in checks:
        for i, v in enumerate(np.asarray(values, float)):
            if v < 0 or (strict and v == 0):
                what = "positive" if strict else "non-negative"
                raise ValueError(
                    f"{prefix}{name}[{i}] (joint {i + 1}) must be {what}, got {float(v)}"
                )
    low = np.asarray(static, float) < np.asarray(coulomb, float)
    if np.any(low):
        i = int(np.argmax(low))
        raise ValueError(
            f"{prefix}static[{i}] (joint {i + 1}) must be >= {prefix}coulomb[{i}] = "
            f"{float(coulomb[i])} (the breakaway level is at least the sliding one), "
            f"got {float(static[i])}"
        )


def has_dry(values: Mapping[str, Any]) -> bool:
    """Whether parameter values (by key) give some joint dry friction."""
    return any(
        key in values and bool(np.any(np.asarray(values[key]) > 0))
        for key in ("coulomb", "static")
    )
