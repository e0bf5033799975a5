"""Tests of controlarm.plotting: figures, axes, line labels, PNG output."""

from __future__ import annotations

import doctest
import subprocess
import sys

import control as ct
import numpy as np
import pytest
from matplotlib.figure import Figure

import controlarm.plotting as plotting_module
from controlarm.metrics import StepEnvelope, step_metrics
from controlarm.plotting import plot_responses, plot_step_metrics, plot_torques


def pd_loop(kp, kd):
    """Decoupled double integrators under PD, labelled like a controlarm closed loop."""
    n = len(kp)
    blocks = []
    for i in range(n):
        A = [[0.0, 1.0], [-kp[i], -kd[i]]]
        B = [[0.0], [kp[i]]]
        C = [[1.0, 0.0], [0.0, 1.0], [-kp[i], -kd[i]]]
        D = [[0.0], [0.0], [kp[i]]]
        blocks.append(ct.ss(A, B, C, D))
    sys_ = ct.append(*blocks)
    # append orders outputs per block (q, qd, tau for link 0, then link 1, ...).
    outputs = [f"{s}[{i}]" for i in range(n) for s in ("q", "qd", "tau")]
    return ct.ss(sys_, inputs=[f"q_ref[{i}]" for i in range(n)], outputs=outputs)


@pytest.fixture(scope="module")
def results():
    t = np.linspace(0.0, 4.0, 801)
    ref = np.array([[1.0], [0.5], [-0.5]]) * (t >= 0.5)
    return {
        "PD": ct.forced_response(pd_loop([36.0, 25.0, 16.0], [5.0, 4.0, 3.0]), t, ref),
        "PID": ct.forced_response(pd_loop([16.0, 16.0, 16.0], [8.0, 8.0, 8.0]), t, ref),
    }


def _labels(ax):
    return [line.get_label() for line in ax.get_lines()]


def test_responses_one_figure_with_a_row_per_link(results, tmp_path):
    env = StepEnvelope(overshoot=10.0, undershoot=5.0, rise_time=0.5, settling_time=1.5)
    fig = plot_responses(results, envelopes=env)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3
    assert [ax.get_title() for ax in fig.axes] == ["Link 1", "Link 2", "Link 3"]
    for ax in fig.axes:
        labels = _labels(ax)
        assert labels[:3] == ["PD", "PID", "Reference"]
        for bound in ("Overshoot bound", "Undershoot bound", "Rise bound", "Settling band"):
            assert bound in labels
        legend = [text.get_text() for text in ax.get_legend().get_texts()]
        assert legend.count("Settling band") == 1
    # The overshoot bound of link 3 (negative step from 0 to -0.5) lies at -0.55.
    over = next(ln for ln in fig.axes[2].get_lines() if ln.get_label() == "Overshoot bound")
    assert np.allclose(over.get_ydata(), -0.55)
    assert np.allclose(over.get_xdata(), [0.5, 2.0])
    path = tmp_path / "responses.png"
    fig.savefig(path)
    assert path.stat().st_size > 1000


def test_responses_one_figure_per_link(results, tmp_path):
    figs = plot_responses(results, layout="figures", links=[0, 2], reference=False)
    assert isinstance(figs, list)
    assert len(figs) == 2
    assert [f.axes[0].get_title() for f in figs] == ["Link 1", "Link 3"]
    assert _labels(figs[0].axes[0]) == ["PD", "PID"]
    assert figs[1].axes[0].get_xlabel() == "Time (s)"
    for k, fig in enumerate(figs):
        fig.savefig(tmp_path / f"link{k}.png")
    assert len(list(tmp_path.glob("link*.png"))) == 2


def test_per_link_envelopes(results):
    envs = [StepEnvelope(overshoot=5.0), None, None]
    fig = plot_responses(results, envelopes=envs)
    assert "Overshoot bound" in _labels(fig.axes[0])
    assert "Overshoot bound" not in _labels(fig.axes[1])
    with pytest.raises(ValueError, match=r"one per link \(3\), got 2"):
        plot_responses(results, envelopes=envs[:2])


def test_torques(results, tmp_path):
    fig = plot_torques(results, tau_max=40.0)
    assert len(fig.axes) == 3
    assert [ax.get_title() for ax in fig.axes] == ["Link 1", "Link 2", "Link 3"]
    assert _labels(fig.axes[0]) == ["PD", "PID", "Torque limit", "_nolegend_"]
    assert fig.axes[0].get_ylabel() == "tau[0] (N m)"
    fig.savefig(tmp_path / "torques.png")
    figs = plot_torques(results, layout="figures", tau_max=[40.0, 30.0, 20.0])
    assert len(figs) == 3
    with pytest.raises(ValueError, match="tau_max must have 3 entries"):
        plot_torques(results, tau_max=[1.0, 2.0])


def test_step_metrics_marks(results, tmp_path):
    resp = results["PD"]
    fig = plot_step_metrics(resp, metrics=step_metrics(resp))
    assert len(fig.axes) == 3
    labels = _labels(fig.axes[0])
    for name in ("Response", "Target", "Settling band", "Rise", "Peak", "Settling time"):
        assert name in labels
    rise = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "Rise")
    m = step_metrics(resp)[0]
    assert np.allclose(rise.get_xdata()[0], 0.5 + m.rise_start_time)
    assert np.allclose(rise.get_ydata(), [0.1, 0.9])
    fig.savefig(tmp_path / "marks.png")

    # Array data, one link, metrics computed on the fly need a reference: pass them.
    t = np.linspace(0.0, 3.0, 301)
    y = 1 - np.exp(-2 * t)
    one = step_metrics(y, t, reference=1.0)
    fig = plot_step_metrics(y, metrics=one, timepts=t)
    assert [ax.get_title() for ax in fig.axes] == ["Link 1"]
    fig = plot_step_metrics(y, metrics=one[0], timepts=t)
    assert len(fig.axes) == 1
    # A response that never rises has no rise marks and no settling time line.
    flat = step_metrics(0.5 * y, t, reference=1.0)
    labels = _labels(plot_step_metrics(0.5 * y, metrics=flat, timepts=t).axes[0])
    assert "Rise" not in labels
    assert "Settling time" not in labels


def test_errors(results):
    with pytest.raises(ValueError, match="layout must be 'rows' or 'figures', got 'grid'"):
        plot_responses(results, layout="grid")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"0-based link indices in \[0, 2\], got 3"):
        plot_responses(results, links=[3])
    with pytest.raises(TypeError, match="non-empty mapping"):
        plot_responses(results["PD"])
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="timepts is required"):
        plot_step_metrics(t, metrics=step_metrics(t, t, reference=1.0))


def test_pyplot_option(results):
    import matplotlib.pyplot as plt

    fig = plot_responses(results, links=[0], pyplot=True)
    try:
        assert plt.fignum_exists(fig.number)
    finally:
        plt.close(fig)


def test_matplotlib_is_imported_lazily():
    # python-control imports parts of matplotlib itself; ours must add none.
    code = (
        "import sys, control\n"
        "before = {m for m in sys.modules if m.startswith('matplotlib')}\n"
        "import controlarm.metrics, controlarm.report, controlarm.plotting\n"
        "print(sorted({m for m in sys.modules if m.startswith('matplotlib')} - before))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_docstring_examples():
    result = doctest.testmod(plotting_module)
    assert result.attempted > 0
    assert result.failed == 0
