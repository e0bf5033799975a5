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

For a PD the equilibrium is ``kp e = g(q)`` (a static error that holds
gravity); for a PID with working integral action ``e = 0`` with the
integrator state holding gravity, ``ki z = g(q_ref)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock

__all__ = [
    "Equilibrium",
    "converged_at",
    "distance",
    "find_equilibrium",
    "newton",
    "slowest_time_constant",
    "state_scale",
]

_NEWTON_ITER = 60
_RESIDUAL_TOL = 1e-10  # on the state derivative (rad/s, rad/s^2, ...)
_STABLE = -1e-9  # a real part above this is not exponential stability


@dataclass(frozen=True)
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
        Of the exact Jacobian ``df/dx`` at the equilibrium.
    stable : bool
        Every eigenvalue has a negative real part (below -1e-9 1/s).
    time_constant : float
        Slowest closed-loop time constant ``1 / min(-Re lambda)``, s (inf
        when not stable).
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
        }


@functools.lru_cache(maxsize=16)
def _residual(block: SymbolicBlock) -> ca.Function:
    """``(x, u, p) -> (f, df/dx)`` of the (time-invariant) loop, exact."""
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    p = ca.SX.sym("p", block.nparams)
    f = block.rhs(0.0, x, u, p)
    return ca.Function("equilibrium_residual", [x, u, p], [f, ca.jacobian(f, x)])


def newton(F: ca.Function, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """Damped Newton on ``F(x, u, p)[0] = 0`` from ``x`` (None: no root reached)."""

    def res(z):
        f, J = F(z, u, p)
        return np.array(f).ravel(), np.array(J)

    f, J = res(x)
    for _ in range(_NEWTON_ITER):
        nf = np.linalg.norm(f)
        if not np.isfinite(nf):
            return None
        if nf <= _RESIDUAL_TOL:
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
    return x if np.linalg.norm(f) <= _RESIDUAL_TOL else None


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


def slowest_time_constant(eigenvalues: np.ndarray) -> tuple[bool, float]:
    """(locally exponentially stable, slowest time constant in s)."""
    if eigenvalues.size == 0:
        return True, 0.0  # a static loop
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
