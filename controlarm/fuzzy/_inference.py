"""Fuzzy inference with MATLAB ``evalfis`` semantics, written once.

:func:`_infer` is the whole inference (memberships, firing strengths,
Sugeno or Mamdani outputs, defuzzification, the "no rule fired" fallback)
against a backend from :mod:`._ops`. The public entry points only adapt
shapes and types around it:

* :func:`evalfis`: numpy, many points at once, no Python loop over points;
* :func:`evalfis_scalar`: Python floats, one point, for per-step use;
* :func:`evalfis_casadi` and :func:`casadi_function`: CasADi expressions.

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

import re
import warnings
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ._membership import MF_SPECS, _mf_function
from ._model import FIS
from ._ops import CASADI, FLOAT, NUMPY, Ops

__all__ = [
    "DEFAULT_NUM_POINTS",
    "NoRuleFiredWarning",
    "casadi_function",
    "defuzz",
    "evalfis",
    "evalfis_casadi",
    "evalfis_scalar",
]

#: Default number of sample points of a Mamdani output range (MATLAB's).
DEFAULT_NUM_POINTS = 101

# relative tolerance under which two samples count as equal maxima (mom/som/lom)
_TIE = 1e-12


class NoRuleFiredWarning(UserWarning):
    """No rule fired for an output; it was set to the middle of its range."""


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


# --- public entry points ---------------------------------------------------


MAX_NUM_POINTS = 1_000_000
"""Most samples of a Mamdani output range (``num_points``) evaluated numerically."""

MAX_CASADI_NUM_POINTS = 10_000
"""Most samples of a Mamdani output range in a CasADi expression (one node per
sample and rule)."""

MAX_MAMDANI_BYTES = 2 * 2**30
"""Most memory a numeric Mamdani evaluation may take for its sampled outputs;
:func:`evalfis` refuses a call that would need more, before starting it."""


def _check_num_points(num_points: Any, limit: int = MAX_NUM_POINTS) -> int:
    if isinstance(num_points, bool) or not isinstance(num_points, (int, np.integer)):
        raise ValueError(f"num_points must be an integer >= 2, got {num_points!r}")
    if num_points < 2:
        raise ValueError(f"num_points must be an integer >= 2, got {num_points!r}")
    if num_points > limit:
        raise ValueError(
            f"num_points must be at most {limit:,} (each Mamdani output is sampled at "
            f"num_points points; MATLAB's default is 101), got {int(num_points):,}"
        )
    return int(num_points)


def _check_mamdani_memory(n: int, num_points: int) -> None:
    """Refuse up front an evaluation whose sampled outputs would not fit in memory."""
    need = 4 * 8 * n * num_points  # the aggregate and a few rule grids of (n, num_points)
    if need > MAX_MAMDANI_BYTES:
        raise ValueError(
            f"evaluating {n:,} points of a Mamdani FIS with num_points={num_points:,} needs "
            f"about {need / 2**30:.1f} GB (limit {MAX_MAMDANI_BYTES / 2**30:.0f} GB); "
            "evaluate fewer points per call or use a smaller num_points"
        )


def _warn_unfired(plan: _Plan, fired: list[Any], n_points: int) -> None:
    for out, f in zip(plan.outputs, fired, strict=True):
        missed = int(np.size(f) - np.count_nonzero(f))
        if missed:
            warnings.warn(
                f"no rule fired for output {out.name!r} at {missed} of {n_points} point(s); "
                f"output set to the middle of its range, {out.mid!r}",
                NoRuleFiredWarning,
                stacklevel=3,
            )


def evalfis(
    fis: FIS,
    inputs: Any,
    *,
    num_points: int = DEFAULT_NUM_POINTS,
    warn_no_rule: bool = False,
    squeeze: bool = True,
) -> Any:
    """Evaluate a FIS at many points at once, like MATLAB ``evalfis``.

    Parameters
    ----------
    fis : FIS
        The system.
    inputs : array_like
        Shape ``(N, n_inputs)``: N points. Shape ``(n_inputs,)``: one point.
        For a single-input FIS, shape ``(N,)`` is N points and a scalar is one
        point. Values are not clipped to the input ranges; NaN is rejected.
    num_points : int, default 101
        Samples of each Mamdani output range (MATLAB's ``NumSamplePoints``),
        at most :data:`MAX_NUM_POINTS`; a call whose samples would need more
        than :data:`MAX_MAMDANI_BYTES` is refused before it starts. Unused by
        Sugeno systems.
    warn_no_rule : bool, default False
        Warn (:class:`NoRuleFiredWarning`) when no rule fires for an output at
        some point; the output is then the middle of its range either way.
    squeeze : bool, default True
        With ``False`` the result always has shape ``(N, n_outputs)`` (a
        single point gives ``(1, n_outputs)``).

    Returns
    -------
    numpy.ndarray or numpy.float64
        With ``squeeze=True``: the point axis is dropped for a single point and
        the output axis for a single-output FIS. So ``(N, n_in)`` gives
        ``(N, n_out)``, or ``(N,)`` for one output; one point gives
        ``(n_out,)``, or a ``numpy.float64`` for one output.

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.fuzzy import evalfis, paper_fis
    >>> fis = paper_fis()
    >>> evalfis(fis, [[0.5, 0.0], [1.0, 1.0], [3.0, 0.0]])
    array([0.25, 1.  , 0.  ])
    >>> float(evalfis(fis, [0.5, -0.25]))
    0.125
    """
    plan = _plan_of(fis)
    num_points = _check_num_points(num_points)
    x = np.asarray(inputs, dtype=float)
    n_in = plan.n_inputs
    single = False
    if x.ndim == 0 and n_in == 1:
        x, single = x.reshape(1, 1), True
    elif x.ndim == 1 and n_in == 1:
        x = x.reshape(-1, 1)
    elif x.ndim == 1 and x.shape[0] == n_in:
        x, single = x.reshape(1, n_in), True
    elif x.ndim != 2 or x.shape[1] != n_in:
        raise ValueError(
            f"inputs must have shape (N, {n_in}) or ({n_in},) for FIS {fis.name!r} "
            f"with inputs {', '.join(fis.input_names)}; got shape {x.shape}"
        )
    if np.isnan(x).any():
        row, col = np.argwhere(np.isnan(x))[0]
        raise ValueError(f"inputs must not be NaN; got NaN at point {row}, input {col}")
    n = x.shape[0]
    if not plan.sugeno:
        _check_mamdani_memory(n, num_points)
    xs = [np.ascontiguousarray(x[:, j]) for j in range(n_in)]
    with np.errstate(over="ignore"):
        values, fired = _infer(plan, xs, NUMPY, num_points)
    if warn_no_rule:
        _warn_unfired(plan, [np.broadcast_to(f, (n,)) for f in fired], n)
    y = np.empty((n, len(values)))
    for k, v in enumerate(values):
        y[:, k] = v
    if not squeeze:
        return y
    if single:
        y = y[0]
    if len(values) == 1:
        y = y[..., 0]
    return y[()] if y.ndim == 0 else y


def evalfis_scalar(
    fis: FIS,
    inputs: Sequence[float],
    *,
    num_points: int = DEFAULT_NUM_POINTS,
    warn_no_rule: bool = False,
) -> float | tuple[float, ...]:
    """Evaluate a FIS at one point with plain Python floats (fast path).

    Same semantics and result as :func:`evalfis`, without numpy's per-call
    overhead for Sugeno systems (about 10 us for the paper's FIS); Mamdani
    systems go through numpy on the sampled output grid.

    Parameters
    ----------
    fis : FIS
        The system.
    inputs : sequence of float
        One value per input, in order.
    num_points : int, default 101
        Samples of each Mamdani output range.
    warn_no_rule : bool, default False
        Warn when no rule fires for an output.

    Returns
    -------
    float or tuple of float
        A float for a single-output FIS, else one float per output.

    Examples
    --------
    >>> from controlarm.fuzzy import evalfis_scalar, paper_fis
    >>> evalfis_scalar(paper_fis(), (0.5, -0.25))
    0.125
    """
    plan = _plan_of(fis)
    if len(inputs) != plan.n_inputs:
        raise ValueError(
            f"inputs must have {plan.n_inputs} values ({', '.join(fis.input_names)}), "
            f"got {len(inputs)}"
        )
    xs = [float(v) for v in inputs]
    for j, v in enumerate(xs):
        if v != v:
            raise ValueError(f"inputs must not be NaN; got NaN for input {j}")
    if plan.sugeno:
        values, fired = _infer(plan, xs, FLOAT, 0)
    else:
        num_points = _check_num_points(num_points)
        with np.errstate(over="ignore"):
            values, fired = _infer(plan, [np.float64(v) for v in xs], NUMPY, num_points)
    if warn_no_rule:
        _warn_unfired(plan, [bool(f) for f in fired], 1)
    if len(values) == 1:
        return float(values[0])
    return tuple(float(v) for v in values)


def _casadi_inputs(fis: FIS, inputs: Any) -> tuple[list[Any], type]:
    n_in = len(fis.inputs)
    if isinstance(inputs, (ca.SX, ca.MX, ca.DM)):
        if inputs.numel() != n_in:
            raise ValueError(
                f"inputs must have {n_in} elements ({', '.join(fis.input_names)}), "
                f"got shape {inputs.shape}"
            )
        items = [inputs[j] for j in range(n_in)]
    else:
        items = list(inputs)
        if len(items) != n_in:
            raise ValueError(
                f"inputs must be {n_in} scalars ({', '.join(fis.input_names)}), got {len(items)}"
            )
    kinds = {type(v) for v in items if isinstance(v, (ca.SX, ca.MX))}
    if len(kinds) > 1:
        raise ValueError("inputs mix casadi.SX and casadi.MX; use one symbolic type")
    sym = kinds.pop() if kinds else ca.DM
    xs = []
    for j, v in enumerate(items):
        v = v if isinstance(v, (ca.SX, ca.MX, ca.DM)) else ca.DM(float(v))
        if v.numel() != 1:
            raise ValueError(f"input {j} must be a scalar expression, got shape {v.shape}")
        xs.append(sym(v))  # type: ignore[arg-type]  # v is of type sym or a DM: both convert
    return xs, sym


def evalfis_casadi(fis: FIS, inputs: Any, *, num_points: int = DEFAULT_NUM_POINTS) -> Any:
    """Build the FIS output as a CasADi expression of the inputs.

    Parameters
    ----------
    fis : FIS
        The system.
    inputs : sequence of casadi.SX or casadi.MX, or one column of them
        One scalar per input (numbers are accepted too).
    num_points : int, default 101
        Samples of each Mamdani output range.

    Returns
    -------
    casadi.SX or casadi.MX
        Column of shape ``(n_outputs, 1)``: the same function as
        :func:`evalfis`, piecewise smooth (``if_else``/``fmin``/``fmax``).
        No warning can be given when no rule fires.

    Examples
    --------
    >>> import casadi as ca
    >>> from controlarm.fuzzy import evalfis_casadi, paper_fis
    >>> e, de = ca.SX.sym("e"), ca.SX.sym("de")
    >>> u = evalfis_casadi(paper_fis(), [e, de])
    >>> float(ca.Function("f", [e, de], [u])(0.5, -0.25))
    0.125
    """
    plan = _plan_of(fis)
    num_points = _check_num_points(num_points, MAX_CASADI_NUM_POINTS)
    xs, sym = _casadi_inputs(fis, inputs)
    values, _ = _infer(plan, xs, CASADI, num_points)
    return ca.vertcat(*[sym(v) for v in values])


def _function_name(name: str) -> str:
    """A valid casadi.Function name made from a FIS name."""
    clean = re.sub(r"_+", "_", re.sub(r"[^0-9A-Za-z]", "_", name)).strip("_")
    if not clean:
        return "fis"
    # letters first; CasADi reserves "null", "jac" and "hess"
    return clean if ca.Function.check_name(clean) else f"fis_{clean}"


def casadi_function(
    fis: FIS,
    *,
    name: str | None = None,
    num_points: int = DEFAULT_NUM_POINTS,
    symbolic: str = "SX",
) -> ca.Function:
    """Compile the FIS into a ``casadi.Function``.

    The function has one scalar input per FIS input and one scalar output
    per FIS output, named after the variables, so ``f.map(N)`` evaluates
    batches and ``f.jacobian()`` differentiates it.

    Parameters
    ----------
    fis : FIS
        The system.
    name : str, optional
        Function name; default: the FIS name made a valid identifier.
    num_points : int, default 101
        Samples of each Mamdani output range.
    symbolic : {"SX", "MX"}, default "SX"
        Symbol type used to build the function.

    Returns
    -------
    casadi.Function

    Examples
    --------
    >>> from controlarm.fuzzy import casadi_function, paper_fis
    >>> f = casadi_function(paper_fis())
    >>> f.name_in(), f.name_out()
    (['e', 'de'], ['u'])
    >>> float(f(0.5, 0.0))
    0.25
    """
    if symbolic not in ("SX", "MX"):
        raise ValueError(f"symbolic must be 'SX' or 'MX', got {symbolic!r}")
    sym = ca.SX if symbolic == "SX" else ca.MX
    # CasADi reads a symbol name that starts with "[r c]" as a shape: such a name is
    # prefixed (the Function's input names stay the FIS's own)
    xs = [sym.sym("_" + v.name if v.name.startswith("[") else v.name) for v in fis.inputs]
    out = evalfis_casadi(fis, xs, num_points=num_points)
    outs = [out[k] for k in range(len(fis.outputs))]
    fname = _function_name(fis.name) if name is None else name
    # xs are all SX or all MX, which the stubs' overloads (one per type) cannot see
    return ca.Function(fname, xs, outs, list(fis.input_names), list(fis.output_names))  # type: ignore[arg-type]


def defuzz(x: Any, mf: Any, method: str) -> float:
    """Defuzzify a sampled membership function, like MATLAB ``defuzz``.

    Parameters
    ----------
    x : array_like, shape (S,)
        Sample points.
    mf : array_like, shape (S,)
        Membership values at ``x`` (non-negative).
    method : {"centroid", "bisector", "mom", "som", "lom"}
        ``centroid``: ``sum(mf x) / sum(mf)``; ``bisector``: first ``x``
        where the running sum of ``mf`` reaches half the total; ``mom``: mean
        of the maximisers; ``som`` / ``lom``: the maximiser of smallest /
        largest absolute value (first on ties), as MATLAB. Samples within a
        relative 1e-12 of the maximum count as maximisers (MATLAB compares
        exactly).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        For ``centroid`` and ``bisector`` when the total area is zero.

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.fuzzy import defuzz, trapmf
    >>> x = np.linspace(-10, 10, 201)
    >>> round(defuzz(x, trapmf(x, [-10, -8, -4, 7]), "centroid"), 4)
    -3.2857
    """
    methods = ("centroid", "bisector", "mom", "som", "lom")
    if method not in methods:
        raise ValueError(f"method must be one of {', '.join(methods)}; got {method!r}")
    xa = np.asarray(x, dtype=float)
    ma = np.asarray(mf, dtype=float)
    if xa.ndim != 1 or xa.shape != ma.shape or xa.size == 0:
        raise ValueError(
            f"x and mf must be 1-D arrays of the same non-zero length, "
            f"got shapes {xa.shape} and {ma.shape}"
        )
    value, area = _defuzz(ma, xa, method, NUMPY)
    if method in ("centroid", "bisector") and not area > 0:
        raise ValueError(f"total area is zero: {method} defuzzification is undefined")
    return float(value)
