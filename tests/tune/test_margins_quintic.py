"""The ``pid_quintic`` gains of docs/margins.rst (issue 27, done-when 2) meet a phase margin of
45 deg and a gain margin of 6 dB at the exact check's worst poses, by python-control's
``stability_margins`` on a finite-difference linearisation of the simulated closed loop.

Why stored gains: they are what ``benchmarks/pid_quintic_margins.py --search`` found (a
Nelder-Mead search on the exact figures, some 20 minutes) and what the docs quote; its
exact check on 9 x 9 x 9 poses takes minutes. Here, in seconds, an independent
computation confirms the margins at the poses that check found worst for each joint, and
controlarm's :func:`~controlarm.loop_margins` agrees with it there.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

import controlarm
from controlarm.analysis import loop_margins
from tests._benchmarks import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("pid_quintic_margins")


def _rest(loop, pose: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The loop at rest at ``pose`` (reference there, no disturbance): its state by
    ``scipy.optimize.fsolve`` on the simulated right-hand side, from the arm at the pose
    and the controller empty."""
    u0 = np.concatenate([pose, np.zeros(n)])
    guess = np.concatenate([pose, np.zeros(loop.nstates - n)])
    x0 = fsolve(lambda x: loop.dynamics(0.0, x, u0), guess, xtol=1e-12)
    assert np.abs(loop.dynamics(0.0, x0, u0)).max() < 1e-8
    assert np.allclose(x0[:n], pose, atol=1e-9)  # the integrator holds it there
    return x0, u0


def _loops_by_differences(loop, pose: np.ndarray, n: int) -> list[ct.StateSpace]:
    """``L_i`` of each joint from ``control.linearize`` (forward differences) of the closed
    loop with torque disturbances: ``h = d_i -> tau_i`` is ``-L_i / (1 + L_i)``."""
    x0, u0 = _rest(loop, pose, n)
    lin = ct.linearize(loop, x0, u0)
    assert np.linalg.eigvals(lin.A).real.max() < 0  # the closed loop is stable at the pose
    out, inp = list(loop.output_labels), list(loop.input_labels)
    loops = []
    for i in range(n):
        row, col = out.index(f"tau[{i}]"), inp.index(f"d[{i}]")
        h = ct.ss(lin.A, lin.B[:, [col]], lin.C[[row]], lin.D[[row]][:, [col]])
        loops.append(ct.feedback(-h, 1, sign=1))
    return loops


def test_the_stored_gains_keep_both_margins_at_the_worst_poses(bench):
    problem = bench.problem(margins=False)
    arm, n = problem.arm, problem.arm.n_links
    ctrl = problem.controller_for(bench.GAINS)
    loop = controlarm.closed_loop(arm, ctrl, disturbance=True)
    poses = np.array(bench.WORST_POSES)
    records = loop_margins(arm, ctrl, poses, multiloop=False)
    for k, pose in enumerate(poses):
        for i, L in enumerate(_loops_by_differences(loop, pose, n)):
            gm, pm, *_ = ct.stability_margins(L)
            gm_db = abs(20 * np.log10(gm)) if np.isfinite(gm) else np.inf
            assert pm >= bench.PM_MIN, (pose, i, pm)
            assert gm_db >= bench.GM_MIN, (pose, i, gm_db)
            r = records[k * n + i]
            assert (r.joint, np.allclose(r.pose, pose)) == (i, True)
            assert r.phase_margin == pytest.approx(pm, abs=0.1)  # forward differences
            assert abs(r.gain_margin) == pytest.approx(gm_db, abs=0.1)


def test_the_stored_gains_meet_the_step_limits_in_an_independent_simulation(bench):
    # the closed loop's simulated right-hand side integrated by scipy's LSODA (not
    # controlarm's integrator), fed the quintic move typed here: 10 u^3 - 15 u^4 + 6 u^5
    # over 1.5 s to 1 rad on every joint, from rest at 0 with the controller empty
    problem = bench.problem(margins=False)
    loop = controlarm.closed_loop(problem.arm, problem.controller_for(bench.GAINS))
    T = problem.reference_time

    def ref(t: float) -> np.ndarray:
        u = min(max(t / T, 0.0), 1.0)
        return np.full(3, 10 * u**3 - 15 * u**4 + 6 * u**5)

    timepts = np.arange(0.0, 6.0 + 1e-9, 0.002)
    sol = solve_ivp(
        lambda t, x: loop.dynamics(t, x, ref(t)),
        (0.0, 6.0),
        np.zeros(loop.nstates),
        method="LSODA",
        rtol=1e-8,
        atol=1e-10,
        max_step=0.01,
        t_eval=timepts,
    )
    assert sol.status == 0
    q = sol.y[:3]
    overshoot, undershoot = 100 * (q.max(axis=1) - 1), -100 * q.min(axis=1)
    assert np.all(overshoot <= 2.0), overshoot
    assert np.all(undershoot <= 2.0), undershoot
    assert np.all(np.abs(q[:, timepts >= 3.0] - 1) <= 0.02)  # in the 2 % band from 3 s on
    tau = np.array(
        [loop.output(t, x, ref(t))[6:9] for t, x in zip(timepts[::10], sol.y.T[::10], strict=True)]
    )
    assert np.abs(tau).max() <= 100.0


def test_the_nlp_rows_admit_the_stored_gains_where_the_disk_refused_them(bench):
    # the rows of PhaseMargin(45) and GainMargin(6) on the loops of the finite-difference
    # linearisation at the worst poses: each <= 0, though |S| there exceeds the disk
    # |S| <= 1 / (2 sin(22.5 deg)) that the NLP asked for before (docs/margins.rst)
    from controlarm.tune import GainMargin, PhaseMargin

    problem = bench.problem(margins=False)
    loop = controlarm.closed_loop(
        problem.arm, problem.controller_for(bench.GAINS), disturbance=True
    )
    pm_req, gm_req = PhaseMargin(bench.PM_MIN), GainMargin(bench.GM_MIN)
    peaks = []
    for pose in np.array(bench.WORST_POSES[:3]):
        for L in _loops_by_differences(loop, pose, 3):
            S = np.ravel(ct.frequency_response(ct.feedback(1, L), pm_req.omega).complex)
            assert pm_req.row_value(S, bench.PM_MIN) < 0
            assert gm_req.row_value(S, bench.GM_MIN) < 0
            peaks.append(np.abs(S).max())
    assert max(peaks) > 1 / (2 * np.sin(np.radians(22.5)))


def test_the_same_computation_refuses_ipopts_least_violating_gains(bench):
    # docs/margins.rst: IPOPT's Infeasible_Problem_Detected point, 40.7 deg on link 1
    # upright in the exact check; the independent computation finds it short too
    gains = {"kp": (488.7, 376.6, 100.3), "ki": (244.4, 627.5, 540.8), "kd": (43.73, 14.28, 14.71)}
    problem = bench.problem(margins=False)
    loop = controlarm.closed_loop(problem.arm, problem.controller_for(gains), disturbance=True)
    L = _loops_by_differences(loop, np.array([np.pi / 2, 0.0, 0.0]), 3)[0]
    pm = ct.stability_margins(L)[1]
    assert 35.0 < pm < bench.PM_MIN
    from controlarm.tune import PhaseMargin  # and the NLP's row says so

    req = PhaseMargin(bench.PM_MIN)
    S = np.ravel(ct.frequency_response(ct.feedback(1, L), req.omega).complex)
    assert req.row_value(S, bench.PM_MIN) > 0
