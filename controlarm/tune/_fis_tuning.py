"""Tuning a fuzzy PD's FIS with its gains: which parts, the coding, the controller.

A problem of the ``fuzzy_pd`` kind whose ``tunable`` names ``"mf"`` (the input
membership functions) and/or ``"rules"`` (the Sugeno consequents) besides its gains
tunes the FIS too: the decision vector is the gains' coding followed by a
:class:`~controlarm.tune._fis_coding.FISCoding` of the start FIS (the kind's, the
paper's; with ``fis_symmetric`` its negative and positive halves tied, the surface
odd), the controller has the FIS's numbers as its block parameter ``"fis"``, and the
tuned gains carry them under ``"fis"`` (the whole description's vector either way).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._typing import Gains
from .._validation import did_you_mean
from ..fuzzy import FIS, paper_fis, with_parameters
from ._fis_coding import FISCoding, FISGainCoding
from ._gains import GainCoding

if TYPE_CHECKING:
    from ._kinds import ControllerKind
    from ._problem import TuningProblem

__all__ = ["check_tunable", "fis_options", "join_fis", "start_fis", "tuned_fis"]


def check_system_tunable(sys: Any, tunable: Sequence[str] | None, n: int) -> None:
    """``tunable`` of a controller system's problem: at least one, each a parameter of
    ``sys`` with one value per link (``n``); a ValueError naming what is wrong otherwise."""
    if not tunable:
        raise ValueError(
            f"a controller system needs tunable=(names of its gains); {sys.name!r} has "
            f"parameters {sorted(k.split('.', 1)[1] for k in sys.params)}"
        )
    for key in tunable:
        full = f"{sys.name}.{key}"
        if full not in sys.params:
            known = sorted(k.split(".", 1)[1] for k in sys.params)
            raise ValueError(
                f"tunable {key!r} is not a parameter of {sys.name!r} "
                f"(it has {known}){did_you_mean(key, known)}"
            )
        if np.size(sys.params[full]) != n:
            raise ValueError(
                f"tunable {key!r} of {sys.name!r} has {np.size(sys.params[full])} "
                f"entries, the arm {n} links"
            )


def check_tunable(kind: ControllerKind, tunable: Sequence[str]) -> None:
    """``tunable`` of a kind's problem: gains of the kind, or parts of its FIS, at least
    one gain; a ValueError naming what is wrong otherwise."""
    allowed = (*kind.gains, *kind.fis_parts)
    bad = [k for k in tunable if k not in allowed]
    if bad or not tunable or len(set(tunable)) != len(tunable):
        parts = f" or parts of its FIS {kind.fis_parts}" if kind.fis_parts else ""
        raise ValueError(
            f"tunable must name gains of {kind.name!r} {kind.gains}{parts}, each once, got "
            f"{tuple(tunable)!r}" + (f" ({bad[0]!r} is neither)" if bad else "")
        )
    if not any(k in kind.gains for k in tunable):
        raise ValueError(
            f"tunable must name at least one gain of {kind.name!r} {kind.gains} besides its "
            f"FIS's parts, got {tuple(tunable)!r}"
        )


def start_fis(problem: TuningProblem) -> FIS:
    """The FIS the tuning starts from: the kind's (the paper's)."""
    return paper_fis()


def _coding(problem: TuningProblem) -> FISCoding:
    parts = problem.fis_parts
    return FISCoding.for_fis(
        start_fis(problem),
        mf="mf" in parts,
        rules="rules" in parts,
        radius=problem.fis_radius,
        symmetric=problem.fis_symmetric,
    )


def join_fis(problem: TuningProblem, coding: GainCoding) -> GainCoding:
    """The gains' ``coding``, followed by the FIS's when the problem tunes it."""
    if not problem.fis_parts:
        return coding
    return FISGainCoding.joined(coding, _coding(problem))


def tuned_fis(problem: TuningProblem, gains: Gains) -> FIS:
    """The FIS of tuned ``gains`` (``gains["fis"]``; the start FIS without it)."""
    fis = start_fis(problem)
    if "fis" not in gains:
        return fis
    return with_parameters(fis, gains["fis"], spec=_coding(problem).spec)


def fis_options(problem: TuningProblem, gains: Gains | None) -> dict[str, Any]:
    """The fuzzy PD factory's ``fis`` and ``tunable_fis`` for ``gains``: the tuned FIS
    built in where ``gains`` has one, else the start FIS as the block parameter ``fis``
    (placeholder values, overridden as ``"<name>.fis"`` by the NLP and the checks)."""
    if not problem.fis_parts:
        return {}
    if gains is not None and "fis" in gains:
        return {"fis": tuned_fis(problem, gains)}
    fis = start_fis(problem)
    return {"fis": fis, "tunable_fis": _coding(problem).spec}
