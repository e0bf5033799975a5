"""The paper's constants and its reproduction: ``python -m controlarm.paper``.

Kabir et al., "Performance analysis of PID, PD and fuzzy controllers for
position control of 3-DOF robot manipulator": Table 2 is
:meth:`controlarm.ArmParams.paper`, Table 3 is :data:`controlarm.PAPER_GAINS`,
and the published step-response figures of Tables 4-6 are the frozen
:data:`PUBLISHED_TABLES`.

:func:`reproduce` runs the paper's experiment on the correct (Lagrangian)
model with Table 3's gains and returns a :class:`PaperReproduction`: the
open-loop response (Figure 3), the closed-loop unit-step responses of PID, PD
and FLC (Figures 8-10), Tables 4-6 recomputed beside the published values,
the audit of the printed and of the derived model, the assumptions the paper
leaves open, and why our figures differ from the published ones.  It writes
nothing; :func:`to_text`, :func:`to_markdown`, :func:`to_json` and
:func:`figures` render it, :func:`write_results` writes the files (the
figures, the reports and an animation of the PID's step, ``step.gif``, with
``step.mp4`` where ffmpeg is installed), and :func:`main` is the command
line::

    python -m controlarm.paper [--out DIR] [--duration S] [--dt S] [--force]

Examples
--------
>>> from controlarm.paper import TABLE_4, published_values
>>> TABLE_4.value("PD", "undershoot")
16.1508
>>> published_values()["PID"][2]["rise_time"]  # Table 6, link 3
0.3583
"""

from ..controllers import PAPER_GAINS
from ._cli import main
from ._constants import (
    CONTROLLERS,
    PUBLISHED_TABLES,
    STEP_AMPLITUDE,
    TABLE_4,
    TABLE_5,
    TABLE_6,
    PublishedTable,
    published_values,
)
from ._experiment import PaperReproduction, paper_controllers, reproduce
from ._render import FILES, OPTIONAL_FILES, figures, to_json, to_markdown, to_text, write_results

__all__ = [
    "CONTROLLERS",
    "FILES",
    "OPTIONAL_FILES",
    "PAPER_GAINS",
    "PUBLISHED_TABLES",
    "STEP_AMPLITUDE",
    "TABLE_4",
    "TABLE_5",
    "TABLE_6",
    "PaperReproduction",
    "PublishedTable",
    "figures",
    "main",
    "paper_controllers",
    "published_values",
    "reproduce",
    "to_json",
    "to_markdown",
    "to_text",
    "write_results",
]
