"""The paper's printed data, and the fixed settings of its reproduction.

Tables 4-6 of Kabir et al. typed as printed (:class:`PublishedTable`,
:data:`TABLE_4`, :data:`TABLE_5`, :data:`TABLE_6`, :data:`PUBLISHED_TABLES`),
their column order (:data:`CONTROLLERS`), and the settings the paper leaves
open that :func:`reproduce` fixes (the step amplitude, the solver
tolerances).  Data only: nothing here simulates or renders.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "ATOL",
    "CONTROLLERS",
    "PUBLISHED_TABLES",
    "RTOL",
    "STEP_AMPLITUDE",
    "TABLE_4",
    "TABLE_5",
    "TABLE_6",
    "PublishedTable",
    "published_values",
]

#: Controllers of Tables 3-6, in the paper's column order.
CONTROLLERS: tuple[str, ...] = ("PID", "PD", "FLC")

#: Step amplitude on every link, rad. Our assumption: the paper says only
#: "step input signals with zero step time".
STEP_AMPLITUDE = 1.0

#: Solver tolerances of the closed-loop runs (those of :func:`controlarm.simulate`).
RTOL, ATOL = 1e-8, 1e-10


@dataclass(frozen=True)
class PublishedTable:
    """One of the paper's Tables 4-6, typed as printed.

    Attributes
    ----------
    number : int
        Table number in the paper (4, 5 or 6).
    link : int
        The link it describes, 1-based as in the paper.
    title : str
        The caption as printed.
    rows : tuple of (str, tuple of float)
        One row per metric (a :class:`~controlarm.LinkMetrics` field name),
        values in the order of :attr:`controllers`.  Times in s, overshoot
        and undershoot in %, steady-state error in the paper's (unstated)
        unit and sign convention.
    controllers : tuple of str
        Column order, ``("PID", "PD", "FLC")``.
    notes : tuple of str
        Where the paper contradicts itself about this table.
    """

    number: int
    link: int
    title: str
    rows: tuple[tuple[str, tuple[float, ...]], ...]
    controllers: tuple[str, ...] = CONTROLLERS
    notes: tuple[str, ...] = ()

    def value(self, controller: str, metric: str) -> float:
        """Return one published number, e.g. ``TABLE_4.value("PD", "undershoot")``."""
        if controller not in self.controllers:
            raise KeyError(f"Table {self.number} has no controller {controller!r}")
        for name, values in self.rows:
            if name == metric:
                return values[self.controllers.index(controller)]
        raise KeyError(f"Table {self.number} has no metric {metric!r}")

    def column(self, controller: str) -> dict[str, float]:
        """Return ``{metric: value}`` of one controller."""
        return {name: self.value(controller, name) for name, _ in self.rows}


TABLE_4 = PublishedTable(
    number=4,
    link=1,
    title="Link 1 Comparison Between PID, PD and FLC",
    rows=(
        ("rise_time", (0.3149, 0.4513, 1.8507)),
        ("settling_time", (0.6361, 1.0213, 3.3064)),
        ("overshoot", (0.1395, 0.0, 2.2594e-04)),
        ("undershoot", (1.3941, 16.1508, 0.0)),
        ("steady_state_error", (-0.002, 0.0, -0.001)),
    ),
)
TABLE_5 = PublishedTable(
    number=5,
    link=2,
    title="Link 2 Comparison Between PID, PD and FLC",
    rows=(
        ("rise_time", (0.3011, 0.1215, 1.1373)),
        ("settling_time", (0.5264, 1.3642, 2.4064)),
        ("overshoot", (0.1790, 6.5930, 7.2402e-04)),
        ("undershoot", (0.0028, 0.0, 0.0)),
        ("steady_state_error", (-0.002, -0.001, -0.002)),
    ),
    notes=(
        "the PD settling time is 1.3642 s in Table 5 but 0.3642 s in the text below it; "
        "the table's value is used",
    ),
)
TABLE_6 = PublishedTable(
    number=6,
    link=3,
    title="Link 3 Comparison Between PID, PD and FLC",
    rows=(
        ("rise_time", (0.3583, 0.1612, 0.6444)),
        ("settling_time", (0.6832, 0.4484, 1.4413)),
        ("overshoot", (0.1847, 4.7933, 1.2071e-04)),
        ("undershoot", (0.0, 0.0, 0.0)),
        ("steady_state_error", (-0.002, -0.002, -0.003)),
    ),
)

#: Tables 4, 5 and 6 (links 1, 2 and 3), as printed.
PUBLISHED_TABLES: tuple[PublishedTable, ...] = (TABLE_4, TABLE_5, TABLE_6)


def published_values(
    tables: Sequence[PublishedTable] = PUBLISHED_TABLES,
) -> dict[str, list[dict[str, float]]]:
    """Published values in the shape :func:`controlarm.compare` takes as ``published``.

    Returns
    -------
    dict
        ``{"PID": [{metric: value} for link 1, 2, 3], "PD": [...], "FLC": [...]}``,
        links in the order of ``tables``.
    """
    ordered = sorted(tables, key=lambda t: t.link)
    return {c: [t.column(c) for t in ordered] for c in ordered[0].controllers}
