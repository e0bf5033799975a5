"""``python -m controlarm.audit``: audit the derived and the printed arm models."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from ._cli import Parser, UsageError, usage_error
from .analysis import audit_model
from .arm import planar_arm

__all__ = ["main"]


_PROG = "python -m controlarm.audit"


def main(argv: Sequence[str] | None = None) -> int:
    """Print the audit verdict of both models; exit 0 when the default model passes.

    The printed ("paper") model is expected to fail; the exit code reflects
    the derived model, the one controlarm uses: 0 valid, 1 invalid, 2 bad
    usage (one line on stderr).
    """
    parser = Parser(
        prog=_PROG,
        description="Audit the derived (Lagrange) arm model and the paper's printed model.",
    )
    parser.add_argument("--samples", type=int, default=500, help="random poses (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the poses (default 0)")
    parser.add_argument(
        "--duration", type=float, default=3.0, help="unforced simulation length in s (default 3)"
    )
    try:
        args = parser.parse_args(argv)
        if args.samples < 1:
            raise UsageError(f"--samples must be at least 1, got {args.samples}")
        if args.seed < 0:
            raise UsageError(f"--seed must be a non-negative integer, got {args.seed}")
        if not args.duration > 0:
            raise UsageError(f"--duration must be positive, got {args.duration}")
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except UsageError as exc:
        return usage_error(_PROG, exc)
    results = [
        audit_model(
            planar_arm(model=m), n_samples=args.samples, seed=args.seed, duration=args.duration
        )
        for m in ("lagrange", "paper")
    ]
    for res in results:
        print(res.summary())
        print()
    lag, pap = results
    print(
        "Verdict: the derived model is "
        + ("valid" if lag.ok else "INVALID")
        + "; the printed model (eqs. 3-17) is "
        + ("valid" if pap.ok else "not a valid mechanical model")
        + (" and cannot be simulated." if pap.simulation_error else ".")
    )
    return 0 if lag.ok else 1


if __name__ == "__main__":
    sys.exit(main())
