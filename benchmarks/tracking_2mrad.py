"""Issue 27, done-when 3: the paper's arm along a 4-waypoint pick-and-place within 2 mrad.

Run ``python benchmarks/tracking_2mrad.py --out DIR [--cases nominal,robust,corners,
corners_sampled] [--random 16] [--horizon 3] [--max-iter 150]``. ``DIR`` must not
exist: the results are written into a temporary directory beside it, which is then
renamed to ``DIR`` (never overwritten).

What it does
------------
1. Tunes :func:`controlarm.computed_torque` (``tau = M(q) (qdd_ref + kp e + kd de) +
   C(q, qd) qd + g(q)`` with the controller's own model of the arm, the nominal
   ``ArmParams.paper()``) for ``TrackingError(0.002)`` and the default 100 N m torque
   limit along the move of docs/margins.rst: waypoints ``[0, 0, 0]``,
   ``[0.8, -0.6, 0.5]``, ``[1.2, -0.2, 0.9]``, ``[0.6, 0.4, 0.3]`` rad timed by
   ``v_max = (1, 1, 1.5)`` rad/s and ``a_max = (2, 2, 3)`` rad/s^2 (quintic segments),
   from :data:`START`. Cases: ``nominal`` (``uncertainty=None``, the plant is the
   model); ``robust`` (the default uncertainty, +-10 % on every mass, length and
   inertia of the plant, the controller's model nominal); ``corners``
   (``uncertainty=None`` with six more scenarios, the plant at the corners of the box
   worst to first order for the start, :func:`worst_corners`); ``corners_sampled``
   (the same with the law sampled every :data:`SAMPLE_TIME`).
2. Checks the tuned gains independently of controlarm's simulator: the arm's
   dynamics typed here by hand (absolute angles, checked against the sympy
   derivation of ``tests/_sympy_arm.py`` at random states), the law typed by hand,
   the reference by hand (rest-to-rest quintics ``10 u^3 - 15 u^4 + 6 u^5`` between
   the waypoints, the segment durations ``max_j max(15/8 |d_j| / v_j,
   sqrt(10 / sqrt(3) |d_j| / a_j))`` computed here and compared with the
   reference's), integrated by ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10,
   atol 1e-12, output every millisecond) over the move and ``--horizon`` seconds
   after it, on the nominal arm, the 512 corners of the +-10 % box and ``--random``
   arms drawn uniformly in it (a sampled law: the torque computed at each instant
   and held while ``solve_ivp`` integrates to the next). Past the horizon the claim
   rests on the rest point: its speed at the end and the eigenvalues of the
   hand-written loop's Jacobian there (central differences) in the left half-plane
   (sampled: of the per-sample map, inside the unit circle; the figure reported as
   ``slowest_eigenvalue`` is then the largest modulus).

Writes ``results.json`` (every figure) and ``summary.txt`` (the table docs/margins.rst
quotes).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
WAYPOINTS = ((0.0, 0.0, 0.0), (0.8, -0.6, 0.5), (1.2, -0.2, 0.9), (0.6, 0.4, 0.3))
V_MAX = (1.0, 1.0, 1.5)
A_MAX = (2.0, 2.0, 3.0)
TAU_MAX = 100.0
LIMIT = 0.002
BOUNDS = {"kp": (1.0, 20000.0), "kd": (0.1, 500.0)}
SAMPLE_TIME = 0.005  # s, case corners_sampled: the law at 200 Hz, the torque held
START = (3000.0, 120.0)  # kp 1/s^2, kd 1/s: near the +-10 % arms' need (see the docs)
# the paper's arm (Table 2), typed here: masses kg, lengths m, inertias kg m^2
PAPER = {"m": (1.0, 1.0, 1.0), "L": (0.5, 0.5, 0.5), "J": (0.5, 0.5, 0.5), "g": 9.81}


# --- the arm by hand ----------------------------------------------------------------


@dataclass(frozen=True)
class HandArms:
    """``N`` serial planar arms of ``n`` links at once: point masses ``m`` at the link
    ends (length ``L``), inertias ``J`` on the absolute angular velocities, gravity
    ``g`` along -y; ``m``, ``L``, ``J`` of shape ``(N, n)``."""

    m: np.ndarray
    L: np.ndarray
    J: np.ndarray
    g: float = 9.81

    def __post_init__(self) -> None:
        beyond = np.cumsum(self.m[:, ::-1], axis=1)[:, ::-1]  # mass at and beyond link a
        idx = np.arange(self.m.shape[1])
        mu = beyond[:, np.maximum.outer(idx, idx)]
        object.__setattr__(self, "LL", self.L[:, :, None] * self.L[:, None, :] * mu)
        object.__setattr__(self, "gl", self.g * mu[:, idx, idx] * self.L)

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M(q)`` (N, n, n), ``C(q, qd) qd`` and ``g(q)`` (N, n) from the absolute
        angles ``phi = S q`` (``S`` lower-triangular ones), ``mu_ab`` the mass at and
        beyond link ``max(a, b)``: ``D_ab = mu_ab L_a L_b cos(phi_a - phi_b) + J_a
        delta_ab``, ``h_a = sum_b mu_ab L_a L_b sin(phi_a - phi_b) omega_b^2``
        (``omega = S qd``), ``gphi_a = g mu_aa L_a cos(phi_a)``; ``M = S^T D S``,
        ``C qd = S^T h``, ``g = S^T gphi`` (``S^T v`` is the reversed cumulative sum)."""
        phi, om = np.cumsum(q, axis=1), np.cumsum(qd, axis=1)
        dphi = phi[:, :, None] - phi[:, None, :]
        LL: np.ndarray = self.LL  # type: ignore[attr-defined]
        D = LL * np.cos(dphi)
        D[:, range(D.shape[1]), range(D.shape[1])] += self.J
        h = np.einsum("kab,kb->ka", LL * np.sin(dphi), om * om)
        gphi = self.gl * np.cos(phi)  # type: ignore[attr-defined]
        M = np.cumsum(np.cumsum(D[:, ::-1, ::-1], axis=1), axis=2)[:, ::-1, ::-1]
        return M, np.cumsum(h[:, ::-1], axis=1)[:, ::-1], np.cumsum(gphi[:, ::-1], axis=1)[:, ::-1]


def paper_arms(scales: np.ndarray | None = None) -> HandArms:
    """The paper's arm, each mass, length and inertia times its factor: ``scales`` of
    shape (N, 9) ordered m1..m3, L1..L3, J1..J3 (None: the nominal arm alone)."""
    f = np.ones((1, 9)) if scales is None else np.atleast_2d(np.asarray(scales, float))
    return HandArms(
        np.array(PAPER["m"]) * f[:, 0:3],
        np.array(PAPER["L"]) * f[:, 3:6],
        np.array(PAPER["J"]) * f[:, 6:9],
        float(PAPER["g"]),  # type: ignore[arg-type]
    )


def check_against_sympy(seed: int = 7) -> float:
    """Largest difference of :meth:`HandArms.terms` from tests/_sympy_arm.py at random
    states and arms (a check of this file, not of controlarm)."""
    sys.path.insert(0, str(ROOT))
    from tests._sympy_arm import sympy_arm3

    f = sympy_arm3()
    rng = np.random.default_rng(seed)
    arms = paper_arms(rng.uniform(0.9, 1.1, (20, 9)))
    q, qd = rng.uniform(-2, 2, (20, 3)), rng.uniform(-2, 2, (20, 3))
    mine = arms.terms(q, qd)
    worst = 0.0
    for k in range(20):
        args = (q[k], qd[k], arms.m[k], arms.L[k], arms.J[k], arms.g)
        for v, name in zip(mine, ("M", "h", "G"), strict=True):
            theirs = np.asarray(f[name](*args), float).reshape(v[k].shape)
            worst = max(worst, float(np.max(np.abs(v[k] - theirs))))
    return worst


# --- the reference by hand ------------------------------------------------------------


def segment_times() -> np.ndarray:
    """Waypoint times of the quintic move at the shortest duration per segment the
    limits allow: ``max_j max(15/8 |d_j| / v_j, sqrt(10/sqrt(3) |d_j| / a_j))``."""
    q = np.array(WAYPOINTS)
    d = np.abs(np.diff(q, axis=0))
    v, a = np.array(V_MAX), np.array(A_MAX)
    T = np.max(np.maximum(15 / 8 * d / v, np.sqrt(10 / math.sqrt(3) * d / a)), axis=1)
    return np.concatenate([[0.0], np.cumsum(T)])


def reference(t: float, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``q_ref``, ``qd_ref``, ``qdd_ref`` at ``t``: rest-to-rest quintics between the
    waypoints, holding before the first and after the last."""
    q = np.array(WAYPOINTS)
    r, rd, rdd = q[0].copy(), np.zeros(3), np.zeros(3)
    for k in range(len(times) - 1):
        T = times[k + 1] - times[k]
        u = min(max((t - times[k]) / T, 0.0), 1.0)
        d = q[k + 1] - q[k]
        r += d * (10 * u**3 - 15 * u**4 + 6 * u**5)
        if 0.0 < u < 1.0:
            rd += d * (30 * u**2 - 60 * u**3 + 30 * u**4) / T
            rdd += d * (60 * u - 180 * u**2 + 120 * u**3) / T**2
    return r, rd, rdd


# --- the closed loop by hand -----------------------------------------------------------


def loop_rhs(plants: HandArms, kp: np.ndarray, kd: np.ndarray, times: np.ndarray):
    """``x' = f(t, x)`` of every arm at once, ``x = (q, qd)`` per arm flattened: the
    plants under computed torque with the nominal model, ``tau = clip(M_0 (qdd_ref +
    kp e + kd de) + (C qd)_0 + g_0, -100, 100)``, ``e = q_ref - q``."""
    N, n = plants.m.shape
    model = paper_arms()

    def torque(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        r, rd, rdd = reference(t, times)
        Mm, hm, gm = model.terms(q, qd)
        v = rdd + kp * (r - q) + kd * (rd - qd)
        return np.clip(np.einsum("kab,kb->ka", Mm, v) + hm + gm, -TAU_MAX, TAU_MAX)

    def f(t: float, x: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        X = x.reshape(N, 2 * n)
        q, qd = X[:, :n], X[:, n:]
        M, h, g = plants.terms(q, qd)
        tau = torque(t, q, qd) if held is None else held
        qdd = np.linalg.solve(M, (tau - h - g)[:, :, None])[:, :, 0]
        return np.hstack([qd, qdd]).ravel()

    return f, torque


def _sample(f, torque, x: np.ndarray, t0: float, dt: float) -> np.ndarray:
    """One sample of the zero-order hold: the torque at ``t0`` held over ``dt``."""
    n = x.size // 2
    held = torque(t0, x[None, :n], x[None, n:])
    sol = solve_ivp(
        lambda t, y: f(t, y, held), (t0, t0 + dt), x, method="DOP853", rtol=1e-11, atol=1e-13
    )
    return sol.y[:, -1]


def _held(f, torque, x0: np.ndarray, t: np.ndarray, dt: float, N: int):
    """The sampled loop by hand: at each ``k dt`` the law on the state then, held (a
    zero-order hold) while ``solve_ivp`` integrates the arm to the next instant."""
    every = round(dt / 1e-3)
    x, ys, taus = x0, [], []
    for k in range(0, t.size - 1, every):
        seg = t[k : k + every + 1]
        X = x.reshape(N, 6)
        held = torque(seg[0], X[:, :3], X[:, 3:])
        sol = solve_ivp(
            lambda tt, y, u=held: f(tt, y, u),
            (seg[0], seg[-1]),
            x,
            method="DOP853",
            t_eval=seg,
            rtol=1e-10,
            atol=1e-12,
        )
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        ys.append(sol.y[:, :-1])
        taus.append(np.repeat(held[:, :, None], seg.size - 1, axis=2))
        x = sol.y[:, -1]
    Y = np.concatenate(ys, axis=1).reshape(N, 6, -1)
    return t[: Y.shape[2]], Y, np.concatenate(taus, axis=2)


def check_arms(
    scales: np.ndarray, kp: np.ndarray, kd: np.ndarray, horizon: float, dt: float | None = None
) -> dict[str, Any]:
    """The arms of ``scales`` (N, 9) at once through the move and ``horizon`` s after
    it; per arm: the largest error per joint (whole run, move, after), the peak torque,
    the rest error and speed, the rest point's slowest eigenvalue."""
    times = segment_times()
    plants = paper_arms(scales)
    N = plants.m.shape[0]
    f, torque = loop_rhs(plants, kp, kd, times)
    t_end = times[-1] + horizon
    t = np.arange(0.0, t_end + 5e-4, 1e-3)
    x0 = np.tile(np.concatenate([np.array(WAYPOINTS[0]), np.zeros(3)]), N)
    if dt is None:
        sol = solve_ivp(f, (0.0, t[-1]), x0, method="DOP853", t_eval=t, rtol=1e-10, atol=1e-12)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        tt, Y = sol.t, sol.y.reshape(N, 6, -1)
        tau = np.stack([torque(tk, Y[:, :3, k], Y[:, 3:, k]) for k, tk in enumerate(tt)], axis=2)
    else:
        tt, Y, tau = _held(f, torque, x0, t, dt, N)
    ref = np.array([reference(tk, times)[0] for tk in tt]).T  # (3, T)
    err = np.abs(Y[:, :3] - ref[None])
    moving = tt <= times[-1]
    xe = Y[:, :, -1]
    slowest = []
    for k in range(N):
        fk, tk_ = loop_rhs(paper_arms(scales[k]), kp, kd, times)
        if dt is None:
            cols = [(fk(t_end, xe[k] + d) - fk(t_end, xe[k] - d)) / 2e-6 for d in np.eye(6) * 1e-6]
            slowest.append(float(np.max(np.linalg.eigvals(np.column_stack(cols)).real)))
        else:  # the per-sample map's Jacobian: its largest |eigenvalue| (below 1: stable)
            cols = [
                (_sample(fk, tk_, xe[k] + d, t_end, dt) - _sample(fk, tk_, xe[k] - d, t_end, dt))
                / 2e-6
                for d in np.eye(6) * 1e-6
            ]
            slowest.append(float(np.max(np.abs(np.linalg.eigvals(np.column_stack(cols))))))
    return {
        "max_error": err.max(axis=2),
        "max_error_move": err[:, :, moving].max(axis=2),
        "max_error_after": err[:, :, ~moving].max(axis=2),
        "rms_move": np.sqrt(np.mean(err[:, :, moving] ** 2, axis=2)),
        "peak_torque": np.abs(tau).max(axis=2),
        "rest_error": xe[:, :3] - np.array(WAYPOINTS[-1]),
        "rest_speed": np.abs(xe[:, 3:]).max(axis=1),
        "slowest_eigenvalue": np.array(slowest),
        "saturated": np.any(np.abs(tau) >= TAU_MAX - 1e-9, axis=(1, 2)),
        "nfev": int(sol.nfev) if dt is None else 0,
    }


def worst_corners(kp: np.ndarray, kd: np.ndarray, variation: float = 0.1) -> np.ndarray:
    """Corners of the +-``variation`` box that are worst to first order for ``kp``,
    ``kd``: the signed error of the nominal arm and of each factor alone raised by
    ``variation`` (by :func:`check_arms`'s integration), and per joint the signs of the
    nine sensitivities at the time where their absolute sum peaks; each corner with its
    mirror (up to 6 rows of 9 scales)."""
    times = segment_times()
    scales = np.vstack([np.ones((1, 9)), 1.0 + variation * np.eye(9)])
    plants = paper_arms(scales)
    f, _ = loop_rhs(plants, kp, kd, times)
    t = np.arange(0.0, times[-1] + 1.0 + 5e-4, 1e-3)
    x0 = np.tile(np.concatenate([np.array(WAYPOINTS[0]), np.zeros(3)]), scales.shape[0])
    sol = solve_ivp(f, (0.0, t[-1]), x0, method="DOP853", t_eval=t, rtol=1e-9, atol=1e-11)
    Y = sol.y.reshape(scales.shape[0], 6, -1)[:, :3]
    S = Y[1:] - Y[0]  # (9, 3, T): the error's change per factor
    corners = []
    for j in range(3):
        k = int(np.argmax(np.abs(S[:, j]).sum(axis=0)))
        sign = np.where(S[:, j, k] >= 0, 1.0, -1.0)
        corners += [1.0 + variation * sign, 1.0 - variation * sign]
    return np.unique(np.round(np.array(corners), 12), axis=0)


def check_gains(
    kp: np.ndarray,
    kd: np.ndarray,
    horizon: float,
    random: int,
    seed: int = 2027,
    dt: float | None = None,
) -> dict[str, Any]:
    """:func:`check_arms` on the nominal arm, the 512 corners of +-10 % and ``random``
    uniform draws; the nominal arm's figures and the worst of each over the others."""
    scales = np.vstack(
        [
            np.ones((1, 9)),
            np.array(list(itertools.product((0.9, 1.1), repeat=9))),
            np.random.default_rng(seed).uniform(0.9, 1.1, (random, 9)),
        ]
    )
    r = check_arms(scales, kp, kd, horizon, dt)
    worst = 1 + int(np.argmax(r["max_error"][1:].max(axis=1)))
    return {
        "nominal": {k: np.asarray(v)[0].tolist() for k, v in r.items() if k != "nfev"},
        "arms": int(scales.shape[0] - 1),
        "worst_max_error": r["max_error"][1:].max(axis=0).tolist(),
        "worst_max_error_after": r["max_error_after"][1:].max(axis=0).tolist(),
        "worst_rest_error": np.abs(r["rest_error"][1:]).max(axis=0).tolist(),
        "worst_arm_scale": scales[worst].tolist(),
        "worst_arm": {k: np.asarray(v)[worst].tolist() for k, v in r.items() if k != "nfev"},
        "worst_peak_torque": r["peak_torque"][1:].max(axis=0).tolist(),
        "worst_rest_speed": float(r["rest_speed"][1:].max()),
        "worst_slowest_eigenvalue": float(r["slowest_eigenvalue"][1:].max()),
        "any_saturated": bool(r["saturated"][1:].any()),
        "fails": int((r["max_error"][1:].max(axis=1) > LIMIT).sum()),
        "nfev": r["nfev"],
    }


# --- the tuning ------------------------------------------------------------------------


def tune_case(case: str, max_iter: int, kp_max: float = BOUNDS["kp"][1]) -> dict[str, Any]:
    """Tune computed torque for the 2 mrad move, ``case`` "nominal" or "robust", from
    :data:`START` (``samples=1``: the first stage is the start alone; nominally every
    gain tracks the move exactly, so the 64 points of the default stage tie)."""
    import controlarm
    from controlarm.arm import as_arm
    from controlarm.tune import (
        Bounds,
        Requirements,
        Scenario,
        SolverOptions,
        TuningProblem,
        Uncertainty,
        tune,
    )

    arm = controlarm.ArmParams.paper()
    move = controlarm.waypoints([list(w) for w in WAYPOINTS], v_max=V_MAX, a_max=A_MAX)
    dt = SAMPLE_TIME if case.endswith("sampled") else None
    ct = controlarm.computed_torque(arm, START[0], START[1], tau_max=TAU_MAX, dt=dt)
    scenarios: tuple[Scenario, ...] = (Scenario(reference=move, name="pick"),)
    corners = None
    if case.startswith(
        "corners"
    ):  # the plant at the worst corners for the start, the model nominal
        corners = worst_corners(np.full(3, START[0]), np.full(3, START[1]))
        scenarios += tuple(
            Scenario(reference=move, arm=as_arm(_scaled(arm, c)), name=f"corner{k}")
            for k, c in enumerate(corners)
        )
    problem = TuningProblem(
        controller=ct,
        tunable=("kp", "kd"),
        arm=as_arm(arm),
        scenarios=scenarios,
        requirements=Requirements(tracking_error=LIMIT, tau_max=TAU_MAX),
        bounds=Bounds(kp=(BOUNDS["kp"][0], kp_max), kd=BOUNDS["kd"]),
        solver=SolverOptions(duration=5.0, minimize_settling=False, samples=1, max_iter=max_iter),
        uncertainty=Uncertainty() if case == "robust" else None,
    )
    start = time.perf_counter()
    res = tune(problem, bound=False, progress=lambda s: print(f"[{case}] {s}", flush=True))
    wall = time.perf_counter() - start
    times = dict(move.values)["times"]
    at_bound = {
        k: [bool(min(abs(v - lo), abs(v - hi)) <= 1e-3 * (hi - lo)) for v in vals]
        for k, vals in res.gains.items()
        for lo, hi in [(BOUNDS[k][0], kp_max) if k == "kp" else BOUNDS[k]]
    }
    return {
        "case": case,
        "success": bool(res.success),
        "status": res.status,
        "message": res.message,
        "iterations": int(res.iterations),
        "wall_time": wall,
        "timings": {k: float(v) for k, v in res.timings.items()},
        "gains": {k: list(map(float, v)) for k, v in res.gains.items()},
        "at_bound": at_bound,
        "reference_times": list(map(float, times)),
        "checks": [
            {
                "requirement": c.requirement,
                "link": c.link,
                "scenario": c.scenario,
                "value": float(c.value),
                "limit": float(c.limit),
                "holds": bool(c.holds),
            }
            for c in res.checks
        ],
        "robust": None if res.robust is None else str(res.robust),
        "corners": None if corners is None else corners.tolist(),
    }


def _scaled(arm: Any, c: np.ndarray) -> Any:
    """``arm`` (ArmParams) with its masses, lengths and inertias times ``c`` (9)."""
    return replace(
        arm,
        masses=tuple(np.multiply(arm.masses, c[0:3])),
        lengths=tuple(np.multiply(arm.lengths, c[3:6])),
        inertias=tuple(np.multiply(arm.inertias, c[6:9])),
    )


def _summary(results: dict[str, Any]) -> str:
    lines = [
        f"sympy check of the hand arm: {results['sympy_check']:.2e}",
        f"segment times by hand: {results['hand_times']}",
    ]
    for c in results["cases"]:
        lines.append(f"== {c['case']}: {c['status']} ({c['message']}), {c['wall_time']:.1f} s")
        lines.append(f"   gains: {c['gains']}  at bound: {c['at_bound']}")
        for ch in c["checks"]:
            lines.append(
                f"   tuner check {ch['requirement']} link {ch['link']}: {ch['value']:.6g} "
                f"(limit {ch['limit']:g}) {'ok' if ch['holds'] else 'FAILS'}"
            )
        ind = c["independent"]
        nom = ind["nominal"]
        lines.append(
            "   independent, nominal arm: max error (mrad) "
            + "/".join(f"{1e3 * v:.4g}" for v in nom["max_error"])
            + " (move "
            + "/".join(f"{1e3 * v:.4g}" for v in nom["max_error_move"])
            + ", after "
            + "/".join(f"{1e3 * v:.4g}" for v in nom["max_error_after"])
            + "), peak torque "
            + "/".join(f"{v:.1f}" for v in nom["peak_torque"])
            + f" N m, rest speed {nom['rest_speed']:.1e}, slowest eigenvalue "
            f"{nom['slowest_eigenvalue']:.3g}"
        )
        lines.append(
            f"   independent, {ind['arms']} arms of +-10 %: worst max error (mrad) "
            + "/".join(f"{1e3 * v:.4g}" for v in ind["worst_max_error"])
            + f", {ind['fails']} over 2 mrad, worst peak torque "
            + "/".join(f"{v:.1f}" for v in ind["worst_peak_torque"])
            + f" N m, saturated: {ind['any_saturated']}, slowest eigenvalue "
            f"{ind['worst_slowest_eigenvalue']:.3g}, rest speed {ind['worst_rest_speed']:.1e}"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="directory to create (must not exist)")
    ap.add_argument("--cases", default="nominal,robust,corners", help="of nominal,robust,corners")
    ap.add_argument("--random", type=int, default=16, help="random arms in the check (16)")
    ap.add_argument("--horizon", type=float, default=3.0, help="seconds after the move (3)")
    ap.add_argument("--max-iter", type=int, default=150, help="IPOPT iterations per run (150)")
    ap.add_argument("--kp-max", type=float, default=BOUNDS["kp"][1], help="kp's upper bound")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if out.exists():
        print(f"--out {out} exists; give a new directory", file=sys.stderr)
        return 2
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in cases if c not in ("nominal", "robust", "corners", "corners_sampled")]
    if bad or not cases:
        print(f"--cases must name nominal, robust, corners, got {args.cases!r}", file=sys.stderr)
        return 2
    results: dict[str, Any] = {
        "sympy_check": check_against_sympy(),
        "hand_times": segment_times().tolist(),
        "cases": [],
    }
    for case in cases:
        res = tune_case(case, args.max_iter, args.kp_max)
        if not np.allclose(res["reference_times"], results["hand_times"], rtol=0, atol=1e-12):
            raise RuntimeError(
                f"the reference's times {res['reference_times']} are not the hand ones"
            )
        start = time.perf_counter()
        kp, kd = np.array(res["gains"]["kp"]), np.array(res["gains"]["kd"])
        dt = SAMPLE_TIME if case.endswith("sampled") else None
        res["independent"] = check_gains(kp, kd, args.horizon, args.random, dt=dt)
        res["independent_time"] = time.perf_counter() - start
        results["cases"].append(res)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    (tmp / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    (tmp / "summary.txt").write_text(_summary(results))
    os.rename(tmp, out)  # fails if out appeared meanwhile: never overwritten
    print(_summary(results), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
