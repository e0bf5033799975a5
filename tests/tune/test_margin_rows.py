"""The NLP's phase- and gain-margin rows against python-control's margins of known loops:
a row holds exactly where the margin does (to the interpolation's accuracy), also on
loops whose sensitivity leaves the disks the earlier rows asked for, and its value is
the shortfall at the crossing computed by hand from python-control's margin."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import control as ct
import numpy as np
import pytest

from controlarm.analysis import classical_margins, disk_margin
from controlarm.tune import GainMargin, PhaseMargin
from controlarm.tune._margin_rows import CROSSING_OMEGA, crossing_function, crossing_row

from ._small import small
from .test_margin_requirements import PID, _hand_loop, _linear, _signals

s = ct.tf("s")
LOOPS = {
    # PM 50.75 deg, |S| peak 1.68 (the 45 deg disk |S| <= 1.307 refuses it), GM 15.6 dB
    "lag, k = 4": 4 / ((s + 1) ** 2 * (0.1 * s + 1)),
    # GM 12.11 dB, disk margin 0.567 (the 6 dB disk margin 0.665 refuses it), PM 36.4 deg
    "lag, k = 6": 6 / ((s + 1) ** 2 * (0.1 * s + 1)),
    # PM 27.6 deg, GM 9.6 dB
    "lag, k = 8": 8 / ((s + 1) ** 2 * (0.1 * s + 1)),
    # held up against gravity: L(0) = -2.2, a gain-decrease margin of 6.85 dB at w = 0
    "upright PD": 2.2 * (0.5 * s + 1) / ((s**2 - 1) * (0.05 * s + 1)),
    # a PID on a double integrator with a derivative filter: crossover at the lead
    "lead": 31.6 * (s + 1) / (s**2 * (s + 10)),
}
PM_TOL, GM_TOL = 0.3, 0.05  # deg, dB: the rows' interpolation between 16 nodes per decade


def _sensitivity(L: ct.LTI) -> np.ndarray:
    return np.ravel(ct.frequency_response(ct.feedback(1, L), CROSSING_OMEGA).complex)


@pytest.mark.parametrize("name", list(LOOPS))
def test_a_row_holds_exactly_where_the_margin_does(name):
    L = LOOPS[name]
    assert np.linalg.eigvals(ct.ss(ct.feedback(L, 1)).A).real.max() < 0  # closed loop stable
    m = classical_margins(L)
    pm, gm = m.phase_margin, abs(m.gain_margin)
    S = _sensitivity(L)
    for limit in (20.0, 30.0, 40.0, 45.0, 50.0, 55.0, 60.0, 80.0):
        if abs(limit - pm) > PM_TOL:
            assert (crossing_row(S, CROSSING_OMEGA, "phase", limit) <= 0) == (pm >= limit)
    for limit in (3.0, 6.0, 6.5, 7.0, 9.0, 10.0, 12.0, 12.5, 15.0, 16.0, 20.0):
        if abs(limit - gm) > GM_TOL:
            assert (crossing_row(S, CROSSING_OMEGA, "gain", limit) <= 0) == (gm >= limit)


def test_the_disks_and_the_margins_disagree_on_these_loops():
    # the earlier rows: |S| <= 1 / (2 sin(PM / 2)) for the phase margin, the disk
    # margin 2 (G - 1) / (G + 1) for the gain margin; python-control's own figures
    w = np.geomspace(1e-3, 1e3, 20001)
    peak = np.abs(ct.frequency_response(ct.feedback(1, LOOPS["lag, k = 4"]), w).complex).max()
    assert peak > 1 / (2 * math.sin(math.radians(22.5)))  # the 45 deg disk refuses it
    assert ct.stability_margins(LOOPS["lag, k = 4"])[1] > 45.0  # ... and the margin holds
    S = _sensitivity(LOOPS["lag, k = 4"])
    assert crossing_row(S, CROSSING_OMEGA, "phase", 45.0) < 0
    G = 10 ** (6 / 20)
    for name in ("lag, k = 6", "upright PD"):
        assert disk_margin(LOOPS[name]) < 2 * (G - 1) / (G + 1)  # the 6 dB disk refuses it
        assert abs(classical_margins(LOOPS[name]).gain_margin) > 6.0  # ... the margin holds
        assert crossing_row(_sensitivity(LOOPS[name]), CROSSING_OMEGA, "gain", 6.0) < 0


@pytest.mark.parametrize("name", ["lag, k = 4", "lag, k = 8", "lead"])
def test_the_phase_row_is_the_shortfall_at_the_crossover(name):
    # one gain crossover, at angle psi = PM from -1: by hand (cos PM - cos phi) / sin phi
    pm = float(ct.stability_margins(LOOPS[name])[1])
    phi = math.radians(45.0)
    by_hand = (math.cos(math.radians(pm)) - math.cos(phi)) / math.sin(phi)
    row = crossing_row(_sensitivity(LOOPS[name]), CROSSING_OMEGA, "phase", 45.0)
    assert row == pytest.approx(by_hand, abs=math.radians(PM_TOL))


@pytest.mark.parametrize("name", ["lag, k = 6", "lag, k = 8", "upright PD"])
def test_the_gain_row_is_the_shortfall_at_the_phase_crossover(name):
    # (1 - (a / g)^2) / 2 with a / g = |GM| / 6 dB (a = ln |L| at the crossover)
    ratio = abs(classical_margins(LOOPS[name]).gain_margin) / 6.0
    row = crossing_row(_sensitivity(LOOPS[name]), CROSSING_OMEGA, "gain", 6.0)
    assert row == pytest.approx((1 - ratio**2) / 2, abs=ratio * GM_TOL / 6.0)  # slope a / g^2


def test_a_loop_without_crossings_has_a_satisfied_row():
    L = 0.5 / (s + 1)  # |L| < 1 everywhere, the phase above -90 deg: both margins infinite
    m = classical_margins(L)
    assert math.isinf(m.phase_margin)
    assert math.isinf(m.gain_margin)
    S = _sensitivity(L)
    assert crossing_row(S, CROSSING_OMEGA, "phase", 89.0) == pytest.approx(-3.0, abs=1e-6)
    assert crossing_row(S, CROSSING_OMEGA, "gain", 40.0) == pytest.approx(-3.0, abs=1e-6)


def test_the_nlp_rows_are_those_of_the_arms_loops_and_widen_with_the_margin():
    # the one-link PID of test_margin_requirements at each pose of a 4-pose grid: the
    # rows from the NLP's symbolic sensitivity against the hand-built loop's margins
    problem = small("pid")
    lin, P = _linear(problem, PID)
    poses = lin.held_poses(4)
    sig = _signals(lin, P)
    pm_rows = np.ravel(np.asarray(PhaseMargin(40.0, poses=4).rows(sig, 0, 40.0)[0].values))
    gm_rows = np.ravel(np.asarray(GainMargin(6.0, poses=4).rows(sig, 0, 6.0)[0].values))
    for k, q in enumerate(poses[:, 0]):
        m = classical_margins(_hand_loop(problem.arm, q, PID))
        phi = math.radians(40.0)
        by_hand = (math.cos(math.radians(m.phase_margin)) - math.cos(phi)) / math.sin(phi)
        assert pm_rows[k] == pytest.approx(by_hand, abs=math.radians(PM_TOL))
        if math.isfinite(m.gain_margin):
            assert (gm_rows[k] <= 0) == (abs(m.gain_margin) >= 6.0)
    # the NLP's margin m: the limit read as limit / (1 - m)
    wide = PhaseMargin(40.0, poses=4).rows(replace(sig, keep=ca.DM(0.9)), 0, 40.0)[0].values
    re, im = (np.ravel(np.asarray(v)) for v in lin.sensitivity(P, poses[:1], CROSSING_OMEGA))
    assert float(np.asarray(wide)[0, 0]) == pytest.approx(
        crossing_row(re + 1j * im, CROSSING_OMEGA, "phase", 40.0 / 0.9), abs=1e-9
    )


def test_bad_grids_and_kinds_are_refused_by_name():
    with pytest.raises(ValueError, match="omega must be at least 4 increasing"):
        PhaseMargin(45.0, omega=(1.0, 10.0, 5.0, 100.0))
    with pytest.raises(ValueError, match="kind must be 'phase' or 'gain', got 'disk'"):
        crossing_function(CROSSING_OMEGA, "disk")
    with pytest.raises(ValueError, match="sensitivity must have 82 values, got 3"):
        crossing_row(np.ones(3), CROSSING_OMEGA, "phase", 45.0)
