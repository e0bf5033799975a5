"""The command line of ``python -m controlarm.tune``: :func:`main`.

Exit codes: 0 when every requirement holds for every tuned controller (in the
default run, for the PID in at least one of its two structures: on the step or
tracking the quintic move), 1 when the job ran but a requirement fails or the
solver failed, 2 for bad
usage or a bad configuration (a one-line message, no traceback), 130 when
interrupted (Ctrl-C stops the whole run; the results so far are still
written, marked as interrupted). The parser
lives here rather than in ``__main__.py`` so that the package can export
:func:`main` without importing ``controlarm.tune.__main__``.
"""

from __future__ import annotations

import ast
import io
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .._cli import Parser, UsageError, one_line_warnings, usage_error, write_atomic
from .._export import export_c
from ..fuzzy import format_fis
from ._fis_report import plot_fis, tunes_fis
from ._fis_tuning import tuned_fis
from ._jobs import TuningJobError, run_problems
from ._kinds import CONTROLLERS, KINDS
from ._margins import POSES, margins_of
from ._plots import response_files, save_result_animation, write_response_pictures
from ._problem import TuningProblem
from ._progress import Progress
from ._report import gains_toml, render_results, results_json
from ._sampled import sample_time_study
from ._settings import read_settings
from ._solve import tune

__all__ = ["main"]


_PROG = "python -m controlarm.tune"


def _value(text: str) -> Any:
    """A --set value: a Python/TOML literal (number, list, true/false), else the string."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


STRUCTURES: dict[str, tuple[str, dict[str, Any]]] = {
    "pid_quintic": (
        "pid",
        {"reference": "quintic", "reference_time": 1.5, "derivative": "error"},
    ),
    "pd_gc": ("pd", {"gravity_compensation": True}),
}
"""Controller structures the command line names besides the kinds: name -> (kind, settings).

``pid_quintic`` is the PID that meets the default requirements where the PID on a
step cannot: its reference is a quintic move to the step over 1.5 s (the
requirements still refer to the step) and its derivative acts on the error, so
that it tracks the move without lag, and the integral holds gravity without the
overshoot that winding up on a step's large error causes. ``pd_gc`` is the PD
with the model's gravity torque as feed-forward: where the PD's error at rest
(its gravity offset) leaves the 2 % band on the heaviest arms of the uncertainty
set, a PD with the feed-forward need not hold the arm up with its stiffness."""

ALL = (*CONTROLLERS, *STRUCTURES)
"""What ``--controller all`` (the default) tunes: every kind on its step, and the
structures above (the PID structure that meets the requirements)."""


def _start_rank(name: str) -> tuple[int, bool]:
    """The costliest kinds first (:attr:`ControllerKind.effort`), a structure before its
    kind's plain problem."""
    kind = STRUCTURES.get(name, (name, {}))[0]
    return (-KINDS[kind].effort, name not in STRUCTURES)


_START = {name: rank for rank, name in enumerate(sorted(ALL, key=_start_rank))}
"""The order the default run starts them in, two at a time, so that neither core waits
long at the end."""


def _problem(name: str, settings: dict[str, Any]) -> TuningProblem:
    """The problem of a --controller name: a kind, or a structure (its settings first,
    the user's over them)."""
    kind, own = STRUCTURES.get(name, (name, {}))
    return TuningProblem.from_settings({**own, **settings}, controller=kind)


DASK_TIMEOUT = "10s"  # how long --dask waits for its scheduler


def _dask_client(address: str) -> Any:
    """A client of the running Dask scheduler at ``address``, or a UsageError saying why not."""
    try:
        from distributed import Client  # the optional extra, imported only for --dask
    except ImportError:
        raise UsageError("--dask needs the Dask extra: pip install 'controlarm[dask]'") from None
    try:
        return Client(address, timeout=DASK_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"cannot reach the Dask scheduler at {address}: {reason}") from None


def _arm_words(problem: TuningProblem) -> str:
    arm = problem.arm
    if arm.kind != "planar":
        joints = ", ".join(arm.joint_names)
        return f"the {arm.n_links}-joint arm {arm.chain.name!r} ({joints})"
    return f"the {arm.n_links}-link arm"


def _check_writable(directory: Path, flag: str) -> None:
    """Create ``directory`` (and its parents) now, so that a run never ends unable to
    write; a UsageError naming the flag and the reason when that fails."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{flag} {directory} cannot be created: {exc.strerror}") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {directory} is not writable")


def _outputs(out: Path, problems: Sequence[Any], fis: Sequence[str] = ()) -> list[Path]:
    files = [out / "gains.toml", out / "report.md", out / "report.json"]
    return (
        files
        + [out / f"{c}.fis" for c in fis]
        + [out / f"fis_{c}.png" for c in fis]
        + [out / name for p in problems for name in response_files(p.name, p.scenarios)]
        + [out / f"step_{p.name}.gif" for p in problems]
    )


def _exports(directory: Path, controllers: list[str]) -> list[Path]:
    return [directory / f"controlarm_{c}{ext}" for c in controllers for ext in (".c", ".h")]


def _write_results(
    out: Path, results, urdf: str | None = None, model: str | None = None
) -> list[Path]:
    """Write every result file atomically (existing ones were checked before tuning); ``urdf``
    the file a URDF arm was read from, ``model`` the identified model (``--model``), each
    recorded with its sha256."""
    written = []
    write_atomic(out / "gains.toml", gains_toml(results, urdf=urdf, model=model))
    write_atomic(
        out / "report.md", "# controlarm tuning report\n\n" + render_results(results, "markdown")
    )
    write_atomic(
        out / "report.json", json.dumps(results_json(results, urdf=urdf, model=model), indent=2)
    )
    written += [out / "gains.toml", out / "report.md", out / "report.json"]
    for res in results:  # a tuned FIS beside the gains, as MATLAB reads it
        if res.problem is not None and res.problem.fis_parts:
            path = out / f"{res.controller}.fis"
            write_atomic(path, format_fis(tuned_fis(res.problem, res.gains)))
            written.append(path)
    import matplotlib.pyplot as plt  # lazy: only --out draws

    for res in results:
        if tunes_fis(res):  # the MFs and the control surface, start and tuned
            fig = plot_fis(res)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110)
            plt.close(fig)
            write_atomic(out / f"fis_{res.controller}.png", buf.getvalue())
            written.append(out / f"fis_{res.controller}.png")
        written += write_response_pictures(res, out)  # every scenario, one picture each
        # the arm moving along the tuned step (the existing file was checked before tuning)
        written.append(save_result_animation(res, out / f"step_{res.controller}.gif", force=True))
    return written


def _write_exports(directory: Path, results, force: bool) -> list[Path]:
    """The tuned sampled controllers as C (``controlarm_<name>.c`` and ``.h``)."""
    written = []
    for res in results:
        ctrl = res.problem.controller_for(res.gains)
        exp = export_c(ctrl, directory, prefix=f"controlarm_{res.controller}", force=force)
        written += [Path(exp.source), Path(exp.header)]
    return written


@one_line_warnings()
def main(argv: Sequence[str] | None = None) -> int:
    """Run the tuner from the command line; see ``python -m controlarm.tune --help``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 when every requirement holds for every tuned controller (the PID on
        the step may fail where ``pid_quintic`` holds), 1 when the job ran but
        a requirement or the solver failed, 2 on bad usage or a
        bad configuration (one line on stderr, nothing written).
    """
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except UsageError as exc:
        return usage_error(_PROG, exc)
    try:
        settings = _settings(args)
        # the files the arm was read from, for the records (a config's own, or the flags')
        args.urdf, args.model = settings.get("urdf"), settings.get("model")
        problems = _problems(args, settings)
        out, exports = _outputs_checked(args, problems)
        client = _dask_client(args.dask) if args.dask else None
    except (UsageError, ValueError, TypeError) as exc:
        return usage_error(_PROG, exc)
    return _run(args, problems, out, exports, client)


def _parser() -> Parser:
    """The command line's flags."""
    parser = Parser(
        prog=_PROG,
        description="Tune PD, PID and fuzzy PD gains of the paper's 3-link arm (or any serial "
        "arm from a URDF file) against step-response "
        "requirements (overshoot, undershoot, rise and settling envelopes, torque "
        "limit) with CasADi and IPOPT, verify them by exact simulation and compare "
        "them with the paper's Table 3.",
    )
    parser.add_argument(
        "--controller",
        default="all",
        choices=[*CONTROLLERS, *STRUCTURES, "all"],
        help="which controller to tune: a kind, pid_quintic (the PID tracking a quintic "
        "move to the step, derivative on the error), or all (default: pd, pid, fuzzy_pd "
        "and pid_quintic)",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.toml",
        help="arm, scenarios, requirements, bounds and solver options",
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting, e.g. requirements.undershoot=10 (repeatable)",
    )
    parser.add_argument("--format", default="text", choices=["text", "json", "markdown"])
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="write gains.toml, report.md, report.json and response plots into DIR",
    )
    parser.add_argument("--force", action="store_true", help="overwrite results in --out")
    parser.add_argument("--seed", type=int, help="seed of the global first stage")
    parser.add_argument(
        "--tune-fis",
        action="store_true",
        help="with --controller fuzzy_pd: tune its FIS's membership functions and rules "
        "with its gains (written as fuzzy_pd.fis beside gains.toml in --out); "
        "--set fis_symmetric=true keeps the surface odd",
    )
    _add_check_and_arm_flags(parser)
    return parser


def _add_arm_flags(parser: Parser) -> None:
    """The flags of the arm: an identified model, a URDF and its tip."""
    parser.add_argument(
        "--model",
        metavar="FILE",
        help="tune on an identified arm (a model file of python -m controlarm.identify; "
        "with --urdf, the URDF it overrides), for the box of 3 standard deviations of its "
        "estimate unless --uncertainty is given",
    )
    parser.add_argument(
        "--urdf",
        metavar="FILE",
        help="tune on the serial arm of this URDF file instead of the paper's arm (the "
        "default step within its joint limits, its effort limits as the torque limits)",
    )
    parser.add_argument(
        "--tip-link",
        metavar="LINK",
        help="the URDF link where the chain ends (where the tree branches, e.g. at a gripper)",
    )


def _add_check_and_arm_flags(parser: Parser) -> None:
    """The flags of the checks after tuning, the arm, the sample time and the run."""
    parser.add_argument(
        "--monte-carlo",
        type=int,
        default=300,
        metavar="N",
        help="fresh arms from the uncertainty set to certify the tuned gains on, with an "
        "exact binomial bound on the failure probability (default 300; 0 to skip)",
    )
    parser.add_argument(
        "--uncertainty",
        type=float,
        metavar="V",
        help="tune for every arm whose link masses, lengths (centres of mass) and inertias "
        "are within +-V of the model's, each by its own (default 0.1; 0: the nominal arm "
        "alone; [uncertainty] in --config for other ranges and a payload)",
    )
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run the Monte Carlo check on the Dask scheduler at ADDRESS "
        "(e.g. tcp://host:8786; needs controlarm[dask])",
    )
    parser.add_argument(
        "--robust",
        type=float,
        metavar="V",
        help="the same as --uncertainty V",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=min(2, os.cpu_count() or 1),
        metavar="N",
        help="problems tuned at the same time, one process each (default: 2, or 1 on one "
        "core; 1 with --dask)",
    )
    _add_arm_flags(parser)
    parser.add_argument(
        "--sample-time",
        type=float,
        metavar="DT",
        help="tune the controllers at this sample time, s (e.g. 0.002: the law updated "
        "every 2 ms, the torque held); the report then shows the tuned gains at 1, 2, 5 "
        "and 10 ms",
    )
    parser.add_argument(
        "--sample-study",
        action="store_true",
        help="check the tuned gains at sample times 1, 2, 5 and 10 ms (on with --sample-time)",
    )
    parser.add_argument(
        "--export-c",
        metavar="DIR",
        help="write each tuned sampled controller as C99 into DIR (controlarm_<name>.c "
        "and .h; needs --sample-time; never overwrites without --force)",
    )
    parser.add_argument(
        "--margins",
        type=int,
        default=POSES,
        metavar="N",
        help="report each tuned loop's worst gain, phase and disk margin per joint over a "
        f"grid of about N poses (default {POSES}; 0 to skip); not a requirement",
    )
    parser.add_argument("--no-bound", action="store_true", help="skip the minimum-time bound")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _settings(args: Any) -> dict[str, Any]:
    """Dotted settings from ``--config``, then ``--set`` and the flags that are settings."""
    settings: dict[str, Any] = read_settings(args.config) if args.config else {}
    for item in args.sets:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        settings[key.strip()] = _value(value)
    if args.seed is not None:
        settings["solver.seed"] = args.seed
    if args.robust is not None and args.uncertainty is not None:
        raise UsageError("--robust is another name of --uncertainty: give one of them")
    spread = args.uncertainty if args.uncertainty is not None else args.robust
    if spread is not None:
        if not 0 <= spread < 0.5:
            raise UsageError(f"--uncertainty must be in [0, 0.5), got {spread:g}")
        settings["uncertainty"] = spread
    if args.sample_time is not None:
        settings["sample_time"] = args.sample_time
    if args.model is not None:
        settings["model"] = args.model
    if args.urdf is not None:
        settings["urdf"] = args.urdf
    if args.tip_link is not None:
        settings["urdf_tip_link"] = args.tip_link
    return settings


def _problems(args: Any, settings: dict[str, Any]) -> list[TuningProblem]:
    """The problems the command tunes (``--controller``, ``all``: every kind and structure
    whose own settings the user's do not contradict), with ``--robust``; usage checked."""
    controller = settings.pop("controller", None)
    if controller is not None and args.controller != "all" and controller != args.controller:
        raise UsageError(
            f"--controller {args.controller} conflicts with the config's "
            f"controller = {controller!r}"
        )
    names = (
        # the structures' own settings give way to the user's: one that sets the
        # reference or the derivative has said which PID it wants
        [n for n in ALL if n not in STRUCTURES or not set(STRUCTURES[n][1]) & set(settings)]
        if (controller or args.controller) == "all"
        else [controller or args.controller]
    )
    if args.tune_fis:
        if names != ["fuzzy_pd"]:
            raise UsageError(f"--tune-fis is for --controller fuzzy_pd, got {args.controller}")
        kind = KINDS["fuzzy_pd"]
        given = [k for k in settings.get("tunable", kind.gains) if k not in kind.fis_parts]
        settings["tunable"] = (*given, *kind.fis_parts)
    problems = [_problem(name, settings) for name in names]
    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if args.monte_carlo < 0:
        raise UsageError(f"--monte-carlo must be >= 0, got {args.monte_carlo}")
    if args.margins < 0:
        raise UsageError(f"--margins must be >= 0, got {args.margins}")
    if args.dask and args.sample_time is not None and args.monte_carlo:
        raise UsageError(
            "--dask runs the Monte Carlo of continuous-time loops; a sampled-data loop's "
            "batch runs in this process: drop --dask or --sample-time (or --monte-carlo 0)"
        )
    return problems


def _outputs_checked(args: Any, problems: list[TuningProblem]) -> tuple[Path | None, Path | None]:
    """``--out`` and ``--export-c`` as directories, checked before any tuning: writable, and
    nothing in them overwritten without ``--force``."""
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a directory")
    if out is not None and not args.force:
        fis = [p.name for p in problems if p.fis_parts]
        existing = [p for p in _outputs(out, problems, fis) if p.exists()]
        if existing:
            raise UsageError(f"{existing[0]} exists; use --force to overwrite results in {out}")
    exports = Path(args.export_c) if args.export_c else None
    if exports is not None:
        if any(p.sample_time is None for p in problems):
            raise UsageError(
                "--export-c writes sampled controllers: give their sample time with "
                "--sample-time (e.g. 0.002)"
            )
        if exports.exists() and not exports.is_dir():
            raise UsageError(f"--export-c {exports} exists and is not a directory")
        if not args.force:
            existing = [p for p in _exports(exports, [p.name for p in problems]) if p.exists()]
            if existing:
                raise UsageError(
                    f"{existing[0]} exists; use --force to overwrite the export in {exports}"
                )
        _check_writable(exports, "--export-c")
    if out is not None:
        _check_writable(out, "--out")
    return out, exports


def _run(
    args: Any,
    problems: list[TuningProblem],
    out: Path | None,
    exports: Path | None,
    client: Any,
) -> int:
    """Tune the problems (``--jobs`` at a time), print the report, write the outputs; the
    exit code."""
    progress = Progress(problems, "quiet" if args.quiet else "auto")
    lim = problems[0].requirements.tau_text
    jobs = 1 if client is not None else min(args.jobs, len(problems))
    progress(
        f"controlarm.tune: {'; '.join(p.label for p in problems)} on "
        f"{_arm_words(problems[0])}; torque limit {lim} per joint"
        + (f"; {jobs} at a time" if jobs > 1 else "")
    )
    progress.tagged = jobs > 1
    t0 = time.perf_counter()

    study = args.sample_study or args.sample_time is not None

    def run(problem: TuningProblem, say) -> Any:
        res = tune(
            problem,
            progress=say,
            monte_carlo=args.monte_carlo,
            variation=0.1,  # the certificate's set when the problem has none
            bound=not args.no_bound,
            executor=client,
        )
        if args.margins and res.status != "interrupted":
            say(f"  loop margins over about {args.margins} poses ...")
            res = replace(res, margins=margins_of(problem, res.gains, args.margins))
        if study and res.status != "interrupted":
            say("  sample-time study (1, 2, 5, 10 ms) ...")
            times = sorted({0.001, 0.002, 0.005, 0.01, problem.sample_time or 0.001})
            res = replace(res, sample_study=sample_time_study(problem, res.gains, times))
        return res

    try:
        found, interrupted = run_problems(
            problems,
            run,
            jobs=jobs,
            sink=progress.of,
            finished=progress.finished,
            order=sorted(range(len(problems)), key=lambda k: _START.get(problems[k].name, 9)),
        )
    except TuningJobError as exc:
        print(f"{_PROG}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        progress.close()
        if client is not None:
            client.close()
    results = [r for r in found if r is not None]
    if interrupted:
        progress("interrupted")
        if not results:
            return 130
    progress(f"done in {time.perf_counter() - t0:.1f} s")
    print(render_results(results, args.format))
    if out is not None:
        for path in _write_results(out, results, args.urdf, args.model):
            progress(f"wrote {path}")
    if exports is not None:
        for path in _write_exports(exports, results, args.force):
            progress(f"wrote {path}")
    if interrupted:
        return 130  # as a shell reports SIGINT
    return 0 if _answered(results) and len(results) == len(problems) else 1


def _answered(results) -> bool:
    """Every controller kind of the run has gains that meet every requirement in at least
    one of its structures (the default run's PID on the step may fail where the PID
    tracking the quintic move succeeded)."""
    ok: dict[str, bool] = {}
    for r in results:
        kind = r.problem.controller if r.problem is not None else r.controller
        key = kind if isinstance(kind, str) else r.controller  # a system: its own name
        ok[key] = ok.get(key, False) or r.success
    return all(ok.values())
