"""A Ctrl-C stops a run and says so; an unconverged solve is not called a tuned result."""

from __future__ import annotations

import io
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from controlarm.tune import _recorder, main, tune
from controlarm.tune._progress import Progress
from controlarm.tune._report import gains_toml

from .test_tune import small

CONFIG = (
    'controller = "pd"\n'
    "[arm]\nmasses = [1.0]\nlengths = [0.5]\ninertias = [0.05]\n"
    "[requirements]\ntau_max = 20.0\n"
    "[bounds]\nkp = [1.0, 500.0]\nkd = [0.1, 50.0]\n"
    "[solver]\nduration = 2.0\ndt = 0.002\nconstraint_dt = 0.02\nsamples = 12\n"
    "starts = 1\nmax_iter = 60\nsettling_iterations = 1\n"
    "[[scenarios]]\namplitude = [1.0]\ninitial = [0.0]\n"
)


@pytest.fixture
def ctrl_c_at_iteration_3(monkeypatch):
    """A KeyboardInterrupt inside IPOPT's iteration callback, as a Ctrl-C delivers it."""
    real = _recorder._Recorder.record
    seen = []

    def record(self, x):
        seen.append(1)
        if len(seen) == 3:
            raise KeyboardInterrupt
        real(self, x)

    monkeypatch.setattr(_recorder._Recorder, "record", record)
    return seen


def test_ctrl_c_inside_ipopt_stops_the_run(ctrl_c_at_iteration_3):
    lines = []
    res = tune(small("pd"), bound=False, monte_carlo=4, progress=lines.append)
    assert res.status == "interrupted"
    assert not res.success
    assert len(ctrl_c_at_iteration_3) == 3  # IPOPT stopped at once, no further solve
    assert len(res.runs) == 1
    assert res.certificate is None  # the run stops: no certificate after a Ctrl-C
    assert any("interrupted" in line for line in lines)
    assert all(np.isfinite(v) for vals in res.gains.values() for v in vals)
    assert "NOT A TUNED RESULT (interrupted)" in gains_toml([res])
    tomllib.loads(gains_toml([res]))  # still readable


def test_cli_exits_130_on_ctrl_c(tmp_path, capsys, ctrl_c_at_iteration_3):
    cfg = tmp_path / "small.toml"
    cfg.write_text(CONFIG)
    assert main(["--config", str(cfg), "--monte-carlo", "0", "--no-bound", "--quiet"]) == 130


def test_an_iteration_limit_is_not_a_tuned_result():
    p = small("pd")
    res = tune(replace(p, solver=replace(p.solver, max_iter=3)), bound=False)
    assert res.status == "Maximum_Iterations_Exceeded"
    assert not res.success
    assert "not a tuned result" in res.message or "requirement not met" in res.message
    assert "every requirement holds" not in res.message


def test_progress_lines_when_not_a_terminal_and_none_when_quiet():
    problems = [small("pd"), small("pid")]
    out = io.StringIO()
    sink = Progress(problems, "auto", out)  # a StringIO is no terminal: plain lines
    sink("  built in 1.0 s")
    sink.finished()
    assert out.getvalue() == "  built in 1.0 s\n"
    quiet = io.StringIO()
    Progress(problems, "quiet", quiet)("  built in 1.0 s")
    assert quiet.getvalue() == ""
    bar = io.StringIO()
    sink = Progress(problems, "bar", bar)
    sink("  built in 1.0 s")
    sink("  global stage: 12 points")
    assert "PD: IPOPT" in bar.getvalue()
    sink.finished()
    sink.finished()
    sink.close()
    assert sink.done == sum(sink.per)


def test_a_real_ctrl_c_stops_the_command_with_exit_130(tmp_path):
    """SIGINT to ``python -m controlarm.tune`` while IPOPT runs: CasADi would turn it
    into a failed solve and the run would go on; it must stop, say so and exit 130."""
    import signal
    import subprocess
    import sys
    import time

    cfg = tmp_path / "long.toml"
    cfg.write_text(
        CONFIG.replace("max_iter = 60", "max_iter = 3000").replace(
            "settling_iterations = 1", "settling_iterations = 12"
        )
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "controlarm.tune", "--config", str(cfg)]
    proc = subprocess.Popen(
        [*cmd, "--monte-carlo", "0", "--no-bound", "--out", str(out)],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    lines = []
    for line in proc.stderr:  # wait until the settling search runs IPOPT
        lines.append(line)
        if line.strip().startswith("start 1/1"):
            break
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    rest = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, "".join(lines) + rest
    assert "interrupted" in rest
    assert "NOT A TUNED RESULT" in (out / "gains.toml").read_text()
