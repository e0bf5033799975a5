"""``python -m controlarm.audit``: audit the derived and the printed arm models."""

from __future__ import annotations

import argparse
import sys

from .analysis import audit_model
from .arm import planar_arm

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Print the audit verdict of both models; exit 0 when the default model passes.

    The printed ("paper") model is expected to fail; the exit code reflects
    the derived model, the one controlarm uses.
    """
    parser = argparse.ArgumentParser(
        prog="python -m controlarm.audit",
        description="Audit the derived (Lagrange) arm model and the paper's printed model.",
    )
    parser.add_argument("--samples", type=int, default=500, help="random poses (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the poses (default 0)")
    parser.add_argument(
        "--duration", type=float, default=3.0, help="unforced simulation length in s (default 3)"
    )
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error(f"--samples must be at least 1, got {args.samples}")
    if not args.duration > 0:
        parser.error(f"--duration must be positive, got {args.duration}")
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
