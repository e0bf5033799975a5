"""Tests of controlarm.report: text, Markdown, JSON and CSV rendering."""

from __future__ import annotations

import csv
import doctest
import io
import json
import math

import numpy as np
import pytest

import controlarm.report as report_module
from controlarm.metrics import COMPARE_METRICS, METRIC_NAMES, compare, step_metrics
from controlarm.report import render, row_label, to_csv, to_json, to_markdown, to_text

T = np.linspace(0.0, 5.0, 501)


@pytest.fixture
def metrics():
    """Two links: one settles, one stops at 80 % (rise and settling inf); torques on both."""
    y = np.vstack([1 - np.exp(-3 * T) * np.cos(4 * T), 0.4 * (1 - np.exp(-2 * T))])
    tau = np.vstack([5 * np.exp(-3 * T), np.exp(-2 * T)])
    return step_metrics(y, T, reference=[1.0, 0.5], torques=tau)


@pytest.fixture
def comparison(metrics):
    slow = step_metrics(
        np.vstack([1 - np.exp(-T), 0.5 * (1 - np.exp(-T))]), T, reference=[1.0, 0.5]
    )
    published = {"PID": [{"rise_time": 0.3149, "overshoot": 0.1395}, {"rise_time": 0.3011}]}
    return compare({"PID": metrics, "PD": slow}, published=published)


def _decode(value):
    return float(value) if isinstance(value, str) else value


def _same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_row_labels_carry_units():
    assert row_label("rise_time") == "Rise time (s)"
    assert row_label("overshoot") == "Overshoot (%)"
    assert row_label("steady_state_error") == "Steady-state error (rad)"
    assert row_label("peak_torque") == "Peak torque (N m)"


def test_json_round_trips_step_metrics(metrics):
    doc = json.loads(to_json(metrics))
    assert doc["kind"] == "step_metrics"
    assert doc["units"]["rise_time"] == "s"
    assert len(doc["links"]) == 2
    assert doc["links"][1]["rise_time"] == "inf"
    assert doc["links"][1]["settling_min"] == "nan"
    for link, row in zip(metrics, doc["links"], strict=True):
        assert row["label"] == link.label
        assert row["band"] == "reference"
        assert row["rise_limits"] == [0.1, 0.9]
        for name in (*METRIC_NAMES, "reference", "yinit", "step_time", "final_value"):
            assert _same(_decode(row[name]), getattr(link, name)), name


def test_json_round_trips_comparison(comparison):
    text = to_json(comparison, indent=None)
    assert "NaN" not in text
    assert "Infinity" not in text
    doc = json.loads(text)
    assert doc["kind"] == "comparison"
    assert doc["columns"] == list(comparison.columns)
    assert doc["metrics"] == list(COMPARE_METRICS)
    assert doc["units"]["overshoot"] == "%"
    for i, link in enumerate(comparison.links):
        for metric, row in comparison.table(i).items():
            for column, value in row.items():
                assert _same(_decode(doc["tables"][link][metric][column]), value)
    assert doc["tables"]["Link 2"]["settling_time"]["PID"] == "inf"
    assert doc["tables"]["Link 1"]["rise_time"]["PID (published)"] == 0.3149


def test_markdown_has_a_table_per_link_and_a_row_per_metric(comparison):
    md = to_markdown(comparison)
    sections = md.split("### ")[1:]
    assert [s.splitlines()[0] for s in sections] == ["Link 1", "Link 2"]
    for section in sections:
        rows = [line for line in section.splitlines() if line.startswith("|")]
        header, align, body = rows[0], rows[1], rows[2:]
        assert header == "| Metric | PID | PID (published) | PD |"
        assert align == "|---|---:|---:|---:|"
        assert len(body) == len(comparison.metrics)
        assert [r.split(" | ")[0].lstrip("| ") for r in body] == [
            row_label(m) for m in comparison.metrics
        ]
        assert all(r.count("|") == 5 for r in body)
    assert "| Rise time (s) | inf | 0.3011 |" in md  # Link 2, PID never reaches 90 %
    assert "n/a" in md  # unpublished values


def test_markdown_of_step_metrics(metrics):
    md = to_markdown(metrics)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert rows[0] == "| Metric | Link 1 | Link 2 |"
    assert len(rows) == 1 + len(METRIC_NAMES) + 4
    assert "| Peak torque (N m) | 5 | 1 |" in md
    assert "band +-2 % of the step around the reference" in md


def test_text_columns_are_aligned(comparison, metrics):
    for text in (to_text(comparison), to_text(metrics)):
        blocks = [b for b in text.strip().split("\n\n") if not b.startswith("(")]
        assert blocks
        for block in blocks:
            lines = [ln for ln in block.splitlines() if "  " in ln]
            assert len(lines) > 2
            assert len({len(ln) for ln in lines}) == 1, block
    text = to_text(comparison)
    assert text.splitlines()[0] == "Link 1"
    assert "Overshoot (%)" in text
    assert "Link 2" in text.splitlines()


def test_csv_reads_back(comparison, metrics):
    rows = list(csv.reader(io.StringIO(to_csv(comparison))))
    assert rows[0] == ["link", "metric", "unit", *comparison.columns]
    assert len(rows) == 1 + len(comparison.links) * len(comparison.metrics)
    for row in rows[1:]:
        i = comparison.links.index(row[0])
        for column, cell in zip(comparison.columns, row[3:], strict=True):
            assert _same(float(cell), comparison.value(i, row[1], column))
    rows = list(csv.reader(io.StringIO(to_csv(metrics))))
    assert rows[0] == ["metric", "unit", "Link 1", "Link 2"]
    by_name = {r[0]: r for r in rows[1:]}
    assert float(by_name["rise_time"][3]) == math.inf
    assert by_name["overshoot"][1] == "%"


def test_render_dispatch_and_errors(metrics):
    assert render(metrics, format="markdown") == to_markdown(metrics)
    assert render(metrics, format="json") == to_json(metrics)
    assert render(metrics, format="csv") == to_csv(metrics)
    assert render(metrics) == to_text(metrics)
    assert to_text(metrics[0]) == to_text(metrics[:1])
    with pytest.raises(ValueError, match="did you mean 'json'"):
        render(metrics, format="jsn")  # type: ignore[arg-type]
    with pytest.raises(
        TypeError, match="expected a StepMetrics, LinkMetrics or Comparison, got dict"
    ):
        to_text({})  # type: ignore[arg-type]


def test_docstring_examples():
    result = doctest.testmod(report_module)
    assert result.attempted > 0
    assert result.failed == 0


def test_the_requirement_tables_write_a_lower_limits_relation_once():
    from types import SimpleNamespace

    from controlarm.tune._report import _check_table
    from controlarm.tune._result import RequirementCheck

    checks = [
        RequirementCheck("joint limit clearance (rad)", 1, "step", 5.783, 0.0, True, False, True),
        RequirementCheck("overshoot (%)", 2, "step", 1.5, 2.0, True, False, False),
    ]
    res = SimpleNamespace(checks=checks)
    text = _check_table(res, md=False)
    assert ">= 0 " in text[1], text[1]
    assert text[1].count(">=") == 1, text[1]  # the relation, not also the limit's
    assert "<= 2 " in text[2], text[2]
    assert ">=" not in text[2], text[2]
    md = _check_table(res, md=True)
    assert "| 5.783 | >= 0 |" in md[3]  # markdown has no relation column: the limit's
    assert "| 1.5 | 2 |" in md[4]
