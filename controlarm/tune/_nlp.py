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

A sampled loop's shooting and its stability guard are in :mod:`._shooting`.

Envelope constraints are pointwise on a coarser grid (``constraint_dt``; speeds,
and a large arm's overshoot and undershoot, at every step); the settling bound
enters as a 0/1 parameter per grid point and the constraint margin as a parameter
too, so tightening the one or widening the other does not rebuild the problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from ..blocks import SymbolicBlock
from ..simulation import SampledLoop
from ._compact import WindowConstants, dense_jacobian, embedded
from ._disturbance import carried_params, held_inputs, scenario_loop
from ._equilibrium import newton
from ._gains import GainCoding
from ._linear_loop import LinearisedLoop, linearised_loop
from ._problem import TuningProblem
from ._requirements import NLPSignals, Requirement, Row
from ._shooting import (
    _FAST_DECAY,
    _FAST_SQUARINGS,
    Shooting,
    continuous_shooting,
    sampled_shooting,
    stability_row,
)
from ._verify import scenario_inputs

__all__ = ["ShootingNLP", "build_nlp", "shooting_of"]

_PARALLEL = ("thread", 2)  # how a group of scenarios is mapped: threads, at most two
_NEWTON_STEPS = 4  # from the end of the window (within terminal_tol of rest): quadratic
_HOLD_STEPS = 6  # a disturbance scenario's start, from rest at its initial angles


@dataclass(frozen=True, eq=False, kw_only=True)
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
    window_values : ndarray
        The constants over the window that a large arm's NLP takes as parameters
        (:class:`~._compact.WindowConstants`), the end of :meth:`parameter`.
    large : bool
        Built on a large arm's path (:data:`~._shooting._SPLIT_INSTRUCTIONS`)."""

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
    arm_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    arm_slots: tuple[int, ...] = ()
    window_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    large: bool = False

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
        return np.r_[np.tile(active, n_scenarios), margin, self.arm_values, self.window_values]

    def with_arms(self, arms: dict[int, Any]) -> ShootingNLP:
        """This NLP with other arms (of the same model) in the scenarios that are parameters
        (:attr:`arm_slots`, by scenario index): nothing is rebuilt or compiled again."""
        values = self.arm_values.reshape(-1, len(self.arm_slots), order="F").copy()
        for s, arm in arms.items():
            if s not in self.arm_slots:
                raise ValueError(f"scenario {s} is not an arm slot of this NLP {self.arm_slots}")
            values[:, self.arm_slots.index(s)] = _theta(arm)
        return replace(self, arm_values=values.ravel(order="F"))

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


def build_nlp(problem: TuningProblem) -> ShootingNLP:
    """Build the single-shooting NLP of ``problem``.

    In stages: the shooting of the (smoothed) loop; per scenario its signals
    (:class:`~controlarm.tune.NLPSignals`: the response, the equilibrium, a
    sampled loop's stability rows) and each requirement's rows
    (:meth:`Requirement.loop_rows`, then :meth:`Requirement.rows` per joint);
    the objective, and for ``robust="worst"`` its epigraph rows.
    """
    opts = problem.solver
    n = problem.arm.n_links
    coding = problem.coding()
    ctrl, loop, shoot, F, tgrid, cidx = shooting_of(problem)
    h = shoot.h
    grid = tgrid[cidx]

    S, nx = len(problem.scenarios), shoot.nstates
    robust_worst = opts.cost.robust == "worst" and S > 1
    n_eq = nx * S if opts.discretisation.equilibrium == "variable" else 0
    xg, xe_all, lbx, ubx = _variables(coding, robust_worst, n_eq)
    n_head = xg.numel()
    x = ca.vertcat(xg, xe_all)
    eq_slices = tuple(
        slice(n_head + s * nx, n_head + (s + 1) * nx) for s in range(S if n_eq else 0)
    )
    gains = coding.symbolic(x)
    settle = ca.MX.sym("settle", grid.size * S)
    m = ca.MX.sym("margin")  # a parameter: widened without rebuilding when a check fails
    keep = 1.0 - m  # the fraction of each envelope bound the NLP allows

    rows: list[Row] = []
    objectives, finals, residuals, stable_at_rest = [], [], [], []
    requirements = problem.requirements.items()
    linear = _linear_of(problem, requirements, shoot)
    groups = {} if n_eq else _arm_groups(problem.scenarios)
    done, slots, slot_values, slot_syms = _mapped_groups(
        problem, groups, (shoot, F, loop, ctrl, linear), xg, settle, m, tgrid, cidx
    )
    # the margin rows depend on the arm and the gains only: once per arm
    seen = {_arm_key(problem.scenarios[s]) for s in done}
    window = WindowConstants(shoot.split)  # a large arm's: parameters, not C data
    for s_idx, sc in enumerate(problem.scenarios):
        where = f" ({sc.name})" if S > 1 else ""
        if s_idx in done:
            own, J, xT, stab = done[s_idx]
            rows += [replace(row, name=row.name + where) for row in own]
            finals.append(xT)
            if stab is not None:
                stable_at_rest.append(stab)
            objectives.append(sc.weight * J)
            continue
        P, U, X, Y, x0 = _shot(problem, sc, shoot, F, loop, ctrl.name, gains, tgrid, window)
        xe_var = xe_all[s_idx * nx : (s_idx + 1) * nx] if n_eq else None
        u_end = ca.DM(U[:, -1])
        sig, J = _signals(problem, sc, shoot, ctrl, X, Y, P, u_end, xe_var, cidx, x0, window)
        active = settle[s_idx * grid.size : (s_idx + 1) * grid.size].T
        own_linear = None if _arm_key(sc) in seen else linear
        seen.add(_arm_key(sc))
        sig = replace(sig, settle=active, margin=m, keep=keep, params=P, linear=own_linear)
        finals.append(X[:, -1])
        if sig.rest_residual is not None:
            residuals.append(sig.rest_residual)
        if sig.stability is not None:
            stable_at_rest.append(sig.stability)
        objectives.append(sc.weight * J)
        rows += _requirement_rows(requirements, sig, n, where)
    f = _objective(xg[n_head - 1] if robust_worst else None, objectives, problem, rows)
    f = _stability_barrier(f, stable_at_rest)
    g, names, equality, merit = _stacked(rows)
    if shoot.split:
        g = dense_jacobian(g, x)
    p = ca.vertcat(settle, m, *slot_syms, *([window.vector] if window.symbols else []))
    nlp = {"x": x, "p": p, "f": f, "g": g}
    evaluate = ca.Function("evaluate", [x, p], [f, g], ["x", "p"], ["f", "g"])
    final = _final_states(xg, [window.substituted(e) for e in finals], slot_syms, slot_values)
    eq_residual = _equilibrium_residuals(xg, xe_all, [window.substituted(r) for r in residuals])
    return ShootingNLP(
        nlp=nlp,
        evaluate=evaluate,
        constraint_names=names,
        grid=grid,
        coding=coding,
        lbx=lbx,
        ubx=ubx,
        block=shoot.loop,
        lbg=np.where(equality, 0.0, -np.inf),
        merit_rows=merit,
        eq_slices=eq_slices,
        final=final,
        eq_residual=eq_residual,
        step=h,
        arm_values=np.concatenate(slot_values) if slot_values else np.zeros(0),
        arm_slots=tuple(slots),
        window_values=window.values(),
        large=shoot.split,
    )


def _objective(epigraph, objectives, problem, rows: list[Row]):
    """The weighted sum of the scenarios' objectives, or with ``robust="worst"`` the
    epigraph variable, each scenario's objective bounded by it (rows appended)."""
    if epigraph is None:
        return sum(objectives)
    for Jk, sc in zip(objectives, problem.scenarios, strict=True):
        rows.append(Row(Jk - epigraph, f"objective bound ({sc.name})"))
    return epigraph


def _linear_of(problem, requirements, shoot: Shooting) -> LinearisedLoop | None:
    """The loop linearised at rest at poses, if a requirement's rows need it."""
    needs = [f"requirements.{r.key}" for r in requirements if r.linearised]
    return linearised_loop(problem, shoot.slices, needs) if needs else None


def _arm_key(sc) -> int | None:
    """Which arm a scenario runs on (None: the problem's)."""
    return None if sc.arm is None else id(sc.arm)


def _equilibrium_residuals(xg, xe_all, residuals: list) -> ca.Function:
    """``(gains, x_eq) -> (f(x_eq), df/dx_eq)`` of every scenario's equilibrium variables."""
    res = ca.vertcat(*residuals) if residuals else ca.MX(0, 1)
    return ca.Function("equilibrium_residuals", [xg, xe_all], [res, ca.jacobian(res, xe_all)])


def _stability_barrier(f, stable_at_rest: list):
    """``f``, NaN where a stability row is violated: IPOPT's line search then cuts back a
    step that would leave the stable region instead of taking it."""
    if not stable_at_rest:
        return f
    worst = ca.mmax(ca.vertcat(*stable_at_rest))
    return f + ca.if_else(worst <= 0, 0.0, np.nan)


def _final_states(xg, finals, slot_syms, slot_values) -> ca.Function:
    """``x -> the scenarios' states at the end of the window``, at their own arms."""
    ends = ca.vertcat(*finals)
    if slot_syms:
        values = np.split(np.concatenate(slot_values), _cuts(slot_syms))
        ends = ca.substitute([ends], slot_syms, [ca.DM(v) for v in values])[0]
    return ca.Function("final_states", [xg], [ends])


def _mapped_groups(problem, groups, shooting, xg, settle, m, tgrid, cidx):
    """Each group of scenarios that differ only in their arm as one mapped call, the arms
    a parameter: per scenario ``(rows, J, x_T, stability)``, and the arm slots (scenario
    indices, their values, their symbols)."""
    shoot, F, loop, ctrl, linear = shooting
    G = cidx.size
    done: dict[int, tuple[list[Row], Any, Any, Any]] = {}
    slots: list[int] = []
    slot_values: list[np.ndarray] = []
    slot_syms: list[Any] = []
    for idx in groups.values():
        template = _ScenarioTemplate(
            problem, problem.scenarios[idx[0]], shoot, F, loop, ctrl, linear
        )
        cols = [settle[s * G : (s + 1) * G] for s in idx]
        arms = [problem.scenarios[s].arm or problem.arm for s in idx]
        theta = ca.MX.sym("arms", _theta(problem.arm).size, len(idx))
        slots += idx
        slot_values += [_theta(a) for a in arms]
        slot_syms.append(ca.vec(theta))
        for s, got in zip(idx, template.call(xg, theta, cols, m, tgrid, cidx), strict=True):
            done[s] = got
    return done, slots, slot_values, slot_syms


def _theta(arm) -> np.ndarray:
    """An arm's values in the order of its :meth:`~controlarm.RigidArm.theta_values`."""
    return np.concatenate([np.ravel(v) for v in arm.theta_values().values()])


def shooting_of(problem: TuningProblem, *, arm_derivatives: bool = False):
    """The smoothed controller, its loop, the shooting, its ``mapaccum`` over the window,
    the output times and the indices of the constraint grid among them (the arm's
    parameters differentiable through the shooting with ``arm_derivatives``, else
    perhaps not: :func:`~._shooting.continuous_shooting`)."""
    opts = problem.solver.discretisation
    ctrl = problem.controller_for(smooth=problem.smooth)
    loop = scenario_loop(problem.arm, ctrl, problem.scenarios)
    if isinstance(loop, SampledLoop):
        shoot = sampled_shooting(loop, float(opts.dt), arm_derivatives=arm_derivatives)
    else:
        shoot = continuous_shooting(loop, float(opts.dt), arm_derivatives=arm_derivatives)
    N = round(opts.duration / shoot.h)
    tgrid = np.arange(N) * shoot.h
    cidx = np.arange(0, N, max(1, round(opts.constraint_dt / shoot.h)))
    return ctrl, loop, shoot, shoot.step.mapaccum("shoot", N, [0], [0]), tgrid, cidx


def _cuts(syms) -> list[int]:
    return list(np.cumsum([int(v.numel()) for v in syms])[:-1])


def _arm_groups(scenarios) -> dict[tuple, list[int]]:
    """Scenarios that differ only in their arm (same step, start, trajectory and
    disturbance), by step: each group of two or more is one mapped call of one scenario's
    function."""
    groups: dict[tuple, list[int]] = {}
    for k, sc in enumerate(scenarios):
        key = (tuple(sc.amplitude), tuple(sc.initial), sc.reference, sc.disturbance, sc.payload)
        groups.setdefault(key, []).append(k)
    return {key: idx for key, idx in groups.items() if len(idx) > 1}


class _ScenarioTemplate:
    """One scenario's objective, rows, end state and stability rows as a function of the
    decision variables, the arm's values, the settling activations and the margin:
    ``(x, theta, settle, margin) -> (J, g, x_T, stability)``, mapped over arms (the
    scenarios' shootings share one function, and its derivatives, instead of one graph
    per scenario)."""

    def __init__(self, problem, sc, shoot: Shooting, F, loop, ctrl, linear=None):
        self.problem, self.sc, self.shoot, self.F, self.loop, self.ctrl = (
            problem,
            sc,
            shoot,
            F,
            loop,
            ctrl,
        )
        self.linear = linear  # the margin rows, on each mapped arm
        self.keys = [f"arm.{k}" for k in problem.arm.theta_values()]

    def function(self, nx_dec: int, tgrid, cidx) -> tuple[ca.Function, list[Row]]:
        problem, sc, shoot = self.problem, self.sc, self.shoot
        xs = ca.MX.sym("x", nx_dec)
        sizes = [shoot.slices[k].stop - shoot.slices[k].start for k in self.keys]
        th = ca.MX.sym("theta", int(sum(sizes)))
        active = ca.MX.sym("settle", 1, cidx.size)
        ms = ca.MX.sym("margin")
        P = ca.MX(shoot.vector({}))
        at = 0
        for k, size in zip(self.keys, sizes, strict=True):
            sl = shoot.slices[k]
            P[sl.start : sl.stop] = th[at : at + size]
            at += size
        for k, g in problem.coding().symbolic(xs).items():
            sl = shoot.slices[f"{self.ctrl.name}.{k}"]
            P[sl.start : sl.stop] = g
        U = scenario_inputs(problem, sc, tgrid, self.loop)
        x0 = _start(shoot, sc, U, self.loop.input_labels, P)
        P = carried_params(shoot.slices, sc, P)  # a payload from t = 0
        X, Y = self.F(x0, tgrid[None, :], ca.repmat(P, 1, tgrid.size), U)
        sig, J = _signals(problem, sc, shoot, self.ctrl, X, Y, P, ca.DM(U[:, -1]), None, cidx, x0)
        sig = replace(sig, settle=active, margin=ms, keep=1.0 - ms, params=P, linear=self.linear)
        rows = _requirement_rows(problem.requirements.items(), sig, problem.arm.n_links, "")
        stab = sig.stability if sig.stability is not None else ca.MX(0, 1)
        g = ca.vertcat(*[r.values for r in rows])
        f = ca.Function("scenario", [xs, th, active, ms], [J, g, X[:, -1], stab])
        return f, rows

    def call(self, x, theta, settle_cols, m, tgrid, cidx):
        """Per arm (a column of ``theta``): (rows, J, x_T, stability) of the mapped call."""
        f, rows = self.function(x.numel(), tgrid, cidx)
        K = theta.shape[1]
        mapped = f.map(K, _PARALLEL[0], min(K, _PARALLEL[1]))
        J, G, _, ST = mapped(x, theta, ca.horzcat(*[c.T for c in settle_cols]), m)
        XT = mapped(x, theta, ca.DM.zeros(1, cidx.size * K), 0.0)[2]  # in x alone
        counts = [int(r.values.numel()) for r in rows]
        out = []
        for j in range(K):
            at, own = 0, []
            for r, c in zip(rows, counts, strict=True):
                own.append(replace(r, values=G[at : at + c, j]))
                at += c
            stab = ST[:, j] if ST.numel() else None
            out.append((own, J[0, j], XT[:, j], stab))
        return out


def _shot(problem, sc, shoot: Shooting, F, loop, ctrl_name: str, gains, tgrid, window=None):
    """One scenario's shooting: the loop's parameters (the scenario's arm in the one loop,
    the gains symbolic), its inputs, and the states and outputs over the window (the
    inputs through ``window``, :class:`~._compact.WindowConstants`)."""
    window = window or embedded
    own = (sc.arm or problem.arm).theta_values()
    P = ca.MX(shoot.vector({f"arm.{k}": v for k, v in own.items()}))
    for k, g in gains.items():
        sl = shoot.slices[f"{ctrl_name}.{k}"]
        P[sl.start : sl.stop] = g
    U = scenario_inputs(problem, sc, tgrid, loop)
    x0 = _start(shoot, sc, U, loop.input_labels, P)
    P = carried_params(shoot.slices, sc, P)  # a payload from t = 0
    X, Y = F(x0, tgrid[None, :], ca.repmat(P, 1, tgrid.size), window(U))
    return P, U, X, Y, x0


def _start(shoot: Shooting, sc, U: np.ndarray, labels, P):
    """Where a scenario's shooting starts: at rest at its initial angles, or for a
    disturbance scenario at the (smoothed) loop's equilibrium there without the
    disturbance, by Newton steps from that rest, unrolled in the graph."""
    x0 = np.zeros(shoot.nstates)
    x0[: len(sc.initial)] = sc.initial
    if sc.disturbance is None:
        return x0
    u_hold = ca.DM(held_inputs(U, labels))
    return _newton(shoot.residual, ca.DM(x0), u_hold, P, _HOLD_STEPS)


def _variables(coding: GainCoding, robust_worst: bool, n_eq: int):
    """The decision variables and their bounds: the coded gains (then an epigraph variable
    for ``robust="worst"``), and ``n_eq`` equilibrium variables."""
    xg = ca.MX.sym("x", coding.size + (1 if robust_worst else 0))  # gains [, epigraph]
    xe_all = ca.MX.sym("x_eq", n_eq)  # then each scenario's equilibrium, if variables
    lbx, ubx = coding.lower, coding.upper
    if robust_worst:
        lbx, ubx = np.r_[lbx, -1e9], np.r_[ubx, 1e9]
    lbx, ubx = np.r_[lbx, np.full(n_eq, -np.inf)], np.r_[ubx, np.full(n_eq, np.inf)]
    return xg, xe_all, lbx, ubx


def _requirement_rows(requirements: tuple[Requirement, ...], sig: NLPSignals, n: int, where: str):
    """Every requirement's rows in one scenario: the loop's, then joint by joint, named
    ``"overshoot Link 1"`` (and `` (scenario)`` with several)."""
    rows = []
    # the step's shape does not apply to a trajectory nor to a disturbance
    requirements = tuple(r for r in requirements if r.applies(sig.trajectory, sig.disturbance))
    for r in requirements:
        rows += [replace(row, name=row.name + where) for row in r.loop_rows(sig)]
    limits = {id(r): r.limits(n) for r in requirements if r.per_link}
    for i in range(n):
        for r in requirements:
            if r.per_link:
                got = r.rows(sig, i, float(limits[id(r)][i]))
                rows += [replace(row, name=f"{row.name} Link {i + 1}{where}") for row in got]
    return rows


def _stacked(rows: list[Row]):
    """``g`` and, per entry, its name, whether it is an equality and counts in the merit."""
    counts = [int(r.values.numel()) for r in rows]
    names = [r.name for r, c in zip(rows, counts, strict=True) for _ in range(c)]
    equality = np.repeat([r.equality for r in rows], counts).astype(bool)
    merit = np.repeat([r.in_merit for r in rows], counts).astype(bool)
    return ca.vertcat(*[r.values for r in rows]), names, equality, merit


def _signals(
    problem, sc, shoot: Shooting, ctrl, X, Y, P, u_end, xe_var, cidx, x0=None, window=None
):
    """One scenario's :class:`NLPSignals` (settle and margin still placeholders) and its
    objective: the integral criterion of the joint errors plus the effort (a disturbance
    scenario's errors: its deviations from the held angles ``x0[:n]``; the constants over
    the window through ``window``, :class:`~._compact.WindowConstants`)."""
    window = window or embedded
    opts = problem.solver
    n = problem.arm.n_links
    h = shoot.h
    N = X.shape[1]
    xT = X[:, -1]
    # for all time: the equilibrium under the final reference, the window's end near it
    if xe_var is not None:  # a variable tied by f(x_eq) = 0
        xe, fe = xe_var, shoot.rate(xe_var, u_end, P)
    else:  # Newton steps from where the window ends, unrolled in the graph
        xe, fe = _newton(shoot.residual, xT, u_end, P), None
    amp = np.array(sc.amplitude)
    terminal = (xT - xe) ** 2 / (float(np.max(np.abs(amp))) ** 2 + xe**2)
    stability = None
    if shoot.rest_jacobian is not None:
        stability = _sampled_stability(shoot, sc, u_end, P, h, opts.discretisation.duration)
    out = shoot.outputs
    q = Y[[out.index(f"q[{i}]") for i in range(n)], :]
    tau = Y[[out.index(f"tau[{i}]") for i in range(n)], :]
    speeds = [f"qd[{i}]" for i in range(n)]
    qd = Y[[out.index(s) for s in speeds], :] if set(speeds) <= set(out) else None
    # progress of each joint from its initial value (0) to the reference (1)
    scale = ca.repmat(ca.DM(np.sign(amp) / np.abs(amp)), 1, N)
    prog = window(scale) * (q - window(ca.repmat(ca.DM(sc.initial), 1, N)))
    tgrid = np.arange(N) * h
    held = None
    if sc.disturbance is not None:  # amplitude 1 rad: the progress is in rad
        held = x0[:n]
        err = ca.repmat(held - ca.DM(sc.initial), 1, N) - prog
    elif sc.reference is None:
        err = 1.0 - prog
    else:  # the error to the trajectory, in the same units
        target = np.sign(amp)[:, None] / np.abs(amp)[:, None]
        err = window(ca.DM(target * (sc.reference(tgrid) - np.array(sc.initial)[:, None]))) - prog
    if opts.cost.objective == "itae":
        crit = ca.sqrt(err**2 + 1e-8) * window(ca.repmat(ca.DM(tgrid).T, n, 1))
    elif opts.cost.objective == "iae":
        crit = ca.sqrt(err**2 + 1e-8)
    else:
        crit = err**2
    J = ca.sum2(ca.sum1(crit)) * h
    J = J + opts.cost.effort_weight * ca.sum2(ca.sum1(tau**2)) * h
    sig = NLPSignals(
        grid=tgrid[cidx],
        progress=prog[:, cidx],
        rest=scale[:, 0] * (xe[:n] - ca.DM(sc.initial)),  # the equilibrium's progress
        torque=tau[:, cidx],
        velocity=qd,  # at every step: a speed peak is often between constraint times
        margin=None,
        settle=None,
        settling_search=opts.settling.minimize_settling,
        # a controller without its own saturation at the limit gets the limit as rows
        saturated=f"{ctrl.name}.tau_max" in shoot.slices,
        terminal=terminal,
        terminal_tol=opts.discretisation.terminal_tol,
        rest_residual=fe,
        stability=stability,
        angles=q[:, cidx],
        trajectory=sc.reference,
        disturbance=sc.disturbance,
        deviation=None if held is None else q[:, cidx] - ca.repmat(held, 1, cidx.size),
        rest_deviation=None if held is None else xe[:n] - held,
        envelope=prog if shoot.split else None,  # a stiff joint's dip is brief
    )
    return sig, J


def _newton(residual, x, u, P, steps: int = _NEWTON_STEPS):
    """``steps`` Newton steps on ``residual(x, u, P) -> (r, dr/dx)`` from ``x``, unrolled.

    (No row asks the residual to vanish: a squared residual has no gradient where it
    holds; from within terminal_tol of rest four steps converge, and the exact check
    has the last word.)
    """
    for _ in range(steps):
        r, Jr = residual(x, u, P)
        x = x - ca.solve(Jr, r)
    return x


def _sampled_stability(shoot: Shooting, sc, u_end, P, h: float, duration: float):
    """A sampled loop's two stability rows at rest (``<= 0`` where stable, 1/s).

    The rest point by Newton from rest at the reference, not from where the window
    ends (an unstable loop ends in a limit cycle bounded by the torque limit). The
    first row bounds the spectral radius of the per-sample map's Jacobian ``J``; the
    second that of ``(J - I/2) / (3/2)``, below 1 whenever ``J``'s is, which shrinks
    the slow modes near +1 so that the fast modes near -1 (the velocity loops at the
    sample rate) lead the row before they cross the circle; these ring at the sample
    rate and must decay by ``e^-5`` within the window.
    """
    n, nx = len(sc.amplitude), shoot.nstates
    if shoot.rest_jacobian is None:
        raise TypeError("the stability rows are for a sampled loop's shooting")
    xs = ca.DM.zeros(nx)
    held = sc.disturbance is not None  # the reference stays at the initial angles
    xs[:n] = np.array(sc.initial) + (0.0 if held else np.array(sc.amplitude))
    xs = _newton(shoot.residual, xs, u_end, P)
    Jr = shoot.rest_jacobian(xs, u_end, P)
    shifted = (Jr - 0.5 * ca.DM.eye(nx)) / 1.5
    return ca.vertcat(
        stability_row(Jr, h),
        stability_row(shifted, h, _FAST_SQUARINGS) + _FAST_DECAY / duration,
    )
