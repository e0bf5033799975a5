"""Torque disturbances on sampled loops: the sampled PD held at a pose and pushed by a
10 N m step, against a zero-order hold written by hand (the torque computed at each
instant, the arm integrated by scipy between instants); the sampled NLP's rows against
the same; and a small sampled tuning against a push whose exact check holds, confirmed
by the hand-written loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import controlarm
from controlarm.arm import as_arm
from controlarm.tune import Scenario, tune
from controlarm.tune._nlp import build_nlp
from controlarm.tune._verify import verify_all_time

from ._small import ONE
from .test_disturbance import INERTIA, Q0, G, L, M, _problem, _rows

ARM = as_arm(ONE)

TS = 0.005  # the controller's sample time, s
PUSH = 10.0  # N m
TAU_MAX = 40.0
KP, KD = 200.0, 8.0
GAINS = {"kp": (KP,), "kd": (KD,)}


def _held(kp: float) -> float:
    """The sampled PD's rest at Q0 (a fixed point of the map: the arm at rest under the
    held torque, ``kp (Q0 - q) = m g L cos q``)."""
    return brentq(lambda q: kp * (Q0 - q) - M * G * L * math.cos(q), Q0 - 1.0, Q0 + 1.0)


def _zoh(kp: float, kd: float, d: float, samples: int) -> np.ndarray:
    """``q - q_held`` at the sample instants of the one-link arm under the sampled PD
    ``tau_k = clip(kp (Q0 - q_k) - kd qd_k, +-TAU_MAX)`` held over each sample, plus
    ``d``, from rest at the held angle; the arm by DOP853 between instants."""
    qh = _held(kp)
    x = np.array([qh, 0.0])
    out = [x[0]]
    for _ in range(samples):
        tau = float(np.clip(kp * (Q0 - x[0]) - kd * x[1], -TAU_MAX, TAU_MAX)) + d

        def rhs(_, z, tau=tau):
            return [z[1], (tau - M * G * L * math.cos(z[0])) / INERTIA]

        sol = solve_ivp(rhs, (0.0, TS), x, "DOP853", rtol=1e-11, atol=1e-13)
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out.append(x[0])
    return np.array(out) - qh


def _sampled(**req):
    push = Scenario(disturbance=(PUSH,), initial=(Q0,), name="push")
    problem = _problem(scenarios=(push,), **({"tau_max": TAU_MAX} | req))
    return dataclasses.replace(problem, sample_time=TS)


def test_a_sampled_loop_adds_the_disturbance_to_the_held_torque():
    ctrl = controlarm.pd(KP, KD, n=1, dt=TS, tau_max=TAU_MAX)
    loop = controlarm.closed_loop(ARM, ctrl, disturbance=True)
    assert loop.input_labels == ["q_ref[0]", "d[0]"]
    assert controlarm.closed_loop(ARM, ctrl).input_labels == ["q_ref[0]"]
    T = np.arange(0.0, 1.0 + TS / 2, TS)
    U = np.vstack([np.full(T.size, Q0), np.full(T.size, PUSH)])
    x0 = np.zeros(loop.nstates)
    x0[0] = _held(KP)
    resp = controlarm.simulate(loop, T, U, x0, rtol=1e-10, atol=1e-12)
    e = _zoh(KP, KD, PUSH, T.size - 1)
    np.testing.assert_allclose(resp.outputs[0] - x0[0], e, atol=1e-8)
    # the outputs tau are the controller's, without the push
    tau = np.clip(KP * (Q0 - resp.outputs[0]) - KD * resp.outputs[1], -TAU_MAX, TAU_MAX)
    np.testing.assert_allclose(resp.outputs[2], tau, atol=1e-7)
    assert np.max(np.abs(e)) > 0.05  # it moves: d / kp alone is 0.05 rad
    with pytest.raises(ValueError, match="sensors and timing are not available"):
        loop.with_options(timing=controlarm.simulation.Timing(computation_delay=1e-3))


def test_the_exact_check_of_a_sampled_push_is_the_zero_order_hold_by_hand():
    problem = _sampled(disturbance_peak=0.2, disturbance_recovery=1.0, disturbance_band=0.055)
    v = verify_all_time(problem, GAINS)
    checks = {c.requirement: c for c in v.checks}
    e = _zoh(KP, KD, PUSH, round(1.5 / TS))  # on the sample instants, as the check
    assert checks["disturbance peak (rad)"].value == pytest.approx(np.max(np.abs(e)), abs=1e-7)
    # at rest under the push: kp (Q0 - q) + d = m g L cos q
    q_eq = brentq(lambda q: KP * (Q0 - q) + PUSH - M * G * L * math.cos(q), 0.0, 1.0)
    assert v.equilibria[0].state[0] == pytest.approx(q_eq, abs=1e-9)
    assert v.equilibria[0].sample_time == TS
    # recovery into the band: the last sample outside it, interpolated to the next
    out = np.flatnonzero(np.abs(e) > 0.055)
    k = int(out[-1])
    t_rec = TS * (k + (abs(e[k]) - 0.055) / (abs(e[k]) - abs(e[k + 1])))
    assert checks["disturbance recovery (s)"].value == pytest.approx(t_rec, abs=1e-6)


def test_the_sampled_nlp_rows_follow_the_zero_order_hold_by_hand():
    peak = 0.2
    nlp = build_nlp(_sampled(disturbance_peak=peak))
    x = nlp.coding.encode(GAINS)
    got = peak * np.sqrt(_rows(nlp, x, "disturbance peak Link 1") + 1)
    e = _zoh(KP, KD, PUSH, round(nlp.grid[-1] / TS))
    # the rows on the constraint grid, sample instants; the NLP's RK4 between them
    np.testing.assert_allclose(got, np.abs(e[np.rint(nlp.grid / TS).astype(int)]), atol=2e-6)


def test_a_sampled_pd_tuned_against_a_push_holds_by_the_hand_written_loop():
    req = {"disturbance_peak": 0.04, "disturbance_recovery": 0.4, "disturbance_band": 0.03}
    problem = _sampled(**req)
    # one RK4 step per sample over 1 s; the torque that holds the push is the same for
    # any gains: the effort weight only keeps IPOPT's steps short
    solver = problem.solver.replace(duration=1.0, dt=TS, effort_weight=1e-3)
    problem = dataclasses.replace(problem, solver=solver)
    before = {c.requirement: c for c in verify_all_time(problem, GAINS).checks}
    assert not before["disturbance peak (rad)"].holds  # the start does not meet it
    res = tune(problem, bound=False)
    assert res.success, res.message
    kp, kd = res.gains["kp"][0], res.gains["kd"][0]
    e = _zoh(kp, kd, PUSH, round(3.0 / TS))
    checks = {c.requirement: c for c in res.checks}
    assert checks["disturbance peak (rad)"].holds
    assert checks["disturbance recovery (s)"].holds
    assert np.max(np.abs(e)) <= 0.04
    assert checks["disturbance peak (rad)"].value == pytest.approx(np.max(np.abs(e)), abs=1e-6)
    t = TS * np.arange(e.size)
    assert np.all(np.abs(e[t >= 0.4]) <= 0.03)


def test_the_linearised_sampled_loop_takes_the_disturbance_inputs():
    # at a rest under the push (the reference offset so that q = Q0 holds it), B's columns
    # are the per-sample map's derivatives in the references and the torques d, here by
    # central differences of the map itself
    ctrl = controlarm.pd(KP, KD, n=1, dt=TS, tau_max=TAU_MAX)
    loop = controlarm.closed_loop(ARM, ctrl, disturbance=True)
    q_ref = Q0 + (M * G * L * math.cos(Q0) - PUSH) / KP
    x0, u0 = np.array([Q0, 0.0]), np.array([q_ref, PUSH])
    ss = controlarm.linearize(loop, x0, u0)
    assert ss.input_labels == ["q_ref[0]", "d[0]"]
    F = loop.sample_function(controlarm.simulation.RK4(20), codegen=False)
    pa, pc = loop.param_vectors(None)

    def step(u):
        return np.array(F(x0, u, pa, pc)[0]).ravel()

    h = 1e-6
    fd = np.column_stack([(step(u0 + h * e) - step(u0 - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(ss.B, fd, atol=1e-8)
    assert abs(fd[1, 1]) > 0.01  # the push moves the arm within one sample
