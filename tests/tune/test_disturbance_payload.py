"""A payload picked up at t = 0 while the loop holds a pose (``Scenario(payload=m)``):
the exact check and the NLP's rows against the one-link arm carrying the payload
integrated by scipy from the rest of the arm without it; two pick-ups that differ only in
the mass in one NLP; the record and TOML tables; and the errors for bad values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from controlarm import ArmParams
from controlarm.arm import as_arm
from controlarm.tune import Scenario
from controlarm.tune._nlp import build_nlp
from controlarm.tune._scenario_runs import read_scenario, scenario_record, scenario_start
from controlarm.tune._settings import scenarios_from_tables
from controlarm.tune._verify import (
    check_arms,
    exact_loops,
    gain_params,
    verify,
    verify_all_time,
)

from ._small import ONE
from .test_disturbance import INERTIA, Q0, G, L, M, _held, _problem

KP, KD = 100.0, 6.0
GAINS = {"kp": (KP,), "kd": (KD,)}


def _lifted(m: float, t: np.ndarray, kp: float = KP, kd: float = KD, d: float = 0.0):
    """``q(t) - q_held`` of the one-link arm carrying ``m`` more at its tip (a point mass
    at L, with the link's: ``(I + m L^2) qdd + (M + m) g L cos q = tau + d``) under the
    PD, from rest at the held angle of the arm without it, by DOP853."""
    qh = _held(kp)

    def rhs(_, x):
        tau = np.clip(kp * (Q0 - x[0]) - kd * x[1], -20.0, 20.0)
        return [x[1], (tau + d - (M + m) * G * L * math.cos(x[0])) / (INERTIA + m * L**2)]

    sol = solve_ivp(rhs, (t[0], t[-1]), [qh, 0.0], "DOP853", t_eval=t, rtol=1e-11, atol=1e-13)
    assert sol.success, sol.message
    return sol.y[0] - qh


def _lift(m: float = 0.5, **kw) -> Scenario:
    return Scenario(payload=m, initial=(Q0,), name=f"lift {m:g}", **kw)


def test_the_exact_check_is_the_payload_arm_from_the_rest_without_it():
    problem = _problem(
        scenarios=(_lift(),),
        disturbance_peak=0.05,
        disturbance_recovery=1.0,
        disturbance_band=0.03,
    )
    v = verify_all_time(problem, GAINS)
    checks = {c.requirement: c for c in v.checks}
    t = np.linspace(0.0, 3.0, 3001)
    e = _lifted(0.5, t)
    assert checks["disturbance peak (rad)"].value == pytest.approx(np.max(np.abs(e)), abs=1e-6)
    assert np.max(np.abs(e)) > 0.02  # it sags: 0.5 kg at 0.5 m on kp = 100
    # at rest carrying it: kp (Q0 - q) = (M + m) g L cos q
    q_eq = brentq(lambda q: KP * (Q0 - q) - 1.5 * G * L * math.cos(q), 0.0, 1.0)
    assert v.equilibria[0].state[0] == pytest.approx(q_eq, abs=1e-9)
    # the recovery: the static sag is q_eq - q_held, 24 mrad, inside the 30 mrad band
    late = t[np.flatnonzero(np.abs(e) > 0.03)[-1] + 1] if np.any(np.abs(e) > 0.03) else 0.0
    assert checks["disturbance recovery (s)"].value == pytest.approx(late, abs=2e-3)
    assert "overshoot (%)" not in checks
    # the run starts where the arm without the payload rests (a loaded record's too)
    ctrl, (loop,) = exact_loops(problem)
    x0 = scenario_start(loop, problem.scenarios[0], gain_params(ctrl, GAINS))
    assert x0[0] == pytest.approx(_held(KP), abs=1e-10)
    assert loop.params["arm.payload"] == 0.5  # the loop's arm carries it


def test_a_pick_up_and_a_push_together():
    problem = _problem(scenarios=(_lift(disturbance=(2.0,)),), disturbance_peak=0.1)
    (peak,) = [c for c in verify(problem, GAINS)[1] if c.requirement.startswith("dist")]
    t = np.linspace(0.0, 3.0, 3001)
    assert peak.value == pytest.approx(np.max(np.abs(_lifted(0.5, t, d=2.0))), abs=1e-6)


def test_the_nlp_rows_follow_each_payload_arm():
    # two pick-ups that differ only in the mass: one mapped call of their shooting, each
    # scenario's arm carrying its own payload
    problem = _problem(scenarios=(_lift(0.5), _lift(1.0)), disturbance_peak=0.2)
    nlp = build_nlp(problem)
    x = nlp.coding.encode(GAINS)
    g = np.array(nlp.evaluate(x, nlp.parameter(None, 2, 0.0))[1]).ravel()
    for m in (0.5, 1.0):
        name = f"disturbance peak Link 1 (lift {m:g})"
        rows = np.array([v for v, n in zip(g, nlp.constraint_names, strict=True) if n == name])
        got = 0.2 * np.sqrt(rows + 1)
        np.testing.assert_allclose(got, np.abs(_lifted(m, nlp.grid)), atol=2e-6)
        assert got[0] < 1e-9  # from rest at the held angle of the arm without it


def test_records_and_tables_carry_the_payload():
    sc = _lift(0.5)
    assert (sc.disturbance, sc.amplitude, sc.payload) == ((0.0,), (1.0,), 0.5)
    assert read_scenario("here", scenario_record(sc)) == sc
    assert dataclasses.replace(sc, arm=ONE.replace(masses=(2.0,))).payload == 0.5
    assert sc.carrying(as_arm(ArmParams.paper())).payload == 0.5
    arm = as_arm(ArmParams.paper())
    held, step = scenarios_from_tables(
        [
            {"name": "lift", "payload": 2.0, "initial": [0.0, 0.5, 0.0]},
            {"name": "heavy step", "payload": 2.0, "amplitude": [0.5, 0.5, 0.5]},
        ],
        arm,
    )
    # a table that holds a pose picks the payload up; a step's arm carries it from rest
    assert (held.payload, held.arm, held.disturbance) == (2.0, None, (0.0, 0.0, 0.0))
    assert step.payload is None
    assert step.arm.payload == 2.0
    with pytest.raises(ValueError, match="scenario 1: payload must be a positive number"):
        scenarios_from_tables([{"payload": 0.0, "initial": [0.0, 0.5, 0.0]}], arm)


def test_bad_payloads_are_refused_naming_them():
    with pytest.raises(ValueError, match="payload must be a positive finite mass, kg"):
        Scenario(payload=-1.0, initial=(Q0,))
    with pytest.raises(ValueError, match="payload must be a positive finite mass"):
        Scenario(payload="heavy", initial=(Q0,))
    with pytest.raises(ValueError, match="takes no step amplitude"):
        Scenario(payload=1.0, amplitude=(0.5,), initial=(Q0,))
    problem = _problem(scenarios=(_lift(),), disturbance_peak=0.05)
    with pytest.raises(ValueError, match=r"check on many arms .* with a payload picked up"):
        check_arms(problem, GAINS, [problem.arm])
