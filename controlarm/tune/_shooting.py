"""What the tuning NLP integrates: the shooting of the closed loop, continuous or sampled.

Continuous: one fixed RK4 step of the compiled loop (``solver.dt``), mapped
over the window with ``mapaccum``. Non-finite states are clamped so an
unstable iterate gives a large objective, not NaN.

At a sample time (``problem.sample_time`` set) the loop is a sampled-data
loop and the shooting follows it: the controller's law (smoothed, as in
continuous time) is evaluated once per sample and its torque held, the arm
integrated between samples by ``m = ceil(sample_time / dt)`` RK4 steps of
``sample_time / m`` (``solver.dt`` itself when it divides the sample time,
otherwise the largest step below it that does; one step of the sample time
when that is shorter than ``solver.dt``), mapped over the samples with
``mapaccum``. The outputs, the objective and the constraints are taken at
the sample instants, and the equilibrium is the fixed point of the
per-sample map ``x_{k+1} = F(x_k)``: Newton on a residual with exactly
F's fixed points as roots (the arm at rest under the held torque, the
controller's state unchanged by its update), cheaper to differentiate than
``F(x) - x`` (see :func:`sampled_shooting`). A sampled loop can also lose stability
at the sample rate (the velocity loops once ``kd dt / M`` nears 2), and
outside its stable region a response rings, bounded by the torque limit,
with no derivative that leads back: two smooth rows keep every spectral
radius of the per-sample map's Jacobian at rest below about 1 (see
:func:`stability_row`), and the objective is NaN where they are violated,
so that IPOPT's line search cuts a step back instead of leaving the region.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock, compile_system
from ..simulation import RK4, SampledLoop
from ..simulation._hybrid import controller_at_instant, loop_symbols, plant_torque
from ..simulation._integrators import rk4_step
from ._equilibrium import _residual, map_substeps

__all__ = ["Shooting", "continuous_shooting", "sampled_shooting", "stability_row"]

_CLAMP = 1e3
_SQUARINGS = 20  # the sampled stability guard: ||J^(2^20)|| ...
_FAST_SQUARINGS = 14  # ... and ||((J - I/2) / (3/2))^(2^14)|| ...
_GROWTH = 10.0  # ... at most this (transient growth of a stable loop)
_FAST_DECAY = 5.0  # the fast modes decay by e^-5 within the window, at least


def _clamped(xn):
    return ca.fmin(ca.fmax(ca.if_else(xn == xn, xn, _CLAMP), -_CLAMP), _CLAMP)


@dataclass(frozen=True, eq=False)
class Shooting:
    """What the NLP integrates, continuous or sampled, behind one face.

    ``step(x, t, p, u) -> (x_next, y)`` advances by ``h`` seconds (``solver.dt``, or one
    sample); ``residual(x, u, p) -> (r, dr/dx)`` has the loop's rest points as its roots
    (``f(x)``, or for a sampled loop the fixed points of its per-sample map: the arm's
    state derivative under the held torque, then the controller's state change per
    sample over the sample time; rates, as ``f``), ``rate(x, u, p)``
    is ``r`` alone; ``p`` is the loop's parameter vector, laid out by ``slices`` and
    filled by ``vector``; ``split``: the step calls the loop's right-hand side (a large
    loop, :data:`_SPLIT_INSTRUCTIONS`) instead of inlining it.
    """

    loop: Any
    h: float
    step: ca.Function
    residual: ca.Function
    rate: Any
    nstates: int
    outputs: tuple[str, ...]
    slices: dict[str, slice]
    vector: Any
    rest_jacobian: ca.Function | None = None
    split: bool = False


def continuous_shooting(loop: Any, dt: float, *, arm_derivatives: bool = False) -> Shooting:
    """The continuous loop's shooting: one RK4 step of ``dt`` per step.

    A large loop (an arm of many joints: :data:`_SPLIT_INSTRUCTIONS`) is stepped by a
    step whose four stages call one function of the loop's right-hand side, with the
    arm's parameters not differentiated (the NLP's decision variables are the gains,
    the arms are its parameters), instead of the four stages inlined: its derivatives
    are then those of one evaluation of the loop, not four (the built-in 6-joint arm's
    PD NLP: 16.4 -> 5.7 MB of C), and the same numbers up to rounding.
    ``arm_derivatives=True`` keeps the arm's parameters differentiable (the worst-case
    search climbs over them).
    """
    block = compile_system(loop)
    split = not arm_derivatives and _is_large(block)
    if not split:
        step, residual = _step_function(block, dt), _residual(block)

        def rate(x, u, p):
            return block.update(0.0, x, u, p)
    else:
        arm = _arm_rows(block)
        step, residual = _split_step_function(block, dt, arm), _split_residual(block, arm)

        def rate(x, u, p):
            return residual(x, u, p)[0]

    return Shooting(
        block,
        dt,
        step,
        residual,
        rate,
        block.nstates,
        tuple(block.outputs),
        block.param_slices(),
        block.param_vector,
        split=split,
    )


def sampled_shooting(loop: SampledLoop, dt: float, *, arm_derivatives: bool = False) -> Shooting:
    """The sampled loop's shooting: one sample per step, ``map_substeps`` RK4 steps.

    A large arm (:data:`_SPLIT_INSTRUCTIONS`) is integrated by RK4 substeps that call
    one function of its right-hand side, its parameters not differentiated, and the
    residual's and the rest's Jacobians are held constant in the NLP's derivatives
    (as :func:`continuous_shooting` does; a 6-joint arm's PD NLP at 2 ms: 34.4 MB of C
    inlined); the same values. ``arm_derivatives=True`` keeps the inlined form.
    """
    Ts = loop.dt
    split = _is_large(loop.arm_block) and not arm_derivatives
    m = map_substeps(Ts, dt)
    if split:
        F, update = _split_sample(loop, m)
    else:
        F = loop.sample_function(RK4(m), codegen=False)
    na, nc = loop.arm_block.nparams, loop.ctrl_block.nparams
    sym: Any = ca.MX.sym if split else ca.SX.sym
    x = sym("x", loop.nstates)
    t = sym("t")
    p = sym("p", na + nc)
    r = sym("u", loop.ninputs)
    xn, y = F(x, r, p[:na], p[na:])
    nxa = loop.arm_block.nstates
    taus = [loop.output_labels.index(s) for s in loop.arm_block.inputs]
    # the controller's next state and torque: without the arm's integration where F is
    # a call (whose derivative would be the whole sample's)
    if split:
        xc_next, tau = update(x, r, p[:na], p[na:])
    else:
        xc_next, tau = xn[nxa:], ca.vertcat(*[y[i] for i in taus])
    tau = plant_torque(tau, r, len(loop.external))  # the arm's: with the disturbance d
    step = ca.Function(
        "sample_shoot", [x, t, p, r], [_clamped(xn), y], ["x", "t", "p", "u"], ["xn", "y"]
    )
    # The fixed points of F, as the roots of a residual without the arm's integration:
    # F(x) = x exactly when the arm is at rest under the torque held from x (its state
    # derivative is zero) and the controller's update leaves its state unchanged. Newton
    # on this residual reaches F's fixed point with the derivatives of one evaluation of
    # the arm, not of the sample's RK4 steps (dF/dx unrolled in the graph makes the C
    # several times larger and far slower to build); the exact check uses F itself.
    arm_rate = _split_arm_rhs(loop.arm_block) if split else loop.arm_block.update
    at_rest = arm_rate(0.0, x[:nxa], tau, p[:na])
    g = ca.vertcat(at_rest, (xc_next - x[nxa:]) / Ts)
    jac = ca.jacobian(g, x)
    if split:  # never differentiated: Newton's derivative at the root needs none
        jac = _constant(ca.Function("fixed_point_jacobian", [x, r, p], [jac]))(x, r, p)
    residual = ca.Function("fixed_point_residual", [x, r, p], [g, jac])
    slices = dict(loop.arm_block.param_slices())
    slices |= {
        k: slice(na + sl.start, na + sl.stop) for k, sl in loop.ctrl_block.param_slices().items()
    }

    def vector(params):
        return np.concatenate(loop.param_vectors(params))

    def rate(x, u, p):
        return residual(x, u, p)[0]

    return Shooting(
        loop,
        Ts,
        step,
        residual,
        rate,
        loop.nstates,
        tuple(loop.output_labels),
        slices,
        vector,
        _rest_jacobian(loop, x, r, p, xc_next, tau, split),
        split,
    )


def _rest_jacobian(loop: SampledLoop, x, r, p, xc_next, tau, split: bool = False) -> ca.Function:
    """``(x, r, p) -> dF/dx`` of the per-sample map at a rest point, from the arm's
    linearisation (no derivative of the sample's integration).

    At rest the arm's state is constant over the sample, so the sample's effect on a
    perturbation is the zero-order-hold discretisation of the linearised arm
    ``A = df/dx_arm``, ``B = df/dtau``: ``Phi = exp(A dt)``, ``Gamma = int_0^dt exp(A s) ds B``
    (Taylor to 4th order, which is what one RK4 step of the linear arm gives; the
    arm's ``|A dt|`` is a few 1e-2 at rest: errors near 1e-9), with the torque and
    the controller's update differentiated exactly. ``split``: ``A`` and ``B`` held
    constant in the derivatives (the gains move the rest point little; the arm's
    second derivatives are most of a large arm's NLP).
    """
    arm = loop.arm_block
    Ts, nxa, na = loop.dt, arm.nstates, arm.nparams
    xa = ca.SX.sym("xa", nxa)
    ts = ca.SX.sym("tau", arm.ninputs)
    pa = ca.SX.sym("pa", na)
    f = arm.update(0.0, xa, ts, pa)
    lin = ca.Function("arm_linear", [xa, ts, pa], [ca.jacobian(f, xa), ca.jacobian(f, ts)])
    A, B = (_constant(lin) if split else lin)(x[:nxa], tau, p[:na])
    Ah = A * Ts
    eye = ca.DM.eye(nxa)
    term, phi, series = eye, eye, eye
    for k in range(1, 5):  # Phi = sum (A dt)^k / k!,  Gamma = dt sum (A dt)^k / (k+1)! B
        term = ca.mtimes(term, Ah) / k
        phi = phi + term
        if k < 4:
            series = series + term / (k + 1)
    gamma = Ts * ca.mtimes(series, B)
    K = ca.jacobian(tau, x)  # the held torque's dependence on the state at the instant
    top = ca.horzcat(phi, ca.DM.zeros(nxa, x.numel() - nxa)) + ca.mtimes(gamma, K)
    J = ca.vertcat(top, ca.jacobian(xc_next, x))
    return ca.Function("rest_jacobian", [x, r, p], [J])


def _constant(fn: ca.Function) -> ca.Function:
    """``fn`` with no derivatives: every input and output not differentiable."""
    args: list[Any] = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs: Any = fn(*args)
    return ca.Function(
        f"{fn.name()}_held",
        args,
        list(outs) if fn.n_out() > 1 else [outs],
        {"is_diff_in": [False] * fn.n_in(), "is_diff_out": [False] * fn.n_out()},
    )


@functools.lru_cache(maxsize=8)
def _split_arm_rhs(arm: SymbolicBlock) -> ca.Function:
    """``(t, x, tau, pa) -> xdot`` of the arm, differentiable in ``x`` and ``tau`` only
    (through its Jacobian with :data:`_JACOBIAN_PRODUCTS`)."""
    x = ca.SX.sym("x", arm.nstates)
    tau = ca.SX.sym("tau", arm.ninputs)
    pa = ca.SX.sym("pa", arm.nparams)
    t = ca.SX.sym("t")
    return ca.Function(
        "arm_rhs",
        [t, x, tau, pa],
        [arm.update(t, x, tau, pa)],
        {"is_diff_in": [False, True, True, False]}
        | ({"jac_penalty": 0} if _JACOBIAN_PRODUCTS else {}),
    )


def _split_sample(loop: SampledLoop, substeps: int) -> tuple[ca.Function, ca.Function]:
    """One sample of the loop, ``(x, r, pa, pc) -> (x_next, y)`` as
    :meth:`~controlarm.SampledLoop.sample_function` with ``RK4(substeps)``: the
    controller at the instant, then ``substeps`` RK4 steps of the arm with the torque
    held, each stage a call of :func:`_split_arm_rhs`; and ``(x, r, pa, pc) ->
    (xc_next, tau)``, the controller's update and torque alone (a disturbance ``d`` in
    ``r`` is added to the torque the arm is integrated with, not to this one)."""
    arm, ctrl, external = loop.arm_block, loop.ctrl_block, tuple(loop.external)
    rhs = _split_arm_rhs(arm)
    x, r, pa, pc = loop_symbols(arm, ctrl, external, loop.disturbance)
    tau, xc_next, y = controller_at_instant(arm, ctrl, external, x, r, pa, pc)
    held = plant_torque(tau, r, len(external))
    xa = x[: arm.nstates]
    h = loop.dt / substeps
    for _ in range(substeps):
        xa = _rk4(lambda t, z: rhs(t, z, held, pa), 0.0, xa, h)
    return (
        ca.Function("sample", [x, r, pa, pc], [ca.vertcat(xa, xc_next), y]),
        ca.Function("controller_update", [x, r, pa, pc], [xc_next, tau]),
    )


def stability_row(J, sample_time: float, squarings: int = _SQUARINGS):
    """``<= 0`` when ``||J^k||_F <= C`` (``k = 2^squarings`` samples, ``C = 10``), in 1/s.

    A smooth guard against the per-sample map's instability, which the exact
    check rejects but a response bounded by the torque limit hides from the
    envelopes (without it IPOPT can end at an unstable point). ``log ||J^k|| / k``
    tends to ``log max |lambda|``; it is computed by repeated squaring, normalised
    at each step so that nothing overflows: the row is ``(log ||J^k|| - log C) / (k dt)``,
    the growth rate of the slowest mode less an allowance ``log C / k`` per sample
    for transient growth (2e-6 with ``k = 2^20``: ``|lambda|`` above 1 + 2e-6
    violates it; a smaller ``k`` leaves an allowance that IPOPT uses).
    """
    norm0 = ca.sqrt(ca.sumsqr(J) + 1e-300)
    log_norm, Q = ca.log(norm0), J / norm0
    for _ in range(squarings):
        Q = ca.mtimes(Q, Q)
        nq = ca.sqrt(ca.sumsqr(Q) + 1e-300)
        log_norm, Q = 2 * log_norm + ca.log(nq), Q / nq
    k = 2**squarings
    return (log_norm - math.log(_GROWTH)) / (k * sample_time)


@functools.lru_cache(maxsize=8)
def _step_function(block: SymbolicBlock, dt: float) -> ca.Function:
    step = rk4_step(block)
    x = ca.SX.sym("x", block.nstates)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", block.nparams)
    u = ca.SX.sym("u", block.ninputs)
    xn = _clamped(step(x, u, u, t, dt, p))
    y = block.out(t, x, u, p)
    return ca.Function("rk4_shoot", [x, t, p, u], [xn, y], ["x", "t", "p", "u"], ["xn", "y"])


_SPLIT_INSTRUCTIONS = 1500
"""A loop whose right-hand side takes more SX instructions than this is stepped by
:func:`_split_step_function` (the paper's arm's loops take 391 (PD) to 743 (fuzzy PD),
the built-in 6-joint arm's 1956 to 2653): the paper's arm keeps the inlined step."""


_JACOBIAN_PRODUCTS = True
"""On the split path, the loop's right-hand side is differentiated as products with its
Jacobian (CasADi's ``jac_penalty`` 0), and Newton's Jacobian is the same function's: the
NLP's C then holds the right-hand side's derivatives once, as one Jacobian, instead of a
forward sweep of as many directions as the NLP has variables, its reverse sweep, and a
second Jacobian for Newton (the built-in 7-joint arm's PID NLP: 3.80 -> 1.90 MB of code).
The same derivatives up to rounding; False gives the former form (tests compare)."""


def _is_large(block: SymbolicBlock) -> bool:
    return block.update.n_instructions() > _SPLIT_INSTRUCTIONS


def _arm_rows(block: SymbolicBlock) -> np.ndarray:
    """The indices of the arm's parameters (``"arm."``) in the loop's parameter vector."""
    rows = [
        i
        for key, sl in block.param_slices().items()
        if key.split(".", 1)[0] == "arm"
        for i in range(sl.start, sl.stop)
    ]
    return np.array(sorted(rows), dtype=int)


def _split_symbols(block: SymbolicBlock, arm: np.ndarray):
    """``(pa, pc, p)``: symbols of the arm's and the other parameters, and the loop's
    parameter vector assembled from them."""
    rest = np.setdiff1d(np.arange(block.nparams), arm)
    pa, pc = ca.SX.sym("pa", arm.size), ca.SX.sym("pc", rest.size)
    entries: list[Any] = [None] * block.nparams
    for j, i in enumerate(arm):
        entries[i] = pa[j]
    for j, i in enumerate(rest):
        entries[i] = pc[j]
    return pa, pc, ca.vertcat(*entries), rest


@functools.lru_cache(maxsize=8)
def _split_rhs(block: SymbolicBlock, arm_key: tuple[int, ...]) -> ca.Function:
    """``(t, x, u, pa, pc) -> xdot``, differentiable in ``x`` and ``pc`` only."""
    arm = np.array(arm_key, dtype=int)
    pa, pc, p, _ = _split_symbols(block, arm)
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    t = ca.SX.sym("t")
    f = block.update(t, x, u, p)
    opts: dict[str, Any] = {"is_diff_in": [False, True, False, False, True]}
    if _JACOBIAN_PRODUCTS:  # derivatives as products with its Jacobian: see above
        opts["jac_penalty"] = 0
    return ca.Function("loop_rhs", [t, x, u, pa, pc], [f], opts)


def _split_step_function(block: SymbolicBlock, dt: float, arm: np.ndarray) -> ca.Function:
    """One RK4 step, its four stages calls of :func:`_split_rhs` (the arm's parameters
    not differentiated): ``(x, t, p, u) -> (x_next, y)`` as :func:`_step_function`."""
    rhs = _split_rhs(block, tuple(int(i) for i in arm))
    rest = np.setdiff1d(np.arange(block.nparams), arm)
    x = ca.MX.sym("x", block.nstates)
    t = ca.MX.sym("t")
    p = ca.MX.sym("p", block.nparams)
    u = ca.MX.sym("u", block.ninputs)
    pa, pc = p[arm.tolist()], p[rest.tolist()]
    xn = _clamped(_rk4(lambda tt, z: rhs(tt, z, u, pa, pc), t, x, dt))
    y = block.out(t, x, u, p)
    return ca.Function("rk4_shoot", [x, t, p, u], [xn, y], ["x", "t", "p", "u"], ["xn", "y"])


def _split_residual(block: SymbolicBlock, arm: np.ndarray) -> ca.Function:
    """``(x, u, p) -> (f, df/dx)`` as :func:`~._equilibrium._residual`, the arm's
    parameters not differentiated, nor the Jacobian ``df/dx``.

    The NLP's Newton steps ``x - J^-1 f(x)`` are then differentiated as if ``J`` were
    a constant: at the root this is the implicit function's derivative
    ``-J^-1 df/dgains`` exactly, away from it off by a term in ``f`` (the steps start
    within the terminal tolerance of rest); the second derivatives of the arm that
    the exact form needs were 5.7 of a 6-joint PD NLP's 11.5 MB of C. ``f`` is the
    step's own right-hand side (:func:`_split_rhs`), whose derivatives the NLP's C
    then holds once.
    """
    key = tuple(int(i) for i in arm)
    rhs = _split_rhs(block, key)
    jac = _split_jacobian(block, key)
    rest = np.setdiff1d(np.arange(block.nparams), arm)
    X = ca.MX.sym("x", block.nstates)
    U = ca.MX.sym("u", block.ninputs)
    P = ca.MX.sym("p", block.nparams)
    pa, pc = P[arm.tolist()], P[rest.tolist()]
    r = rhs(0.0, X, U, pa, pc)
    J = jac(X, U, pa, pc)
    return ca.Function("equilibrium_residual", [X, U, P], [r, J])


@functools.lru_cache(maxsize=8)
def _split_jacobian(block: SymbolicBlock, arm_key: tuple[int, ...]) -> ca.Function:
    """``(x, u, pa, pc) -> df/dx`` at ``t = 0``, never differentiated (with
    :data:`_JACOBIAN_PRODUCTS`, a call of :func:`_split_rhs`'s own Jacobian)."""
    if _JACOBIAN_PRODUCTS:
        return _shared_jacobian(_split_rhs(block, arm_key))
    arm = np.array(arm_key, dtype=int)
    pa, pc, p, _ = _split_symbols(block, arm)
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    f = block.update(0.0, x, u, p)
    return ca.Function(
        "loop_jacobian",
        [x, u, pa, pc],
        [ca.jacobian(f, x)],
        {"is_diff_in": [False] * 4, "is_diff_out": [False]},
    )


def _shared_jacobian(rhs: ca.Function) -> ca.Function:
    """``(x, u, pa, pc) -> df/dx`` at ``t = 0`` from ``rhs``'s Jacobian function (the one
    its derivatives call), never differentiated."""
    jac = rhs.jacobian()
    args = [ca.MX.sym(rhs.name_in(i), rhs.sparsity_in(i)) for i in range(1, rhs.n_in())]
    out = jac(0.0, *args, ca.MX.zeros(rhs.sparsity_out(0)))
    J = out[jac.index_out(f"jac_{rhs.name_out(0)}_{rhs.name_in(1)}")]
    return ca.Function(
        "loop_jacobian",
        args,
        [J],
        {"is_diff_in": [False] * len(args), "is_diff_out": [False]},
    )


def _rk4(f: Any, t: Any, x: Any, h: float) -> Any:
    """One classical RK4 step of ``xdot = f(t, x)`` from ``(t, x)`` over ``h``, the
    operations of :func:`~controlarm.simulation._integrators.rk4_step`."""
    k1 = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
