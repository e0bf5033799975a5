"""The arm side of a sampled loop whose controller outputs motor current.

A sampled controller made by :func:`~controlarm.current_output` computes the
currents ``current[i]`` at each sample instant; the drive holds them
(zero-order hold) and the joints receive

.. math::

    \\tau_i(t) = \\mathrm{clip}(N_i K_{t,i} i_{i,k},\\;
                 N_i lo(N_i \\dot q_i(t)),\\; N_i hi(N_i \\dot q_i(t)))

over the sample, with the torque-speed line of
:mod:`controlarm.arm._motor` read at the instantaneous speed. The drive
(:func:`~controlarm.motor_drive`, no states) is therefore on the arm's side of
the loop: :class:`~controlarm.SampledLoop` integrates the diagram "drive then
arm" (:func:`~controlarm.controllers._current.drive_side`, inputs
``current[i]``, outputs ``q[i]``, ``qd[i]``) between the instants, as it
integrates the arm alone for a torque controller, with the same methods
(CVODES restarted at each instant, or RK4). Its parameters are the arm's and
the drive's (``"arm.gear_ratio"``, ``"drive.gear_ratio"``, ...); the
drive's gear ratio and motor limit must equal the arm's in every simulation
(one gear and one motor per joint). The loop's outputs ``tau[i]`` are the
drive's torque at each instant, at the start of the hold, computed after the
run from the states and the currents.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from ..arm._motor import LIMIT_KEYS
from ..blocks import CasadiIOSystem, SymbolicBlock, compile_system
from ..controllers._current import drive_side, sampled_drive

__all__ = ["ArmSide", "check_shared", "with_joint_torque"]


class ArmSide:
    """What a sampled loop integrates between instants, and how it reads the torque.

    Attributes
    ----------
    block : SymbolicBlock
        The arm's block (a torque controller) or the compiled diagram drive
        then arm (a current controller): inputs ``tau[i]`` or ``current[i]``,
        outputs ``q[i]``, ``qd[i]``, states the arm's.
    drive : CasadiIOSystem or None
        The drive (None for a torque controller).
    torque : casadi.Function or None
        ``(xa, current, pa) -> tau``: the drive's joint torque at the arm's
        state ``xa`` for the currents, ``pa`` the parameter vector of ``block``.
    """

    def __init__(self, arm: Any, controller: Any, drive: CasadiIOSystem | None):
        own = compile_system(arm)
        self.drive = sampled_drive(arm, controller, drive)
        self.torque: ca.Function | None = None
        if self.drive is None:
            self.block: SymbolicBlock = own
            return
        self.block = compile_system(drive_side(arm, self.drive))
        reader = compile_system(drive_side(arm, self.drive, torque=True))
        if reader.param_keys != self.block.param_keys:  # one diagram, two output lists
            raise RuntimeError(f"parameter order differs: {reader.param_keys}")
        n = self.drive.noutputs
        xa = ca.MX.sym("xa", self.block.nstates)
        current = ca.MX.sym("current", n)
        pa = ca.MX.sym("pa", self.block.nparams)
        y = reader.out(0, xa, current, pa)
        self.torque = ca.Function(
            "joint_torque", [xa, current, pa], [y[2 * n :]], ["xa", "current", "pa"], ["tau"]
        )


def check_shared(
    params: Mapping[str, Any], defaults: Mapping[str, Any], arm: str, drive: str
) -> None:
    """``ValueError`` when ``params`` give the drive and the arm different gears or limits.

    ``defaults`` are the loop's default parameters; a key the arm does not
    have (an arm without rotor inertia has no ``gear_ratio`` parameter) is
    the drive's alone.
    """
    merged = dict(defaults) | dict(params)
    for key in ("gear_ratio", *LIMIT_KEYS):
        a, d = f"{arm}.{key}", f"{drive}.{key}"
        if a not in merged or d not in merged:
            continue
        va, vd = (
            np.broadcast_to(np.asarray(merged[k], float), np.shape(defaults[k])) for k in (a, d)
        )
        if not np.array_equal(va, vd):
            raise ValueError(
                f"params give {d} = {vd.tolist()} and {a} = {va.tolist()}: the drive and the "
                f"arm have one {key} per joint; set both keys to the same value"
            )


def with_joint_torque(
    side: ArmSide, X: np.ndarray, Y: np.ndarray, pa: np.ndarray, n: int
) -> np.ndarray:
    """``Y`` (rows ``q``, ``qd``, ``current`` at the instants) with the drive's torque
    appended, from the arm's states ``X[:nxa]`` there; ``Y`` itself without a drive."""
    if side.torque is None:
        return Y
    nxa = side.block.nstates
    tau = side.torque.map(X.shape[1])(X[:nxa], Y[2 * n : 3 * n], pa)
    return np.vstack([Y, np.asarray(tau, dtype=float).reshape(n, X.shape[1])])
