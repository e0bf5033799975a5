"""Model terms a controller can use (its own copy of the arm's parameters)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._typing import ArmLike
from ..arm import ArmModel, as_arm

__all__ = ["controller_model"]


def controller_model(
    source: ArmLike,
) -> tuple[ArmModel, dict[str, ca.SX], dict[str, np.ndarray], ca.SX]:
    """The model a controller believes in, with its parameters as symbols.

    Parameters
    ----------
    source : RigidArm or ArmParams
        The arm whose model the controller uses (:data:`~controlarm._typing.ArmLike`).
        Its parameter values become the controller's own parameters
        ``model_m``, ``model_L``, ... so a model mismatch can be studied
        without touching the plant.

    Returns
    -------
    model, params, defaults, theta
        The symbolic model; parameter symbols keyed ``model_*``; their
        default values; the stacked vector to pass to the model's functions.
    """
    arm = as_arm(source)
    if arm.model.kind == "paper":
        raise ValueError("a controller's model must be the derived (lagrange) model")
    values = arm.theta_values()
    syms = {k: ca.SX.sym(k, v.size) for k, v in values.items()}
    keyed = {f"model_{k}": v for k, v in syms.items()}
    defaults = {f"model_{k}": v for k, v in values.items()}
    return arm.model, keyed, defaults, ca.vertcat(*syms.values())


def gravity_terms(
    source: ArmLike, q: ca.SX
) -> tuple[ca.SX, dict[str, ca.SX], dict[str, np.ndarray]]:
    """``g(q)`` of the controller's model, its parameter symbols and defaults."""
    model, params, defaults, theta = controller_model(source)
    if model.n != q.numel():
        raise ValueError(f"the gravity model has {model.n} links, the controller {q.numel()}")
    return model.gravity(q, theta), params, defaults
