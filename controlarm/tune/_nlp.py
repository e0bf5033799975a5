"""The tuning NLP: single shooting through a fixed-step RK4 of the compiled loop.

Why this discretisation (the figures are in the design notes): CVODES single
shooting with forward sensitivities converges to the same gains but runs on
the CasADi virtual machine (its sensitivity equations need derivatives that
generated code does not carry), several times slower; RK4 with a 1 ms step
through ``mapaccum`` keeps the expression graph the size of one step and
compiles to C once (then cached). A 1 ms step keeps RK4 stable up to
``kd / lambda_min(M)`` about 2700 1/s, beyond the default gain bounds.
Non-finite states are clamped so an unstable iterate gives a large
objective, not NaN.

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
``F(x) - x`` (see :func:`_sampled`). A sampled loop can also lose stability
at the sample rate (the velocity loops once ``kd dt / M`` nears 2), and
outside its stable region a response rings, bounded by the torque limit,
with no derivative that leads back: two smooth rows keep every spectral
radius of the per-sample map's Jacobian at rest below about 1 (see
:func:`_stability_row`), and the objective is NaN where they are violated,
so that IPOPT's line search cuts a step back instead of leaving the region.

Envelope constraints are pointwise on a coarser grid (``constraint_dt``);
the settling bound enters as a 0/1 parameter per grid point and the
constraint margin as a parameter too, so tightening the one or widening the
other does not rebuild the problem.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._closed_loop import closed_loop
from ..blocks import SymbolicBlock, compile_system
from ..blocks._codegen import (
    SOURCE_LIMIT,
    CodegenWarning,
    compile_function,
    compile_keyed,
    compiled_or_none,
    find_compiler,
    generated_source,
)
from ..simulation import RK4, SampledLoop
from ..simulation._integrators import rk4_step
from ._equilibrium import _residual, map_substeps, newton
from ._gains import GainCoding
from ._problem import TuningProblem
from ._verify import scenario_inputs

__all__ = ["ShootingNLP", "build_nlp", "compiled_evaluator", "ipopt_solver"]

_CLAMP = 1e3
_NEWTON_STEPS = 4  # from the end of the window (within terminal_tol of rest): quadratic
_SQUARINGS = 20  # the sampled stability guard: ||J^(2^20)|| ...
_FAST_SQUARINGS = 14  # ... and ||((J - I/2) / (3/2))^(2^14)|| ...
_GROWTH = 10.0  # ... at most this (transient growth of a stable loop)
_FAST_DECAY = 5.0  # the fast modes decay by e^-5 within the window, at least


@dataclass(frozen=True, eq=False)
class ShootingNLP:
    """The NLP of a tuning problem, ready for IPOPT.

    Attributes
    ----------
    nlp : dict
        ``x`` (log gains, then an epigraph variable for ``robust="worst"``),
        ``p`` (the 0/1 settling activations per scenario and grid point),
        ``f``, ``g`` (all constraints ``<= 0``).
    evaluate : casadi.Function
        ``(x, p) -> (f, g)``, for the global first stage.
    constraint_names : list of str
        What each row of ``g`` means, e.g. ``"undershoot Link 1"``.
    grid : ndarray
        Constraint times, s.
    coding : GainCoding
        How the first variables of ``x`` map to the gains.
    lbx, ubx : ndarray
    block : SymbolicBlock or SampledLoop
        The compiled (smoothed) closed loop, or the (smoothed) sampled-data
        loop when the problem has a sample time.
    step : float
        Time between the shooting's outputs, s: ``solver.dt``, or the sample
        time.
    """

    nlp: dict
    evaluate: ca.Function
    constraint_names: list[str]
    grid: np.ndarray
    coding: GainCoding
    lbx: np.ndarray
    ubx: np.ndarray
    block: SymbolicBlock | SampledLoop
    lbg: np.ndarray
    merit_rows: np.ndarray
    eq_slices: tuple[slice, ...]
    final: ca.Function
    eq_residual: ca.Function
    step: float = 0.0

    @property
    def n_gain(self) -> int:
        """Number of gain variables."""
        return self.coding.size

    def parameter(
        self, settling_time: float | None, n_scenarios: int, margin: float
    ) -> np.ndarray:
        """The NLP's parameter vector: where a common settling bound is active
        (a 0/1 per constraint time and scenario) and the constraint margin."""
        active = (
            np.zeros(self.grid.size)
            if settling_time is None
            else (self.grid >= settling_time).astype(float)
        )
        return np.r_[np.tile(active, n_scenarios), margin]

    def with_equilibria(self, x: np.ndarray) -> np.ndarray:
        """``x`` with its equilibrium variables set where the smoothed loop comes to rest
        for its gains (Newton from the state at the end of the window), so that IPOPT
        starts on the equilibrium constraints."""
        x = np.array(x, float)
        if not self.eq_slices:
            return x
        xg = x[: self.eq_slices[0].start]
        guess = np.array(self.final(xg)).ravel(order="F")

        def F(z, u, p):
            return self.eq_residual(xg, z)

        root = newton(F, guess, None, None)
        z = guess if root is None else root
        x[self.eq_slices[0].start : self.eq_slices[-1].stop] = z
        return x


def _clamped(xn):
    return ca.fmin(ca.fmax(ca.if_else(xn == xn, xn, _CLAMP), -_CLAMP), _CLAMP)


@dataclass(frozen=True, eq=False)
class _Shooting:
    """What the NLP integrates, continuous or sampled, behind one face.

    ``step(x, t, p, u) -> (x_next, y)`` advances by ``h`` seconds (``solver.dt``, or one
    sample); ``residual(x, u, p) -> (r, dr/dx)`` has the loop's rest points as its roots
    (``f(x)``, or for a sampled loop the fixed points of its per-sample map: the arm's
    state derivative under the held torque, then the controller's state change per
    sample over the sample time; rates, as ``f``), ``rate(x, u, p)``
    is ``r`` alone; ``p`` is the loop's parameter vector, laid out by ``slices`` and
    filled by ``vector``.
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


def _continuous(loop: Any, dt: float) -> _Shooting:
    block = compile_system(loop)
    return _Shooting(
        block,
        dt,
        _step_function(block, dt),
        _residual(block),
        lambda x, u, p: block.rhs(0.0, x, u, p),
        block.nstates,
        tuple(block.outputs),
        block.param_slices(),
        block.param_vector,
    )


def _sampled(loop: SampledLoop, dt: float) -> _Shooting:
    """The sampled loop's shooting: one sample per step, ``map_substeps`` RK4 steps."""
    Ts = loop.dt
    F = loop.sample_function(RK4(map_substeps(Ts, dt)), codegen=False)
    na, nc = loop.arm_block.nparams, loop.ctrl_block.nparams
    x = ca.SX.sym("x", loop.nstates)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", na + nc)
    r = ca.SX.sym("u", loop.ninputs)
    xn, y = F(x, r, p[:na], p[na:])
    step = ca.Function(
        "sample_shoot", [x, t, p, r], [_clamped(xn), y], ["x", "t", "p", "u"], ["xn", "y"]
    )
    # The fixed points of F, as the roots of a residual without the arm's integration:
    # F(x) = x exactly when the arm is at rest under the torque held from x (its state
    # derivative is zero) and the controller's update leaves its state unchanged. Newton
    # on this residual reaches F's fixed point with the derivatives of one evaluation of
    # the arm, not of the sample's RK4 steps (dF/dx unrolled in the graph makes the C
    # several times larger and far slower to build); the exact check uses F itself.
    nxa = loop.arm_block.nstates
    taus = [loop.output_labels.index(s) for s in loop.arm_block.inputs]
    tau = ca.vertcat(*[y[i] for i in taus])
    at_rest = loop.arm_block.rhs(0.0, x[:nxa], tau, p[:na])
    g = ca.vertcat(at_rest, (xn[nxa:] - x[nxa:]) / Ts)
    residual = ca.Function("fixed_point_residual", [x, r, p], [g, ca.jacobian(g, x)])
    slices = dict(loop.arm_block.param_slices())
    slices |= {
        k: slice(na + sl.start, na + sl.stop) for k, sl in loop.ctrl_block.param_slices().items()
    }

    def vector(params):
        return np.concatenate(loop.param_vectors(params))

    def rate(x, u, p):
        return residual(x, u, p)[0]

    return _Shooting(
        loop,
        Ts,
        step,
        residual,
        rate,
        loop.nstates,
        tuple(loop.output_labels),
        slices,
        vector,
        _rest_jacobian(loop, x, r, p, xn, tau),
    )


def _rest_jacobian(loop: SampledLoop, x, r, p, xn, tau) -> ca.Function:
    """``(x, r, p) -> dF/dx`` of the per-sample map at a rest point, from the arm's
    linearisation (no derivative of the sample's integration).

    At rest the arm's state is constant over the sample, so the sample's effect on a
    perturbation is the zero-order-hold discretisation of the linearised arm
    ``A = df/dx_arm``, ``B = df/dtau``: ``Phi = exp(A dt)``, ``Gamma = int_0^dt exp(A s) ds B``
    (Taylor to 4th order, which is what one RK4 step of the linear arm gives; the
    arm's ``|A dt|`` is a few 1e-2 at rest: errors near 1e-9), with the torque and
    the controller's update differentiated exactly.
    """
    arm = loop.arm_block
    Ts, nxa, na = loop.dt, arm.nstates, arm.nparams
    xa = ca.SX.sym("xa", nxa)
    ts = ca.SX.sym("tau", arm.ninputs)
    f = arm.rhs(0.0, xa, ts, p[:na])
    lin = ca.Function("arm_linear", [xa, ts, p], [ca.jacobian(f, xa), ca.jacobian(f, ts)])
    A, B = lin(x[:nxa], tau, p)
    Ah = A * Ts
    eye = ca.SX.eye(nxa)
    term, phi, series = eye, eye, eye
    for k in range(1, 5):  # Phi = sum (A dt)^k / k!,  Gamma = dt sum (A dt)^k / (k+1)! B
        term = ca.mtimes(term, Ah) / k
        phi = phi + term
        if k < 4:
            series = series + term / (k + 1)
    gamma = Ts * ca.mtimes(series, B)
    K = ca.jacobian(tau, x)  # the held torque's dependence on the state at the instant
    top = ca.horzcat(phi, ca.SX.zeros(nxa, x.numel() - nxa)) + ca.mtimes(gamma, K)
    J = ca.vertcat(top, ca.jacobian(xn[nxa:], x))
    return ca.Function("rest_jacobian", [x, r, p], [J])


def _stability_row(J, sample_time: float, squarings: int = _SQUARINGS):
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


def build_nlp(problem: TuningProblem) -> ShootingNLP:
    """Build the single-shooting NLP of ``problem``."""
    opts = problem.solver
    req = problem.requirements
    n = problem.arm.n_links
    tau_lim = req.tau_limits(n)
    coding = problem.coding()
    ctrl = problem.controller_for(smooth=problem.smooth)
    loop = closed_loop(problem.arm, ctrl)
    if isinstance(loop, SampledLoop):
        shoot = _sampled(loop, float(opts.dt))
    else:
        shoot = _continuous(loop, float(opts.dt))
    block = shoot.loop
    slices = shoot.slices
    h = shoot.h
    N = round(opts.duration / h)
    every = max(1, round(opts.constraint_dt / h))
    tgrid = np.arange(N) * h
    cidx = np.arange(0, N, every)
    grid = tgrid[cidx]
    F = shoot.step.mapaccum("shoot", N, [0], [0])

    robust_worst = opts.robust == "worst" and len(problem.scenarios) > 1
    nx, S = shoot.nstates, len(problem.scenarios)
    n_head = coding.size + (1 if robust_worst else 0)
    xg = ca.MX.sym("x", n_head)  # gains [, epigraph]
    n_eq = nx * S if opts.equilibrium == "variable" else 0
    xe_all = ca.MX.sym("x_eq", n_eq)  # then each scenario's equilibrium, if variables
    x = ca.vertcat(xg, xe_all)
    eq_slices = tuple(
        slice(n_head + s * nx, n_head + (s + 1) * nx) for s in range(S if n_eq else 0)
    )
    residual = shoot.residual
    gains = coding.symbolic(x)
    settle = ca.MX.sym("settle", grid.size * len(problem.scenarios))
    m = ca.MX.sym("margin")  # a parameter: widened without rebuilding when a check fails
    lbx, ubx = coding.lower, coding.upper
    # a controller without its own saturation at the limit gets the limit as a constraint
    saturated = f"{ctrl.name}.tau_max" in slices
    if robust_worst:
        lbx, ubx = np.r_[lbx, -1e9], np.r_[ubx, 1e9]
    lbx, ubx = np.r_[lbx, np.full(n_eq, -np.inf)], np.r_[ubx, np.full(n_eq, np.inf)]
    finals, residuals, equality, merit = [], [], [], []
    stable_at_rest = []  # sampled: each scenario's stability rows, for the barrier

    def add(rows, label, count, *, eq=False, in_merit=True):
        cons.append(rows)
        names.extend([label] * count)
        equality.extend([eq] * count)
        merit.extend([in_merit] * count)

    objectives, cons, names = [], [], []
    margin = 1.0 - m
    qi = [shoot.outputs.index(f"q[{i}]") for i in range(n)]
    ti = [shoot.outputs.index(f"tau[{i}]") for i in range(n)]
    for s_idx, sc in enumerate(problem.scenarios):
        own = (sc.arm or problem.arm).theta_values()  # the scenario's arm in the one loop
        p0 = shoot.vector({f"arm.{k}": v for k, v in own.items()})
        P = ca.MX(p0)
        for k, g in gains.items():
            sl = slices[f"{ctrl.name}.{k}"]
            P[sl.start : sl.stop] = g
        U = scenario_inputs(problem, sc, tgrid)
        x0 = np.zeros(nx)
        x0[:n] = sc.initial
        X, Y = F(x0, tgrid[None, :], ca.repmat(P, 1, N), U)
        xT = X[:, -1]
        finals.append(xT)
        # for all time: the loop's equilibrium under the final reference, and the
        # state at the end of the window close to it
        u_end = ca.DM(U[:, -1])
        if opts.equilibrium == "variable":  # a variable tied by f(x_eq) = 0
            xe = xe_all[s_idx * nx : (s_idx + 1) * nx]
            fe = shoot.rate(xe, u_end, P)
            residuals.append(fe)
        else:  # Newton steps from where the window ends, unrolled in the graph
            xe = xT
            for _ in range(_NEWTON_STEPS):
                fe, Je = residual(xe, u_end, P)
                xe = xe - ca.solve(Je, fe)
            fe = None
        amp_max = float(np.max(np.abs(sc.amplitude)))
        sc2 = amp_max**2 + xe**2
        label_s = f" ({sc.name})" if len(problem.scenarios) > 1 else ""
        if shoot.rest_jacobian is not None:
            # the rest point of the guard by Newton from rest at the reference, not from
            # where the window ends: an unstable loop ends in a limit cycle bounded by the
            # torque limit, and Newton from there gave a guard row of 3 to 10 1/s for
            # loops whose |lambda| was 1.3-1.8 (200-300 1/s at 2 ms)
            xs = ca.DM.zeros(nx)
            xs[:n] = np.array(sc.initial) + np.array(sc.amplitude)
            for _ in range(_NEWTON_STEPS):
                fs, Js = residual(xs, u_end, P)
                xs = xs - ca.solve(Js, fs)
            Jr = shoot.rest_jacobian(xs, u_end, P)
            # and of (J - I/2) / (3/2), whose spectral radius is below 1 whenever J's is:
            # it shrinks the slow modes near +1 (to 1/3), so that the fast modes near -1
            # (the velocity loops at the sample rate, kd dt / M near 2) lead the row
            # before they cross the circle; on the row of J alone the slow modes hid them
            # until they were past it, and IPOPT stepped over the edge. These modes
            # ring at the sample rate: they must decay by e^-5 within the window
            # (|lambda + 1/2| / (3/2) = exp(-dt / tau) with tau <= duration / 5; near
            # -1 that is |lambda| <= 1 - 1.5 dt / tau, 0.997 at 2 ms for a 5 s window)
            shifted = (Jr - 0.5 * ca.DM.eye(nx)) / 1.5
            rows = ca.vertcat(
                _stability_row(Jr, h),
                _stability_row(shifted, h, _FAST_SQUARINGS) + _FAST_DECAY / opts.duration,
            )
            add(rows, f"sampled stability{label_s}", 2)
            stable_at_rest.append(rows)
        if fe is not None:
            add(fe, f"equilibrium{label_s}", nx, eq=True, in_merit=False)
        # (no row asks Newton's residual to vanish: a squared residual has no gradient
        # where it holds, and IPOPT then stalled at its iteration limit; from within
        # terminal_tol of rest four steps converge, and the exact check has the last word)
        add(
            (xT - xe) ** 2 / sc2 - opts.terminal_tol**2,
            f"terminal state{label_s}",
            nx,
            in_merit=False,
        )
        q = Y[qi, :]
        tau = Y[ti, :]
        amp = np.array(sc.amplitude)
        # progress of each joint from its initial value (0) to the reference (1)
        scale = ca.repmat(ca.DM(np.sign(amp) / np.abs(amp)), 1, N)
        prog = scale * (q - ca.repmat(ca.DM(sc.initial), 1, N))
        err = 1.0 - prog
        if opts.objective == "itae":
            crit = ca.sqrt(err**2 + 1e-8) * ca.repmat(ca.DM(tgrid).T, n, 1)
        elif opts.objective == "iae":
            crit = ca.sqrt(err**2 + 1e-8)
        else:
            crit = err**2
        J = ca.sum2(ca.sum1(crit)) * h
        J = J + opts.effort_weight * ca.sum2(ca.sum1(tau**2)) * h
        objectives.append(sc.weight * J)
        pc = prog[:, cidx]
        G = grid.size
        act = settle[s_idx * grid.size : (s_idx + 1) * grid.size].T
        qe = scale[:, 0] * (xe[:n] - ca.DM(sc.initial))  # the equilibrium's progress
        for i in range(n):
            label = f"Link {i + 1}" + (f" ({sc.name})" if len(problem.scenarios) > 1 else "")
            if req.overshoot is not None:
                add(pc[i, :].T - (1 + margin * req.overshoot / 100), f"overshoot {label}", G)
                add(qe[i] - (1 + margin * req.overshoot / 100), f"overshoot {label}", 1)
            if req.undershoot is not None:
                add(-pc[i, :].T - margin * req.undershoot / 100, f"undershoot {label}", G)
            if opts.minimize_settling or req.settling_time is not None:
                # a settling time exists only if the response settles: for all time,
                # its equilibrium is inside the band (without this IPOPT found a window
                # ending near an unstable equilibrium of the default PD, 102 % error)
                band = margin * req.settling_band
                add(
                    ca.vertcat(qe[i] - 1 - band, 1 - band - qe[i]),
                    f"equilibrium in band {label}",
                    2,
                )
            if req.rise_time is not None:
                late = grid >= req.rise_time
                add(
                    0.9 + 0.1 * m - pc[i, np.flatnonzero(late)].T,
                    f"rise time {label}",
                    int(late.sum()),
                )
            if opts.minimize_settling or req.settling_time is not None:
                band = margin * req.settling_band
                fixed = (
                    np.zeros(grid.size)
                    if req.settling_time is None
                    else (grid >= req.settling_time).astype(float)
                )
                active = ca.fmax(act, ca.DM(fixed).T)
                add((active * (pc[i, :] - 1 - band)).T, f"settling {label}", G)
                add((active * (1 - band - pc[i, :])).T, f"settling {label}", G)
            if not saturated:
                add((tau[i, cidx] ** 2).T / tau_lim[i] ** 2 - 1, f"torque {label}", G)
            if req.steady_state_error is not None:
                sse = margin * req.steady_state_error / 100
                add(
                    ca.vertcat(qe[i] - 1 - sse, 1 - sse - qe[i]),
                    f"steady-state error {label}",
                    2,
                )
    if robust_worst:
        f = xg[n_head - 1]
        for Jk, sc in zip(objectives, problem.scenarios, strict=True):
            add(Jk - f, f"objective bound ({sc.name})", 1)
    else:
        f = sum(objectives)
    if stable_at_rest:
        # a barrier: the objective is NaN where a stability row is violated, so that
        # IPOPT's line search cuts back a step that would leave the stable region
        # instead of taking it (IPOPT may violate a constraint on the way; outside the
        # stable region the responses ring at the sample rate, bounded by the torque
        # limit, and no derivative leads back: with the rows alone IPOPT crossed the
        # edge within 25 iterations on the default PD at 2 ms and ended outside it)
        worst = ca.mmax(ca.vertcat(*stable_at_rest))
        f = f + ca.if_else(worst <= 0, 0.0, np.nan)
    g = ca.vertcat(*cons)
    p = ca.vertcat(settle, m)
    nlp = {"x": x, "p": p, "f": f, "g": g}
    evaluate = ca.Function("evaluate", [x, p], [f, g], ["x", "p"], ["f", "g"])
    final = ca.Function("final_states", [xg], [ca.vertcat(*finals)])
    res = ca.vertcat(*residuals) if residuals else ca.MX(0, 1)
    eq_residual = ca.Function(
        "equilibrium_residuals", [xg, xe_all], [res, ca.jacobian(res, xe_all)]
    )
    lbg = np.where(np.array(equality, bool), 0.0, -np.inf)
    return ShootingNLP(
        nlp,
        evaluate,
        names,
        grid,
        coding,
        lbx,
        ubx,
        block,
        lbg,
        np.array(merit, bool),
        eq_slices,
        final,
        eq_residual,
        h,
    )


def ipopt_solver(
    nlp: ShootingNLP, *, max_iter: int, codegen: bool | None, callback: Any = None
) -> tuple[ca.Function, bool]:
    """IPOPT for the NLP, its functions compiled to C when possible; (solver, compiled)."""
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.max_iter": int(max_iter),
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.tol": 1e-6,
        "ipopt.acceptable_tol": 1e-4,
        "ipopt.sb": "yes",
        "show_eval_warnings": False,  # an unstable trial point is rejected by the line search
    }
    if callback is not None:
        opts["iteration_callback"] = callback
    if codegen is False or (codegen is None and find_compiler() is None):
        return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False

    # the option that decides which derivatives are generated (no exact Hessian)
    derivatives = {"ipopt.hessian_approximation": opts["ipopt.hessian_approximation"]}

    def source() -> str:  # CasADi's derivatives of the NLP, as C (slow: hence the key)
        solver = ca.nlpsol("tune", "ipopt", nlp.nlp, derivatives)
        src = generated_source(solver.generate_dependencies)
        if len(src) > _LARGE_NLP:
            raise _LargeSourceError(src)
        return src

    # keyed by the NLP itself (its serialised expression graph, quick), so that a
    # cached problem skips building the derivatives as well as compiling them
    problem = ca.Function("nlp", [nlp.nlp["x"], nlp.nlp["p"]], [nlp.nlp["f"], nlp.nlp["g"]])
    key = ca.__version__ + repr(derivatives) + problem.serialize()
    try:
        lib = compiled_or_none(lambda: compile_keyed("tune_nlp", key, source))
    except _LargeSourceError as exc:
        big = exc.source
        # a large NLP (a 6-joint URDF arm's, say: gcc -O1 takes many minutes on it):
        # without optimisation, and above SOURCE_LIMIT not at all (the virtual machine)
        size = len(big)
        if size > SOURCE_LIMIT:
            warnings.warn(
                f"controlarm: the tuning NLP is {size / 2**20:.1f} MB of C, too large to "
                f"compile (SOURCE_LIMIT {SOURCE_LIMIT / 2**20:.0f} MB); IPOPT evaluates it "
                "in the CasADi virtual machine (slower per iteration, no compile)",
                CodegenWarning,
                stacklevel=2,
            )
            return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False
        notice = (
            f"controlarm: compiling the tuning NLP ({size / 2**20:.1f} MB of C, -O0); this "
            "is done once, then cached"
        )
        lib = compiled_or_none(
            lambda: compile_keyed("tune_nlp", key, lambda: big, _LARGE_FLAGS_NLP, notice=notice)
        )
    if lib is None:  # the cache cannot be written: the virtual machine
        return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False
    return ca.nlpsol("tune", "ipopt", str(lib), opts), True


_LARGE_NLP = 12 * 2**20
"""C source above this size (bytes) is compiled without optimisation (``-O0``)."""
_LARGE_FLAGS_NLP = ("-O0", "-shared", "-fPIC")


class _LargeSourceError(Exception):
    """The NLP's C is large: compile it with other flags, or not at all."""

    def __init__(self, source: str):
        super().__init__(f"{len(source)} bytes of C")
        self.source = source


def compiled_evaluator(nlp: ShootingNLP, samples: int, codegen: bool | None) -> ca.Function:
    """``evaluate`` mapped over ``samples`` points, compiled when possible."""
    mapped = nlp.evaluate.map("evaluate_many", "serial", samples, [1], [], {})
    return compile_function(mapped, enabled=codegen)
