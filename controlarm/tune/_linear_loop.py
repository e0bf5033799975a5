r"""The tuning NLP's linearised loops: each joint's sensitivity at rest at a grid of poses,
symbolic in the loop's parameters (the gains, the arm's values).

At a pose ``q`` the arm rests holding its gravity torque ``tau = g(q)`` (from the
arm's own block, affine in ``tau``: ``tau = -(df/dtau)^{-1} f(q, 0, 0)``); the
controller rests giving that torque, its state and reference from a few Newton
steps on ``f_c(x_c, m) = 0``, ``h_c(x_c, m) = tau`` in ``(x_c, q_ref)`` from
``(0, q)`` (one step for a linear law, as :func:`~controlarm.analysis.loop_margins`
finds it: the integrator holds gravity, or a PD's reference moves by its offset).
Both blocks linearised there by CasADi's exact Jacobians give ``G`` (a torque
injected at the plant input to the controller's torque, the references held) and
the closed loop ``v = G v + d``:

.. math::

    S(j\omega) = D_{cl} + C_{cl} (j\omega I - A_{cl})^{-1} B_{cl},

the input sensitivity, whose diagonal entry ``S_ii`` is ``1 / (1 + L_i)`` of joint
``i``'s loop broken at its torque with the others closed (the loop
:func:`~controlarm.loop_margins` analyses), from one real system per frequency
(see :func:`_frequency_function`). One SX function per pose and one per frequency,
mapped (``Function.map``) over the frequencies and the poses, keep the expression
graph the size of one of each.

The exact controller (no smoothing) is linearised: at rest inside its torque
limit its saturation has slope 1 and its anti-windup is idle, as in the exact
check, and the rows describe the loop that is checked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..analysis import operating_point, pose_grid
from ..analysis._linearize import jacobian_function
from ..blocks import SymbolicBlock, compile_system

__all__ = ["DEFAULT_OMEGA", "LinearisedLoop", "linearised_loop"]

DEFAULT_OMEGA = tuple(float(w) for w in np.geomspace(0.1, 1e4, 41))
"""The NLP's frequency grid, rad/s: 41 points, 8 per decade, from 0.1 to 1e4 rad/s."""

_REST_STEPS = 3  # Newton steps to the controller's rest (one is exact for a linear law)


@dataclass(frozen=True, eq=False)
class LinearisedLoop:
    """An arm and a controller, linearised at rest at poses, symbolically.

    Attributes
    ----------
    arm : RigidArm
        The problem's arm: its joint ranges give the pose grids.
    arm_block, ctrl_block : SymbolicBlock
        The arm's and the (exact) controller's blocks.
    slices : dict of str to slice
        Where each ``"<block>.<key>"`` parameter sits in the loop's parameter
        vector ``P`` (the shooting's layout).
    ctrl_defaults : ndarray
        The controller block's parameter vector, for keys ``P`` does not hold.
    hold_limit : ndarray (n,)
        The torque limit per joint: poses whose gravity torque reaches it are
        left out of the grids (no rest holds them).
    """

    arm: Any
    arm_block: SymbolicBlock
    ctrl_block: SymbolicBlock
    slices: dict[str, slice]
    ctrl_defaults: np.ndarray
    hold_limit: np.ndarray
    _memo: dict[tuple, Any] = field(default_factory=dict, init=False, repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm_block.ninputs

    def block_vectors(self, P: Any) -> tuple[Any, Any]:
        """The arm's and the controller's parameter vectors out of the loop's ``P``."""
        pa = _gather(self.arm_block, self.slices, P, np.zeros(self.arm_block.nparams))
        pc = _gather(self.ctrl_block, self.slices, P, self.ctrl_defaults)
        return pa, pc

    def held_poses(self, per_joint: int) -> np.ndarray:
        """:func:`~controlarm.analysis.pose_grid` of the arm, less the poses whose gravity
        torque is at or above the torque limit (shape ``(K, n)``), memoised."""
        key = ("poses", per_joint)
        if key not in self._memo:
            grid = pose_grid(self.arm, per_joint)
            tau = [np.abs(operating_point(self.arm, q).tau) for q in grid]
            keep = np.array([bool(np.all(t < self.hold_limit)) for t in tau], dtype=bool)
            self._memo[key] = grid[keep]
        return self._memo[key]

    def sensitivity(self, P: Any, poses: np.ndarray, omega: Sequence[float]) -> tuple[Any, Any]:
        """``Re S_ii(j w)`` and ``Im S_ii(j w)``, each ``(n, W K)``: column ``k W + w`` is
        frequency ``omega[w]`` at pose ``poses[k]``; memoised per ``P`` (the rows of
        several margin requirements share one evaluation)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        key = (id(P), poses.tobytes(), tuple(omega))
        if key not in self._memo:  # P kept with its value: its id is not reused meanwhile
            pa, pc = self.block_vectors(P)
            fn = self.function(len(poses), tuple(omega))
            self._memo[key] = (P, *fn(pa, pc, ca.DM(poses.T)))
        _, re, im = self._memo[key]
        return re, im

    def function(self, n_poses: int, omega: tuple[float, ...]) -> ca.Function:
        """``(p_arm, p_ctrl, poses (n, K)) -> (Re S_ii, Im S_ii)``, each ``(n, W K)``."""
        at_pose = self.pose_function(omega)
        return at_pose.map(n_poses, "serial")

    def pose_function(self, omega: tuple[float, ...]) -> ca.Function:
        """``(p_arm, p_ctrl, q) -> (Re S_ii, Im S_ii)``, each ``(n, W)``, at one pose."""
        ab, cb = self.arm_block, self.ctrl_block
        pa = ca.MX.sym("p_arm", ab.nparams)
        pc = ca.MX.sym("p_ctrl", cb.nparams)
        q = ca.MX.sym("q", self.n)
        A, B, C, D = self.closed_loop_function()(pa, pc, q)
        w = ca.DM(np.asarray(omega, dtype=float)).T
        at_w = _frequency_function(self.n, self.nstates).map(len(omega), "serial")
        re, im = at_w(A @ A, A, B, C, D, w)
        return ca.Function("sensitivity_at_pose", [pa, pc, q], [re, im])

    @property
    def nstates(self) -> int:
        """States of the linearised loop: the arm's, then the controller's."""
        return self.arm_block.nstates + self.ctrl_block.nstates

    def closed_loop_function(self) -> ca.Function:
        """``(p_arm, p_ctrl, q) -> (A_cl, B_cl, C_cl, D_cl)``: the closed loop at rest at
        ``q`` with a torque injected at the plant input, output the plant's torque."""
        ab, cb, n = self.arm_block, self.ctrl_block, self.n
        pa = ca.SX.sym("p_arm", ab.nparams)
        pc = ca.SX.sym("p_ctrl", cb.nparams)
        q = ca.SX.sym("q", n)
        jac_a, jac_c = jacobian_function(ab), jacobian_function(cb)
        xa = ca.vertcat(q, ca.SX.zeros(ab.nstates - n))
        f0, _, _, B0, _, _ = jac_a(0, xa, ca.SX.zeros(n), pa)
        acc = list(range(ab.nstates - n, ab.nstates))  # the accelerations, after the angles
        tau = -ca.solve(B0[acc, :], f0[acc])
        _, _, Ap, Bp, Cp, Dp = jac_a(0, xa, tau, pa)
        xc, m = _controller_rest(cb, jac_c, q, tau, pc)
        _, _, Ac, Bc, Cc, Dc = jac_c(0, xc, m, pc)
        cols = [j for j, s in enumerate(cb.inputs) if s in ab.outputs]
        rows = [ab.outputs.index(cb.inputs[j]) for j in cols]
        Cm, Dm = Cp[rows, :], Dp[rows, :]
        Bcm, Dcm = Bc[:, cols], Dc[:, cols]
        A = ca.blockcat([[Ap, ca.SX.zeros(ab.nstates, cb.nstates)], [Bcm @ Cm, Ac]])
        B = ca.vertcat(Bp, Bcm @ Dm)
        C = ca.horzcat(Dcm @ Cm, Cc)
        E = ca.inv(ca.SX.eye(n) - Dcm @ Dm)  # v = E (C x + d); D is 0 for a continuous arm
        out = [A + B @ E @ C, B @ E, E @ C, E]
        return ca.Function("closed_loop_at_rest", [pa, pc, q], out)


def _gather(block: SymbolicBlock, slices: dict[str, slice], P: Any, defaults: np.ndarray) -> Any:
    """The block's parameter vector: its entries from ``P`` where the loop holds them."""
    parts = []
    for k, sl in block.param_slices().items():
        parts.append(P[slices[k]] if k in slices else ca.DM(defaults[sl]))
    return ca.vertcat(*parts)


def _controller_rest(cb: SymbolicBlock, jac_c: ca.Function, q: Any, tau: Any, pc: Any):
    """The controller's state and input at rest giving ``tau`` at pose ``q``: Newton in
    ``(x_c, q_ref)`` from ``(0, q)``, unrolled (see the module's docstring)."""
    n, nc = q.numel(), cb.nstates
    labels = list(cb.inputs)
    ref = [labels.index(f"q_ref[{i}]") for i in range(n)]
    meas = {labels.index(f"q[{i}]"): i for i in range(n)}
    z = ca.vertcat(ca.SX.zeros(nc), q)

    def inputs(z: Any) -> Any:
        m = [ca.SX(0.0)] * len(labels)  # qd, qd_ref, qdd_ref: 0 at rest
        for j, i in meas.items():
            m[j] = q[i]
        for i, j in enumerate(ref):
            m[j] = z[nc + i]
        return ca.vertcat(*m)

    for _ in range(_REST_STEPS):
        fc, hc, Ac, Bc, Cc, Dc = jac_c(0, z[:nc], inputs(z), pc)
        r = ca.vertcat(fc, hc - tau)
        J = ca.blockcat([[Ac, Bc[:, ref]], [Cc, Dc[:, ref]]])
        z = z - ca.solve(J, r)
    return z[:nc], inputs(z)


def _frequency_function(n: int, nx: int) -> ca.Function:
    """``(A, B, C, D, w) -> (Re, Im)`` of the diagonal of ``D + C (j w I - A)^{-1} B``.

    ``(j w I - A)(-j w I - A) = A^2 + w^2 I``, so ``(j w I - A)^{-1} B = -(A + j w I) Z``
    with ``(A^2 + w^2 I) Z = B``: one real ``nx`` system per frequency (``A^2`` once
    per pose), an eighth of the work of the ``2 nx`` real form (its symbolic QR in SX
    made the 12-state PID's NLP too large to compile; CasADi's QR Linsol took 20 s per
    IPOPT iteration). Its condition number is ``cond(A)^2`` at ``w -> 0``, where
    ``|S|`` is far below any bound; near the crossover ``w^2`` dominates."""
    A2 = ca.SX.sym("A2", nx, nx)  # A^2
    A = ca.SX.sym("A", nx, nx)
    B = ca.SX.sym("B", nx, n)
    C = ca.SX.sym("C", n, nx)
    D = ca.SX.sym("D", n, n)
    w = ca.SX.sym("w")
    Z = ca.solve(A2 + w**2 * ca.SX.eye(nx), B)
    S_re = D - C @ (A @ Z)
    S_im = -w * (C @ Z)
    return ca.Function("sensitivity_diagonal", [A2, A, B, C, D, w], [ca.diag(S_re), ca.diag(S_im)])


def linearised_loop(problem: Any, slices: dict[str, slice], what: Sequence[str]) -> LinearisedLoop:
    """The :class:`LinearisedLoop` of a problem's arm and exact controller, for the loop
    whose parameter vector is laid out by ``slices``; ``what`` names the requirements
    that need it (a sampled controller's problem is refused, naming them)."""
    if problem.sample_time is not None:
        raise ValueError(
            f"requirements {', '.join(what)}: the NLP's margin rows are for continuous-time "
            f"controllers, got sample_time = {problem.sample_time!r} s (check a sampled "
            "controller's margins with controlarm.loop_margins instead)"
        )
    ctrl = problem.controller_for()
    cb = compile_system(ctrl)
    ab = compile_system(problem.arm)
    n = problem.arm.n_links
    missing = [k for k in ab.param_keys if k not in slices]
    if missing:
        raise ValueError(f"the loop's parameter vector has no slot for the arm's {missing}")
    return LinearisedLoop(
        problem.arm,
        ab,
        cb,
        dict(slices),
        cb.param_vector({}),
        problem.requirements.tau_limits(n),
    )
