"""The fuzzy inference with MATLAB ``evalfis`` semantics, written once.

A FIS is first flattened into a plan (:func:`_plan_of`, cached per FIS
object); :func:`_infer` is then the whole inference (memberships, firing
strengths, Sugeno or Mamdani outputs, defuzzification, the "no rule fired"
fallback) against a backend from :mod:`._ops`. The public entry points in
:mod:`._inference` only adapt shapes and types around it.

Semantics (MATLAB's):

1. Inputs are not clipped to their ranges.
2. Rule firing strength ``w = weight * AND/OR(mu_1, ..., mu_n)`` over the
   antecedents that are not "don't care" (index 0); a negative index uses
   ``1 - mu``; AND is ``min`` or ``prod``, OR is ``max`` or ``probor``
   (``a + b - a b``). A rule whose antecedents are all "don't care" has
   strength ``weight`` (AND) or 0 (OR): the identities of the operators.
3. Sugeno: ``z_i`` is the rule's output MF (``constant`` or ``linear`` in the
   raw inputs); ``wtaver`` gives ``sum(w_i z_i) / sum(w_i)``, ``wtsum`` gives
   ``sum(w_i z_i)``. ImpMethod and AggMethod are ignored.
4. Mamdani: each output is sampled at ``num_points`` points spanning its
   range; a rule's output set is ``min(w, mu(y))`` or ``w * mu(y)``
   (``1 - mu`` for a negative consequent); the sets are aggregated with
   ``max``, ``sum`` or ``probor`` and defuzzified (``centroid``,
   ``bisector``, ``mom``, ``som``, ``lom``; ``som``/``lom`` pick the maximiser
   of smallest/largest absolute value, the first one on ties, as MATLAB;
   samples within a relative 1e-12 of the maximum count as maxima, where
   MATLAB compares exactly, so that rounding noise on a plateau does not
   decide the result).
5. For each output only the rules with a non-zero consequent for it count.
   When none of them fires (sum of strengths 0), or a Mamdani aggregate has
   zero area, the output is the middle of its range.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._mf_formulas import MF_SPECS, _mf_function
from ._model import FIS
from ._ops import NUMPY, Ops

# relative tolerance under which two samples count as equal maxima (mom/som/lom)
_TIE = 1e-12


# --- the plan: a FIS flattened for fast evaluation -------------------------


@dataclass(frozen=True)
class _OutputPlan:
    name: str
    mid: float
    lo: float
    hi: float
    # (rule index, signed MF index) for every rule with a consequent here
    items: tuple[tuple[int, int], ...]
    # Sugeno: per MF, ("constant", (c,)) or ("linear", coefficients)
    mfs: tuple[tuple[str, tuple[float, ...]], ...]


@dataclass(frozen=True)
class _Plan:
    sugeno: bool
    n_inputs: int
    # one call per (input, MF) that some rule uses: (input index, func, params)
    mf_calls: tuple[tuple[int, Any, tuple[float, ...]], ...]
    # per rule: (terms ((slot, negate), ...), is_and, weight)
    rules: tuple[tuple[tuple[tuple[int, bool], ...], bool, float], ...]
    and_prod: bool
    or_probor: bool
    imp_prod: bool
    agg_method: str
    defuzz_method: str
    outputs: tuple[_OutputPlan, ...]


def _build_plan(fis: FIS) -> _Plan:
    slots: dict[tuple[int, int], int] = {}
    mf_calls: list[tuple[int, Any, tuple[float, ...]]] = []
    rules = []
    for rule in fis.rules:
        terms = []
        for j, idx in enumerate(rule.antecedent):
            if idx == 0:
                continue
            key = (j, abs(idx) - 1)
            if key not in slots:
                mf = fis.inputs[j].mfs[key[1]]
                slots[key] = len(mf_calls)
                mf_calls.append((j, MF_SPECS[mf.type].func, mf.params))
            terms.append((slots[key], idx < 0))
        rules.append((tuple(terms), rule.connection == 1, rule.weight))
    outputs = []
    for k, var in enumerate(fis.outputs):
        items = tuple(
            (i, r.consequent[k]) for i, r in enumerate(fis.rules) if r.consequent[k] != 0
        )
        lo, hi = var.range
        outputs.append(
            _OutputPlan(
                var.name,
                (lo + hi) / 2,
                lo,
                hi,
                items,
                tuple((mf.type, mf.params) for mf in var.mfs),
            )
        )
    return _Plan(
        sugeno=fis.type == "sugeno",
        n_inputs=len(fis.inputs),
        mf_calls=tuple(mf_calls),
        rules=tuple(rules),
        and_prod=fis.and_method == "prod",
        or_probor=fis.or_method == "probor",
        imp_prod=fis.imp_method == "prod",
        agg_method=str(fis.agg_method),
        defuzz_method=str(fis.defuzz_method),
        outputs=tuple(outputs),
    )


# The plan of each FIS object in use, built on first use and dropped when the FIS
# is garbage-collected (a weakref.finalize removes the entry), so nothing is
# written onto the frozen FIS and nothing outlives it. Keyed by identity, not by
# value: a FIS is a frozen dataclass that hashes by value, and hashing its whole
# tree costs about as much as one evalfis_scalar call (some 5 us for the paper's
# FIS), so a value-keyed cache (functools.lru_cache, WeakKeyDictionary) would
# nearly double the per-step cost; two equal FIS objects get two equal plans.
# An id is not reused before the object's finalizer has removed its entry.
_PLANS: dict[int, _Plan] = {}


def _plan_of(fis: FIS) -> _Plan:
    """The plan of ``fis``, from :data:`_PLANS` or built (and cached) now."""
    plan = _PLANS.get(id(fis))
    if plan is not None:
        return plan
    if not isinstance(fis, FIS):
        raise TypeError(f"expected a controlarm.fuzzy.FIS, got {type(fis).__name__}")
    plan = _build_plan(fis)
    key = id(fis)
    _PLANS[key] = plan
    weakref.finalize(fis, _PLANS.pop, key, None).atexit = False
    return plan


# --- the inference, once ---------------------------------------------------


def _strengths(plan: _Plan, xs: Sequence[Any], ops: Ops) -> list[Any]:
    mus = [func(xs[j], params, ops) for j, func, params in plan.mf_calls]
    and_prod, or_probor = plan.and_prod, plan.or_probor
    out = []
    for terms, is_and, weight in plan.rules:
        if not terms:
            s: Any = 1.0 if is_and else 0.0
        else:
            s = None
            for slot, negate in terms:
                v = 1.0 - mus[slot] if negate else mus[slot]
                if s is None:
                    s = v
                elif is_and:
                    s = s * v if and_prod else ops.minimum(s, v)
                else:
                    s = s + v - s * v if or_probor else ops.maximum(s, v)
        if weight != 1.0:
            s = s * weight
        out.append(s)
    return out


def _sugeno_output(
    out: _OutputPlan, w: list[Any], xs: Sequence[Any], wtaver: bool, ops: Ops
) -> tuple[Any, Any]:
    if not out.items:
        return out.mid, False
    z: dict[int, Any] = {}
    num: Any = 0.0
    den: Any = 0.0
    for r, m in out.items:
        if m not in z:
            kind, p = out.mfs[m - 1]
            if kind == "constant":
                z[m] = p[0]
            else:
                acc: Any = p[0] * xs[0]
                for c, x in zip(p[1:-1], xs[1:], strict=True):
                    acc = acc + c * x
                z[m] = acc + p[-1]
        num = num + w[r] * z[m]
        den = den + w[r]
    fired = den > 0
    value = num / ops.where(fired, den, 1.0) if wtaver else num
    return ops.where(fired, value, out.mid), fired


def _first_true(ops: Ops, conds: Any, order: Sequence[int], ys: np.ndarray) -> Any:
    """``ys[k]`` for the first ``k`` in ``order`` where ``conds[k]`` holds."""
    value: Any = float(ys[order[-1]])
    for k in reversed(order[:-1]):
        value = ops.where(ops.item(conds, k), float(ys[k]), value)
    return value


def _defuzz(agg: Any, ys: np.ndarray, method: str, ops: Ops) -> tuple[Any, Any]:
    """Defuzzify the sampled set ``agg`` over the grid ``ys``: (value, area)."""
    area = ops.sum_grid(agg)
    if method == "centroid":
        num = ops.sum_grid(agg * ops.grid(ys))
        return num / ops.where(area > 0, area, 1.0), area
    if method == "bisector":
        running = ops.cumsum_grid(agg)
        half = ops.item(running, len(ys) - 1) / 2
        ge = running >= ops.lift(half)
        return _first_true(ops, ge, range(len(ys)), ys), area
    # maxima: within a relative _TIE of the top, so that rounding noise on a
    # plateau (which differs between backends) does not decide the result
    top = ops.lift(ops.max_grid(agg))
    is_max = agg >= top * (1.0 - _TIE)
    if method == "mom":
        count = ops.sum_grid(is_max * 1.0)
        return ops.sum_grid(is_max * ops.grid(ys)) / count, area
    key = np.abs(ys) if method == "som" else -np.abs(ys)
    order = [int(k) for k in np.argsort(key, kind="stable")]
    return _first_true(ops, is_max, order, ys), area


def _mamdani_output(
    plan: _Plan, out: _OutputPlan, w: list[Any], ops: Ops, num_points: int
) -> tuple[Any, Any]:
    if not out.items:
        return out.mid, False
    ys = np.linspace(out.lo, out.hi, num_points)
    grids: dict[int, Any] = {}
    agg: Any = None
    den: Any = 0.0
    for r, m in out.items:
        if m not in grids:
            kind, p = out.mfs[abs(m) - 1]
            with np.errstate(over="ignore"):
                mu = np.asarray(_mf_function(kind)(ys, p, NUMPY), dtype=float)
            mu = np.broadcast_to(mu, ys.shape)
            grids[m] = ops.grid(1.0 - mu if m < 0 else mu)
        wl = ops.lift(w[r])
        implied = wl * grids[m] if plan.imp_prod else ops.minimum(wl, grids[m])
        if agg is None:
            agg = implied
        elif plan.agg_method == "max":
            agg = ops.maximum(agg, implied)
        elif plan.agg_method == "sum":
            agg = agg + implied
        else:
            agg = agg + implied - agg * implied
        den = den + w[r]
    value, area = _defuzz(agg, ys, plan.defuzz_method, ops)
    fired = ops.land(den > 0, area > 0)
    return ops.where(fired, value, out.mid), fired


def _infer(
    plan: _Plan, xs: Sequence[Any], ops: Ops, num_points: int
) -> tuple[list[Any], list[Any]]:
    """Outputs and "fired" flags, one per output, on backend ``ops``."""
    w = _strengths(plan, xs, ops)
    values, fired = [], []
    wtaver = plan.defuzz_method == "wtaver"
    for out in plan.outputs:
        if plan.sugeno:
            v, f = _sugeno_output(out, w, xs, wtaver, ops)
        else:
            v, f = _mamdani_output(plan, out, w, ops, num_points)
        values.append(v)
        fired.append(f)
    return values, fired
