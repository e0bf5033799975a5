"""Tracking with the model's feed-forward: computed torque tuned along a short move of
the one-link arm meets a tracking bound that no plain PD with the same torque limit and
the same stiffness bound can, each checked by a simulation written here by hand.

The computed torque's model is the nominal arm; the plants are that arm 5 % lighter
and 5 % heavier (two scenarios), so the error it leaves is the model's error and the
gains matter. The PD's bound ``kp <= 500`` N m/rad equals the computed torque's
``kp <= 500 / M`` 1/s^2 on the nominal arm's inertia ``M = m L^2 + J = 0.3`` kg m^2.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

import controlarm
from controlarm import ArmParams
from controlarm.tune import Bounds, Requirements, Scenario, TuningProblem, tune

from ._small import FAST, ONE

TIMES = (0.0, 0.6, 1.2)
POINTS = (0.0, 0.6, 0.3)
MOVE = controlarm.waypoints([[p] for p in POINTS], times=TIMES)
LIMIT = 0.002  # rad
TAU_MAX = 20.0
INERTIA = 1.0 * 0.5**2 + 0.05  # the nominal arm's m L^2 + J, kg m^2
KP_PD_MAX = 500.0  # N m / rad
PLANTS = {
    f: ArmParams(masses=(1.0 * f,), lengths=(0.5,), inertias=(0.05 * f,)) for f in (0.95, 1.05)
}


def _reference(t: float) -> tuple[float, float, float]:
    """The waypoints by hand: rest-to-rest quintics ``10 u^3 - 15 u^4 + 6 u^5``."""
    r, rd, rdd = POINTS[0], 0.0, 0.0
    for t0, t1, a, b in zip(TIMES, TIMES[1:], POINTS, POINTS[1:], strict=False):
        T, d = t1 - t0, b - a
        u = min(max((t - t0) / T, 0.0), 1.0)
        r += d * (10 * u**3 - 15 * u**4 + 6 * u**5)
        if 0.0 < u < 1.0:
            rd += d * (30 * u**2 - 60 * u**3 + 30 * u**4) / T
            rdd += d * (60 * u - 180 * u**2 + 120 * u**3) / T**2
    return r, rd, rdd


def _run(plant: ArmParams, law, t_end: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """``|q - q_ref|`` and ``tau`` on a 1 ms grid: ``(m L^2 + J) qdd + m g L cos q =
    tau`` under ``law(t, q, qd)`` clipped to the torque limit, from rest at 0."""
    m, L, J, g = plant.masses[0], plant.lengths[0], plant.inertias[0], plant.gravity

    def tau(t: float, q: float, qd: float) -> float:
        return float(np.clip(law(t, q, qd), -TAU_MAX, TAU_MAX))

    def f(t: float, x: np.ndarray) -> list[float]:
        return [x[1], (tau(t, x[0], x[1]) - m * g * L * np.cos(x[0])) / (m * L**2 + J)]

    t = np.arange(0.0, t_end + 5e-4, 1e-3)
    sol = solve_ivp(f, (0.0, t_end), [0.0, 0.0], method="DOP853", t_eval=t, rtol=1e-9, atol=1e-11)
    assert sol.success, sol.message
    err = np.abs(sol.y[0] - [_reference(tk)[0] for tk in sol.t])
    return err, np.array([tau(tk, *x) for tk, x in zip(sol.t, sol.y.T, strict=True)])


def _computed_torque(kp: float, kd: float):
    """The law by hand with the nominal arm's model (1 kg at 0.5 m, J = 0.05)."""

    def law(t: float, q: float, qd: float) -> float:
        r, rd, rdd = _reference(t)
        v = rdd + kp * (r - q) + kd * (rd - qd)
        return INERTIA * v + 1.0 * 9.81 * 0.5 * np.cos(q)

    return law


def test_tuned_computed_torque_tracks_within_2_mrad_where_no_pd_can():
    ct = controlarm.computed_torque(ONE, 400.0, 40.0, tau_max=TAU_MAX)
    problem = TuningProblem(
        controller=ct,
        tunable=("kp", "kd"),
        arm=ONE,
        scenarios=tuple(Scenario(reference=MOVE, arm=a, name=f"x{f}") for f, a in PLANTS.items()),
        requirements=Requirements(tau_max=TAU_MAX, tracking_error=LIMIT),
        bounds=Bounds(kp=(1.0, KP_PD_MAX / INERTIA), kd=(0.1, 300.0)),
        solver=FAST.replace(duration=2.0, dt=0.0005, minimize_settling=False),
        uncertainty=None,
    )
    res = tune(problem, bound=False, monte_carlo=0)
    assert res.success, res.message
    kp, kd = res.gains["kp"][0], res.gains["kd"][0]
    assert kp * INERTIA <= KP_PD_MAX * (1 + 1e-6)  # IPOPT may pass a bound by 1e-8
    for plant in PLANTS.values():
        err, tau = _run(plant, _computed_torque(kp, kd))
        # over the move and 1.8 s after it (at rest: the last 0.5 s within 1e-6 rad)
        assert err.max() <= LIMIT * (1 + 1e-3), (plant, err.max())
        assert np.ptp(err[-500:]) <= 1e-6
        assert np.abs(tau).max() <= TAU_MAX
    # a plain PD, tau = kp e - kd qd, rests where kp e = m g L cos(q_f - e): at the last
    # waypoint its error is at least m g L cos(q_f) / kp (q_f - e < q_f < pi / 2), above
    # 2 mrad for every kp <= 500 N m/rad
    for plant in PLANTS.values():
        m, L, g = plant.masses[0], plant.lengths[0], plant.gravity
        assert m * g * L * np.cos(POINTS[-1]) / KP_PD_MAX > 2 * LIMIT
        sag = 0.0
        for _ in range(50):  # the rest error by fixed-point iteration
            sag = m * g * L * np.cos(POINTS[-1] - sag) / KP_PD_MAX
        # the stiffest PD, critically damped on this plant: it comes to rest at the sag
        kd_pd = 2.0 * np.sqrt(KP_PD_MAX * (m * L**2 + plant.inertias[0]))
        err, _ = _run(plant, lambda t, q, qd, k=kd_pd: KP_PD_MAX * (_reference(t)[0] - q) - k * qd)
        np.testing.assert_allclose(err[-1], sag, rtol=1e-6)
