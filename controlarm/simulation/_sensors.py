"""Sensors and timing of a sampled loop: measurement noise, sample-time jitter, a late torque.

These are properties of the plant and of the target's clock, not of the
control law (the C export of the law is unchanged by them): a
:class:`Sensors` and a :class:`Timing` value are attached to a
:class:`~controlarm.SampledLoop` with its ``with_options(sensors=...,
timing=..., seed=...)``, and :func:`controlarm.simulate` of that loop draws
one realisation per simulation and runs it exactly between the events:

* sample ``k`` is taken at the actual instant ``s_k = t_k + j_k``
  (``t_k = t_0 + k dt`` nominal, ``j_k`` the jitter, ``j_0 = 0``); the
  controller reads ``q(s_k) + n_q,k`` and ``qd(s_k) + n_qd,k`` (the noise
  added before the encoder quantiser of the law) and the reference at the
  nominal ``t_k`` (the target's code counts samples), and runs its law with
  its nominal ``dt``;
* the torque ``tau_k`` it computes is applied from ``s_k + d`` (``d`` the
  computation delay, ``0 <= d < dt``), the previous torque held until then
  (zero before the first); ``tau_k`` is held until ``s_{k+1} + d``;
* the arm is integrated over ``[s_k, s_k + d]`` and ``[s_k + d, s_{k+1}]``
  with the torque held on each (CVODES restarted at every event, or
  ``substeps`` RK4 steps per span, as for the nominal loop, over a scaled time
  ``x' = h f(x, tau)`` on ``[0, 1]`` so that one compiled step takes any
  duration ``h``; a delay doubles the spans and so roughly the cost).

The response reports the arm's ``q``, ``qd`` at the actual instants (under
the nominal ``timepts`` labels) and the computed torque, with the instants in
its ``sample_times`` and what the controller read in its ``measurements``.

Noise, per joint, on ``q`` and on ``qd`` independently: white (independent
``N(0, std^2)`` per sample) or, with a correlation time ``tau_c > 0``,
first-order Gauss-Markov (the Ornstein-Uhlenbeck process sampled exactly at
the actual instants: ``n_{k+1} = phi_k n_k + std sqrt(1 - phi_k^2) e_k``,
``phi_k = exp(-(s_{k+1} - s_k) / tau_c)``, started stationary), whose
autocorrelation at lag ``m`` is ``exp(-m dt / tau_c)`` without jitter. A
velocity *estimated* from the quantised ``q`` (a filtered difference, as on a
drive) is part of the law: ``discretize(..., velocity_cutoff=)``.

Everything is drawn with one ``numpy.random.Generator``
(``numpy.random.default_rng(seed)``) in a fixed order (jitter, then noise on
``q``, then on ``qd``): a given integer seed gives the same realisation on
every call; a ``Generator`` passed as seed is advanced, so successive calls
differ. With no noise, no jitter and no delay the nominal path runs, bit for
bit as without these options.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._validation import as_per_link, did_you_mean
from ..blocks import SymbolicBlock
from ..blocks._block import function_name
from ..blocks._codegen import compile_function
from ._methods import CVODES, RK4, Method

__all__ = [
    "JITTER_DISTRIBUTIONS",
    "Sensors",
    "Timing",
    "arm_interval",
    "check_effects",
    "draw_instants",
    "draw_noise",
    "effect_functions",
    "effects_run",
]

JITTER_DISTRIBUTIONS = ("uniform", "gaussian")
"""Distributions of the sample-time jitter: uniform on ``[-jitter, jitter]``, or
Gaussian with standard deviation ``jitter`` truncated at ``truncation`` of them."""


def _nonnegative(name: str, value: Any, unit: str) -> float | tuple[float, ...]:
    """A non-negative finite number, or a sequence of them, as given (float or tuple)."""
    if isinstance(value, bool | str) or value is None:
        raise ValueError(f"{name} must be a non-negative number or a sequence, got {value!r}")
    if np.ndim(value) == 0:
        return _scalar(name, value, unit)
    return tuple(float(v) for v in as_per_link(name, value, None, minimum=0))


def _scalar(name: str, value: Any, unit: str) -> float:
    """A non-negative finite float, or ``ValueError`` naming ``name`` and the value."""
    msg = f"{name} ({unit}) must be a non-negative finite number, got {value!r}"
    if isinstance(value, bool | str) or value is None:
        raise ValueError(msg)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(msg) from None
    if not (math.isfinite(out) and out >= 0):
        raise ValueError(msg)
    return out


@dataclass(frozen=True, kw_only=True)
class Sensors:
    """Measurement noise of a sampled loop, per joint (see :mod:`._sensors`).

    All fields are keyword-only.

    Parameters
    ----------
    q_std, qd_std : float or sequence of float
        Standard deviation of the noise added to the measured ``q[i]`` (rad)
        and ``qd[i]`` (rad/s) at each sample; a scalar for every joint.
        Default 0 (no noise).
    q_correlation_time, qd_correlation_time : float or sequence of float
        Correlation time ``tau_c`` of the noise, s: 0 (default) white,
        positive a first-order Gauss-Markov process with autocorrelation
        ``exp(-|t - t'| / tau_c)``.

    Examples
    --------
    >>> from controlarm.simulation import Sensors
    >>> Sensors(q_std=1e-4, qd_std=[0.01, 0.02, 0.02], qd_correlation_time=0.005).active
    True
    """

    q_std: float | Sequence[float] = 0.0
    qd_std: float | Sequence[float] = 0.0
    q_correlation_time: float | Sequence[float] = 0.0
    qd_correlation_time: float | Sequence[float] = 0.0

    def __post_init__(self) -> None:
        units = {"q_std": "rad", "qd_std": "rad/s"}
        for name in ("q_std", "qd_std", "q_correlation_time", "qd_correlation_time"):
            value = _nonnegative(name, getattr(self, name), units.get(name, "s"))
            object.__setattr__(self, name, value)

    @property
    def active(self) -> bool:
        """Whether any joint has noise."""
        return bool(np.any(np.asarray(self.q_std)) or np.any(np.asarray(self.qd_std)))

    def per_joint(self, n: int) -> dict[str, np.ndarray]:
        """The four settings as vectors of ``n`` entries (a length other than n is an error)."""
        return {
            name: as_per_link(name, getattr(self, name), n, minimum=0)
            for name in ("q_std", "qd_std", "q_correlation_time", "qd_correlation_time")
        }


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Sample-time jitter and computation delay of a sampled loop (see :mod:`._sensors`).

    All fields are keyword-only.

    Parameters
    ----------
    jitter : float
        Scale of the displacement ``j_k`` of each sample instant, s: the
        half-width of a uniform distribution or the standard deviation of a
        Gaussian one. Default 0 (punctual samples).
    distribution : {"uniform", "gaussian"}
        Distribution of ``j_k``, drawn independently per sample (``j_0 = 0``).
    truncation : float
        A Gaussian jitter is truncated at ``truncation * jitter`` (default 3:
        redrawn beyond), so that the instants stay ordered.
    computation_delay : float
        Time from a sample to the application of the torque computed from it,
        s, below one sample: ``0 <= computation_delay < dt``, and
        ``computation_delay + 2 * bound < dt`` (``bound`` the largest
        displacement) so that every torque is applied before the next sample.
        It adds to a controller's one-sample ``delay=True``.

    Examples
    --------
    >>> from controlarm.simulation import Timing
    >>> timing = Timing(jitter=2e-5, distribution="gaussian", computation_delay=3e-4)
    >>> f"{timing.bound:.3g} s"
    '6e-05 s'
    """

    jitter: float = 0.0
    distribution: str = "uniform"
    truncation: float = 3.0
    computation_delay: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "jitter", _scalar("jitter", self.jitter, "s"))
        object.__setattr__(self, "truncation", _scalar("truncation", self.truncation, "stds"))
        delay = _scalar("computation_delay", self.computation_delay, "s")
        object.__setattr__(self, "computation_delay", delay)
        if self.distribution not in JITTER_DISTRIBUTIONS:
            hint = did_you_mean(str(self.distribution), JITTER_DISTRIBUTIONS)
            raise ValueError(
                f"distribution must be one of {JITTER_DISTRIBUTIONS}, got "
                f"{self.distribution!r}{hint}"
            )
        if self.distribution == "gaussian" and self.jitter > 0 and not self.truncation > 0:
            raise ValueError(f"truncation must be positive, got {self.truncation!r}")

    @property
    def bound(self) -> float:
        """The largest displacement of an instant, s."""
        return self.jitter * (self.truncation if self.distribution == "gaussian" else 1.0)

    @property
    def active(self) -> bool:
        """Whether the instants move or the torque is late."""
        return self.jitter > 0 or self.computation_delay > 0

    def check(self, dt: float) -> None:
        """``ValueError`` unless the delay and jitter keep every event of a sample in order."""
        d, b = self.computation_delay, self.bound
        if d >= dt:
            raise ValueError(
                f"computation_delay must be below one sample (dt = {dt} s), got {d!r}; use "
                "the controller's delay=True for a whole sample"
            )
        if d + 2 * b >= dt:
            raise ValueError(
                f"jitter = {self.jitter!r} s ({self.distribution}, largest displacement "
                f"{b:.6g} s) could reorder the samples: computation_delay + 2 * bound = "
                f"{d + 2 * b:.6g} must be below dt = {dt} s"
            )


def check_effects(sample_time: float | None, sensors: Any, timing: Any) -> None:
    """``TypeError`` unless ``sensors`` and ``timing`` are a :class:`Sensors` and a
    :class:`Timing` (or None), ``ValueError`` when either is active without a sample time
    (they are a sampled loop's), or when the timing does not fit the sample time."""
    for name, value, kind in (("sensors", sensors, Sensors), ("timing", timing, Timing)):
        if value is not None and not isinstance(value, kind):
            raise TypeError(
                f"{name} must be a {kind.__name__} or None, got {type(value).__name__}"
            )
    if any(e is not None and e.active for e in (sensors, timing)):
        if sample_time is None:
            raise ValueError(
                "sensors and timing are those of a sampled loop: the problem's sample_time is None"
            )
        if timing is not None:
            timing.check(float(sample_time))


def draw_instants(ts: np.ndarray, timing: Timing | None, rng: np.random.Generator) -> np.ndarray:
    """The actual sample instants ``ts + j`` (``j[0] = 0``), increasing."""
    if timing is None or timing.jitter == 0 or ts.size < 2:
        return ts.copy()
    m, a = ts.size - 1, timing.jitter
    if timing.distribution == "uniform":
        j = rng.uniform(-a, a, m)
    else:
        j = rng.normal(0.0, a, m)
        out = np.abs(j) > timing.bound
        while np.any(out):  # truncated: redrawn beyond the bound
            j[out] = rng.normal(0.0, a, int(out.sum()))
            out = np.abs(j) > timing.bound
    return ts + np.concatenate([[0.0], j])


def _process(
    std: np.ndarray, tau_c: np.ndarray, steps: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Noise of ``std.size`` joints at ``steps.size + 1`` instants ``steps`` apart."""
    e = rng.standard_normal((std.size, steps.size + 1))
    w = std[:, None] * e
    for i in np.flatnonzero(tau_c > 0):
        phi = np.exp(-steps / tau_c[i])
        gain = std[i] * np.sqrt(1.0 - phi**2)
        for k in range(steps.size):  # exact sampling of the Ornstein-Uhlenbeck process
            w[i, k + 1] = phi[k] * w[i, k] + gain[k] * e[i, k + 1]
    return w


def draw_noise(
    sensors: Sensors | None, n: int, instants: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Noise on ``q`` then ``qd`` at the actual instants, shape ``(2 n, instants.size)``."""
    if sensors is None or not sensors.active:
        return np.zeros((2 * n, instants.size))
    s = sensors.per_joint(n)
    steps = np.diff(instants)
    wq = _process(s["q_std"], s["q_correlation_time"], steps, rng)
    wd = _process(s["qd_std"], s["qd_correlation_time"], steps, rng)
    return np.vstack([wq, wd])


@functools.lru_cache(maxsize=32)
def _rk4_substep(arm: SymbolicBlock) -> ca.Function:
    """One classical RK4 step of the arm with ``tau`` held, its index ``j`` carried along
    with the state: ``([x; j], tau, p, h) -> [x(t_j + h); j + 1]``, ``t_j = j h``."""
    nx = arm.nstates
    xj = ca.SX.sym("xj", nx + 1)
    tau = ca.SX.sym("tau", arm.ninputs)
    p = ca.SX.sym("p", arm.nparams)
    h = ca.SX.sym("h")
    xk, j = xj[:nx], xj[nx]
    tj = j * h
    k1 = arm.update(tj, xk, tau, p)
    k2 = arm.update(tj + h / 2, xk + h / 2 * k1, tau, p)
    k3 = arm.update(tj + h / 2, xk + h / 2 * k2, tau, p)
    k4 = arm.update(tj + h, xk + h * k3, tau, p)
    xf = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("held_substep", [xj, tau, p, h], [ca.vertcat(xf, j + 1)])


def _rk4(arm: SymbolicBlock, x: ca.MX, tau: ca.MX, p: ca.MX, span: Any, substeps: int) -> ca.MX:
    """The arm's state after ``span`` with ``tau`` held: ``substeps`` classical RK4 steps.

    One step accumulated over the substeps (a loop in C, not the steps written
    out: the code does not grow with ``substeps``), each the operations the
    written-out steps did, so the same values."""
    steps = _rk4_substep(arm).mapaccum("substeps", substeps, [0], [0])
    out = steps(ca.vertcat(x, 0), tau, p, span / substeps)
    return out[: arm.nstates, -1]


def _held(options: CVODES) -> dict[str, Any]:
    """CVODES options for the arm between two instants. It runs open loop with the torque
    held: not stiff (the feedback gains act at the instants only), and every interval
    is a fresh start; Adams with functional iteration needs no Jacobian and no linear
    solve, and reaches the tolerance in fewer steps than BDF from a restart."""
    return {
        "linear_multistep_method": "adams",
        "nonlinear_solver_iteration": "functional",
        "reltol": options.rtol,
        "abstol": options.atol,
        "max_num_steps": options.max_steps,
        "disable_internal_warnings": True,
        "regularity_check": False,
        "show_eval_warnings": False,
    }


@functools.lru_cache(maxsize=32)
def arm_interval(
    arm: SymbolicBlock, dt: float, options: Method, codegen: bool | None
) -> ca.Function:
    """``interval(x, tau, p) -> xf``: the arm over one sample time with ``tau`` held."""
    if isinstance(options, RK4):
        xm, taum, pm = (ca.MX.sym(k, m) for k, m in _held_sizes(arm))
        xk = _rk4(arm, xm, taum, pm, dt, options.substeps)
        fn = ca.Function(
            function_name(arm.name, f"held_rk4x{options.substeps}"),
            [xm, taum, pm],
            [xk],
            ["x", "tau", "p"],
            ["xf"],
        )
        return compile_function(fn, enabled=codegen)
    x = ca.SX.sym("x", arm.nstates)
    tau = ca.SX.sym("tau", arm.ninputs)
    p = ca.SX.sym("p", arm.nparams)
    t = ca.SX.sym("t")
    ode = compile_function(
        ca.Function(
            function_name(arm.name, "held_ode"),
            [x, ca.vertcat(tau, p), t],
            [arm.update(t, x, tau, p)],
            ["x", "p", "t"],
            ["ode"],
        ),
        with_jacobian=True,
        enabled=codegen,
    )
    xm = ca.MX.sym("x", arm.nstates)
    pm = ca.MX.sym("p", arm.ninputs + arm.nparams)
    tm = ca.MX.sym("t")
    integ = ca.integrator(
        "held",
        "cvodes",
        {"x": xm, "p": pm, "t": tm, "ode": ode(xm, pm, tm)},
        0.0,
        dt,
        _held(options),
    )
    del ode  # the integrator keeps its own reference
    xs = ca.MX.sym("x", arm.nstates)
    ts = ca.MX.sym("tau", arm.ninputs)
    ps = ca.MX.sym("p", arm.nparams)
    xf = integ(x0=xs, p=ca.vertcat(ts, ps))["xf"]
    return ca.Function("held_cvodes", [xs, ts, ps], [xf], ["x", "tau", "p"], ["xf"])


def _held_sizes(arm: SymbolicBlock) -> tuple[tuple[str, int], ...]:
    return (("x", arm.nstates), ("tau", arm.ninputs), ("p", arm.nparams))


def _span_rk4(arm: SymbolicBlock, substeps: int, codegen: bool | None) -> ca.Function:
    x, tau, p = (ca.MX.sym(k, m) for k, m in _held_sizes(arm))
    span = ca.MX.sym("h")
    xk = _rk4(arm, x, tau, p, span, substeps)
    fn = ca.Function(
        function_name(arm.name, f"span_rk4x{substeps}"),
        [x, tau, p, span],
        [xk],
        ["x", "tau", "p", "h"],
        ["xf"],
    )
    return compile_function(fn, enabled=codegen)


@functools.lru_cache(maxsize=32)
def arm_span(arm: SymbolicBlock, options: Method, codegen: bool | None) -> ca.Function:
    """``span(x, tau, p, h) -> xf``: the arm over a duration ``h`` with ``tau`` held."""
    if isinstance(options, RK4):
        return _span_rk4(arm, options.substeps, codegen)
    x = ca.SX.sym("x", arm.nstates)
    tau = ca.SX.sym("tau", arm.ninputs)
    p = ca.SX.sym("p", arm.nparams)
    h, s = ca.SX.sym("h"), ca.SX.sym("s")
    ode = compile_function(
        ca.Function(
            function_name(arm.name, "span_ode"),
            [x, ca.vertcat(tau, p, h), s],
            [h * arm.update(s * h, x, tau, p)],
            ["x", "p", "t"],
            ["ode"],
        ),
        with_jacobian=True,
        enabled=codegen,
    )
    xm = ca.MX.sym("x", arm.nstates)
    pm = ca.MX.sym("p", arm.ninputs + arm.nparams + 1)
    sm = ca.MX.sym("s")
    integ = ca.integrator(
        "span",
        "cvodes",
        {"x": xm, "p": pm, "t": sm, "ode": ode(xm, pm, sm)},
        0.0,
        1.0,
        _held(options),
    )
    del ode
    xs = ca.MX.sym("x", arm.nstates)
    ts = ca.MX.sym("tau", arm.ninputs)
    ps = ca.MX.sym("p", arm.nparams)
    hs = ca.MX.sym("h")
    xf = integ(x0=xs, p=ca.vertcat(ts, ps, hs))["xf"]
    return ca.Function("span_cvodes", [xs, ts, ps, hs], [xf], ["x", "tau", "p", "h"], ["xf"])


@functools.lru_cache(maxsize=32)
def effect_functions(
    arm: SymbolicBlock,
    ctrl: SymbolicBlock,
    external: tuple[str, ...],
    delayed: bool,
    options: Method,
    codegen: bool | None,
) -> tuple[ca.Function, ca.Function]:
    """``sample(x, r, w, h, pa, pc) -> (x_next, y)`` and ``outputs(x, r, w, pa, pc) -> y``.

    ``x`` is the arm's state, the controller's, then (``delayed``) the torque
    applied at the instant; ``w`` the noise on ``q`` then ``qd``; ``h`` the
    durations ``(d, s_{k+1} - s_k - d)`` (``delayed``) or ``(s_{k+1} - s_k,)``;
    ``y`` the true ``q``, ``qd``, the torque computed, then the measured ``q``,
    ``qd``.
    """
    span = arm_span(arm, options, codegen)
    nxa, nxc, n = arm.nstates, ctrl.nstates, arm.ninputs
    x = ca.MX.sym("x", nxa + nxc + (n if delayed else 0))
    r = ca.MX.sym("r", len(external))
    w = ca.MX.sym("w", 2 * n)
    h = ca.MX.sym("h", 2 if delayed else 1)
    pa = ca.MX.sym("pa", arm.nparams)
    pc = ca.MX.sym("pc", ctrl.nparams)
    xa, xc = x[:nxa], x[nxa : nxa + nxc]
    ya = arm.out(0, xa, ca.MX.zeros(n), pa)
    true = {s: ya[i] for i, s in enumerate(arm.outputs)}
    sig = dict(true)
    for i in range(n):
        sig[f"q[{i}]"] = true[f"q[{i}]"] + w[i]
        sig[f"qd[{i}]"] = true[f"qd[{i}]"] + w[n + i]
    sig |= {s: r[i] for i, s in enumerate(external)}
    uc = ca.vertcat(*[sig[s] for s in ctrl.inputs])
    tau_all = ctrl.out(0, xc, uc, pc)
    tau = ca.vertcat(*[tau_all[ctrl.outputs.index(s)] for s in arm.inputs])
    xc_next = ctrl.update(0, xc, uc, pc)
    qs = [f"q[{i}]" for i in range(n)]
    qds = [f"qd[{i}]" for i in range(n)]
    y = ca.vertcat(*[true[s] for s in qs + qds], tau, *[sig[s] for s in qs + qds])
    if delayed:
        held = x[nxa + nxc :]
        xa_next = span(span(xa, held, pa, h[0]), tau, pa, h[1])
        x_next = ca.vertcat(xa_next, xc_next, tau)
    else:
        x_next = ca.vertcat(span(xa, tau, pa, h[0]), xc_next)
    sample = ca.Function("sample_effects", [x, r, w, h, pa, pc], [x_next, y])
    outputs = ca.Function("outputs_effects", [x, r, w, pa, pc], [y])
    return sample, outputs


@functools.lru_cache(maxsize=32)
def _mapped(sample: ca.Function, K: int) -> ca.Function:
    return sample.mapaccum("run_effects", K, 1, {})


def effects_run(loop: Any, options: Method, codegen: bool | None) -> Any:
    """``run(x0, R, pa, pc, ts, rng) -> (X, Y, instants, M)`` for ``loop``'s sensors and timing.

    ``ts`` the nominal instants, ``R`` the references there; ``X``, ``Y`` the
    loop's states and outputs at the actual ``instants``, ``M`` the measured
    ``q``, ``qd`` the controller read.
    """
    timing = loop.timing
    delayed = timing is not None and timing.computation_delay > 0
    d = timing.computation_delay if delayed else 0.0
    sample, outputs = effect_functions(
        loop.arm_block, loop.ctrl_block, tuple(loop.external), delayed, options, codegen
    )
    n, nx = loop.n_links, loop.nstates

    def run(x0, R, pa, pc, ts, rng):
        K = ts.size - 1
        instants = draw_instants(ts, timing, rng)
        W = draw_noise(loop.sensors, n, instants, rng)
        steps = np.diff(instants)
        H = np.vstack([np.full(K, d), steps - d]) if delayed else steps[None]
        xi0 = np.concatenate([x0, np.zeros(n)]) if delayed else np.asarray(x0, float)
        X = np.empty((xi0.size, K + 1))
        Y = np.empty((5 * n, K + 1))
        X[:, 0] = xi0
        if K:
            Xs, Ys = _mapped(sample, K)(xi0, R[:, :K], W[:, :K], H, pa, pc)
            X[:, 1:] = np.asarray(Xs)
            Y[:, :K] = np.asarray(Ys)
        Y[:, K] = np.asarray(outputs(X[:, K], R[:, K], W[:, K], pa, pc)).ravel()
        return X[:nx], Y[: 3 * n], instants, Y[3 * n :]

    return run
