"""Timing helpers shared by the benchmarks: best-of-k wall times and ratio tables.

A table is printed for people (``print_table``) and kept for machines
(``table_dict``: the same rows as plain JSON values, which ``run_all.py``
writes to ``benchmarks.json`` and the documentation renders as HTML tables).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass


def best_time(fn: Callable[[], object], *, repeat: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls of ``fn`` over ``repeat`` trials, per call, s."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


@dataclass(frozen=True)
class Row:
    """One comparison: ours against the baseline a user would otherwise write."""

    what: str
    ours: float
    baseline: float
    baseline_name: str
    unit: str = "s"
    target: str = ""

    @property
    def ratio(self) -> float:
        """How many times faster ours is (baseline time / our time)."""
        return self.baseline / self.ours

    @property
    def internal(self) -> bool:
        """True when the baseline is controlarm itself (``"the same ..."``), not an alternative."""
        return self.baseline_name.startswith("the same")

    def as_dict(self) -> dict[str, object]:
        """The row as JSON values: times in seconds, the speed-up, the baseline's name."""
        return {
            "what": self.what,
            "ours_s": self.ours,
            "baseline_s": self.baseline,
            "speedup": self.ratio,
            "baseline": self.baseline_name,
            "target": self.target,
            "internal": self.internal,
        }


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.2f} us"
    if seconds < 1:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def machine() -> str:
    import os

    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )


def table_dict(title: str, rows: list[Row], *, note: str = "") -> dict[str, object]:
    """One printed table as JSON values: its title, an optional note, its rows."""
    return {"title": title, "note": note, "rows": [r.as_dict() for r in rows]}


def print_table(title: str, rows: list[Row]) -> None:
    print(f"\n{title}  ({machine()})")
    w = max(len(r.what) for r in rows)
    print(f"  {'benchmark':<{w}}  {'controlarm':>11}  {'baseline':>11}  {'speed-up':>9}  baseline")
    for r in rows:
        tgt = f"  (target {r.target})" if r.target else ""
        print(
            f"  {r.what:<{w}}  {_fmt(r.ours):>11}  {_fmt(r.baseline):>11}  "
            f"{r.ratio:>8.1f}x  {r.baseline_name}{tgt}"
        )
