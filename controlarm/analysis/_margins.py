r"""Stability margins of each joint loop across the workspace.

:func:`loop_margins` linearises the arm and the controller exactly at rest at
each pose and breaks the loop at one joint's torque input, the other loops
closed; of that loop ``L_i`` (negative feedback) it gives the gain and phase
margins as ``control.stability_margins`` defines them
(:func:`classical_margins`), the balanced disk margin as
``control.disk_margins`` does (:func:`disk_margin`), and per pose the
multi-loop disk margin at the plant input, every joint perturbed at once
(:func:`multiloop_disk_margin`): at most the smallest loop-at-a-time one,
since joints that each tolerate a perturbation alone may not together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import control as ct
import numpy as np
from scipy.optimize import brentq

from .._typing import ArmLike, ArrayLike
from ..arm import as_arm
from ..blocks import compile_system
from ._frequency import mu_scaled, sensitivity, worst_mu
from ._linearize import (
    GRID_POINTS,
    as_poses,
    broken_loop,
    closed_poles,
    frequency_grid,
    frequency_response,
    is_stable,
    linear_loop,
    split_params,
    system_block,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ClassicalMargins", "LoopMargins", "classical_margins", "disk_margin"]
__all__ += ["loop_margins", "margins_table", "multiloop_disk_margin", "plot_margins"]


@dataclass(frozen=True, eq=False)
class LoopMargins:
    """The margins of one joint's loop at one pose (see :func:`loop_margins`).

    Parameters
    ----------
    joint : int
        The joint whose torque input the loop is broken at, 0-based.
    pose : ndarray (n,)
        The joint angles, rad.
    reference : ndarray (n,)
        The reference holding the arm there (the pose, or a PD's offset from it).
    gain_margin, phase_margin, gain_crossover, phase_crossover : float
        dB, deg, rad/s, rad/s: :class:`ClassicalMargins` of the loop.
    disk_margin : float
        The balanced disk margin ``alpha`` of this loop (0 if the loop is unstable).
    input_disk_margin : float
        The multi-loop disk margin at the plant input, every joint perturbed
        at once; the same for every joint at a pose (0 if unstable, NaN with
        ``multiloop=False``).
    stable : bool
        Whether the closed loop is stable at the pose.
    held : bool
        Whether the controller can hold the arm at rest at the pose (if not,
        every margin is NaN).
    loop : control.StateSpace or None
        The broken loop ``L_i`` (negative feedback), continuous or with the
        controller's ``dt``.
    """

    joint: int
    pose: np.ndarray
    reference: np.ndarray
    gain_margin: float
    phase_margin: float
    gain_crossover: float
    phase_crossover: float
    disk_margin: float
    input_disk_margin: float
    stable: bool
    held: bool
    loop: ct.StateSpace | None = field(default=None, repr=False)


def _at_zero(fn: Any) -> float:
    """``fn`` at ``w = 0`` (the grid's end), or ``inf`` at a pole there (an integrator)."""
    try:
        with np.errstate(all="ignore"):
            value = float(fn(np.zeros(1))[0])
    except np.linalg.LinAlgError:
        return math.inf
    return value if math.isfinite(value) else math.inf


def _refined_min(fn: Any, omega: np.ndarray, rounds: int = 3) -> float:
    """The minimum of ``fn`` over the grid and ``w = 0``, refined between grid neighbours."""
    values = fn(omega)
    best = min(float(np.min(values)), _at_zero(fn))
    for _ in range(rounds):
        k = int(np.argmin(values))
        omega = np.geomspace(omega[max(k - 1, 0)], omega[min(k + 1, omega.size - 1)], 41)
        values = fn(omega)
        best = min(best, float(np.min(values)))
    return best


def disk_margin(loop: ct.LTI, *, omega: ArrayLike | None = None) -> float:
    r"""The balanced (skew 0) disk margin of a SISO loop, refined in frequency.

    ``alpha = min_w 2 |1 + L(jw)| / |1 - L(jw)| = 1 / max_w |S - 1/2|``,
    ``S = 1 / (1 + L)``, as ``control.disk_margins(L, omega, skew=0)`` defines
    it (Seiler, Packard and Gahinet 2020): gain factors in
    ``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]`` together with phase
    changes up to ``2 atan(alpha / 2)`` keep the loop stable. The grid's
    minimum is refined between its neighbours, ``w = 0`` included;
    meaningful for a stable closed loop only.

    Parameters
    ----------
    loop : control.StateSpace or control.TransferFunction
        The loop transfer function ``L`` (negative feedback), SISO,
        continuous or discrete.
    omega : array_like, optional
        Frequency grid, rad/s; default from the loop's poles (two decades
        beyond them, to the Nyquist frequency in discrete time).

    Returns
    -------
    float
        ``alpha`` (``alpha -> 2`` where ``|L| -> 0``).

    Examples
    --------
    >>> import control as ct
    >>> from controlarm.analysis import disk_margin
    >>> round(disk_margin(ct.tf(25, [1, 10, 10, 10])), 3)
    0.458
    """
    mats, dt = _siso(loop)
    if omega is None:  # the closed loop's poles
        A, B, C, D = mats
        omega = frequency_grid(np.linalg.eigvals(A - B @ C / (1 + D[0, 0])), dt)

    def alpha(w: np.ndarray) -> np.ndarray:
        L = frequency_response(mats, w, dt)[:, 0, 0]
        with np.errstate(divide="ignore"):
            return 2 * np.abs(1 + L) / np.abs(1 - L)

    return _refined_min(alpha, np.asarray(omega, dtype=float))


class ClassicalMargins(NamedTuple):
    """Gain and phase margins of a SISO loop and their frequencies (:func:`classical_margins`).

    Parameters
    ----------
    gain_margin : float
        dB; ``inf`` without a phase crossover; negative: a gain decrease margin.
    phase_margin : float
        Degrees; ``inf`` without a gain crossover.
    gain_crossover, phase_crossover : float
        rad/s: where ``|L| = 1`` (phase margin) and where ``L`` crosses the
        negative real axis (gain margin); NaN if there is none.
    """

    gain_margin: float
    phase_margin: float
    gain_crossover: float
    phase_crossover: float


def _siso(loop: ct.LTI) -> tuple[tuple[np.ndarray, ...], float | None]:
    sys = ct.ss(loop)
    if not sys.issiso():
        raise ValueError(f"loop must be SISO, got {sys.noutputs} outputs x {sys.ninputs} inputs")
    mats = tuple(np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    return mats, (None if sys.isctime() else float(sys.dt))


def _value(mats: tuple, dt: float | None, w: float) -> complex:
    """``L`` at one frequency; NaN at a pole (an integrator at 0, or ``|L| > 1e10``: a
    stiffness of rounding size, as gravity's at ``q = pi``, is none)."""
    try:
        with np.errstate(all="ignore"):
            v = complex(frequency_response(mats, np.array([w]), dt)[0, 0, 0])
    except np.linalg.LinAlgError:
        return complex(math.nan, math.nan)
    return v if abs(v) < 1e10 else complex(math.nan, math.nan)


def _crossings(g: Any, omega: np.ndarray) -> list[float]:
    """Roots of ``g`` between the grid's sign changes, refined by Brent's method."""
    values = g(omega)
    roots = [float(w) for w, v in zip(omega, values, strict=True) if v == 0]
    for k in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]:
        roots.append(brentq(lambda w: float(g(np.array([w]))[0]), omega[k], omega[k + 1]))
    return sorted(roots)


def _crossing_grid(mats: tuple, dt: float | None) -> np.ndarray:
    """A dense log grid over the loop's dynamics, to where ``|L|`` has fallen below 1."""
    omega = frequency_grid(np.linalg.eigvals(mats[0]), dt)
    lo, hi = omega[0], omega[-1]
    if dt is None:
        while abs(_value(mats, dt, hi)) >= 0.5 and hi < 1e9:
            hi *= 10.0
    return np.geomspace(lo, hi, 4 * GRID_POINTS)


def classical_margins(loop: ct.LTI, *, omega: ArrayLike | None = None) -> ClassicalMargins:
    r"""Gain and phase margins of a SISO loop, as ``control.stability_margins`` defines them.

    Among the frequencies where ``L(jw)`` crosses the negative real axis
    (``w = 0`` and, in discrete time, the Nyquist frequency included) the
    gain margin is the ``1 / |L|`` closest to 1 in ratio; among those where
    ``|L| = 1`` the phase margin is the ``angle(L) + 180`` deg smallest in
    magnitude (``control.stability_margins``' definitions). The crossings
    come from the exact state-space frequency response on a dense grid,
    refined by Brent's method (python-control's polynomial roots lose them
    for high-order discrete-time loops with poles near ``z = 1``).

    Parameters
    ----------
    loop : control.StateSpace or control.TransferFunction
        The loop ``L`` (negative feedback), SISO, continuous or discrete.
    omega : array_like, optional
        Grid to look for crossings on, rad/s; default dense, over the loop's
        poles, to where ``|L| < 1`` (to Nyquist in discrete time).

    Returns
    -------
    ClassicalMargins
        ``inf`` margins and NaN frequencies where there is no crossing.

    Examples
    --------
    >>> import control as ct
    >>> from controlarm.analysis import classical_margins
    >>> m = classical_margins(ct.tf(1, [1, 2, 3, 4]))  # python-control's margin test
    >>> round(m.gain_margin, 3), round(m.phase_crossover, 4)
    (6.021, 1.7321)
    """
    mats, dt = _siso(loop)
    grid = _crossing_grid(mats, dt) if omega is None else np.asarray(omega, dtype=float)
    response = lambda w: frequency_response(mats, w, dt)[:, 0, 0]  # noqa: E731
    ends = [0.0] + ([math.pi / dt] if dt is not None else [])  # L is real there
    w180 = _crossings(lambda w: response(w).imag, grid) + ends
    w180 = [w for w in w180 if _value(mats, dt, w).real < 0]
    gm, wpc = math.inf, math.nan
    if w180:
        gains = np.array([1.0 / abs(_value(mats, dt, w)) for w in w180])
        k = int(np.argmin(np.abs(np.log(gains))))
        gm, wpc = float(20 * np.log10(gains[k])), float(w180[k])
    wc = _crossings(lambda w: np.abs(response(w)) - 1.0, grid)
    pm, wgc = math.inf, math.nan
    if wc:
        phases = np.remainder([np.angle(_value(mats, dt, w), deg=True) for w in wc], 360) - 180
        k = int(np.argmin(np.abs(phases)))
        pm, wgc = float(phases[k]), float(wc[k])
    return ClassicalMargins(gm, pm, wgc, wpc)


def multiloop_disk_margin(loop: ct.LTI, *, omega: ArrayLike | None = None) -> float:
    r"""The multi-loop (balanced) disk margin of a square MIMO loop.

    Every channel may be multiplied at once by its own factor from the disk
    of size ``alpha``; the largest such ``alpha`` is
    ``1 / max_w mu(S(jw) - I/2)`` (``w = 0`` included), ``S = (I + L)^{-1}``
    evaluated from the closed loop's realisation (inverting ``I + L(jw)``
    gives rounding noise where ``L`` has a pole at or near ``w = 0``), ``mu``
    over diagonal complex perturbations, bounded by
    ``min_D sigma_max(D M D^{-1})`` over positive diagonal ``D`` (SLICOT AB13MD's bound, which
    ``control.disk_margins`` uses with slycot; it is ``mu`` for up to three
    channels). Frequencies are scaled optimally from the largest Perron bound
    down until none left can exceed the worst; the worst is then refined.
    SISO: :func:`disk_margin`; decoupled loops: their smallest.

    Parameters
    ----------
    loop : control.StateSpace or control.TransferFunction
        The loop transfer matrix ``L`` (negative feedback), square,
        continuous or discrete.
    omega : array_like, optional
        Frequency grid, rad/s; default from the loop's closed-loop poles.

    Returns
    -------
    float
        ``alpha`` (valid when the closed loop is stable).

    Examples
    --------
    >>> import control as ct
    >>> from controlarm.analysis import multiloop_disk_margin
    >>> L = ct.ss([], [], [], [[0.5, 0.0], [0.0, 2.0]])
    >>> round(multiloop_disk_margin(L), 4)  # min(2 |1.5| / |0.5|, 2 |3| / |-1|)
    6.0
    """
    sys = ct.ss(loop)
    n, dt = sys.ninputs, (None if sys.isctime() else float(sys.dt))
    if sys.noutputs != n:
        raise ValueError(f"loop must be square, got {sys.noutputs} x {n}")
    S = sensitivity(sys)
    if omega is None:  # the closed loop's poles
        omega = frequency_grid(np.linalg.eigvals(S[0]), dt)
    omega = np.asarray(omega, dtype=float)

    def sens(w: np.ndarray) -> np.ndarray:
        return frequency_response(S, w, dt) - 0.5 * np.eye(n)

    worst, at = worst_mu(sens(omega))
    worst = max(worst, mu_scaled(sens(np.zeros(1))[0]))  # w = 0: S is finite there
    for _ in range(2):  # refined between the grid neighbours
        omega = np.geomspace(omega[max(at - 1, 0)], omega[min(at + 1, omega.size - 1)], 41)
        value, at = worst_mu(sens(omega))
        worst = max(worst, value)
    return 1.0 / worst if worst > 0 else math.inf


# -- across the workspace ----------------------------------------------------------------


def _pose_records(
    arm: Any, blocks: tuple, dt: float | None, q: np.ndarray, params: tuple, multiloop: bool
) -> list[LoopMargins]:
    """The records of every joint at one pose (``multiloop``: with the multi-loop margin)."""
    lin = linear_loop(arm, blocks, dt, q, params)
    ref, G = lin.rest.reference, lin.G
    if G is None:
        nan = (math.nan,) * 6
        return [LoopMargins(i, lin.op.q, ref, *nan, False, False) for i in range(q.size)]
    stable = is_stable(closed_poles(G), dt)
    tdt = 0 if dt is None else dt
    multi = math.nan
    if multiloop:
        multi = multiloop_disk_margin(ct.ss(G[0], G[1], -G[2], -G[3], tdt)) if stable else 0.0
    out = []
    for i in range(q.size):
        loop = ct.ss(*broken_loop(G, i), tdt, name=f"L[{i}]")
        dm = disk_margin(loop) if stable else 0.0
        out.append(
            LoopMargins(i, lin.op.q, ref, *classical_margins(loop), dm, multi, stable, True, loop)
        )
    return out


def loop_margins(
    arm: ArmLike,
    controller: ct.InputOutputSystem,
    poses: ArrayLike | int,
    *,
    params: Mapping[str, Any] | None = None,
    multiloop: bool = True,
) -> tuple[LoopMargins, ...]:
    r"""Gain, phase and disk margins of every joint loop at every pose.

    At each pose the arm and the controller are linearised exactly at rest,
    and for each joint ``i`` the loop is broken at that joint's torque input
    with the other loops closed: ``L_i`` is minus the transfer function from
    a torque injected at joint ``i`` to the controller's torque for joint
    ``i`` (negative feedback, as python-control's margin functions expect).

    The operating point: the arm at rest at the pose holding its gravity
    torque ``g(q)``; the controller at rest giving that torque, its reference
    at the pose when it can (an integrator's state, ``ki xi = g(q)``, or a
    gravity feed-forward) and otherwise at the reference the loop settles
    from at that pose (a PD's steady offset, ``kp (q_ref - q) = g(q)``). A
    linear PD's linearisation does not depend on the offset; a fuzzy or
    saturated one's does, and this is where the real loop sits. A sampled
    controller is analysed in discrete time, the arm sampled by a zero-order
    hold at its ``dt`` (``control.sample_system``), a delay included.

    Parameters
    ----------
    arm : PlanarArm, UrdfArm or ArmParams
        The arm.
    controller : ControllerIOSystem or DiscreteController
        Any controlarm controller (:func:`~controlarm.pd`,
        :func:`~controlarm.pid`, :func:`~controlarm.fuzzy_pd`,
        :func:`~controlarm.gravity_compensation`, sampled or not).
    poses : array_like (m, n) or int or sequence of int
        The poses, rad, one row each (one pose: a row, or ``n`` floats); or
        an int or ``n`` ints: grid points per joint for :func:`pose_grid` over
        the joint ranges (``[-pi, pi]`` where the arm has no limits).
    params : dict, optional
        Parameter values of the arm and the controller, keyed as their
        ``params`` (``"arm.m"``, ``"pd.kp"``); an unknown key is an error.
    multiloop : bool
        Whether to compute the multi-loop disk margin (NaN without it; the
        margin requirements' checks skip it, more than half the work).

    Returns
    -------
    tuple of LoopMargins
        One record per pose and joint, pose by pose, joints in order.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.analysis import loop_margins
    >>> ctrl = controlarm.pd(**controlarm.PAPER_GAINS["pd"])
    >>> rec = loop_margins(controlarm.planar_arm(), ctrl, [[0.0, 0.0, 0.0]])
    >>> [r.joint for r in rec], rec[0].stable, bool(rec[0].phase_margin > 0)
    ([0, 1, 2], True, True)
    """
    arm = as_arm(arm)
    ab = compile_system(arm)
    cb, dt = system_block(controller)
    if list(cb.outputs) != list(ab.inputs):
        raise ValueError(
            f"controller {controller.name!r} must output {list(ab.inputs)}, has {list(cb.outputs)}"
        )
    grid = as_poses(arm, poses)
    arm_params, ctrl_params = split_params(params, ab.param_keys, cb.param_keys)
    values = (arm_params, ab.param_vector(arm_params), cb.param_vector(ctrl_params))
    if not isinstance(multiloop, bool):
        raise TypeError(f"multiloop must be True or False, got {multiloop!r}")
    return tuple(r for q in grid for r in _pose_records(arm, (ab, cb), dt, q, values, multiloop))


# -- reports ------------------------------------------------------------------------------


def _held(records: Sequence[LoopMargins]) -> list[LoopMargins]:
    """The records of the poses the controller holds (``records`` checked)."""
    if not records or not all(isinstance(r, LoopMargins) for r in records):
        raise ValueError("records must be a non-empty sequence of LoopMargins (loop_margins)")
    return [r for r in records if r.held]


def _worst(records: Sequence[LoopMargins], key: str) -> LoopMargins | None:
    """The record with the smallest margin (a gain margin: closest to 0 dB)."""
    finite = [r for r in records if not math.isnan(getattr(r, key))]
    size = abs if key == "gain_margin" else float
    return min(finite, key=lambda r: size(getattr(r, key)), default=None)


def _pose_text(pose: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in pose) + ")"


_COLUMNS = {"gain_margin": "Gain margin (dB)", "phase_margin": "Phase margin (deg)"}
_COLUMNS |= {"disk_margin": "Disk margin"}


def margins_table(records: Sequence[LoopMargins], *, precision: int = 2) -> str:
    """The worst pose of each joint's margins, as a plain-text table.

    Per joint: the gain margin closest to 0 dB (negative: a gain decrease
    margin, as ``control.stability_margins`` reports it), the smallest phase
    margin (deg) and the smallest disk margin, each with the pose (rad) where
    it occurs; then the smallest multi-loop disk margin at the plant input.
    Infinite margins print ``inf``; poses not held, and unstable ones, are counted.

    Parameters
    ----------
    records : sequence of LoopMargins
        From :func:`loop_margins`.
    precision : int
        Decimals of the margins.

    Returns
    -------
    str
        Joints named "Link 1..n", as the paper does.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.analysis import loop_margins, margins_table
    >>> rec = loop_margins(controlarm.planar_arm(),
    ...                    controlarm.pd(**controlarm.PAPER_GAINS["pd"]), 2)
    >>> print(margins_table(rec).splitlines()[0])
    Loop margins over 8 poses (each joint's loop broken at its torque, the others closed)
    """
    held = _held(records)
    count = len({r.pose.tobytes() for r in records})
    lines = [f"Loop margins over {count} poses (each joint's loop broken at its torque, the"]
    lines[0] += " others closed)"
    body = [["Joint"] + [f"{label}  at pose" for label in _COLUMNS.values()]]
    for j in sorted({r.joint for r in records}):
        body.append([f"Link {j + 1}"])
        for k in _COLUMNS:
            r = _worst([r for r in held if r.joint == j], k)
            body[-1].append("n/a" if r is None else f"{getattr(r, k):.{precision}f}  ")
            body[-1][-1] += "" if r is None else _pose_text(r.pose)
    widths = [max(len(x) for x in col) for col in zip(*body, strict=True)]
    lines += [
        "  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)).rstrip() for row in body
    ]
    multi = _worst(held, "input_disk_margin")
    if multi is not None:
        lines.append(
            f"Multi-loop disk margin at the plant input (all joints at once): "
            f"{multi.input_disk_margin:.{precision + 1}f} at pose {_pose_text(multi.pose)}"
        )
    unheld = len({r.pose.tobytes() for r in records if not r.held})
    unstable = len({r.pose.tobytes() for r in held if not r.stable})
    if unheld or unstable:
        lines.append(f"Poses not held by the controller: {unheld}; unstable: {unstable}")
    return "\n".join(lines)


def plot_margins(records: Sequence[LoopMargins]) -> Figure:
    """Bode plot of the worst loop and the margins over the poses.

    Left: magnitude, phase and disk margin ``alpha(w)`` of the loop with the
    smallest disk margin. Right: every joint's gain, phase and disk margin
    against the pose index (infinite ones left out).

    Parameters
    ----------
    records : sequence of LoopMargins
        From :func:`loop_margins`.

    Returns
    -------
    matplotlib.figure.Figure
        Never shown; save it with ``fig.savefig``.
    """
    from matplotlib.figure import Figure  # lazy: only plotting needs matplotlib

    held = [r for r in _held(records) if r.loop is not None]
    worst = _worst(held, "disk_margin")
    fig = Figure(figsize=(11, 8), layout="constrained")
    ax = fig.subplot_mosaic(
        [["mag", "gain_margin"], ["phase", "phase_margin"], ["alpha", "disk_margin"]]
    )
    if worst is not None and worst.loop is not None:
        mats, dt = _siso(worst.loop)
        omega = _crossing_grid(mats, dt)
        L = frequency_response(mats, omega, dt)[:, 0, 0]
        with np.errstate(divide="ignore"):
            ax["mag"].semilogx(omega, 20 * np.log10(np.abs(L)))
            ax["alpha"].semilogx(omega, 2 * np.abs(1 + L) / np.abs(1 - L))
        ax["phase"].semilogx(omega, np.degrees(np.unwrap(np.angle(L))))
        ax["mag"].set_title(f"Worst loop: link {worst.joint + 1} at {_pose_text(worst.pose)} rad")
    for key, label in (("mag", "|L| (dB)"), ("phase", "Phase of L (deg)")):
        ax[key].set_ylabel(label)
    ax["alpha"].set(ylabel="Disk margin alpha(w)", xlabel="Frequency (rad/s)")
    index = {b: k for k, b in enumerate(dict.fromkeys(r.pose.tobytes() for r in records))}
    for key, label in _COLUMNS.items():
        for j in sorted({r.joint for r in held}):
            rows = [r for r in held if r.joint == j and np.isfinite(getattr(r, key))]
            x = [index[r.pose.tobytes()] for r in rows]
            ax[key].plot(x, [getattr(r, key) for r in rows], ".", label=f"Link {j + 1}")
        ax[key].set_ylabel(label)
    ax["disk_margin"].set_xlabel("Pose index")
    ax["gain_margin"].legend(loc="best", fontsize="small")
    for a in ax.values():
        a.grid(True, alpha=0.3)
    return fig
