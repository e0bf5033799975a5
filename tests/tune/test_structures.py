"""The PID's structures: the integral time in the search, the quintic move, the kinds'
default problems, and the default run's answer and its problems tuned at once."""

from __future__ import annotations

import io
import os
import time
from dataclasses import replace
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import ArmParams
from controlarm.tune import TuningProblem, TuningResult, main, tune
from controlarm.tune._cli import ALL, STRUCTURES, _answered, _problem
from controlarm.tune._gains import GainCoding
from controlarm.tune._jobs import TuningJobError, run_problems
from controlarm.tune._progress import Progress
from controlarm.tune._report import comparison

from . import _small
from ._small import ONE

# no settling search (a solve per step): what these tests check is the error at rest and
# which structure meets the requirements, not how soon it settles
FAST = replace(_small.FAST, duration=2.5, settling_iterations=0)


def small(controller: str, **changes) -> TuningProblem:
    """The shared small problem, 2.5 s, no offset at rest allowed, fields ``changes``."""
    return replace(_small.small(controller, solver=FAST, steady_state_error=0.1), **changes)


def test_the_integral_time_coding_inverts_and_matches_its_symbolic_form():
    coding = GainCoding.from_bounds(
        ("kp", "ki", "kd"),
        2,
        {"kp": (1.0, 3000.0), "ki": (0.01, 2.0), "kd": (0.1, 500.0)},
        {"ki": "kp"},
    )
    gains = {"kp": (100.0, 250.0), "ki": (50.0, 1000.0), "kd": (3.0, 4.0)}
    z = coding.encode(gains)
    # the ki entries are log(T_i) = log(kp / ki), by hand
    assert_allclose(z[2:4], np.log([100.0 / 50.0, 250.0 / 1000.0]), rtol=1e-15)
    for k, v in coding.decode(z).items():
        assert_allclose(v, gains[k], rtol=1e-13)
    x = ca.SX.sym("x", coding.size)
    ki = ca.Function("ki", [x], [coding.symbolic(x)["ki"]])
    assert_allclose(np.array(ki(z)).ravel(), gains["ki"], rtol=1e-13)
    with pytest.raises(ValueError, match="ratio"):
        GainCoding.from_bounds(("ki", "kp"), 1, {"kp": (1, 2), "ki": (1, 2)}, {"ki": "kp"})


def test_the_pid_kind_searches_the_integral_time_within_its_bounds():
    p = small("pid")
    coding = p.coding()
    assert coding.ratios == {"ki": "kp"}
    lo, hi = p.bounds.integral_time
    assert_allclose(np.exp(coding.lower[1]), lo)
    assert_allclose(np.exp(coding.upper[1]), hi)
    # None: the old search of ki within its own bounds
    old = replace(p, bounds=replace(p.bounds, integral_time=None)).coding()
    assert old.ratios == {}
    assert_allclose(np.exp(old.lower[1]), p.bounds.ki[0])
    # a controller system's ki is its own parameter
    own = controlarm.pid(10.0, 1.0, 1.0, n=1, tau_max=20.0)
    assert replace(p, controller=own, tunable=("kp", "ki", "kd")).coding().ratios == {}


def test_structures_are_named_and_checked():
    p = small("pid", reference="quintic", reference_time=1.5, derivative="error")
    assert p.name == "pid_quintic"
    assert p.label == "PID, quintic move 1.5 s"
    assert small("pd", gravity_compensation=True).name == "pd_gc"
    with pytest.raises(ValueError, match="derivative must be one of"):
        small("pid", derivative="err")
    with pytest.raises(ValueError, match="derivative='error' is for the pd and pid"):
        small("fuzzy_pd", derivative="error")
    with pytest.raises(ValueError, match=r"sample_time .* got -0.001"):
        small("pid", sample_time=-0.001)
    ctrl = p.controller_for()
    assert any(label.startswith("xf[") for label in ctrl.state_labels)  # the filter


def test_a_kinds_gains_left_out_of_tunable_keep_their_baseline():
    paper = TuningProblem(controller="pid", tunable=("kp", "kd"))
    ctrl = paper.controller_for({"kp": (50.0,) * 3, "kd": (5.0,) * 3})
    assert_allclose(ctrl.params["pid.ki"], controlarm.PAPER_GAINS["pid"]["ki"])
    fuzzy = TuningProblem(controller="fuzzy_pd", tunable=("kp", "kd"))
    ctrl = fuzzy.controller_for({"kp": (5.0,) * 3, "kd": (1.0,) * 3})
    assert_allclose(ctrl.params["fuzzy_pd.ku"], controlarm.default_ku(ArmParams.paper()))
    # no baseline (not the paper's arm): the middle of the bounds
    one = small("pid", tunable=("kp", "kd")).controller_for({"kp": (5.0,), "kd": (1.0,)})
    assert_allclose(one.params["pid.ki"], np.sqrt(0.1 * 500.0))


def test_the_pid_kinds_default_problem_asks_for_no_offset_at_rest():
    assert TuningProblem.from_settings({}, controller="pid").requirements.steady_state_error == 0.1
    assert TuningProblem.from_settings({}, controller="pd").requirements.steady_state_error is None
    given = TuningProblem.from_settings({"requirements.steady_state_error": 0.5}, controller="pid")
    assert given.requirements.steady_state_error == 0.5
    q = _problem("pid_quintic", {})
    assert (q.name, q.derivative, q.reference) == ("pid_quintic", "error", "quintic")
    assert _problem("pid_quintic", {"reference_time": 2.0}).reference_time == 2.0
    assert ALL[-1] in STRUCTURES


@pytest.fixture(scope="module")
def answered():
    pd_res = tune(small("pd"), bound=False)
    pid_res = tune(small("pid"), bound=False)
    quintic = tune(
        small("pid", reference="quintic", reference_time=1.0, derivative="error"), bound=False
    )
    return pd_res, pid_res, quintic


def test_the_quintic_pid_meets_the_steady_state_requirement_the_pd_cannot(answered):
    pd_res, _pid, quintic = answered
    assert quintic.success, quintic.message
    assert quintic.controller == "pid_quintic"
    eq = quintic.equilibria[0]
    assert eq.converged
    assert max(eq.error_percent) <= 0.1
    # the PD's offset at rest is g / kp: more than 0.1 % of the step on this arm
    assert not pd_res.requirements_hold
    assert any(c.requirement.startswith("steady-state") and not c.holds for c in pd_res.checks)
    # independently: 30 s of the exact loop with the quintic reference, the error at the
    # end within 0.1 % of the step, overshoot within 2 % over the whole run
    g = quintic.gains
    ctrl = controlarm.pid(
        g["kp"], g["ki"], g["kd"], tau_max=20.0, anti_windup="conditional", derivative="error"
    )
    loop = controlarm.closed_loop(controlarm.planar_arm(ONE), ctrl)
    T = np.linspace(0, 30, 30001)
    ref = controlarm.quintic(0.0, 1.0, t0=0.0, tf=1.0, n=1)(T)
    q = controlarm.simulate(loop, T, ref).outputs[0]
    assert abs(1.0 - q[-1]) <= 1e-3
    assert q.max() <= 1.02 + 1e-9


def test_the_report_names_the_structure_that_meets_the_requirements(answered):
    pd_res, pid_res, quintic = answered
    lines = comparison([pd_res, pid_res, quintic])
    text = "\n".join(lines)
    assert "PID, quintic move 1 s:" in text
    if not pid_res.requirements_hold:
        assert "no PID on the step within the bounds" in text
        assert "The structure that meets them: PID, quintic move 1 s" in text
    # the exit code: the PID's family is answered by either structure
    fail = replace(pid_res, success=False)
    assert _answered([replace(pd_res, success=True), fail, quintic])
    assert not _answered([replace(pd_res, success=True), fail])


def _fake_run(problem, say):
    say(f"building the {problem.label} tuning problem")
    time.sleep(0.2 if problem.controller == "pd" else 0.0)  # finishes after the next one
    if problem.controller == "fuzzy_pd":
        raise RuntimeError("boom")
    return SimpleNamespace(controller=problem.name, status="Solve_Succeeded", pid=os.getpid())


def test_problems_at_once_return_in_order_and_name_a_failure():
    problems = [_problem(n, {}) for n in ("pd", "pid", "pid_quintic")]
    done = []
    stream = io.StringIO()
    sink = Progress(problems, "lines", stream)
    sink.tagged = True
    results, interrupted = run_problems(
        problems, _fake_run, jobs=2, sink=sink.of, finished=done.append
    )
    assert not interrupted
    assert [r.controller for r in results] == ["pd", "pid", "pid_quintic"]
    assert len({r.pid for r in results} | {os.getpid()}) >= 3  # in processes of their own
    assert sorted(done) == [0, 1, 2]
    assert "[PID, quintic move 1.5 s] building" in stream.getvalue()
    # started in another order, returned in theirs
    results, _ = run_problems(
        problems, _fake_run, jobs=2, sink=sink.of, finished=done.append, order=[2, 0, 1]
    )
    assert [r.controller for r in results] == ["pd", "pid", "pid_quintic"]
    with pytest.raises(ValueError, match="permutation"):
        run_problems(problems, _fake_run, jobs=2, sink=sink.of, finished=done.append, order=[0])
    with pytest.raises(TuningJobError, match="tuning FLC failed"):
        run_problems(
            [_problem("fuzzy_pd", {}), *problems[:1]],
            _fake_run,
            jobs=2,
            sink=sink.of,
            finished=done.append,
        )


def _real_run(problem, say):
    """A result as tune() returns it, problem included (its arm holds a compiled model)."""
    return TuningResult(
        controller=problem.name,
        gains={},
        objective=0.0,
        success=True,
        status="Solve_Succeeded",
        message="",
        iterations=0,
        wall_time=0.0,
        compile_time=0.0,
        verified=(),
        baseline=(),
        baseline_gains={},
        checks=(),
        baseline_checks=(),
        bound=None,
        problem=problem,
    )


def test_results_from_processes_come_back_with_the_parents_problem():
    problems = [_problem(n, {}) for n in ("pd", "pid")]
    sink = Progress(problems, "quiet")
    results, interrupted = run_problems(problems, _real_run, jobs=2, sink=sink.of, finished=id)
    assert not interrupted
    assert [r.problem for r in results] == problems
    assert all(r.problem is p for r, p in zip(results, problems, strict=True))


def test_cli_jobs_and_structure_choices():
    assert main(["--jobs", "0", "--quiet"]) == 2
    assert main(["--controller", "pid_quintc"]) == 2


SMALL_TOML = (
    "uncertainty = 0\n"  # the model alone: what these tests check is not the robust rounds
    "[arm]\nmasses = [1.0]\nlengths = [0.5]\ninertias = [0.05]\n"
    "[requirements]\ntau_max = 20.0\n"
    "[bounds]\nkp = [1.0, 500.0]\nkd = [0.1, 50.0]\n"
    "[solver]\nduration = 2.0\ndt = 0.002\nconstraint_dt = 0.02\nsamples = 12\n"
    "starts = 1\nmax_iter = 60\nsettling_iterations = 1\n"
    "[[scenarios]]\namplitude = [1.0]\ninitial = [0.0]\n"
)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--export-c", "{tmp}/c"], "--export-c writes sampled controllers"),
        (["--sample-time", "-0.002"], "sample_time (the controller's sample time, s)"),
        (["--sample-time", "0.002", "--export-c", "{tmp}/file"], "is not a directory"),
        (["--sample-time", "0.002", "--dask", "tcp://127.0.0.1:9"], "--dask runs the Monte Carlo"),
    ],
)
def test_cli_sample_time_and_export_usage_errors(tmp_path, capsys, extra, message):
    (tmp_path / "file").write_text("x")
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL_TOML)
    argv = ["--config", str(cfg), "--controller", "pd", "--quiet"]
    argv += [a.replace("{tmp}", str(tmp_path)) for a in extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert message in err[0]


def test_cli_tunes_at_a_sample_time_and_writes_the_c_the_plot_and_the_animation(tmp_path, capsys):
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL_TOML)
    out, exports = tmp_path / "out", tmp_path / "c"
    argv = ["--config", str(cfg), "--controller", "pd", "--sample-time", "0.002"]
    argv += ["--monte-carlo", "0", "--no-bound", "--quiet", "--out", str(out)]
    argv += ["--export-c", str(exports)]
    assert main(argv) == 0
    report = capsys.readouterr().out
    assert "PD, sampled at 2 ms: every requirement holds" in report
    assert "Sample-time study" in report
    for name in ("response_pd_2ms.png", "step_pd_2ms.gif", "report.md"):
        assert (out / name).stat().st_size > 0
    source = (exports / "controlarm_pd_2ms.c").read_text()
    assert "controlarm_pd_2ms_step" in source
    # the export is the tuned controller: its gains are in the C
    import tomllib

    kp = tomllib.loads((out / "gains.toml").read_text())["pd_2ms"]["kp"][0]
    assert f"{kp:.16e}" in source  # CasADi writes constants as %.16e
    # an existing export is kept without --force
    assert main(argv) == 2
    assert "exists; use --force" in capsys.readouterr().err
