"""Tuning: requirements hold after tuning, determinism, failure answers, the command line."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

import controlarm
from controlarm.tune import (
    Bounds,
    Requirements,
    Scenario,
    SolverOptions,
    TuningProblem,
    main,
    minimum_time,
    tune,
)

from ._small import FAST, ONE, small


@pytest.fixture(scope="module")
def pd_result():
    return tune(small("pd", overshoot=1.0, undershoot=1.0), bound=False)


def test_tight_overshoot_bound_is_met_by_exact_simulation(pd_result):
    res = pd_result
    assert res.success, res.message
    m = res.verified[0][0]
    assert m.overshoot <= 1.0
    assert m.undershoot <= 1.0
    assert m.peak_torque <= 20.0 + 1e-9
    # independently: re-simulate the tuned gains ourselves
    ctrl = controlarm.pd(res.gains["kp"], res.gains["kd"], tau_max=20.0)
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    resp = controlarm.simulate(loop, np.linspace(0, 2, 2001), 1.0)
    assert resp.outputs[0].max() <= 1.0 + 0.01 + 1e-9
    assert {c.requirement for c in res.checks} == {
        "overshoot (%)",
        "undershoot (%)",
        "peak torque (N m)",
        "at rest in band (%)",  # it settles: its equilibrium within the 2 % band
        "slowest time constant (s)",  # the whole loop (link 0): for all time
        "converged to equilibrium (s)",
    }


def test_tuning_is_deterministic(pd_result):
    again = tune(small("pd", overshoot=1.0, undershoot=1.0), bound=False)
    assert again.gains == pd_result.gains


def test_infeasible_requirement_gives_least_violating_gains_and_names_it():
    # 1 rad in 0.05 s needs far more than 2 N m
    res = tune(small("pd", tau_max=2.0, rise_time=0.05), bound=False)
    assert not res.success
    assert "rise to 90 %" in res.message
    assert any(not c.holds and c.requirement.startswith("rise") for c in res.checks)
    assert all(np.isfinite(v) for vals in res.gains.values() for v in vals)


def test_interrupt_returns_best_point_so_far():
    def progress(msg):  # Ctrl-C during the settling-time search
        if msg.startswith("  settling bound"):
            raise KeyboardInterrupt

    res = tune(small("pd", overshoot=2.0, undershoot=2.0), bound=False, progress=progress)
    assert res.status == "interrupted"
    assert "interrupted" in res.message
    assert not res.success
    assert all(np.isfinite(v) for vals in res.gains.values() for v in vals)


def test_minimum_time_matches_bang_bang_for_one_link():
    # no gravity: accelerate at tau/I for half the time, brake for the other half
    arm = ONE.replace(gravity=0.0)
    inertia = 1.0 * 0.5**2 + 0.05
    res = minimum_time(arm, [0.0], [1.0], 10.0, intervals=40)
    assert res.success
    assert res.time == pytest.approx(2 * math.sqrt(1.0 * inertia / 10.0), rel=2e-2)


def test_minimum_time_of_a_geared_link_is_bang_bang_on_its_reflected_inertia():
    # the rotor's N^2 J_m adds to the link's inertia (it raised: the bound's model lacked
    # the motor terms); by hand as above with 0.3 + 100^2 * 2e-5 = 0.5 kg m^2
    arm = ONE.replace(gravity=0.0, rotor_inertia=[2e-5], gear_ratio=[100.0])
    inertia = 1.0 * 0.5**2 + 0.05 + 100.0**2 * 2e-5
    res = minimum_time(arm, [0.0], [1.0], 10.0, intervals=40)
    assert res.success
    assert res.time == pytest.approx(2 * math.sqrt(1.0 * inertia / 10.0), rel=2e-2)


def test_problem_validation_errors():
    with pytest.raises(ValueError, match=r"controller must be one of .*'pid'"):
        TuningProblem(controller="pdi")
    with pytest.raises(ValueError, match="tau_max must be positive"):
        Requirements(tau_max=0)
    with pytest.raises(ValueError, match="overshoot must be finite and non-negative"):
        Requirements(overshoot=-1)
    with pytest.raises(ValueError, match=r"bounds.kp must be \(low, high\)"):
        Bounds(kp=(10.0, 1.0))
    with pytest.raises(ValueError, match=r"unknown setting 'requirements\.overshot'.*overshoot"):
        TuningProblem().with_changes({"requirements.overshot": 1})
    with pytest.raises(ValueError, match="objective must be one of"):
        SolverOptions(objective="itse")
    p = TuningProblem().with_changes({"requirements.undershoot": 10, "solver.seed": 3})
    assert p.requirements.undershoot == 10.0
    assert p.solver.search.seed == 3


def test_cli_exit_codes_and_outputs(tmp_path, capsys):
    cfg = tmp_path / "small.toml"
    cfg.write_text(
        'controller = "pd"\n'
        "[arm]\nmasses = [1.0]\nlengths = [0.5]\ninertias = [0.05]\n"
        "[requirements]\ntau_max = 20.0\novershoot = 1.0\n"
        "[bounds]\nkp = [1.0, 500.0]\nkd = [0.1, 50.0]\n"
        "[solver]\nduration = 2.0\ndt = 0.002\nconstraint_dt = 0.02\nsamples = 12\n"
        "starts = 1\nmax_iter = 60\nsettling_iterations = 1\n"
        "[[scenarios]]\namplitude = [1.0]\ninitial = [0.0]\n"
    )
    out = tmp_path / "out"
    # nominal (--uncertainty 0): the exit codes and files are those of a robust run (the
    # robust command line is tested in test_robust); the robust NLP's compile is not needed
    args = [
        *("--config", str(cfg), "--uncertainty", "0", "--monte-carlo", "4", "--no-bound"),
        *("--quiet", "--out", str(out)),
    ]
    assert main([*args, "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["pd"]["success"] is True
    # the loop margins over the workspace, by default (not a requirement)
    assert data["pd"]["margins"]["worst"][0]["phase_margin"] > 0
    assert "Loop margins over" in (out / "report.md").read_text()
    for name in ("gains.toml", "report.md", "report.json", "response_pd.png"):
        assert (out / name).stat().st_size > 0
    import tomllib

    gains = tomllib.loads((out / "gains.toml").read_text())
    assert {"kp", "kd"} <= set(gains["pd"])  # beside the kind and its structure
    assert gains["pd"]["kind"] == "pd"
    assert len(gains["pd"]["kp"]) == 1
    before = (out / "report.md").read_text()
    # never overwrite without --force
    assert main(args) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert (out / "report.md").read_text() == before
    # a requirement that cannot be met: exit 1
    assert (
        main(
            [
                *args,
                "--force",
                "--set",
                "requirements.rise_time=0.01",
                "--set",
                "requirements.tau_max=1.0",
            ]
        )
        == 1
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "requirements.overshot=1"], "unknown setting 'requirements.overshot'"),
        (["--set", "solver.duration=-1"], "duration must be a positive number"),
        (["--set", "novalue"], "--set expects KEY=VALUE"),
        (["--margins", "-1"], "--margins must be >= 0, got -1"),
        (["--controller", "pdi"], "invalid choice"),
        (["--config", "/nonexistent/x.toml"], "does not exist"),
        (["--set", "arm.masses=[1, -1, 1]"], r"masses\[1\] \(link 2\) must be positive"),
    ],
)
def test_cli_bad_usage_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(
        message.replace("\\", "") in line or __import__("re").search(message, line) for line in err
    )
    assert not any("Traceback" in line for line in err)


def test_robust_tuning_over_scenarios_meets_requirements_in_each():
    heavy = ONE.replace(payload=0.5)
    problem = replace(
        small("pd", overshoot=2.0, undershoot=2.0),
        scenarios=(
            Scenario(amplitude=(1.0,), initial=(0.0,), name="nominal"),
            Scenario(amplitude=(0.5,), initial=(0.2,), arm=heavy, name="payload"),
        ),
        solver=replace(FAST, robust="worst"),
        # with the payload a PD needs kp > 500 to come to rest inside the 2 % band
        bounds=Bounds(kp=(1.0, 3000.0), kd=(0.1, 50.0)),
    )
    res = tune(problem, bound=False, monte_carlo=8)
    assert {c.scenario for c in res.checks} == {"nominal", "payload"}
    assert res.success, res.message
    assert len(res.verified) == 2
    # the payload scenario really is a different arm: re-simulate it independently
    ctrl = controlarm.pd(res.gains["kp"], res.gains["kd"], tau_max=20.0)
    loop = controlarm.closed_loop(controlarm.planar_arm(heavy), ctrl)
    resp = controlarm.simulate(loop, np.linspace(0, 2, 2001), 0.7, [0.2, 0.0])
    m = controlarm.step_metrics(resp, reference=0.7, yinit=0.2, step_time=0.0)
    assert m[0].overshoot <= 2.0
    assert 0.0 <= res.certificate.fraction <= 1.0


def test_steady_state_error_bound_is_met():
    # gravity on a PD leaves an offset g(q)/kp (2.65 N m / kp here): 1 % needs kp >= 265
    res = tune(small("pd", steady_state_error=1.0), bound=False)
    assert res.success, res.message
    check = next(c for c in res.checks if c.requirement.startswith("steady-state"))
    assert check.value <= 1.0
    ctrl = controlarm.pd(res.gains["kp"], res.gains["kd"], tau_max=20.0)
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    q_end = controlarm.simulate(loop, np.linspace(0, 2, 2001), 1.0).outputs[0, -1]
    assert abs(1.0 - q_end) <= 0.01


def test_a_missed_exact_check_widens_the_margin_and_solves_again(monkeypatch):
    """The NLP works on a smoothed loop with a small margin; when the exact
    loop misses a requirement the NLP met, tune() widens the margin x3 and
    solves again from that point, and reports the run that holds."""
    from controlarm.tune import _solve
    from controlarm.tune._nlp import ShootingNLP

    real_verify = _solve.verify
    margins, calls = [], []

    def flaky(problem, gains, **kw):  # the first solution "fails" its exact check
        metrics, checks = real_verify(problem, gains, **kw)
        calls.append(gains)
        if len(calls) == 1:
            checks = (replace(checks[0], value=2 * checks[0].limit, holds=False), *checks[1:])
        return metrics, checks

    real_parameter = ShootingNLP.parameter

    def spy(self, settling, n, margin):
        margins.append(margin)
        return real_parameter(self, settling, n, margin)

    monkeypatch.setattr(_solve, "verify", flaky)
    monkeypatch.setattr(ShootingNLP, "parameter", spy)
    problem = small("pd", overshoot=5.0, undershoot=5.0)
    problem = replace(problem, solver=replace(problem.solver, minimize_settling=False))
    lines = []
    res = tune(problem, bound=False, progress=lines.append)
    m0 = problem.margin
    assert margins[-2:] == [m0, 3 * m0]  # the solve, then the solve with a wider margin
    assert len(res.runs) == 2
    assert res.success, res.message
    assert any("margin widened to 1.5%" in line for line in lines)


def test_a_wider_margin_that_does_not_help_is_taken_back(monkeypatch):
    from controlarm.tune import _solve

    real_verify = _solve.verify
    calls = []

    def worse_each_time(problem, gains, **kw):  # exact checks fail, and more so each time
        metrics, checks = real_verify(problem, gains, **kw)
        calls.append(gains)
        if len(calls) <= 2:
            bad = (1 + len(calls)) * checks[0].limit
            checks = (replace(checks[0], value=bad, holds=False), *checks[1:])
        return metrics, checks

    monkeypatch.setattr(_solve, "verify", worse_each_time)
    problem = small("pd", overshoot=5.0, undershoot=5.0)
    problem = replace(problem, solver=replace(problem.solver, minimize_settling=False))
    lines = []
    res = tune(problem, bound=False, progress=lines.append)
    assert [r.margin for r in res.runs] == [problem.margin, 3 * problem.margin]
    assert any("does not help: back to 0.5%" in line for line in lines)
    assert res.gains == res.runs[0].gains  # the first, less bad point is kept
    assert not res.success


def test_any_controller_system_tunes_by_parameter_names():
    own = controlarm.pd([10.0], [1.0], tau_max=20.0, name="mypd")
    problem = replace(
        small("pd", overshoot=1.0, undershoot=1.0), controller=own, tunable=("kp", "kd")
    )
    assert problem.gain_keys == ("kp", "kd")
    assert problem.baseline_gains() == {"kp": (10.0,), "kd": (1.0,)}  # its own values
    res = tune(problem, bound=False)
    assert res.controller == "mypd"
    assert res.success, res.message
    assert set(res.gains) == {"kp", "kd"}
    # the tuned values as the system's own parameters, simulated independently
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), own)
    params = {f"mypd.{k}": v for k, v in res.gains.items()}
    resp = controlarm.simulate(loop, np.linspace(0, 2, 2001), 1.0, params=params)
    assert resp.outputs[0].max() <= 1.0 + 0.01 + 1e-9
    with pytest.raises(ValueError, match=r"needs tunable=.*'kd', 'kp'"):
        TuningProblem(controller=own, arm=ONE)
    with pytest.raises(ValueError, match=r"tunable 'kq' is not a parameter of 'mypd'.*'kp'"):
        TuningProblem(controller=own, arm=ONE, tunable=("kq",))
    with pytest.raises(ValueError, match="tunable 'kp' of 'mypd' has 1 entries, the arm 3"):
        TuningProblem(controller=own, tunable=("kp",))
    with pytest.raises(ValueError, match=r"tunable must name gains of 'pd'"):
        TuningProblem(controller="pd", tunable=("ki",))


def test_gain_coding_is_log_scale_key_by_key_and_inverts():
    p = small("pid")
    coding = replace(p, bounds=replace(p.bounds, integral_time=None)).coding()  # plain ki
    gains = {"kp": (3.0,), "ki": (0.5,), "kd": (7.0,)}
    z = coding.encode(gains)
    np.testing.assert_allclose(z, np.log([3.0, 0.5, 7.0]))
    back = coding.decode(z)
    assert list(back) == ["kp", "ki", "kd"]
    for k, v in gains.items():
        np.testing.assert_allclose(back[k], v, rtol=1e-14)
    np.testing.assert_allclose(coding.lower, np.log([1.0, 0.1, 0.1]))
    np.testing.assert_allclose(coding.middle()["kp"], [np.sqrt(500.0)])


def test_problem_from_toml_equals_its_settings(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text(
        'controller = "pid"\n[requirements]\nundershoot = 10.0\ntau_max = 80.0\n'
        "[solver]\nseed = 4\n[[scenarios]]\namplitude = [0.5, 0.5, 0.5]\npayload = 1.0\n"
    )
    p = TuningProblem.from_toml(cfg)
    assert p.controller == "pid"
    assert p.requirements.undershoot == 10.0
    assert p.requirements.tau_max == 80.0
    assert p.solver.search.seed == 4
    assert p.scenarios[0].amplitude == (0.5, 0.5, 0.5)
    assert p.scenarios[0].arm.payload == 1.0
    assert TuningProblem.from_toml(cfg, controller="pid") == p
    with pytest.raises(ValueError, match="conflicts with the settings' controller"):
        TuningProblem.from_toml(cfg, controller="pd")
    with pytest.raises(ValueError, match="is a directory"):
        TuningProblem.from_toml(tmp_path)
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ValueError, match="not a text file"):
        TuningProblem.from_toml(tmp_path / "bin.toml")


def test_tune_is_the_package_and_the_function():
    import controlarm.tune as package

    assert controlarm.tune is package
    assert package.TuningProblem is TuningProblem
    assert callable(package)
    assert package.tune is tune
    with pytest.raises(TypeError, match="problem must be a TuningProblem"):
        controlarm.tune(42)


def test_structural_options_are_checked_when_the_problem_is_made(capsys):
    with pytest.raises(ValueError, match=r"anti_windup must be one of .*got 'foo'"):
        TuningProblem(anti_windup="foo")
    with pytest.raises(ValueError, match="gravity_compensation=True is for the pd and pid"):
        TuningProblem(controller="fuzzy_pd", gravity_compensation=True)
    assert main(["--set", "anti_windup=foo", "--controller", "pid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "anti_windup must be one of" in err[0]


def test_a_running_solve_says_its_iteration_objective_and_infeasibility(monkeypatch):
    import re

    from controlarm.tune import _recorder

    monkeypatch.setattr(_recorder, "_SAY_EVERY", 0.0)  # a line at every iteration
    lines: list[str] = []
    res = tune(small("pd", overshoot=2.0), progress=lines.append, bound=False)
    pattern = re.compile(
        r"  ipopt: iteration (\d+) of at most (\d+), objective (\S+), infeasibility (\S+), "
        r"(\S+) s per iteration \(at most (\d+) s left\)"
    )
    said = [pattern.fullmatch(line) for line in lines if line.startswith("  ipopt:")]
    assert said
    assert all(m is not None for m in said)
    # every iteration of the first solve, from its starting point (IPOPT's iterate 0)
    first = [int(m[1]) for m in said[: res.runs[0].iterations + 1]]
    assert first == list(range(len(first)))
    assert all(int(m[1]) <= int(m[2]) == FAST.search.max_iter for m in said)
    assert all(float(m[4]) >= 0 and float(m[5]) > 0 for m in said)


def test_the_minimum_time_bound_takes_an_arm_with_dry_friction():
    from controlarm.tune import minimum_time

    free = minimum_time(ONE, [0], [1], 20.0, intervals=20)
    dry = minimum_time(
        ONE.replace(coulomb=1.0, smoothing_velocity=0.1), [0], [1], 20.0, intervals=20
    )
    assert free.success
    assert dry.success
    # 1 N m of friction against 20 N m of torque: it slows the start and helps the
    # braking, a change of the move's time within a few percent either way
    assert abs(dry.time - free.time) <= 0.05 * free.time
