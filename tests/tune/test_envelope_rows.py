"""A large arm's overshoot and undershoot rows read the progress at every integration
step: a stiff joint's peak or dip lasts a few milliseconds, between constraint times
(arm6's link 3 undershot 2.041 % at 55.8 ms where the 10 ms grid saw 1.924 %)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import controlarm.tune._shooting as shooting
from controlarm import ArmParams
from controlarm.tune import Requirements, TuningProblem
from controlarm.tune._nlp import build_nlp

from ._small import BOUNDS, FAST, STEP

# I qdd = kp (1 - q) - kd qd without gravity (I = 2e-3 kg m^2): wn 316 rad/s, zeta 0.16,
# its overshoot (60 %) peaks 10 ms after the step, halfway between the constraint times 0
# and 20 ms (at 20 ms it is near its trough, 0.63)
WRIST = ArmParams(masses=[0.1], lengths=[0.1], inertias=[1e-3], gravity=0.0)
INERTIA, KP, KD = 0.1 * 0.1**2 + 1e-3, 200.0, 0.2


def _overshoot_rows(split: bool, monkeypatch) -> tuple[np.ndarray, object, TuningProblem]:
    if split:  # the path a URDF arm's loop takes (above _SPLIT_INSTRUCTIONS)
        monkeypatch.setattr(shooting, "_SPLIT_INSTRUCTIONS", 0)
    problem = TuningProblem(
        controller="pd", arm=WRIST, scenarios=STEP, bounds=BOUNDS, solver=FAST,
        requirements=Requirements(tau_max=1000.0), uncertainty=None,
    )  # fmt: skip
    nlp = build_nlp(problem)
    x = nlp.coding.encode({"kp": (KP,), "kd": (KD,)})
    g = np.array(nlp.evaluate(x, nlp.parameter(None, 1, 0.0))[1]).ravel()
    rows = [v for v, n in zip(g, nlp.constraint_names, strict=True) if n == "overshoot Link 1"]
    return np.array(rows), nlp, problem


def _exact(times: np.ndarray) -> np.ndarray:
    sol = solve_ivp(
        lambda _t, s: [s[1], (KP * (1.0 - s[0]) - KD * s[1]) / INERTIA],
        (0.0, float(times[-1])), [0.0, 0.0], "DOP853", dense_output=True,
        rtol=1e-11, atol=1e-12,
    )  # fmt: skip
    return sol.sol(times)[0]


def test_a_large_arms_overshoot_rows_are_the_progress_at_every_step(monkeypatch):
    rows, nlp, problem = _overshoot_rows(True, monkeypatch)
    d = problem.solver.discretisation
    top = 1.0 + 2.0 / 100  # the default 2 %, no margin
    steps = round(d.duration / d.dt)
    assert rows.size == steps + 1  # every step, then the row at rest
    got, at_rest = rows[:-1] + top, rows[-1] + top
    times = np.arange(steps) * d.dt
    exact = _exact(times)
    fine = _exact(np.arange(0.0, 0.04, 1e-5))
    peak, on_grid = fine.max(), _exact(nlp.grid[:3]).max()
    assert peak > 1.5 > 1.0 > on_grid  # the constraint grid alone would miss the peak
    # RK4 at 2 ms on wn h = 0.63: its phase lags 1.3 mrad a step, within 1 % of the step
    np.testing.assert_allclose(got, exact, atol=1e-2)
    # the steps come within 1 ms of the peak: lower by at most wn^2 0.6 (1 ms)^2 / 2 = 0.03
    assert peak - 0.04 <= got.max() <= peak + 1e-2
    assert at_rest == pytest.approx(1.0, abs=1e-9)  # a PD without gravity rests on target


def test_the_papers_arm_path_keeps_the_rows_on_the_constraint_grid(monkeypatch):
    rows, nlp, _ = _overshoot_rows(False, monkeypatch)
    assert rows.size == nlp.grid.size + 1
    np.testing.assert_allclose(rows[:-1] + 1.02, _exact(nlp.grid), atol=1e-2)
