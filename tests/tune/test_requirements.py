"""Requirements as objects: the sugar's expansion, per-joint limits, and a requirement
added end to end (a bound on the peak joint velocity) through the NLP and the check."""

from __future__ import annotations

import numpy as np
import pytest

import controlarm
from controlarm.tune import (
    PeakVelocity,
    Requirements,
    Scenario,
    TuningProblem,
    tune,
    verify,
)

from ._small import BOUNDS, FAST, ONE, TWO, small

PD_GAINS = {"kp": (60.0, 30.0), "kd": (6.0, 2.0)}


def test_the_sugar_expands_in_the_order_of_the_check_table():
    req = Requirements(rise_time=0.5, settling_time=1.0, steady_state_error=0.1, peak_velocity=2)
    assert [r.label for r in req.items()] == [
        "slowest time constant (s)",
        "converged to equilibrium (s)",
        "overshoot (%)",
        "undershoot (%)",
        "rise to 90 % (s)",
        "settling time (s)",
        "steady-state error (%)",
        "peak torque (N m)",
        "peak velocity (rad/s)",
    ]
    # None switches a requirement off; every problem keeps its torque limit and all-time rows
    off = Requirements(overshoot=None, undershoot=None)
    assert "overshoot (%)" not in [r.label for r in off.items()]
    assert "peak torque (N m)" in [r.label for r in off.items()]


def _two_link(req: Requirements) -> TuningProblem:
    return TuningProblem(
        controller="pd",
        arm=TWO,
        requirements=req,
        scenarios=(Scenario(amplitude=(0.5, 0.5), initial=(0.0, 0.0)),),
        bounds=BOUNDS,
        solver=FAST,
    )


def test_per_joint_limits_reach_the_exact_check():
    req = Requirements(overshoot=(1.0, 50.0), tau_max=(40.0, 15.0))
    _, checks = verify(_two_link(req), PD_GAINS)
    over = {c.link: c.limit for c in checks if c.requirement == "overshoot (%)"}
    torque = {c.link: c.limit for c in checks if c.requirement == "peak torque (N m)"}
    assert over == {1: 1.0, 2: 50.0}
    assert torque == {1: 40.0, 2: 15.0}


def test_a_per_joint_limit_of_the_wrong_length_names_the_requirement():
    with pytest.raises(ValueError, match="overshoot has 3 entries for 2 joints"):
        _two_link(Requirements(overshoot=(1.0, 2.0, 3.0)))
    with pytest.raises(ValueError, match="peak_velocity must be positive"):
        Requirements(peak_velocity=0.0)


def test_a_requirement_object_in_extra_is_checked_like_the_sugar():
    a = verify(_two_link(Requirements(peak_velocity=1.0)), PD_GAINS)[1]
    b = verify(_two_link(Requirements(extra=(PeakVelocity((1.0, 1.0)),))), PD_GAINS)[1]
    rows = [(c.requirement, c.link, c.value, c.limit, c.holds) for c in a]
    assert rows == [(c.requirement, c.link, c.value, c.limit, c.holds) for c in b]
    with pytest.raises(TypeError, match="extra must hold Requirement objects"):
        Requirements(extra=(1.0,))


def _peak_speed(gains: dict, horizon: float = 10.0) -> float:
    """max |qd| of the tuned PD on the one-link arm, simulated here, well past the window."""
    ctrl = controlarm.pd(gains["kp"], gains["kd"], tau_max=20.0)
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    resp = controlarm.simulate(loop, np.linspace(0, horizon, 10001), 1.0)
    qd = np.asarray(resp.outputs)[list(resp.output_labels).index("qd[0]")]
    return float(np.max(np.abs(qd)))


@pytest.mark.slow
def test_a_peak_velocity_bound_is_tuned_for_and_holds_on_an_independent_run():
    free = tune(small("pd"), bound=False)
    assert free.success, free.message
    v_free = _peak_speed(free.gains)
    limit = 0.7 * v_free  # the unconstrained gains break it
    res = tune(small("pd", peak_velocity=limit), bound=False)
    assert res.requirements_hold, res.message
    (row,) = [c for c in res.checks if c.requirement == "peak velocity (rad/s)"]
    assert row.holds
    assert row.limit == pytest.approx(limit)
    # independently of the check: the tuned gains, simulated for 10 s (the window is 2 s)
    assert _peak_speed(res.gains) <= limit * (1 + 1e-3)
    assert row.value == pytest.approx(_peak_speed(res.gains), rel=1e-3)
