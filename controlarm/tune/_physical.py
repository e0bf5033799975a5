r"""Gains with physical meaning, for any arm: per joint, a bandwidth and a damping ratio on
the joint's inertia, bounded by what the integrator and the sample rate can follow.

Joint ``i``'s loop, the others held, is ``J_i qdd = -kp_i e - kd_i qd``: natural frequency
``w_i = sqrt(kp_i / J_i)`` and damping ratio ``zeta_i = kd_i / (2 sqrt(J_i kp_i))``. The
tuner codes the PD and PID kinds' gains so (``kp`` within ``J w^2`` bounds, ``kd`` as
``zeta``), with ``J_i`` the joint's **inertia
envelope**, the largest diagonal entry ``M_ii(q)`` over the joint ranges (the rotors'
reflected inertia included where the arm has it): ``kp = J_i w^2`` is then a bandwidth of
at least ``w`` at every pose.

**Bounds** (:func:`physical_bounds`). Where the arm is lightest on the poses a step visits
(``J_min,i``, over the box between its start and end, 20 % beyond), the loop is fastest:
there its oscillatory modes must stay within the integrator's accuracy (``w sqrt(J_i /
J_min,i) dt <= 0.5``, RK4 at the NLP's step ``dt``) and its fastest real mode, about
``kd / J_min,i = 2 zeta w J_i / J_min,i``, within RK4's (``<= 1 / dt``); a sampled
controller's bandwidth stays below ``0.3 / T_s`` and its velocity loop's ``kd T_s /
J_min,i`` below 1 (it loses stability near 2). The bandwidth's upper bound is the least
of these for the largest damping ratio allowed, its lower bound 1/60 of it (at least
0.5 rad/s); damping ratios from 0.4 to 4 (an overdamped loop is how a stiff PD keeps
within a velocity limit).

**Start** (:func:`physical_start`): a critically damped design (``zeta = 1``) at the
geometric middle of the bandwidths, slowed for a required velocity limit, and for a PD
without feed-forward stiffened where its gravity sag at the step's end
``|g_i(q_end)| / kp_i`` would exceed the settling band, damped to the same speed (each
within its bounds).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arm import RigidArm
from ._gains import Bounds

__all__ = [
    "JointInertia",
    "inertia_envelope",
    "joint_inertia",
    "physical_bounds",
    "physical_start",
    "urdf_bounds",
]

_SAMPLES = 256  # poses drawn (seeded) within the joint ranges
_ACCURACY = 0.5  # |w dt| of the fastest oscillatory mode, RK4
_REAL = 1.0  # |lambda dt| of the fastest real mode, RK4
_SAMPLED_BANDWIDTH = 0.3  # w T_s
_SAMPLED_VELOCITY = 1.0  # kd T_s / J_min
DAMPING = (0.4, 4.0)
"""The damping ratios a URDF problem searches by default."""
_SPAN = 60.0  # the bandwidth's range: its upper bound over its lower bound
_W_FLOOR = 0.5  # rad/s
_J_FLOOR = 1e-6  # kg m^2: a joint that moves no mass (a massless last link) still gets bounds


@dataclass(frozen=True)
class JointInertia:
    """Per joint, the diagonal of the mass matrix ``M_ii(q)``, kg m^2.

    Parameters
    ----------
    largest : ndarray (n,)
        Its largest over the joint ranges: the envelope ``J_i``.
    smallest : ndarray (n,)
        Its smallest on the poses the scenarios visit (where the loop is fastest).
    """

    largest: np.ndarray
    smallest: np.ndarray

    @property
    def ratio(self) -> np.ndarray:
        """``largest / smallest``: how much faster a joint's loop gets at its lightest."""
        return self.largest / self.smallest


def _ranges(arm: RigidArm) -> tuple[np.ndarray, np.ndarray]:
    lo = np.where(np.isfinite(arm.lower), arm.lower, -math.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, math.pi)
    return lo, hi


def _diagonals(arm: RigidArm, poses: np.ndarray) -> np.ndarray:
    return np.array([np.diag(arm.mass_matrix(q)) for q in poses])


@functools.lru_cache(maxsize=32)
def inertia_envelope(arm: RigidArm) -> np.ndarray:
    """Each joint's largest ``M_ii(q)`` over the joint ranges (:attr:`JointInertia.largest`),
    once per arm: what the problem's gain coding reads each time it is built."""
    lo, hi = _ranges(arm)
    rng = np.random.default_rng(0)
    poses = lo + rng.uniform(size=(_SAMPLES, arm.n_links)) * (hi - lo)
    poses = np.vstack([poses, np.clip(np.zeros(arm.n_links), lo, hi)])
    out = np.maximum(_diagonals(arm, poses).max(axis=0), _J_FLOOR)
    out.setflags(write=False)  # cached: shared by every caller
    return out


def joint_inertia(arm: RigidArm, scenarios: Any = ()) -> JointInertia:
    """Each joint's inertia envelope, and its least inertia on the scenarios' poses.

    Parameters
    ----------
    arm : RigidArm
    scenarios : sequence of Scenario
        Where the loop goes: the box between each one's start and end, 20 % of the
        move beyond both (within the joint ranges). None given: the joint ranges.

    Returns
    -------
    JointInertia

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.tune import joint_inertia
    >>> J = joint_inertia(controlarm.planar_arm())
    >>> bool(J.largest[0] >= J.smallest[0] > 0)
    True
    """
    largest = inertia_envelope(arm)
    lo, hi = _ranges(arm)
    boxes = []
    for sc in scenarios:
        a, b = np.asarray(sc.initial, float), np.asarray(sc.initial) + np.asarray(sc.amplitude)
        reach = 0.2 * np.abs(b - a)
        boxes.append((np.minimum(a, b) - reach, np.maximum(a, b) + reach))
    rng = np.random.default_rng(1)
    poses = []
    for a, b in boxes or [(lo, hi)]:
        a, b = np.clip(a, lo, hi), np.clip(b, lo, hi)
        poses.append(a + rng.uniform(size=(_SAMPLES // max(1, len(boxes)), arm.n_links)) * (b - a))
    smallest = np.maximum(_diagonals(arm, np.vstack(poses)).min(axis=0), _J_FLOOR)
    return JointInertia(largest, np.minimum(smallest, largest))


def bandwidth_limit(
    inertia: JointInertia, dt: float, sample_time: float | None, zeta_max: float
) -> np.ndarray:
    """Per joint, the largest bandwidth (rad/s, on the envelope) the integrator at ``dt``
    and a controller sampled at ``sample_time`` can follow with damping up to
    ``zeta_max`` (see the module's notes)."""
    r = inertia.ratio
    w = np.minimum(_ACCURACY / (dt * np.sqrt(r)), _REAL / (2 * zeta_max * r * dt))
    if sample_time is not None:
        w = np.minimum(w, _SAMPLED_BANDWIDTH / sample_time)
        w = np.minimum(w, _SAMPLED_VELOCITY / (2 * zeta_max * r * sample_time))
    return w


def physical_bounds(
    arm: RigidArm,
    scenarios: Any,
    *,
    dt: float,
    sample_time: float | None = None,
    damping: tuple[float, float] = DAMPING,
) -> Bounds:
    """The bounds of a problem's gains from the arm's physics.

    ``kp`` per joint within ``J_i (w_lo^2, w_hi^2)``, ``w_hi`` from
    :func:`bandwidth_limit`, ``w_lo = max(w_hi / 60, 0.5 rad/s)``; ``damping`` the
    damping ratios; ``kd`` per joint (for the kinds that do not code it as a damping
    ratio) within ``2 J_i (zeta_lo w_lo, zeta_hi w_hi)``, also the fuzzy PD's
    linear-region gains likewise.

    Parameters
    ----------
    arm : RigidArm
    scenarios : sequence of Scenario
        The poses the loop visits (:func:`joint_inertia`).
    dt : float
        The NLP's integration step, s (``solver.dt``).
    sample_time : float, optional
        The controller's sample time, s (None: continuous).
    damping : (float, float)
        The damping ratios searched.

    Returns
    -------
    Bounds

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.arm import sample_urdf
    >>> from controlarm.tune import Scenario, physical_bounds
    >>> arm = controlarm.urdf_arm(sample_urdf("arm6"))
    >>> b = physical_bounds(arm, arm_scenarios := (Scenario.default_for(arm),), dt=0.001)
    >>> b.damping
    (0.4, 4.0)
    >>> bool(b.kp[1][5] < b.kp[1][0])  # the wrist's stiffness bound below the base's
    True
    """
    inertia = joint_inertia(arm, scenarios)
    J = inertia.largest
    w_hi = bandwidth_limit(inertia, dt, sample_time, damping[1])
    w_lo = np.maximum(w_hi / _SPAN, _W_FLOOR)
    kp = (tuple(J * w_lo**2), tuple(J * w_hi**2))
    kd = (tuple(2 * damping[0] * J * w_lo), tuple(2 * damping[1] * J * w_hi))
    return Bounds(kp=kp, kd=kd, damping=damping)


def urdf_bounds(
    arm: RigidArm, scenarios: Any, solver: Any, sample_time: float | None, given: Any
) -> Bounds:
    """A URDF problem's bounds: the arm's physics at the problem's ``solver.dt`` and
    sample time, under the bounds ``given`` (a mapping or None); ``kd`` bounds given
    without ``damping`` switch the damping coding off (``kd`` searched within them)."""
    physics = physical_bounds(
        arm,
        scenarios,
        dt=float(solver.discretisation.dt),
        sample_time=None if sample_time is None else float(sample_time),
    )
    own = dict(given or {})
    if "kd" in own and "damping" not in own:
        own["damping"] = None
    return Bounds(physics, **own)


def physical_start(problem: Any) -> dict[str, tuple[float, ...]] | None:
    """A start for a problem whose ``kd`` is coded as a damping ratio (None otherwise).

    Per joint: a critically damped design (``zeta = 1``) at the geometric middle of the
    bandwidth bounds, lowered where the step's peak speed (``w |step| / e`` for a
    critically damped loop) would pass 80 % of a velocity limit the problem requires;
    a PD without feed-forward then raises ``kp`` to hold its gravity sag at the first
    scenario's end within the settling band (``kp >= 2 |g(q_end)| / (band |step|)``)
    and damps the stiffer loop to the same speed (overdamped, the peak speed is about
    ``w |step| / (2 zeta)``), the velocity first where the damping ratio's bound
    cannot reconcile them; each within its bounds. ``ki = kp / T_i`` at the middle of
    the integral times."""
    coding = problem.coding()
    if "kd" not in coding.damping or "kp" not in coding.keys:
        return None
    J = np.asarray(coding.damping["kd"][1])
    kp_lo, kp_hi = np.exp(_rows(coding, "kp"))
    w = np.sqrt(np.sqrt(kp_lo * kp_hi) / J)
    sc = problem.scenarios[0]
    step = np.maximum(np.abs(sc.amplitude), 1e-9)
    speed = np.full(coding.n, np.inf)  # 80 % of the velocity limit required, rad/s
    req = problem.requirements
    if getattr(req, "joint_velocity", None) and req.joint_velocity_limit is not None:
        limit = np.broadcast_to(np.asarray(req.joint_velocity_limit, float), (coding.n,))
        speed = np.where(np.isfinite(limit), 0.8 * req.joint_velocity * limit, np.inf)
    w = np.minimum(w, speed / (0.37 * step))  # critically damped: peak speed w |step| / e
    kp = J * w**2
    if "ki" not in coding.keys and not problem.gravity_compensation:  # the sag, by stiffness
        end = np.asarray(sc.initial) + np.asarray(sc.amplitude)
        kp = np.maximum(kp, 2 * np.abs(problem.arm.gravity(end)) / (req.settling_band * step))
    z_lo, z_hi = np.exp(_rows(coding, "kd"))
    # overdamped, the peak speed is about w |step| / (2 zeta): within the speed, the
    # bandwidth lowered where the damping ratio's bound does not reach
    kp = np.minimum(kp, J * (2 * z_hi * speed / step) ** 2)
    kp = np.clip(kp, kp_lo, kp_hi)
    zeta = np.clip(np.maximum(1.0, np.sqrt(kp / J) * step / (2 * speed)), z_lo, z_hi)
    kd = 2 * zeta * np.sqrt(J * kp)
    out = {"kp": tuple(map(float, kp)), "kd": tuple(map(float, kd))}
    if "ki" in coding.keys:
        t_i = np.exp(0.5 * np.sum(_rows(coding, "ki"), axis=0))
        out["ki"] = (
            tuple(map(float, kp / t_i)) if "ki" in coding.ratios else tuple(map(float, t_i))
        )
    return {k: out[k] for k in coding.keys if k in out}


def _rows(coding: Any, key: str) -> tuple[np.ndarray, np.ndarray]:
    """The (lower, upper) bounds of a key's entries in the vector (logarithms)."""
    n, j = coding.n, coding.keys.index(key)
    return coding.lower[j * n : (j + 1) * n], coding.upper[j * n : (j + 1) * n]
