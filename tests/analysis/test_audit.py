"""The model audit: the derived model passes, the printed one fails for the right reasons."""

import numpy as np
import pytest

import controlarm
from controlarm.audit import main


def test_derived_model_passes():
    res = controlarm.audit_model(controlarm.planar_arm(), n_samples=200, duration=2.0)
    assert res.ok, res.summary()
    assert res.min_eigenvalue > 0
    assert res.skew_residual < 1e-10
    assert res.energy_drift < 1e-6
    assert res.reasons == ()


def test_paper_model_fails_with_reasons():
    res = controlarm.audit_model(controlarm.planar_arm(model="paper"), n_samples=300)
    assert not res.ok
    # the figures DESIGN.md quotes for Table 2: eigenvalues about -0.215, 0.818, 8.897 at q = 0
    assert res.min_eigenvalue_at_zero == pytest.approx(-0.215, abs=5e-4)
    assert 0.2 < res.indefinite_fraction < 0.5  # "about a third of random poses"
    assert res.skew_residual > 1e-3
    assert np.isinf(res.energy_drift)
    assert 0 < res.simulated_time < 1.0
    text = " ".join(res.reasons)
    assert "indefinite at q = 0" in text
    assert "Coriolis" in text
    assert "FAIL" in res.summary()


def test_audit_command_prints_both_verdicts(capsys):
    assert main(["--samples", "50", "--duration", "1"]) == 0
    out = capsys.readouterr().out
    assert "lagrange model: PASS" in out
    assert "paper model: FAIL" in out
    assert "Verdict:" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--samples", "0"], "--samples must be at least 1"),
        (["--seed", "-1"], "--seed must be a non-negative integer, got -1"),
        (["--duration", "0"], "--duration must be positive"),
        (["--samples", "many"], "argument --samples: invalid int value"),
    ],
)
def test_audit_command_bad_usage_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("python -m controlarm.audit: error: ")
    assert message in err[0]


# -- where the analyses live ----------------------------------------------------------

MOVED = ("AuditResult", "audit_model", "open_loop_response", "plot_open_loop")


def test_analyses_live_above_the_model_and_the_simulator():
    import controlarm.analysis
    import controlarm.arm

    assert set(MOVED) <= set(controlarm.analysis.__all__)  # and the margins since
    for name in MOVED:
        assert getattr(controlarm, name) is getattr(controlarm.analysis, name)
        assert name not in controlarm.arm.__all__
        assert not hasattr(controlarm.arm, name)  # not an attribute of the model package
    # the analyses run the simulator, imported once at their module top
    assert controlarm.analysis._audit.simulate is controlarm.simulate
    assert controlarm.analysis._openloop.simulate is controlarm.simulate


def test_model_package_imports_nothing_above_it():
    import ast
    from pathlib import Path

    above = {"simulation", "analysis", "tune", "paper", "metrics", "plotting", "report"}
    for path in sorted(Path(controlarm.arm.__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level >= 2:
                top = (node.module or "").split(".")[0]
                names = {a.name for a in node.names}
                what = f"{path.name} imports {'.' * node.level}{node.module or ''} {sorted(names)}"
                assert top not in above, f"{what}: the model must not depend on what is above it"
                assert not names & above, f"{what}: the model must not depend on what is above it"
