"""Render step metrics and comparisons as text, Markdown, JSON and CSV.

Rendering only: the numbers come from :mod:`controlarm.metrics`.  Row labels
carry units (``"Rise time (s)"``, ``"Overshoot (%)"``); angles are in rad
and torques in N m, as everywhere in controlarm.

Non-finite numbers: text and Markdown print ``inf`` (an event that never
happens within the record, e.g. a response that never settles) and ``n/a``
(NaN: undefined or not available, e.g. no torque signal, or a value the
paper did not publish).  JSON encodes them as the strings ``"inf"``,
``"-inf"`` and ``"nan"`` (``float()`` of which gives the number back); CSV
writes ``inf``, ``-inf`` and ``nan``, which ``float()`` reads too.

Examples
--------
>>> import numpy as np, json
>>> from controlarm.metrics import compare, step_metrics
>>> from controlarm.report import to_json, to_markdown
>>> t = np.linspace(0, 5, 501)
>>> c = compare({"PD": step_metrics(1 - np.exp(-2 * t), t, reference=1.0)})
>>> print(to_markdown(c).splitlines()[2])
| Metric | PD |
>>> round(json.loads(to_json(c))["tables"]["Link 1"]["rise_time"]["PD"], 3)
1.099
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from controlarm._validation import did_you_mean
from controlarm.metrics import (
    METRIC_NAMES,
    Comparison,
    LinkMetrics,
    StepMetrics,
    metric_label,
    metric_unit,
)

__all__ = ["jsonable", "render", "row_label", "to_csv", "to_json", "to_markdown", "to_text"]

Format = Literal["text", "markdown", "json", "csv"]
_INPUT_ROWS = ("reference", "yinit", "final_value", "step_time")


def row_label(name: str) -> str:
    """Return the row label of a metric with its unit, e.g. ``"Rise time (s)"``."""
    return f"{metric_label(name)} ({metric_unit(name)})"


def _fmt(value: float, precision: int) -> str:
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{precision}g}"


def jsonable(value: Any) -> Any:
    """A value JSON can hold: non-finite floats as ``"inf"``, ``"-inf"``, ``"nan"``.

    Recurses into mappings, lists and tuples; numpy arrays and scalars become
    Python lists and numbers. ``float()`` of the strings gives the numbers back.

    Parameters
    ----------
    value : Any

    Returns
    -------
    Any
    """
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return value
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    return value


def _as_metrics(obj: Any) -> StepMetrics | Comparison:
    if isinstance(obj, LinkMetrics):
        return StepMetrics((obj,))
    if isinstance(obj, (StepMetrics, Comparison)):
        return obj
    raise TypeError(f"expected a StepMetrics, LinkMetrics or Comparison, got {type(obj).__name__}")


def _step_tables(m: StepMetrics) -> tuple[list[str], list[str], list[list[float]]]:
    """Rows (names), column labels and values of a StepMetrics table."""
    rows = [*METRIC_NAMES, *_INPUT_ROWS]
    cols = list(m.labels)
    values = [[float(getattr(link, r)) for link in m] for r in rows]
    return rows, cols, values


def _band_note(m: StepMetrics) -> str:
    notes = []
    for link in m:
        lo, hi = link.rise_limits
        note = (
            f"rise {100 * lo:g}-{100 * hi:g} %, settling band +-{100 * link.settling_threshold:g}"
            f" % of the step around the {link.band} value; times from the step"
        )
        if note not in notes:
            notes.append(note)
    return "; ".join(notes)


def _comparison_tables(c: Comparison) -> list[tuple[str, list[str], list[list[float]]]]:
    return [
        (link, list(c.metrics), [list(row) for row in c.values[i]])
        for i, link in enumerate(c.links)
    ]


def _aligned(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(r[k]) for r in [header, *body]) for k in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        first = cells[0].ljust(widths[0])
        rest = [c.rjust(w) for c, w in zip(cells[1:], widths[1:], strict=True)]
        return "  ".join([first, *rest]).rstrip()

    return [line(header), "  ".join("-" * w for w in widths), *(line(r) for r in body)]


def _body(rows, values, precision: int) -> list[list[str]]:
    """Table rows: the metric's label, then its formatted values."""
    return [
        [row_label(r), *(_fmt(v, precision) for v in vals)]
        for r, vals in zip(rows, values, strict=True)
    ]


def to_text(obj: StepMetrics | LinkMetrics | Comparison, *, precision: int = 4) -> str:
    """Render as plain text with aligned columns.

    Parameters
    ----------
    obj : StepMetrics, LinkMetrics or Comparison
        A StepMetrics gives one table (a column per link); a Comparison one
        table per link (a column per controller).
    precision : int
        Significant digits.

    Returns
    -------
    str
    """
    obj = _as_metrics(obj)
    out: list[str] = []
    if isinstance(obj, StepMetrics):
        rows, cols, values = _step_tables(obj)
        body = _body(rows, values, precision)
        out += _aligned(["Metric", *cols], body)
        out += ["", f"({_band_note(obj)})"]
    else:
        for k, (link, rows, values) in enumerate(_comparison_tables(obj)):
            if k:
                out.append("")
            body = _body(rows, values, precision)
            out += [link, *_aligned(["Metric", *obj.columns], body)]
    return "\n".join(out) + "\n"


def _md_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(cells) + " |"

    return [line(header), "|---|" + "---:|" * (len(header) - 1), *(line(r) for r in body)]


def to_markdown(obj: StepMetrics | LinkMetrics | Comparison, *, precision: int = 4) -> str:
    """Render as Markdown: a table per link (Comparison) or one table (StepMetrics).

    Each table has a header row, an alignment row and one row per metric;
    a Comparison's tables follow ``### Link 1`` headings.

    Parameters
    ----------
    obj : StepMetrics, LinkMetrics or Comparison
    precision : int
        Significant digits.

    Returns
    -------
    str
    """
    obj = _as_metrics(obj)
    out: list[str] = []
    if isinstance(obj, StepMetrics):
        rows, cols, values = _step_tables(obj)
        body = _body(rows, values, precision)
        out += ["### Step metrics", "", *_md_table(["Metric", *cols], body), ""]
        out += [f"Conventions: {_band_note(obj)}."]
    else:
        for k, (link, rows, values) in enumerate(_comparison_tables(obj)):
            if k:
                out.append("")
            body = _body(rows, values, precision)
            out += [f"### {link}", "", *_md_table(["Metric", *obj.columns], body)]
    return "\n".join(out) + "\n"


def to_json(obj: StepMetrics | LinkMetrics | Comparison, *, indent: int | None = 2) -> str:
    """Render as JSON that ``json.loads`` turns back into the numbers.

    A StepMetrics gives ``{"kind": "step_metrics", "units": {...}, "links":
    [{field: value, ...}, ...]}`` with every :class:`LinkMetrics` field; a
    Comparison gives ``{"kind": "comparison", "links": [...], "metrics":
    [...], "columns": [...], "controllers": [...], "sources": [...],
    "units": {...}, "tables": {link: {metric: {column: value}}}}``.
    ``inf``, ``-inf`` and NaN are the strings ``"inf"``, ``"-inf"`` and
    ``"nan"``.

    Parameters
    ----------
    obj : StepMetrics, LinkMetrics or Comparison
    indent : int or None
        Passed to :func:`json.dumps`.

    Returns
    -------
    str
    """
    obj = _as_metrics(obj)
    if isinstance(obj, StepMetrics):
        links = []
        for link in obj:
            d = link.as_dict()
            links.append({k: jsonable(v) if isinstance(v, float) else v for k, v in d.items()})
        doc: dict[str, Any] = {
            "kind": "step_metrics",
            "units": {name: metric_unit(name) for name in (*METRIC_NAMES, *_INPUT_ROWS)},
            "links": links,
        }
    else:
        doc = {
            "kind": "comparison",
            "links": list(obj.links),
            "metrics": list(obj.metrics),
            "columns": list(obj.columns),
            "controllers": list(obj.controllers),
            "sources": list(obj.sources),
            "units": {m: metric_unit(m) for m in obj.metrics},
            "tables": {
                link: {
                    m: {col: jsonable(v) for col, v in row.items()}
                    for m, row in obj.table(i).items()
                }
                for i, link in enumerate(obj.links)
            },
        }
    return json.dumps(doc, indent=indent, allow_nan=False)


def to_csv(obj: StepMetrics | LinkMetrics | Comparison) -> str:
    """Render as CSV, one line per (link, metric) or per metric.

    A Comparison gives columns ``link, metric, unit, <column>...``; a
    StepMetrics gives ``metric, unit, Link 1, ...``.  Numbers are written
    with full precision (``repr``); non-finite ones as ``inf``/``nan``.

    Parameters
    ----------
    obj : StepMetrics, LinkMetrics or Comparison

    Returns
    -------
    str
    """
    obj = _as_metrics(obj)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if isinstance(obj, StepMetrics):
        rows, cols, values = _step_tables(obj)
        writer.writerow(["metric", "unit", *cols])
        for r, vals in zip(rows, values, strict=True):
            writer.writerow([r, metric_unit(r), *(repr(v) for v in vals)])
    else:
        writer.writerow(["link", "metric", "unit", *obj.columns])
        for link, rows, values in _comparison_tables(obj):
            for r, vals in zip(rows, values, strict=True):
                writer.writerow([link, r, metric_unit(r), *(repr(v) for v in vals)])
    return buf.getvalue()


def render(
    obj: StepMetrics | LinkMetrics | Comparison,
    *,
    format: Format = "text",
    precision: int = 4,
) -> str:
    """Render in one of ``"text"``, ``"markdown"``, ``"json"``, ``"csv"``.

    ``precision`` applies to text and Markdown; JSON and CSV keep every digit.
    """
    if format == "text":
        return to_text(obj, precision=precision)
    if format == "markdown":
        return to_markdown(obj, precision=precision)
    if format == "json":
        return to_json(obj)
    if format == "csv":
        return to_csv(obj)
    formats = ("text", "markdown", "json", "csv")
    raise ValueError(
        f"format must be one of {', '.join(formats)}, got {format!r}"
        f"{did_you_mean(str(format), formats)}"
    )
