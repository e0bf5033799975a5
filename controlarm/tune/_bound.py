"""A lower bound for any controller: the minimum-time move within the torque limits."""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._typing import PerLink
from ..arm import ArmParams, lagrange_model

__all__ = ["MinimumTime", "minimum_time"]


@dataclass(frozen=True)
class MinimumTime:
    """Result of :func:`minimum_time`.

    Attributes
    ----------
    time : float
        Shortest time of the move, s (NaN if the solver failed).
    success : bool
    status : str
        IPOPT's return status.
    timepts, q, tau : ndarray
        The optimal trajectory on the shooting grid.
    wall_time : float
    """

    time: float
    success: bool
    status: str
    timepts: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    wall_time: float


def minimum_time(
    arm: ArmParams,
    q0: PerLink,
    qf: PerLink,
    tau_max: float,
    *,
    intervals: int = 60,
    substeps: int = 4,
) -> MinimumTime:
    """Shortest time to move the arm from rest at ``q0`` to rest at ``qf``, ``|tau| <= tau_max``.

    A time-optimal control problem solved by direct multiple shooting (RK4
    inside each of ``intervals`` equal intervals, piecewise-constant torque)
    with IPOPT. No feedback controller meeting the same limit can settle
    sooner, so it bounds every tuned settling time from below.

    Parameters
    ----------
    arm : ArmParams
        The arm.
    q0, qf : array_like
        Initial and final joint angles, rad (rest at both ends).
    tau_max : float
        Largest joint torque, N m.
    intervals : int
        Shooting intervals (piecewise-constant torque).
    substeps : int
        RK4 steps per interval.

    Returns
    -------
    MinimumTime

    Examples
    --------
    >>> from controlarm import ArmParams
    >>> from controlarm.tune import minimum_time
    >>> res = minimum_time(ArmParams.paper(), [0, 0, 0], [1, 1, 1], 100.0, intervals=30)
    >>> res.success, 0.3 < res.time < 0.6
    (True, True)
    """
    t_start = time.perf_counter()
    n = arm.n_links
    # its smooth friction and its rotors, if any (the same parameter vector as_vectors gives)
    model = lagrange_model(n, arm.has_dry_friction, arm.motor_level)
    theta = np.concatenate(list(arm.as_vectors().values()))
    x = ca.SX.sym("x", 2 * n)
    u = ca.SX.sym("u", n)
    h = ca.SX.sym("h")
    f = ca.Function(
        "f", [x, u], [ca.vertcat(x[n:], model.forward_dynamics(x[:n], x[n:], u, theta))]
    )
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u)
        k2 = f(xk + h / 2 * k1, u)
        k3 = f(xk + h / 2 * k2, u)
        k4 = f(xk + h * k3, u)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("step", [x, u, h], [xk])

    opti = ca.Opti()
    T = opti.variable()
    X = opti.variable(2 * n, intervals + 1)
    U = opti.variable(n, intervals)
    opti.minimize(T)
    hstep = T / intervals / substeps
    for k in range(intervals):
        opti.subject_to(X[:, k + 1] == step(X[:, k], U[:, k], hstep))
    q0 = np.broadcast_to(np.asarray(q0, float), (n,))
    qf = np.broadcast_to(np.asarray(qf, float), (n,))
    opti.subject_to(X[:, 0] == np.r_[q0, np.zeros(n)])
    opti.subject_to(X[:, -1] == np.r_[qf, np.zeros(n)])
    opti.subject_to(opti.bounded(-tau_max, ca.vec(U), tau_max))
    opti.subject_to(opti.bounded(0.01, T, 20.0))
    opti.set_initial(T, 1.0)
    s = np.linspace(0, 1, intervals + 1)
    opti.set_initial(X[:n, :], q0[:, None] + (qf - q0)[:, None] * s[None, :])
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 500})
    try:
        sol = opti.solve()
        stats = sol.stats()
        Tv = float(sol.value(T))
        Xv, Uv = np.array(sol.value(X)), np.array(sol.value(U)).reshape(n, intervals)
        ok = bool(stats["success"])
        status = stats["return_status"]
    except RuntimeError:
        stats = opti.stats()
        Tv, Xv, Uv = (
            float("nan"),
            np.full((2 * n, intervals + 1), np.nan),
            np.full((n, intervals), np.nan),
        )
        ok, status = False, stats.get("return_status", "failed")
    return MinimumTime(
        time=Tv if ok else float("nan"),
        success=ok,
        status=str(status),
        timepts=np.linspace(0, Tv if ok else 1.0, intervals + 1),
        q=Xv[:n],
        tau=Uv,
        wall_time=time.perf_counter() - t_start,
    )
