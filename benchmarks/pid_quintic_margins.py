"""Issue 27, done-when 2: ``pid_quintic`` with phase margin >= 45 deg and gain margin >= 6 dB
at every pose, plus the default step requirements, on the paper's arm (nominal).

Run ``python benchmarks/pid_quintic_margins.py [--tune] [--tune-check-poses 5]
[--search] [--max-fev 145] [--ipopt] [--max-iter 80] [--check-poses 9] [--out FILE.json]``.

What it does
------------
0. ``--tune``: the tuner itself, as ``python -m controlarm.tune --controller pid_quintic
   --set requirements.phase_margin=45 --set requirements.gain_margin=6 --set
   solver.max_iter=250 --set solver.minimize_settling=false --uncertainty 0
   --monte-carlo 0 --no-bound`` runs it (``--settling-search``: with the settling
   search, which costs an IPOPT run per step; the margin rows on 5 x 5 x 5 poses),
   its own exact verification of each candidate on
   ``--tune-check-poses`` per joint (default 5: the 9 x 9 x 9 check costs minutes per
   candidate); then step 2 checks the tuned gains on ``--check-poses``. Prints IPOPT's
   status, iterations, the wall times and the gains. ``--gains FILE`` checks the gains
   of a ``gains.toml`` the command line wrote instead of :data:`GAINS`.
1. ``--search``: a Nelder-Mead search (scipy) in log gains, ``kp``, ``T_i = kp / ki``
   and ``kd`` per joint, from :data:`START`, on the *exact* figures: the step
   requirements of the nominal ``pid_quintic`` problem by :func:`controlarm.tune.verify`
   (overshoot, undershoot, steady-state error, torque, stability, at rest), and the
   phase and gain margins by :func:`controlarm.loop_margins` at :data:`SEARCH_POSES`
   (20 poses where the joint loops were worst on the 5 x 5 x 5 grid: ``q1 = +-pi/2``, the
   largest gravity stiffness, with the inertia extremes of ``q2, q3``). The penalty
   asks for 0.3 % more than the step limits and 2 deg and 1 dB more than the margins'.
   The gains stay within the problem's bounds (``T_i <= 2 s``, ``ki <= 3000``).
   Without ``--search`` the stored :data:`GAINS` (the search's result, rounded) are used.
   (The search is deterministic: 145 evaluations, some 8 min at a load of 6-8, give
   :data:`GAINS` before rounding; 250 go on to trade undershoot for phase margin.)
2. The exact check of the gains: :func:`controlarm.tune.verify` of the problem with
   ``PhaseMargin(45)`` and ``GainMargin(6)`` checked on the ``--check-poses`` grid
   (9 x 9 x 9 = 729 poses), every requirement with its value; the worst margin per
   joint and its pose; and, at those poses, the peak of ``|S_i|`` and the disk margin
   against the earlier NLP's sufficient rows (``|S_i| <= 1.307`` for 45 deg, disk
   margin >= 0.665 for 6 dB), which say why IPOPT found those rows infeasible, and the
   NLP's rows now (:mod:`controlarm.tune._margin_rows`) at those poses.
3. ``--ipopt``: the tuner's own IPOPT (``controlarm.tune._solve._Tuning``, its NLP with
   the margin rows on 5 x 5 x 5, its exact check of the point on 5 x 5 x 5) from the
   gains, one local start (no settling search), and how many of the NLP's rows the
   gains violate.

Prints every figure (and writes them to ``--out`` as JSON).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

SETTINGS: dict[str, Any] = {  # --controller pid_quintic --uncertainty 0, with the margins
    "reference": "quintic",
    "reference_time": 1.5,
    "derivative": "error",
    "uncertainty": 0,
    "requirements.phase_margin": 45.0,
    "requirements.gain_margin": 6.0,
    "requirements.margin_poses": 5,
}
PM_MIN, GM_MIN = 45.0, 6.0
# kp from the 2 % undershoot at the start (the integrator starts empty: the arm first
# sags by about g(0) / kp = (29.4, 14.7, 4.9) / kp); T_i = 2 s (the bound) on link 1,
# 0.5 s on links 2-3 (their gravity torque changes sign along the move); kd ~ 2 sqrt(J kp)
START = {"kp": (1200.0, 1000.0, 700.0), "ti": (2.0, 0.5, 0.5), "kd": (100.0, 60.0, 30.0)}
GAINS = {  # the search's best of 145 evaluations (--search), to 4 digits (T_i <= 2 s kept)
    "kp": (1334.0, 748.6, 346.5),
    "ki": (667.0, 1620.0, 656.2),
    "kd": (72.11, 34.95, 21.36),
}
WORST_POSES = (  # the exact check's worst poses of GAINS on 9 x 9 x 9, rad
    (-math.pi / 2, -math.pi, 0.0),  # link 1's phase margin, 48.65 deg (hanging, folded)
    (-math.pi / 2, 0.0, 0.0),  # link 2's phase margin, 51.02 deg (hanging, stretched)
    (math.pi, 3 * math.pi / 4, -math.pi / 4),  # link 3's phase margin, 54.64 deg
    (math.pi / 2, 0.0, 0.0),  # every link's gain margin, 23.99, 15.52, 20.99 dB (upright)
)
_P = math.pi
_SHAPES = ((0, 0), (0, _P / 2), (0, _P), (_P / 2, 0), (_P / 2, _P / 2), (_P / 2, _P))
_SHAPES += ((_P / 2, -_P / 2), (_P, 0), (_P, _P / 2), (_P, _P))
SEARCH_POSES = np.array([(q1, q2, q3) for q1 in (-_P / 2, _P / 2) for q2, q3 in _SHAPES])
"""The search's poses: upright and hanging, with 10 shapes of links 2-3 (the arm's mirror
image, ``q2, q3 -> -q2, -q3``, has the same loops at ``q1 = +-pi/2``)."""


def problem(check_poses: int = 9, margins: bool = True) -> Any:
    """The nominal ``pid_quintic`` problem (the margins checked on ``check_poses`` per
    joint; ``margins=False``: the default step requirements alone)."""
    from controlarm.tune import TuningProblem

    s = dict(SETTINGS, **{"requirements.margin_check_poses": check_poses})
    if not margins:
        s = {k: v for k, v in s.items() if not k.startswith("requirements.")}
    return TuningProblem.from_settings(s, controller="pid")


def gains_of(kp: Any, ti: Any, kd: Any) -> dict[str, tuple[float, ...]]:
    """Gains from ``kp``, the integral time ``T_i`` and ``kd`` (one per joint)."""
    kp = np.asarray(kp, float)
    return {
        "kp": tuple(float(v) for v in kp),
        "ki": tuple(float(v) for v in kp / np.asarray(ti, float)),
        "kd": tuple(float(v) for v in kd),
    }


def step_figures(steps: Any, gains: dict) -> tuple[np.ndarray, np.ndarray, list]:
    """Overshoot and undershoot per link (%) and the other failed checks."""
    from controlarm.tune import verify

    checks = verify(steps, gains)[1]
    os_ = np.array([c.value for c in checks if c.requirement.startswith("overshoot")])
    us = np.array([c.value for c in checks if c.requirement.startswith("undershoot")])
    other = [c for c in checks if not c.holds and not c.requirement.startswith(("over", "under"))]
    return os_, us, other


def margin_figures(steps: Any, gains: dict, poses: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per joint the smallest phase margin (deg) and gain margin (|dB|) over ``poses``
    (0 where a loop is unstable), as the requirements' checks take them."""
    from controlarm.analysis import loop_margins

    rec = loop_margins(steps.arm, steps.controller_for(gains), poses, multiloop=False)
    n = steps.arm.n_links
    pm = [min(r.phase_margin if r.stable else 0.0 for r in rec if r.joint == j) for j in range(n)]
    gm = [
        min(abs(r.gain_margin) if r.stable else 0.0 for r in rec if r.joint == j) for j in range(n)
    ]
    return np.array(pm), np.array(gm)


def search(max_fev: int) -> dict[str, Any]:
    """Nelder-Mead from :data:`START` on the exact figures (see the module's docstring)."""
    from scipy.optimize import minimize

    steps = problem(margins=False)
    best: dict[str, Any] = {"penalty": math.inf, "evaluations": 0}

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = np.exp(x)
        kp = np.clip(v[:3], 1.0, 3000.0)
        ti = np.maximum(np.clip(v[3:6], 0.01, 2.0), kp / 3000.0)  # the bounds of T_i, ki
        return kp, ti, np.clip(v[6:], 0.1, 500.0)

    def penalty(x: np.ndarray) -> float:
        best["evaluations"] += 1
        kp, ti, kd = unpack(x)
        g = gains_of(kp, ti, kd)
        os_, us, other = step_figures(steps, g)
        pm, gm = margin_figures(steps, g, SEARCH_POSES)
        short = np.r_[os_ - 1.7, us - 1.7, (PM_MIN + 2 - pm) / 5, (GM_MIN + 1 - gm) / 3]
        value = float(np.sum(np.maximum(short, 0) ** 2)) + 10.0 * len(other)
        value -= 1e-3 * float(np.sum(np.minimum(pm - PM_MIN - 2, 10.0)))
        if value < best["penalty"]:
            best.update(penalty=value, kp=kp, ti=ti, kd=kd, overshoot=os_, undershoot=us)
            best.update(phase_margin=pm, gain_margin=gm)
            print(
                f"  {best['evaluations']:4d}: penalty {value:.4g}, kp {np.round(kp, 1)}, "
                f"T_i {np.round(ti, 3)}, kd {np.round(kd, 2)}; overshoot {np.round(os_, 2)}, "
                f"undershoot {np.round(us, 2)} %, PM {np.round(pm, 1)} deg, "
                f"GM {np.round(gm, 1)} dB",
                flush=True,
            )
        return value

    x0 = np.log(np.r_[START["kp"], START["ti"], START["kd"]])
    minimize(penalty, x0, method="Nelder-Mead", options={"maxfev": max_fev})
    return best


def exact_check(gains: dict, check_poses: int) -> dict[str, Any]:
    """The tuner's exact verification with the margins on the fine grid, the worst pose
    per joint and the NLP rows' figures there (see the module's docstring)."""
    import control as ct

    from controlarm.analysis import loop_margins, pose_grid
    from controlarm.tune import GainMargin, PhaseMargin, verify

    full = problem(check_poses)
    t = time.perf_counter()
    checks = verify(full, gains)[1]
    took = time.perf_counter() - t
    grid = pose_grid(full.arm, check_poses)
    rec = loop_margins(full.arm, full.controller_for(gains), grid, multiloop=False)
    w = np.geomspace(0.1, 1e4, 4001)
    joints = []
    for j in range(full.arm.n_links):
        mine = [r for r in rec if r.joint == j and r.held]
        pm = min(mine, key=lambda r: r.phase_margin if r.stable else -math.inf)
        gm = min(mine, key=lambda r: abs(r.gain_margin) if r.stable else -math.inf)
        peak = max(
            float(np.abs(ct.frequency_response(ct.feedback(1, r.loop), w).complex).max())
            for r in (pm, gm)
        )
        rows = {  # the NLP's rows of these loops (<= 0: the margin holds there)
            name: req.row_value(
                ct.frequency_response(ct.feedback(1, r.loop), req.omega).complex.ravel(), lim
            )
            for name, req, lim, r in (
                ("phase_row", PhaseMargin(PM_MIN), PM_MIN, pm),
                ("gain_row", GainMargin(GM_MIN), GM_MIN, gm),
            )
        }
        joints.append(
            {
                "joint": j,
                "phase_margin": float(pm.phase_margin),
                "phase_margin_pose": [round(float(v), 4) for v in pm.pose],
                "phase_crossover": float(pm.gain_crossover),
                "gain_margin": float(abs(gm.gain_margin)),
                "gain_margin_pose": [round(float(v), 4) for v in gm.pose],
                "disk_margin_min": float(min(r.disk_margin for r in mine)),
                "sensitivity_peak_at_worst": peak,
                "all_stable": all(r.stable for r in mine),
                **rows,
            }
        )
    rows = [
        {
            "requirement": c.requirement,
            "link": c.link,
            "value": float(c.value),
            "limit": float(c.limit),
            "holds": bool(c.holds),
        }
        for c in checks
    ]
    return {"poses": len(grid), "verify_seconds": took, "checks": rows, "joints": joints}


def ipopt_from(gains: dict, max_iter: int) -> dict[str, Any]:
    """The tuner's IPOPT (margin rows on 5 x 5 x 5) from ``gains``, one local start
    verified exactly (margins on 5 x 5 x 5), and the NLP's rows at the start; no
    settling search (each of its solves would cost as much again)."""
    import casadi as ca

    from controlarm.tune._solve import _Tuning

    p = problem(5).with_changes({"solver.max_iter": max_iter})
    t0 = time.perf_counter()
    tuning = _Tuning(p, lambda m: print(f"  [{time.perf_counter() - t0:7.1f} s] {m}", flush=True))
    tuning.build(global_stage=False)
    nlp = tuning.nlp
    x0 = np.zeros(nlp.nlp["x"].numel())
    x0[: nlp.n_gain] = nlp.coding.encode(gains)
    x0 = nlp.with_equilibria(x0)
    rows = ca.Function("g", [nlp.nlp["x"], nlp.nlp["p"]], [nlp.nlp["g"]])
    g0 = np.array(rows(x0, nlp.parameter(None, len(p.scenarios), tuning.margin))).ravel()
    start = tuning._candidate(x0, "start", math.nan, "start", 0, math.nan, None)
    cand = tuning._run(x0, None, "from the gains")
    return {
        "start_holds": bool(start.holds),
        "start_rows_violated": int(np.sum(g0 > 1e-6)),
        "start_rows": int(g0.size),
        "start_worst_row": float(g0.max()),
        "status": cand.run.status,
        "iterations": cand.run.iterations,
        "violation": float(cand.run.violation),
        "holds": bool(cand.holds),
        "worst_settling": float(cand.run.worst_settling),
        "gains": {k: [float(v) for v in vals] for k, vals in cand.run.gains.items()},
        "failed": [
            f"{c.requirement} link {c.link}: {c.value:.4g} (limit {c.limit:g})"
            for c in cand.checks
            if not c.holds
        ],
        "timings": {k: float(v) for k, v in tuning.timings.items()},
    }


def tuned(max_iter: int, check_poses: int, settling_search: bool = False) -> dict[str, Any]:
    """The tuner's own run (see the module's docstring, step 0)."""
    from controlarm.tune import tune

    p = problem(check_poses).with_changes(
        {"solver.max_iter": max_iter, "solver.minimize_settling": settling_search}
    )
    t0 = time.perf_counter()
    res = tune(
        p,
        bound=False,
        progress=lambda m: print(f"  [{time.perf_counter() - t0:7.1f} s] {m}", flush=True),
    )
    return {
        "success": bool(res.success),
        "status": res.status,
        "message": res.message,
        "iterations": int(res.iterations),
        "wall_time": float(res.wall_time),
        "timings": {k: float(v) for k, v in res.timings.items()},
        "worst_settling": float(res.worst_settling_time),
        "gains": {k: [float(v) for v in vals] for k, vals in res.gains.items()},
        "runs": [
            f"{r.label}: {r.status}, {r.iterations} iterations, margin {r.margin:.3g}, "
            f"holds {r.holds}, worst settling {r.worst_settling:.3f} s"
            for r in res.runs
        ],
        "failed": [
            f"{c.requirement} link {c.link}: {c.value:.4g} (limit {c.limit:g})"
            for c in res.checks
            if not c.holds
        ],
    }


def _print_check(check: dict[str, Any]) -> None:
    print(f"exact check ({check['poses']} poses, verify {check['verify_seconds']:.0f} s):")
    for c in check["checks"]:
        mark = "holds" if c["holds"] else "FAILS"
        print(
            f"  {c['requirement']:32s} link {c['link']}: {c['value']:9.4g} "
            f"(limit {c['limit']:g})  {mark}"
        )
    for j in check["joints"]:
        print(
            f"  link {j['joint'] + 1}: PM {j['phase_margin']:.2f} deg at {j['phase_margin_pose']}"
            f" ({j['phase_crossover']:.1f} rad/s), GM {j['gain_margin']:.2f} dB at "
            f"{j['gain_margin_pose']}, disk margin >= {j['disk_margin_min']:.3f}, "
            f"|S| peak {j['sensitivity_peak_at_worst']:.3f} at those poses; NLP rows there "
            f"{j['phase_row']:.4f} (phase), {j['gain_row']:.4f} (gain)"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", action="store_true", help="the tuner itself (then its gains)")
    ap.add_argument("--tune-max-iter", type=int, default=250, help="its IPOPT limit (250)")
    ap.add_argument("--tune-check-poses", type=int, default=5, help="its checks' grid (5)")
    ap.add_argument("--settling-search", action="store_true", help="--tune with the search")
    ap.add_argument("--gains", type=Path, help="check these gains (a gains.toml of the CLI)")
    ap.add_argument("--search", action="store_true", help="search from START (else GAINS)")
    ap.add_argument("--max-fev", type=int, default=145, help="the search's evaluations (145)")
    ap.add_argument("--ipopt", action="store_true", help="then IPOPT from the gains")
    ap.add_argument("--max-iter", type=int, default=80, help="IPOPT iterations (80)")
    ap.add_argument("--check-poses", type=int, default=9, help="exact check's grid (9)")
    ap.add_argument("--out", type=Path, help="write every figure to this JSON file")
    args = ap.parse_args(argv)
    out: dict[str, Any] = {}
    gains = GAINS
    if args.gains is not None:
        import tomllib

        table = next(iter(tomllib.loads(args.gains.read_text()).values()))
        gains = {k: tuple(float(v) for v in table[k]) for k in ("kp", "ki", "kd")}
    if args.tune:
        out["tune"] = run = tuned(args.tune_max_iter, args.tune_check_poses, args.settling_search)
        print(
            f"the tuner: {run['status']} ({'success' if run['success'] else 'no tuned result'}), "
            f"{run['iterations']} IPOPT iterations, {run['wall_time']:.0f} s; {run['message']}"
        )
        print("  runs:", *run["runs"], sep="\n    ")
        print("  timings:", {k: round(v, 1) for k, v in run["timings"].items()})
        gains = {k: tuple(v) for k, v in run["gains"].items()}
    if args.search:
        t = time.perf_counter()
        found = search(args.max_fev)
        out["search"] = {k: np.asarray(v).tolist() for k, v in found.items()}
        out["search"]["seconds"] = time.perf_counter() - t
        gains = gains_of(found["kp"], found["ti"], found["kd"])
    print("gains:", {k: [round(v, 4) for v in vals] for k, vals in gains.items()})
    out["gains"] = gains
    out["check"] = check = exact_check(gains, args.check_poses)
    _print_check(check)
    holds = all(c["holds"] for c in check["checks"])
    print("every requirement holds" if holds else "a requirement FAILS")
    if args.ipopt:
        out["ipopt"] = run = ipopt_from(gains, args.max_iter)
        print(
            f"IPOPT from these gains (they hold: {run['start_holds']}; NLP rows violated "
            f"there: {run['start_rows_violated']} of {run['start_rows']}, worst "
            f"{run['start_worst_row']:.3f}): {run['status']} after {run['iterations']} "
            f"iterations, rows violated by {run['violation']:.3g}, worst settling "
            f"{run['worst_settling']:.3f} s, requirements {'hold' if run['holds'] else 'FAIL'}"
        )
        print("  gains:", run["gains"], "failed:", run["failed"])
    if args.out:
        args.out.write_text(json.dumps(out, indent=1, default=float))
    return 0 if holds else 1


if __name__ == "__main__":
    raise SystemExit(main())
