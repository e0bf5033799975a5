"""``python -m controlarm.identify LOG [--urdf FILE] --out model.toml [--force] [...]``.

Reads a log (CSV or ``.npz``, see :mod:`controlarm.identify._data`),
identifies the arm (the paper's planar arm, lengths known, unless ``--urdf``
names a URDF), prints a table of the parameters with their standard
deviations and the torque fit per joint (and on a ``--validate`` log), and
writes the model file. ``--rotor-inertia`` identifies the rotor inertia per
joint too, with the gear ratios of ``--gear-ratio`` as known data.

Exit codes: 0 identified (the consistent fit converged) and written; 1 the
job ran but the consistent fit did not converge (the file is written all
the same, with ``success = false``); 2 bad usage or bad input (one line on
stderr, nothing written).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._cli import Parser, UsageError, one_line_warnings, usage_error
from ..arm import ArmParams, RigidArm, planar_arm, urdf_arm
from ._identify import IdentificationResult, identify
from ._model_file import write_model

__all__ = ["main"]

_PROG = "python -m controlarm.identify"


def _parser() -> Parser:
    parser = Parser(
        prog=_PROG,
        description="Identify an arm's masses, inertias and friction from a log.",
    )
    parser.add_argument("log", help="CSV (header t, q[i], tau[i], qd[i], qdd[i]) or .npz log")
    parser.add_argument("--urdf", help="the arm's URDF (default: the paper's planar arm)")
    parser.add_argument(
        "--tip-link",
        metavar="LINK",
        help="the URDF chain's last link (needed where the URDF branches, e.g. a gripper)",
    )
    parser.add_argument("--out", required=True, help="the model file to write (TOML)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out")
    parser.add_argument("--cutoff", type=float, help="filter cut-off, Hz (default: from data)")
    parser.add_argument(
        "--friction",
        choices=("exact", "smooth"),
        default="exact",
        help="Coulomb column: sign(qd) (default) or the model's tanh(qd / eps)",
    )
    parser.add_argument(
        "--rotor-inertia",
        action="store_true",
        help="identify the rotor inertia J_m per joint (reflected N^2 J_m)",
    )
    parser.add_argument(
        "--gear-ratio",
        type=float,
        nargs="+",
        metavar="N",
        help=(
            "gear ratio per joint (one for all), known data for --rotor-inertia "
            "(default 1, or a URDF's transmissions)"
        ),
    )
    parser.add_argument("--validate", metavar="LOG", help="a validation log: its torque rms")
    parser.add_argument("--format", choices=("text", "json"), default="text")
    return parser


def _prior(urdf: str | None, gear: list[float] | None, tip: str | None = None) -> RigidArm:
    ratio: float | list[float] = 1.0 if gear is None else (gear[0] if len(gear) == 1 else gear)
    if urdf is None:
        if tip is not None:
            raise UsageError(f"--tip-link {tip} is for a URDF arm: give --urdf")
        return planar_arm(ArmParams.paper().replace(gear_ratio=ratio))
    if not Path(urdf).is_file():
        raise UsageError(f"--urdf: no such file {urdf!r}")
    # without --gear-ratio a URDF arm keeps its file's transmissions (else 1)
    try:
        return urdf_arm(urdf, gear_ratio=None if gear is None else ratio, tip_link=tip)
    except ValueError as exc:
        hint = " (--tip-link LINK)" if "tip_link" in str(exc) else ""
        raise UsageError(f"--urdf {urdf}: {exc}{hint}") from None


def _rows(result: IdentificationResult) -> list[tuple[str, float, float]]:
    """(name, estimate, standard deviation) per physical parameter entry."""
    rows = []
    for key, values in result.parameters.items():
        if key == "static" and result.stribeck_velocity is None:
            continue  # equal to coulomb
        stds = result.std[key]
        for k, (v, s) in enumerate(zip(np.ravel(values), np.ravel(stds), strict=True)):
            rows.append((f"{key}[{k}]", float(v), float(s)))
    return rows


def _report(result: IdentificationResult, fmt: str, validation: np.ndarray | None) -> str:
    rows = _rows(result)
    if fmt == "json":
        doc: dict[str, Any] = {
            "success": result.success,
            "message": result.message,
            "parameters": {
                name: {"estimate": v, "std": None if np.isnan(s) else s} for name, v, s in rows
            },
            "rms": result.rms.tolist(),
            "noise": result.noise.tolist(),
            "validation_rms": None if validation is None else validation.tolist(),
            "samples": result.samples,
            "sha256": result.sha256,
        }
        return json.dumps(doc, indent=2)  # a std the data do not determine is null
    width = max(len(name) for name, _, _ in rows)
    lines = [f"{'parameter':<{width}}  {'estimate':>12}  {'std':>10}"]
    lines += [f"{name:<{width}}  {v:>12.6g}  {s:>10.3g}" for name, v, s in rows]
    head = f"{'joint':<6}  {'torque rms':>12}  {'noise':>10}"
    lines += ["", head + ("" if validation is None else f"  {'validation':>10}")]
    for j, (rms, noise) in enumerate(zip(result.rms, result.noise, strict=True)):
        extra = "" if validation is None else f"  {validation[j]:>10.4g}"
        lines.append(f"{j + 1:<6}  {rms:>12.4g}  {noise:>10.4g}{extra}")
    status = "converged" if result.success else f"did not converge ({result.message})"
    lines += ["", f"consistent fit {status}; {result.samples} samples, {result.seconds:.2f} s"]
    return "\n".join(lines)


@one_line_warnings()
def main(argv: Sequence[str] | None = None) -> int:
    """Identify an arm from a log; see ``python -m controlarm.identify --help``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 identified and written, 1 the consistent fit did not converge
        (written with ``success = false``), 2 bad usage or bad input (one
        line on stderr, nothing written).
    """
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except UsageError as exc:
        return usage_error(_PROG, exc)
    out = Path(args.out)
    try:
        if out.exists() and not args.force:
            raise UsageError(f"--out: {out} exists; pass --force to overwrite it")
        if not Path(args.log).is_file():
            raise UsageError(f"LOG: no such file {args.log!r}")
        prior = _prior(args.urdf, args.gear_ratio, args.tip_link)
        if args.validate is not None and not Path(args.validate).is_file():
            raise UsageError(f"--validate: no such file {args.validate!r}")
        rotor = True if args.rotor_inertia else None
        result = identify(
            prior, args.log, cutoff=args.cutoff, friction=args.friction, rotor_inertia=rotor
        )
        validation = None if args.validate is None else result.validation_rms(args.validate)
        urdf = None if args.urdf is None else Path(args.urdf).resolve()
        write_model(out, result, force=args.force, urdf=urdf)
    except (UsageError, ValueError, TypeError, FileExistsError) as exc:
        return usage_error(_PROG, exc)
    print(_report(result, args.format, validation))
    return 0 if result.success else 1
