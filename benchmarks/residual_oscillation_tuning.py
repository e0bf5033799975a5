"""A PID tuned against hunting on the paper's arm with a sticking elbow, checked by hand.

Run ``python benchmarks/residual_oscillation_tuning.py [--gains FILE] [--horizon 60]
[--settling 0] [--compare] [--json FILE]`` (one nominal tuning, 274 s at a load of 12 on two
cores, half of it compiling the NLP; ``--compare`` tunes the problem without the
requirement as well).

Issue 25's done-when 2, second half: "gains tuned with the residual-oscillation requirement
have none (independent 60 s simulation)". The arm is Table 2's with the elbow of
docs/arm_real.rst's hunting example (joint 2: Coulomb 1 N m, static 2 N m, Stribeck
velocity 0.01 rad/s; the other joints without friction).

1. *Tune* (controlarm): the PID that meets the default requirements on this arm's
   frictionless twin, ``pid_quintic`` (its reference a quintic move to the unit steps over
   1.5 s, its derivative on the filtered error, conditional integration at 100 N m), with
   the PID kind's requirements (overshoot and undershoot at most 2 %, error at rest at most
   0.1 % of the step) and ``ResidualOscillation(0.05)``, on the nominal arm; the default
   solver, but up to 250 IPOPT iterations and no settling search (``--settling N``: N
   steps of it). The tuner's own all-time verification decides ``success``.
2. *Check* (nothing of controlarm): :class:`HandLoop` below, the arm from Newton's law for
   its point masses (``hand_planar.py``), the PID law typed out, the dry friction exact (a
   joint sticks while the torque holding it stays within ``+-F_s (1 + TIE)``), its
   switchings located by ``scipy.integrate.solve_ivp``'s events on DOP853, run for
   ``--horizon`` s. Over the run's second half it measures each joint's residual
   oscillation (half its range, % of the step) and its error at the end, for the tuned
   gains and for the docs' hunting gains
   (``HUNTING``: Table 3's PID with ``ki`` raised to (300, 600, 300), in the hunting
   example's own structure and in the tuned one).
3. *Report*: the gains, the tuner's checks, both simulators' figures, wall times and the
   machine's load. Exit status 0 when the tuning succeeds, the tuned loop has no residual
   oscillation above the limit by the hand check and the hunting gains do; 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from hand_planar import mass_bias, solve_free
from scipy.integrate import solve_ivp

ELBOW: dict[str, Any] = {
    "coulomb": (0.0, 1.0, 0.0),
    "static": (0.0, 2.0, 0.0),
    "stribeck_velocity": 0.01,
}
"""The hunting example's friction (docs/make_figures.py's ``ELBOW_STICTION``)."""

HUNTING: dict[str, Any] = {
    "kp": (90.0, 100.0, 75.0),
    "ki": (300.0, 600.0, 300.0),
    "kd": (90.0, 15.0, 15.0),
}
"""The hunting example's gains (docs/make_figures.py's ``HUNTING_PID``)."""

LIMIT = 0.05
"""The residual-oscillation limit, % of the step."""

TIE = 1e-9
"""A stuck joint breaks away once the torque holding it exceeds ``F_s (1 + TIE)``: at a
holding torque of exactly ``F_s`` it sticks (the loops here creep up to the set point with
the elbow held at ``F_s``; without the margin such a joint breaks away and stops again at
one instant, for ever)."""

MAX_ITER = 250
"""IPOPT's iterations (the PID kind's default is 80; the tuning here took 74)."""

NUDGE = 1e-4
"""s: how long a joint that broke away and stopped at the same instant is held."""

TAU_MAX = 100.0
MOVE_TIME = 1.5  # s, pid_quintic's reference_time
FILTER_TIME = 0.01  # s, the derivative filter of derivative="error"


@dataclass(frozen=True)
class HandLoop:
    """A planar arm with exact joint friction under a saturated PID, typed by hand.

    The arm (DESIGN.md's reading of the paper): relative angles, ``q[0]`` from the
    horizontal, a point mass ``m_i`` at the end of link ``i``, the inertia ``J_i`` turning
    with the link's absolute angle, gravity along ``-y``. Friction ``b qd + (F_c + (F_s -
    F_c) exp(-(qd / v_s)^2)) sign(qd)``; a joint with ``F_s > 0`` at rest sticks while the
    torque holding it is within ``+-F_s``. The law: ``e = r(t) - q``, ``u = kp e + ki xi +
    D``, ``D = -kd qd`` (``derivative="measurement"``) or ``kd (e - xf) / T_f`` with ``xf' =
    (e - xf) / T_f`` (``"error"``); ``tau = clip(u, -tau_max, tau_max)``; ``xi' = e``, held at
    0 while ``|u| > tau_max`` and ``e u > 0``. ``r`` is the step itself (``move_time``
    None) or the quintic ``10 s^3 - 15 s^4 + 6 s^5`` of ``s = t / move_time`` to it.
    State: ``q``, ``qd``, ``xi`` (and ``xf``).
    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    inertias: tuple[float, ...]
    coulomb: tuple[float, ...]
    static: tuple[float, ...]
    stribeck_velocity: float
    kp: tuple[float, ...]
    ki: tuple[float, ...]
    kd: tuple[float, ...]
    target: tuple[float, ...] = (1.0, 1.0, 1.0)
    derivative: str = "measurement"
    move_time: float | None = None
    tau_max: float = TAU_MAX
    filter_time: float = FILTER_TIME
    friction: tuple[float, ...] = (0.0, 0.0, 0.0)

    @property
    def n(self) -> int:
        return len(self.lengths)

    def reference(self, t: float) -> list[float]:
        """``r(t)`` (from ``q = 0``)."""
        if self.move_time is None or t >= self.move_time:
            return list(self.target)
        s = max(t, 0.0) / self.move_time
        return [r * (10 * s**3 - 15 * s**4 + 6 * s**5) for r in self.target]

    def mass_bias(self, q: list[float], qd: list[float]) -> tuple[list[list[float]], list[float]]:
        """``M(q)`` and ``h = C(q, qd) qd + g(q)``: :func:`hand_planar.mass_bias`."""
        return mass_bias(self.lengths, self.masses, self.inertias, q, qd)

    def law(self, t: float, x: list[float]) -> tuple[list[float], list[float]]:
        """The applied torque and the controller's state derivative, in plain floats."""
        n, T = self.n, self.filter_time
        r = self.reference(t)
        out_tau, d_xi, d_xf = [], [], []
        for i in range(n):
            e = float(r[i]) - x[i]
            u = self.kp[i] * e + self.ki[i] * x[2 * n + i]
            if self.derivative == "error":
                xf = x[3 * n + i]
                u += self.kd[i] * (e - xf) / T
                d_xf.append((e - xf) / T)
            else:
                u -= self.kd[i] * x[n + i]
            hold = abs(u) > self.tau_max and e * u > 0
            d_xi.append(0.0 if hold else e)
            out_tau.append(min(max(u, -self.tau_max), self.tau_max))
        return out_tau, d_xi + d_xf

    def dry_level(self, v: float, i: int) -> float:
        """The dry friction's level at speed ``v`` on joint ``i`` (``F_s`` at rest)."""
        fc, fs = self.coulomb[i], self.static[i]
        return fc + (fs - fc) * math.exp(-((v / self.stribeck_velocity) ** 2))

    def solve(self, t: float, x: Any, modes: Any) -> tuple[list[float], ...]:
        """Accelerations with the joints in ``modes`` (+-1 sliding, 0 stuck, 1 for a joint
        without dry friction), the dry friction (what holds a stuck joint) and the
        controller's state derivative: the free joints' ``M_FF qdd_F = rest_F`` by
        Gaussian elimination (``M`` is positive definite: no pivoting)."""
        n = self.n
        xs = [float(v) for v in x]
        d = [float(v) for v in modes]
        M, h = self.mass_bias(xs[:n], xs[n : 2 * n])
        tau, dctrl = self.law(t, xs)
        rest = [tau[i] - h[i] - self.viscous(i) * xs[n + i] for i in range(n)]
        for i in range(n):
            if self.static[i] > 0 and d[i] != 0:
                rest[i] -= self.dry_level(xs[n + i], i) * d[i]
        free = [i for i in range(n) if d[i] != 0]
        qdd = solve_free(M, rest, free)
        held = [rest[i] - sum(M[i][j] * qdd[j] for j in range(n)) if d[i] == 0 else 0.0
                for i in range(n)]  # fmt: skip
        return qdd, held, dctrl

    def viscous(self, i: int) -> float:
        return self.friction[i]

    def rhs(self, t: float, x: np.ndarray, modes: list[float]) -> np.ndarray:
        n = self.n
        qdd, _, dctrl = self.solve(t, x, modes)
        qd = [float(x[n + i]) if modes[i] != 0 else 0.0 for i in range(n)]
        return np.array(qd + qdd + dctrl)

    def modes_at(
        self, t: float, x: np.ndarray, breaking: int | None, keep: tuple[int, ...] = ()
    ) -> np.ndarray:
        """Joints that move slide on; joints at rest stick unless the torque holding them
        exceeds ``F_s (1 + TIE)`` (released one at a time, the largest excess first; those
        in ``keep`` stay stuck)."""
        n = self.n
        dry = np.asarray(self.static) > 0
        modes = np.where(dry, np.sign(x[n : 2 * n]), 1.0)
        fs = np.asarray(self.static) * (1 + TIE)
        while True:
            _, held, _ = self.solve(t, x, modes)
            excess = np.where(modes == 0, np.abs(held) - fs, -np.inf)
            excess[list(keep)] = -np.inf
            if breaking is not None and modes[breaking] == 0:
                excess[breaking] = np.inf
            j = int(np.argmax(excess))
            if excess[j] <= 0:
                return modes
            modes[j] = np.sign(held[j])

    def events(self, modes: np.ndarray) -> list[Any]:
        """One terminal event per dry joint: a sliding one stops, a stuck one breaks away."""
        n, out = self.n, []
        for j in np.flatnonzero(np.asarray(self.static) > 0):
            ev: Any
            if modes[j] != 0:

                def ev(t: float, y: np.ndarray, j: int = int(j), d: float = modes[j]) -> float:
                    return float(d * y[n + j])  # the sliding speed reaches zero
            else:

                def ev(t: float, y: np.ndarray, j: int = int(j), m: Any = modes) -> float:
                    return self.static[j] * (1 + TIE) - abs(self.solve(t, y, m)[1][j])

            ev.terminal, ev.direction = True, -1
            out.append((int(j), ev))
        return out

    def simulate(
        self, timepts: np.ndarray, *, rtol: float = 1e-10, atol: float = 1e-12
    ) -> tuple[np.ndarray, int]:
        """States at ``timepts`` from rest at ``q = 0`` (the controller's states 0), and
        the number of switchings.

        A joint that breaks away and stops again at the same instant (the loop at rest
        to rounding, the torque holding the joint at ``F_s``: it would do so for ever)
        is held for ``NUDGE`` s before it may break away again.
        """
        n = self.n
        x = np.zeros(3 * n + (n if self.derivative == "error" else 0))
        t0, end = float(timepts[0]), float(timepts[-1])
        modes = self.modes_at(t0, x, None)
        out = np.full((x.size, timepts.size), np.nan)
        out[:, 0] = x
        switchings, released = 0, None
        held_until: dict[int, float] = {}
        stops = [s for s in (self.move_time,) if s is not None and t0 < s < end] + [end]
        while t0 < end:
            t1 = min([next(s for s in stops if s > t0), *held_until.values()])
            events = [(j, ev) for j, ev in self.events(modes) if j not in held_until]
            sol = solve_ivp(
                lambda t, y, m=[float(v) for v in modes]: self.rhs(t, y, m), (t0, t1), x,
                method="DOP853", rtol=rtol, atol=atol, dense_output=True,
                events=[ev for _, ev in events],
            )  # fmt: skip
            if sol.status < 0:
                raise RuntimeError(
                    f"the hand-written simulation failed at t = {t0}: {sol.message}"
                )
            t_end, stuck = float(sol.t[-1]), np.flatnonzero(modes == 0)
            _fill(out, timepts, t0, sol, x, stuck, n)
            x, breaking = sol.y[:, -1].copy(), None
            held_until = {j: h for j, h in held_until.items() if h > t_end}
            if sol.status == 1:
                k = next(k for k, te in enumerate(sol.t_events) if te.size)
                j = events[k][0]
                x = sol.y_events[k][0].copy()
                if modes[j] == 0:
                    breaking = j
                else:
                    x[n + j] = 0.0  # came to rest
                    if j == released and t_end == t0:
                        held_until[j] = t_end + NUDGE
                switchings += 1
            x[stuck], x[n + stuck] = sol.y[stuck, 0], 0.0  # held where the segment began
            modes = self.modes_at(t_end, x, breaking, keep=tuple(held_until))
            x[n : 2 * n][modes == 0] = 0.0
            t0, released = t_end, breaking
        return out, switchings


def _fill(
    out: np.ndarray, timepts: np.ndarray, t0: float, sol: Any, x: np.ndarray, stuck: Any, n: int
) -> None:
    """Write a segment's states at the output times inside it (stuck joints exactly held)."""
    inside = np.flatnonzero((timepts > t0) & (timepts <= sol.t[-1]))
    if inside.size:
        out[:, inside] = sol.sol(timepts[inside])
        out[stuck[:, None], inside] = x[stuck, None]
        out[(n + stuck)[:, None], inside] = 0.0


# -- the tuning and the two checks ------------------------------------------------------

STRUCTURES: dict[str, dict[str, Any]] = {
    "quintic": {"reference": "quintic", "reference_time": MOVE_TIME, "derivative": "error"},
    "step": {},
}
"""The tuned structure (``pid_quintic``) and the hunting example's own (a PID on the step,
derivative on the measurement), both with conditional integration at 100 N m."""


def problem(structure: str = "quintic", *, residual: bool = True, settling: int = 0) -> Any:
    """The tuning problem: the PID kind's requirements (overshoot and undershoot 2 %, error
    at rest 0.1 %, 100 N m) and ``ResidualOscillation(LIMIT)``, on the nominal arm."""
    from dataclasses import replace

    import controlarm
    from controlarm.tune import Requirements, SolverOptions, TuningProblem
    from controlarm.tune._oscillation import ResidualOscillation

    extra = (ResidualOscillation(LIMIT),) if residual else ()
    arm: Any = replace(controlarm.ArmParams.paper(), **ELBOW)  # its planar arm
    return TuningProblem(
        controller="pid",
        arm=arm,
        requirements=Requirements(tau_max=TAU_MAX, steady_state_error=0.1, extra=extra),
        uncertainty=None,
        solver=SolverOptions(
            settling_iterations=settling, minimize_settling=settling > 0, max_iter=MAX_ITER
        ),
        **STRUCTURES[structure],
    )


def hand_loop(gains: dict[str, Any], structure: str = "quintic") -> HandLoop:
    """:class:`HandLoop` for Table 2's arm with the elbow's friction (its numbers typed
    here: links of 1 kg and 0.5 m, ``J_i`` = 0.5 kg m^2) under ``gains``."""
    quintic = structure == "quintic"
    return HandLoop(
        masses=(1.0, 1.0, 1.0), lengths=(0.5, 0.5, 0.5), inertias=(0.5, 0.5, 0.5),
        coulomb=ELBOW["coulomb"], static=ELBOW["static"],
        stribeck_velocity=float(ELBOW["stribeck_velocity"]),
        kp=tuple(map(float, gains["kp"])), ki=tuple(map(float, gains["ki"])),
        kd=tuple(map(float, gains["kd"])), derivative="error" if quintic else "measurement",
        move_time=MOVE_TIME if quintic else None,
    )  # fmt: skip


def hand_figures(loop: HandLoop, horizon: float = 60.0, tail: float = 0.5) -> dict[str, Any]:
    """The hand-written run's figures per joint, in % of the (unit) step: the residual
    oscillation (half the range over the run's last ``tail``), the error at the end, the
    overshoot; and the switchings, the wall time."""
    t = np.linspace(0.0, horizon, round(horizon * 100) + 1)
    start = time.perf_counter()
    states, switchings = loop.simulate(t)
    wall = time.perf_counter() - start
    n, step = loop.n, np.asarray(loop.target)
    q, late = states[:n], t >= (1 - tail) * horizon
    return {
        "residual (%)": (100 * 0.5 * np.ptp(q[:, late], axis=1) / step).tolist(),
        "error at the end (%)": (100 * np.abs(step - q[:, -1]) / step).tolist(),
        "overshoot (%)": (100 * np.maximum(q.max(axis=1) - step, 0.0) / step).tolist(),
        "speed at the end (rad/s)": np.abs(states[n : 2 * n, -1]).tolist(),
        "switchings": switchings,
        "wall (s)": wall,
        "time": t,
        "q": q,
    }


def verification(prob: Any, gains: dict[str, Any]) -> dict[str, Any]:
    """controlarm's all-time verification of ``gains`` on ``prob``: every check, whether
    all hold, the residual oscillation per joint, the message, the wall time."""
    from controlarm.tune._verify import verify_all_time

    start = time.perf_counter()
    v = verify_all_time(prob, {k: tuple(v) for k, v in gains.items() if k in prob.gain_keys})
    wall = time.perf_counter() - start
    residual = [c.value for c in v.checks if c.requirement == "residual oscillation (%)"]
    overshoot = [c.value for c in v.checks if c.requirement == "overshoot (%)"]
    return {
        "holds": all(c.holds for c in v.checks),
        "failing": [
            f"{c.requirement} link {c.link}: {c.value:.4g} (limit {c.limit:g})"
            for c in v.checks
            if not c.holds
        ],
        "residual (%)": residual,
        "overshoot (%)": overshoot,
        "message": v.equilibria[0].message,
        "converged at (s)": v.equilibria[0].converged_at,
        "wall (s)": wall,
    }


def tuned_gains(prob: Any) -> tuple[dict[str, list[float]], dict[str, Any]]:
    """Tune ``prob`` (nominal, no minimum-time bound): the gains and the run's story."""
    from controlarm.tune import tune

    start, load = time.perf_counter(), os.getloadavg()[0]
    res = tune(prob, bound=False, progress=lambda line: print("   ", line, flush=True))
    story = {
        "success": res.success,
        "status": res.status,
        "message": res.message,
        "iterations": res.iterations,
        "wall (s)": time.perf_counter() - start,
        "load": [load, os.getloadavg()[0]],
        "checks": [(c.requirement, c.link, c.value, c.limit, c.holds) for c in res.checks],
    }
    return {k: list(map(float, v)) for k, v in res.gains.items()}, story


def _row(label: str, values: Any, fmt: str = "{:.3g}") -> str:
    return f"  {label:<34}" + " / ".join(fmt.format(v) for v in values)


def report(name: str, hand: dict[str, Any], ours: dict[str, Any]) -> None:
    """Print one gain set's figures from both simulators."""
    print(f"{name}:")
    print(_row("hand: residual 30-60 s (%)", hand["residual (%)"]))
    print(_row("hand: error at the end (%)", hand["error at the end (%)"]))
    print(_row("hand: overshoot (%)", hand["overshoot (%)"]))
    print(f"  hand: {hand['switchings']} switchings, {hand['wall (s)']:.1f} s")
    print(_row("controlarm: residual (%)", ours["residual (%)"]))
    verdict = "every requirement holds" if ours["holds"] else "; ".join(ours["failing"][:4])
    wall = ours["wall (s)"]
    took = f"{wall:.1f} s" if wall > 0.05 else "cached: the tuning ran it"
    print(f"  controlarm: {verdict} ({took})")
    if ours["message"]:
        print(f"  controlarm says: {ours['message']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--gains", help="JSON file with tuned gains (kp, ki, kd): skip tuning")
    parser.add_argument("--horizon", type=float, default=60.0, help="hand-check run, s")
    parser.add_argument("--settling", type=int, default=0, help="settling-search steps")
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument(
        "--compare", action="store_true", help="also tune the problem without the requirement"
    )
    args = parser.parse_args(argv)
    tuned_problem = problem(settling=args.settling)
    story: dict[str, Any] = {}
    if args.gains:
        with open(args.gains) as f:
            gains = {k: list(map(float, v)) for k, v in json.load(f).items()}
    else:
        print(f"tuning (load {os.getloadavg()[0]:.1f}) ...", flush=True)
        gains, story = tuned_gains(tuned_problem)
        print(f"  {story['status']}, success {story['success']}, {story['wall (s)']:.0f} s,"
              f" load {story['load'][0]:.1f} -> {story['load'][1]:.1f}")  # fmt: skip
    print(
        "tuned gains:", json.dumps({k: [float(f"{v:.6g}") for v in g] for k, g in gains.items()})
    )
    cases = {
        "tuned (pid_quintic, ResidualOscillation)": (gains, "quintic"),
        "hunting gains, in the tuned structure": (HUNTING, "quintic"),
        "hunting gains, on the step (the docs' loop)": (HUNTING, "step"),
    }
    figures: dict[str, Any] = {"gains": gains, "tuning": story, "load": os.getloadavg()[0]}
    for name, (g, structure) in cases.items():
        hand = hand_figures(hand_loop(g, structure), args.horizon)
        ours = verification(problem(structure), g)
        report(name, hand, ours)
        figures[name] = {"hand": {k: v for k, v in hand.items() if k not in ("time", "q")},
                         "controlarm": ours}  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=1, default=float)
    tuned, hunting = figures[next(iter(cases))], list(figures.values())[4:]
    if args.compare:
        print("tuning without ResidualOscillation ...", flush=True)
        other, other_story = tuned_gains(problem(residual=False, settling=args.settling))
        same = all(np.allclose(other[k], gains[k], rtol=1e-5) for k in gains)
        print(f"  {other_story['status']}, {other_story['iterations']} iterations,"
              f" {other_story['wall (s)']:.0f} s; the same gains to 1e-5: {same}")  # fmt: skip
        print(
            "  gains:", json.dumps({k: [float(f"{v:.6g}") for v in g] for k, g in other.items()})
        )
    ok = (
        (not story or story["success"])
        and tuned["controlarm"]["holds"]
        and max(tuned["hand"]["residual (%)"]) < LIMIT
        and all(max(h["hand"]["residual (%)"]) > LIMIT for h in hunting)
        and all(not h["controlarm"]["holds"] for h in hunting)
    )
    print("done-when 2, second half:", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
