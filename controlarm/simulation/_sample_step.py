"""One sample of a sampled-data loop, symbolically: the controller at the instant, the arm
held over the sample (see :mod:`controlarm.simulation._hybrid`).

Shared by the simulation (:class:`~controlarm.SampledLoop`) and the tuner's shooting
(``controlarm.tune._shooting``): the state ``x`` is the arm's (for a current controller, the
arm behind its drive, :mod:`controlarm.simulation._driven`) then the controller's.
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock
from ._methods import Method
from ._sensors import arm_interval

__all__ = [
    "controller_at_instant",
    "loop_functions",
    "loop_symbols",
    "plant_torque",
    "sample_instants",
]


def sample_instants(T: np.ndarray, dt: float) -> np.ndarray:
    """Indices ``k`` with ``T = T[0] + k dt``; ``ValueError`` for a time off the sample grid."""
    k = (T - T[0]) / dt
    idx = np.rint(k)
    off = np.abs(k - idx) > 1e-9 * np.maximum(1.0, np.abs(k))
    if np.any(off):
        i = int(np.argmax(off))
        raise ValueError(
            f"timepts must be sample instants timepts[0] + k dt of the controller "
            f"(dt = {dt} s): timepts[{i}] = {T[i]} is {k[i]:.6g} samples after timepts[0]"
        )
    return idx.astype(int)


@functools.lru_cache(maxsize=32)
def loop_functions(
    arm: SymbolicBlock,
    ctrl: SymbolicBlock,
    external: tuple[str, ...],
    dt: float,
    options: Method,
    codegen: bool | None,
    disturbance: bool = False,
) -> tuple[ca.Function, ca.Function]:
    """``sample(x, r, pa, pc) -> (x_next, y)`` and ``outputs(x, r, pa, pc) -> y``
    (``r``: the references, then with ``disturbance`` the torques ``d``)."""
    interval = arm_interval(arm, dt, options, codegen)
    x, r, pa, pc = loop_symbols(arm, ctrl, external, disturbance)
    tau, xc_next, y = controller_at_instant(arm, ctrl, external, x, r, pa, pc)
    xa_next = interval(x[: arm.nstates], plant_torque(tau, r, len(external)), pa)
    sample = ca.Function("sample", [x, r, pa, pc], [ca.vertcat(xa_next, xc_next), y])
    outputs = ca.Function("outputs", [x, r, pa, pc], [y])
    return sample, outputs


def loop_symbols(
    arm: SymbolicBlock, ctrl: SymbolicBlock, external: tuple[str, ...], disturbance: bool = False
):
    """MX symbols ``(x, r, pa, pc)`` of a sampled loop's state (arm then controller), its
    inputs (the references, then with ``disturbance`` one torque ``d[i]`` per joint) and
    the arm's and the controller's parameter vectors."""
    return (
        ca.MX.sym("x", arm.nstates + ctrl.nstates),
        ca.MX.sym("r", len(external) + (arm.ninputs if disturbance else 0)),
        ca.MX.sym("pa", arm.nparams),
        ca.MX.sym("pc", ctrl.nparams),
    )


def controller_at_instant(arm: SymbolicBlock, ctrl: SymbolicBlock, external, x, r, pa, pc):
    """``(tau, xc_next, y)`` at a sample instant: the torque the controller holds over
    the sample, its next state, and the loop's outputs (``q``, ``qd``, ``tau``)."""
    nxa = arm.nstates
    xa, xc = x[:nxa], x[nxa:]
    ya = arm.out(0, xa, ca.MX.zeros(arm.ninputs), pa)
    sig = {s: ya[i] for i, s in enumerate(arm.outputs)}
    sig |= {s: r[i] for i, s in enumerate(external)}
    uc = ca.vertcat(*[sig[s] for s in ctrl.inputs])
    tau_all = ctrl.out(0, xc, uc, pc)
    tau = ca.vertcat(*[tau_all[ctrl.outputs.index(s)] for s in arm.inputs])
    xc_next = ctrl.update(0, xc, uc, pc)
    n = arm.ninputs
    y = ca.vertcat(*[sig[f"q[{i}]"] for i in range(n)], *[sig[f"qd[{i}]"] for i in range(n)], tau)
    return tau, xc_next, y


def plant_torque(tau: Any, r: Any, n_references: int) -> Any:
    """The torque at the arm's joints over a sample: the controller's ``tau`` plus the
    disturbance ``d``, the inputs ``r`` after the ``n_references`` references (``tau``
    itself, the same expression, for a loop without disturbance inputs)."""
    if r.numel() == n_references:
        return tau
    return tau + r[n_references:]
