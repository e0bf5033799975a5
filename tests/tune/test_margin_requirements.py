"""The margin requirements: their NLP rows against python-control's frequency response of
the same loop built by hand, a small tuning for a phase margin checked exactly, and the
errors for bad values."""

from __future__ import annotations

import math

import casadi as ca
import control as ct
import numpy as np
import pytest

from controlarm.analysis import loop_margins, pose_grid
from controlarm.tune import (
    DiskMargin,
    GainMargin,
    NLPSignals,
    Requirements,
    Scenario,
    TuningProblem,
    tune,
    verify,
)
from controlarm.tune._linear_loop import linearised_loop
from controlarm.tune._nlp import build_nlp, shooting_of

from ._small import BOUNDS, FAST, ONE, STEP, TWO, small

PID = {"kp": (40.0,), "kd": (4.0,), "ki": (20.0,)}


def _hand_loop(arm, q: float, gains: dict) -> ct.TransferFunction:
    """The PID (derivative on the measurement) times the one-link arm linearised at rest at
    ``q``: ``(kp + kd s + ki / s) / (M s^2 + b s + dg/dq)``, from the arm's numeric methods."""
    M = float(arm.mass_matrix([q])[0, 0])
    b = float(arm.friction_torque([1.0])[0] - arm.friction_torque([0.0])[0])
    h = 1e-6
    k = float((arm.gravity([q + h])[0] - arm.gravity([q - h])[0]) / (2 * h))
    s = ct.tf("s")
    law = gains["kp"][0] + gains["kd"][0] * s + gains.get("ki", (0.0,))[0] / s
    return law / (M * s**2 + b * s + k)


def _linear(problem: TuningProblem, gains: dict):
    """The problem's linearised loop and its parameter vector at ``gains`` (numbers)."""
    ctrl, _, shoot, *_ = shooting_of(problem)
    lin = linearised_loop(problem, shoot.slices, ["test"])
    P = shoot.vector({f"{ctrl.name}.{k}": np.asarray(v) for k, v in gains.items()})
    return lin, ca.DM(P)


def _response(L: ct.LTI, omega: np.ndarray) -> np.ndarray:
    return np.ravel(ct.frequency_response(ct.feedback(1, L), omega).complex)


def test_the_sensitivity_is_python_controls_of_the_hand_built_loop():
    problem = small("pid")
    lin, P = _linear(problem, PID)
    poses = lin.held_poses(5)
    omega = np.geomspace(0.1, 1e3, 25)
    re, im = (np.asarray(v) for v in lin.sensitivity(P, poses, tuple(omega)))
    S = (re + 1j * im).reshape(len(poses), omega.size)
    for k, q in enumerate(poses[:, 0]):
        ref = _response(_hand_loop(problem.arm, q, PID), omega)
        np.testing.assert_allclose(S[k], ref, rtol=1e-6)  # the hand loop's dg/dq: 1e-6 steps


def test_on_two_links_each_diagonal_entry_is_the_loop_broken_at_that_joint():
    gains = {"kp": (60.0, 30.0), "kd": (6.0, 2.0)}
    step = (Scenario(amplitude=(0.5, 0.5), initial=(0.0, 0.0)),)
    problem = TuningProblem(controller="pd", arm=TWO, scenarios=step, bounds=BOUNDS, solver=FAST)
    lin, P = _linear(problem, gains)
    poses = pose_grid(problem.arm, 3)
    omega = np.geomspace(0.3, 300.0, 19)
    re, im = (np.asarray(v) for v in lin.sensitivity(P, poses, tuple(omega)))
    S = (re + 1j * im).reshape(2, len(poses), omega.size)
    records = loop_margins(problem.arm, problem.controller_for(gains), poses)
    for k, r in enumerate(records):  # pose by pose, joints in order
        ref = _response(r.loop, omega)
        np.testing.assert_allclose(S[r.joint, k // 2], ref, rtol=1e-9)


def _signals(lin, P) -> NLPSignals:
    none = dict.fromkeys(("progress", "rest", "torque", "velocity", "margin", "settle"))
    return NLPSignals(
        grid=np.zeros(1),
        **none,
        settling_search=False,
        saturated=True,
        terminal=None,
        terminal_tol=0.0,
        params=P,
        linear=lin,
    )


def test_a_disk_row_bounds_the_largest_excursion_over_the_frequencies_from_above():
    problem = small("pid")
    lin, P = _linear(problem, PID)
    req = DiskMargin(0.6, poses=4, omega=tuple(np.geomspace(0.1, 1e3, 40)))
    (row,) = req.rows(_signals(lin, P), 0, 0.6)
    poses = lin.held_poses(4)
    omega = np.asarray(req.omega)
    for k, q in enumerate(poses[:, 0]):
        S = _response(_hand_loop(problem.arm, q, PID), omega)
        worst = float(np.max(np.abs(S - 0.5) ** 2 * 0.6**2 - 1))  # |S - 1/2| <= 1 / alpha
        value = float(np.asarray(row.values)[k, 0])
        # log-sum-exp: at least the max, at most log(W) / 100 above it
        assert worst - 1e-9 <= value <= worst + math.log(omega.size) / 100 + 1e-9


def test_a_tuning_for_a_phase_margin_meets_it_where_python_control_looks():
    problem = small("pd", phase_margin=85.0, margin_check_poses=7)
    # the plain tuning's gains (torque-limited, kp at its bound) leave 77 deg at the worst pose
    before = {c.requirement: c for c in verify(problem, {"kp": (500.0,), "kd": (25.0,)})[1]}
    assert not before["phase margin (deg)"].holds
    res = tune(problem, bound=False)
    assert res.success, res.message
    check = {c.requirement: c for c in res.checks}["phase margin (deg)"]
    assert check.holds
    assert check.value >= 85.0
    poses = np.linspace(-math.pi, math.pi, 7)
    pm = [ct.stability_margins(_hand_loop(problem.arm, q, res.gains))[1] for q in poses]
    assert min(pm) >= 85.0 - 0.1
    assert check.value == pytest.approx(min(pm), abs=0.1)


def test_bad_values_are_refused_naming_the_requirement():
    with pytest.raises(ValueError, match="phase_margin must be in"):
        Requirements(phase_margin=95.0)
    with pytest.raises(ValueError, match="disk_margin must be in"):
        DiskMargin(2.5)
    with pytest.raises(ValueError, match="gain_margin must be positive"):
        GainMargin(0.0)
    with pytest.raises(ValueError, match="gain_margin must be finite and non-negative"):
        Requirements(gain_margin=-6.0)
    with pytest.raises(ValueError, match="margin_poses must be a positive integer"):
        Requirements(phase_margin=45.0, margin_poses=0)
    with pytest.raises(ValueError, match="phase_margin has 3 entries for 1 joints"):
        small("pd", phase_margin=(45.0, 45.0, 45.0))


def test_a_sampled_controller_is_refused_by_name_and_the_setting_reaches_the_sugar():
    sampled = TuningProblem(
        controller="pd",
        arm=ONE,
        scenarios=STEP,
        requirements=Requirements(tau_max=20.0, phase_margin=45.0),
        bounds=BOUNDS,
        solver=FAST,
        uncertainty=None,
        sample_time=0.002,
    )
    with pytest.raises(ValueError, match=r"requirements\.phase_margin: .*continuous-time"):
        build_nlp(sampled)
    req = small("pd").with_changes({"requirements.gain_margin": 6}).requirements
    assert [r.label for r in req.items()][-1] == "gain margin (dB)"


def test_a_margin_short_of_its_limit_counts_its_shortfall_and_reads_at_least():
    from controlarm.tune import RequirementCheck

    short = RequirementCheck("phase margin (deg)", 1, "step", 30.0, 45.0, False, False, True)
    over = RequirementCheck("overshoot (%)", 1, "step", 3.0, 2.0, False, False)
    assert short.excess == pytest.approx(15.0 / 45.0)  # by hand: (45 - 30) / 45
    assert over.excess == pytest.approx(0.5)
    assert (short.relation, over.relation) == (">=", "<=")
    held = RequirementCheck("phase margin (deg)", 1, "step", 60.0, 45.0, True, False, True)
    assert held.excess == 0.0
