"""Rendering of a :class:`PaperReproduction`: text, Markdown, JSON, figures, files.

:func:`to_text`, :func:`to_markdown`, :func:`to_json` and :func:`figures`
format what :func:`reproduce` computed (no computation beyond formatting);
:func:`write_results` writes the :data:`FILES` into a directory, each one
atomically, with the animation of the PID's step (``step.gif``, and
``step.mp4`` where ffmpeg is installed).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
from dataclasses import fields
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, TypedDict

from .._cli import write_atomic
from ..analysis import AuditResult, plot_open_loop
from ..metrics import Comparison
from ..report import jsonable
from ..report import to_json as table_json
from ..report import to_markdown as table_markdown
from ..report import to_text as table_text
from ._constants import ATOL, PUBLISHED_TABLES, RTOL, STEP_AMPLITUDE
from ._experiment import PaperReproduction
from ._narrative import _bullets

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "FILES",
    "OPTIONAL_FILES",
    "figures",
    "to_json",
    "to_markdown",
    "to_text",
    "write_results",
]

#: Files :func:`write_results` writes, and the paper's item each reproduces.
FILES = MappingProxyType(
    {
        "open_loop.png": "Figure 3",
        "link1.png": "Figure 8",
        "link2.png": "Figure 9",
        "link3.png": "Figure 10",
        "torques.png": "joint torques (not in the paper)",
        "step.gif": "the arm moving: the PID's unit step, reference dashed (not in the paper)",
        "report.md": "Tables 4-6, audit, assumptions (Markdown)",
        "report.json": "Tables 4-6, audit, assumptions (JSON)",
    }
)

#: Written beside :data:`FILES` only where ffmpeg is on the PATH.
OPTIONAL_FILES = MappingProxyType({"step.mp4": "the same animation as MP4 (where ffmpeg exists)"})

#: The response the animation shows, and how: 10 frames per simulated second at 72 dpi
#: (51 frames of 360 x 360 pixels for the paper's 5 s: small, and quick to write).
_ANIMATED = "PID"


class _AnimationOptions(TypedDict):
    fps: int
    speed: float
    dpi: float


_ANIMATION = _AnimationOptions(fps=10, speed=1.0, dpi=72)


def _link_comparison(c: Comparison, i: int) -> Comparison:
    """The table of one link, as a Comparison of its own (a paper Table)."""
    return Comparison(
        links=(c.links[i],),
        metrics=c.metrics,
        columns=c.columns,
        controllers=c.controllers,
        sources=c.sources,
        values=(c.values[i],),
        results=tuple((name, sm[i : i + 1]) for name, sm in c.results),
    )


def _table_caption(i: int) -> str:
    t = PUBLISHED_TABLES[i]
    return f"Table {t.number}: {t.title} (recomputed, published values beside)"


def _settings(rep: PaperReproduction) -> str:
    return (
        f"Lagrangian model, Table 2 parameters, Table 3 gains; unit steps at t = 0; "
        f"{rep.duration:g} s at {rep.dt:g} s"
    )


def _audit_verdict(rep: PaperReproduction) -> str:
    return (
        "Verdict: the printed model (eqs. 3-17) "
        + ("passes" if rep.audit_paper.ok else "is not a valid mechanical model")
        + "; ours "
        + ("passes" if rep.audit_lagrange.ok else "FAILS")
        + "."
    )


def _printed_runs_lines(rep: PaperReproduction) -> list[str]:
    return [
        f"{name} on the printed model: " + (msg or "integrated")
        for name, msg in rep.printed_model_runs.items()
    ]


def to_text(rep: PaperReproduction, *, precision: int = 4) -> str:
    """Render as plain text: settings, assumptions, Tables 4-6, audit, differences."""
    out = [
        "Reproduction of Kabir et al., Tables 4-6 and Figures 3, 8-10",
        _settings(rep),
        "",
        "Assumptions",
        _bullets(rep.assumptions),
        "",
    ]
    for i in range(len(rep.comparison.links)):
        out += [
            _table_caption(i),
            table_text(_link_comparison(rep.comparison, i), precision=precision),
        ]
    out += ["Model audit", rep.audit_paper.summary(), "", rep.audit_lagrange.summary(), ""]
    out += [*_printed_runs_lines(rep), _audit_verdict(rep), ""]
    out += ["Why our figures differ from the published ones", _bullets(rep.differences)]
    return "\n".join(out) + "\n"


def to_markdown(rep: PaperReproduction, *, precision: int = 4) -> str:
    """Render as Markdown, with a table per link and the figures by file name."""
    out = [
        "# Reproduction of Kabir et al.: Tables 4-6 and Figures 3, 8-10",
        "",
        _settings(rep) + ".",
        "",
        "## Assumptions",
        "",
        *(f"- {s}" for s in rep.assumptions),
        "",
        "## Tables 4-6 recomputed",
        "",
    ]
    for i, link in enumerate(rep.comparison.links):
        table = table_markdown(_link_comparison(rep.comparison, i), precision=precision)
        lines = table.splitlines()
        if lines[:1] == [f"### {link}"]:  # the renderer's heading, documented
            lines = lines[1:]
        out += [f"### {_table_caption(i)}", *lines, ""]
    out += ["## Figures", ""]
    out += [
        f"- {item}: ![{name}]({name})"
        for name, item in FILES.items()
        if name.endswith((".png", ".gif"))
    ]
    out += ["", "## Model audit", ""]
    for audit in (rep.audit_paper, rep.audit_lagrange):
        out += ["```", audit.summary(), "```", ""]
    out += [*(f"- {line}" for line in _printed_runs_lines(rep)), "", _audit_verdict(rep), ""]
    out += ["## Why our figures differ from the published ones", ""]
    out += [f"- {s}" for s in rep.differences]
    return "\n".join(out) + "\n"


def _audit_dict(audit: AuditResult) -> dict[str, Any]:
    return {f.name: jsonable(getattr(audit, f.name)) for f in fields(audit)}


def to_json(rep: PaperReproduction, *, indent: int | None = 2) -> str:
    """Render as JSON; non-finite numbers are the strings ``"inf"``, ``"nan"``.

    Keys: ``kind``, ``settings``, ``gains``, ``comparison`` (as
    :func:`controlarm.report.to_json`: ``tables[link][metric][column]``),
    ``published`` (Tables 4-6 with their numbers and notes), ``audit``
    (``paper`` and ``lagrange``), ``printed_model_runs``, ``assumptions``,
    ``differences``, ``files``, ``timings``.
    """
    doc = {
        "kind": "controlarm.paper",
        "settings": {
            "duration": rep.duration,
            "dt": rep.dt,
            "step_amplitude": STEP_AMPLITUDE,
            "model": "lagrange",
            "rtol": RTOL,
            "atol": ATOL,
        },
        "gains": jsonable(rep.gains),
        "comparison": json.loads(table_json(rep.comparison)),
        "published": [
            {
                "table": t.number,
                "link": t.link,
                "title": t.title,
                "values": {c: jsonable(t.column(c)) for c in t.controllers},
                "notes": list(t.notes),
            }
            for t in PUBLISHED_TABLES
        ],
        "audit": {
            "paper": _audit_dict(rep.audit_paper),
            "lagrange": _audit_dict(rep.audit_lagrange),
        },
        "printed_model_runs": dict(rep.printed_model_runs),
        "assumptions": list(rep.assumptions),
        "differences": list(rep.differences),
        "files": dict(FILES),
        "optional_files": dict(OPTIONAL_FILES),
        "timings": jsonable(rep.timings),
    }
    return json.dumps(doc, indent=indent, allow_nan=False)


def figures(rep: PaperReproduction) -> dict[str, Figure]:
    """The figures by file name: open loop, one per link, torques. Never shown."""
    # lazy: only plotting needs matplotlib, so controlarm's import does not add it
    from ..plotting import plot_responses, plot_torques

    out: dict[str, Figure] = {"open_loop.png": plot_open_loop(rep.open_loop)}
    links = plot_responses(dict(rep.responses), layout="figures")
    for i, fig in enumerate(links):
        fig.suptitle(
            f"Unit step, Table 3 gains, Lagrangian model (cf. the paper's "
            f"{FILES[f'link{i + 1}.png']})"
        )
        out[f"link{i + 1}.png"] = fig
    torques = plot_torques(dict(rep.responses), layout="rows")
    torques.suptitle("Joint torques, unit steps, Table 3 gains, no torque limit")
    out["torques.png"] = torques
    return out


def _png_bytes(fig: Figure) -> bytes:
    # lazy: only plotting needs matplotlib, so controlarm's import does not add it
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)  # Agg, whatever the default backend: no display needed
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def _outputs() -> tuple[str, ...]:
    """The files :func:`write_results` writes here: :data:`FILES`, and the MP4 with ffmpeg."""
    # lazy: only writing needs matplotlib, so controlarm's import does not add it
    from matplotlib import animation

    mp4 = animation.writers.is_available("ffmpeg")
    return (*FILES, *(OPTIONAL_FILES if mp4 else ()))


def _existing(out: Path) -> list[Path]:
    return [out / name for name in _outputs() if (out / name).exists()]


def _write_animation(rep: PaperReproduction, path: Path) -> None:
    """The arm along the PID's step, the reference pose (``q_ref``) dashed, into ``path``."""
    # lazy: the paper's arm only for its kinematics, matplotlib only when writing
    from ..animation import save_animation
    from ..arm import planar_arm

    save_animation(
        path,
        rep.responses[_ANIMATED],
        planar_arm(),
        title=f"{_ANIMATED}, unit steps, Table 3 gains",
        force=True,  # into the staging directory; the set is checked before
        **_ANIMATION,
    )


def write_results(
    rep: PaperReproduction, out: str | os.PathLike[str], *, force: bool = False
) -> tuple[Path, ...]:
    """Write the figures, the animation, ``report.md`` and ``report.json`` into ``out``, as a set.

    The animation is the arm along the PID's unit step with the reference
    pose dashed (:func:`controlarm.animation.save_animation`): ``step.gif``,
    and ``step.mp4`` too where ffmpeg is on the PATH (:data:`OPTIONAL_FILES`).
    Every file is first written in full into a staging directory inside
    ``out`` (same file system); only when all of them are written are they
    moved into place with :func:`os.replace` (renames, which need no space).
    A failure while writing (a full disk, an interrupt) removes the staging
    directory and leaves ``out`` as it was: never new figures beside the
    previous run's reports. Files in ``out`` that are not outputs are never
    touched.

    Parameters
    ----------
    rep : PaperReproduction
    out : path
        Directory, created if missing.
    force : bool
        Overwrite existing files; without it an existing file raises.

    Returns
    -------
    tuple of Path
        The files written, in the order of :data:`FILES` (then the MP4).

    Raises
    ------
    FileExistsError
        If one of the files exists and ``force`` is false (nothing written).
    NotADirectoryError
        If ``out`` exists and is not a directory.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a directory")
    if not force and (existing := _existing(out)):
        raise FileExistsError(f"{existing[0]} exists; pass --force to overwrite it")
    contents = {name: _png_bytes(fig) for name, fig in figures(rep).items()}
    contents["report.md"] = to_markdown(rep).encode()
    contents["report.json"] = to_json(rep).encode()
    names = _outputs()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
    try:
        for name in names:
            if name.startswith("step."):
                _write_animation(rep, staging / name)
            else:
                write_atomic(staging / name, contents[name])
        if not force and (existing := _existing(out)):  # appeared while we worked
            raise FileExistsError(f"{existing[0]} exists; pass --force to overwrite it")
        for name in names:
            os.replace(staging / name, out / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return tuple(out / name for name in names)
