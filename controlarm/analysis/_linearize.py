"""Exact linearisation of controlarm systems from their CasADi definitions.

:func:`linearize` differentiates a block's CasADi expressions of
``(t, x, u, p)`` symbolically, so ``A``, ``B``, ``C``, ``D`` are exact to
rounding where ``control.linearize`` takes forward differences of step
``1e-6``. :func:`operating_point`: an arm at rest at a pose and the torque
that holds it; below, the linear loops of an arm and a controller at a pose.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from .._typing import ArmLike, ArrayLike
from .._validation import reject_unknown
from ..arm import as_arm
from ..blocks import CasadiIOSystem, SymbolicBlock, compile_system
from ..blocks._block import function_name
from ..controllers._discrete import DiscreteController, discretize
from ..simulation._hybrid import SampledLoop

__all__ = ["OperatingPoint", "linearize", "operating_point", "pose_grid"]


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """An arm at rest at a pose and the joint torque that holds it there.

    Parameters
    ----------
    q : ndarray (n,)
        The pose, joint angles in rad (m for a prismatic joint).
    x : ndarray (2n,)
        The arm's state at rest there, ``(q, 0)``, in its state order
        ``q[i]`` then ``qd[i]``.
    tau : ndarray (n,)
        The torque that holds the arm at rest, N m: ``g(q)``, the gravity
        torque (with a payload, its weight too).
    """

    q: np.ndarray
    x: np.ndarray
    tau: np.ndarray

    @property
    def u(self) -> np.ndarray:
        """The arm's input at the operating point (``tau``), as python-control names it."""
        return self.tau


@functools.lru_cache(maxsize=64)
def jacobian_function(block: SymbolicBlock) -> ca.Function:
    """``(t, x, u, p) -> (f, h, A, B, C, D)``: a block's functions and their exact Jacobians.

    ``f`` is the state derivative (or next state, for a block with ``dt``),
    ``h`` the output; ``A = df/dx``, ``B = df/du``, ``C = dh/dx``,
    ``D = dh/du``, from CasADi's symbolic differentiation of the block's own
    expressions.
    """
    update, out = (
        fn if fn.is_a("SXFunction") else fn.expand() for fn in (block.update, block.out)
    )
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", block.nstates)
    u = ca.SX.sym("u", block.ninputs)
    p = ca.SX.sym("p", block.nparams)
    f = update(t, x, u, p)
    h = out(t, x, u, p)
    outs = [f, h, ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(h, x), ca.jacobian(h, u)]
    return ca.Function(
        function_name(block.name, "jacobians"),
        [t, x, u, p],
        outs,
        ["t", "x", "u", "p"],
        ["f", "h", "A", "B", "C", "D"],
    )


def block_jacobians(
    block: SymbolicBlock, x: np.ndarray, u: np.ndarray, p: np.ndarray, t: float = 0.0
) -> tuple[np.ndarray, ...]:
    """``f, h, A, B, C, D`` of a block at a point, as float arrays (shapes kept when empty)."""
    out = jacobian_function(block)(t, x, u, p)
    f, h = (np.asarray(v, dtype=float).reshape(-1) for v in out[:2])
    nx, nu, ny = block.nstates, block.ninputs, block.noutputs
    shapes = ((nx, nx), (nx, nu), (ny, nx), (ny, nu))
    mats = tuple(
        np.asarray(v, dtype=float).reshape(s) for v, s in zip(out[2:], shapes, strict=True)
    )
    return (f, h, *mats)


@functools.lru_cache(maxsize=16)
def linear_sampled_block(controller: DiscreteController) -> SymbolicBlock:
    """The sampled law of ``controller`` without its encoder quantiser (see :func:`linearize`)."""
    if controller.quantization is None:
        return controller.sampled_block
    keep = {k: getattr(controller, k) for k in ("integrator", "delay", "velocity_cutoff")}
    return discretize(controller.continuous, controller.dt, **keep).sampled_block


def system_block(system: Any) -> tuple[SymbolicBlock, float | None]:
    """The symbolic block of a controlarm system and its sample time (None: continuous)."""
    if isinstance(system, DiscreteController):
        return linear_sampled_block(system), float(system.dt)
    if isinstance(system, CasadiIOSystem | ct.InterconnectedSystem):
        return compile_system(system), None
    raise TypeError(
        "system must be a controlarm system (an arm, a controller, a closed loop or a "
        f"sampled loop), got {type(system).__name__}"
    )


def as_vector(name: str, value: ArrayLike, size: int, what: str) -> np.ndarray:
    """``value`` as a finite float vector of ``size`` entries (a scalar is broadcast)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers ({size} {what}), got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
    if arr.shape != (size,):
        raise ValueError(f"{name} must have {size} entries ({what}), got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def block_params(block: SymbolicBlock, params: Mapping[str, Any] | None) -> np.ndarray:
    """The block's parameter vector from its defaults and ``params`` (unknown keys refused)."""
    if params is not None and not isinstance(params, Mapping):
        raise TypeError(f"params must be a dict keyed as the system's params, got {params!r}")
    return block.param_vector(dict(params or {}), strict=True)


def _state_space(
    mats: tuple[np.ndarray, ...], dt: float | None, labels: tuple[Any, Any, Any], name: str
) -> ct.StateSpace:
    inputs, outputs, states = (list(v) for v in labels)
    return ct.ss(
        *mats, 0 if dt is None else dt, inputs=inputs, outputs=outputs, states=states, name=name
    )


def linearize(
    system: ct.InputOutputSystem | SampledLoop,
    x0: ArrayLike,
    u0: ArrayLike,
    *,
    params: Mapping[str, Any] | None = None,
    t: float = 0.0,
    name: str | None = None,
) -> ct.StateSpace:
    r"""Linearise a controlarm system at a point with CasADi's exact Jacobians.

    For a continuous-time system ``xdot = f(t, x, u, p)``, ``y = h(t, x, u, p)``
    the result is ``A = df/dx``, ``B = df/du``, ``C = dh/dx``, ``D = dh/du`` at
    ``(t, x0, u0)``, differentiated symbolically from the block's own CasADi
    expressions (no finite differences, no twin of the model). A sampled
    controller (``dt=``) gives the discrete-time linearisation of its law per
    sample, ``x_{k+1} = A x_k + B u_k``, with its ``dt``; its encoder
    quantiser, whose derivative is zero almost everywhere, is taken as its
    unit-gain average (the law without quantisation). A sampled loop
    (:func:`~controlarm.closed_loop` of a sampled controller) gives the
    discrete-time loop at the controller's sample instants: the arm's
    linearisation sampled with a zero-order hold (``control.sample_system``,
    exact for a torque held over the sample) in feedback with the
    controller's; this holds at an equilibrium only (the arm at rest under
    the held torque), which is checked.

    Parameters
    ----------
    system : PlanarArm, ControllerIOSystem, DiscreteController, ClosedLoop or SampledLoop
        Any controlarm system: an arm, a controller, a closed loop, a
        ``control.interconnect`` diagram of controlarm blocks.
    x0 : array_like
        State, in the system's state order (``system.state_labels``); a
        scalar is broadcast.
    u0 : array_like
        Input, in the system's input order; a scalar is broadcast.
    params : dict, optional
        Parameter values keyed as python-control sees them (``"arm.m"``,
        ``"pd.kp"``); the others keep their defaults. An unknown key is an
        error.
    t : float
        Time, s (as in ``control.linearize``; controlarm blocks ignore it).
    name : str, optional
        Name of the result; default ``"<system name>$linearized"``, as
        python-control names it.

    Returns
    -------
    control.StateSpace
        In the system's own state order, with its input, output and state
        labels; ``dt`` 0 (continuous) or the sample time.

    Raises
    ------
    TypeError
        For a system without a symbolic definition.
    ValueError
        For a wrong-sized or non-finite ``x0`` or ``u0``, an unknown
        parameter key, a sampled loop away from equilibrium.

    Examples
    --------
    >>> import numpy as np
    >>> import controlarm
    >>> from controlarm.analysis import linearize, operating_point
    >>> arm = controlarm.planar_arm()
    >>> op = operating_point(arm, [0.0, 0.0, 0.0])
    >>> lin = linearize(arm, op.x, op.tau)
    >>> lin.state_labels[:2], lin.input_labels[0], lin.isctime()
    (['q[0]', 'q[1]'], 'tau[0]', True)
    >>> np.allclose(lin.A[:3, 3:], np.eye(3))
    True
    """
    name = f"{system.name}$linearized" if name is None else name
    if isinstance(system, SampledLoop):
        return _linearize_sampled_loop(system, x0, u0, params, name)
    block, dt = system_block(system)
    x = as_vector("x0", x0, block.nstates, "one per state")
    u = as_vector("u0", u0, block.ninputs, "one per input")
    p = block_params(block, params)
    _, _, *mats = block_jacobians(block, x, u, p, float(t))
    return _state_space(tuple(mats), dt, (block.inputs, block.outputs, block.states), name)


def _linearize_sampled_loop(
    loop: SampledLoop,
    x0: ArrayLike,
    u0: ArrayLike,
    params: Mapping[str, Any] | None,
    name: str,
) -> ct.StateSpace:
    """The sampled loop at an equilibrium: ZOH arm in feedback with the controller's law."""
    if params:
        reject_unknown("parameter key", params, loop.params)
    x = as_vector("x0", x0, loop.nstates, "one per state: the arm's, then the controller's")
    r = as_vector("u0", u0, loop.ninputs, "one per input")
    ab = loop.arm_block
    cb = linear_sampled_block(loop.controller)
    pa = ab.param_vector(params, strict=False)
    pc = cb.param_vector(params, strict=False)
    xa, xc = x[: ab.nstates], x[ab.nstates :]
    ya = block_jacobians(ab, xa, np.zeros(ab.ninputs), pa)[1]
    m = np.array([r[loop.external.index(s)] if s in loop.external else 0.0 for s in cb.inputs])
    for j, s in enumerate(cb.inputs):
        if s in ab.outputs:
            m[j] = ya[ab.outputs.index(s)]
    _, tau, *ctrl = block_jacobians(cb, xc, m, pc)
    tau = tau + r[len(loop.external) :] if loop.disturbance else tau  # d[i]: held at the arm
    fa, _, *arm = block_jacobians(ab, xa, tau, pa)
    scale = 1.0 + float(np.max(np.abs(tau), initial=0.0))
    if np.max(np.abs(fa), initial=0.0) > 1e-8 * scale:
        raise ValueError(
            f"a sampled loop is linearised at an equilibrium only: at x0 with the held torque "
            f"{tau.tolist()} the arm's state derivative is {fa.tolist()}, not 0"
        )
    dt = loop.dt
    arm_c = _state_space(tuple(arm), None, (ab.inputs, ab.outputs, ab.states), "a")
    arm_d = ct.sample_system(arm_c, dt, method="zoh", name="a")
    ctrl_d = _state_space(tuple(ctrl), dt, (cb.inputs, cb.outputs, cb.states), "c")
    taus = [f"tau[{i}]" for i in range(loop.n_links)]
    sys = ct.interconnect(
        [arm_d, ctrl_d],
        connections=[[f"a.{s}", f"c.{s}"] for s in taus]
        + [[f"c.{s}", f"a.{s}"] for s in cb.inputs if s in ab.outputs],
        inplist=[f"c.{s}" for s in loop.external]
        + ([f"a.{s}" for s in taus] if loop.disturbance else []),
        outlist=[f"a.{s}" for s in loop.output_labels[: 2 * loop.n_links]]
        + [f"c.{s}" for s in taus],
    )
    return ct.ss(
        sys.A,
        sys.B,
        sys.C,
        sys.D,
        dt,
        inputs=list(loop.input_labels),
        outputs=list(loop.output_labels),
        states=list(loop.state_labels),
        name=name,
    )


def operating_point(
    arm: ArmLike, q: ArrayLike, *, params: Mapping[str, Any] | None = None
) -> OperatingPoint:
    r"""The arm at rest at pose ``q`` and the torque that holds it there.

    At rest (``qd = 0``, ``qdd = 0``) the equations of motion reduce to
    ``tau = g(q)``; the torque is found from the arm's own block, which is
    affine in ``tau``: with ``f(tau)`` the joint accelerations at ``(q, 0)``,
    ``tau = -(df/dtau)^{-1} f(0)``, so it is the gravity torque of whatever
    model the arm carries (payload included), with ``params`` applied.

    Parameters
    ----------
    arm : PlanarArm, UrdfArm or ArmParams
        The arm (a planar arm's parameters are built with
        :func:`~controlarm.planar_arm`).
    q : array_like (n,)
        The pose, rad (a scalar is broadcast to every joint).
    params : dict, optional
        The arm's parameter values keyed ``"<arm name>.<key>"``.

    Returns
    -------
    OperatingPoint
        ``q``, the state ``x = (q, 0)`` and the holding torque ``tau``
        (also ``u``), N m.

    Raises
    ------
    ValueError
        For a pose of the wrong size or not finite, an unknown parameter key.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.analysis import operating_point
    >>> op = operating_point(controlarm.planar_arm(), [0.0, 0.0, 0.0])
    >>> op.x.tolist(), op.tau.round(3).tolist()
    ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [29.43, 14.715, 4.905])
    """
    arm = as_arm(arm)
    block = compile_system(arm)
    n = block.ninputs
    pose = as_vector("q", q, n, "one angle per joint")
    x = np.concatenate([pose, np.zeros(block.nstates - n)])
    p = block_params(block, params)
    f, _, _, B, _, _ = block_jacobians(block, x, np.zeros(n), p)
    acc = slice(block.nstates - n, block.nstates)  # the accelerations, after the positions
    tau = -np.linalg.solve(B[acc], f[acc])
    for arr in (pose, x, tau):
        arr.flags.writeable = False
    return OperatingPoint(pose, x, tau)


@dataclass(frozen=True, eq=False)
class ControllerRest:
    """A controller at rest holding the arm: its state, its input, whether it holds."""

    x: np.ndarray  # the controller's state
    m: np.ndarray  # its input (q_ref..., q, qd) in its input order
    reference: np.ndarray  # q_ref
    held: bool  # whether the torque it gives at rest is the holding torque


def controller_rest(
    block: SymbolicBlock, discrete: bool, op: OperatingPoint, p: np.ndarray
) -> ControllerRest:
    r"""The controller's state and reference that hold the arm at rest at ``op``.

    The controller must give ``op.tau`` with its states at rest (``xdot = 0``
    or ``x_{k+1} = x_k``): first with ``q_ref = q`` (an integrator or a
    feed-forward supplies it), else with the reference moved too (a PD's
    steady offset; see :func:`~controlarm.analysis.loop_margins`).
    Gauss-Newton on the exact Jacobians, minimum-norm steps from
    ``(x = 0, q_ref = q)``; ``held`` is False when no rest is found (a torque
    limit below ``g(q)``, a saturated fuzzy output).
    """
    n = op.q.size
    labels = list(block.inputs)
    ref = [labels.index(f"q_ref[{i}]") for i in range(n)]
    m = np.zeros(block.ninputs)
    for i in range(n):
        m[labels.index(f"q[{i}]")] = op.q[i]  # qd, qd_ref, qdd_ref stay 0: at rest
    m[ref] = op.q
    x = np.zeros(block.nstates)
    tol = 1e-9 * (1.0 + float(np.max(np.abs(op.tau))))
    for free in (False, True):
        for _ in range(50):
            f, h, A, B, C, D = block_jacobians(block, x, m, p)
            res = np.concatenate([f - x if discrete else f, h - op.tau])
            if np.max(np.abs(res), initial=0.0) <= tol:
                return ControllerRest(x, m, m[ref].copy(), True)
            cols = [np.vstack([A - np.eye(x.size) if discrete else A, C])]
            if free:
                cols.append(np.vstack([B[:, ref], D[:, ref]]))
            jac = np.hstack(cols)
            if jac.shape[1] == 0:
                break
            step = np.linalg.lstsq(jac, -res, rcond=None)[0]
            if not np.all(np.isfinite(step)) or np.max(np.abs(step), initial=0.0) < 1e-15:
                break
            x = x + step[: x.size]
            if free:
                m[ref] = m[ref] + step[x.size :]
    return ControllerRest(x, m, m[ref].copy(), False)


# -- the linear loops of an arm and a controller at a pose ------------------------------

GRID_POINTS = 400  # frequency grid; the disk margins are then refined near their minimum


def frequency_grid(poles: np.ndarray, dt: float | None) -> np.ndarray:
    """A log grid two decades either side of the loop's natural frequencies (to Nyquist)."""
    mag = np.abs(poles if dt is None else np.log(poles.astype(complex) + 1e-300) / dt)
    mag = np.append(mag[mag > 1e-9], 1.0) if not np.any(mag > 1e-9) else mag[mag > 1e-9]
    lo, hi = 1e-2 * mag.min(), (1e2 * mag.max() if dt is None else math.pi / dt)
    lo = lo if dt is None else min(lo, hi / 1e4)
    return np.logspace(np.log10(lo), np.log10(hi), GRID_POINTS)


def frequency_response(sys: tuple, omega: np.ndarray, dt: float | None) -> np.ndarray:
    """Frequency response ``(len(omega), ny, nu)`` of ``(A, B, C, D)``."""
    A, B, C, D = sys
    s = 1j * omega if dt is None else np.exp(1j * omega * dt)
    eye, rhs = np.eye(A.shape[0]), np.broadcast_to(B, (s.size, *B.shape))
    try:
        X = np.linalg.solve(s[:, None, None] * eye - A, rhs)
    except np.linalg.LinAlgError:  # a frequency on a pole: just beside it (none at s = 0)
        X = np.linalg.solve((s * (1 + 1e-9j))[:, None, None] * eye - A, rhs)
    return C @ X + D


def pose_grid(
    arm: ArmLike,
    n_per_joint: int | Sequence[int],
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
) -> np.ndarray:
    """Poses on a regular grid over the joint ranges, one row per pose.

    Each joint's range is ``[lower, upper]``, by default the arm's joint
    limits (``arm.lower``, ``arm.upper``) where they are finite and
    ``[-pi, pi]`` where they are not (the planar arm has none: every angle
    of a revolute joint is then covered, both ends included).

    Parameters
    ----------
    arm : PlanarArm, UrdfArm or ArmParams
        The arm.
    n_per_joint : int or sequence of int
        Grid points per joint (at least 1; 1 gives the middle of the range).
    lower, upper : array_like, optional
        The ranges, rad, one entry per joint (or a scalar for all).

    Returns
    -------
    ndarray (m, n)
        ``m = prod(n_per_joint)`` poses, the last joint varying fastest.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.analysis import pose_grid
    >>> pose_grid(controlarm.planar_arm(), 3).shape
    (27, 3)
    >>> pose_grid(controlarm.planar_arm(), [2, 1, 1], lower=-1, upper=1).tolist()
    [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    """
    arm = as_arm(arm)
    n = arm.n_links
    counts = np.broadcast_to(np.asarray(n_per_joint), (n,)) if np.ndim(n_per_joint) < 2 else None
    if counts is None or not all(isinstance(c, int | np.integer) and c >= 1 for c in counts):
        raise ValueError(
            f"n_per_joint must be a positive integer or {n} of them, got {n_per_joint!r}"
        )
    bounds = []
    for label, given, default in (("lower", lower, -math.pi), ("upper", upper, math.pi)):
        own = np.asarray(getattr(arm, label, np.full(n, np.inf)), dtype=float)
        value = np.where(np.isfinite(own), own, default) if given is None else given
        value = np.broadcast_to(np.asarray(value, dtype=float), (n,))
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{label} must be finite, got {value.tolist()}")
        bounds.append(value)
    lo, hi = bounds
    if np.any(hi < lo):
        raise ValueError(f"upper must not be below lower, got {lo.tolist()} and {hi.tolist()}")
    axes = [
        np.array([(a + b) / 2]) if c == 1 else np.linspace(a, b, int(c))
        for a, b, c in zip(lo, hi, counts, strict=True)
    ]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n)


def as_poses(arm: Any, poses: Any) -> np.ndarray:
    n = arm.n_links
    if isinstance(poses, int | np.integer) or (
        np.ndim(poses) == 1 and np.size(poses) == n and np.asarray(poses).dtype.kind in "iu"
    ):
        return pose_grid(arm, poses)
    arr = np.asarray(poses, dtype=float)
    arr = arr.reshape(1, -1) if arr.ndim == 1 else arr
    if arr.ndim != 2 or arr.shape[1] != n or arr.shape[0] == 0:
        raise ValueError(
            f"poses must be an (m, {n}) array of joint angles or a grid count per joint, "
            f"got shape {np.shape(poses)}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("poses must be finite")
    return arr


def series(plant: Sequence[np.ndarray], ctrl: Sequence[np.ndarray], cols: list[int]) -> tuple:
    """``G = K_y P``: from the plant's torque input to the controller's torque output.

    ``plant`` maps the torques to the measured outputs, in the order of the
    controller's inputs ``cols`` (its references are held: not in ``G``).
    """
    Ap, Bp, Cp, Dp = plant
    Ac, Bc, Cc, Dc = ctrl
    Bc, Dc = Bc[:, cols], Dc[:, cols]
    nx, nc = Ap.shape[0], Ac.shape[0]
    A = np.block([[Ap, np.zeros((nx, nc))], [Bc @ Cp, Ac]])
    B = np.vstack([Bp, Bc @ Dp])
    C = np.hstack([Dc @ Cp, Cc])
    return A, B, C, Dc @ Dp


def broken_loop(G: tuple, i: int) -> tuple:
    """``L_i = -(v_i -> tau_i)`` with every other channel closed (``v_j = tau_j``)."""
    A, B, C, D = G
    n = D.shape[0]
    J = [j for j in range(n) if j != i]
    M = np.linalg.inv(np.eye(len(J)) - D[np.ix_(J, J)])
    BJ, CJ = B[:, J], C[J]
    Dji, Dij = D[np.ix_(J, [i])], D[np.ix_([i], J)]
    Ai = A + BJ @ M @ CJ
    Bi = B[:, [i]] + BJ @ M @ Dji
    Ci = C[[i]] + Dij @ M @ CJ
    Di = D[np.ix_([i], [i])] + Dij @ M @ Dji
    return Ai, Bi, -Ci, -Di


def closed_poles(G: tuple) -> np.ndarray:
    A, B, C, D = G
    return np.linalg.eigvals(A + B @ np.linalg.solve(np.eye(D.shape[0]) - D, C))


def is_stable(poles: np.ndarray, dt: float | None) -> bool:
    rate = poles.real if dt is None else np.abs(poles) - 1  # < 0: a decaying mode
    return bool(np.all(rate < (-1e-9 if dt is None else -1e-12)))


def split_params(
    params: Mapping[str, Any] | None, arm_keys: Sequence[str], ctrl_keys: Sequence[str]
) -> tuple[dict[str, Any], dict[str, Any]]:
    params = dict(params or {})
    reject_unknown("parameter key", params, [*arm_keys, *ctrl_keys])
    return (
        {k: v for k, v in params.items() if k in arm_keys},
        {k: v for k, v in params.items() if k in ctrl_keys},
    )


@dataclass(frozen=True, eq=False)
class LinearLoop:
    """An arm and a controller linearised at rest at a pose.

    ``G = (A, B, C, D)``: from a torque injected at the plant input to the
    controller's (references held); ``v = tau`` closes it, ``L_in = -G``; None
    when the controller cannot hold the pose."""

    op: OperatingPoint
    rest: ControllerRest
    G: tuple | None
    dt: float | None


def linear_loop(
    arm: Any, blocks: tuple, dt: float | None, q: np.ndarray, params: tuple
) -> LinearLoop:
    """The loop of ``arm`` (block ``blocks[0]``) and a controller (``blocks[1]``) at pose ``q``.

    ``params``: the arm's parameter dict, the arm's and the controller's
    parameter vectors. A sampled controller (``dt``) gets the arm sampled
    with a zero-order hold (``control.sample_system``).
    """
    (ab, cb), (arm_params, pa, pc) = blocks, params
    op = operating_point(arm, q, params=arm_params)
    rest = controller_rest(cb, dt is not None, op, pc)
    if not rest.held:
        return LinearLoop(op, rest, None, dt)
    _, _, *plant = block_jacobians(ab, op.x, op.tau, pa)
    if dt is not None:  # the torque held over the sample: zero-order hold
        zoh = ct.sample_system(ct.ss(*plant), dt, method="zoh")
        plant = [zoh.A, zoh.B, zoh.C, zoh.D]
    _, _, *ctrl = block_jacobians(cb, rest.x, rest.m, pc)
    cols = [j for j, s in enumerate(cb.inputs) if s in ab.outputs]
    rows = [ab.outputs.index(cb.inputs[j]) for j in cols]
    G = series((plant[0], plant[1], plant[2][rows], plant[3][rows]), ctrl, cols)
    return LinearLoop(op, rest, G, dt)
