"""JointLimits and JointVelocity: the NLP rows against a hand computation, the exact
check against an independent solve_ivp of a one-link PD, joints without limits, the
errors for bad values, and a small tuning kept off a stop just above the step's
overshoot (where the same problem without the requirement runs into it)."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import controlarm
from controlarm import ArmParams
from controlarm.arm import sample_urdf
from controlarm.tune import (
    CheckData,
    JointLimits,
    JointVelocity,
    NLPSignals,
    Requirements,
    TuningProblem,
    tune,
    verify,
)
from controlarm.tune._nlp import build_nlp

from ._small import BOUNDS, FAST, ONE, STEP

STOP = 1.008  # rad: the unit step may overshoot by 0.8 % before it reaches the stop
LIMITED = ArmParams(masses=[1.0], lengths=[0.5], inertias=[0.05], q_min=[-0.5], q_max=[STOP])
GAINS = {"kp": (300.0,), "kd": (8.0,)}  # an underdamped PD: it overshoots the unit step


def _problem(arm=LIMITED, **req) -> TuningProblem:
    requirements = Requirements(**({"tau_max": 20.0} | req)).for_arm(arm)
    return TuningProblem(
        controller="pd",
        arm=arm,
        scenarios=STEP,
        requirements=requirements,
        bounds=BOUNDS,
        solver=FAST,
        uncertainty=None,
    )


def _signals(q: np.ndarray, qd: np.ndarray, keep: float) -> NLPSignals:
    none = dict.fromkeys(("progress", "rest", "torque", "margin", "settle"))
    return NLPSignals(
        grid=np.arange(q.shape[1]) * 0.02,
        **none,
        velocity=ca.DM(qd),
        settling_search=False,
        saturated=True,
        terminal=None,
        terminal_tol=0.0,
        keep=keep,
        angles=ca.DM(q),
    )


def _rows(req, sig: NLPSignals, n: int) -> list[np.ndarray]:
    lims = req.limits(n)
    return [np.array(r.values).ravel() for i in range(n) for r in req.rows(sig, i, lims[i])]


def test_the_rows_are_squares_tightened_towards_the_start_and_none_without_limits():
    t = np.linspace(0.0, 2.0, 101)
    q = np.vstack([0.2 + 0.9 * np.sin(2 * t), 0.1 + t, -0.3 * t, 5 * t])
    qd = np.vstack([1.8 * np.cos(2 * t), np.ones_like(t), -0.3 * np.ones_like(t), 5 + 0 * t])
    inf = math.inf
    req = JointLimits((0.1, 0.0, 0.2, 0.0), lower=(-1, -inf, -2, -inf), upper=(1.5, 1, inf, inf))
    keep = 0.9
    rows = _rows(req, _signals(q, qd, keep), 4)
    assert len(rows) == 3  # the continuous fourth joint has none
    # joint 1: [-0.9, 1.4] shrunk towards q0 = 0.2 by keep, as a square about its centre
    lo, hi = 0.2 - keep * (0.2 + 0.9), 0.2 + keep * (1.4 - 0.2)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    np.testing.assert_allclose(rows[0], ((q[0] - c) / h) ** 2 - 1, atol=1e-12)
    assert np.all((rows[0] <= 0) == ((q[0] >= lo) & (q[0] <= hi)))
    # joint 2: an upper end only, q <= q0 + keep (1 - q0); joint 3: a lower end only
    np.testing.assert_allclose(rows[1], (q[1] - 0.1 - keep * 0.9) / 0.9, atol=1e-12)
    np.testing.assert_allclose(rows[2], (0.0 + keep * (-1.8) - q[2]) / 1.8, atol=1e-12)
    vel = JointVelocity((2.0, inf, 1.0, 3.0), fraction=(0.5, 1.0, 1.0, 1.0))
    vrows = _rows(vel, _signals(q, qd, keep), 4)
    assert len(vrows) == 3  # no velocity limit on joint 2
    np.testing.assert_allclose(vrows[0], (qd[0] / (keep * 1.0)) ** 2 - 1, atol=1e-12)
    np.testing.assert_allclose(vrows[2], (qd[3] / (keep * 3.0)) ** 2 - 1, atol=1e-12)


def test_the_urdf_arm_gives_its_ranges_and_speeds_and_its_continuous_joint_none():
    arm = controlarm.urdf_arm(sample_urdf("arm6"))
    req = Requirements(joint_limits=0.01, joint_velocity=0.8).for_arm(arm)
    assert req.joint_lower == tuple(float(v) for v in arm.lower)
    assert req.joint_velocity_limit == tuple(float(v) for v in arm.velocity_limit)
    limits, speeds = req.items()[-2:]
    assert isinstance(limits, JointLimits)
    assert isinstance(speeds, JointVelocity)
    np.testing.assert_allclose(speeds.limits(6), 0.8 * np.asarray(arm.velocity_limit))
    assert not np.isfinite(arm.lower[5])  # the wrist's last joint is continuous
    q = np.zeros((6, 5))
    sig = _signals(q, q, 1.0)
    assert limits.rows(sig, 5, 0.01) == []
    assert len(limits.rows(sig, 0, 0.01)) == 1
    # a requirement of the user's own in extra gets the arm's values too
    own = Requirements(extra=(JointLimits(0.02), JointVelocity(fraction=0.5))).for_arm(arm)
    assert own.extra[0].upper == tuple(float(v) for v in arm.upper)
    np.testing.assert_allclose(own.extra[1].limits(6), 0.5 * np.asarray(arm.velocity_limit))


def _hand_extremes(gains: dict) -> tuple[float, float, float]:
    """The one-link arm ``(m L^2 + J) qdd + m g L cos q = tau`` under the PD ``tau =
    clip(kp (1 - q) - kd qd, +-20)`` from rest at 0, by scipy's Radau: the largest and
    smallest angle and the largest speed, located by events (qd = 0, qdd = 0)."""
    m, L, J, g = 1.0, 0.5, 0.05, 9.81
    kp, kd = gains["kp"][0], gains["kd"][0]

    def rhs(_t, x):
        tau = np.clip(kp * (1.0 - x[0]) - kd * x[1], -20.0, 20.0)
        return [x[1], (tau - m * g * L * math.cos(x[0])) / (m * L**2 + J)]

    def stops(t, x):
        return x[1]

    def fastest(t, x):
        return rhs(t, x)[1]

    sol = solve_ivp(
        rhs, (0, 5), [0.0, 0.0], "Radau", events=(stops, fastest), rtol=1e-11, atol=1e-12
    )
    assert sol.success, sol.message
    q_at, qd_at = sol.y_events[0][:, 0], sol.y_events[1][:, 1]
    return float(np.max(q_at)), float(min(np.min(q_at), 0.0)), float(np.max(np.abs(qd_at)))


def test_the_exact_check_is_the_clearance_and_peak_speed_of_an_independent_run():
    peak, low, speed = _hand_extremes(GAINS)
    assert peak > STOP  # the check must see the stop passed
    problem = _problem(joint_limits=0.0, joint_velocity_limit=2.002 * speed, joint_velocity=0.5)
    checks = {c.requirement: c for c in verify(problem, GAINS)[1]}
    clear, fast = checks["joint limit clearance (rad)"], checks["joint velocity (rad/s)"]
    # the 1 ms samples find an extremum to within qdd dt^2 / 8 (qdd <= 400 rad/s^2 here)
    assert clear.value == pytest.approx(min(STOP - peak, low + 0.5), abs=6e-5)
    assert fast.value == pytest.approx(speed, abs=6e-5)
    assert (clear.holds, fast.holds) == (False, True)  # the speed within 0.5 x 2.002 x its own
    assert (clear.limit, fast.limit, clear.at_least) == (0.0, pytest.approx(1.001 * speed), True)


def test_a_small_tuning_keeps_off_a_stop_that_the_same_problem_without_it_hits():
    free = tune(_problem(), bound=False)
    assert free.success, free.message
    peak_free = _hand_extremes(free.gains)[0]
    assert peak_free > STOP  # 2 % of overshoot allowed: it uses more than the 0.8 % room
    limited = tune(_problem(joint_limits=0.0), bound=False)
    assert limited.success, limited.message
    checks = {c.requirement: c for c in limited.checks}
    assert checks["joint limit clearance (rad)"].holds
    peak, low, _ = _hand_extremes(limited.gains)
    assert low >= -0.5
    assert peak <= STOP + 1e-6
    assert checks["joint limit clearance (rad)"].value == pytest.approx(STOP - peak, abs=6e-5)


def test_the_check_reads_a_summarys_response_which_has_outputs_only():
    t = np.linspace(0.0, 1.0, 11)
    q = np.vstack([0.9 * t, 1.0 - 2.5 * t])
    resp = ct.TimeResponseData(t, q, output_labels=["q[0]", "q[1]"], issiso=False)  # no states
    req = JointLimits(0.1, lower=(-1.0, -2.0), upper=(1.0, 3.0))
    assert resp.x is None  # (its .states raises)
    got = [v for _, v, _ in req.checks(CheckData(None, resp), 2)]
    assert got == pytest.approx([min(1.0 - 0.9, 0.0 + 1.0), min(-1.5 + 2.0, 3.0 - 1.0)])


def test_problems_name_the_rows_and_requirements_switch_on_and_off():
    names = set(build_nlp(_problem(joint_limits=0.0, joint_velocity=1.0)).constraint_names)
    assert "joint limit clearance Link 1" in names  # no velocity limit on the planar arm
    assert not any(n.startswith("joint velocity") for n in names)
    req = Requirements(joint_limits=True, joint_velocity=True).for_arm(LIMITED)
    assert (req.joint_limits, req.joint_velocity) == (0.0, 1.0)
    assert req.joint_upper == (STOP,)
    assert req.joint_velocity_limit == (math.inf,)
    plain = Requirements(tau_max=20.0)
    assert plain.for_arm(LIMITED) is plain  # off: nothing of the arm's is written into it
    off = replace(req, joint_limits=False, joint_velocity=None)
    assert not any(isinstance(r, JointLimits | JointVelocity) for r in off.items())
    assert not any(
        isinstance(r, JointLimits | JointVelocity)
        for r in req.without(JointLimits, JointVelocity).items()
    )


def test_bad_values_are_refused_naming_them():
    with pytest.raises(ValueError, match="joint_limits must be finite and non-negative"):
        JointLimits(-0.1)
    with pytest.raises(ValueError, match="joint_limits must be finite and non-negative"):
        Requirements(joint_limits=-0.1)
    with pytest.raises(ValueError, match=r"joint_lower must be below joint_upper, got 1 >= 1"):
        JointLimits(lower=1.0, upper=1.0)
    with pytest.raises(ValueError, match="joint_lower must be below joint_upper"):
        Requirements(joint_limits=0.0, joint_lower=(0.0, 2.0), joint_upper=(1.0, 1.0))
    with pytest.raises(ValueError, match="margin must be under half the range"):
        JointLimits(0.5, lower=0.0, upper=1.0)
    with pytest.raises(ValueError, match="joint_upper has 2 entries for 1 joints"):
        _problem(joint_limits=0.0, joint_upper=(1.0, 2.0))
    with pytest.raises(ValueError, match="joint_lower must be a number"):
        JointLimits(lower=math.nan, upper=1.0)
    with pytest.raises(ValueError, match="joint_velocity must be positive"):
        Requirements(joint_velocity=0.0)
    with pytest.raises(ValueError, match="joint_velocity_limit must be positive"):
        JointVelocity(limit=-1.0)
    with pytest.raises(ValueError, match=r"JointLimits has no range.*for_arm"):
        JointLimits().ranges(1)
    # a problem fills in its arm's range (the planar arm's: unlimited)
    own = TuningProblem(controller="pd", arm=ONE, requirements=Requirements(joint_limits=0.0))
    assert own.requirements.joint_lower is not None
    with pytest.raises(ValueError, match=r"JointVelocity has no limit.*for_arm"):
        JointVelocity().limits(1)


def test_an_arm_that_passes_a_limit_has_a_positive_excess_in_the_many_arm_check():
    """The many-arm check ranks arms by their worst excess: a ``>=`` row (the clearance to
    a joint limit) below its limit is past it (> 0), one above it is not (< 0), as an
    upper-bound row the other way round."""
    from controlarm.tune._verify import _outcome

    y = np.zeros(2)
    rows = (
        ("joint-limit clearance (rad)", 1, -0.02, 0.0, False, True),  # 0.02 rad past the stop
        ("overshoot (%)", 1, 1.5, 2.0, True, False),
    )
    out = _outcome((rows, y, 0.1), True, y, np.zeros(1), np.full(1, math.inf), 1e-6)
    assert not out.holds
    assert out.excesses["joint-limit clearance (rad) Link 1"] == pytest.approx(0.02)
    assert out.excesses["overshoot (%) Link 1"] == pytest.approx(-0.25)
    assert out.excess == pytest.approx(0.02)
    clear = ((rows[0][0], 1, 0.05, 0.0, True, True), rows[1])
    out = _outcome((clear, y, 0.1), True, y, np.zeros(1), np.full(1, math.inf), 1e-6)
    assert out.holds
    assert out.excesses["joint-limit clearance (rad) Link 1"] == pytest.approx(-0.05)


def test_the_nlp_bounds_a_speed_peak_between_two_constraint_times():
    # a stiff joint (a wrist): I qdd = kp (1 - q) - kd qd peaks at 67.5 rad/s after 6 ms,
    # between the constraint times 0 and 20 ms, where qd is 0 and 19.8 rad/s
    wrist = ArmParams(masses=[0.1], lengths=[0.1], inertias=[1e-3], gravity=0.0)
    inertia, kp, kd = 0.1 * 0.1**2 + 1e-3, 50.0, 0.5
    req = Requirements(tau_max=100.0, joint_velocity_limit=(100.0,), joint_velocity=1.0)
    problem = replace(_problem(wrist), requirements=req)
    nlp = build_nlp(problem)
    x = nlp.coding.encode({"kp": (kp,), "kd": (kd,)})
    g = np.array(nlp.evaluate(x, nlp.parameter(None, 1, 0.0))[1]).ravel()
    rows = np.array(
        [v for v, n in zip(g, nlp.constraint_names, strict=True) if n == "joint velocity Link 1"]
    )
    got = 100.0 * np.sqrt(rows + 1.0)  # rows (qd / limit)^2 - 1, one per RK4 step
    h = problem.solver.discretisation.dt
    steps = np.arange(got.size) * h
    window = problem.solver.discretisation.duration
    assert got.size == round(window / h)  # every step, not the constraint grid
    sol = solve_ivp(
        lambda _t, s: [s[1], (kp * (1.0 - s[0]) - kd * s[1]) / inertia],
        (0.0, steps[-1]),
        [0.0, 0.0],
        "DOP853",
        dense_output=True,
        rtol=1e-11,
        atol=1e-12,
    )
    speed = np.abs(sol.sol(steps)[1])
    fine = np.abs(sol.sol(np.arange(0.0, 0.02, 1e-5))[1])
    peak, on_grid = fine.max(), np.abs(sol.sol(nlp.grid[:2])[1]).max()
    assert peak > 60.0 > 3 * on_grid  # the 20 ms grid alone would miss it
    # RK4 at 2 ms on wn h = 0.32, zeta = 0.79: within 0.2 % of the peak at the steps
    np.testing.assert_allclose(got, speed, atol=2e-3 * peak)
    # the steps come within 1 ms of the peak: qd is lower there by at most
    # |d3q/dt3| (1 ms)^2 / 2, about wn^2 * 67.5 rad/s * 5e-7 = 0.85 rad/s
    assert peak - 1.0 <= got.max() <= peak + 2e-3 * peak
