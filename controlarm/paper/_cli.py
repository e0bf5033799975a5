"""The command line of ``python -m controlarm.paper``: :func:`main`.

Run :func:`reproduce`, print :func:`to_text` of it, write the files with
:func:`write_results`.  The parser lives here rather than in ``__main__.py``
so that the package can re-export :func:`main` without importing
``controlarm.paper.__main__`` (which would make ``python -m`` warn).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from .._cli import Parser, UsageError, one_line_warnings, usage_error
from ..simulation import SimulationError
from ._experiment import _time_grid, reproduce
from ._render import _existing, to_text, write_results

__all__ = ["main"]

_PROG = "python -m controlarm.paper"


def _parser() -> Parser:
    parser = Parser(
        prog=_PROG,
        description=(
            "Reproduce the paper's Figures 3, 8-10 and Tables 4-6 on the correct (Lagrangian) "
            "model with Table 3's gains, beside the published values, with the audit of the "
            "printed model; writes the figures, the reports and an animation of the PID's step "
            "(step.gif, and step.mp4 where ffmpeg is installed)."
        ),
    )
    parser.add_argument(
        "--out", default="paper_results", metavar="DIR", help="output directory (paper_results)"
    )
    parser.add_argument(
        "--duration", type=float, default=5.0, metavar="S", help="simulated time, s (5)"
    )
    parser.add_argument(
        "--dt", type=float, default=0.001, metavar="S", help="output step, s (0.001)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    return parser


@one_line_warnings()
def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run :func:`reproduce`, print the tables, write the files.

    Exit status: 0 on success; 1 if a simulation failed or our model failed
    its audit; 2 on bad usage or when a file exists without ``--force`` (a
    one-line message on stderr, nothing written).
    """
    try:
        args = _parser().parse_args(argv)
        _time_grid(args.duration, args.dt)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} exists and is not a directory")
        if not args.force and (existing := _existing(out)):
            raise UsageError(f"{existing[0]} exists; pass --force to overwrite it")
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except (UsageError, ValueError) as exc:
        return usage_error(_PROG, exc)

    try:
        rep = reproduce(duration=args.duration, dt=args.dt)
    except SimulationError as exc:
        print(f"{_PROG}: simulation failed: {exc}", file=sys.stderr)
        return 1
    print(to_text(rep), end="")
    try:
        written = write_results(rep, out, force=args.force)
    except (FileExistsError, NotADirectoryError) as exc:
        return usage_error(_PROG, exc)
    print()
    print(f"Wrote {', '.join(str(p) for p in written)}")
    return 0 if rep.ok else 1
