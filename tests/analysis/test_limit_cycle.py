"""Limit cycles: the detector on known signals, the describing function by hand, and the
paper's PID hunting on a sticking elbow against an independent simulation."""

from __future__ import annotations

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad

import controlarm
from controlarm.analysis import describing_function_pid, limit_cycle

from ..simulation.test_stickslip_held_out import held_out


def _response(t, *rows, labels=None):
    y = np.vstack(rows)
    labels = labels or [f"q[{i}]" for i in range(len(rows))]
    return ct.TimeResponseData(t, y, issiso=False, output_labels=labels)


def test_a_sine_a_decay_a_rest_and_a_growth_are_told_apart():
    t = np.linspace(0.0, 30.0, 3001)
    period = 1.7
    resp = _response(
        t,
        0.2 + 0.05 * np.sin(2 * np.pi * t / period + 0.3),
        np.exp(-0.2 * t) * np.sin(5 * t),
        1.0 + 1e-9 * np.sin(t),
        np.exp(0.05 * t) * np.sin(4 * t),
    )
    cycle = limit_cycle(resp)
    assert cycle.oscillating
    assert cycle.status == ("oscillating", "converging", "rest", "growing")
    assert_allclose(cycle.period, period, rtol=1e-6)
    # a sampled peak is low by at most 1 - cos(w dt / 2)
    low = 1 - math.cos(2 * np.pi / period * (t[1] - t[0]) / 2)
    assert 0.05 * (1 - low) <= cycle.amplitude[0] <= 0.05
    assert_allclose(cycle.centre[0], 0.2, atol=1e-5)
    assert cycle.periodicity[0] < 1e-4
    # what is left over the tail's last third (25 s to 30 s): half the range of two peaks
    # of opposite sign, the later within a period of 25 s
    assert math.exp(-0.2 * (25.1 + 2 * math.pi / 5)) <= cycle["q[1]"]["residual"] <= math.exp(-5.0)


def test_a_stick_slip_waveform_on_an_uneven_grid():
    # held flat, then a quick slip: a hunting joint's shape, with its period irrational
    period = math.sqrt(7.0)
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0, 40.0], rng.uniform(0.0, 40.0, 6000)]))
    phase = (t / period) % 1.0
    wave = np.where(phase < 0.4, 1.0, np.where(phase < 0.5, 1 - 20 * (phase - 0.4), -1.0))
    wave = np.where(phase >= 0.9, -1 + 20 * (phase - 0.9), wave)
    cycle = limit_cycle(_response(t, 0.003 * wave), tail=0.8)
    assert cycle.status == ("oscillating",)
    assert_allclose(cycle.period, period, rtol=1e-4)
    assert_allclose(cycle.amplitude[0], 0.003, rtol=1e-3)


def test_a_slow_drift_is_no_cycle():
    t = np.linspace(0.0, 50.0, 2001)
    cycle = limit_cycle(_response(t, 1e-3 * np.exp(-t / 90.0)))
    assert not cycle.oscillating
    assert math.isnan(cycle.period)
    assert "no sustained oscillation" in cycle.message


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tail": 0.0}, "tail"),
        ({"atol": -1.0}, "atol"),
        ({"min_cycles": 1}, "min_cycles"),
        ({"decay": 1.0}, "decay"),
        ({"signals": ["q[7]"]}, "signals"),
    ],
)
def test_bad_options_are_refused_by_name(kwargs, match):
    t = np.linspace(0.0, 1.0, 101)
    with pytest.raises(ValueError, match=match):
        limit_cycle(_response(t, np.sin(t)), **kwargs)


def test_the_describing_function_balance_by_hand():
    # linearly unstable PID (J ki > kd k): Coulomb friction's DF 4 Fc / (pi A w) balances
    J, kp, ki, kd, fc = 0.8, 50.0, 900.0, 6.0, 1.5
    df = describing_function_pid(J, kp, ki, kd, fc)
    assert df.exists
    assert not df.linear_stable
    assert not df.stable
    w = math.sqrt(kp / J)
    assert_allclose(df.frequency, w, rtol=1e-12)
    G = ct.tf([1, 0, 0], [J, kd, kp, ki])  # friction torque -> velocity
    N = 4 * fc / (math.pi * df.amplitude * w)
    assert_allclose(N * G(1j * w), -1.0, atol=1e-9)
    # with Stribeck: the DF is the first Fourier coefficient of f(V sin t) over V
    fs, vs = 2.5, 0.05
    df = describing_function_pid(J, kp, ki, kd, fc, static=fs, stribeck_velocity=vs)
    V = df.velocity_amplitude

    def f(theta):
        v = V * math.sin(theta)
        return (fc + (fs - fc) * math.exp(-((v / vs) ** 2))) * np.sign(v) * math.sin(theta)

    N = quad(f, 0, 2 * math.pi, points=[math.pi], limit=200)[0] / (math.pi * V)
    assert_allclose(N * G(1j * w), -1.0, atol=1e-6)
    # a stable frictionless loop: no balance
    stable = describing_function_pid(J, kp, 1.0, kd, fc)
    assert not stable.exists
    assert stable.linear_stable
    assert math.isnan(stable.amplitude)
    with pytest.raises(ValueError, match="static"):
        describing_function_pid(J, kp, ki, kd, fc, static=1.0)
    with pytest.raises(ValueError, match="inertia"):
        describing_function_pid(0.0, kp, ki, kd, fc)


# -- the worked example: the paper's arm, the elbow sticking, the paper's PID -----------

ELBOW = {"coulomb": (0.0, 1.0, 0.0), "static": (0.0, 2.0, 0.0), "stribeck_velocity": 0.01}
HUNTING = {"kp": (90.0, 100.0, 75.0), "ki": (300.0, 600.0, 300.0), "kd": (90.0, 15.0, 15.0)}


def _held_out_cycle(params, gains, T):
    """Period and amplitude of the elbow's cycle from the held-out simulator's own events:
    the time between breakaways in the same direction, half the range of the rest points."""
    t = np.linspace(0.0, T, int(T * 20) + 1)
    sim = held_out(params, (gains["kp"], gains["ki"], gains["kd"]), [1.0, 1.0, 1.0])
    x, log = sim.simulate(t, np.zeros(9), rtol=1e-5, atol=1e-8)  # enough for 2 %
    late = [te for te, j, mode in log if j == 1 and mode == 1.0 and te > T / 2]
    period = float(np.mean(np.diff(late)))
    q = x[1, t > T / 2]
    return period, 0.5 * float(q.max() - q.min())


def test_the_papers_pid_hunts_on_a_sticking_elbow_as_an_independent_simulation_does():
    params = replace(controlarm.ArmParams.paper(), **ELBOW)
    loop = controlarm.closed_loop(controlarm.planar_arm(params), controlarm.pid(**HUNTING))
    T = 30.0  # the elbow's cycle (2.09 s) is established within 15 s
    resp = controlarm.simulate(loop, np.linspace(0.0, T, int(T * 100) + 1), 1.0)
    cycle = limit_cycle(resp)
    assert cycle.oscillating, cycle.message
    assert cycle.status[1] == "oscillating"
    period, amplitude = _held_out_cycle(params, HUNTING, T)
    assert_allclose(cycle.period, period, rtol=0.02)
    assert_allclose(cycle["q[1]"]["amplitude"], amplitude, rtol=0.02)
    # the describing function of friction on velocity sees no cycle: the frictionless
    # loop is stable at the elbow, and the hunting is stick-slip
    J = controlarm.planar_arm(params).mass_matrix([1.0, 1.0, 1.0])[1, 1]
    df = describing_function_pid(J, 100.0, 600.0, 15.0, 1.0, static=2.0, stribeck_velocity=0.01)
    assert not df.exists
    assert df.linear_stable
    # the paper's own integral gain (1) winds too slowly to break the elbow away again
    paper = controlarm.closed_loop(
        controlarm.planar_arm(params), controlarm.pid(**controlarm.PAPER_GAINS["pid"])
    )
    calm = limit_cycle(controlarm.simulate(paper, np.linspace(0.0, T, 301), 1.0))
    assert not calm.oscillating, calm.message
