"""From a parameter vector back to a FIS, to a CasADi function, and a fit to data.

* :func:`with_parameters`: a new FIS from a vector (the inverse of
  :func:`~controlarm.fuzzy.fis_parameters`);
* :func:`fis_function`: the FIS output as a ``casadi.Function`` of the
  inputs *and* the parameter vector, so a tuner can differentiate through it;
* :func:`fit`: ANFIS's use, gradient-based: a least-squares fit of a FIS's
  parameters to samples with IPOPT, the natural constraints kept.

:func:`fis_function` reuses the engine's inference (:func:`._engine._infer`)
on a plan whose membership-function parameters are CasADi symbols. The
engine decides degenerate cases (``a == b`` of a ``trimf`` ...) on the
parameters in Python; here those decisions are taken on the FIS's own values
(:class:`_Sym` compares by value and computes symbolically), which the rows of
:func:`~controlarm.fuzzy.fis_parameters` (strict gaps, ties, signs) keep
valid over the whole feasible set.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ._engine import _infer, _plan_of
from ._inference import DEFAULT_NUM_POINTS, _check_num_points, _function_name, evalfis
from ._model import FIS
from ._ops import CASADI
from ._parameters import FISParameters, _vector, fis_parameters

__all__ = ["FitResult", "fis_function", "fit", "with_parameters"]


def with_parameters(fis: FIS, values: Any, *, spec: FISParameters | None = None) -> FIS:
    """A new FIS with the numbers of a parameter vector: the inverse of :func:`fis_parameters`.

    Parameters
    ----------
    fis : FIS
        The system the vector describes.
    values : array_like, shape (n,)
        One value per name of ``spec``.
    spec : FISParameters, optional
        The description (default: ``fis_parameters(fis)``); it must have been
        built for ``fis``.

    Returns
    -------
    FIS
        ``fis`` with the free numbers replaced, the tied ones derived (a copy
        is bit for bit, a mirror image ``2 m - p`` rounded once) and the rest
        kept. ``with_parameters(fis, spec.values, spec=spec) == fis`` bit for bit
        (with ``symmetric=True``, when the FIS is exactly symmetric).

    Raises
    ------
    ValueError
        Values of the wrong shape, not finite, or making an MF invalid
        (e.g. a ``trimf`` with ``b < a``).

    Examples
    --------
    >>> from controlarm.fuzzy import evalfis, fis_parameters, paper_fis, with_parameters
    >>> fis = paper_fis()
    >>> spec = fis_parameters(fis, mf=False)
    >>> spec.names
    ('output1.mf1.params[0]', 'output1.mf2.params[0]', 'output1.mf3.params[0]', \
'output1.mf4.params[0]', 'output1.mf5.params[0]')
    >>> fis2 = with_parameters(fis, [-2, -1, 0, 1, 2], spec=spec)
    >>> float(evalfis(fis2, [0.5, 0.5]))
    1.0
    >>> with_parameters(fis, spec.values, spec=spec) == fis
    True
    """
    spec = _spec_for(fis, spec)
    p = _vector(spec, values)
    it = iter(spec.full_expressions([float(v) for v in p]))
    sides = []
    for variables in (fis.inputs, fis.outputs):
        new = []
        for var in variables:
            mfs = tuple(
                dataclasses.replace(mf, params=tuple(next(it) for _ in mf.params))
                for mf in var.mfs
            )
            new.append(dataclasses.replace(var, mfs=mfs))
        sides.append(tuple(new))
    return dataclasses.replace(fis, inputs=sides[0], outputs=sides[1])


def _spec_for(fis: FIS, spec: FISParameters | None) -> FISParameters:
    if not isinstance(fis, FIS):
        raise TypeError(f"fis must be a controlarm.fuzzy.FIS, got {type(fis).__name__}")
    if spec is None:
        return fis_parameters(fis)
    if not isinstance(spec, FISParameters):
        raise TypeError(f"spec must be a FISParameters, got {type(spec).__name__}")
    if spec.fis is not fis and spec.fis != fis:
        raise ValueError(
            f"spec was built for another FIS ({spec.fis.name!r}); build it with "
            "fis_parameters(fis) for this one"
        )
    return spec


# --- the FIS as a CasADi function of its parameters ------------------------


def _u(v: Any) -> Any:
    return v.sym if isinstance(v, _Sym) else v


class _Sym:
    """A parameter that computes symbolically but compares by its FIS value.

    The engine's formulas branch on parameter comparisons in Python (``if a <
    b < c``); those see ``value``, while arithmetic (and a comparison with a
    CasADi expression, ``x < a``) uses ``sym``.
    """

    __slots__ = ("sym", "value")
    __hash__ = None  # type: ignore[assignment]

    def __init__(self, value: float, sym: Any) -> None:
        self.value, self.sym = value, sym

    def _cmp(self, other: Any, op: Callable[[Any, Any], Any]) -> Any:
        if isinstance(other, (ca.SX, ca.MX)):
            return op(self.sym, other)
        return op(self.value, other.value if isinstance(other, _Sym) else other)

    def __lt__(self, o: Any) -> Any:
        return self._cmp(o, operator.lt)

    def __le__(self, o: Any) -> Any:
        return self._cmp(o, operator.le)

    def __gt__(self, o: Any) -> Any:
        return self._cmp(o, operator.gt)

    def __ge__(self, o: Any) -> Any:
        return self._cmp(o, operator.ge)

    def __eq__(self, o: object) -> Any:
        return self._cmp(o, operator.eq)

    def __ne__(self, o: object) -> Any:
        return self._cmp(o, operator.ne)

    def __add__(self, o: Any) -> Any:
        return self.sym + _u(o)

    def __radd__(self, o: Any) -> Any:
        return _u(o) + self.sym

    def __sub__(self, o: Any) -> Any:
        return self.sym - _u(o)

    def __rsub__(self, o: Any) -> Any:
        return _u(o) - self.sym

    def __mul__(self, o: Any) -> Any:
        return self.sym * _u(o)

    def __rmul__(self, o: Any) -> Any:
        return _u(o) * self.sym

    def __truediv__(self, o: Any) -> Any:
        return self.sym / _u(o)

    def __rtruediv__(self, o: Any) -> Any:
        return _u(o) / self.sym

    def __neg__(self) -> Any:
        return -self.sym


def _unwrapping(func: Callable[..., Any]) -> Callable[..., Any]:
    return lambda *args: func(*(_u(a) for a in args))


_OPS = dataclasses.replace(
    CASADI,
    where=_unwrapping(CASADI.where),
    maximum=_unwrapping(CASADI.maximum),
    minimum=_unwrapping(CASADI.minimum),
    exp=_unwrapping(CASADI.exp),
    abs=_unwrapping(CASADI.abs),
    power=_unwrapping(CASADI.power),
)


def _symbolic_params(
    fis: FIS, spec: FISParameters, p: Any
) -> dict[tuple[int, int, int], tuple[Any, ...]]:
    """Per (side, variable, MF): its parameters, floats, :class:`_Sym` (inputs) or SX."""
    full = iter(spec.full_expressions([p[k] for k in range(len(spec))]))
    out = {}
    for side, variables in enumerate((fis.inputs, fis.outputs)):
        for j, var in enumerate(variables):
            for k, mf in enumerate(var.mfs):
                params = []
                for v in mf.params:
                    e = next(full)
                    params.append(e if isinstance(e, float) or side else _Sym(v, e))
                out[(side, j, k)] = tuple(params)
    return out


def _symbolic_plan(fis: FIS, spec: FISParameters, p: Any) -> Any:
    """The engine's plan of ``fis`` with the parameters of ``p`` in place of its numbers."""
    plan = _plan_of(fis)
    params = _symbolic_params(fis, spec, p)
    keys: list[tuple[int, int]] = []  # the plan's MF calls, in the order _build_plan makes them
    for rule in fis.rules:
        for j, idx in enumerate(rule.antecedent):
            if idx != 0 and (j, abs(idx) - 1) not in keys:
                keys.append((j, abs(idx) - 1))
    calls = plan.mf_calls
    if len(keys) != len(calls) or any(c[0] != j for c, (j, _) in zip(calls, keys, strict=False)):
        raise RuntimeError("the engine's plan layout changed; update _symbolic_plan")
    mf_calls = tuple(
        (j, func, params[(0, j, k)]) for (j, k), (_, func, _) in zip(keys, calls, strict=True)
    )
    outputs = []
    for o, out in enumerate(plan.outputs):
        mfs = tuple((kind, params[(1, o, k)]) for k, (kind, _) in enumerate(out.mfs))
        if not plan.sugeno and any(not isinstance(v, float) for _, ps in mfs for v in ps):
            raise ValueError(
                "the parameters of a Mamdani FIS's output MFs cannot be symbolic: the engine "
                "samples them numerically on the output grid; use fis_parameters(fis, "
                "rules=False) (input MFs only)"
            )
        outputs.append(dataclasses.replace(out, mfs=mfs))
    return dataclasses.replace(plan, mf_calls=mf_calls, outputs=tuple(outputs))


def fis_function(
    fis: FIS,
    *,
    spec: FISParameters | None = None,
    num_points: int = DEFAULT_NUM_POINTS,
    name: str | None = None,
) -> ca.Function:
    """The FIS output as a ``casadi.Function`` ``(x, p) -> y`` of inputs and parameters.

    The same inference as :func:`~controlarm.fuzzy.casadi_function` (the
    engine's, written once), with the numbers that ``spec`` frees replaced by
    the symbolic vector ``p``, so ``jacobian`` differentiates the output with
    respect to every membership-function parameter and consequent, and
    ``map`` evaluates batches.

    Parameters
    ----------
    fis : FIS
        The system.
    spec : FISParameters, optional
        Which numbers are ``p`` (default: ``fis_parameters(fis)``). For a
        Mamdani FIS only input MFs can be symbolic (``rules=False``): the engine
        samples the output MFs numerically on the output grid.
    num_points : int, default 101
        Samples of each Mamdani output range.
    name : str, optional
        Function name (default: the FIS name made an identifier, ``_p`` added).

    Returns
    -------
    casadi.Function
        Inputs ``x`` (``n_inputs`` column) and ``p`` (``len(spec)`` column),
        output ``y`` (``n_outputs`` column), SX. With ``p = spec.values`` it is
        the FIS itself; at other ``p``, it equals ``evalfis(with_parameters(fis,
        p, spec=spec), x)`` wherever ``p`` satisfies the rows of ``spec`` (the
        engine's case decisions are taken on the FIS's own values and the rows
        keep them valid).

    Examples
    --------
    >>> from controlarm.fuzzy import fis_function, fis_parameters, paper_fis
    >>> fis = paper_fis()
    >>> spec = fis_parameters(fis, mf=False)
    >>> f = fis_function(fis, spec=spec)
    >>> f.name_in(), f.name_out()
    (['x', 'p'], ['y'])
    >>> float(f([0.5, 0.5], [-2, -1, 0, 1, 2]))
    1.0
    """
    spec = _spec_for(fis, spec)
    num_points = _check_num_points(num_points, 10_000)
    x = ca.SX.sym("x", len(fis.inputs))
    p = ca.SX.sym("p", len(spec))
    plan = _symbolic_plan(fis, spec, p)
    values, _ = _infer(plan, [x[j] for j in range(len(fis.inputs))], _OPS, num_points)
    y = ca.vertcat(*[ca.SX(_u(v)) for v in values])
    fname = _function_name(fis.name) + "_p" if name is None else name
    return ca.Function(fname, [x, p], [y], ["x", "p"], ["y"])


# --- fitting to samples ----------------------------------------------------


@dataclass(frozen=True, eq=False)
class FitResult:
    """The outcome of :func:`fit`, in the style of scipy's ``OptimizeResult``.

    Parameters
    ----------
    fis : FIS
        The fitted system (``with_parameters(start, parameters, spec=spec)``).
    parameters : numpy.ndarray, shape (n,)
        The fitted vector, named by ``spec.names``.
    spec : FISParameters
        The description of the starting FIS the vector follows.
    success : bool
        IPOPT converged (to its tolerance or its acceptable one).
    status : str
        IPOPT's return status, e.g. ``"Solve_Succeeded"``.
    message : str
        One sentence on the outcome.
    iterations : int
        IPOPT iterations.
    rms : float
        Root-mean-square error of the fitted FIS on the samples (over points
        and outputs, in the outputs' units), by :func:`evalfis`.
    rms_start : float
        The same for the starting FIS.
    objective : float
        The minimised objective (see :func:`fit`).
    constraint_violation : float
        ``spec.violation(parameters)``: 0 when every bound and row holds.
    wall_time : float
        Seconds, building the problem included.

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.fuzzy import evalfis, fit, paper_fis
    >>> x = np.random.default_rng(0).uniform(-1, 1, (50, 2))
    >>> res = fit(paper_fis(), x, 0.9 * evalfis(paper_fis(), x), mf=False)
    >>> res.success, res.status, res.rms < 1e-9
    (True, 'Solve_Succeeded', True)
    >>> res.parameters.round(6).tolist()
    [-0.9, -0.45, 0.0, 0.45, 0.9]
    """

    fis: FIS
    parameters: np.ndarray
    spec: FISParameters
    success: bool
    status: str
    message: str
    iterations: int
    rms: float
    rms_start: float
    objective: float
    constraint_violation: float
    wall_time: float


def _samples(fis: FIS, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    n_in, n_out = len(fis.inputs), len(fis.outputs)
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    if xa.ndim == 1 and n_in == 1:
        xa = xa.reshape(-1, 1)
    if xa.ndim != 2 or xa.shape[1] != n_in or xa.shape[0] < 1:
        raise ValueError(f"x must have shape (N, {n_in}) (one column per input), got {xa.shape}")
    if ya.ndim == 1 and n_out == 1:
        ya = ya.reshape(-1, 1)
    if ya.shape != (xa.shape[0], n_out):
        raise ValueError(
            f"y must have shape ({xa.shape[0]},) or ({xa.shape[0]}, {n_out}) (one row per "
            f"sample of x), got {np.shape(y)}"
        )
    if not (np.isfinite(xa).all() and np.isfinite(ya).all()):
        raise ValueError("x and y must be finite; got NaN or infinity")
    return xa, ya


def _check_differentiable(fis: FIS, spec: FISParameters) -> None:
    if fis.type != "mamdani":
        return
    if fis.defuzz_method != "centroid":
        raise ValueError(
            f"fit needs an output differentiable in the parameters; a Mamdani FIS with "
            f"defuzz_method={fis.defuzz_method!r} picks a grid point (piecewise constant, zero "
            "gradient almost everywhere); centroid is differentiable"
        )
    if spec.rules:
        raise ValueError(
            "fit of a Mamdani FIS needs rules=False: the engine samples its output MFs "
            "numerically on the output grid, so their parameters have no derivative"
        )


def _scales(fis: FIS, spec: FISParameters) -> np.ndarray:
    """Per entry: the range width of its variable (the regularisation's unit)."""
    scale = []
    for name in spec.names:
        var_part = name.split(".")[0]
        side = fis.inputs if var_part.startswith("input") else fis.outputs
        lo, hi = side[int(var_part.removeprefix("input").removeprefix("output")) - 1].range
        scale.append(hi - lo)
    return np.asarray(scale)


def _check_options(regularization: Any, max_iter: Any, tol: Any) -> None:
    if isinstance(regularization, bool) or not isinstance(regularization, (int, float)):
        raise ValueError(f"regularization must be a number >= 0, got {regularization!r}")
    if not (math.isfinite(regularization) and regularization >= 0):
        raise ValueError(f"regularization must be a number >= 0, got {regularization!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise ValueError(f"tol must be a number in (0, 1), got {tol!r}")


def fit(
    fis: FIS,
    x: Any,
    y: Any,
    *,
    mf: bool = True,
    rules: bool = True,
    symmetric: bool = False,
    regularization: float = 0.0,
    spec: FISParameters | None = None,
    max_iter: int = 200,
    tol: float = 1e-14,
    num_points: int = DEFAULT_NUM_POINTS,
) -> FitResult:
    """Fit a FIS's parameters to input/output samples (ANFIS's use, gradient-based).

    Minimises, with IPOPT (exact derivatives through :func:`fis_function`),

    ``J(p) = 1/2 mean(((f(x_i, p) - y_i) / w_out)^2) + regularization / 2
    mean(((p - p0) / w)^2)``

    over the samples and outputs, where ``w_out`` is each output's range
    width, ``p0`` the starting FIS's vector and ``w`` each entry's variable's
    range width, subject to the bounds and rows ``A p <= b`` of
    :func:`fis_parameters` (MFs stay ordered, peaks ordered, ranges covered).

    Parameters
    ----------
    fis : FIS
        The starting system; a Sugeno FIS, or a Mamdani one with centroid
        defuzzification and ``rules=False`` (see Raises).
    x : array_like, shape (N, n_inputs)
        Sample inputs (shape ``(N,)`` for a single-input FIS).
    y : array_like, shape (N,) or (N, n_outputs)
        Sample outputs.
    mf, rules, symmetric : bool
        What to fit, as in :func:`fis_parameters`.
    regularization : float, default 0.0
        Weight of the pull toward the starting FIS (keeps the surface
        explainable); 0 fits the data alone.
    spec : FISParameters, optional
        A description to use instead (e.g. built with ``coverage=False`` or
        another ``min_gap``); ``mf``, ``rules`` and ``symmetric`` must then
        match it.
    max_iter : int, default 200
        IPOPT's iteration limit.
    tol : float, default 1e-14
        IPOPT's tolerance (on the objective's gradient, which is small: the
        objective is a mean of squared relative errors).
    num_points : int, default 101
        Samples of each Mamdani output range.

    Returns
    -------
    FitResult
        The fitted FIS and vector, success, status, message, iterations, RMS
        error before and after, constraint violation and time.

    Raises
    ------
    ValueError
        Samples of the wrong shape or not finite; a Mamdani FIS with a
        defuzzification other than centroid (piecewise constant in the
        parameters: no gradient) or with ``rules=True`` (the engine samples
        output MFs numerically: no derivative with respect to them).

    Examples
    --------
    >>> import numpy as np
    >>> from controlarm.fuzzy import evalfis, fit, paper_fis
    >>> x = np.random.default_rng(1).uniform(-1, 1, (100, 2))
    >>> y = np.tanh(2 * x[:, 0] + x[:, 1])
    >>> res = fit(paper_fis(), x, y, mf=False)  # the five output constants only
    >>> res.success, round(res.rms, 3), round(res.rms_start, 3)
    (True, 0.288, 0.408)
    """
    start = time.perf_counter()
    if spec is None:
        spec = fis_parameters(fis, mf=mf, rules=rules, symmetric=symmetric)
    elif (spec.mf, spec.rules, spec.symmetric) != (mf, rules, symmetric):
        raise ValueError(
            f"spec was built with mf={spec.mf}, rules={spec.rules}, symmetric={spec.symmetric}; "
            f"got mf={mf}, rules={rules}, symmetric={symmetric}"
        )
    spec = _spec_for(fis, spec)
    _check_differentiable(fis, spec)
    _check_options(regularization, max_iter, tol)
    xa, ya = _samples(fis, x, y)
    solver = _solver(fis, spec, xa, ya, float(regularization), max_iter, float(tol), num_points)
    sol = solver(
        x0=spec.values, lbx=spec.lower, ubx=spec.upper, lbg=-np.inf, ubg=spec.b.reshape(-1, 1)
    )
    stats = solver.stats()
    p = np.clip(np.asarray(sol["x"], dtype=float).ravel(), spec.lower, spec.upper)
    fitted = with_parameters(fis, p, spec=spec)
    rms = float(np.sqrt(np.mean((evalfis(fitted, xa, squeeze=False) - ya) ** 2)))
    rms0 = float(np.sqrt(np.mean((evalfis(fis, xa, squeeze=False) - ya) ** 2)))
    status = str(stats["return_status"])
    iterations = int(stats["iter_count"])
    return FitResult(
        fis=fitted,
        parameters=p,
        spec=spec,
        success=bool(stats["success"]),
        status=status,
        message=f"IPOPT: {status} after {iterations} iterations; RMS error {rms:.3g} "
        f"(start {rms0:.3g}) on {xa.shape[0]} samples"
        + ("" if stats["success"] else " (not converged: the last iterate is returned)"),
        iterations=iterations,
        rms=rms,
        rms_start=rms0,
        objective=float(sol["f"]),
        constraint_violation=spec.violation(p),
        wall_time=time.perf_counter() - start,
    )


def _solver(
    fis: FIS,
    spec: FISParameters,
    xa: np.ndarray,
    ya: np.ndarray,
    regularization: float,
    max_iter: int,
    tol: float,
    num_points: int,
) -> ca.Function:
    """IPOPT on the least-squares objective of :func:`fit`, rows ``A p <= b`` as ``g``.

    The Hessian is Gauss-Newton's, ``J^T J`` of the scaled residuals (plus the
    regularisation's, exact): cheap to build, positive semi-definite, and exact
    at a zero residual, where it converges quadratically.
    """
    n_samples, n = xa.shape[0], len(spec)
    f = fis_function(fis, spec=spec, num_points=num_points)
    p = ca.SX.sym("p", n)  # SX: the samples' graphs inlined, fast to evaluate
    out = f.map(n_samples)(ca.DM(xa.T), ca.repmat(p, 1, n_samples))
    widths = np.array([[v.range[1] - v.range[0]] for v in fis.outputs])
    r = ca.vec((out - ca.DM(ya.T)) / ca.DM(np.repeat(widths, n_samples, axis=1)))
    weight = 1.0 / r.numel()
    scales = _scales(fis, spec)
    d = (p - ca.DM(spec.values)) / ca.DM(scales)
    objective = 0.5 * weight * ca.sumsqr(r) + 0.5 * regularization * ca.sumsqr(d) / max(n, 1)
    jac = ca.Function("residual_jacobian", [p], [ca.jacobian(r, p)])
    x, lam_f = ca.MX.sym("x", n), ca.MX.sym("lam_f")
    lam_g, none = ca.MX.sym("lam_g", spec.A.shape[0]), ca.MX.sym("p", 0, 1)
    jx = jac(x)
    reg = np.diag(regularization / max(n, 1) / scales**2) if n else np.zeros((0, 0))
    hess = lam_f * (weight * ca.mtimes(jx.T, jx) + ca.DM(reg))
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": max_iter,
        "ipopt.tol": tol,
        # the start is feasible and the objective small: a barrier started at IPOPT's
        # default 0.1 would outweigh it and walk the parameters away from the start
        "ipopt.mu_init": 1e-8,
        "hess_lag": ca.Function(
            "nlp_hess_l",
            [x, none, lam_f, lam_g],
            [ca.triu(hess)],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        ),
    }
    g = ca.mtimes(ca.DM(spec.A), p) if spec.A.size else ca.SX(0, 1)
    return ca.nlpsol("fit", "ipopt", {"x": p, "f": objective, "g": g}, opts)
