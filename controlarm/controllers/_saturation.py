"""A saturation block, for diagrams that limit a signal outside a controller."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._typing import PerLink
from .._validation import as_per_link
from ..blocks import CasadiIOSystem, SymbolicBlock
from ..blocks._ops import clip

__all__ = ["saturation"]


def saturation(
    tau_max: PerLink,
    *,
    n: int | None = None,
    inputs: str = "u",
    outputs: str = "tau",
    name: str = "sat",
) -> CasadiIOSystem:
    """Elementwise saturation ``y_i = clip(u_i, -tau_max_i, tau_max_i)``.

    Parameters
    ----------
    tau_max : float or sequence of float
        Positive limit per channel, N m for torques (parameter
        ``"<name>.tau_max"``, the word the controllers use for their limit).
    n : int, optional
        Number of channels when ``tau_max`` is a scalar (default 1).
    inputs, outputs : str
        Signal base names: inputs ``u[i]`` and outputs ``tau[i]`` by default.
    name : str

    Examples
    --------
    >>> import controlarm
    >>> sat = controlarm.saturation(100.0, n=3)
    >>> sat.input_labels, sat.output_labels[0]
    (['u[0]', 'u[1]', 'u[2]'], 'tau[0]')
    """
    if n is None:
        n = 1 if np.ndim(tau_max) == 0 else np.shape(tau_max)[0]
    lim_default = as_per_link("tau_max", tau_max, n, minimum=0, strict=True)
    t = ca.SX.sym("t")
    u = ca.SX.sym("u", n)
    lim = ca.SX.sym("tau_max", n)
    block = SymbolicBlock.from_expressions(
        name,
        t=t,
        x=ca.SX(0, 1),
        u=u,
        p={"tau_max": lim},
        defaults={"tau_max": lim_default},
        xdot=ca.SX(0, 1),
        y=clip(u, -lim, lim),
        inputs=[f"{inputs}[{i}]" for i in range(n)],
        outputs=[f"{outputs}[{i}]" for i in range(n)],
        states=[],
        docs={"tau_max": "saturation limit per channel"},
        bounds={"tau_max": (0.0, True)},
        doc="saturation",
    )
    return CasadiIOSystem(block)
