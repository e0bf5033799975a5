"""Model terms a controller can use (its own copy of the arm's parameters)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._typing import ArmLike
from ..arm import ArmModel, ArmParams, PlanarArm, UrdfArm, lagrange_model
from ..arm._lagrange import theta_symbols

__all__ = ["controller_model"]


def controller_model(
    source: ArmLike,
) -> tuple[ArmModel, dict[str, ca.SX], dict[str, np.ndarray], ca.SX]:
    """The model a controller believes in, with its parameters as symbols.

    Parameters
    ----------
    source : PlanarArm, UrdfArm or ArmParams
        The arm whose model the controller uses. Its parameter values become
        the controller's own parameters ``model_m``, ``model_L``, ... so a
        model mismatch can be studied without touching the plant.

    Returns
    -------
    model, params, defaults, theta
        The symbolic model; parameter symbols keyed ``model_*``; their
        default values; the stacked vector to pass to the model's functions.
    """
    if isinstance(source, UrdfArm):
        values = source.theta_values()
        syms = {k: ca.SX.sym(k, v.size) for k, v in values.items()}
        keyed = {f"model_{k}": v for k, v in syms.items()}
        defaults = {f"model_{k}": v for k, v in values.items()}
        return source.model, keyed, defaults, ca.vertcat(*syms.values())
    if isinstance(source, PlanarArm):
        if source.model.kind != "lagrange":
            raise ValueError("a controller's model must be the derived (lagrange) model")
        params = source.arm_params
    elif isinstance(source, ArmParams):
        params = source
    else:
        raise TypeError(
            f"the model must be a PlanarArm, UrdfArm or ArmParams, got {type(source).__name__}"
        )
    model = lagrange_model(params.n_links)
    syms = theta_symbols(params.n_links)
    values = params.as_vectors()
    keyed = {f"model_{k}": v for k, v in syms.items()}
    defaults = {f"model_{k}": values[k] for k in syms}
    return model, keyed, defaults, ca.vertcat(*syms.values())


def gravity_terms(
    source: ArmLike, q: ca.SX
) -> tuple[ca.SX, dict[str, ca.SX], dict[str, np.ndarray]]:
    """``g(q)`` of the controller's model, its parameter symbols and defaults."""
    model, params, defaults, theta = controller_model(source)
    if model.n != q.numel():
        raise ValueError(f"the gravity model has {model.n} links, the controller {q.numel()}")
    return model.gravity(q, theta), params, defaults
