"""Run every example and write its figure into ``docs/_static/figures/``.

Run this before building the documentation::

    python docs/make_figures.py
    python -m sphinx -W -b html docs docs/_build/html

Each ``examples/NAME.py`` has ``main(argv)`` taking the output path; its
figure becomes ``docs/_static/figures/NAME.png``, which the guide pages show
beside their text. (The gallery runs the examples once more during the
build, sphinx-gallery's way; these copies are the ones the guide pages
embed.) A figure that was not made is replaced by a note on its page (see
``docs/conf.py``), so the build passes either way.

Usage: ``python docs/make_figures.py [--out DIR] [NAME ...]`` (default: every
example).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FIGURES = ROOT / "docs" / "_static" / "figures"


def examples() -> dict[str, Path]:
    """Example scripts by name (``examples/*.py`` that define ``main``)."""
    return {p.stem: p for p in sorted(EXAMPLES.glob("*.py")) if not p.name.startswith("_")}


def run_example(path: Path, out: Path) -> int:
    """Import ``path`` as a module and call its ``main([out])``."""
    spec = importlib.util.spec_from_file_location(f"_example_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.main([str(out)]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write the figures of the examples for the docs.")
    parser.add_argument("names", nargs="*", help="examples to run (default: all)")
    parser.add_argument("--out", type=Path, default=FIGURES, help=f"directory (default {FIGURES})")
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    known = examples()
    unknown = [n for n in args.names if n not in known]
    if unknown:
        print(f"unknown example(s) {', '.join(unknown)}; have {', '.join(known)}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    failed = []
    for name in args.names or list(known):
        out = args.out / f"{name}.png"
        t0 = time.perf_counter()
        print(f"== {name} -> {out}", flush=True)
        try:
            code = run_example(known[name], out)
        except Exception as exc:  # report every example, then fail
            print(f"!! {name} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            code = 1
        if code != 0 or not out.is_file():
            failed.append(name)
        print(f"   {time.perf_counter() - t0:.1f} s", flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
