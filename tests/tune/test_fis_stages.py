"""A FIS tuning runs in two stages: the scaling gains alone with the start FIS (the
scaling-only tuning itself), then the FIS freed, IPOPT started at that stage's gains
with the start FIS; the result records both stages and ends no worse than the first."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controlarm.fuzzy import paper_fis
from controlarm.tune import _solve as solve_module
from controlarm.tune import tune
from controlarm.tune._fis_report import (
    CHOSEN,
    FIS_STAGE,
    HANDED_OVER,
    SCALING_STAGE,
    fis_lines,
    stages,
)
from controlarm.tune._fis_tuning import tuned_fis

from . import _small

# CasADi's virtual machine (no compile from an empty cache), three iterations per solve,
# no settling search: the stages and their hand-over, small
SOLVER = replace(_small.FAST, max_iter=3, samples=4, settling_iterations=0, codegen=False)
GAINS = ("kp", "kd", "ku")


@pytest.fixture(scope="module")
def staged():
    """The staged tuning, the IPOPT starts it made, and the scaling-only tuning."""
    problem = replace(_small.small("fuzzy_pd", solver=SOLVER), tunable=(*GAINS, "mf", "rules"))
    starts: list[tuple[str, dict]] = []
    solve = solve_module._Tuning._solve

    def spy(self, x0, settling, label):  # every IPOPT start, decoded by its own NLP
        starts.append((self.stage, self.nlp.coding.decode(x0)))
        return solve(self, x0, settling, label)

    mp = pytest.MonkeyPatch()
    mp.setattr(solve_module._Tuning, "_solve", spy)
    said: list[str] = []
    try:
        res = tune(problem, bound=False, progress=said.append)
    finally:
        mp.undo()
    alone = tune(replace(problem, tunable=GAINS), bound=False)
    return problem, res, starts, alone, said


def test_each_stage_says_what_it_tunes(staged):
    problem, *_, said = staged
    built = [line for line in said if line.startswith("building the")]
    # one link: kp, kd, ku alone, then with the FIS's coded numbers (its MFs and rules)
    assert "(3 gains, 1 scenario(s)" in built[0]
    fis = problem.coding().size - 3
    assert fis > 9  # at least the 9 consequents
    assert f"(3 gains and {fis} FIS variables, 1 scenario(s)" in built[1]


def test_the_first_stage_is_the_scaling_only_tuning(staged):
    _, res, _, alone, _ = staged
    chosen, first, second = stages(res)
    # the same NLP, seed and starts: the same runs, and the chosen one is its result
    assert len(first) == len(alone.runs)
    for r, a in zip(first, alone.runs, strict=True):
        assert r.label.removesuffix(CHOSEN) == f"{SCALING_STAGE}: {a.label}"
        assert r.iterations == a.iterations
        assert r.gains == a.gains
        assert "fis" not in r.gains
    assert chosen.gains == alone.gains
    assert sum(r.label.endswith(CHOSEN) for r in res.runs) == 1
    assert all(r.label.startswith(FIS_STAGE) for r in second)
    assert len(first) + len(second) == len(res.runs)
    assert res.iterations == sum(r.iterations for r in res.runs)


def test_the_fis_stage_starts_at_the_first_stages_gains_with_the_start_fis(staged):
    problem, res, starts, *_ = staged
    chosen, _, second = stages(res)
    fis_starts = [g for stage, g in starts if stage == FIS_STAGE]
    assert fis_starts, "the FIS stage ran no IPOPT solve"
    start = fis_starts[0]
    for k in GAINS:  # the log coding's round trip: to rounding
        np.testing.assert_allclose(start[k], chosen.gains[k], rtol=1e-12)
    # the start FIS: the paper's numbers, exactly (the coding's start point)
    spec = problem.coding().fis.spec
    np.testing.assert_array_equal(start["fis"], spec.values)
    assert tuned_fis(problem, start) == paper_fis()
    # that point itself is the stage's first record (0 iterations), so the stage ends no
    # worse: where the first stage's gains hold, the result holds and settles no slower
    seed = second[0]
    assert seed.label == f"{FIS_STAGE}: {HANDED_OVER}"
    assert seed.iterations == 0
    assert seed.gains["fis"] == start["fis"]
    assert seed.holds == chosen.holds
    if chosen.holds:
        assert all(c.holds for c in res.checks)
        worst = max(lm.settling_time for m in res.verified for lm in m)
        assert worst <= chosen.worst_settling
    assert sum(stage == SCALING_STAGE for stage, _ in starts) == len(stages(res)[1])
    # a success needs a converged IPOPT run of the FIS stage itself: its handed-over start
    # (the first stage's KKT point, not this NLP's) does not count
    solved = [r for r in second[1:] if r.settling_bound is None]
    converged = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    if res.success:  # the chosen point converged, or one of the stage's own starts
        assert res.status in converged or any(r.status in converged for r in solved)


def test_the_report_compares_the_two_stages(staged):
    _, res, *_ = staged
    text = "\n".join(fis_lines(res, md=False))
    chosen = stages(res)[0]
    assert "Stage 1, the scaling gains with the start FIS" in text
    assert f"worst settling {chosen.worst_settling:.3f} s on the nominal arm" in text
    assert "Stage 2, the FIS freed from those gains" in text


def test_a_tuning_without_fis_parts_runs_in_one_stage(staged):
    # its runs keep their labels: no stage, as before staging existed
    alone = staged[3]
    assert stages(alone) is None
    assert alone.runs[0].label == "start 1"
    assert all(not r.label.startswith((SCALING_STAGE, FIS_STAGE)) for r in alone.runs)
