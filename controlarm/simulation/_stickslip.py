"""Exact stick-slip simulation of systems whose arm has dry friction.

The arm's block carries the smooth friction law (``tanh(qd / eps)``), which
never sticks. :func:`~controlarm.simulate` simulates a system with dry
friction (an arm, or a continuous-time closed loop around one) exactly
instead, as a switched system with located events:

* every joint with dry friction is in one of three modes: sliding forwards
  (``d = +1``), backwards (``d = -1``) or stuck (``d = 0``); a joint without
  (its ``coulomb`` and ``static`` zero, in an arm whose other joints have
  some) always slides (``d = 1``, its dry friction ``0 * d``): it never
  sticks and its velocity's zero crossings are no events;
* sliding, its dry friction is ``(F_c + (F_s - F_c) exp(-(qd/v_s)^2)) d``,
  the exact form of :mod:`controlarm.arm._friction`;
* stuck, its velocity is held at zero and its acceleration is zero: the
  friction is the constraint torque ``lambda`` that holds it. The stuck
  joints' accelerations are constrained to zero and the others solved from
  the mass matrix, ``M_FF qdd_F = r_F - f_F`` (``r`` everything but the dry
  friction: the controller's torque, gravity, Coriolis, viscous friction),
  and ``lambda_S = r_S - M_SF qdd_F``;
* the events: a sliding joint's velocity crossing zero (it sticks if
  ``|lambda| <= F_s (1 + tol)`` there, else it slides the other way) and a
  stuck joint's ``|lambda|`` reaching ``F_s (1 + tol)`` (it breaks away, in
  the direction of ``lambda``), with ``tol`` = :data:`HOLD_TOLERANCE` =
  1e-10: at ``|lambda| == F_s`` exactly the decision is ambiguous, and the
  joint sticks. At an event all
  joints at rest are resolved together: all stuck, then the one whose
  ``|lambda|`` exceeds ``F_s`` most released in the direction of
  ``lambda``, and so on until none does; if inertial coupling makes the
  result inconsistent (a released joint accelerating against its
  direction), the modes of the joints at rest are searched (at most ``3^k``
  evaluations for ``k`` joints at rest), fewest released first, for one in
  which every released joint accelerates in its direction and every stuck
  one is held within ``F_s``.

All of it, for every mode at once (the modes are an argument), is one CasADi
function of ``(t, x, u, p, d)`` built from the system's own compiled
right-hand side (with its dry friction set to zero) and the arm's mass
matrix: nothing of the dynamics is written twice. scipy's LSODA (Adams or
BDF as the problem needs, like CVODES), stepped here, integrates each mode;
the events are detected on the states it accepts (an event function going
from ``>= 0`` to ``<= 0`` over a step) and located on the step's dense output
by Brent's method (to about ``1e-15`` s relative). The interpolant is not the
accepted state at the step's start: an event function within that error of
zero there (a joint an instant from rest when another one switched) is
located at the step's start instead (``solve_ivp`` fails there, "f(a) and
f(b) must have different signs"); a sliding joint whose velocity is zero or
just past it at an event comes to rest at that instant too. A joint released
at a step's start is not found at rest again there: its rest is located
where its velocity, having exceeded ``atol`` in its direction, returns to
zero, or at the step's end if it stays within ``atol`` of zero (a holding
torque within rounding of ``F_s``, where it breaks away and sticks again in
steps of nanoradians; at its start, over and over, before). The integration
restarts at each event, and at the output times where the inputs' slope
changes.

Accuracy: within a mode the integration error is LSODA's (``rtol``,
``atol``, 1e-8 and 1e-10 by default); the switching instants are exact up
to the event location on the interpolant; a stuck joint's velocity is
exactly zero and its position constant, not small or drifting (the
integrator's values for them, within rounding, are replaced by the held
ones).

Cost, measured (2 shared cores, CasADi 3.8.2): the mode function is
evaluated from Python through bound buffers (about 20 us per call, 60-70 us
per call with scipy's bookkeeping), each event costs a restart of the
integrator. The issue's pendulum swinging to rest over 10 s: 4 events, about
1400 evaluations, 65 ms (the compiled smooth simulation: 10 ms); the paper's
three-link arm with Coulomb and Stribeck friction in the paper's PID loop
over 10 s: 10 events, about 2500 evaluations, 170 ms (smooth, compiled:
17 ms). Stepping LSODA here instead of through ``solve_ivp`` costs the same
evaluations and 10-20 % less time (the pendulum: 38 ms against 48 ms on the
same machine). Nothing is compiled to C, so there is no first-run cost.

Examples
--------
>>> import numpy as np, controlarm
>>> arm = controlarm.planar_arm(controlarm.ArmParams(
...     masses=[1], lengths=[0.5], inertias=[0.05], coulomb=[0.8], static=[1.0]))
>>> resp = controlarm.simulate(arm, np.linspace(0, 10, 101), 0.0, initial_state=[0.0, 0.0])
>>> q, qd = resp.states[:, -1]  # swung down from level, and stuck on the way back
>>> round(float(q), 4), float(qd)
(-1.5111, 0.0)
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control as ct
import numpy as np
from scipy.integrate import LSODA
from scipy.optimize import brentq

from ..arm._friction import DRY_KEYS, check_dry, dry_friction
from ..arm._linalg import solve_spd
from ..arm._rigid import RigidArm
from ..blocks import SymbolicBlock
from ..blocks._buffer import BoundFunction
from ._runner import SimulationError

__all__ = [
    "FRICTION_FORMS",
    "HOLD_TOLERANCE",
    "DryLayout",
    "dry_layout",
    "mode_function",
    "sampled_dry",
    "simulate_stickslip",
]

FRICTION_FORMS = ("exact", "smooth")
"""``simulate(..., friction=)``: exact stick-slip, or the arm's smooth block as it is."""

MAX_EVENTS_AT_ONCE = 50
"""Events at one instant before a switching that does not resolve is an error."""

_EPS = float(np.finfo(float).eps)

HOLD_TOLERANCE = 1e-10
"""Relative tolerance of the stick/slip decision: a joint at rest sticks while its holding
torque ``|lambda| <= F_s (1 + HOLD_TOLERANCE)``, and slides in the direction of ``lambda``
above it. At ``|lambda| == F_s`` a released joint meets the friction ``F_s`` and its
acceleration is zero up to rounding, which sent it back to rest at the same instant over
and over; the margin gives it a net torque of at least ``1e-10 F_s`` in its direction.
That is above what is known of ``|lambda|`` at a located breakaway (the event is located
to 4 ulp in time; ``lambda`` is a difference of torques of tens of N m, within about
1e-13 of ``F_s`` on the paper's arm) and below the integration's error (``rtol`` 1e-8):
it delays a breakaway by ``1e-10 F_s / |d lambda/dt|``, 5e-11 s for 1 N m at 2 N m/s."""


@dataclass(frozen=True)
class DryLayout:
    """Where the arms with dry friction sit in a compiled system.

    Attributes
    ----------
    arms : tuple of (RigidArm, int)
        Each arm and the index of its first state (its ``q``, then its ``qd``)
        in the system's state vector.
    keys : tuple of tuple of str
        Each arm's parameter keys in the system (``"arm.m"``, ...), in the
        order of its model's ``theta``.
    """

    arms: tuple[tuple[RigidArm, int], ...]
    keys: tuple[tuple[str, ...], ...]

    @property
    def n(self) -> int:
        """Number of joints of the arms with dry friction."""
        return sum(arm.n_links for arm, _ in self.arms)

    def q_index(self) -> np.ndarray:
        """Index in the state vector of each of those joints' position."""
        return np.concatenate([off + np.arange(arm.n_links) for arm, off in self.arms])

    def qd_index(self) -> np.ndarray:
        """Index in the state vector of each of those joints' velocity."""
        return np.concatenate(
            [off + arm.n_links + np.arange(arm.n_links) for arm, off in self.arms]
        )

    def values(self, block: SymbolicBlock, p: np.ndarray, key: str) -> np.ndarray:
        """One dry-friction parameter of every joint, from the parameter vector ``p``."""
        slices = block.param_slices()
        return np.concatenate([p[slices[arm.block.param_key(key)]] for arm, _ in self.arms])


def _arms(sys: Any, offset: int) -> list[tuple[RigidArm, int]]:
    """The arms in a system and the index of each one's first state."""
    if isinstance(sys, RigidArm):
        return [(sys, offset)]
    if isinstance(sys, ct.InterconnectedSystem):
        found = []
        for sub in sys.syslist:
            found += _arms(sub, offset)
            offset += sub.nstates
        return found
    return []


def dry_layout(sys: Any, block: SymbolicBlock, p: np.ndarray) -> DryLayout | None:
    """The arms of ``sys`` that have dry friction with the parameters ``p``, or None.

    Raises ``ValueError`` for friction parameters that make no sense
    (``static`` below ``coulomb``, a velocity that is not positive), naming
    the parameter and the values.
    """
    slices = block.param_slices()
    found, keys = [], []
    for arm, offset in _arms(sys, 0):
        key = arm.block.param_key
        if key("coulomb") not in slices:
            continue  # no dry friction in its model
        vals = {k: p[slices[key(k)]] for k in DRY_KEYS}
        check_dry(*(vals[k] for k in DRY_KEYS), prefix=f"{arm.name}.")
        if np.any(vals["coulomb"] > 0) or np.any(vals["static"] > 0):
            found.append((arm, offset))
            keys.append(tuple(key(k) for k in arm.theta_values()))
    return DryLayout(tuple(found), tuple(keys)) if found else None


@functools.lru_cache(maxsize=16)
def mode_function(block: SymbolicBlock, layout: DryLayout) -> ca.Function:
    """``(t, x, u, p, d) -> (xdot, lambda)``: the dynamics in the modes ``d`` and the
    dry friction torque at each joint (the constraint torque where stuck)."""
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    p = ca.SX.sym("p", block.nparams)
    d = ca.SX.sym("d", layout.n)
    slices = block.param_slices()
    zeroed = [
        slices[arm.block.param_key(k)] for arm, _ in layout.arms for k in ("coulomb", "static")
    ]
    mask = np.ones(block.nparams)
    for sl in zeroed:
        mask[sl] = 0.0
    xdot = block.update(t, x, u, p * ca.DM(mask))  # the system with its dry friction zero
    out = ca.SX(xdot)
    lams = []
    k = 0
    for (arm, off), keys in zip(layout.arms, layout.keys, strict=True):
        n = arm.n_links
        theta = ca.vertcat(*[p[slices[key]] for key in keys])
        q, qd, dk = x[off : off + n], x[off + n : off + 2 * n], d[k : k + n]
        k += n
        M = arm.model.mass_matrix(q, theta)
        r = M @ xdot[off + n : off + 2 * n]  # every torque but the dry friction
        values = {key: p[slices[arm.block.param_key(key)]] for key in DRY_KEYS}
        f = dry_friction(qd, values, form="exact", direction=dk)
        free = dk * dk
        A = ca.diag(free) @ M @ ca.diag(free) + ca.diag(1 - free)
        qdd = free * solve_spd(A, free * (r - f))
        out[off : off + n] = free * qd
        out[off + n : off + 2 * n] = qdd
        lams.append(r - M @ qdd)
    return ca.Function(
        "stickslip", [t, x, u, p, d], [ca.densify(out), ca.densify(ca.vertcat(*lams))],
        ["t", "x", "u", "p", "d"],
        ["xdot", "lambda"],
    )  # fmt: skip


class _Switched:
    """One simulation: the mode, the memoised right-hand side and the events."""

    def __init__(self, block: SymbolicBlock, layout: DryLayout, p: np.ndarray):
        self._fn = fn = BoundFunction(mode_function(block, layout))  # kept: it owns the memory
        self._eval = fn.eval
        n = layout.n
        self._t, self._x, self._u = np.zeros(1), np.zeros(block.nstates), np.zeros(block.ninputs)
        self._d, self._xdot, self._lam = np.zeros(n), np.zeros(block.nstates), np.zeros(n)
        for i, a in enumerate((self._t, self._x, self._u, np.array(p, dtype=float), self._d)):
            fn.arg(i, a)
        fn.res(0, self._xdot)
        fn.res(1, self._lam)
        self.ab = np.zeros((2, block.ninputs))  # the inputs a + b t over the current interval
        self.iq, self.iqd = layout.q_index(), layout.qd_index()
        self.static = layout.values(block, p, "static")
        self.hold = self.static * (1.0 + HOLD_TOLERANCE)  # stuck while |lambda| <= hold
        coulomb = layout.values(block, p, "coulomb")
        self.dry = (self.static > 0) | (coulomb > 0)  # the others always slide, frictionless
        self.joints = np.flatnonzero(self.dry)  # the joints that have events
        self.d = np.where(self.dry, 0.0, 1.0)
        self._last: tuple[float, bytes, bytes] | None = None
        self._value: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        self.calls = 0
        self.limit = np.inf  # evaluations allowed (the integration's step budget)

    def eval(self, t: float, x: np.ndarray, d: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """``(xdot, lambda)`` at ``(t, x)`` in the current mode (or in ``d``)."""
        mode = self.d if d is None else d
        key = (t, x.tobytes(), mode.tobytes())
        if self._last != key:
            self.calls += 1
            if self.calls > self.limit:
                raise SimulationError(
                    f"stick-slip: the step budget (max_steps per output interval) is spent "
                    f"at t = {t:g} s"
                )
            self._t[0] = t
            self._x[:] = x
            self._u[:] = self.ab[0] + self.ab[1] * t
            self._d[:] = mode
            self._eval()
            self._value = (self._xdot.copy(), self._lam.copy())
            self._last = key
        return self._value

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.eval(t, x)[0]

    def events(self) -> list[Callable]:
        """One terminal event per joint with dry friction (:attr:`joints`), decreasing
        through zero: a sliding joint's ``d qd`` (its velocity reaching zero), a stuck
        one's ``F_s (1 + tol) - |lambda|``. A frictionless joint has none: its mode is
        always "sliding" (``d = 1``, its dry friction ``0 * d`` whatever its velocity)."""
        out = [self._event(int(j)) for j in self.joints]
        for event in out:
            event.terminal = True  # type: ignore[attr-defined]
            event.direction = -1  # type: ignore[attr-defined]
        return out

    def _event(self, j: int) -> Callable[[float, np.ndarray], float]:
        dj, i, hold = float(self.d[j]), int(self.iqd[j]), float(self.hold[j])
        if dj != 0:
            return lambda t, x: dj * x[i]
        return lambda t, x: hold - abs(self.eval(t, x)[1][j])

    def resolve(self, t: float, x: np.ndarray, forced: int | None = None) -> None:
        """The modes at ``(t, x)``: moving joints slide on; those at rest stick unless their
        holding torque exceeds ``F_s`` (``forced``: a joint that has just reached it).

        First the joints at rest are released one at a time, the largest excess first,
        in the direction of their holding torque. Where inertial coupling makes that
        inconsistent (a released joint accelerating against its direction), the modes of
        the joints at rest are searched, fewest released first, for a consistent one:
        each released joint accelerates in its direction, each stuck one is held
        within ``F_s``."""
        qd = x[self.iqd]
        d = np.where(self.dry, np.sign(qd), 1.0)
        rest = np.flatnonzero((qd == 0) & self.dry)
        for _ in range(d.size + 1):
            _, lam = self.eval(t, x, d)
            excess = np.where(d == 0, np.abs(lam) - self.hold, -np.inf)
            if forced is not None and d[forced] == 0:
                excess[forced] = np.inf
            j = int(np.argmax(excess))
            if not excess[j] > 0:
                break
            d[j] = 1.0 if lam[j] > 0 else -1.0
        if not self._consistent(t, x, d, rest, forced):
            options = [(1.0, -1.0) if j == forced else (0.0, 1.0, -1.0) for j in rest]
            modes = sorted(itertools.product(*options), key=lambda m: sum(v != 0 for v in m))
            for mode in modes:
                trial = d.copy()
                trial[rest] = mode
                if self._consistent(t, x, trial, rest, forced):
                    d = trial
                    break
        self.d = d

    def _consistent(
        self, t: float, x: np.ndarray, d: np.ndarray, rest: np.ndarray, forced: int | None
    ) -> bool:
        """Whether the modes ``d`` of the joints at rest agree with their dynamics."""
        xdot, lam = self.eval(t, x, d)
        qdd = xdot[self.iqd[rest]]
        dr = d[rest]
        moving = dr != 0
        if forced is not None and d[forced] == 0:
            return False
        held = np.abs(lam[rest][~moving]) <= self.hold[rest][~moving]
        return bool(np.all(dr[moving] * qdd[moving] > 0) and np.all(held))


def _breaks(T: np.ndarray, ab: np.ndarray, constant: bool) -> np.ndarray:
    """Indices of the output times where the inputs' slope changes (integration restarts)."""
    if constant or ab.shape[1] < 2:
        return np.array([0, T.size - 1])
    change = np.any(ab[:, 1:] != ab[:, :-1], axis=0)
    return np.concatenate([[0], 1 + np.flatnonzero(change), [T.size - 1]])


def simulate_stickslip(
    block: SymbolicBlock,
    layout: DryLayout,
    T: np.ndarray,
    U: np.ndarray,
    X0: np.ndarray,
    p: np.ndarray,
    *,
    rtol: float,
    atol: float,
    max_steps: int,
) -> tuple[np.ndarray, np.ndarray, int]:
    """States and outputs of a system with dry friction by exact stick-slip.

    Returns ``X`` (nstates, N), ``Y`` (noutputs, N) and the number of events.
    """
    sim = _Switched(block, layout, p)
    slope = np.diff(U, axis=1) / np.diff(T)
    ab = np.vstack([U[:, :-1] - slope * T[:-1], slope])
    breaks = _breaks(T, ab, bool(np.all(ab == ab[:, :1])) if ab.size else True)
    X = np.empty((block.nstates, T.size))
    x, t, events = X0.astype(float).copy(), float(T[0]), 0
    sim.ab = ab[:, 0].reshape(2, -1) if ab.size else np.vstack([U[:, 0], 0 * U[:, 0]])
    sim.resolve(t, x)
    x[sim.iqd[sim.d == 0]] = 0.0
    X[:, 0] = x
    for a, b in itertools.pairwise(breaks):
        if b == a:
            continue  # a grid of one point
        sim.ab = ab[:, a].reshape(2, -1)
        t, x, n = _interval(sim, T, a, b, t, x, X, rtol, atol, max_steps * (b - a))
        events += n
    Y = np.asarray(block.out.map(T.size)(T[None, :], X, U, np.tile(p[:, None], T.size)))
    return X, Y, events


def _interval(
    sim: _Switched,
    T: np.ndarray,
    a: int,
    b: int,
    t: float,
    x: np.ndarray,
    X: np.ndarray,
    rtol: float,
    atol: float,
    budget: int,
) -> tuple[float, np.ndarray, int]:
    """Integrate from ``T[a]`` to ``T[b]`` through the events; fill ``X[:, a+1 : b+1]``."""
    end, events, at_once, last_te = float(T[b]), 0, 0, None
    out = _Filler(T, a, b, X)
    sim.limit = sim.calls + 4 * budget
    while True:
        found = _integrate(sim, t, end, x, rtol, atol, out)
        if found is None:
            return end, out.last, events
        j, te, xe = found  # j: the joint (not the event's index)
        at_once = at_once + 1 if last_te is not None and te - last_te < 1e-12 else 0
        if at_once > MAX_EVENTS_AT_ONCE:
            raise SimulationError(
                f"stick-slip: the joints' modes do not resolve at t = {te:g} s "
                f"({at_once} switchings at one instant)"
            )
        forced = j if sim.d[j] == 0 else None
        # a sliding joint whose velocity is zero or, by the interpolant, just past it has
        # come to rest at the same instant (within the event location's error)
        xe[sim.iqd[sim.dry & (sim.d != 0) & (sim.d * xe[sim.iqd] <= 0)]] = 0.0
        if forced is None:
            xe[sim.iqd[j]] = 0.0  # the sliding joint has come to rest
        sim.resolve(te, xe, forced)
        xe[sim.iqd[sim.d == 0]] = 0.0
        t, x, last_te, events = te, xe, te, events + 1


class _Filler:
    """The output times of one interval, filled as the integration passes them."""

    def __init__(self, T: np.ndarray, a: int, b: int, X: np.ndarray):
        self.T, self.b, self.X, self.next = T, b, X, a + 1
        self.last = X[:, a].copy()

    def due(self, upto: float) -> bool:
        """Whether an output time is at or before ``upto``."""
        return self.next <= self.b and self.T[self.next] <= upto

    def fill(self, upto: float, interp: Callable, exact: Callable) -> None:
        """The output times up to ``upto`` (inclusive), ``exact(interp(times))``."""
        if self.due(upto):
            k = self.next + int(np.searchsorted(self.T[self.next : self.b + 1], upto, "right"))
            self.X[:, self.next : k] = exact(interp(self.T[self.next : k]))
            self.next = k


def _integrate(
    sim: _Switched,
    t: float,
    end: float,
    x: np.ndarray,
    rtol: float,
    atol: float,
    out: _Filler,
) -> tuple[int, float, np.ndarray] | None:
    """Integrate the current mode from ``(t, x)`` towards ``end``, filling the output
    times passed; the first event ``(joint, te, xe)``, or None at ``end``.

    LSODA is stepped here rather than by ``solve_ivp`` so that the events are detected
    on the states the solver accepted and located on the step's interpolant, which at
    the step's start is not the state accepted there: an event function within that
    error of zero at the start (a joint an instant from rest when another one switched)
    is located at the start, where ``solve_ivp``'s root bracketing fails. The joints
    stuck in the mode keep their positions and zero velocities exactly (the
    interpolant's are only within rounding of them)."""
    held = np.concatenate([sim.iq[sim.d == 0], sim.iqd[sim.d == 0]])
    kept = x[held].copy()
    out.last = x.copy()
    if t >= end:  # an event at the interval's end: nothing left to integrate
        out.X[:, out.b] = out.last
        return None

    def exact(y: np.ndarray) -> np.ndarray:
        y = np.array(y, dtype=float)
        if held.size:
            y[held] = kept[:, None] if y.ndim == 2 else kept
        return y

    events = sim.events()
    solver = LSODA(sim.rhs, t, x, end, rtol=rtol, atol=atol)
    g = np.array([ev(t, x) for ev in events])
    fresh = (sim.d[sim.joints] != 0) & (g == 0)  # sliding from rest as of t: released at t
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            raise SimulationError(f"stick-slip integration failed at t = {t:g} s: {message}")
        t_old, y_old, t_new, y_new = solver.t_old, out.last, solver.t, solver.y
        if not np.max(np.abs(y_new)) <= 1e8:  # also NaN
            raise SimulationError(f"a state became non-finite or unbounded after t = {t:g} s")
        g_new = np.array([ev(t_new, y_new) for ev in events])
        active = np.flatnonzero((g >= 0) & (g_new <= 0))
        if active.size:
            interp = solver.dense_output()
            k, te = _locate(events, active, interp, t_old, t_new, fresh, atol)
            xe = y_old if te == t_old else y_new if te == t_new else interp(te)
            out.fill(te, interp, exact)
            return int(sim.joints[k]), te, exact(xe)
        if out.due(t_new):
            out.fill(t_new, solver.dense_output(), exact)
        out.last, g, fresh = exact(y_new), g_new, np.zeros_like(fresh)
    out.X[:, out.b] = out.last
    return None


def _locate(
    events: list[Callable],
    active: np.ndarray,
    interp: Callable,
    t_old: float,
    t_new: float,
    fresh: np.ndarray | None = None,
    floor: float = 0.0,
) -> tuple[int, float]:
    """The earliest of the ``active`` events (those whose function went from ``>= 0`` to
    ``<= 0`` over the step) and its instant on the step's interpolant ``interp``: by
    Brent's method where the interpolant brackets the root, at the step's start where
    it is already at or past zero there, at the step's end where not yet past it.

    A ``fresh`` event, the velocity event of a joint released from rest at ``t_old``
    (its function exactly zero there by the accepted state), is not located at the
    start by the interpolant's error, where it would be found again at once, over and
    over: see :func:`_after_release` (``floor``: the velocities' absolute tolerance)."""
    best = (-1, math.inf)
    for j in active:
        ev = events[j]
        fa, fb = ev(t_old, interp(t_old)), ev(t_new, interp(t_new))
        if fresh is not None and fresh[j]:
            te = _after_release(ev, interp, t_old, t_new, floor)
        elif fa <= 0:
            te = t_old
        elif fb > 0:
            te = t_new
        else:
            te = brentq(_on, t_old, t_new, args=(ev, interp), xtol=4 * _EPS, rtol=4 * _EPS)
        if te < best[1]:
            best = (int(j), float(te))
    return best


def _after_release(
    event: Callable, interp: Callable, t_old: float, t_new: float, floor: float
) -> float:
    """Where a joint released at ``t_old`` comes to rest again within the step.

    On the interpolant, sampled at ``t_old + h 2^-k`` (``k`` = 40 ... 0): where its
    velocity in its direction, having exceeded ``floor`` (a motion the integration
    resolves), returns to zero, by Brent's method; else, if the velocity stays within
    ``floor`` of zero (a motion below the integration's error, as at a holding torque
    within rounding of ``F_s``), the step's end, where its velocity (within ``floor``
    of zero) is set to zero; else (it moves against its direction from the start) the
    step's start, where the joints at rest are resolved again."""
    s = t_old + (t_new - t_old) * 2.0 ** -np.arange(40, -1, -1)
    s[-1] = t_new
    f = np.array([event(si, interp(si)) for si in s])
    moving = np.flatnonzero(f > floor)
    if moving.size:
        back = moving[0] + np.flatnonzero(f[moving[0] :] <= 0)
        if back.size:  # f(t_new) <= 0 on the interpolant as a rule: the event is active
            a, b = s[back[0] - 1], s[back[0]]
            return float(brentq(_on, a, b, args=(event, interp), xtol=4 * _EPS, rtol=4 * _EPS))
        return t_new
    return t_new if f[-1] >= -floor else t_old


def _on(s: float, event: Callable, interp: Callable) -> float:
    """An event function on a step's interpolant."""
    return event(s, interp(s))


def sampled_dry(loop: Any, params: Any) -> bool:
    """Whether a sampled loop's arm has dry friction, with ``params`` (keyed as the loop's)."""
    arm = loop.arm
    block = arm.block
    if not isinstance(arm, RigidArm) or block.param_key("coulomb") not in block.param_keys:
        return False
    p = block.param_vector(
        {k: v for k, v in (params or {}).items() if k in block.param_keys}, strict=False
    )
    return dry_layout(arm, block, p) is not None
