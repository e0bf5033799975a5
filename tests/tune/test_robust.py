"""Robust tuning on CI-sized problems: the worst-case search, what cannot be had, the gain."""

from dataclasses import replace

import numpy as np
import pytest

from controlarm.tune import Bounds, Uncertainty, tune, worst_cases
from controlarm.tune._verify import check_arms

from ._small import small

BOX = Uncertainty(mass=0.2, length=0.2, inertia=0.2)


@pytest.fixture(scope="module")
def nominal():
    p = small("pd", overshoot=2.0, undershoot=2.0)
    return p, tune(p, bound=False, monte_carlo=40, variation=0.2)


def test_the_search_finds_an_arm_worse_than_any_of_100_random_ones(nominal):
    p, res = nominal
    found = worst_cases(p, res.gains, BOX, samples=16, climbs=2, round_=0)
    assert found == sorted(found, key=lambda w: -w.excess)
    assert {w.how for w in found} >= {"corner", "random draw"}
    # 100 arms of the same box, drawn apart from the search (another seed)
    rng = np.random.default_rng(12345)
    arms = [BOX.arm_at(p.arm, z) for z in BOX.sample(p.arm, rng, 100)]
    outcomes, _ = check_arms(p, res.gains, arms)
    assert found[0].excess >= max(o.excess for o in outcomes)
    assert found[0].excess > 0  # the nominal gains, at the edge of one arm, fail on others


def test_robust_gains_hold_on_fresh_arms_at_least_as_often_as_nominal_ones(nominal):
    p, res = nominal
    robust = tune(replace(p, uncertainty=BOX), bound=False, monte_carlo=40)
    # the certificates draw the same 40 fresh arms of the +-20 % box (their own seed)
    assert robust.certificate.samples == res.certificate.samples == 40
    assert robust.certificate.fraction >= res.certificate.fraction
    assert robust.certificate.fraction > 0.9
    story = robust.robust
    assert story.nominal_gains == res.gains
    assert story.rounds >= 1
    assert story.scenarios[0] == ("step", "the nominal arm")
    if len(story.scenarios) > 1:  # worst arms were added, each with its reason
        assert all(why.startswith("round ") for _, why in story.scenarios[1:])
    # what robustness costs: no faster than the nominal optimum
    assert robust.worst_settling_time >= story.nominal_settling * (1 - 1e-6)


def test_a_set_the_requirements_cannot_hold_on_is_reported_with_the_binding_requirement():
    # the one-link PD's error at rest is g(q)/kp; with kp <= 300 it is about 0.7 % of the
    # step on the model, within 1 %, and beyond 1 % on the arms 20 % heavier and longer
    p = replace(
        small("pd", steady_state_error=1.0),
        bounds=Bounds(kp=(1.0, 300.0), kd=(0.1, 50.0)),
        uncertainty=Uncertainty(mass=0.2, length=0.2, inertia=0.0),
    )
    res = tune(p, bound=False, monte_carlo=20)
    assert res.robust.nominal_holds
    assert res.certificate.failures > 0
    blocked = res.robust.blocked
    assert blocked is not None
    assert "steady-state error" in blocked or "equilibrium" in blocked
    assert "kp Link 1 at its upper bound 300" in blocked


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--uncertainty", "0.7"], "--uncertainty must be in [0, 0.5), got 0.7"),
        (["--robust", "0.1", "--uncertainty", "0.1"], "--robust is another name of"),
        (["--set", "uncertainty.mass=2"], "uncertainty.mass must be a relative range"),
        (["--set", "uncertainty.mas=0.2"], "unknown setting 'uncertainty.mas'"),
    ],
)
def test_bad_uncertainty_on_the_command_line_is_one_line_and_exit_2(argv, message, capsys):
    from controlarm.tune import main

    assert main(["--controller", "pd", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert message in err[0]


def test_the_progress_bar_counts_the_robust_rounds():
    import io

    from controlarm.tune import TuningProblem
    from controlarm.tune._progress import Progress

    robust = TuningProblem(controller="pd")
    nominal = TuningProblem(controller="pd", uncertainty=None)
    bar = Progress([robust, nominal], "bar", stream=io.StringIO())
    extra = bar.per[0] - bar.per[1]
    opts = robust.solver.robust_search
    # its own nominal settling steps; a search per round, a solve (built, start) between
    # them, the robust settling steps, the certificate
    nominal_steps = 0  # nominal_settling None: the settling search's own steps
    assert extra == nominal_steps + opts.rounds + 2 * (opts.rounds - 1) + opts.robust_settling + 1
    lines = ["  built in 0.2 s", "  global stage: 64 points", "  start 1/1: ok"]
    lines += ["  round 1: ...", "  built in 0.2 s", "  start 1/1: ok", "  round 2: ..."]
    lines += ["  certificate: 300 fresh arms"]
    for line in lines:
        bar.line(line, 0)
    assert bar.stages[0] == "certificate"
    # where a solve is goes onto the bar, not into a line; and counts no step
    bar.line(
        "  ipopt: iteration 7 of at most 80, objective 1.2, infeasibility 0.003, "
        "0.5 s per iteration (at most 36 s left)",
        0,
    )
    assert bar.stages[0] == "IPOPT 7/80, inf 0.003, <= 36 s"
    assert bar.steps[0] == len(lines) < bar.per[0]  # the result step closes it
    bar.finished(0)
    assert bar.steps[0] == bar.per[0]
