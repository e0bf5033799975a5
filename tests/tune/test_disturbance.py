"""DisturbanceRejection and scenarios that hold a position against a torque step: the NLP's
rows against a one-link PD loop integrated by scipy, the exact check against the damped
second-order response by hand, a small tuning checked by an independent simulation, the
TOML tables and the errors for bad values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from controlarm import ArmParams
from controlarm.arm import as_arm
from controlarm.tune import (
    DisturbanceRejection,
    Requirements,
    Scenario,
    TuningProblem,
    tune,
    verify,
)
from controlarm.tune._nlp import build_nlp
from controlarm.tune._settings import scenarios_from_tables
from controlarm.tune._verify import check_arms, verify_all_time

from ._small import BOUNDS, FAST, ONE, STEP

M, L, J, G = 1.0, 0.5, 0.05, 9.81  # ONE: a point mass on a 0.5 m link, J about the joint
INERTIA = M * L**2 + J
Q0 = 0.3  # the held angle, rad
SOLVER = FAST.replace(minimize_settling=False)


def _problem(arm=ONE, push=2.0, scenarios=None, **req) -> TuningProblem:
    sc = Scenario(disturbance=(push,), initial=(Q0,), name="push")
    return TuningProblem(
        controller="pd",
        arm=arm,
        scenarios=scenarios or (sc,),
        requirements=Requirements(**({"tau_max": 20.0} | req)),
        bounds=BOUNDS,
        solver=SOLVER,
        uncertainty=None,
    )


def _held(kp: float, gravity: float = G) -> float:
    """The PD's rest at the reference Q0: ``kp (Q0 - q) = m g L cos q``."""
    return brentq(lambda q: kp * (Q0 - q) - M * gravity * L * math.cos(q), Q0 - 1.0, Q0 + 1.0)


def _hand(kp: float, kd: float, d: float, t: np.ndarray, gravity: float = G) -> np.ndarray:
    """``q(t) - q_held`` of the one-link arm ``I qdd + m g L cos q = tau + d`` under
    ``tau = clip(kp (Q0 - q) - kd qd, +-20)``, from rest at the held angle, by Radau."""
    qh = _held(kp, gravity)

    def rhs(_, x):
        tau = np.clip(kp * (Q0 - x[0]) - kd * x[1], -20.0, 20.0)
        return [x[1], (tau + d - M * gravity * L * math.cos(x[0])) / INERTIA]

    sol = solve_ivp(rhs, (t[0], t[-1]), [qh, 0.0], "Radau", t_eval=t, rtol=1e-10, atol=1e-12)
    assert sol.success, sol.message
    return sol.y[0] - qh


def _rows(nlp, x, name: str) -> np.ndarray:
    g = np.array(nlp.evaluate(x, nlp.parameter(None, 1, 0.0))[1]).ravel()
    return np.array([v for v, n in zip(g, nlp.constraint_names, strict=True) if n == name])


def test_the_rows_are_the_deviation_of_a_pd_loop_integrated_by_hand():
    gains = {"kp": (100.0,), "kd": (6.0,)}
    peak, band = 0.05, 0.03
    problem = _problem(disturbance_peak=peak, disturbance_recovery=1.0, disturbance_band=band)
    nlp = build_nlp(problem)
    x = nlp.coding.encode(gains)
    e = _hand(100.0, 6.0, 2.0, nlp.grid)
    # rows (e / peak)^2 - 1 on the constraint grid, from rest at the held angle (e(0) = 0)
    got = peak * np.sqrt(_rows(nlp, x, "disturbance peak Link 1") + 1)
    np.testing.assert_allclose(got, np.abs(e), atol=2e-6)  # RK4 at 2 ms, smoothed law
    assert got[0] < 1e-9
    assert got.max() > 0.02  # it moves: d / kp alone is 0.02 rad
    late = _rows(nlp, x, "disturbance recovery Link 1")
    np.testing.assert_allclose(
        band * np.sqrt(late + 1), np.abs(e[nlp.grid >= 1.0 - 1e-9]), atol=2e-6
    )
    # for all time: the rest under the disturbance, kp (Q0 - q) + d = m g L cos q
    q_eq = brentq(lambda q: 100.0 * (Q0 - q) + 2.0 - M * G * L * math.cos(q), 0.0, 1.0)
    (rest,) = _rows(nlp, x, "disturbance rest in band Link 1")
    # (the NLP's law is smoothed near the torque limit, 20 N m: 3e-7 rad at 4.7 N m)
    assert band * math.sqrt(rest + 1) == pytest.approx(abs(q_eq - _held(100.0)), abs=1e-6)
    names = set(nlp.constraint_names)
    assert not any(n.startswith(("overshoot", "undershoot", "settling")) for n in names)


def test_the_exact_check_is_the_damped_second_order_response_to_a_torque_step():
    # without gravity the loop is I e'' + kd e' + kp e = d: e_ss = d / kp, and the peak
    # e_ss (1 + exp(-zeta pi / sqrt(1 - zeta^2))) at t = pi / w_d
    kp, kd, d, band = 100.0, 5.0, 2.0, 0.022  # e_ss 0.02, peak 0.024
    arm = ArmParams(masses=[M], lengths=[L], inertias=[J], gravity=0.0)
    problem = _problem(
        arm, d, disturbance_peak=0.05, disturbance_recovery=1.0, disturbance_band=band
    )
    v = verify_all_time(problem, {"kp": (kp,), "kd": (kd,)})
    checks = {c.requirement: c for c in v.checks}
    wn, zeta, ess = math.sqrt(kp / INERTIA), kd / (2 * math.sqrt(kp * INERTIA)), d / kp
    sigma, wd = zeta * wn, wn * math.sqrt(1 - zeta**2)

    def e(t):
        return ess * (
            1 - math.exp(-sigma * t) * (math.cos(wd * t) + sigma / wd * math.sin(wd * t))
        )

    # the error at rest is from the held angle: the offset d / kp
    assert v.equilibria[0].error == pytest.approx((-ess,), abs=1e-9)
    peak = ess * (1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)))
    assert checks["disturbance peak (rad)"].value == pytest.approx(peak, abs=1e-6)
    # recovery: the last time e leaves the band (e's extrema at k pi / w_d alternate about
    # e_ss; the last one above the band bounds the crossing)
    k = max(j for j in range(1, 20) if e(j * math.pi / wd) > band)
    t_rec = brentq(lambda t: e(t) - band, k * math.pi / wd, (k + 1) * math.pi / wd)
    assert checks["disturbance recovery (s)"].value == pytest.approx(t_rec, abs=2e-4)
    assert checks["disturbance peak (rad)"].holds
    assert checks["disturbance recovery (s)"].holds
    assert "steady-state error (%)" not in checks
    assert "overshoot (%)" not in checks
    # overdamped, the response creeps up to its offset d / kp: that is its peak, for all
    # time, though the run ends within the convergence tolerance below it
    slow = {c.requirement: c for c in verify(problem, {"kp": (kp,), "kd": (40.0,)})[1]}
    assert slow["disturbance peak (rad)"].value == pytest.approx(ess, rel=1e-9)
    # a band below the offset d / kp: the loop never recovers, for all time
    tight = _problem(
        arm, d, disturbance_peak=0.05, disturbance_recovery=1.0, disturbance_band=0.019
    )
    metrics, rec = verify(tight, {"kp": (kp,), "kd": (kd,)})
    rec = {c.requirement: c for c in rec}
    assert rec["disturbance recovery (s)"].value == math.inf
    # its step metrics: the peak of the torque -(kp e + kd e'), e' = e_ss w_n^2 / w_d
    # e^(-sigma t) sin(w_d t), on the 1 ms output grid; no settling time to hold back
    t = np.arange(0.0, 3.0, 0.001)
    de = ess * wn**2 / wd * np.exp(-sigma * t) * np.sin(wd * t)
    tau = kp * np.array([e(x) for x in t]) + kd * de
    assert metrics[0][0].peak_torque == pytest.approx(np.max(np.abs(tau)), abs=1e-5)
    assert metrics[0][0].settling_time == 0.0


def test_a_pd_tuned_against_a_push_meets_it_by_an_independent_simulation():
    req = {"disturbance_peak": 0.014, "disturbance_recovery": 0.3, "disturbance_band": 0.012}
    push = Scenario(disturbance=(5.0,), initial=(Q0,), name="push")
    problem = _problem(scenarios=(*STEP, push), **req)
    soft = {"kp": (100.0,), "kd": (10.0,)}
    before = {c.requirement: c for c in verify(problem, soft)[1] if c.scenario == "push"}
    assert not before["disturbance peak (rad)"].holds
    res = tune(problem, bound=False)
    assert res.success, res.message
    kp, kd = res.gains["kp"][0], res.gains["kd"][0]
    t = np.linspace(0.0, 3.0, 3001)
    e = _hand(kp, kd, 5.0, t)
    checks = {(c.requirement, c.scenario): c for c in res.checks}
    assert np.max(np.abs(e)) <= 0.014
    assert checks["disturbance peak (rad)", "push"].value == pytest.approx(
        np.max(np.abs(e)), abs=1e-5
    )
    assert np.all(np.abs(e[t >= 0.3]) <= 0.012)
    assert ("overshoot (%)", "step") in checks
    assert ("overshoot (%)", "push") not in checks
    assert checks["peak torque (N m)", "push"].holds  # torque limits do apply
    # the push does not hold back the settling time the search tightens (the step's)
    assert res.worst_settling_time == res.verified[0][0].settling_time


def test_gains_that_cannot_hold_the_position_fail_the_disturbance_requirement():
    # straight up, kp = 2 is below the gravity stiffness m g L = 4.9 N m/rad: the held
    # rest is unstable, and nothing is held to be pushed from
    up = Scenario(disturbance=(1.0,), initial=(math.pi / 2,), name="push")
    problem = _problem(scenarios=(up,), disturbance_peak=0.05)
    checks = {c.requirement: c for c in verify(problem, {"kp": (2.0,), "kd": (1.0,)})[1]}
    assert checks["disturbance peak (rad)"].value == math.inf
    assert not checks["disturbance peak (rad)"].holds


def test_scenario_tables_and_settings_reach_the_disturbance():
    tables = [{"name": "push", "disturbance": [0, 10, 0], "initial": [0.0, 0.5, 0.0]}]
    (sc,) = scenarios_from_tables(tables, as_arm(ArmParams.paper()))
    assert sc.disturbance == (0.0, 10.0, 0.0)
    assert (sc.initial, sc.amplitude) == ((0.0, 0.5, 0.0), (1.0, 1.0, 1.0))
    problem = _problem().with_changes(
        {"requirements.disturbance_peak": 0.05, "requirements.disturbance_recovery": "0.5"}
    )
    (req,) = [r for r in problem.requirements.items() if isinstance(r, DisturbanceRejection)]
    assert (req.peak, req.recovery) == (0.05, 0.5)
    assert req.bands(1).tolist() == pytest.approx([0.005])  # BAND_FRACTION of the peak
    assert problem.requirements.without(DisturbanceRejection).disturbance_peak is None
    # a scenario remade with another arm (as the robust tuning does) keeps its push
    heavier = dataclasses.replace(_problem().scenarios[0], arm=ONE.replace(payload=0.2))
    assert (heavier.disturbance, heavier.amplitude, heavier.initial) == ((2.0,), (1.0,), (Q0,))


def test_bad_values_are_refused_naming_them():
    with pytest.raises(ValueError, match="disturbance_peak must be finite and non-negative"):
        DisturbanceRejection(-0.01)
    with pytest.raises(ValueError, match="disturbance_peak must be positive"):
        Requirements(disturbance_peak=0.0)
    with pytest.raises(ValueError, match="disturbance_recovery must be positive"):
        DisturbanceRejection(0.01, recovery=0.0)
    with pytest.raises(ValueError, match="disturbance_recovery needs disturbance_peak"):
        Requirements(disturbance_recovery=0.5)
    with pytest.raises(ValueError, match="disturbance_band needs disturbance_recovery"):
        DisturbanceRejection(0.01, band=0.001)
    with pytest.raises(ValueError, match="disturbance_peak has 2 entries for 1 joints"):
        _problem(disturbance_peak=(0.01, 0.02))
    with pytest.raises(ValueError, match="at least one non-zero, got"):
        Scenario(disturbance=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="disturbance must be torques"):
        Scenario(disturbance="push")
    with pytest.raises(ValueError, match="disturbance has 2 entries, initial 3"):
        Scenario(disturbance=(1.0, 2.0), initial=(0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match="takes no step amplitude"):
        Scenario(disturbance=(1.0,), amplitude=(0.5,))
    short = _problem(disturbance_peak=0.05, disturbance_recovery=3.0)
    with pytest.raises(ValueError, match=r"before the recovery time 3 s; lengthen solver\.dur"):
        build_nlp(short)
    pushed = _problem(disturbance_peak=0.05)
    with pytest.raises(ValueError, match="check on many arms runs the problem's first"):
        check_arms(pushed, {"kp": (100.0,), "kd": (6.0,)}, [pushed.arm])
