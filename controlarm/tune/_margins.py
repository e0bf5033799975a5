"""The loop margins of a tuned controller over the workspace, for the report.

Not a requirement: what the default run states beside the step metrics (the
worst gain, phase and disk margin of each joint's loop over a grid of poses,
:func:`~controlarm.loop_margins`), so that a reader sees how much the tuned
loop can lose before it goes unstable, and where.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .._typing import Gains
from ..analysis import loop_margins, margins_table, pose_grid
from ..analysis._margins import _worst
from ._problem import TuningProblem

__all__ = ["POSES", "MarginsSummary", "margins_of"]

POSES = 64
"""About how many poses the report's grid has (``round(64 ** (1 / n))`` per joint, at
least 2: 4 x 4 x 4 on the paper's arm, 2^6 on a 6-joint arm)."""


@dataclass(frozen=True)
class MarginsSummary:
    """The worst margins of each joint's loop over a grid of poses.

    Attributes
    ----------
    poses : int
        Poses of the grid (each joint's range, or ``[-pi, pi]`` without limits).
    text : str
        :func:`~controlarm.margins_table` of them (or why there is none).
    worst : tuple of dict
        Per joint (0-based ``joint``): ``gain_margin`` (dB, closest to 0),
        ``phase_margin`` (deg) and ``disk_margin``, each the smallest over the
        poses, with the pose where it occurs (``*_pose``, rad).
    input_disk_margin : float
        The smallest multi-loop disk margin at the plant input.
    """

    poses: int
    text: str
    worst: tuple[dict[str, Any], ...] = ()
    input_disk_margin: float = math.nan


def margins_of(problem: TuningProblem, gains: Gains, poses: int = POSES) -> MarginsSummary:
    """The margins of ``problem``'s controller with ``gains`` over about ``poses`` poses of
    its arm (0: none); a controller whose loops cannot be linearised says why."""
    arm = problem.arm
    per = max(2, round(poses ** (1 / arm.n_links)))
    grid = pose_grid(arm, per)
    try:
        records = loop_margins(arm, problem.controller_for(gains), grid)
    except (ValueError, NotImplementedError, TypeError) as exc:
        return MarginsSummary(len(grid), f"Loop margins: not computed ({exc})")
    held = [r for r in records if r.held]
    worst = []
    for j in range(arm.n_links):
        row: dict[str, Any] = {"joint": j}
        for key in ("gain_margin", "phase_margin", "disk_margin"):
            r = _worst([r for r in held if r.joint == j], key)
            row[key] = math.nan if r is None else float(getattr(r, key))
            row[f"{key}_pose"] = None if r is None else [float(v) for v in r.pose]
        worst.append(row)
    multi = _worst(held, "input_disk_margin")
    text = margins_table(records)
    if any(row["gain_margin"] < 0 for row in worst):
        text += (
            "\n(a negative gain margin is how far the loop gain may fall before the loop goes "
            "unstable: where gravity pulls a link away from its pose, the loop needs a "
            "minimum gain)"
        )
    return MarginsSummary(
        len(grid),
        text,
        tuple(worst),
        math.nan if multi is None else float(multi.input_disk_margin),
    )
