"""How one input's MFs follow from its slice of a FIS coding's vector.

Two codings of an input's ``trimf`` MFs by box-bounded variables (see
:mod:`controlarm.tune._fis_coding` for the mapping): :func:`_input_plan` frees every
MF, :func:`_mirrored_plan` the lower half only, the upper half its mirror image about 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..fuzzy import FIS, fis_parameters

__all__: list[str] = []  # private helpers of _fis_coding

_SPREAD = math.log(3.0)  # the box of every log-coded share at radius 1
_SAFETY = 1.5  # the overlap kept over the description's gap
_SYMMETRY_RTOL = 1e-9  # a symmetric FIS's mirror images, relative to a range's width


@dataclass(frozen=True)
class _Input:
    """How one input variable's MFs follow from its slice of the vector."""

    j: int
    order: tuple[int, ...]  # MF indices sorted by peak
    p_lo: float
    p_hi: float
    gaps: tuple[float, ...]  # K + 1 start gaps of the peaks' chain
    outer: tuple[float, float]  # E, E'
    rho: tuple[float, ...]  # per pair: c_k's share of D_k
    lam: tuple[float, ...]  # per pair: a_{k+1}'s share of D_k
    at: int  # first entry in the vector


def _log(v: float) -> float:
    return math.log(v) if v > 0 else -math.inf


class _Plan:
    """The vector's layout, bounds and names, built entry by entry."""

    def __init__(self) -> None:
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.start: list[float] = []
        self.names: list[str] = []

    def add(self, name: str, start: float, lo: float, hi: float) -> None:
        if not lo <= start <= hi:  # pragma: no cover - the bounds are built around start
            raise RuntimeError(f"{name}: start {start} outside [{lo}, {hi}]")
        self.names.append(name)
        self.start.append(start)
        self.lower.append(lo)
        self.upper.append(hi)


def _gap_of(fis: FIS, j: int, slack: float, min_gap: float) -> float:
    """The description's gap for a strict inequality of input ``j`` (its ``_Builder.gap``)."""
    lo, hi = fis.inputs[j].range
    return min(min_gap * (hi - lo), slack / 2)


def _sorted_trimfs(fis: FIS, j: int) -> tuple[tuple[int, ...], np.ndarray, np.ndarray, np.ndarray]:
    """Input ``j``'s MF indices sorted by peak and their ``a, b, c``, checked tunable."""
    var = fis.inputs[j]
    bad = [mf.name for mf in var.mfs if mf.type != "trimf"]
    if bad or len(var.mfs) < 2:
        raise ValueError(
            f"tuning the MFs of input {var.name!r} needs two or more trimf MFs, got "
            f"{[(mf.name, mf.type) for mf in var.mfs]}"
        )
    order = tuple(sorted(range(len(var.mfs)), key=lambda k: var.mfs[k].params[1]))
    a, b, c = (np.array([var.mfs[k].params[i] for k in order]) for i in range(3))
    lo, hi = var.range
    if not (np.all(a < b) and np.all(b < c) and np.all(np.diff(b) > 0)):
        raise ValueError(
            f"tuning the MFs of input {var.name!r} needs a < b < c in every trimf and "
            f"distinct peaks, got {[var.mfs[k].params for k in order]}"
        )
    if not (a[0] < min(b[0], lo) and c[-1] > max(b[-1], hi)):
        raise ValueError(
            f"tuning the MFs of input {var.name!r} needs its outermost MFs to reach past the "
            f"range {var.range} (a shoulder at the end is not supported), got "
            f"{var.mfs[order[0]].params} and {var.mfs[order[-1]].params}"
        )
    if not np.all(c[:-1] > a[1:]):
        raise ValueError(f"input {var.name!r}: neighbouring MFs do not overlap")
    return order, a, b, c


def _smallest_gap(gaps: Sequence[float], g: int, total: float, spread: float) -> float:
    """The smallest value over the box of gap ``g`` of a peaks' chain of length ``total``
    (the last gap's weight fixed, the others' within ``exp(+-spread)``)."""
    free = len(gaps) - 1
    own = gaps[g] * math.exp(-spread) if g < free else gaps[g]
    others = sum(x * math.exp(spread) for i, x in enumerate(gaps[:free]) if i != g)
    fixed = gaps[-1] if g < free else 0.0
    return total * own / (own + others + fixed)


@dataclass(frozen=True)
class _Pair:
    """Two neighbouring MFs (by peak) of an input: what bounds their feet's shares."""

    k: int  # the lower one's position by peak
    d_min: float  # the smallest peak gap D_k over the box
    rho: float  # c_k's share of D_k in the start FIS
    lam: float  # a_{k+1}'s share
    slack: float  # the start's overlap c_k - a_{k+1}
    total: float  # the chain's length (a cap of D_k)


def _add_pair(
    plan: _Plan,
    fis: FIS,
    j: int,
    pair: _Pair,
    room: tuple[float, float],
    spread: float,
    min_gap: float,
    *,
    one: bool = False,
) -> None:
    """The log shares of a pair's inner feet (``one``: the right foot only, the left its
    mirror image), bounded so the two MFs overlap over the whole box."""
    var, tag, k = fis.inputs[j], f"input{j + 1}", pair.k
    gap = _gap_of(fis, j, pair.slack, min_gap)
    f = (1 + _SAFETY * gap / pair.d_min) / (pair.rho + pair.lam)
    if not f < 1 or pair.d_min * min(pair.rho, pair.lam) * f <= _SAFETY * gap:
        raise ValueError(
            f"input {var.name!r}: MFs {k + 1} and {k + 2} (by peak) overlap too little to "
            "be tuned by construction; widen them or pass a smaller radius"
        )
    low = max(math.log(f), -spread)
    # c_k <= P_hi + total (rho' - 1) and a_{k+1} >= P_lo - total (lambda' - 1): the
    # caps keep the feet within the description's location bounds
    sides = (("right", pair.rho, room[1]), ("left", pair.lam, room[0]))
    for name, s0, space in sides[:1] if one else sides:
        top = max(0.0, min(spread, _log((1 + space / pair.total) / s0)))
        if s0 >= 1:  # a foot at or past the neighbouring peak keeps its share of the gap
            # (a fixed variable): reaching it, no flat zone opens around that peak (a
            # zero slope there), and not moving past it, no thin zone opens either
            # (three MFs firing within the foot's excess, the surface steep there)
            top = own_low = 0.0
        else:
            own_low = low
        plan.add(f"{tag}: log {name} foot share, peaks {k + 1}-{k + 2}", 0.0, own_low, top)


def _add_outer(
    plan: _Plan,
    fis: FIS,
    j: int,
    side: str,
    e0: float,
    space: float,
    own: float,
    spread: float,
    min_gap: float,
) -> None:
    """The log of an outermost MF's outer foot beyond the peaks' interval."""
    if e0 * math.exp(-spread) <= _SAFETY * _gap_of(fis, j, own, min_gap):
        raise ValueError(
            f"input {fis.inputs[j].name!r}: its outermost MF at the {side} end is too narrow "
            "to be tuned by construction"
        )
    top = max(0.0, min(spread, _log(space / e0)))
    plan.add(f"input{j + 1}: log outer foot ({side} end)", 0.0, -spread, top)


def _input_plan(fis: FIS, j: int, plan: _Plan, radius: float, min_gap: float) -> _Input:
    var = fis.inputs[j]
    order, a, b, c = _sorted_trimfs(fis, j)
    lo, hi = var.range
    w = hi - lo
    p_lo, p_hi = (a[0] + min(b[0], lo)) / 2, (c[-1] + max(b[-1], hi)) / 2
    gaps = np.diff(np.r_[p_lo, b, p_hi])
    spread = radius * _SPREAD
    at = len(plan.start)
    for k in range(len(b)):
        plan.add(f"input{j + 1}: log share of the gap before peak {k + 1}", 0.0, -spread, spread)
    outer = (p_lo - a[0], c[-1] - p_hi)
    room = (p_lo - (lo - w), (hi + w) - p_hi)  # the description's location bounds
    for side, e0, space, own in zip(
        ("low", "high"), outer, room, (b[0] - a[0], c[-1] - b[-1]), strict=True
    ):
        _add_outer(plan, fis, j, side, e0, space, float(own), spread, min_gap)
    rho, lam = (c[:-1] - b[:-1]) / np.diff(b), (b[1:] - a[1:]) / np.diff(b)
    total = p_hi - p_lo
    for k in range(len(b) - 1):
        d_min = _smallest_gap(gaps, k + 1, total, spread)
        pair = _Pair(k, d_min, rho[k], lam[k], float(c[k] - a[k + 1]), total)
        _add_pair(plan, fis, j, pair, room, spread, min_gap)
    return _Input(
        j, order, float(p_lo), float(p_hi), tuple(gaps), outer, tuple(rho), tuple(lam), at
    )


def _mf_values(inp: _Input, z: Any, exp: Callable[[Any], Any]) -> dict[int, tuple[Any, Any, Any]]:
    """Per MF index: ``(a, b, c)`` of input ``inp`` from the vector ``z``."""
    K = len(inp.order)
    weights = [g * exp(z[inp.at + k]) for k, g in enumerate(inp.gaps[:-1])] + [inp.gaps[-1]]
    total = weights[0]
    for wgt in weights[1:]:
        total = total + wgt
    span = inp.p_hi - inp.p_lo
    peaks, acc = [], 0.0
    for k in range(K):
        acc = acc + weights[k]
        peaks.append(inp.p_lo + span * acc / total)
    at = inp.at + K
    left = [inp.p_lo - inp.outer[0] * exp(z[at])]
    right: list[Any] = []
    for k in range(K - 1):
        d = peaks[k + 1] - peaks[k]
        right.append(peaks[k] + d * inp.rho[k] * exp(z[at + 2 + 2 * k]))
        left.append(peaks[k + 1] - d * inp.lam[k] * exp(z[at + 3 + 2 * k]))
    right.append(inp.p_hi + inp.outer[1] * exp(z[at + 1]))
    return {m: (left[q], peaks[q], right[q]) for q, m in enumerate(inp.order)}


# --- symmetric: MF k and its mirror n-1-k tied about 0 ---------------------


@dataclass(frozen=True)
class _Mirrored:
    """How one input's MFs, mirror images about 0, follow from its slice of the vector."""

    j: int
    order: tuple[int, ...]  # MF indices sorted by peak
    p_lo: float  # the peaks' interval is (p_lo, -p_lo)
    gaps: tuple[float, ...]  # h + 1 start gaps of P_lo -> b_1 -> ... -> b_h -> 0
    outer: float  # E
    rho: tuple[float, ...]  # per pair of the lower half (and the central pair)
    lam: tuple[float, ...]
    at: int


def _check_symmetric(fis: FIS, mf: bool) -> None:
    """A ValueError naming the variable unless ``fis`` is odd about 0 (to 1e-9 of a width)."""
    for words, variables in (("input", fis.inputs), ("output", fis.outputs)):
        for var in variables:
            lo, hi = var.range
            if abs(lo + hi) > _SYMMETRY_RTOL * (hi - lo):
                raise ValueError(
                    f"symmetric=True needs every range symmetric about 0 (an odd surface); "
                    f"{words} {var.name!r} has range {var.range}"
                )
    for j, var in enumerate(fis.inputs if mf else ()):
        order, a, b, c = _sorted_trimfs(fis, j)
        tol = _SYMMETRY_RTOL * (var.range[1] - var.range[0])
        for q in range((len(order) + 1) // 2):
            r = len(order) - 1 - q
            if max(abs(a[q] + c[r]), abs(b[q] + b[r]), abs(c[q] + a[r])) > tol:
                m0, m1 = var.mfs[order[q]], var.mfs[order[r]]
                raise ValueError(
                    f"symmetric=True needs input {var.name!r}'s MFs mirrored about 0 (by "
                    f"peak, MF k [a, b, c] and MF n-1-k [-c, -b, -a]); got {m0.name!r} "
                    f"{list(m0.params)} and {m1.name!r} {list(m1.params)}"
                )
    try:
        fis_parameters(fis, symmetric=True)  # the rules mirrored, the consequents odd
    except ValueError as exc:
        raise ValueError(f"{exc} (the FIS {fis.name!r} is not odd about 0)") from None


def _mirrored_plan(fis: FIS, j: int, plan: _Plan, radius: float, min_gap: float) -> _Mirrored:
    """The lower half's variables of input ``j``: its ``h = K // 2`` peaks in ``(P_lo, 0)``,
    its outer foot, its pairs' inner feet; the upper half mirrors it, a middle MF is
    ``[a, 0, -a]``, and the central pair of an even count shares one foot share."""
    var = fis.inputs[j]
    order, a, b, c = _sorted_trimfs(fis, j)
    lo, hi = var.range
    K, h = len(b), len(b) // 2
    p_lo = (a[0] + min(b[0], lo)) / 2
    ends = [*b[:h], *([0.0] if K % 2 else [])]
    gaps = np.diff(np.r_[p_lo, b[:h], 0.0])
    spread, total = radius * _SPREAD, -p_lo
    at = len(plan.start)
    for k in range(h):
        plan.add(f"input{j + 1}: log share of the gap before peak {k + 1}", 0.0, -spread, spread)
    space = p_lo - (lo - (hi - lo))  # the description's location bounds, both ends
    _add_outer(plan, fis, j, "low", p_lo - a[0], space, float(b[0] - a[0]), spread, min_gap)
    rho, lam = [], []
    for k in range(len(ends) - 1):
        d = ends[k + 1] - ends[k]
        rho.append(float((c[k] - b[k]) / d))
        lam.append(float((ends[k + 1] - a[k + 1]) / d))
        d_min = _smallest_gap(gaps, k + 1, total, spread)
        pair = _Pair(k, d_min, rho[-1], lam[-1], float(c[k] - a[k + 1]), total)
        _add_pair(plan, fis, j, pair, (space, space), spread, min_gap)
    if K % 2 == 0:  # the central pair: c_{h-1} free, a_h = -c_{h-1}, D = -2 b_{h-1}
        share = float((c[h - 1] - b[h - 1]) / (-2 * b[h - 1]))
        rho.append(share)
        lam.append(share)
        d_min = 2 * _smallest_gap(gaps, h, total, spread)
        pair = _Pair(h - 1, d_min, share, share, float(2 * c[h - 1]), 2 * total)
        _add_pair(plan, fis, j, pair, (space, space), spread, min_gap, one=True)
    return _Mirrored(
        j, order, float(p_lo), tuple(gaps), float(p_lo - a[0]), tuple(rho), tuple(lam), at
    )


def _mirrored_values(
    inp: _Mirrored, z: Any, exp: Callable[[Any], Any]
) -> dict[int, tuple[Any, Any, Any]]:
    """Per MF index: ``(a, b, c)`` of a mirrored input from the vector ``z``."""
    K, h = len(inp.order), len(inp.order) // 2
    weights = [g * exp(z[inp.at + k]) for k, g in enumerate(inp.gaps[:-1])] + [inp.gaps[-1]]
    total = weights[0]
    for wgt in weights[1:]:
        total = total + wgt
    peaks, acc = [], 0.0
    for k in range(h):
        acc = acc + weights[k]
        peaks.append(inp.p_lo - inp.p_lo * acc / total)
    at = inp.at + h + 1
    ends = peaks + ([0.0] if K % 2 else [])
    left = [inp.p_lo - inp.outer * exp(z[at - 1])]
    right: list[Any] = []
    for k in range(len(ends) - 1):
        d = ends[k + 1] - ends[k]
        right.append(ends[k] + d * inp.rho[k] * exp(z[at + 2 * k]))
        left.append(ends[k + 1] - d * inp.lam[k] * exp(z[at + 1 + 2 * k]))
    if K % 2 == 0:
        d = -2 * peaks[-1]
        right.append(peaks[-1] + d * inp.rho[-1] * exp(z[at + 2 * (len(ends) - 1)]))
    lower = list(zip(left[:h], peaks, right, strict=True))
    middle = [(left[h], 0.0, -left[h])] if K % 2 else []
    mfs = lower + middle + [(-c, -b, -a) for a, b, c in reversed(lower)]
    return {m: mfs[q] for q, m in enumerate(inp.order)}
