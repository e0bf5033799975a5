"""Held-out check of the exact stick-slip simulation, with a simulator of its own.

Nothing of controlarm's model or switching is used here: the planar arm's
dynamics are written from Newton's law for its point masses
(``benchmarks/hand_planar.py``, the reading of the paper in DESIGN.md), not
from a Lagrangian by automatic differentiation; the PID is typed by hand; the
switching between slip and stick is located by ``scipy.integrate.solve_ivp``'s
own events on an explicit Runge-Kutta method (DOP853), where controlarm
steps LSODA and locates events itself. The two agree to 1e-6 rad over 10 s,
sticking phases included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from dataclasses import replace as dc_replace

import numpy as np
from scipy.integrate import solve_ivp

import controlarm

from .._benchmarks import load_benchmark

hand = load_benchmark("hand_planar")
G = hand.G


@dataclass
class HeldOutArm:
    """A serial planar arm with joint friction, and optionally a PID on every joint.

    ``tau = kp (r - q) + ki xi - kd qd`` with ``xi' = r - q`` (derivative on the
    measurement); friction ``b qd + (F_c + (F_s - F_c) exp(-(qd/v_s)^2)) sign(qd)``.
    """

    masses: np.ndarray
    lengths: np.ndarray
    inertias: np.ndarray
    coulomb: np.ndarray
    static: np.ndarray
    stribeck: np.ndarray
    viscous: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gains: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    reference: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.n = len(self.lengths)
        if self.viscous.size == 0:
            self.viscous = np.zeros(n)
        floats = (self.lengths, self.masses, self.inertias, self.coulomb, self.static)
        self.lengths_f, self.masses_f, self.inertias_f, self.coulomb_f, self.static_f = (
            [float(v) for v in a] for a in floats
        )
        self.stribeck_f = [float(v) for v in self.stribeck]
        self.viscous_f = [float(v) for v in self.viscous]
        self.gains_f = None if self.gains is None else [[float(v) for v in g] for g in self.gains]
        self.reference_f = None if self.reference is None else [float(v) for v in self.reference]
        self.dry = self.static > 0

    def mass_and_bias(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M(q)`` and ``h = C(q, qd) qd + g(q)`` (:func:`hand_planar.mass_bias`)."""
        M, h = self._mh(q, qd)
        return np.array(M), np.array(h)

    def _mh(self, q, qd) -> tuple[list[list[float]], list[float]]:
        return hand.mass_bias(self.lengths_f, self.masses_f, self.inertias_f, q, qd)

    def _level(self, v: float, i: int) -> float:
        fc, fs = self.coulomb_f[i], self.static_f[i]
        return fc + (fs - fc) * math.exp(-((v / self.stribeck_f[i]) ** 2))

    def _solve(self, x: list[float], d: list[float]) -> tuple[list[float], list[float]]:
        """Accelerations in the modes ``d`` and the dry friction (holding torque if stuck),
        in plain floats: the free joints' ``M_FF qdd_F = r_F - f_F`` by elimination."""
        n = self.n
        q, qd = x[:n], x[n : 2 * n]
        M, h = self._mh(q, qd)
        rest = [-h[i] - self.viscous_f[i] * qd[i] for i in range(n)]
        if self.gains_f is not None:
            kp, ki, kd = self.gains_f
            for i in range(n):
                rest[i] += kp[i] * (self.reference_f[i] - q[i]) + ki[i] * x[2 * n + i]
                rest[i] -= kd[i] * qd[i]
        free = [i for i in range(n) if d[i] != 0]
        sliding = [rest[a] - self._level(qd[a], a) * d[a] if d[a] != 0 else 0.0 for a in range(n)]
        qdd = hand.solve_free(M, sliding, free)
        # sliding: the friction itself; stuck: the torque that holds the joint
        friction = [rest[i] - sum(M[i][j] * qdd[j] for j in range(n)) for i in range(n)]
        return qdd, friction

    def solve(self, x: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations in the modes ``d`` and the dry friction (holding torque if stuck)."""
        qdd, friction = self._solve([float(v) for v in x], [float(v) for v in d])
        return np.array(qdd), np.array(friction)

    def rhs(self, x: np.ndarray, d: list[float]) -> np.ndarray:
        n = self.n
        xs = x.tolist()
        qdd, _ = self._solve(xs, d)
        out = [xs[n + i] if d[i] != 0 else 0.0 for i in range(n)] + qdd
        if self.gains_f is not None:
            out += [self.reference_f[i] - xs[i] for i in range(n)]
        return np.array(out)

    def modes(self, x: np.ndarray, forced: int | None) -> np.ndarray:
        """Modes at an instant: moving joints slide on; joints at rest stick unless held
        by more than F_s (released one at a time, largest excess first)."""
        qd = x[self.n : 2 * self.n]
        d = np.where(self.dry, np.sign(qd), 1.0)  # a joint without dry friction is free
        while True:
            _, held = self.solve(x, d)
            excess = np.where(d == 0, np.abs(held) - self.static, -np.inf)
            if forced is not None and d[forced] == 0:
                excess[forced] = np.inf
            j = int(np.argmax(excess))
            if excess[j] <= 0:
                return d
            d[j] = np.sign(held[j])

    def simulate(
        self, t: np.ndarray, x0: np.ndarray, *, rtol: float = 1e-11, atol: float = 1e-13
    ) -> tuple[np.ndarray, list[tuple[float, int, float]]]:
        """States at the times ``t``, and the events ``(time, joint, new mode)``."""
        n = self.n
        x, t0 = np.array(x0, float), float(t[0])
        d = self.modes(x, None)
        x[n : 2 * n][d == 0] = 0.0
        out = np.full((x.size, t.size), np.nan)
        out[:, 0] = x
        log: list[tuple[float, int, float]] = []
        while t0 < t[-1]:
            joints = np.flatnonzero(self.dry)
            events = [self._event(j, d) for j in joints]
            dl = [float(v) for v in d]
            sol = solve_ivp(lambda _, y, dl=dl: self.rhs(y, dl), (t0, t[-1]), x, method="DOP853",
                            rtol=rtol, atol=atol, events=events, dense_output=True)  # fmt: skip
            assert sol.status >= 0, sol.message
            t1 = float(sol.t[-1])
            inside = np.flatnonzero((t > t0) & (t <= t1))
            stuck_q = np.flatnonzero(d == 0)
            if inside.size:
                out[:, inside] = sol.sol(t[inside])
                out[n : 2 * n, inside] *= (d != 0)[:, None]  # stuck joints hold exactly
                out[stuck_q[:, None], inside] = x[stuck_q, None]
            if sol.status == 0:
                break
            k = next(k for k, te in enumerate(sol.t_events) if te.size)
            j = int(joints[k])
            held = x[stuck_q]
            x = sol.y_events[k][0].copy()
            x[stuck_q], x[n + stuck_q] = held, 0.0
            forced = j if d[j] == 0 else None
            if forced is None:
                x[n + j] = 0.0  # came to rest
            d = self.modes(x, forced)
            x[n : 2 * n][d == 0] = 0.0
            log.append((t1, j, float(d[j])))
            t0 = t1
        return out, log

    def _event(self, j: int, d: np.ndarray):
        n = self.n
        dj = float(d[j])
        if dj != 0:

            def slides(_: float, y: np.ndarray) -> float:
                return dj * y[n + j]

            ev = slides
        else:
            mode, fs = [float(v) for v in d], self.static_f[j]

            def sticks(_: float, y: np.ndarray) -> float:
                return fs - abs(self._solve(y.tolist(), mode)[1][j])

            ev = sticks
        ev.terminal, ev.direction = True, -1  # type: ignore[attr-defined]
        return ev


def _params(**kw) -> controlarm.ArmParams:
    return controlarm.ArmParams(**kw)


def held_out(params: controlarm.ArmParams, gains=None, reference=None) -> HeldOutArm:
    """The held-out simulator for the arm of ``params`` (read as plain numbers)."""
    arr = lambda v: np.asarray(v, float)  # noqa: E731
    return HeldOutArm(
        arr(params.masses), arr(params.lengths), arr(params.inertias), arr(params.coulomb),
        arr(params.static), arr(params.stribeck_velocity), arr(params.friction),
        None if gains is None else tuple(arr(g) for g in gains),
        None if reference is None else arr(reference),
    )  # fmt: skip


PENDULUM = _params(
    masses=[1.0], lengths=[0.5], inertias=[0.05], coulomb=[0.8], static=[1.0],
    stribeck_velocity=[0.05],
)  # fmt: skip

HUNTING_GAINS = ((90.0, 100.0, 75.0), (100.0, 100.0, 100.0), (90.0, 15.0, 15.0))
"""The paper's PID with the integral gain raised from 1 to 100: it hunts on friction."""


def paper_friction() -> controlarm.ArmParams:
    """The paper's arm (Table 2) with Coulomb and Stribeck friction on every joint."""
    return dc_replace(
        controlarm.ArmParams.paper(), coulomb=(2.0, 1.0, 0.5), static=(3.0, 2.0, 1.0),
        stribeck_velocity=0.01, friction=(0.1, 0.1, 0.1),
    )  # fmt: skip


def _compare(ours: np.ndarray, theirs: np.ndarray, n: int) -> float:
    return float(np.max(np.abs(ours[:n] - theirs[:n])))


def test_the_issues_pendulum_agrees_with_the_held_out_simulator():
    # swings down from level, sticks on the way back: slip, reversal, stick
    t = np.linspace(0.0, 10.0, 1001)
    x0 = np.array([0.0, 0.0])
    ref, log = held_out(PENDULUM).simulate(t, x0)
    arm = controlarm.planar_arm(PENDULUM)
    resp = controlarm.simulate(arm, t, 0.0, initial_state=x0, rtol=1e-9, atol=1e-11)
    assert any(mode == 0 for _, _, mode in log)  # it sticks
    stuck = np.flatnonzero(ref[1] == 0.0)
    assert stuck.size > 300  # at rest for a good part of the 10 s
    assert np.all(resp.states[1, stuck] == 0.0)  # exactly at rest there too
    assert _compare(resp.states, ref, 2) < 1e-6


def test_a_one_link_pid_hunting_on_stiction_agrees_with_the_held_out_simulator():
    params = _params(
        masses=[1.0], lengths=[0.5], inertias=[0.05], coulomb=[0.5], static=[1.0],
        stribeck_velocity=[0.01],
    )  # fmt: skip
    gains = ((20.0,), (40.0,), (1.0,))
    t = np.linspace(0.0, 10.0, 2001)
    x0 = np.zeros(3)
    ref, log = held_out(params, gains, [0.5]).simulate(t, x0)
    assert sum(mode == 0 for _, _, mode in log) >= 3  # sticks again and again
    loop = controlarm.closed_loop(controlarm.planar_arm(params), controlarm.pid(*gains, n=1))
    resp = controlarm.simulate(loop, t, 0.5, initial_state=x0, rtol=1e-9, atol=1e-11)
    assert _compare(resp.states, ref, 3) < 1e-6


def test_the_papers_arm_with_friction_in_a_pid_loop_agrees_with_the_held_out_simulator():
    params = paper_friction()
    t = np.linspace(0.0, 10.0, 1001)
    x0 = np.zeros(9)
    # 1e-10 is enough here (1e-11 agrees to the same 2e-8 rad at twice the cost); the
    # one-link loop above needs 1e-11: its first reversal, where the Stribeck law turns
    # sharply at rest, was located 3e-4 s late on DOP853's interpolant at 1e-10
    sim = held_out(params, HUNTING_GAINS, [1.0, 1.0, 1.0])
    ref, log = sim.simulate(t, x0, rtol=1e-10, atol=1e-12)
    sticks = {j for _, j, mode in log if mode == 0}
    assert sticks == {0, 1, 2}  # every joint sticks at some time
    loop = controlarm.closed_loop(controlarm.planar_arm(params), controlarm.pid(*HUNTING_GAINS))
    resp = controlarm.simulate(loop, t, 1.0, initial_state=x0, rtol=1e-9, atol=1e-11)
    err = _compare(resp.states, ref, 9)
    assert err < 1e-6, err


def test_the_held_out_model_is_the_papers_arm():
    # M and g against the paper's gravity terms (eqs. 15-17 at q = 0: all links level)
    sim = held_out(controlarm.ArmParams.paper())
    M, h = sim.mass_and_bias(np.zeros(3), np.zeros(3))
    assert np.all(np.linalg.eigvalsh(M) > 0)
    m, L = 1.0, 0.5
    expected = [m * G * L * (1 + 2 + 3), m * G * L * (1 + 2), m * G * L]
    np.testing.assert_allclose(h, expected, rtol=1e-14)
    assert math.isclose(M[2, 2], m * L**2 + 0.5)
