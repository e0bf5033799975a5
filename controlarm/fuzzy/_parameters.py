"""A FIS's numbers as one flat, named parameter vector with its natural constraints.

:func:`fis_parameters` describes which numbers of a :class:`FIS` are free, under
which names, with which bounds and linear rows ``A p <= b``;
:func:`~controlarm.fuzzy.with_parameters` (in :mod:`._fit`) is its inverse.

Names use MATLAB's 1-based numbering of variables and MFs (the ``.fis`` file's
``[Input1]``, ``MF2=``) and 0-based parameter positions: ``"input1.mf2.params[0]"``
is ``a`` of a ``trimf [a b c]`` MF 2 of input 1; ``"output1.mf3.params[0]"`` a
consequent, the constant of Sugeno output MF 3 (a ``linear`` MF's ``params[0..n-1]``
are its input coefficients, ``params[n]`` its constant), or a parameter of a
Mamdani output MF. ``mf=True`` frees the input MFs, ``rules=True`` the output MFs
(what the rules conclude); numbers tied to others (mirror images, equal
parameters) follow them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import reject_unknown
from ._model import FIS, MembershipFunction, Variable

__all__ = ["FISParameters", "fis_parameters"]

# Per MF type: its own order (positions that must be non-decreasing); its peak
# (where it is highest) as a linear combination of its parameters; the positions
# of the ends of a finite support (None: positive to infinity on that side); its
# mirror image about a centre m, where position i takes position perm[i] as a
# location ("l": 2 m - p), a width ("w": p), a slope ("s": -p) or a slope kept ("k":
# |sig1 - sig2| mirrored is |sig2' - sig1'| with the same slopes).
_SHAPE: dict[str, tuple[Any, ...]] = {  # order, peak, left, right, perm, kinds
    "trimf": ((0, 1, 2), ((1, 1.0),), 0, 2, (2, 1, 0), "lll"),
    "trapmf": ((0, 1, 2, 3), ((1, 0.5), (2, 0.5)), 0, 3, (3, 2, 1, 0), "llll"),
    "pimf": ((0, 1, 2, 3), ((1, 0.5), (2, 0.5)), 0, 3, (3, 2, 1, 0), "llll"),
    "gaussmf": ((), ((1, 1.0),), None, None, (0, 1), "wl"),
    "gauss2mf": ((1, 3), ((1, 0.5), (3, 0.5)), None, None, (2, 3, 0, 1), "wlwl"),
    "gbellmf": ((), ((2, 1.0),), None, None, (0, 1, 2), "wwl"),
    "sigmf": ((), ((1, 1.0),), None, None, (0, 1), "sl"),
    "dsigmf": ((1, 3), ((1, 0.5), (3, 0.5)), None, None, (2, 3, 0, 1), "klkl"),
    "psigmf": ((1, 3), ((1, 0.5), (3, 0.5)), None, None, (2, 3, 0, 1), "slsl"),
    "smf": ((0, 1), ((1, 1.0),), 0, None, (1, 0), "ll"),
    "zmf": ((0, 1), ((0, 1.0),), None, 1, (1, 0), "ll"),
}
_ORDER = {t: v[0] for t, v in _SHAPE.items()}
_PEAK = {t: v[1] for t, v in _SHAPE.items()}
_LEFT = {t: v[2] for t, v in _SHAPE.items() if v[2] is not None}
_RIGHT = {t: v[3] for t, v in _SHAPE.items() if v[3] is not None}
_MIRROR = {t: (v[4], v[5]) for t, v in _SHAPE.items()} | {"constant": ((0,), "l")}
_MIRROR_TYPE = {"smf": "zmf", "zmf": "smf"}
_SYMMETRY_RTOL = 1e-9

Slot = tuple[int, int, int, int]  # (0 input / 1 output, variable, MF, position)
Affine = tuple[float, tuple[tuple[int, float], ...]]  # const + sum(coef * p[k])


@dataclass(frozen=True, eq=False)
class FISParameters:
    """The tunable numbers of a FIS as a flat vector, from :func:`fis_parameters`.

    Parameters
    ----------
    fis : FIS
        The system described; its numbers are :attr:`values`.
    names : tuple of str
        One name per entry (see :mod:`controlarm.fuzzy._parameters`).
    values : numpy.ndarray, shape (n,)
        The FIS's own values.
    lower, upper : numpy.ndarray, shape (n,)
        Bounds (``-inf``/``inf`` where there is no natural one).
    A, b : numpy.ndarray, shapes (m, n) and (m,)
        Linear rows ``A p <= b`` (see :func:`fis_parameters`), which
        :attr:`values` satisfy.
    constraint_names : tuple of str
        One description per row.
    mf, rules, symmetric : bool
        The selection it was built with.
    expressions : tuple
        Per number of the full FIS (inputs' MFs, then outputs'), how it
        follows from the vector: ``(const, ((k, coef), ...))``.

    Examples
    --------
    >>> from controlarm.fuzzy import fis_parameters, paper_fis
    >>> spec = fis_parameters(paper_fis())
    >>> len(spec), spec.names[:2]
    (23, ('input1.mf1.params[0]', 'input1.mf1.params[1]'))
    """

    fis: FIS
    names: tuple[str, ...]
    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    A: np.ndarray
    b: np.ndarray
    constraint_names: tuple[str, ...]
    mf: bool
    rules: bool
    symmetric: bool
    expressions: tuple[Affine, ...]

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of the entry called ``name`` in the vector."""
        if name not in self.names:
            reject_unknown("parameter name", [name], self.names)
        return self.names.index(name)

    def violation(self, values: Any) -> float:
        """Largest violation of the bounds and rows at ``values`` (0 when feasible).

        A row met to rounding (``A p - b <= 8 eps (|A| |p| + |b|)``) counts as met.
        """
        p = _vector(self, values)
        rows = self.A @ p - self.b
        rows[rows <= 8 * np.finfo(float).eps * (abs(self.A) @ abs(p) + abs(self.b))] = 0.0
        return float(max([0.0, *(self.lower - p), *(p - self.upper), *rows]))

    def full_expressions(self, p: Any) -> list[Any]:
        """The full FIS's numbers from ``p`` (floats, or CasADi expressions)."""
        out: list[Any] = []
        for const, terms in self.expressions:
            if const == 0.0 and len(terms) == 1 and terms[0][1] == 1.0:
                out.append(p[terms[0][0]])  # a copy, bit for bit (even -0.0)
                continue
            acc: Any = const
            for k, coef in terms:
                acc = acc - p[k] if coef == -1.0 else acc + coef * p[k]
            out.append(acc)
        return out


def _slots(fis: FIS) -> list[Slot]:
    slots = []
    for side, variables in enumerate((fis.inputs, fis.outputs)):
        for j, var in enumerate(variables):
            for k, mf in enumerate(var.mfs):
                slots += [(side, j, k, i) for i in range(len(mf.params))]
    return slots


def _slot_name(slot: Slot) -> str:
    side, j, k, i = slot
    return f"{('input', 'output')[side]}{j + 1}.mf{k + 1}.params[{i}]"


def _variable(fis: FIS, side: int, j: int) -> Variable:
    return (fis.inputs, fis.outputs)[side][j]


def _peak(mf: MembershipFunction) -> float:
    return sum(c * mf.params[i] for i, c in _PEAK[mf.type])


def _by_peak(var: Variable) -> list[int]:
    """The variable's MF indices sorted by peak (stable)."""
    return sorted(range(len(var.mfs)), key=lambda k: _peak(var.mfs[k]))


class _Builder:
    """The derivation of every full-FIS number and the rows, step by step."""

    def __init__(self, fis: FIS, mf: bool, rules: bool, min_gap: float) -> None:
        self.fis = fis
        self.slots = _slots(fis)
        self.pos = {s: n for n, s in enumerate(self.slots)}
        self.value = [_variable(fis, s[0], s[1]).mfs[s[2]].params[s[3]] for s in self.slots]
        self.selected = [(s[0] == 0 and mf) or (s[0] == 1 and rules) for s in self.slots]
        # None: free; else (const, ((slot, coef), ...)) over other slots
        self.expr: list[Affine | None] = [
            None if sel else (v, ()) for sel, v in zip(self.selected, self.value, strict=True)
        ]
        self.min_gap = min_gap
        self.flags = (mf, rules)
        self.rows: list[tuple[dict[int, float], float, str]] = []

    def width(self, side: int, j: int) -> float:
        lo, hi = _variable(self.fis, side, j).range
        return hi - lo

    def tie(self, n: int, src: int, const: float = 0.0, coef: float = 1.0) -> None:
        self.expr[n] = (const, ((src, coef),))

    def resolve(self, n: int) -> tuple[float, dict[int, float]]:
        """Slot ``n`` as const + sum(coef * free slot) (ties point to lower slots or free ones)."""
        e = self.expr[n]
        if e is None:
            return 0.0, {n: 1.0}
        const, terms = e[0], dict[int, float]()
        for src, coef in e[1]:
            c, t = self.resolve(src)
            const += coef * c
            for k, v in t.items():
                terms[k] = terms.get(k, 0.0) + coef * v
        return const, terms

    def row(self, coefs: dict[int, float], rhs: float, what: str) -> None:
        self.rows.append((coefs, rhs, what))

    def gap(self, side: int, j: int, slack: float) -> float:
        return min(self.min_gap * self.width(side, j), slack / 2)


def _own_order(bld: _Builder) -> None:
    """Each MF's own order: ties where equal, gapped rows where strict."""
    for side, variables in enumerate((bld.fis.inputs, bld.fis.outputs)):
        for j, var in enumerate(variables):
            for k, mf in enumerate(var.mfs):
                selected = bld.flags[side]  # the numbers of an MF not selected stay as they are
                for i0, i1 in itertools.pairwise(_ORDER.get(mf.type, ()) if selected else ()):
                    n0, n1 = bld.pos[(side, j, k, i0)], bld.pos[(side, j, k, i1)]
                    what = f"{_slot_name((side, j, k, i0))} <= {_slot_name((side, j, k, i1))}"
                    slack = bld.value[n1] - bld.value[n0]
                    if slack < 0:
                        raise ValueError(
                            f"MF {mf.name!r} of {('input', 'output')[side]} {var.name!r} is "
                            f"not ordered: {mf.type} needs params[{i0}] <= params[{i1}], "
                            f"got {mf.params!r}"
                        )
                    if slack == 0:
                        if bld.selected[n1]:
                            bld.tie(n1, n0)  # the engine decides a == b on the values
                    else:
                        bld.row({n0: 1.0, n1: -1.0}, -bld.gap(side, j, slack), what)


def _signs(bld: _Builder) -> tuple[list[float], list[float]]:
    """Bounds per slot: widths keep their sign, locations stay near the range."""
    lower, upper = [-math.inf] * len(bld.slots), [math.inf] * len(bld.slots)
    for n, (side, j, k, i) in enumerate(bld.slots):
        var = _variable(bld.fis, side, j)
        mf, v, w = var.mfs[k], bld.value[n], bld.width(side, j)
        kind = _MIRROR[mf.type][1][i] if mf.type in _MIRROR else "s"
        if mf.type == "gbellmf" and i == 1:  # the exponent b keeps its sign
            lower[n], upper[n] = (min(1e-2, v / 2), math.inf) if v > 0 else (v, v)
        elif kind == "w":
            small, big = min(bld.min_gap * w, abs(v) / 2), max(w, 2 * abs(v))
            lower[n], upper[n] = (small, big) if v > 0 else (-big, -small)
        elif kind == "l":
            lo, hi = var.range
            lower[n], upper[n] = min(lo - w, v), max(hi + w, v)
    return lower, upper


def _peaks_and_coverage(bld: _Builder, coverage: bool) -> None:
    """Neighbouring peaks ordered; each input range covered (membership > 0)."""
    for side, variables in enumerate((bld.fis.inputs, bld.fis.outputs)):
        for j, var in enumerate(variables):
            if var.mfs[0].type not in _PEAK:
                continue  # Sugeno consequents
            order = _by_peak(var)
            peaks = [_peak_row(bld, side, j, k) for k in order]
            tag = f"{('input', 'output')[side]}{j + 1}"
            for a, b, k0, k1 in zip(peaks, peaks[1:], order, order[1:], strict=False):
                coefs = dict(a)
                for n, c in b.items():
                    coefs[n] = coefs.get(n, 0.0) - c
                bld.row(coefs, 0.0, f"{tag}: peak of mf{k0 + 1} <= peak of mf{k1 + 1}")
            if coverage and side == 0 and bld.flags[0]:
                _coverage(bld, j, var, order, peaks)


def _peak_row(bld: _Builder, side: int, j: int, k: int) -> dict[int, float]:
    mf = _variable(bld.fis, side, j).mfs[k]
    return {bld.pos[(side, j, k, i)]: c for i, c in _PEAK[mf.type]}


def _coverage(
    bld: _Builder, j: int, var: Variable, order: list[int], peaks: list[dict[int, float]]
) -> None:
    lo, hi = var.range
    ends = ((order[0], peaks[0], lo, 1.0, _LEFT), (order[-1], peaks[-1], hi, -1.0, _RIGHT))
    for k, peak, end, sign, support in ends:
        mf = var.mfs[k]
        name = f"input{j + 1}: mf{k + 1} reaches the range's {'low' if sign > 0 else 'high'} end"
        if mf.type not in support:
            continue  # positive on that whole side
        n = bld.pos[(0, j, k, support[mf.type])]
        if sign * (bld.value[n] - end) < 0:  # its support reaches past the end
            gap = bld.gap(0, j, sign * (end - bld.value[n]))
            bld.row({n: sign}, sign * end - gap, name)
        elif sign * (_peak(mf) - end) <= 0:  # a shoulder: fully on at the end (or beyond)
            bld.row({m: sign * c for m, c in peak.items()}, sign * end, name)
        else:
            raise ValueError(
                f"input {var.name!r} is not covered at {end!r}: its outermost MF "
                f"{mf.name!r} {mf.type} {list(mf.params)} is 0 there (pass coverage=False "
                "to drop the coverage rows)"
            )
    for k0, k1 in itertools.pairwise(order):
        t0, t1 = var.mfs[k0].type, var.mfs[k1].type
        if t0 not in _RIGHT or t1 not in _LEFT:
            continue
        right, left = bld.pos[(0, j, k0, _RIGHT[t0])], bld.pos[(0, j, k1, _LEFT[t1])]
        slack = bld.value[right] - bld.value[left]
        if slack <= 0:
            raise ValueError(
                f"input {var.name!r} has a gap between MFs {var.mfs[k0].name!r} and "
                f"{var.mfs[k1].name!r} (membership 0 on [{bld.value[right]!r}, "
                f"{bld.value[left]!r}]); pass coverage=False to drop the coverage rows"
            )
        what = f"input{j + 1}: mf{k0 + 1} and mf{k1 + 1} overlap"
        bld.row({left: 1.0, right: -1.0}, -bld.gap(0, j, slack), what)


# --- symmetry: the positive half mirrors the negative one ------------------


def _mirror_terms(bld: _Builder, src_mf: tuple[int, int, int], i: int, m: float) -> Affine:
    """Position ``i`` of the mirror image of MF ``src_mf`` about ``m``."""
    side, j, k = src_mf
    mf_type = _variable(bld.fis, side, j).mfs[k].type
    perm, kinds = _MIRROR[mf_type]
    src = bld.pos[(side, j, k, perm[i])]
    kind = kinds[i]
    if kind == "l":
        return 2.0 * m, ((src, -1.0),)
    return 0.0, ((src, 1.0 if kind in "wk" else -1.0),)


def _mirror_variable(bld: _Builder, side: int, j: int) -> None:
    """Tie a variable's MFs (sorted by peak) to their mirror images about its centre."""
    var = _variable(bld.fis, side, j)
    lo, hi = var.range
    m = (lo + hi) / 2
    order = _by_peak(var)
    n = len(order)
    for q in range((n + 1) // 2):
        neg, pos = order[q], order[n - 1 - q]
        t_neg, t_pos = var.mfs[neg].type, var.mfs[pos].type
        if t_neg not in _MIRROR or _MIRROR_TYPE.get(t_neg, t_neg) != t_pos:
            raise ValueError(
                f"symmetric=True needs mirror-image MFs; {var.name!r} pairs "
                f"{var.mfs[neg].name!r} ({t_neg}) with {var.mfs[pos].name!r} ({t_pos})"
            )
        for i in range(len(var.mfs[pos].params)):
            n_pos = bld.pos[(side, j, pos, i)]
            if not bld.selected[n_pos]:
                continue
            const, terms = _mirror_terms(bld, (side, j, neg), i, m)
            if neg != pos:
                bld.expr[n_pos] = (const, terms)
            elif terms[0][0] == n_pos:  # the middle MF maps this position onto itself
                if terms[0][1] == -1.0:
                    bld.expr[n_pos] = (const / 2, ())  # a location at m, a slope of 0
            elif terms[0][0] < n_pos:
                bld.expr[n_pos] = (const, terms)


def _mirror_rules(fis: FIS) -> list[dict[int, int]]:
    """Per Sugeno output, its MF pairing under the mirrored rules (1-based)."""
    sigma = []
    for var in fis.inputs:
        order = _by_peak(var)
        sigma.append({k + 1: order[len(order) - 1 - q] + 1 for q, k in enumerate(order)})
    table = {(r.antecedent, r.weight, r.connection): r for r in fis.rules}
    pairs: list[dict[int, int]] = [{} for _ in fis.outputs]
    for n, rule in enumerate(fis.rules, start=1):
        ante = tuple(
            0 if a == 0 else int(math.copysign(sigma[j][abs(a)], a))
            for j, a in enumerate(rule.antecedent)
        )
        partner = table.get((ante, rule.weight, rule.connection))
        if partner is None:
            raise ValueError(
                f"symmetric=True needs mirrored rules; rule {n} {list(rule.antecedent)} has "
                f"no rule {list(ante)} with the same weight and connection"
            )
        for o, (c, c2) in enumerate(zip(rule.consequent, partner.consequent, strict=True)):
            if (
                (c == 0) != (c2 == 0)
                or pairs[o].setdefault(c, c2) != c2
                or pairs[o].setdefault(c2, c) != c
            ):
                raise ValueError(
                    f"symmetric=True needs mirrored consequents; rule {n} concludes MF {c} of "
                    f"output {fis.outputs[o].name!r}, its mirror rule MF {c2}, which does not "
                    "match the other rules' pairing"
                )
    return pairs


def _mirror_consequents(bld: _Builder) -> None:
    """Antisymmetric Sugeno consequents: a mirrored rule concludes 2 m_out - z."""
    fis = bld.fis
    centres = [(v.range[0] + v.range[1]) / 2 for v in fis.inputs]
    for o, pairing in enumerate(_mirror_rules(fis)):
        var = fis.outputs[o]
        m = (var.range[0] + var.range[1]) / 2
        for c, c2 in pairing.items():
            if c == 0 or (
                c != c2 and (var.mfs[c - 1].params[-1], c) <= (var.mfs[c2 - 1].params[-1], c2)
            ):
                continue  # c is the free (lower) one of its pair
            k, k2 = c - 1, c2 - 1
            src = [bld.pos[(1, o, k2, i)] for i in range(len(var.mfs[k2].params))]
            if var.mfs[k].type != var.mfs[k2].type:
                raise ValueError(
                    f"symmetric=True: output {var.name!r} MFs {c} and {c2} mirror each other "
                    f"but have types {var.mfs[k].type} and {var.mfs[k2].type}"
                )
            n_c0 = bld.pos[(1, o, k, len(src) - 1)]
            slopes = tuple((s, -2.0 * mi) for s, mi in zip(src[:-1], centres, strict=False))
            if c != c2:
                for i, s in enumerate(src[:-1]):
                    bld.tie(bld.pos[(1, o, k, i)], s)
                bld.expr[n_c0] = (2.0 * m, ((src[-1], -1.0), *slopes))
            else:  # its own mirror: z(m_in) = m_out
                bld.expr[n_c0] = (m, tuple((s, coef / 2) for s, coef in slopes))


def _symmetric(bld: _Builder) -> None:
    for j in range(len(bld.fis.inputs)):
        _mirror_variable(bld, 0, j)
    if bld.fis.type == "mamdani":
        for j in range(len(bld.fis.outputs)):
            _mirror_variable(bld, 1, j)
    elif any(bld.selected[n] for n, s in enumerate(bld.slots) if s[0] == 1):
        _mirror_consequents(bld)
    for n, slot in enumerate(bld.slots):
        const, terms = bld.resolve(n)
        v = const + sum(c * bld.value[k] for k, c in terms.items())
        tol = _SYMMETRY_RTOL * max(bld.width(slot[0], slot[1]), abs(bld.value[n]))
        if abs(v - bld.value[n]) > tol:
            raise ValueError(
                f"symmetric=True needs a symmetric FIS: {_slot_name(slot)} is "
                f"{bld.value[n]!r}, its mirror image gives {v!r}"
            )


# --- the public functions --------------------------------------------------


def _check_flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def fis_parameters(
    fis: FIS,
    *,
    mf: bool = True,
    rules: bool = True,
    symmetric: bool = False,
    coverage: bool = True,
    min_gap: float = 1e-3,
) -> FISParameters:
    """Describe a FIS's tunable numbers as one flat, named, constrained vector.

    Parameters
    ----------
    fis : FIS
        The system (Sugeno or Mamdani).
    mf : bool, default True
        Free the input membership functions' parameters.
    rules : bool, default True
        Free what the rules conclude: the Sugeno output MFs (``constant``
        values, ``linear`` coefficients), or the Mamdani output MFs' parameters.
    symmetric : bool, default False
        Tie negative and positive halves: each variable's MFs, sorted by peak,
        pair off from the outside in, and the upper one of each pair is the
        mirror image of the lower one about the range's centre ``m`` (a
        location ``p`` becomes ``2 m - p``, a slope changes sign, a width is
        kept; a middle MF is its own mirror: its centre stays at ``m``). Sugeno
        consequents are antisymmetric: a rule and its mirrored rule (every
        antecedent index replaced by its mirror MF) conclude ``z`` and
        ``2 m_out - z`` (a ``linear`` one in the mirrored inputs). The vector
        holds only the free half. The FIS must be symmetric to a relative
        1e-9 (``ValueError`` otherwise).
    coverage : bool, default True
        Include the rows that keep each input range covered.
    min_gap : float, default 1e-3
        Strict inequalities (``a < b`` of a ``trimf``, overlapping supports)
        keep a gap of ``min_gap`` times the variable's range width (or half the
        FIS's own gap, if smaller), so the engine's case decisions, taken on the
        FIS's values, stay valid over the feasible set.

    Returns
    -------
    FISParameters
        Names, values, bounds and rows ``A p <= b``, which the FIS satisfies:

        * each MF's own order (``a <= b <= c`` of ``trimf``, ``a <= b <= c <= d``
          of ``trapmf``/``pimf``, ``a <= b`` of ``smf``/``zmf``, centres of
          ``gauss2mf``/``dsigmf``/``psigmf``), with ``min_gap`` where the FIS
          has it strict; parameters *equal* in the FIS (a shoulder, ``a == b``)
          stay equal (one entry);
        * neighbouring peaks ordered (MFs sorted by their peak: ``b`` of a
          ``trimf``, the plateau's middle of a ``trapmf``, the centre of a
          Gaussian or a bell, ``c`` of a sigmoid, the end of the ``smf``/``zmf``
          ramp);
        * coverage of every input range: the outermost MFs reach its ends
          (their support past the end, or else, for a shoulder, their peak at or
          beyond it), and neighbouring finite supports overlap, so every point
          of the range has a membership > 0.

        Bounds: widths keep their sign, away from 0, at most a range width (or
        twice their own); a bell's exponent stays positive (fixed if not);
        locations and Sugeno constants stay within one range width of their
        variable's range; slopes and ``linear`` coefficients are free.

    Raises
    ------
    ValueError
        A MF out of its own order, an input range not covered (unless
        ``coverage=False``), or, with ``symmetric=True``, a FIS that is not
        symmetric.

    Examples
    --------
    >>> from controlarm.fuzzy import fis_parameters, paper_fis
    >>> spec = fis_parameters(paper_fis(), symmetric=True)
    >>> spec.names
    ('input1.mf1.params[0]', 'input1.mf1.params[1]', 'input1.mf1.params[2]', \
'input1.mf2.params[0]', 'input2.mf1.params[0]', 'input2.mf1.params[1]', \
'input2.mf1.params[2]', 'input2.mf2.params[0]', 'output1.mf1.params[0]', \
'output1.mf2.params[0]')
    >>> spec.values.tolist()
    [-2.0, -1.0, 0.0, -1.0, -2.0, -1.0, 0.0, -1.0, -1.0, -0.5]
    >>> bool(spec.violation(spec.values) == 0), spec.A.shape
    (True, (12, 10))
    """
    if not isinstance(fis, FIS):
        raise TypeError(f"fis must be a controlarm.fuzzy.FIS, got {type(fis).__name__}")
    mf, rules = _check_flag("mf", mf), _check_flag("rules", rules)
    symmetric, coverage = _check_flag("symmetric", symmetric), _check_flag("coverage", coverage)
    if isinstance(min_gap, bool) or not isinstance(min_gap, (int, float)) or not 0 < min_gap < 1:
        raise ValueError(f"min_gap must be a number in (0, 1), got {min_gap!r}")
    bld = _Builder(fis, mf, rules, float(min_gap))
    _own_order(bld)
    _peaks_and_coverage(bld, coverage)
    if symmetric:
        _symmetric(bld)
    return _assemble(bld, symmetric)


def _assemble(bld: _Builder, symmetric: bool) -> FISParameters:
    free = [n for n, e in enumerate(bld.expr) if e is None]
    index = {n: q for q, n in enumerate(free)}
    expressions = []
    for n in range(len(bld.slots)):
        const, terms = bld.resolve(n)
        expressions.append((const, tuple((index[k], c) for k, c in sorted(terms.items()))))
    lower, upper = _signs(bld)
    A_rows, b_rows, names = [], [], []
    seen = set()
    for coefs, rhs, what in bld.rows:
        row = np.zeros(len(free))
        shift = 0.0
        for n, c in coefs.items():
            const, linear = expressions[n]
            shift += c * const
            for q, t in linear:
                row[q] += c * t
        key = (tuple(row), rhs - shift)
        if not np.any(row) or key in seen:
            continue  # fixed numbers (checked on the FIS) or a row twice under symmetry
        seen.add(key)
        A_rows.append(row)
        b_rows.append(rhs - shift)
        names.append(what)
    return FISParameters(
        fis=bld.fis,
        names=tuple(_slot_name(bld.slots[n]) for n in free),
        values=_frozen([bld.value[n] for n in free]),
        lower=_frozen([lower[n] for n in free]),
        upper=_frozen([upper[n] for n in free]),
        A=_frozen(A_rows).reshape(len(A_rows), len(free)),
        b=_frozen(b_rows),
        constraint_names=tuple(names),
        mf=bld.flags[0],
        rules=bld.flags[1],
        symmetric=symmetric,
        expressions=tuple(expressions),
    )


def _frozen(values: Sequence[Any]) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.flags.writeable = False
    return arr


def _vector(spec: FISParameters, values: Any) -> np.ndarray:
    p = np.asarray(values, dtype=float) if not isinstance(values, str) else np.array(())
    if p.shape != (len(spec),) or not np.isfinite(p).all():
        raise ValueError(
            f"values must be {len(spec)} finite numbers (one per name of the spec), got {values!r}"
        )
    return p
