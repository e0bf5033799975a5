"""SolverOptions: one frozen object per concern, reached by flat names, whole objects or tables."""

import pickle
from dataclasses import FrozenInstanceError, fields, replace

import pytest

from controlarm.tune import (
    AllTimeCheck,
    Cost,
    Discretisation,
    GlobalSearch,
    RobustSearch,
    SettlingSearch,
    Smoothing,
    SolverOptions,
    TuningProblem,
)

CONCERNS = {
    "discretisation": Discretisation,
    "cost": Cost,
    "search": GlobalSearch,
    "settling": SettlingSearch,
    "smoothing": Smoothing,
    "verification": AllTimeCheck,
    "robust_search": RobustSearch,
}


def test_every_flat_name_belongs_to_exactly_one_concern():
    names = [f.name for cls in CONCERNS.values() for f in fields(cls)]
    assert len(names) == len(set(names))
    assert set(SolverOptions.keys()) == set(CONCERNS) | set(names)


def test_flat_keywords_go_to_their_concern_and_leave_the_rest_at_defaults():
    s = SolverOptions(dt=0.002, samples=8, robust="worst", horizon_cap=30.0)
    assert s.discretisation == Discretisation(dt=0.002)
    assert s.search == GlobalSearch(samples=8)
    assert s.cost == Cost(robust="worst")
    assert s.verification == AllTimeCheck(horizon_cap=30.0)
    assert s.settling == SettlingSearch()
    assert s.smoothing == Smoothing()


def test_whole_objects_tables_and_flat_overrides_agree():
    a = SolverOptions(search=GlobalSearch(samples=8, seed=2))
    b = SolverOptions(search={"samples": 8, "seed": 2})
    c = SolverOptions(samples=8, seed=2)
    assert a == b == c
    # a flat keyword changes the object given whole
    assert SolverOptions(search=GlobalSearch(samples=8), seed=5).search == GlobalSearch(
        samples=8, seed=5
    )


def test_replace_frozen_and_pickle():
    s = SolverOptions(dt=0.002)
    t = replace(s, max_iter=3)
    assert t.search.max_iter == 3
    assert t.discretisation.dt == 0.002
    assert s.search.max_iter is None
    assert s.replace(minimize_settling=False).settling.minimize_settling is False
    with pytest.raises(FrozenInstanceError):
        s.cost = Cost()  # type: ignore[misc]
    with pytest.raises(FrozenInstanceError):
        s.search.samples = 3  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(t)) == t


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"smoth": 1.0}, r"unknown solver option 'smoth' \(did you mean 'smooth'\?\)"),
        ({"search": {"sample": 3}}, r"unknown solver option 'search\.sample'.*samples"),
        ({"search": 3}, r"'search' must be a GlobalSearch or a table, got int"),
        ({"dt": 0.02, "constraint_dt": 0.01}, r"need dt <= constraint_dt <= duration"),
        ({"horizon_cap": 2.0}, r"horizon_cap must be at least duration, got 2.0 < 5.0"),
        ({"samples": 0}, r"samples must be a positive integer, got 0"),
        ({"settling_iterations": -1}, r"settling_iterations must be a non-negative integer"),
        ({"margin": 0.7}, r"margin must be in \[0, 0.5\), got 0.7"),
        ({"objective": "itse"}, r"objective must be one of"),
    ],
)
def test_bad_options_name_the_option(options, message):
    with pytest.raises(ValueError, match=message):
        SolverOptions(**options)


def test_settings_by_flat_name_by_concern_and_as_a_table(tmp_path):
    p = TuningProblem(controller="pd")
    flat = p.with_changes({"solver.samples": 16, "solver.dt": 0.002})
    dotted = p.with_changes({"solver.search.samples": 16, "solver.discretisation.dt": 0.002})
    assert flat.solver == dotted.solver
    assert flat.solver.search.samples == 16
    assert flat.solver.discretisation.dt == 0.002
    cfg = tmp_path / "p.toml"
    cfg.write_text('controller = "pd"\n[solver]\ndt = 0.002\n[solver.search]\nsamples = 16\n')
    assert TuningProblem.from_toml(cfg).solver == flat.solver
    with pytest.raises(ValueError, match=r"unknown setting 'solver\.cost\.samples'"):
        p.with_changes({"solver.cost.samples": 16})
