"""The closed loop's equilibrium, its local stability, and convergence to it.

A simulated window proves nothing about what happens after it. For each
scenario the tuner therefore computes where the exact compiled loop comes
to rest under the final reference (a root of its state equation
``f(x, u_final, p) = 0``, by a damped Newton on the exact Jacobian
``df/dx`` from CasADi), checks that this rest point is locally
exponentially stable (every eigenvalue of ``df/dx`` there has a negative
real part) and reports the slowest time constant ``1 / min(-Re lambda)``.
The verification then simulates until the state is within a stated
tolerance of the equilibrium (see :func:`converged_at`), up to a stated cap.

A sampled-data loop (:class:`~controlarm.SampledLoop`: the controller's law
updated every ``dt``, its torque held, the arm integrated in between) is a
map from one sample instant to the next, ``x_{k+1} = F(x_k)``. Its rest
point is a fixed point of ``F`` (a damped Newton on ``F(x) - x`` with the
exact Jacobian ``dF/dx - I``), it is locally exponentially stable when every
eigenvalue of ``dF/dx`` lies inside the unit circle, ``|lambda| < 1``, and
its slowest time constant is ``-dt / ln max |lambda|``. ``F`` integrates the
arm over the sample with RK4 steps of at most 0.5 ms (between instants the
arm runs open loop with the torque held: smooth, its linearisation at rest
has frequencies of a few rad/s, so the map's Jacobian is exact to far below
the tolerances here); a fixed point does not depend on the integrator at all
(the arm is at rest with ``tau = g(q)`` held), see :class:`LoopRest`.

For a PD the equilibrium is ``kp e = g(q)`` (a static error that holds
gravity); for a PID with working integral action ``e = 0`` with the
integrator state holding gravity, ``ki z = g(q_ref)``.

A continuous loop whose arm has dry friction is simulated exactly, by stick-slip
(:mod:`controlarm.simulation._stickslip`), and comes to rest anywhere in a dead
band (a PD: ``|kp e - g(q)| <= F_s`` per joint), not at the root of the smoothed
``f`` (whose friction ``tanh(qd / eps)`` is zero at rest). Its rest point is
therefore taken from where the exact simulation ends (:func:`mode_rest`): the
equilibrium of the switched system in the mode it ends in, the stuck joints held
where they are, the sliding ones' velocities driven to zero (a joint creeping to
the edge of the band), every stuck joint's holding torque within ``F_s``; its
stability is that of the mode's Jacobian over the states that are not held. A
simulation that ends with every joint stuck and nothing else moving is at rest
there exactly (nothing free: stable, time constant 0), however the smoothed
equilibrium looks; one whose last mode has no rest point (an integrator winding
up while a joint is stuck) is not at rest.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock, compile_system
from ..simulation import RK4
from ..simulation._hybrid import SampledLoop
from ..simulation._stickslip import DryLayout, dry_layout, mode_function

__all__ = [
    "Equilibrium",
    "LoopRest",
    "converged_at",
    "distance",
    "find_equilibrium",
    "fixed_point_residual",
    "map_substeps",
    "mode_rest",
    "newton",
    "slowest_time_constant",
    "state_scale",
]

_NEWTON_ITER = 60
_RESIDUAL_TOL = 1e-10  # on the state derivative (rad/s, rad/s^2, ...)
_STABLE = -1e-9  # a real part above this is not exponential stability
_MAP_STEP = 5e-4  # longest RK4 step of the per-sample map of a sampled loop, s


@dataclass(frozen=True, kw_only=True)
class Equilibrium:
    """Where one scenario's exact closed loop comes to rest, and whether it gets there.

    Attributes
    ----------
    scenario : str
    found : bool
        Newton reached ``|f(x)| <= 1e-10``.
    state : tuple of float
        The equilibrium state (the loop's states, in their order).
    error : tuple of float
        ``reference - q`` at the equilibrium, rad, per link.
    error_percent : tuple of float
        ``|error|`` in % of the step, per link (the steady-state error).
    eigenvalues : tuple of complex
        Of the exact Jacobian ``df/dx`` at the equilibrium; for a sampled
        loop (``sample_time`` set) of the per-sample map's ``dF/dx`` at its
        fixed point (multipliers: stable inside the unit circle).
    stable : bool
        Every eigenvalue has a negative real part (below -1e-9 1/s); for a
        sampled loop every ``|lambda| < 1`` (``ln |lambda| / dt`` below
        -1e-9 1/s).
    time_constant : float
        Slowest closed-loop time constant ``1 / min(-Re lambda)``, s, or
        ``-dt / ln max |lambda|`` for a sampled loop (inf when not stable).
    converged_at : float
        Time from which the simulated state stays within ``tolerance`` of
        the equilibrium, s (inf: not by ``horizon``).
    horizon : float
        How long the loop was simulated, s.
    cap : float
        The longest it would have been simulated, s.
    tolerance : float
        Convergence tolerance, relative (see :func:`state_scale`).
    message : str
        Empty when the loop converges to a stable equilibrium; else what
        is wrong, in one sentence.
    sample_time : float or None
        The controller's sample time, s (None: a continuous-time loop).
    """

    scenario: str
    found: bool
    state: tuple[float, ...]
    error: tuple[float, ...]
    error_percent: tuple[float, ...]
    eigenvalues: tuple[complex, ...]
    stable: bool
    time_constant: float
    converged_at: float
    horizon: float
    cap: float
    tolerance: float
    message: str
    sample_time: float | None = None

    @property
    def converged(self) -> bool:
        """The loop reached its equilibrium within the cap."""
        return math.isfinite(self.converged_at)

    @property
    def ok(self) -> bool:
        """Found, locally exponentially stable, and reached."""
        return self.found and self.stable and self.converged

    def as_dict(self) -> dict:
        """Plain values (eigenvalues as ``[re, im]`` pairs) for JSON."""
        return {
            "scenario": self.scenario,
            "found": self.found,
            "state": list(self.state),
            "error": list(self.error),
            "error_percent": list(self.error_percent),
            "eigenvalues": [[z.real, z.imag] for z in self.eigenvalues],
            "stable": self.stable,
            "time_constant": self.time_constant,
            "converged_at": self.converged_at,
            "horizon": self.horizon,
            "cap": self.cap,
            "tolerance": self.tolerance,
            "message": self.message,
            "sample_time": self.sample_time,
        }


@functools.lru_cache(maxsize=16)
def _residual(block: SymbolicBlock) -> ca.Function:
    """``(x, u, p) -> (f, df/dx)`` of the (time-invariant) loop, exact."""
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    p = ca.SX.sym("p", block.nparams)
    f = block.update(0.0, x, u, p)
    return ca.Function("equilibrium_residual", [x, u, p], [f, ca.jacobian(f, x)])


def newton(
    F: Callable[[np.ndarray, Any, Any], Any],
    x: np.ndarray,
    u: np.ndarray | None,
    p: np.ndarray | None,
    tol: float = _RESIDUAL_TOL,
) -> np.ndarray | None:
    """Damped Newton on ``F(x, u, p)[0] = 0`` from ``x`` (None: no root reached);
    converged when ``|F| <= tol``. ``F(x, u, p) -> (f, J)``, the residual and its
    Jacobian: a CasADi function, or any callable (``u`` and ``p`` are passed through)."""

    def res(z):
        f, J = F(z, u, p)
        return np.array(f).ravel(), np.array(J)

    f, J = res(x)
    for _ in range(_NEWTON_ITER):
        nf = np.linalg.norm(f)
        if not np.isfinite(nf):
            return None
        if nf <= tol:
            return x
        dx = np.linalg.lstsq(J, -f, rcond=None)[0]
        a = 1.0
        while True:  # backtracking on |f|
            xn = x + a * dx
            fn, Jn = res(xn)
            if np.linalg.norm(fn) < (1 - 1e-4 * a) * nf or a < 1e-6:
                break
            a *= 0.5
        x, f, J = xn, fn, Jn
    return x if np.linalg.norm(f) <= tol else None


def find_equilibrium(
    block: SymbolicBlock,
    u: np.ndarray,
    p: np.ndarray,
    guesses: list[np.ndarray],
) -> tuple[np.ndarray | None, np.ndarray]:
    """A root of the loop's state equation near the first guess that reaches one,
    and the eigenvalues of the exact Jacobian there (empty if none was found)."""
    F = _residual(block)
    for g in guesses:
        x = newton(F, np.asarray(g, float).copy(), u, p)
        if x is not None:
            J = np.array(F(x, u, p)[1])
            return x, np.linalg.eigvals(J)
    return None, np.zeros(0, complex)


@functools.lru_cache(maxsize=16)
def _mode_residual(block: SymbolicBlock, layout: DryLayout) -> ca.Function:
    """``(x, u, p, d) -> (f, df/dx, lambda)`` of a loop with dry friction in the modes
    ``d`` (:func:`~controlarm.simulation._stickslip.mode_function`), exact."""
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    p = ca.SX.sym("p", block.nparams)
    d = ca.SX.sym("d", layout.n)
    f, lam = mode_function(block, layout)(0.0, x, u, p, d)
    return ca.Function("mode_residual", [x, u, p, d], [f, ca.jacobian(f, x), lam])


def mode_rest(
    block: SymbolicBlock, layout: DryLayout, u: np.ndarray, p: np.ndarray, x_end: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray]:
    """Where a loop with dry friction comes to rest from ``x_end``, the state its exact
    simulation ends in, and the eigenvalues there (None and empty: no rest point).

    The mode is read off ``x_end``: a joint whose velocity is exactly zero is stuck
    (its ``q`` and ``qd`` held), the others slide in the direction of their velocity.
    Newton on the mode's state equation over the states not held, from ``x_end``,
    finds its equilibrium (the sliding joints at zero velocity, held at the static
    level); the rest point must hold every stuck joint within ``F_s``. The eigenvalues
    are the mode's Jacobian's over the states not held (none when every joint is stuck
    and the loop has no other state: a rest reached exactly).
    """
    F = _mode_residual(block, layout)
    iq, iqd = layout.q_index(), layout.qd_index()
    static = layout.values(block, p, "static")
    dry = (static > 0) | (layout.values(block, p, "coulomb") > 0)
    d = np.where(dry, np.sign(x_end[iqd]), 1.0)  # a frictionless joint always slides
    free = np.setdiff1d(np.arange(block.nstates), np.r_[iq[d == 0], iqd[d == 0]])
    x = np.array(x_end, dtype=float)

    def sub(z, _u, _p):
        y = x.copy()
        y[free] = z
        f, J, _ = F(y, u, p, d)
        return np.array(f).ravel()[free], np.array(J)[np.ix_(free, free)]

    if free.size:
        z = newton(sub, x[free].copy(), None, None)
        if z is None:
            return None, np.zeros(0, complex)
        x[free] = z
    _, J, lam = F(x, u, p, d)
    held = np.abs(np.array(lam).ravel()) <= static * (1 + 1e-9) + 1e-12
    if not np.all(held[d == 0]):
        return None, np.zeros(0, complex)
    Jf = np.array(J)[np.ix_(free, free)]
    if np.any(d == 0):
        # a stuck joint's integrator neither moves (its error is held) nor moves anything
        # (the friction takes up the torque it adds, up to rounding): a direction of the
        # rest set, not of the motion
        coupled = np.abs(Jf) > 1e-12 * max(float(np.max(np.abs(Jf), initial=0.0)), 1.0)
        moving = np.any(coupled, axis=0) | np.any(coupled, axis=1)
        Jf = Jf[np.ix_(moving, moving)]
    return x, np.linalg.eigvals(Jf)


def slowest_time_constant(
    eigenvalues: np.ndarray, sample_time: float | None = None
) -> tuple[bool, float]:
    """(locally exponentially stable, slowest time constant in s).

    Continuous (``sample_time=None``): eigenvalues of ``df/dx``, stable when
    every real part is below -1e-9 1/s, time constant ``1 / min(-Re lambda)``.
    Sampled: eigenvalues of the per-sample map's ``dF/dx``, stable when every
    ``ln |lambda| / dt`` is below -1e-9 1/s (inside the unit circle), time
    constant ``-dt / ln max |lambda|`` (0 for a map whose every eigenvalue is 0).
    """
    if eigenvalues.size == 0:
        return True, 0.0  # a static loop
    if sample_time is not None:
        radius = float(np.max(np.abs(eigenvalues)))
        if radius == 0.0:
            return True, 0.0  # deadbeat
        rate = math.log(radius) / sample_time if math.isfinite(radius) else math.inf
        if not rate < _STABLE:
            return False, math.inf
        return True, 1.0 / -rate
    worst = float(np.max(eigenvalues.real))
    if not worst < _STABLE:
        return False, math.inf
    return True, 1.0 / -worst


def state_scale(x_eq: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """Per-state scale of the convergence tolerance: the largest step (rad, and rad/s for
    velocities) or the equilibrium value itself where that is larger (an integrator
    state holding gravity)."""
    return np.maximum(np.max(np.abs(amplitude)), np.abs(x_eq))


def converged_at(
    timepts: np.ndarray, states: np.ndarray, x_eq: np.ndarray, scale: np.ndarray, tol: float
) -> float:
    """The time from which every state stays within ``tol * scale`` of ``x_eq`` until the
    end of the run (inf if the last sample is outside)."""
    dist = np.max(np.abs(states - x_eq[:, None]) / scale[:, None], axis=0)
    outside = np.flatnonzero(~(dist <= tol))
    if outside.size == 0:
        return float(timepts[0])
    last = outside[-1]
    return math.inf if last == timepts.size - 1 else float(timepts[last + 1])


def distance(states_end: np.ndarray, x_eq: np.ndarray, scale: np.ndarray) -> float:
    """Scaled distance of a state from the equilibrium."""
    return float(np.max(np.abs(states_end - x_eq) / scale))


def map_substeps(sample_time: float, step: float) -> int:
    """RK4 steps per sample so that each is at most ``step``: ``ceil(dt / step)``
    (the step then divides the sample time exactly: ``dt / substeps``)."""
    return max(1, math.ceil(sample_time / step - 1e-9))


@functools.lru_cache(maxsize=16)
def fixed_point_residual(loop: SampledLoop, step: float = _MAP_STEP) -> ca.Function:
    """``(x, r, p) -> (F(x) - x, dF/dx - I)`` of a sampled loop's per-sample map, exact.

    ``F`` is :meth:`~controlarm.SampledLoop.sample_function` with the arm
    integrated by ``map_substeps(dt, step)`` RK4 steps; ``p`` is the arm's
    parameter vector followed by the controller's (:meth:`LoopRest.param_vector`).
    """
    F = loop.sample_function(RK4(map_substeps(loop.dt, step)), codegen=False)
    na, nc = loop.arm_block.nparams, loop.ctrl_block.nparams
    x = ca.MX.sym("x", loop.nstates)
    r = ca.MX.sym("r", loop.ninputs)
    p = ca.MX.sym("p", na + nc)
    xn = F(x, r, p[:na], p[na:])[0]
    fn = ca.Function(
        "fixed_point_residual",
        [x, r, p],
        [xn - x, ca.jacobian(xn, x) - ca.DM.eye(loop.nstates)],
    )
    return fn.expand()


class LoopRest:
    """Where a closed loop comes to rest, asked the same way of a continuous loop (a root
    of ``f(x) = 0``) and of a sampled-data loop (a fixed point of ``x_{k+1} = F(x_k)``).

    Parameters
    ----------
    loop : ClosedLoop or SampledLoop
        The exact closed loop.

    Attributes
    ----------
    sample_time : float or None
        The controller's sample time (None: continuous).
    nstates : int
    output_labels : list of str
        ``q[i]``, ``qd[i]``, ``tau[i]``, ... in the order of :meth:`outputs`.
    """

    def __init__(self, loop: Any):
        self.loop = loop
        if isinstance(loop, SampledLoop):
            self.sample_time: float | None = loop.dt
            self.nstates = loop.nstates
            self.output_labels = list(loop.output_labels)
            self._F = fixed_point_residual(loop)
            self._y = loop.sample_function(RK4(1), codegen=False)
        else:
            self.sample_time = None
            self.block = compile_system(loop)
            self.nstates = self.block.nstates
            self.output_labels = list(self.block.outputs)

    def param_vector(self, params: dict[str, Any] | None) -> np.ndarray:
        """The loop's parameter vector (sampled: the arm's, then the controller's)."""
        if self.sample_time is None:
            return self.block.param_vector(params)
        return np.concatenate(self.loop.param_vectors(params))

    def dry_layout(self, p: np.ndarray) -> DryLayout | None:
        """The arms with dry friction with the parameters ``p``, for a continuous loop
        (simulated exactly by stick-slip: see :func:`mode_rest`); None otherwise."""
        return None if self.sample_time is not None else dry_layout(self.loop, self.block, p)

    def find(
        self, u: np.ndarray, p: np.ndarray, guesses: list[np.ndarray]
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """The rest point near the first guess that reaches one, and the eigenvalues of
        the exact Jacobian there (``df/dx``, or the map's ``dF/dx``; empty if none)."""
        if self.sample_time is None:
            return find_equilibrium(self.block, u, p, guesses)
        # |F(x) - x| is about dt |f|: the continuous tolerance per sample
        tol = max(_RESIDUAL_TOL * self.sample_time, 1e-13)
        for g in guesses:
            x = newton(self._F, np.asarray(g, float).copy(), u, p, tol)
            if x is not None:
                J = np.array(self._F(x, u, p)[1]) + np.eye(self.nstates)
                return x, np.linalg.eigvals(J)
        return None, np.zeros(0, complex)

    def stability(self, eigenvalues: np.ndarray) -> tuple[bool, float]:
        """:func:`slowest_time_constant` at this loop's sample time."""
        return slowest_time_constant(eigenvalues, self.sample_time)

    def outputs(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The loop's outputs at state ``x`` (sampled: at a sample instant)."""
        if self.sample_time is None:
            return np.array(self.block.out(0.0, x, u, p)).ravel()
        na = self.loop.arm_block.nparams
        return np.array(self._y(x, u, p[:na], p[na:])[1]).ravel()

    def unstable_message(self, scenario: str, eigenvalues: np.ndarray) -> str:
        """Why the rest point is not locally exponentially stable, with the worst eigenvalue."""
        if self.sample_time is None:
            worst = eigenvalues[np.argmax(eigenvalues.real)]
            return (
                f"the equilibrium of the closed loop ({scenario}) is not locally exponentially "
                f"stable: the exact Jacobian has an eigenvalue {worst.real:.4g}"
                f"{worst.imag:+.4g}j (real part >= 0)"
            )
        worst = eigenvalues[np.argmax(np.abs(eigenvalues))]
        return (
            f"the equilibrium of the sampled loop ({scenario}) is not locally exponentially "
            f"stable at the sample time {self.sample_time:g} s: the per-sample map's exact "
            f"Jacobian has an eigenvalue {worst.real:.4g}{worst.imag:+.4g}j with "
            f"|lambda| = {abs(worst):.4g} (>= 1)"
        )


def cycle_words(response: Any, amplitude: np.ndarray) -> str:
    """``"; it ends in a limit cycle: Link 2 +-7.75 mrad (0.78 % of the step) with
    period 2.09 s"`` when the run's tail is a sustained oscillation
    (:func:`~controlarm.analysis.limit_cycle`), else ``""``."""
    from ..analysis import limit_cycle

    if response is None:
        return ""
    try:
        cycle = limit_cycle(response, tail=0.5, min_cycles=2)  # a message: two periods do
    except ValueError:  # too short a run to tell
        return ""
    if not cycle.oscillating:
        return ""
    parts = []
    for label, a, status in zip(cycle.labels, cycle.amplitude, cycle.status, strict=True):
        k = int(label[2:-1]) if label.startswith("q[") and label.endswith("]") else -1
        if status == "oscillating" and 0 <= k < amplitude.size:
            pc = 100 * a / abs(float(amplitude[k]))
            parts.append(f"Link {k + 1} +-{1e3 * a:.3g} mrad ({pc:.3g} % of the step)")
    if not parts:
        return ""
    return f"; it ends in a limit cycle: {', '.join(parts)} with period {cycle.period:.4g} s"
