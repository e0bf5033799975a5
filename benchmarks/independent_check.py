"""An independent check of tuned gains on a family of arms, without controlarm's simulator.

Run ``python benchmarks/independent_check.py OUT_DIR [--arms 200] [--seed 12345]
[--variation 0.1] [--horizon 30] [--json FILE] [--workers 2] [--controllers a,b]``
where ``OUT_DIR`` holds the ``gains.toml`` of ``python -m controlarm.tune --out
OUT_DIR`` (or give the file itself).

Written as a reviewer would write it who trusts only the file and SciPy: the
arm, the control laws, the reference and the requirement checks are typed here
by hand in NumPy, and each closed loop is integrated with
``scipy.integrate.solve_ivp`` (Radau, ``rtol`` 1e-8, ``atol`` 1e-10, output
every millisecond). Nothing of controlarm is imported; its sources were read to
learn the semantics, and ``tests/test_independent_check.py`` checks every piece
here against controlarm's own (dynamics, laws, a whole trajectory).

What is typed by hand
---------------------
*Arm* (the reading of ``/work/shared/DESIGN.md``, not the paper's printed
equations): a serial planar arm in a vertical plane, relative joint angles
``q``, ``q[0]`` from the horizontal, gravity along ``-y``; a point mass ``m_i``
at the distal end of link ``i`` (length ``L_i``; a tip payload adds to the last
one) and a rotational inertia ``J_i`` entering the kinetic energy as
``1/2 J_i (qd_1 + ... + qd_i)^2``; viscous friction ``b_i qd_i`` at each joint;
a motor's rotor behind a gear (the record's ``rotor_inertia`` ``J_m`` and
``gear_ratio`` ``N``) adds ``1/2 N^2 J_m qd_i^2``, a constant ``N^2 J_m`` on
``M``'s diagonal (the rotors' gyroscopic coupling neglected, as in controlarm).
A record with dry friction (``coulomb``, ``static``), a ``torque_constant`` or a
motor's torque-speed limit is refused: none of them is modelled here.
In the absolute angles ``phi = S q`` (``S`` lower-triangular ones) the
Lagrangian gives, with ``mu_ab`` the sum of the masses at and beyond link
``max(a, b)``::

    D_ab(phi) = mu_ab L_a L_b cos(phi_a - phi_b) + J_a delta_ab
    h_a       = sum_b mu_ab L_a L_b sin(phi_a - phi_b) omega_b^2,   omega = S qd
    gphi_a    = g mu_aa L_a cos(phi_a)

and the joint torques do the work ``tau . dq = (S^T^-1 tau) . dphi``, so
``M = S^T D S + diag(N^2 J_m)``, ``C qd = S^T h``, ``G = S^T gphi``, and
``M qdd + C qd + G + b qd = tau``.

*Laws* (``controlarm/controllers``), per link, ``e = q_ref - q``:

* PD: ``u = kp e - kd qd`` (derivative on the measurement), or
  ``u = kp e + kd (e - xf) / Tf`` with ``xf' = (e - xf) / Tf`` (on the error,
  ``Tf = filter_time``); plus ``G_nominal(q)`` with gravity compensation (the
  model of the file's arm: the controller does not know the perturbed one);
* PID: the PD plus ``ki xi``; anti-windup ``conditional`` (the tuner's):
  ``xi' = e`` except while ``|u| > tau_max`` and ``e u > 0``, where
  ``xi' = 0``; ``back-calculation``: ``xi' = e + kb (tau - u)``; ``none``;
* fuzzy PD: ``u = ku FIS(clip(kp e, -1, 1), clip(-kd qd, -1, 1))``, the FIS the
  paper's nine Sugeno rules over Ruspini triangles N, Z, P (product AND,
  weighted average), evaluated rule by rule;
* every law's torque ``tau = clip(u, -tau_max, tau_max)``;
* the reference: the step itself, or (``reference = "quintic"``) the move
  ``q0 + (qf - q0) (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / reference_time``
  clipped to [0, 1]. Controller states start at zero, the arm at rest at the
  scenario's ``initial``.

*Arms*: every link's mass, length and inertia times its own factor, uniform in
``[1 - variation, 1 + variation]`` from ``numpy.random.default_rng(seed)``
(drawn as one ``(N, 3, n)`` array: masses, lengths, inertias), no payload, the
file's gravity and friction. The same arms serve every controller.

*Checks*, per scenario and link, on the 1 ms samples of the whole run, with the
progress ``p = (q - initial) / amplitude`` (controlarm's step metrics with
``yinit`` the initial position and the step's reference as target):
overshoot ``100 max(0, max p - 1)`` and undershoot ``100 max(0, -min p)``
within their limits (plus 1e-7 %); at the end of the run ``|p - 1|`` within
``settling_band`` and ``|qd| < 1e-3`` rad/s (settled, at rest); where the
requirements have them, the steady-state error ``100 |1 - p(end)|``, the time
``p`` first reaches 0.9 (``rise_time``), the settling time (``settling_time``)
and the peak speed (``peak_velocity``); the peak applied torque ``|tau|`` within
``tau_max`` (controlarm's ``TorqueLimit`` is the applied torque's peak, which a
saturated law meets by construction; how many arms drive the unsaturated
command past the limit is reported beside it).

Output: a table on stdout and, with ``--json FILE``, ``{controller: {"held": k,
"arms": n, "failures": [{"factors": [...], "failed": [...]}, ...], ...}}``
(factors: masses, lengths, inertias). Exit status 0 when every controller holds
on every arm, 1 otherwise, 2 on bad arguments or an unreadable file.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import multiprocessing
import sys
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

RTOL = 1e-8
ATOL = 1e-10
DT = 1e-3  # output grid, s (as controlarm's verification)
REST_SPEED = 1e-3  # rad/s: "at rest" at the end of the run
PERCENT_TOL = 1e-7  # % (1e-9 as a fraction of the step)

# ---------------------------------------------------------------------------
# The arm
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Arm:
    """A planar arm's values: per-link ``m``, ``L``, ``J``, ``b``, then ``payload`` and ``g``."""

    m: np.ndarray
    L: np.ndarray
    J: np.ndarray
    b: np.ndarray
    payload: float = 0.0
    g: float = 9.81
    rotor: np.ndarray | None = None  # reflected rotor inertia N^2 J_m per joint (None: 0)

    @classmethod
    def from_record(cls, rec: Mapping[str, Any]) -> Arm:
        """From a ``[<name>.arm]`` table of ``gains.toml`` (a planar arm only)."""
        if rec.get("type", "planar") != "planar":
            raise ValueError(
                f"only planar arms are checked here, got arm type {rec.get('type')!r}"
            )
        m = np.asarray(rec["masses"], float)
        n = m.size
        # what this arm does not model must be absent: refuse, do not check another arm
        for key, idle in (("coulomb", 0.0), ("static", 0.0), ("torque_constant", None)):
            v = rec.get(key, idle)
            if v is not None and np.any(np.asarray(v, float) != (idle or 0.0)):
                raise ValueError(f"arm {key} = {v!r} is not modelled here")
        for key in ("motor_max_torque", "motor_max_speed"):
            if np.any(np.isfinite(np.asarray(rec.get(key, math.inf), float))):
                raise ValueError(f"arm {key} = {rec[key]!r} is not modelled here")
        return cls(
            m=m,
            L=np.asarray(rec["lengths"], float),
            J=np.asarray(rec["inertias"], float),
            b=np.broadcast_to(np.asarray(rec.get("friction", 0.0), float), (n,)).copy(),
            payload=float(rec.get("payload", 0.0)),
            g=float(rec.get("gravity", 9.81)),
            rotor=reflected_inertia(rec.get("rotor_inertia", 0.0), rec.get("gear_ratio", 1.0), n),
        )

    @property
    def n(self) -> int:
        return self.m.size

    def scaled(self, factors: np.ndarray) -> Arm:
        """This arm with masses, lengths, inertias times ``factors`` (3, n); no payload."""
        f = np.asarray(factors, float).reshape(3, self.n)
        return replace(self, m=self.m * f[0], L=self.L * f[1], J=self.J * f[2], payload=0.0)

    def _tail_masses(self) -> np.ndarray:
        """``mu_a``: the masses at and beyond link ``a`` (the payload on the last)."""
        m = self.m.copy()
        m[-1] += self.payload
        return np.cumsum(m[::-1])[::-1]


def reflected_inertia(rotor_inertia: Any, gear_ratio: Any, n: int) -> np.ndarray | None:
    """``N^2 J_m`` per joint (n,) from a record's ``rotor_inertia`` and ``gear_ratio`` (None
    when every rotor is zero): the rotor spins at ``N qd`` and adds ``1/2 N^2 J_m qd^2`` to
    the kinetic energy, a constant on ``M``'s diagonal (docs/arm_real.rst)."""
    jm = np.broadcast_to(np.asarray(rotor_inertia, float), (n,))
    ratio = np.broadcast_to(np.asarray(gear_ratio, float), (n,))
    r = ratio**2 * jm
    return r.copy() if np.any(r != 0) else None


def _rotor(arm: Arm) -> np.ndarray:
    return np.zeros(arm.n) if arm.rotor is None else np.asarray(arm.rotor, float)


def _mu_matrix(arm: Arm) -> np.ndarray:
    idx = np.arange(arm.n)
    return arm._tail_masses()[np.maximum.outer(idx, idx)]


def _lower_ones(n: int) -> np.ndarray:
    return np.tril(np.ones((n, n)))


def mass_matrix(arm: Arm, q: np.ndarray) -> np.ndarray:
    """``M(q) = S^T D(phi) S`` (n, n)."""
    S = _lower_ones(arm.n)
    phi = np.cumsum(q)
    D = _mu_matrix(arm) * np.outer(arm.L, arm.L) * np.cos(phi[:, None] - phi[None, :])
    D = D + np.diag(arm.J)
    return S.T @ D @ S + np.diag(_rotor(arm))


def coriolis_vector(arm: Arm, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``C(q, qd) qd = S^T h`` (n,)."""
    phi = np.cumsum(q)
    omega = np.cumsum(qd)
    K = _mu_matrix(arm) * np.outer(arm.L, arm.L) * np.sin(phi[:, None] - phi[None, :])
    h = K @ omega**2
    return np.cumsum(h[::-1])[::-1]


def gravity(arm: Arm, q: np.ndarray) -> np.ndarray:
    """``G(q) = S^T gphi``; ``q`` (n,) or (n, K) (one column per sample)."""
    q = np.asarray(q, float)
    phi = np.cumsum(q, axis=0)
    scale = (arm.g * arm._tail_masses() * arm.L).reshape((-1,) + (1,) * (q.ndim - 1))
    gphi = scale * np.cos(phi)
    return np.flip(np.cumsum(np.flip(gphi, 0), axis=0), 0)


def forward_dynamics(arm: Arm, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``qdd`` from ``M qdd + C qd + G + b qd = tau`` (NumPy, the reference form)."""
    rhs = tau - coriolis_vector(arm, q, qd) - gravity(arm, q) - arm.b * qd
    return np.linalg.solve(mass_matrix(arm, q), rhs)


def dynamics_function(
    arm: Arm,
) -> Callable[[Sequence[float], Sequence[float], Sequence[float]], list[float]]:
    """``fd(q, qd, tau) -> qdd`` in plain Python floats (what the simulation calls, some
    five times faster than NumPy on three links): ``S^T (D omega' + h + gphi) = tau - b qd``
    solved for ``omega'`` by a Cholesky factorisation of ``D``, then ``qdd = S^-1 omega'``.
    A reflected rotor inertia ``R = diag(N^2 J_m)`` on ``M``'s diagonal is ``S^-T R S^-1`` on
    ``D``: ``R_a + R_(a+1)`` on the diagonal and ``-R_(a+1)`` beside it."""
    n = arm.n
    A = (_mu_matrix(arm) * np.outer(arm.L, arm.L)).tolist()
    R = [*_rotor(arm).tolist(), 0.0]
    J = [float(arm.J[i]) + R[i] + R[i + 1] for i in range(n)]
    b = arm.b.tolist()
    gs = (arm.g * arm._tail_masses() * arm.L).tolist()
    cos, sin, sqrt = math.cos, math.sin, math.sqrt
    rng = range(n)

    def fd(q: Sequence[float], qd: Sequence[float], tau: Sequence[float]) -> list[float]:
        phi, w = [0.0] * n, [0.0] * n
        a = o = 0.0
        for i in rng:
            a += q[i]
            o += qd[i]
            phi[i], w[i] = a, o
        y = [tau[i] - b[i] * qd[i] for i in rng]
        # (S^T)^-1 y: y_a - y_{a+1}
        r = [y[i] - (y[i + 1] if i + 1 < n else 0.0) - gs[i] * cos(phi[i]) for i in rng]
        D = [[0.0] * n for _ in rng]
        for i in rng:
            Ai, Di = A[i], D[i]
            Di[i] = Ai[i] + J[i]
            for j in range(i + 1, n):
                d = phi[i] - phi[j]
                cc, ss = Ai[j] * cos(d), Ai[j] * sin(d)
                Di[j] = D[j][i] = cc - (R[i + 1] if j == i + 1 else 0.0)
                r[i] -= ss * w[j] * w[j]
                r[j] += ss * w[i] * w[i]
        C = [[0.0] * n for _ in rng]  # D = C C^T
        for i in rng:
            for j in range(i + 1):
                s = D[i][j]
                for k in range(j):
                    s -= C[i][k] * C[j][k]
                C[i][j] = sqrt(s) if i == j else s / C[j][j]
        z = [0.0] * n
        for i in rng:
            s = r[i]
            for k in range(i):
                s -= C[i][k] * z[k]
            z[i] = s / C[i][i]
        x = [0.0] * n
        for i in reversed(rng):
            s = z[i]
            for k in range(i + 1, n):
                s -= C[k][i] * x[k]
            x[i] = s / C[i][i]
        return [x[0]] + [x[i] - x[i - 1] for i in range(1, n)]

    return fd


def gravity_function(arm: Arm) -> Callable[[Sequence[float]], list[float]]:
    """``G(q)`` in plain Python floats: ``G_j = sum_{a >= j} g mu_a L_a cos(phi_a)``."""
    n = arm.n
    gs = (arm.g * arm._tail_masses() * arm.L).tolist()
    cos = math.cos

    def G(q: Sequence[float]) -> list[float]:
        out = [0.0] * n
        a = 0.0
        for i in range(n):
            a += q[i]
            out[i] = gs[i] * cos(a)
        for i in range(n - 2, -1, -1):
            out[i] += out[i + 1]
        return out

    return G


def energy(arm: Arm, q: np.ndarray, qd: np.ndarray) -> float:
    """Kinetic plus potential energy (potential zero at ``y = 0``)."""
    phi = np.cumsum(q)
    omega = np.cumsum(qd)
    m = arm.m.copy()
    m[-1] += arm.payload
    vx = np.cumsum(-arm.L * np.sin(phi) * omega)
    vy = np.cumsum(arm.L * np.cos(phi) * omega)
    y = np.cumsum(arm.L * np.sin(phi))
    kinetic = 0.5 * np.sum(m * (vx**2 + vy**2)) + 0.5 * np.sum(arm.J * omega**2)
    kinetic += 0.5 * np.sum(_rotor(arm) * np.asarray(qd) ** 2)
    return float(kinetic + arm.g * np.sum(m * y))


# ---------------------------------------------------------------------------
# The paper's fuzzy inference system, rule by rule
# ---------------------------------------------------------------------------

# Ruspini triangles N, Z, P on [-1, 1] (MATLAB trimf [a b c])
TRIANGLES = ((-2.0, -1.0, 0.0), (-1.0, 0.0, 1.0), (0.0, 1.0, 2.0))
# Table 1: the output constant of rule (e term, de term), terms N, Z, P; NB..PB = -1..1
RULES = (
    (-1.0, -0.5, 0.0),  # e N: de N -> NB, de Z -> N, de P -> Z
    (-0.5, 0.0, 0.5),  # e Z: de N -> N,  de Z -> Z, de P -> P
    (0.0, 0.5, 1.0),  # e P: de N -> Z,  de Z -> P, de P -> PB
)


def _memberships(x: float) -> list[float]:
    """``trimf`` of ``x`` for each of :data:`TRIANGLES`:
    ``max(min((x - a) / (b - a), (c - x) / (c - b)), 0)``."""
    return [max(min((x - a) / (b - a), (c - x) / (c - b)), 0.0) for a, b, c in TRIANGLES]


def paper_fis(x1: float, x2: float) -> float:
    """The paper's Sugeno FIS at one point, rule by rule: firing strength
    ``mu_e(x1) * mu_de(x2)`` (product AND, weight 1), output the weighted average of the
    rules' constants, 0 (the middle of the output range) when no rule fires."""
    mu1, mu2 = _memberships(x1), _memberships(x2)
    num = total = 0.0
    for m1, row in zip(mu1, RULES, strict=True):
        if m1 > 0.0:
            for m2, out in zip(mu2, row, strict=True):
                w = m1 * m2
                num += w * out
                total += w
    return num / total if total > 0 else 0.0


def paper_fis_array(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """:func:`paper_fis` at many points at once (arrays of one shape), in NumPy."""
    x1, x2 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))

    def mu(x: np.ndarray) -> list[np.ndarray]:
        return [
            np.maximum(np.minimum((x - a) / (b - a), (c - x) / (c - b)), 0.0)
            for a, b, c in TRIANGLES
        ]

    mu1, mu2 = mu(x1), mu(x2)
    num = np.zeros(x1.shape)
    total = np.zeros(x1.shape)
    for m1, row in zip(mu1, RULES, strict=True):
        for m2, out in zip(mu2, row, strict=True):
            w = m1 * m2
            num += w * out
            total += w
    return np.where(total > 0, num / np.where(total > 0, total, 1.0), 0.0)


# ---------------------------------------------------------------------------
# References and laws
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Reference:
    """The step from ``q0`` to ``qf`` at time 0, or the quintic move to it over ``duration``."""

    q0: np.ndarray
    qf: np.ndarray
    quintic: bool = False
    duration: float = 1.0

    def __call__(self, t: float) -> np.ndarray:
        if not self.quintic:
            return self.qf
        s = min(max(t / self.duration, 0.0), 1.0)
        return self.q0 + (self.qf - self.q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)

    def samples(self, timepts: np.ndarray) -> np.ndarray:
        """``q_ref`` at ``timepts``, (n, K)."""
        T = np.asarray(timepts, float)
        if not self.quintic:
            return np.repeat(self.qf[:, None], T.size, axis=1)
        s = np.clip(T / self.duration, 0.0, 1.0)
        return self.q0[:, None] + np.outer(self.qf - self.q0, 10 * s**3 - 15 * s**4 + 6 * s**5)

    @property
    def breaks(self) -> tuple[float, ...]:
        """Times where the reference is not smooth (integration restarts there)."""
        return (self.duration,) if self.quintic else ()


LawFunction = Callable[
    [Sequence[float], Sequence[float], Sequence[float], Sequence[float]],
    tuple[list[float], list[float], list[float]],
]


@dataclass(frozen=True)
class Law:
    """A controller's law as typed here.

    :meth:`function` gives ``law(q_ref, q, qd, z) -> (tau, u, zdot)`` in plain
    Python floats (applied torque, unsaturated command, state derivatives);
    ``z`` holds the integrator ``xi`` (PID), then the derivative filter ``xf``
    (derivative on the error), as controlarm orders its states.
    """

    kind: str  # "pd", "pid" or "fuzzy_pd"
    kp: np.ndarray
    kd: np.ndarray
    tau_max: np.ndarray
    ki: np.ndarray | None = None
    ku: np.ndarray | None = None
    derivative: str = "measurement"
    filter_time: np.ndarray | None = None
    anti_windup: str = "none"
    kb: np.ndarray | None = None
    gravity_model: Arm | None = None
    clip_inputs: bool = True

    @property
    def n(self) -> int:
        return self.kp.size

    @property
    def filtered(self) -> bool:
        return self.kind != "fuzzy_pd" and self.derivative == "error"

    @property
    def nstates(self) -> int:
        return self.n * ((self.kind == "pid") + self.filtered)

    def back_calculation_gain(self) -> np.ndarray:
        """``kb``: given, or ``1 / sqrt(ki kd)`` (``1 / kp`` where ``ki kd = 0``)."""
        if self.kb is not None:
            return self.kb
        ki = np.zeros(self.n) if self.ki is None else self.ki
        prod = ki * self.kd
        safe = np.where(prod > 0, prod, 1.0)
        return np.where(prod > 0, 1.0 / np.sqrt(safe), 1.0 / np.maximum(self.kp, 1e-9))

    def function(self) -> LawFunction:
        """The law in plain Python floats (a closure over the gains as lists)."""
        n = self.n
        kp, kd, lim = self.kp.tolist(), self.kd.tolist(), self.tau_max.tolist()
        rng = range(n)
        if self.kind == "fuzzy_pd":
            if self.ku is None:
                raise ValueError("a fuzzy PD needs ku")
            ku = self.ku.tolist()
            clip_inputs = self.clip_inputs

            def fuzzy(q_ref, q, qd, z):
                u = [0.0] * n
                for i in rng:
                    x1, x2 = kp[i] * (q_ref[i] - q[i]), kd[i] * (-qd[i])
                    if clip_inputs:
                        x1, x2 = min(max(x1, -1.0), 1.0), min(max(x2, -1.0), 1.0)
                    u[i] = ku[i] * paper_fis(x1, x2)
                return [min(max(u[i], -lim[i]), lim[i]) for i in rng], u, []

            return fuzzy
        if self.kind not in ("pd", "pid"):
            raise ValueError(f"unknown law kind {self.kind!r}")
        has_i = self.kind == "pid"
        if has_i and self.ki is None:
            raise ValueError("a PID needs ki")
        ki = self.ki.tolist() if has_i and self.ki is not None else [0.0] * n
        filtered = self.filtered
        if filtered and self.filter_time is None:
            raise ValueError("a derivative on the error needs filter_time")
        tf = self.filter_time.tolist() if filtered and self.filter_time is not None else []
        aw = self.anti_windup if has_i else "none"
        if aw not in ("none", "conditional", "back-calculation"):
            raise ValueError(f"unknown anti_windup {aw!r}")
        kb = self.back_calculation_gain().tolist() if aw == "back-calculation" else []
        G = None if self.gravity_model is None else gravity_function(self.gravity_model)
        off = n if has_i else 0  # where xf starts in z

        def pid(q_ref, q, qd, z):
            g = G(q) if G is not None else None
            tau, u, xi_dot, xf_dot = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
            for i in rng:
                e = q_ref[i] - q[i]
                v = kp[i] * e
                if filtered:
                    xf = z[off + i]
                    v += kd[i] * (e - xf) / tf[i]
                    xf_dot[i] = (e - xf) / tf[i]
                else:
                    v -= kd[i] * qd[i]
                if has_i:
                    v += ki[i] * z[i]
                if g is not None:
                    v += g[i]
                t = min(max(v, -lim[i]), lim[i])
                u[i], tau[i] = v, t
                if aw == "conditional":
                    # held while saturated and the error pushes further out
                    xi_dot[i] = 0.0 if (abs(v) - lim[i] > 0 and e * v > 0) else e
                elif aw == "back-calculation":
                    xi_dot[i] = e + kb[i] * (t - v)
                else:
                    xi_dot[i] = e
            zdot = (xi_dot if has_i else []) + (xf_dot if filtered else [])
            return tau, u, zdot

        return pid

    def evaluate(
        self, q_ref: Sequence[float], q: Sequence[float], qd: Sequence[float], z: Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`function` at one point, as arrays: ``tau``, ``u``, ``zdot``."""
        tau, u, zdot = self.function()(*(np.asarray(v, float).tolist() for v in (q_ref, q, qd, z)))
        return np.array(tau), np.array(u), np.array(zdot)

    def sampled(
        self, q_ref: np.ndarray, q: np.ndarray, qd: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``tau`` and ``u`` at many samples at once, arrays (n, K) (``z`` (nstates, K)).

        The same law as :meth:`function`, in NumPy, for the torques of a whole run
        (30001 calls of the scalar form would cost more than the integration);
        the test checks the two forms against each other and against controlarm.
        """
        n = self.n

        def c(v: np.ndarray) -> np.ndarray:
            return np.asarray(v, float)[:, None]

        e = q_ref - q
        if self.kind == "fuzzy_pd":
            if self.ku is None:
                raise ValueError("a fuzzy PD needs ku")
            x1, x2 = c(self.kp) * e, c(self.kd) * (-qd)
            if self.clip_inputs:
                x1, x2 = np.clip(x1, -1.0, 1.0), np.clip(x2, -1.0, 1.0)
            u = c(self.ku) * paper_fis_array(x1, x2)
        else:
            u = c(self.kp) * e
            k = n if self.kind == "pid" else 0
            if self.filtered:
                if self.filter_time is None:
                    raise ValueError("a derivative on the error needs filter_time")
                u = u + c(self.kd) * (e - z[k : k + n]) / c(self.filter_time)
            else:
                u = u - c(self.kd) * qd
            if self.kind == "pid":
                if self.ki is None:
                    raise ValueError("a PID needs ki")
                u = u + c(self.ki) * z[:n]
            if self.gravity_model is not None:
                u = u + gravity(self.gravity_model, q)
        lim = c(self.tau_max)
        return np.clip(u, -lim, lim), u


# ---------------------------------------------------------------------------
# The file
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    name: str
    initial: np.ndarray
    amplitude: np.ndarray


@dataclass(frozen=True)
class Requirements:
    """The per-link limits of a ``[<name>.requirements]`` table (None: not required)."""

    overshoot: np.ndarray | None
    undershoot: np.ndarray | None
    settling_band: float
    tau_max: np.ndarray
    steady_state_error: np.ndarray | None = None
    rise_time: np.ndarray | None = None
    settling_time: np.ndarray | None = None
    peak_velocity: np.ndarray | None = None

    @classmethod
    def from_record(cls, rec: Mapping[str, Any], n: int) -> Requirements:
        def per_link(key: str, default: Any = None) -> np.ndarray | None:
            v = rec.get(key, default)
            return None if v is None else np.broadcast_to(np.asarray(v, float), (n,)).copy()

        known = {
            "overshoot",
            "undershoot",
            "settling_band",
            "tau_max",
            "steady_state_error",
            "rise_time",
            "settling_time",
            "peak_velocity",
        }
        # the pose grids of stability-margin requirements: settings, not requirements (a
        # margin limit itself, e.g. gain_margin, is refused below)
        grids = {"margin_poses", "margin_check_poses"}
        unknown = sorted(set(rec) - known - grids)
        if unknown:
            raise ValueError(f"requirements not checked here: {unknown}")
        tau = np.broadcast_to(np.asarray(rec.get("tau_max", 100.0), float), (n,)).copy()
        return cls(
            overshoot=per_link("overshoot"),
            undershoot=per_link("undershoot"),
            settling_band=float(rec.get("settling_band", 0.02)),
            tau_max=tau,
            steady_state_error=per_link("steady_state_error"),
            rise_time=per_link("rise_time"),
            settling_time=per_link("settling_time"),
            peak_velocity=per_link("peak_velocity"),
        )


@dataclass(frozen=True)
class Spec:
    """One controller of ``gains.toml``: its law, its arm, reference, requirements, scenarios."""

    name: str
    law: Law
    arm: Arm
    reference: str
    reference_time: float
    requirements: Requirements
    scenarios: tuple[Scenario, ...]

    def reference_for(self, sc: Scenario) -> Reference:
        return Reference(
            sc.initial, sc.initial + sc.amplitude, self.reference == "quintic", self.reference_time
        )

    @property
    def label(self) -> str:
        parts = [self.law.kind]
        if self.law.gravity_model is not None:
            parts.append("gravity comp.")
        if self.law.filtered:
            parts.append("D on error")
        if self.reference == "quintic":
            parts.append(f"quintic {self.reference_time:g} s")
        return ", ".join(parts)


def _vec(rec: Mapping[str, Any], key: str, n: int | None = None) -> np.ndarray:
    v = np.atleast_1d(np.asarray(rec[key], float))
    return v if n is None else np.broadcast_to(v, (n,)).copy()


RECORD_KEYS = frozenset(
    {
        "format",
        "kind",
        "kp",
        "ki",
        "kd",
        "ku",
        "kb",
        "reference",
        "reference_time",
        "derivative",
        "filter_time",
        "gravity_compensation",
        "anti_windup",
        "tau_max",
        "sample_time",
        "arm",
        "requirements",
        "scenarios",
    }
)
"""The keys of a controller's table that this check reads (``load_controller``'s record)."""


def spec_from_record(name: str, rec: Mapping[str, Any]) -> Spec:
    """A controller table of ``gains.toml`` as a :class:`Spec` (``ValueError`` if it is not
    one this check can rebuild)."""
    kind = rec.get("kind")
    unknown = sorted(set(rec) - RECORD_KEYS)
    if unknown:  # a structure option this check does not model: refuse, do not guess
        raise ValueError(f"[{name}]: options not modelled here: {unknown}")
    if kind not in ("pd", "pid", "fuzzy_pd"):
        raise ValueError(f"[{name}]: kind {kind!r} is not pd, pid or fuzzy_pd")
    if rec.get("sample_time") is not None:
        raise ValueError(f"[{name}]: a sampled controller (sample_time) is not checked here")
    arm = Arm.from_record(rec["arm"])
    n = arm.n
    kp = _vec(rec, "kp", n)
    kd = _vec(rec, "kd", n)
    tau_max = _vec(rec, "tau_max", n)
    if kind == "fuzzy_pd":
        law = Law("fuzzy_pd", kp, kd, tau_max, ku=_vec(rec, "ku", n))
    else:
        derivative = rec.get("derivative", "measurement")
        if derivative not in ("measurement", "error"):
            raise ValueError(f"[{name}]: unknown derivative {derivative!r}")
        law = Law(
            kind,
            kp,
            kd,
            tau_max,
            ki=_vec(rec, "ki", n) if kind == "pid" else None,
            derivative=derivative,
            filter_time=_vec(rec, "filter_time", n) if "filter_time" in rec else np.full(n, 0.01),
            # the tuner's PID holds its integrator while saturated (controlarm.tune KINDS)
            anti_windup=rec.get("anti_windup", "conditional") if kind == "pid" else "none",
            kb=_vec(rec, "kb", n) if "kb" in rec else None,
            gravity_model=arm if rec.get("gravity_compensation", False) else None,
        )
    reference = rec.get("reference", "step")
    if reference not in ("step", "quintic"):
        raise ValueError(f"[{name}]: unknown reference {reference!r}")
    scenarios = tuple(
        Scenario(
            str(sc.get("name", f"scenario {k + 1}")),
            _vec(sc, "initial", n),
            _vec(sc, "amplitude", n),
        )
        for k, sc in enumerate(rec.get("scenarios", []))
    ) or (Scenario("step", np.zeros(n), np.ones(n)),)
    return Spec(
        name=name,
        law=law,
        arm=arm,
        reference=reference,
        reference_time=float(rec.get("reference_time", 1.0)),
        requirements=Requirements.from_record(rec.get("requirements", {}), n),
        scenarios=scenarios,
    )


def read_specs(path: str | Path) -> tuple[list[Spec], list[str]]:
    """The controllers of a ``gains.toml`` (or of ``DIR/gains.toml``), and what was skipped."""
    p = Path(path)
    if p.is_dir():
        p = p / "gains.toml"
    data = tomllib.loads(p.read_text())
    specs, skipped = [], []
    for name, rec in data.items():
        if not isinstance(rec, Mapping) or "kind" not in rec:
            continue
        try:
            specs.append(spec_from_record(name, rec))
        except (ValueError, KeyError) as exc:
            skipped.append(f"{name}: {exc}")
    return specs, skipped


# ---------------------------------------------------------------------------
# Simulation and checks
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run: ``t`` (K,), ``q``, ``qd``, ``tau``, ``u`` (n, K), ``z`` (nz, K)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    z: np.ndarray
    tau: np.ndarray
    u: np.ndarray
    nfev: int


def closed_loop_rhs(law: Law, plant: Arm, ref: Reference) -> Callable[[float, np.ndarray], list]:
    """``f(t, x)`` of the loop, ``x = [q, qd, z]``."""
    n = plant.n
    fd = dynamics_function(plant)
    ctrl = law.function()
    step = not ref.quintic
    qf = ref.qf.tolist()

    def f(t: float, x: np.ndarray) -> list[float]:
        xs = x.tolist()
        q, qd, z = xs[:n], xs[n : 2 * n], xs[2 * n :]
        tau, _, zdot = ctrl(qf if step else ref(t).tolist(), q, qd, z)
        return qd + fd(q, qd, tau) + zdot

    return f


def simulate(
    law: Law,
    plant: Arm,
    ref: Reference,
    horizon: float,
    *,
    dt: float = DT,
    method: str = "Radau",
) -> Trajectory:
    """The loop from rest at ``ref.q0`` (controller states zero) over ``[0, horizon]``,
    sampled every ``dt``; integration restarts at the reference's breaks.

    Raises ``RuntimeError`` when the integration fails.
    """
    n = plant.n
    timepts = np.linspace(0.0, horizon, round(horizon / dt) + 1)
    f = closed_loop_rhs(law, plant, ref)
    x = np.concatenate([ref.q0, np.zeros(n), np.zeros(law.nstates)])
    edges = [0.0, *(b for b in ref.breaks if 0 < b < horizon), horizon]
    pieces = []
    nfev = 0
    for k, (a, b) in enumerate(itertools.pairwise(edges)):
        last = k == len(edges) - 2
        sel = (timepts >= a) & ((timepts <= b) if last else (timepts < b))
        sol = solve_ivp(
            f,
            (a, b),
            x,
            method=method,
            rtol=RTOL,
            atol=ATOL,
            t_eval=timepts[sel],
            dense_output=True,
        )
        if not sol.success:
            where = sol.t[-1] if sol.t.size else a
            raise RuntimeError(f"solve_ivp failed at t = {where:g} s: {sol.message}")
        nfev += sol.nfev
        pieces.append(sol.y)
        x = sol.sol(b)
    Y = np.concatenate(pieces, axis=1)
    q, qd, z = Y[:n], Y[n : 2 * n], Y[2 * n :]
    tau, u = law.sampled(ref.samples(timepts), q, qd, z)
    return Trajectory(timepts, q, qd, z, tau, u, nfev)


def _first_reach(t: np.ndarray, p: np.ndarray, level: float) -> float:
    """First time ``p`` reaches ``level``, interpolated (inf if never)."""
    k = np.flatnonzero(p >= level)
    if not k.size:
        return math.inf
    k = int(k[0])
    if k == 0 or p[k] == p[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - p[k - 1]) / (p[k] - p[k - 1]) * (t[k] - t[k - 1]))


def _settling_time(t: np.ndarray, p: np.ndarray, band: float) -> float:
    """When ``p`` enters ``1 +- band`` for good (0 if never outside, inf if outside at the end)."""
    err = p - 1.0
    out = np.flatnonzero(np.abs(err) > band)
    if not out.size:
        return 0.0
    if out[-1] == err.size - 1:
        return math.inf
    k = int(out[-1]) + 1
    edge = band if err[k - 1] > 0 else -band
    return float(t[k - 1] + (edge - err[k - 1]) / (err[k] - err[k - 1]) * (t[k] - t[k - 1]))


def check(spec: Spec, sc: Scenario, tr: Trajectory) -> tuple[list[Failure], float, bool]:
    """The failed checks of one run, the largest ratio of a value to its limit (above 1
    where a check fails) and whether the unsaturated command ever passed ``tau_max``."""
    req = spec.requirements
    p = (tr.q - sc.initial[:, None]) / sc.amplitude[:, None]
    failed: list[Failure] = []
    ratios: list[float] = []

    def limit(what: str, i: int, value: float, lim: float, tol: float = 0.0) -> None:
        ratios.append(value / lim if lim > 0 else (math.inf if value > tol else 0.0))
        if not value <= lim + tol:  # NaN fails too
            failed.append(Failure(what, i, float(value), float(lim)))

    for i in range(spec.arm.n):
        if req.overshoot is not None:
            limit("overshoot", i, 100 * max(0.0, p[i].max() - 1), req.overshoot[i], PERCENT_TOL)
        if req.undershoot is not None:
            limit("undershoot", i, 100 * max(0.0, -p[i].min()), req.undershoot[i], PERCENT_TOL)
        limit("final band", i, abs(p[i, -1] - 1), req.settling_band)
        limit("at rest", i, abs(tr.qd[i, -1]), REST_SPEED)
        if req.steady_state_error is not None:
            err = 100 * abs(1 - p[i, -1])
            limit("steady-state error", i, err, req.steady_state_error[i], PERCENT_TOL)
        if req.rise_time is not None:
            limit("rise time", i, _first_reach(tr.t, p[i], 0.9), req.rise_time[i])
        if req.settling_time is not None:
            ts = _settling_time(tr.t, p[i], req.settling_band)
            limit("settling time", i, ts, req.settling_time[i])
        if req.peak_velocity is not None:
            limit("peak velocity", i, np.abs(tr.qd[i]).max(), req.peak_velocity[i])
        limit("torque", i, np.abs(tr.tau[i]).max(), req.tau_max[i] * (1 + 1e-9))
    over = bool(np.any(np.abs(tr.u) > spec.law.tau_max[:, None] * (1 + 1e-9)))
    return failed, max(ratios), over


@dataclass(frozen=True)
class Failure:
    """A check that failed: what, on which link (0-based), the value and its limit."""

    what: str
    link: int
    value: float
    limit: float

    @property
    def label(self) -> str:
        return f"{self.what} link {self.link + 1}"

    @property
    def detail(self) -> str:
        return f"{self.label}: {self.value:.4g} > {self.limit:.4g}"


def check_arm(
    spec: Spec, factors: np.ndarray | None, horizon: float, method: str = "Radau"
) -> dict[str, Any]:
    """Every scenario of ``spec`` on its arm scaled by ``factors`` (3, n), without payload
    (None: the file's arm itself); a plain dict (``factors``, ``failed``, ``detail``,
    ``worst_ratio``, ``command_over_limit``, ``nfev``)."""
    plant = spec.arm if factors is None else spec.arm.scaled(factors)
    failed: list[str] = []
    detail: list[str] = []
    worst = 0.0
    over = False
    nfev = 0
    for sc in spec.scenarios:
        suffix = f" ({sc.name})" if len(spec.scenarios) > 1 else ""
        try:
            tr = simulate(spec.law, plant, spec.reference_for(sc), horizon, method=method)
        except (RuntimeError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            failed.append(f"simulation failed{suffix}")
            detail.append(f"simulation failed{suffix}: {exc}")
            worst = math.inf
            continue
        fails, ratio, over_limit = check(spec, sc, tr)
        failed += [f.label + suffix for f in fails]
        detail += [f.detail + suffix for f in fails]
        worst = max(worst, ratio)
        over |= over_limit
        nfev += tr.nfev
    return {
        "factors": None if factors is None else np.asarray(factors, float).ravel().tolist(),
        "failed": failed,
        "detail": detail,
        "worst_ratio": worst,
        "command_over_limit": over,
        "nfev": nfev,
    }


def draw_factors(arms: int, n: int, variation: float, seed: int) -> np.ndarray:
    """``(arms, 3, n)`` factors uniform in ``[1 - variation, 1 + variation]``: masses, lengths,
    inertias of each link."""
    rng = np.random.default_rng(seed)
    return rng.uniform(1 - variation, 1 + variation, size=(arms, 3, n))


def _task(
    args: tuple[Spec, np.ndarray | None, float, str, int, int],
) -> tuple[int, int, dict[str, Any]]:
    spec, factors, horizon, method, s, a = args
    return s, a, check_arm(spec, factors, horizon, method)


def holds_interval(held: int, arms: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of the fraction of arms on which the requirements hold."""
    from scipy.stats import beta

    alpha = 1 - confidence
    lo = 0.0 if held == 0 else float(beta.ppf(alpha / 2, held, arms - held + 1))
    hi = 1.0 if held == arms else float(beta.ppf(1 - alpha / 2, held + 1, arms - held))
    return lo, hi


def run(
    specs: Sequence[Spec],
    factors: np.ndarray,
    horizon: float,
    *,
    workers: int = 2,
    method: str = "Radau",
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """Check every spec on its nominal arm and on every arm of ``factors`` (A, 3, n).

    Returns ``{name: {"held", "arms", "failures", ...}}`` (see the module's docstring);
    ``workers`` processes share the runs (1: in this process).
    """
    arms: list[np.ndarray | None] = [None, *factors]  # 0: the file's arm, not counted
    tasks = [
        (spec, arms[a], horizon, method, s, a)
        for s, spec in enumerate(specs)
        for a in range(len(arms))
    ]
    results: list[list[dict[str, Any]]] = [[{}] * len(arms) for _ in specs]
    done = 0

    def record(s: int, a: int, res: dict[str, Any]) -> None:
        nonlocal done
        results[s][a] = res
        done += 1
        if progress is not None:
            progress(done, len(tasks))

    if workers > 1:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(workers) as pool:
            for s, a, res in pool.imap_unordered(_task, tasks, chunksize=2):
                record(s, a, res)
    else:
        for task in tasks:
            record(*_task(task))
    out: dict[str, dict[str, Any]] = {}
    for spec, rows in zip(specs, results, strict=True):
        nom, sampled = rows[0], rows[1:]
        fails = [r for r in sampled if r["failed"]]
        worst = max(fails, key=lambda r: r["worst_ratio"]) if fails else None
        by_check: dict[str, int] = {}
        for r in fails:
            for what in dict.fromkeys(r["failed"]):
                by_check[what] = by_check.get(what, 0) + 1
        held = len(sampled) - len(fails)
        lo, hi = holds_interval(held, len(sampled))
        out[spec.name] = {
            "label": spec.label,
            "held": held,
            "arms": len(sampled),
            "failures": [
                {"factors": r["factors"], "failed": r["failed"], "detail": r["detail"]}
                for r in fails
            ],
            "nominal_failed": nom["detail"],
            "failed_checks": dict(sorted(by_check.items(), key=lambda kv: -kv[1])),
            "worst": None
            if worst is None
            else {
                "factors": worst["factors"],
                "failed": worst["failed"],
                "detail": worst["detail"],
                "ratio": worst["worst_ratio"] if math.isfinite(worst["worst_ratio"]) else None,
            },
            "fraction_ci95": [lo, hi],
            "command_over_limit": sum(bool(r["command_over_limit"]) for r in sampled),
            "mean_nfev": float(np.mean([r["nfev"] for r in sampled])),
        }
    return out


def table(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """The result table, one line per controller, then each one's worst arm."""
    head = (
        f"{'controller':<12} {'structure':<32} {'nominal':<7} {'held':>9} {'fraction':>8} "
        f"{'95 % CI':>13} {'u>limit':>7}  most failed checks (arms)"
    )
    lines = [head, "-" * len(head)]
    for name, r in summary.items():
        checks = ", ".join(f"{k} {v}" for k, v in list(r["failed_checks"].items())[:3]) or "-"
        lo, hi = r["fraction_ci95"]
        lines.append(
            f"{name:<12} {r['label']:<32} {'fails' if r['nominal_failed'] else 'holds':<7} "
            f"{r['held']:>4}/{r['arms']:<4} {r['held'] / r['arms']:>8.3f} "
            f"{f'[{lo:.3f}, {hi:.3f}]':>13} {r['command_over_limit']:>7}  {checks}"
        )
    lines.append("")
    for name, r in summary.items():
        if r["nominal_failed"]:
            lines.append(f"{name} on the nominal arm: " + "; ".join(r["nominal_failed"]))
    for name, r in summary.items():
        if r["worst"] is not None:
            f = ", ".join(f"{v:.4f}" for v in r["worst"]["factors"])
            lines.append(
                f"{name}, worst arm (m1..3, L1..3, J1..3 x [{f}]): "
                + "; ".join(r["worst"]["detail"])
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python benchmarks/independent_check.py",
        description="Check tuned gains on random arms with a hand-written closed loop "
        "(solve_ivp) and hand-written requirement checks.",
    )
    parser.add_argument("out_dir", help="directory holding gains.toml (or the file itself)")
    parser.add_argument("--arms", type=int, default=200, help="random arms (default 200)")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the arms (12345)")
    parser.add_argument(
        "--variation", type=float, default=0.1, help="relative half-width of the factors (0.1)"
    )
    parser.add_argument("--horizon", type=float, default=30.0, help="run length, s (30)")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--method", choices=("Radau", "LSODA"), default="Radau")
    parser.add_argument("--controllers", help="comma-separated names (default: every one)")
    args = parser.parse_args(argv)
    if args.arms < 1 or not 0 <= args.variation < 1 or not args.horizon > 0 or args.workers < 1:
        parser.print_usage(sys.stderr)
        print(
            "error: need --arms >= 1, 0 <= --variation < 1, --horizon > 0 and --workers >= 1; "
            f"got {args.arms}, {args.variation}, {args.horizon}, {args.workers}",
            file=sys.stderr,
        )
        return 2
    try:
        specs, skipped = read_specs(args.out_dir)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        print(f"error: cannot read the results in {args.out_dir!r}: {exc}", file=sys.stderr)
        return 2
    if args.controllers:
        wanted = [w.strip() for w in args.controllers.split(",") if w.strip()]
        have = [s.name for s in specs]
        missing = [w for w in wanted if w not in have]
        if missing:
            print(f"error: no controller {missing} in the file (it has {have})", file=sys.stderr)
            return 2
        by_name = {s.name: s for s in specs}
        specs = [by_name[w] for w in dict.fromkeys(wanted)]
    for s in skipped:
        print(f"skipped {s}", file=sys.stderr)
    if not specs:
        print("error: no controller to check in the file", file=sys.stderr)
        return 2
    n = specs[0].arm.n
    if any(s.arm.n != n for s in specs):
        print("error: the controllers are for arms of different link counts", file=sys.stderr)
        return 2
    factors = draw_factors(args.arms, n, args.variation, args.seed)
    print(
        f"{len(specs)} controller(s) x {args.arms} arms (+-{100 * args.variation:g} %, seed "
        f"{args.seed}) and the nominal arm, {args.horizon:g} s each, {args.method} rtol "
        f"{RTOL:g} atol {ATOL:g}, {args.workers} worker(s)",
        flush=True,
    )
    start = time.perf_counter()

    def progress(done: int, total: int) -> None:
        if done % max(1, total // 10) == 0 or done == total:
            elapsed = time.perf_counter() - start
            print(f"  {done}/{total} runs, {elapsed:.0f} s", file=sys.stderr, flush=True)

    summary = run(
        specs, factors, args.horizon, workers=args.workers, method=args.method, progress=progress
    )
    elapsed = time.perf_counter() - start
    print(table(summary))
    print(f"elapsed {elapsed:.1f} s ({len(specs) * (args.arms + 1)} runs)")
    if args.json:
        settings = {
            "seed": args.seed,
            "variation": args.variation,
            "horizon": args.horizon,
            "method": args.method,
            "elapsed": elapsed,
        }
        doc = {name: r | settings for name, r in summary.items()}
        Path(args.json).write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return 0 if all(r["held"] == r["arms"] for r in summary.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
