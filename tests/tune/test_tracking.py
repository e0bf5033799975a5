"""TrackingError and scenarios that follow a trajectory: the rows against numpy, a small
PD tuned along three waypoints and checked by an independent simulation written by
hand, the TOML tables, and the errors for bad values."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import controlarm
from controlarm.arm import as_arm
from controlarm.tune import (
    NLPSignals,
    Requirements,
    Scenario,
    TrackingError,
    TuningProblem,
    tune,
    verify,
)
from controlarm.tune._nlp import build_nlp
from controlarm.tune._settings import scenarios_from_tables

from ._small import BOUNDS, FAST, ONE, STEP

TIMES = (0.0, 1.0, 2.0)
POINTS = (0.0, 1.0, 0.5)
MOVE = controlarm.waypoints([[p] for p in POINTS], times=TIMES)
# ISE (ITAE weighs the hold after the move and stalls at the kp bound); some effort keeps kd
SOLVER = FAST.replace(duration=3.0, minimize_settling=False, objective="ise", effort_weight=1e-3)


def _hand_reference(t: np.ndarray) -> np.ndarray:
    """The quintic waypoint trajectory by hand: rest-to-rest ``s = 10 u^3 - 15 u^4 + 6 u^5``
    on each segment, holding before the first and after the last waypoint."""
    q = np.full_like(t, POINTS[0], dtype=float)
    for t0, t1, a, b in zip(TIMES, TIMES[1:], POINTS, POINTS[1:], strict=False):
        u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        q += (b - a) * (10 * u**3 - 15 * u**4 + 6 * u**5)
    return q


def _problem(scenarios=None, **req) -> TuningProblem:
    return TuningProblem(
        controller="pd",
        arm=ONE,
        scenarios=scenarios or (Scenario(reference=MOVE, name="pick"),),
        requirements=Requirements(**({"tau_max": 20.0} | req)),
        bounds=BOUNDS,
        solver=SOLVER,
        uncertainty=None,
    )


def _signals(q: np.ndarray, grid: np.ndarray, trajectory=MOVE) -> NLPSignals:
    none = dict.fromkeys(("progress", "rest", "torque", "velocity", "margin", "settle"))
    return NLPSignals(
        grid=grid,
        **none,
        settling_search=False,
        saturated=True,
        terminal=None,
        terminal_tol=0.0,
        keep=1.0,
        angles=ca.DM(q),
        trajectory=trajectory,
    )


def test_the_rows_are_the_squared_error_and_its_mean_up_to_the_trajectorys_end():
    grid = np.arange(0.0, 3.0, 0.02)
    q = _hand_reference(grid)[None, :] + 0.01 * np.sin(3.0 * grid)[None, :]
    req = TrackingError(0.02, rms=0.005)
    peak, rms = req.rows(_signals(q, grid), 0, 0.02)
    e = q[0] - _hand_reference(grid)
    np.testing.assert_allclose(np.array(peak.values).ravel(), (e / 0.02) ** 2 - 1, atol=1e-12)
    moving = grid <= TIMES[-1] + 1e-9
    np.testing.assert_allclose(float(rms.values), np.mean(e[moving] ** 2) / 0.005**2 - 1)
    assert req.rows(_signals(q, grid, trajectory=None), 0, 0.02) == []  # a step: no rows


def test_the_nlp_tracks_the_trajectory_and_drops_the_steps_shape_there_only():
    problem = _problem(
        scenarios=(Scenario(reference=MOVE, name="pick"), *STEP), tracking_error=0.03
    )
    names = set(build_nlp(problem).constraint_names)
    assert "tracking error Link 1 (pick)" in names
    assert "overshoot Link 1 (step)" in names
    assert not any(n.startswith("overshoot") and "(pick)" in n for n in names)
    assert not any(n.startswith("tracking") and "(step)" in n for n in names)


def _hand_simulation(gains: dict, t: np.ndarray) -> np.ndarray:
    """The one-link arm, ``(m L^2 + J) qdd + m g L cos q = tau``, under the PD
    ``tau = clip(kp (q_ref - q) - kd qd, +-20)``, integrated by scipy's Radau."""
    m, L, J, g = 1.0, 0.5, 0.05, 9.81
    kp, kd = gains["kp"][0], gains["kd"][0]

    def rhs(time, x):
        ref = _hand_reference(np.array([time]))[0]
        tau = np.clip(kp * (ref - x[0]) - kd * x[1], -20.0, 20.0)
        return [x[1], (tau - m * g * L * math.cos(x[0])) / (m * L**2 + J)]

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, 0.0], "Radau", t_eval=t, rtol=1e-9, atol=1e-11)
    assert sol.success, sol.message
    return sol.y[0]


def test_a_pd_tuned_along_three_waypoints_meets_its_tracking_error_by_hand(tmp_path):
    problem = _problem(tracking_error=0.03, tracking_rms=0.015)
    stiff = {"kp": (500.0,), "kd": (25.0,)}  # well damped, but it lags the move
    before = {c.requirement: c for c in verify(problem, stiff)[1]}
    assert not before["tracking error (rad)"].holds
    res = tune(problem, bound=False)
    assert res.success, res.message
    checks = {c.requirement: c for c in res.checks}
    assert "overshoot (%)" not in checks  # the step's shape is not the trajectory's
    assert checks["tracking error (rad)"].holds
    assert checks["RMS tracking error (rad)"].holds
    t = np.linspace(0.0, 3.0, 3001)
    e = _hand_simulation(res.gains, t) - _hand_reference(t)
    # the run to rest goes beyond 3 s, where the error has decayed to the offset at rest
    assert np.max(np.abs(e)) <= 0.03 * (1 + 1e-6)
    assert checks["tracking error (rad)"].value == pytest.approx(np.max(np.abs(e)), abs=1e-5)
    moving = t <= TIMES[-1]
    rms = math.sqrt(np.mean(e[moving] ** 2))
    assert checks["RMS tracking error (rad)"].value == pytest.approx(rms, abs=1e-5)
    # the results file keeps the trajectory: the loaded controller is fed the same move
    from controlarm.tune import load_controller
    from controlarm.tune._report import gains_toml

    (tmp_path / "gains.toml").write_text(gains_toml([res]))
    loaded = load_controller(tmp_path / "gains.toml", res.problem.name)
    np.testing.assert_array_equal(loaded.references[0].evaluate(t)[0], MOVE.evaluate(t)[0])


def test_a_scenario_table_with_waypoints_follows_them():
    tables = [{"name": "pick", "waypoints": [[p] for p in POINTS], "times": list(TIMES)}]
    (sc,) = scenarios_from_tables(tables, as_arm(ONE))
    assert sc.reference == MOVE
    assert (sc.initial, sc.amplitude) == ((0.0,), (0.5,))
    assert _problem(scenarios=(sc,)).reference_for(sc) == MOVE
    with pytest.raises(ValueError, match=r"scenario 1: .*needs waypoints"):
        scenarios_from_tables([{"times": [0.0, 1.0]}], as_arm(ONE))
    with pytest.raises(ValueError, match="scenario 1: waypoints: times must have shape"):
        scenarios_from_tables([{"waypoints": [[0.0], [1.0]], "times": [0.0]}], as_arm(ONE))


def test_bad_values_are_refused_naming_them():
    with pytest.raises(ValueError, match="tracking_error must be positive"):
        TrackingError(0.0)
    with pytest.raises(ValueError, match="tracking_error must be finite and non-negative"):
        Requirements(tracking_error=-1e-3)
    with pytest.raises(ValueError, match="tracking_rms must be positive"):
        TrackingError(1e-3, rms=0.0)
    with pytest.raises(ValueError, match="tracking_rms needs tracking_error"):
        Requirements(tracking_rms=1e-3)
    with pytest.raises(ValueError, match="tracking_error has 2 entries for 1 joints"):
        _problem(tracking_error=(0.01, 0.02))
    with pytest.raises(ValueError, match="reference must be a controlarm Reference"):
        Scenario(reference=[[0.0], [1.0]])
    with pytest.raises(ValueError, match="amplitude must be the reference's end minus"):
        Scenario(reference=MOVE, amplitude=(1.0,))
    with pytest.raises(ValueError, match="ends where it starts on link"):
        Scenario(reference=controlarm.waypoints([[0.0], [1.0], [0.0]], times=TIMES))
    with pytest.raises(ValueError, match="has no end"):
        Scenario(reference=controlarm.ramp(0.5))
    short = _problem(tracking_error=0.03)
    short = dataclasses.replace(short, solver=SOLVER.replace(duration=1.5))
    with pytest.raises(ValueError, match=r"before the trajectory does.*solver\.duration"):
        build_nlp(short)


def test_a_trajectory_alone_is_not_searched_for_a_settling_time():
    # the settling rows are the step's: with only a trajectory there is nothing to tighten
    problem = _problem(tracking_error=0.03)
    problem = dataclasses.replace(problem, solver=SOLVER.replace(minimize_settling=True))
    res = tune(problem, bound=False)
    assert res.runs
    assert all(r.settling_bound is None for r in res.runs)
