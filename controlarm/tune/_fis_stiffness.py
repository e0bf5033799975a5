r"""The FIS stage's stiffness rows: the loop at rest stays within the NLP's RK4.

The NLP integrates the loop with RK4 at a fixed step ``dt`` (1 ms by default). A FIS
whose surface steepens makes the loop stiff: at rest its linearisation

.. math::

    \dot x = A x, \qquad A = \begin{pmatrix} 0 & I \\ A_{21} & A_{22} \end{pmatrix},
    \qquad A_{21} = -M^{-1} (K + G_q), \quad A_{22} = -M^{-1} (D + F),

(``K`` and ``D`` the controller's stiffness and damping, ``k_i = k_{u,i} k_{p,i}
\partial u / \partial x_1`` and ``d_i = k_{u,i} k_{d,i} \partial u / \partial x_2``
with the FIS's slopes where it rests, ``G_q`` the gravity's and ``F`` the friction's
Jacobians) has eigenvalues whose ``|lambda| dt`` may pass RK4's stability limit (2.785
on the negative real axis, 2.83 on the imaginary one). There the NLP's model of the
loop diverges where the exact check's CVODES does not, and IPOPT sees an exploding
model: its sensitivities overflow and it stops with ``Invalid_Number_Detected``.

A row per joint ``i`` and pose bounds every eigenvalue: for an eigenvector ``(v,
lambda v)``, the entry ``i`` of largest ``|v_i|`` gives ``|lambda|^2 <= b_i + |lambda|
a_i`` with ``a_i = sum_j |A22_ij|`` and ``b_i = sum_j |A21_ij|`` (Gershgorin's
argument on the quadratic eigenvalue problem ``lambda^2 v = A21 v + lambda A22 v``), so

.. math::

    |\lambda| \le \max_i r_i, \qquad r_i = a_i / 2 + \sqrt{a_i^2 / 4 + b_i},

and the rows are ``r_i dt - 2.5 <= 0`` (:data:`RK4_LIMIT`, inside RK4's region in every
direction of the left half plane, with room for the arms the robust rounds add). They
are smooth in the decision variables where the FIS is (``|.|`` smoothed by
``sqrt(x^2 + eps^2)``, ``eps`` :data:`_EPS`). The linearisation is the exact loop's
(:meth:`~controlarm.tune._linear_loop.LinearisedLoop.closed_loop_function`: the arm
holding its gravity at the pose, the controller at its rest there), on the problem's
arm, at each scenario's end pose: where the loop stays, for most of the NLP's window,
so where an RK4 step outside its stability region compounds the sensitivities over
thousands of steps (the transient passes in a few hundred; at its start pose, where
the loop does not rest, its linearisation at rest is no measure of it, and a row there
bound first in a measured run, at a point the loop never rests at).

Only a problem that tunes a FIS gets these rows (:func:`with_stiffness_rows`, called by
the FIS stage), and not with a sample time (the sampled loop has its own stability
rows): every other NLP is built, and cached, as before.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from ..blocks import compile_system
from ._linear_loop import LinearisedLoop
from ._nlp import ShootingNLP

__all__ = ["RK4_BARRIER", "RK4_LIMIT", "rest_poses", "stiffness_bound", "with_stiffness_rows"]

RK4_LIMIT = 2.5
"""The bound on ``|lambda| dt`` of the loop at rest that the FIS stage's rows keep."""

RK4_BARRIER = 2.75
"""Beyond it (``max r_i dt``) the NLP's objective is NaN, so IPOPT's line search cuts back
a trial step there: its model of the loop would diverge (RK4's real limit is 2.785)."""

_EPS = 1e-6  # 1/s^2 or 1/s: |x| ~ sqrt(x^2 + eps^2), far below any entry that matters


def rest_poses(problem: Any) -> np.ndarray:
    """The poses where the stiffness rows linearise the loop: where each scenario comes
    to rest (a step's ``initial + amplitude``), distinct, shape ``(K, n)``."""
    poses: list[tuple[float, ...]] = []
    for sc in problem.scenarios:
        end = np.asarray(sc.initial, float) + np.asarray(sc.amplitude, float)
        key = tuple(float(v) for v in end)
        if key not in poses:
            poses.append(key)
    return np.array(poses, float)


def _loop(problem: Any) -> tuple[LinearisedLoop, np.ndarray]:
    """The exact loop of ``problem`` to linearise, and its arm's parameter vector."""
    ctrl = problem.controller_for()
    cb, ab = compile_system(ctrl), compile_system(problem.arm)
    if cb.nstates:
        raise ValueError(
            f"the stiffness rows need a controller without states, got {ctrl.name!r} "
            f"with {cb.nstates}"
        )
    n = problem.arm.n_links
    loop = LinearisedLoop(
        problem.arm, ab, cb, {}, cb.param_vector({}), problem.requirements.tau_limits(n)
    )
    return loop, ab.param_vector({})


def _controller_vector(loop: LinearisedLoop, name: str, gains: dict[str, Any]) -> Any:
    """The controller's parameter vector with ``gains`` (``"kp"``, ..., ``"fis"``) in
    their slots, the block's defaults elsewhere."""
    parts = []
    for key, sl in loop.ctrl_block.param_slices().items():
        own = key.removeprefix(f"{name}.")
        parts.append(ca.vec(gains[own]) if own in gains else ca.DM(loop.ctrl_defaults[sl]))
    return ca.vertcat(*parts)


def stiffness_bound(problem: Any, gains: dict[str, Any], poses: np.ndarray | None = None) -> Any:
    """Per pose and joint, the bound ``r_i`` (1/s) on the loop's eigenvalues at rest.

    Parameters
    ----------
    problem : TuningProblem
        A problem whose controller has no states (the fuzzy PD).
    gains : dict
        The controller's gains and ``"fis"``, numbers or CasADi expressions.
    poses : ndarray (K, n), optional
        Where (default :func:`rest_poses`).

    Returns
    -------
    casadi.MX or casadi.DM
        ``(n K, 1)``: pose by pose, joint by joint; ``max r_i`` bounds ``|lambda|`` of
        every eigenvalue of the loop linearised at rest at that pose.
    """
    loop, pa = _loop(problem)
    poses = rest_poses(problem) if poses is None else np.atleast_2d(poses)
    n = problem.arm.n_links
    if poses.shape[1] != n:
        raise ValueError(f"poses must have {n} columns, got shape {poses.shape}")
    symbolic = any(isinstance(v, ca.MX) for v in gains.values())
    pc = _controller_vector(loop, problem.controller_for().name, gains)
    pc = pc if symbolic else ca.DM(ca.evalf(pc))
    at_rest = loop.closed_loop_function()
    out = []
    for q in poses:
        A = at_rest(ca.DM(pa), pc, ca.DM(q))[0]
        a = ca.sum2(ca.sqrt(A[n:, n:] ** 2 + _EPS**2))
        b = ca.sum2(ca.sqrt(A[n:, :n] ** 2 + _EPS**2))
        out.append(a / 2 + ca.sqrt(a**2 / 4 + b))
    return ca.vertcat(*out)


def with_stiffness_rows(nlp: ShootingNLP, problem: Any) -> ShootingNLP:
    """``nlp`` with the rows ``r_i dt - RK4_LIMIT <= 0`` appended (named ``"stiffness at
    rest Link i (pose k)"``), ``dt`` the shooting's step, and its objective NaN where
    ``max r_i dt`` passes :data:`RK4_BARRIER`; its ``evaluate`` rebuilt. A sampled
    controller's NLP is returned as it is: its loop holds the controller's output over
    the sample time, and its own stability rows (:func:`~._shooting.stability_row`)
    keep the sampled loop stable."""
    if problem.sample_time is not None:
        return nlp
    x = nlp.nlp["x"]
    r = stiffness_bound(problem, nlp.coding.symbolic(x))
    rows = r * nlp.step - RK4_LIMIT
    n, k = problem.arm.n_links, r.numel() // problem.arm.n_links
    names = [f"stiffness at rest Link {i + 1} (pose {p + 1})" for p in range(k) for i in range(n)]
    g = ca.vertcat(nlp.nlp["g"], rows)
    # IPOPT's iterates may break a row until it converges; the barrier keeps its trial
    # points where RK4 still follows the loop (between the row and RK4's own limit)
    f = nlp.nlp["f"] + ca.if_else(ca.mmax(r) * nlp.step <= RK4_BARRIER, 0.0, np.nan)
    inner = dict(nlp.nlp) | {"f": f, "g": g}
    evaluate = ca.Function("evaluate", [x, nlp.nlp["p"]], [f, g], ["x", "p"], ["f", "g"])
    return replace(
        nlp,
        nlp=inner,
        evaluate=evaluate,
        constraint_names=[*nlp.constraint_names, *names],
        lbg=np.r_[nlp.lbg, np.full(len(names), -np.inf)],
        merit_rows=np.r_[nlp.merit_rows, np.ones(len(names), bool)],
    )
