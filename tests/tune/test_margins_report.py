"""The report's loop margins of a tuned loop: the worst over the poses, as a hand-built
transfer function of the same one-link loop gives them."""

from __future__ import annotations

import json

import control as ct
import numpy as np
import pytest

from controlarm.tune._margins import margins_of

from ._small import small

GAINS = {"kp": (40.0,), "kd": (4.0,)}


def _hand_loop(arm, q: float) -> ct.TransferFunction:
    """The PD (derivative on the measurement) times the arm linearised at rest at ``q``:
    ``(kp + kd s) / (M s^2 + b s + dg/dq)``, from the arm's numeric methods alone."""
    M = float(arm.mass_matrix([q])[0, 0])
    b = float(arm.friction_torque([1.0])[0] - arm.friction_torque([0.0])[0])
    h = 1e-6
    k = float((arm.gravity([q + h])[0] - arm.gravity([q - h])[0]) / (2 * h))
    s = ct.tf("s")
    return (GAINS["kp"][0] + GAINS["kd"][0] * s) / (M * s**2 + b * s + k)


def test_the_worst_phase_margin_over_the_poses_is_the_hand_built_loops():
    problem = small("pd")
    summary = margins_of(problem, GAINS, poses=16)
    assert summary.poses == 16
    assert "Loop margins over 16 poses" in summary.text
    poses = np.linspace(-np.pi, np.pi, 16)
    pm = [ct.stability_margins(_hand_loop(problem.arm, q))[1] for q in poses]
    worst = summary.worst[0]
    # python-control's own margins of the hand-built loop, against the exact linearisation
    assert worst["phase_margin"] == pytest.approx(min(pm), abs=0.1)
    assert worst["phase_margin_pose"][0] == pytest.approx(poses[int(np.argmin(pm))])
    assert 0 < worst["disk_margin"] < np.inf
    assert json.dumps(worst)  # JSON-ready for report.json


def test_a_controller_that_cannot_be_linearised_says_why(monkeypatch):
    from controlarm.tune import _margins

    def refuse(*args, **kwargs):
        raise NotImplementedError("no linearisation of this law")

    monkeypatch.setattr(_margins, "loop_margins", refuse)
    summary = margins_of(small("pd"), GAINS, poses=4)
    assert summary.worst == ()
    assert "not computed (no linearisation of this law)" in summary.text
