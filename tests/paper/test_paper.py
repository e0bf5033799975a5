"""Tests of controlarm.paper: the published constants, the reproduction and its CLI."""

from __future__ import annotations

import dataclasses
import doctest
import json
import subprocess
import sys

import numpy as np
import pytest

import controlarm
import controlarm.paper as paper_module
from controlarm.paper import (
    FILES,
    PUBLISHED_TABLES,
    TABLE_4,
    TABLE_5,
    TABLE_6,
    main,
    published_values,
    reproduce,
    to_markdown,
    to_text,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FAST = ["--dt", "0.005", "--duration", "3"]


def _outputs():
    """What the command writes here: FILES, and step.mp4 where ffmpeg exists."""
    from controlarm.paper._render import _outputs

    return _outputs()


@pytest.fixture(scope="module")
def rep():
    """The reproduction over the paper's 5 s, on a coarse output grid."""
    return reproduce(duration=5.0, dt=0.005)


@pytest.fixture(scope="module")
def written(rep, tmp_path_factory):
    """The files of ``rep`` as write_results writes them, once for the module's tests."""
    from controlarm.paper import write_results

    out = tmp_path_factory.mktemp("written") / "results"
    write_results(rep, out)
    return out


def _link(resp, signal):
    return resp.outputs[list(resp.output_labels).index(signal)]


def _final(resp, name, n=3):
    return np.array([_link(resp, f"{name}[{i}]")[-1] for i in range(n)])


# -- the published constants -------------------------------------------------


@pytest.mark.parametrize(
    ("table", "controller", "metric", "value"),
    [
        (TABLE_4, "PID", "rise_time", 0.3149),
        (TABLE_4, "PD", "settling_time", 1.0213),
        (TABLE_4, "PD", "undershoot", 16.1508),
        (TABLE_4, "FLC", "overshoot", 2.2594e-04),
        (TABLE_4, "PID", "steady_state_error", -0.002),
        (TABLE_5, "PID", "undershoot", 0.0028),
        (TABLE_5, "PD", "settling_time", 1.3642),  # the text says 0.3642
        (TABLE_5, "FLC", "overshoot", 7.2402e-04),
        (TABLE_5, "PD", "rise_time", 0.1215),
        (TABLE_6, "PD", "overshoot", 4.7933),
        (TABLE_6, "FLC", "settling_time", 1.4413),
        (TABLE_6, "FLC", "steady_state_error", -0.003),
        (TABLE_6, "PID", "rise_time", 0.3583),
    ],
)
def test_published_values_are_the_papers(table, controller, metric, value):
    assert table.value(controller, metric) == value


def test_published_tables_are_frozen_and_in_compare_shape():
    assert [(t.number, t.link) for t in PUBLISHED_TABLES] == [(4, 1), (5, 2), (6, 3)]
    with pytest.raises(dataclasses.FrozenInstanceError):
        TABLE_4.number = 7
    pub = published_values()
    assert list(pub) == ["PID", "PD", "FLC"]
    for per_link in pub.values():
        assert len(per_link) == 3
        for row in per_link:
            assert list(row) == list(controlarm.metrics.COMPARE_METRICS)
    assert pub["FLC"][1]["rise_time"] == 1.1373
    assert "0.3642" in TABLE_5.notes[0]
    with pytest.raises(KeyError, match="no metric"):
        TABLE_4.value("PD", "peak_time")


# -- the reproduction --------------------------------------------------------


def test_reproduction_holds_responses_comparison_and_labels(rep):
    assert list(rep.responses) == ["PID", "PD", "FLC"]
    for resp in rep.responses.values():
        assert resp.input_labels == ["q_ref[0]", "q_ref[1]", "q_ref[2]"]
        assert resp.output_labels[-3:] == ["tau[0]", "tau[1]", "tau[2]"]
        assert resp.time[-1] == pytest.approx(5.0)
        np.testing.assert_allclose(resp.inputs, 1.0)  # unit steps from t = 0
        np.testing.assert_allclose(resp.outputs[:6, 0], 0.0)  # from rest at q = 0
    c = rep.comparison
    assert c.columns == (
        "PID",
        "PID (published)",
        "PD",
        "PD (published)",
        "FLC",
        "FLC (published)",
    )
    assert c.value("Link 2", "overshoot", "PD (published)") == 6.5930
    with pytest.raises(dataclasses.FrozenInstanceError):
        rep.dt = 1.0
    text = " ".join(rep.assumptions_text().split()).lower()
    for phrase in (
        "q_ref = 1 rad",
        "on the measurement",
        "integral of the error",
        "ku =",
        "torque limit: the paper states none",
        "clipped",
    ):
        assert phrase in text, phrase


def test_audit_says_the_printed_model_fails_and_ours_passes(rep):
    assert not rep.audit_paper.ok
    assert rep.audit_paper.model == "paper"
    assert rep.audit_paper.min_eigenvalue_at_zero < 0
    assert any("indefinite at q = 0" in r for r in rep.audit_paper.reasons)
    assert rep.audit_lagrange.ok
    assert rep.audit_lagrange.reasons == ()
    assert all(rep.printed_model_runs.values())  # no closed loop on it integrates
    text = to_text(rep)
    assert "paper model: FAIL" in text
    assert "lagrange model: PASS" in text
    assert "is not a valid mechanical model; ours passes" in text


def test_pd_steady_state_error_is_gravity_over_kp(rep):
    """kp e = g(q) at rest: solve it from the gravity vector alone, compare with the run."""
    arm = controlarm.planar_arm()
    kp = np.array(controlarm.PAPER_GAINS["pd"]["kp"])
    e = np.zeros(3)
    for _ in range(100):  # e = g(q_ref - e) / kp is a contraction for these gains
        e = arm.gravity(1.0 - e) / kp
    resp = rep.responses["PD"]
    np.testing.assert_allclose(_final(resp, "qd"), 0.0, atol=1e-4)
    got = [link.steady_state_error for link in rep.metrics["PD"]]
    np.testing.assert_allclose(got, e, atol=1e-4)
    assert np.all(np.abs(got) > 0.02)  # outside the 2 % band: never settles
    assert all(np.isinf(link.settling_time) for link in rep.metrics["PD"])


def test_pid_still_has_several_percent_error_after_5_s(rep):
    arm = controlarm.planar_arm()
    kp = np.array(controlarm.PAPER_GAINS["pid"]["kp"])
    e = np.array([link.steady_state_error for link in rep.metrics["PID"]])
    assert -0.1 < e[0] < -0.01  # gravity holds link 1 above the reference by a few percent
    resp = rep.responses["PID"]
    q = _final(resp, "q")
    # quasi-static at 5 s: the torque balances gravity, and the integral (ki = 1) has
    # removed little of the gravity offset g(q)/kp
    np.testing.assert_allclose(_final(resp, "tau"), arm.gravity(q), atol=0.1)
    assert np.all(np.abs(e) > 0.8 * np.abs(arm.gravity(q) / kp))


def test_pd_overshoot_is_in_the_measured_range(rep):
    overshoot = [link.overshoot for link in rep.metrics["PD"]]
    # links 1 and 3; link 2 measures 14.2 % (see the report of this module)
    assert 15.0 <= overshoot[0] <= 20.0
    assert 15.0 <= overshoot[2] <= 20.0


def test_flc_is_rate_limited_by_gravity_and_kd(rep):
    """Error input saturated: ku (1 - kd qd) / 2 = g(q), so qd = (1 - 2 g(q)/ku) / kd."""
    arm = controlarm.planar_arm()
    kd = np.array(controlarm.PAPER_GAINS["fuzzy_pd"]["kd"])
    ku = np.array(rep.gains["FLC"]["ku"])
    resp = rep.responses["FLC"]
    k = int(np.searchsorted(resp.time, 1.0))
    q = np.array([_link(resp, f"q[{i}]")[k] for i in range(3)])
    qd = np.array([_link(resp, f"qd[{i}]")[k] for i in range(3)])
    np.testing.assert_allclose(qd, (1 - 2 * arm.gravity(q) / ku) / kd, rtol=0.01)
    assert all(np.isinf(link.rise_time) for link in rep.metrics["FLC"])


def test_reproduce_rejects_bad_grids():
    with pytest.raises(ValueError, match="duration must be a positive"):
        reproduce(duration=-1.0)
    with pytest.raises(ValueError, match="dt must be in"):
        reproduce(duration=1.0, dt=2.0)


def test_markdown_has_a_table_per_link_with_published_columns(rep):
    md = to_markdown(rep)
    for number, link in ((4, 1), (5, 2), (6, 3)):
        assert f"### Table {number}: Link {link} Comparison" in md
    headers = [line for line in md.splitlines() if line.startswith("| Metric |")]
    assert len(headers) == 3
    assert all("PD (published)" in h for h in headers)


# -- the command line ---------------------------------------------------------


def _snapshot(out):
    return {
        name: ((out / name).read_bytes(), (out / name).stat().st_mtime_ns) for name in _outputs()
    }


def test_cli_writes_every_file_and_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["--out", str(out), *FAST]) == 0
    printed = capsys.readouterr().out
    assert "Table 4: Link 1" in printed
    assert "PID (published)" in printed
    assert "paper model: FAIL" in printed

    assert sorted(p.name for p in out.iterdir()) == sorted(_outputs())
    assert "step.gif" in FILES
    for name in _outputs():
        data = (out / name).read_bytes()
        assert data, name
        if name.endswith(".png"):
            assert data.startswith(PNG_SIGNATURE), name
        if name.endswith(".gif"):
            assert data.startswith(b"GIF89a"), name
    md = (out / "report.md").read_text()
    headers = [line for line in md.splitlines() if line.startswith("| Metric |")]
    assert len(headers) == 3
    assert all("(published)" in h for h in headers)
    doc = json.loads((out / "report.json").read_text())
    tables = doc["comparison"]["tables"]
    assert list(tables) == ["Link 1", "Link 2", "Link 3"]
    assert tables["Link 1"]["rise_time"]["PID (published)"] == 0.3149
    assert isinstance(tables["Link 1"]["overshoot"]["PD"], float)
    assert doc["settings"]["dt"] == 0.005
    assert doc["settings"]["duration"] == 3.0
    assert doc["audit"]["paper"]["ok"] is False
    assert doc["audit"]["lagrange"]["ok"] is True
    assert doc["published"][1]["values"]["PD"]["settling_time"] == 1.3642

    before = _snapshot(out)
    assert main(["--out", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "open_loop.png exists" in err
    assert "--force" in err
    assert _snapshot(out) == before

    # --force overwrites the set (a shorter run: its settings are in the new report)
    assert main(["--out", str(out), "--dt", "0.01", "--duration", "1", "--force"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == sorted(_outputs())  # no temp files left
    assert json.loads((out / "report.json").read_text())["settings"]["duration"] == 1.0


@pytest.mark.parametrize(
    "argv",
    [
        ["--duration", "-1"],
        ["--duration", "nan"],
        ["--dt", "0"],
        ["--dt", "abc"],
        ["--dt", "2", "--duration", "1"],
        ["--bogus"],
    ],
)
def test_cli_bad_usage_is_one_line_and_exit_2(argv, tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["--out", str(out), *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("python -m controlarm.paper: error: ")
    assert captured.err.count("\n") == 1
    assert "Traceback" not in captured.err
    assert not out.exists()


def test_cli_out_that_is_a_file_is_bad_usage(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["--out", str(target), *FAST]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_python_dash_m_runs_main(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "controlarm.paper", "--out", str(tmp_path), "--dt", "-1"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "python -m controlarm.paper: error: dt must be in (0, duration] = (0, 5] s, got -1"
    ]


def test_docstring_examples():
    result = doctest.testmod(paper_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0


def test_force_writes_the_set_or_nothing(tmp_path, rep, written, monkeypatch):
    import errno
    import shutil

    from controlarm.paper import _render, write_results

    out = tmp_path / "results"
    shutil.copytree(written, out)  # a previous run's files (write_results(rep, out))
    (out / "notes.txt").write_text("not an output")
    before = _snapshot(out)
    real = _render.write_atomic
    calls = []

    def disk_full_at_the_third(path, data, **kw):
        calls.append(path.name)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data, **kw)

    monkeypatch.setattr(_render, "write_atomic", disk_full_at_the_third)
    with pytest.raises(OSError, match="No space left"):
        write_results(rep, out, force=True)
    # the previous run's files untouched (not two new figures beside old reports), no staging
    assert _snapshot(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted([*_outputs(), "notes.txt"])
    monkeypatch.setattr(_render, "write_atomic", real)
    written = write_results(rep, out, force=True)
    assert [p.name for p in written] == list(_outputs())
    assert all((out / n).stat().st_mtime_ns >= before[n][1] for n in _outputs())
    assert (out / "notes.txt").read_text() == "not an output"


# -- the animation of the step --------------------------------------------------------


def test_the_animation_shows_the_pid_step_with_its_reference(rep, written):
    import matplotlib.pyplot as plt
    from PIL import Image

    from controlarm.animation import _scene, arm_points

    with Image.open(written / "step.gif") as im:  # as write_results writes it
        assert im.n_frames == 51  # the 5 s step at 10 frames per second, both ends
        assert im.size == (360, 360)
    # what it draws: the PID's response, and the reference pose from its q_ref inputs
    arm, resp = controlarm.planar_arm(), rep.responses["PID"]
    scene = _scene(resp, arm, reference=None, fps=10, speed=1.0, title=None)
    arm_line, ref_line = scene.update(50)
    np.testing.assert_allclose(
        np.column_stack(arm_line.get_data()), arm_points(arm, _final(resp, "q")), atol=1e-12
    )
    np.testing.assert_allclose(np.column_stack(ref_line.get_data()), arm_points(arm, [1, 1, 1]))
    assert "t = 5.00 s" in scene.ax.get_title()
    plt.close(scene.fig)


def test_an_existing_animation_blocks_the_run_without_force(tmp_path, capsys):
    out = tmp_path / "results"
    out.mkdir()
    (out / "step.gif").write_bytes(b"previous")
    assert main(["--out", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert "step.gif exists; pass --force" in err
    assert sorted(p.name for p in out.iterdir()) == ["step.gif"]  # nothing written
    assert (out / "step.gif").read_bytes() == b"previous"


def test_the_report_links_the_animation(rep):
    md = to_markdown(rep)
    assert "![step.gif](step.gif)" in md
    doc = json.loads(paper_module.to_json(rep))
    assert "step.gif" in doc["files"]
    assert doc["optional_files"] == {"step.mp4": paper_module.OPTIONAL_FILES["step.mp4"]}
