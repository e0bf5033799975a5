"""The certificate on the arm as it is: exact stick-slip friction, noise and jitter per arm.

The reference for the dry-friction arm is an event-located simulation written here
(scipy's DOP853 between the instants where the velocity reaches zero, the sticking
decided by hand), not controlarm's stick-slip simulator.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from controlarm import ArmParams
from controlarm.simulation import Sensors, Timing
from controlarm.tune import Requirements, Scenario, TuningProblem, Uncertainty, certify
from controlarm.tune._certificate import CERTIFICATE_STREAM
from controlarm.tune._exact_arms import check_exact, check_noisy, noise_seed
from controlarm.tune._verify import check_arms

from ._small import FAST

SOLVER = replace(FAST, duration=3.0)  # the smooth form creeps into the band by then

KP, KD = 20.0, 4.0  # a weak PD: it may stick up to F_s / kp = 5 % of the step away
FC, FS, VS = 0.5, 1.0, 0.1  # Coulomb, static (breakaway) friction, N m; Stribeck, rad/s
BAND = 2.0  # the default settling band, % of the step: "at rest in band"
GAINS = {"kp": np.array([KP]), "kd": np.array([KD])}
BOX = Uncertainty.uniform(0.1)
N = 8

# horizontal (no gravity), one link; a wide smoothing width: the smooth form creeps to
# the reference well within the run, so its Monte Carlo says every arm holds
DRY = ArmParams(
    masses=[1.0], lengths=[0.5], inertias=[0.05], gravity=0.0,
    coulomb=[FC], static=[FS], stribeck_velocity=[VS], smoothing_velocity=[0.5],
)  # fmt: skip
STEP = (Scenario(amplitude=(1.0,), initial=(0.0,)),)


def dry_problem(arm: ArmParams = DRY, **kw) -> TuningProblem:
    return TuningProblem(
        controller="pd", arm=arm, scenarios=STEP, solver=SOLVER, uncertainty=None, **kw
    )


def drawn_arms(problem: TuningProblem, n: int = N) -> list:
    """The arms the certificate draws (its seed's stream 2)."""
    rng = np.random.default_rng([problem.solver.search.seed, CERTIFICATE_STREAM])
    return [BOX.arm_at(problem.arm, z) for z in BOX.sample(problem.arm, rng, n)]


def inertias(arms: list) -> list[float]:
    """Each one-link arm's inertia about its joint by hand: ``J + m L^2`` (a point mass
    at the tip, :class:`~controlarm.ArmParams`)."""
    return [
        float(v["J"][0] + v["m"][0] * v["L"][0] ** 2) for v in (a.theta_values() for a in arms)
    ]


def stick_slip(J: float, t_end: float = 20.0) -> tuple[float, float]:
    """The one-link PD ``J qdd = kp (1 - q) - kd qd - f`` from rest at 0, ``f`` sliding
    ``(F_c + (F_s - F_c) exp(-(qd / v_s)^2)) sign(qd)``; at each instant the velocity is
    zero the joint sticks for good if ``|kp (1 - q)| <= F_s`` (the reference is constant,
    so nothing changes after), else it slides towards the torque. Returns the angle at
    rest and the largest angle."""
    t, x, q_max = 0.0, np.zeros(2), 0.0
    while t < t_end:
        tau = KP * (1.0 - x[0])  # at zero velocity
        if abs(tau) <= FS:
            return float(x[0]), q_max
        d = float(np.sign(tau))

        def rhs(_t, y, d=d):
            f = (FC + (FS - FC) * np.exp(-((y[1] / VS) ** 2))) * d
            return [y[1], (KP * (1.0 - y[0]) - KD * y[1] - f) / J]

        def stops(_t, y):
            return y[1]

        stops.terminal, stops.direction = True, -d  # type: ignore[attr-defined]
        sol = solve_ivp(rhs, (t, t_end), x, method="DOP853", events=stops, rtol=1e-12, atol=1e-14)
        q_max = max(q_max, float(sol.y[0].max()))
        t, x = float(sol.t[-1]), np.array([sol.y[0, -1], 0.0])
    raise AssertionError("the reference simulation did not come to rest")


def test_a_dry_friction_arm_is_certified_on_its_exact_stick_slip_response():
    problem = dry_problem()
    arms = drawn_arms(problem)
    # the smooth form (the old batch): every arm creeps into the band and holds
    smooth, _ = check_arms(problem, GAINS, arms)
    assert all(o.holds for o in smooth), [o.failed for o in smooth]
    rest, peak = np.array([stick_slip(j) for j in inertias(arms)]).T
    error = 100 * np.abs(1.0 - rest)
    assert np.all(100 * (peak - 1.0) < 1.0)  # overshoot within its 2 %: the rest decides
    fails = error > BAND
    assert 0 < fails.sum() < N  # the band splits the arms: a count that can be wrong
    assert np.min(np.abs(error - BAND)) > 0.05  # none within the solvers' reach of the edge
    # each arm's exact check: its error at rest is the reference's (rtol 1e-8 events)
    outcomes, _ = check_exact(problem, GAINS, arms)
    assert [not o.holds for o in outcomes] == list(fails)
    label = "at rest in band (%) Link 1"
    got = np.array([BAND * (1 + o.excesses[label]) for o in outcomes])
    assert_allclose(got, error, atol=1e-4)  # % of the step: 1e-6 rad
    # the certificate: the same failures, the worst arm the one stuck farthest away
    cert = certify(problem, GAINS, BOX, N)
    assert cert.failures == int(fails.sum())
    assert "exact stick-slip friction" in cert.text()
    assert cert.worst == BOX.describe(problem.arm, BOX.sample(
        problem.arm, np.random.default_rng([problem.solver.search.seed, CERTIFICATE_STREAM]), N
    )[int(np.argmax(error))])  # fmt: skip
    assert cert.worst_failed == (label,)


def test_the_exact_check_on_an_executor_is_the_forked_one():
    # the problem travels pickled, the outcomes come back by arm, in order
    problem = dry_problem()
    arms = drawn_arms(problem, 3)
    forked = check_exact(problem, GAINS, arms)
    with ThreadPoolExecutor(max_workers=1) as pool:
        assert check_exact(problem, GAINS, arms, executor=pool) == forked


def test_a_frictionless_certificate_is_the_batch_check_as_before():
    problem = dry_problem(replace(DRY, coulomb=[0.0], static=[0.0]))
    arms = drawn_arms(problem, 8)
    outcomes, horizon = check_arms(problem, GAINS, arms)
    cert = certify(problem, GAINS, BOX, 8)
    assert cert.failures == sum(not o.holds for o in outcomes)
    assert cert.horizon == horizon
    assert cert.simulated == ""
    assert "simulated" not in cert.text()


def test_a_required_joint_limit_is_a_hard_stop_in_the_exact_check():
    # the step (1 rad) crosses the upper limit (0.9 rad): without a stop the stuck arm
    # ends past it by 0.06-0.08 rad (the reference's rest angles, above); with the stop
    # (50 Hz on the joint's inertia) it only dents it
    arm = replace(DRY, q_max=[0.9])
    problem = dry_problem(arm, requirements=Requirements(joint_limits=0.0))
    arms = drawn_arms(problem, 2)
    outcomes, _ = check_exact(problem, GAINS, arms)
    label = "joint limit clearance (rad) Link 1"
    for o in outcomes:
        assert not o.holds
        assert label in o.failed, o.failed
        assert 0 < o.excesses[label] < 0.01  # the dent, rad: the clearance is -excess
    rest = [stick_slip(j)[0] for j in inertias(arms)]
    assert min(rest) - 0.9 > 0.05
    cert = certify(problem, GAINS, BOX, 2)
    assert "exact stick-slip friction and joint stops" in cert.text()


def sampled_problem() -> TuningProblem:
    arm = replace(DRY, coulomb=[0.0], static=[0.0])
    return TuningProblem(
        controller="pd", arm=arm, scenarios=STEP, solver=FAST, uncertainty=None,
        sample_time=0.002, requirements=Requirements(tau_max=100.0),
    )  # fmt: skip


def test_noise_and_jitter_are_drawn_per_arm_and_reproducible():
    problem = sampled_problem()
    gains = {"kp": np.array([40.0]), "kd": np.array([6.0])}
    arms = drawn_arms(problem, 4)
    quiet, _ = check_arms(problem, gains, arms)
    assert all(o.holds for o in quiet)
    # a large encoder noise (0.2 rad on a 1 rad step): it throws the arm past its band
    sensors, timing = Sensors(q_std=0.2, qd_std=0.01), Timing(jitter=2e-4)
    a = certify(problem, gains, BOX, 4, sensors=sensors, timing=timing)
    b = certify(problem, gains, BOX, 4, sensors=sensors, timing=timing)
    assert a == b  # every arm's seed comes from the certificate's
    assert "noise q 0.2 rad, qd 0.01 rad/s, jitter 0.0002 s" in a.text()
    seeds = [noise_seed(problem.solver.search.seed, k) for k in range(4)]
    four, _ = check_noisy(problem, gains, arms, seeds, sensors=sensors, timing=timing)
    assert 0 < a.failures == sum(not o.holds for o in four)
    # arm k's realisation is its own: the same outcome checked alone or among others
    two, _ = check_noisy(problem, gains, arms[2:], seeds[2:], sensors=sensors, timing=timing)
    assert two == four[2:]
    other = [s + 1 for s in seeds[:2]]  # other realisations: other excesses
    moved, _ = check_noisy(problem, gains, arms[:2], other, sensors=sensors, timing=timing)
    assert [o.excess for o in moved] != [o.excess for o in four[:2]]


def test_sensors_need_a_sampled_loop():
    with pytest.raises(ValueError, match="sample_time is None"):
        certify(dry_problem(), GAINS, BOX, 2, sensors=Sensors(q_std=0.01))
    with pytest.raises(TypeError, match="timing must be a Timing"):
        certify(dry_problem(), GAINS, BOX, 2, timing=0.001)  # type: ignore[arg-type]


def test_a_problems_own_sensors_and_timing_are_the_certificates_default(tmp_path):
    base = sampled_problem()
    gains = {"kp": np.array([40.0]), "kd": np.array([6.0])}
    sensors, timing = Sensors(q_std=0.2, qd_std=0.01), Timing(jitter=2e-4)
    # as a TOML file's [sensors] and [timing] tables, or --set sensors.q_std=0.2, give them
    own = base.with_changes({"sensors.q_std": 0.2, "sensors.qd_std": 0.01, "timing.jitter": 2e-4})
    assert (own.sensors, own.timing) == (sensors, timing)
    assert certify(own, gains, BOX, 4) == certify(
        base, gains, BOX, 4, sensors=sensors, timing=timing
    )
    assert "noise q 0.2 rad" in certify(own, gains, BOX, 2).text()
    toml = tmp_path / "noisy.toml"
    toml.write_text("sample_time = 0.002\n[sensors]\nq_std = [0.2]\n[timing]\njitter = 2e-4\n")
    read = TuningProblem.from_toml(toml, controller="pd")
    assert (read.sensors.q_std, read.timing) == ((0.2,), timing)
    with pytest.raises(ValueError, match="sample_time is None"):
        replace(base, sample_time=None, sensors=sensors)
    with pytest.raises(TypeError, match="timing must be a Timing or None, got float"):
        replace(base, timing=2e-4)
