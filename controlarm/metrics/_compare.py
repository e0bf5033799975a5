"""Per-link comparison tables of controllers, computed and published side by side."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import did_you_mean
from ._options import Band
from ._step import step_metrics
from ._types import METRIC_NAMES, LinkMetrics, StepMetrics, _check_metric_name, _nan_key

if TYPE_CHECKING:
    import control as ct

#: Default rows of :func:`compare`, those of the paper's Tables 4-6.
COMPARE_METRICS: tuple[str, ...] = (
    "rise_time",
    "settling_time",
    "overshoot",
    "undershoot",
    "steady_state_error",
)


@dataclass(frozen=True, eq=False)
class Comparison:
    """Per-link comparison of controllers, as the paper's Tables 4-6.

    One table per link; rows are metrics, columns are controllers (our
    computed values, then the published ones beside them).  Missing values
    (a metric the paper did not publish) are NaN.

    Attributes
    ----------
    links : tuple of str
        ``("Link 1", ...)``.
    metrics : tuple of str
        :class:`LinkMetrics` field names, one per row.
    columns : tuple of str
        Column labels: ``"PID"`` for computed, ``"PID (published)"`` for
        published values.
    controllers : tuple of str
        Controller name of each column.
    sources : tuple of str
        ``"computed"`` or ``"published"`` for each column.
    values : tuple
        ``values[link][metric][column]`` as floats.
    results : tuple of (str, StepMetrics)
        The computed metrics each computed column comes from.
    """

    links: tuple[str, ...]
    metrics: tuple[str, ...]
    columns: tuple[str, ...]
    controllers: tuple[str, ...]
    sources: tuple[str, ...]
    values: tuple[tuple[tuple[float, ...], ...], ...]
    results: tuple[tuple[str, StepMetrics], ...] = ()

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Comparison):
            return NotImplemented
        return _nan_key(self) == _nan_key(other)

    def __hash__(self) -> int:
        return hash(_nan_key(self))

    def _link_index(self, link: int | str) -> int:
        if isinstance(link, str):
            if link not in self.links:
                raise KeyError(f"no link {link!r}{did_you_mean(link, self.links)}")
            return self.links.index(link)
        return range(len(self.links))[link]

    def value(self, link: int | str, metric: str, column: str) -> float:
        """Return one number: ``link`` by 0-based index or label, ``metric``, ``column``."""
        i = self._link_index(link)
        m = self.metrics.index(_check_metric_name(metric, self.metrics))
        if column not in self.columns:
            raise KeyError(f"no column {column!r}{did_you_mean(column, self.columns)}")
        return self.values[i][m][self.columns.index(column)]

    def table(self, link: int | str) -> dict[str, dict[str, float]]:
        """Return the table of one link as ``{metric: {column: value}}``."""
        rows = self.values[self._link_index(link)]
        return {
            m: dict(zip(self.columns, row, strict=True))
            for m, row in zip(self.metrics, rows, strict=True)
        }

    def to_array(self) -> np.ndarray:
        """Return the values as an array of shape (links, metrics, columns)."""
        return np.array(self.values, dtype=float).reshape(
            len(self.links), len(self.metrics), len(self.columns)
        )


def _computed(
    results: Mapping[str, ct.TimeResponseData | StepMetrics | LinkMetrics],
    settling_threshold: float,
    rise_limits: tuple[float, float],
    band: Band,
) -> dict[str, StepMetrics]:
    """The metrics of each result: measured for a response, as given otherwise."""
    computed: dict[str, StepMetrics] = {}
    for name, res in results.items():
        if isinstance(res, StepMetrics):
            computed[name] = res
        elif isinstance(res, LinkMetrics):
            computed[name] = StepMetrics((res,))
        else:
            computed[name] = step_metrics(
                res, settling_threshold=settling_threshold, rise_limits=rise_limits, band=band
            )
    return computed


def _link_count(
    computed: Mapping[str, StepMetrics], published: Mapping[str, Sequence[Mapping[str, Any]]]
) -> int:
    """The number of links, which every result and published column must have."""
    for name, per_link in published.items():
        if isinstance(per_link, Mapping) or not isinstance(per_link, Sequence):
            raise ValueError(
                f"published[{name!r}] must be a sequence with one mapping per link, got "
                f"{'a mapping' if isinstance(per_link, Mapping) else type(per_link).__name__}"
            )
    counts = {name: len(sm) for name, sm in computed.items()}
    counts.update({f"{name} (published)": len(v) for name, v in published.items()})
    if len(set(counts.values())) != 1:
        got = ", ".join(f"{k}: {v}" for k, v in counts.items())
        raise ValueError(f"every result must have the same number of links, got {got}")
    return next(iter(counts.values()))


def _published_values(
    published: Mapping[str, Sequence[Mapping[str, float | None]]],
) -> dict[str, list[dict[str, float]]]:
    """The published values as floats (NaN for None), unknown metric names refused."""
    pub_values: dict[str, list[dict[str, float]]] = {}
    for name, per_link in published.items():
        rows = []
        for i, row in enumerate(per_link):
            for key in row:
                if key not in METRIC_NAMES:
                    raise ValueError(
                        f"published[{name!r}][{i}] (link {i + 1}): unknown metric {key!r}"
                        f"{did_you_mean(key, METRIC_NAMES)}"
                    )
            rows.append({k: math.nan if v is None else float(v) for k, v in row.items()})
        pub_values[name] = rows
    return pub_values


def _columns(
    computed: Mapping[str, StepMetrics], pub_values: Mapping[str, object]
) -> list[tuple[str, str, str]]:
    """``(label, controller, source)`` of each column: each computed one, followed by
    its published one, then the published-only controllers."""
    columns: list[tuple[str, str, str]] = []
    for name in computed:
        columns.append((name, name, "computed"))
        if name in pub_values:
            columns.append((f"{name} (published)", name, "published"))
    columns += [
        (f"{name} (published)", name, "published") for name in pub_values if name not in computed
    ]
    return columns


def compare(
    results: Mapping[str, ct.TimeResponseData | StepMetrics | LinkMetrics],
    *,
    published: Mapping[str, Sequence[Mapping[str, float | None]]] | None = None,
    metrics: Sequence[str] = COMPARE_METRICS,
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    band: Band = "reference",
) -> Comparison:
    """Compare controllers link by link, as the paper's Tables 4-6.

    Parameters
    ----------
    results : mapping of str to TimeResponseData or StepMetrics
        Controller name to its closed-loop response (measured with
        :func:`step_metrics` and the options below) or to metrics already
        computed (used as they are).  All must have the same number of links.
    published : mapping of str to sequence of mapping, optional
        Published values to stand beside ours: controller name to one
        ``{metric: value}`` mapping per link, e.g.
        ``{"PID": [{"rise_time": 0.3149, "overshoot": 0.1395}, {...}, {...}]}``.
        A metric left out, or given as None, is NaN.  A controller may be
        published only.
    metrics : sequence of str
        Rows, :class:`LinkMetrics` field names (default
        :data:`COMPARE_METRICS`: rise time, settling time, overshoot,
        undershoot, steady-state error).
    settling_threshold, rise_limits, band
        Passed to :func:`step_metrics` for responses.

    Returns
    -------
    Comparison
        Columns: for each controller of ``results`` in order, its computed
        column then its published one (if any); then published-only
        controllers.

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.metrics import compare, step_metrics
    >>> t = np.linspace(0, 5, 501)
    >>> fast = step_metrics(1 - np.exp(-4 * t), t, reference=1.0)
    >>> slow = step_metrics(1 - np.exp(-t), t, reference=1.0)
    >>> c = compare({"fast": fast, "slow": slow}, published={"slow": [{"rise_time": 2.2}]})
    >>> c.columns
    ('fast', 'slow', 'slow (published)')
    >>> round(c.value("Link 1", "rise_time", "slow"), 2)
    2.2
    """
    published = dict(published or {})
    if not results and not published:
        raise ValueError("compare needs at least one result or published column, got none")
    metrics = tuple(_check_metric_name(m, METRIC_NAMES) for m in metrics)
    if not metrics:
        raise ValueError("metrics must name at least one metric, got none")
    computed = _computed(results, settling_threshold, rise_limits, band)
    n = _link_count(computed, published)
    links = (
        next(iter(computed.values())).labels
        if computed
        else tuple(f"Link {i + 1}" for i in range(n))
    )
    pub_values = _published_values(published)
    columns = _columns(computed, pub_values)

    values = []
    for i in range(n):
        table = []
        for m in metrics:
            cells: list[float] = []
            for _, ctrl, source in columns:
                if source == "computed":
                    cells.append(float(getattr(computed[ctrl][i], m)))
                else:
                    cells.append(pub_values[ctrl][i].get(m, math.nan))
            table.append(tuple(cells))
        values.append(tuple(table))

    return Comparison(
        links=tuple(links),
        metrics=metrics,
        columns=tuple(c[0] for c in columns),
        controllers=tuple(c[1] for c in columns),
        sources=tuple(c[2] for c in columns),
        values=tuple(values),
        results=tuple(computed.items()),
    )
