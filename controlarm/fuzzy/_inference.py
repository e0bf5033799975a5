"""The public entry points of the fuzzy inference, with MATLAB ``evalfis`` semantics.

The inference itself (and its semantics, MATLAB's) is written once in
:mod:`._engine`; these functions only check and adapt shapes and types
around it:

* :func:`evalfis`: numpy, many points at once, no Python loop over points;
* :func:`evalfis_scalar`: Python floats, one point, for per-step use;
* :func:`evalfis_casadi` and :func:`casadi_function`: CasADi expressions;
* :func:`defuzz`: the defuzzification of one sampled set, as MATLAB ``defuzz``.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ._engine import _defuzz, _infer, _Plan, _plan_of
from ._model import FIS
from ._ops import CASADI, FLOAT, NUMPY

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


class NoRuleFiredWarning(UserWarning):
    """No rule fired for an output; it was set to the middle of its range."""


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
