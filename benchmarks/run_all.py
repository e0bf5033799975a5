"""Every benchmark of the project in one run: ratios against the baselines a user would write.

Run ``python benchmarks/run_all.py [--batch 1000] [--with-tuning] [--out FILE]``.
``--out FILE.txt`` writes three files side by side:

* ``FILE.txt``, everything the run prints (the tables as text);
* ``FILE.json``, the same tables as data: the machine, the date, and per
  table its title and rows (``what``, ``ours_s``, ``baseline_s``,
  ``speedup``, ``baseline``, ``target``, ``internal``);
* ``FILE.svg``, a chart of the speed-ups against every outside baseline
  (python-control, scipy, NumPy, simpful, scikit-fuzzy, differential
  evolution) on a log axis.

The documentation's performance page renders ``docs/_static/benchmarks.json``
as HTML tables and shows ``docs/_static/benchmarks.svg``; those files are
committed, so building the documentation needs no benchmark run. After a run
on the machine you care about::

    python benchmarks/run_all.py --with-tuning --out docs/_static/benchmarks.txt

``--chart-from FILE.json`` draws the chart again from a saved run (no
benchmark runs). The tuning comparison takes minutes, so it runs only with
``--with-tuning``.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import Row, machine, print_table, table_dict


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


def _fuzzy_table() -> tuple[int, dict[str, object]]:
    """Run ``bench_fuzzy`` (it prints its own table) and keep its figures as rows."""
    import bench_fuzzy

    kept: dict[str, object] = {}
    printer = bench_fuzzy.print_table

    def keep(rows, t_ours, t_call):
        kept.update(rows=rows, t_ours=t_ours, t_call=t_call)
        printer(rows, t_ours, t_call)

    bench_fuzzy.print_table = keep
    try:
        status = bench_fuzzy.main([])
    finally:
        bench_fuzzy.print_table = printer
    rows: list[Row] = []
    notes = []
    for r in kept.get("rows", []):
        if r.seconds is None:
            notes.append(f"{r.name}: {r.note}")
        elif not r.name.startswith("controlarm"):
            rows.append(
                Row(
                    f"evalfis, paper FIS on {r.points} points",
                    kept["t_ours"],
                    r.seconds,
                    f"{r.name}; {r.note}",
                )
            )
    if "t_call" in kept:
        notes.append(f"evalfis_scalar: {kept['t_call'] * 1e6:.2f} us per call (target < 20 us)")
    return status, table_dict("Fuzzy inference (paper FIS)", rows, note="; ".join(notes))


def draw_chart(data: dict[str, object], path: Path) -> None:
    """A horizontal bar per comparison with an outside baseline, speed-up on a log axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bars = [
        (row, table["title"])
        for table in data["tables"]
        for row in table["rows"]
        if not row["internal"]
    ]
    if not bars:
        raise ValueError("no comparison with an outside baseline in the data")
    names = sorted({_baseline_group(row["baseline"]) for row, _ in bars})
    colours = dict(zip(names, plt.get_cmap("tab10").colors, strict=False))
    fig, ax = plt.subplots(figsize=(8.0, 0.62 * len(bars) + 1.3), facecolor="white")
    ax.set_facecolor("white")
    y = range(len(bars))[::-1]
    for yi, (row, _) in zip(y, bars, strict=True):
        ratio = row["speedup"]
        ax.barh(yi, ratio, color=colours[_baseline_group(row["baseline"])], height=0.7)
        text = f"{ratio:,.0f}x" if ratio >= 100 else f"{ratio:.1f}x"
        ax.text(ratio * 1.1, yi, text, va="center", fontsize=9)
    ax.set_yticks(list(y), [_label(row) for row, _ in bars], fontsize=8.5)
    ax.set_xscale("log")
    ax.axvline(1.0, color="0.3", lw=0.8)
    ax.set_xlim(0.5, max(row["speedup"] for row, _ in bars) * 8)
    ax.set_xlabel("speed-up = baseline time / controlarm time (log scale; 1x = as fast)")
    ax.set_title(f"controlarm against the code a user would write\n{data['machine']}", fontsize=10)
    ax.grid(axis="x", which="major", color="0.85")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "svg", metadata={"Date": None})
    plt.close(fig)
    _atomic_write(path, buf.getvalue())


def _baseline_group(baseline: str) -> str:
    text = baseline.lower()
    if "python-control" in text:
        return "python-control"
    if "lsoda" in text or "solve_ivp" in text:
        return "scipy solve_ivp"
    if "differential_evolution" in text:
        return "scipy differential_evolution"
    if "simpful" in text:
        return "simpful"
    if "scikit-fuzzy" in text:
        return "scikit-fuzzy"
    if "numpy" in text:
        return "NumPy closed form"
    return baseline.split(" (")[0]


def _label(row: dict[str, object]) -> str:
    what = str(row["what"])
    if what.startswith("PID tuning"):
        what = "tune PID, " + what.rsplit(", ", 1)[-1]
    if len(what) > 46:
        what = what[:44] + "..."
    return f"{what}\nagainst {_baseline_group(str(row['baseline']))}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--with-tuning", action="store_true")
    parser.add_argument(
        "--out", metavar="FILE", help="write FILE (text), and FILE's .json and .svg beside it"
    )
    parser.add_argument(
        "--chart-from", metavar="JSON", help="only draw the chart (.svg beside JSON) from a run"
    )
    args = parser.parse_args(argv)
    if args.chart_from:
        src = Path(args.chart_from)
        draw_chart(json.loads(src.read_text()), src.with_suffix(".svg"))
        print(f"wrote {src.with_suffix('.svg')}")
        return 0

    import bench_arm
    import bench_simulate

    buf = io.StringIO()

    class Tee(io.TextIOBase):
        def write(self, s):
            sys.__stdout__.write(s)
            buf.write(s)
            return len(s)

    status = 0
    tables = []
    with contextlib.redirect_stdout(Tee()):
        print(f"controlarm benchmarks on {machine()}")
        for title, rows in (
            ("Arm model: CasADi-backed NonlinearIOSystem vs plain numpy", bench_arm.run()),
            (
                "Closed-loop simulation, 3-link arm + PID, 5 s on a 1 ms grid",
                bench_simulate.run(args.batch),
            ),
        ):
            print_table(title, rows)
            tables.append(table_dict(title, rows))
        print("\nFuzzy inference (paper FIS)")
        code, fuzzy = _fuzzy_table()
        status |= code
        tables.append(fuzzy)
        if args.with_tuning:
            import bench_tune

            title = "Tuning: CasADi/IPOPT vs derivative-free search"
            rows = bench_tune.run(20.0)
            print_table(title, rows)
            tables.append(table_dict(title, rows))
    data = {
        "machine": machine(),
        "date": datetime.date.today().isoformat(),
        "command": "python benchmarks/run_all.py"
        + (" --with-tuning" if args.with_tuning else "")
        + (f" --batch {args.batch}" if args.batch != 1000 else ""),
        "tables": tables,
    }
    if args.out:
        out = Path(args.out)
        _atomic_write(out, buf.getvalue().encode())
        _atomic_write(out.with_suffix(".json"), (json.dumps(data, indent=1) + "\n").encode())
        draw_chart(data, out.with_suffix(".svg"))
        print(f"wrote {out}, {out.with_suffix('.json')} and {out.with_suffix('.svg')}")
    return status


if __name__ == "__main__":
    sys.exit(main())
