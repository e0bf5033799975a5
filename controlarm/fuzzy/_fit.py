"""From a parameter vector back to a FIS (:func:`with_parameters`), to a CasADi
function of inputs and parameters (:func:`fis_function`), and a least-squares fit
of the parameters to samples with IPOPT (:func:`fit`, ANFIS's use, gradient-based).

:func:`fis_function` runs the engine's own inference (``_engine._infer``) on a plan
whose MF parameters are CasADi symbols. The engine decides degenerate cases
(``a == b`` of a ``trimf`` ...) on the parameters in Python: here on the FIS's own
values (:class:`_Sym` compares by value, computes symbolically), which the rows of
:func:`~controlarm.fuzzy.fis_parameters` (strict gaps, ties, signs) keep valid.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ._engine import _infer, _plan_of
from ._inference import DEFAULT_NUM_POINTS, _check_num_points, _function_name, evalfis
from ._model import FIS, MembershipFunction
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
        ``fis`` with the free numbers replaced and the tied ones derived (a
        copy bit for bit, a mirror image ``2 m - p`` rounded once); a number
        none of whose sources changed keeps its bits, so
        ``with_parameters(fis, spec.values, spec=spec) == fis`` bit for bit.

    Raises
    ------
    ValueError
        Values of the wrong shape, not finite, or making an MF invalid
        (e.g. a ``trimf`` with ``b < a``).

    Examples
    --------
    >>> from controlarm.fuzzy import evalfis, fis_parameters, paper_fis, with_parameters
    >>> fis = paper_fis()
    >>> spec = fis_parameters(fis, mf=False)  # the five output constants
    >>> fis2 = with_parameters(fis, [-2, -1, 0, 1, 2], spec=spec)
    >>> float(evalfis(fis2, [0.5, 0.5]))
    1.0
    >>> with_parameters(fis, spec.values, spec=spec) == fis
    True
    """
    spec = _spec_for(fis, spec)
    p = _vector(spec, values)
    same = [
        bool(a == b) and math.copysign(1, a) == math.copysign(1, b)
        for a, b in zip(p, spec.values, strict=True)
    ]
    it = iter(zip(spec.full_expressions([float(v) for v in p]), spec.expressions, strict=True))

    def rebuilt(mf: MembershipFunction) -> MembershipFunction:
        # a number none of whose sources changed keeps the FIS's own bits (so a mirror
        # image 2 m - p, or a zero tied to a -0.0, round-trips exactly)
        pairs = [(next(it), own) for own in mf.params]
        params = tuple(own if all(same[k] for k, _ in e[1]) else v for (v, e), own in pairs)
        return dataclasses.replace(mf, params=params)

    sides = [
        tuple(dataclasses.replace(var, mfs=tuple(rebuilt(mf) for mf in var.mfs)) for var in vs)
        for vs in (fis.inputs, fis.outputs)
    ]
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
    CasADi expression, ``x < a``) uses ``sym``. The operators are added below.
    """

    __slots__ = ("sym", "value")
    __hash__ = None  # type: ignore[assignment]

    def __init__(self, value: float, sym: Any) -> None:
        self.value, self.sym = value, sym

    def __neg__(self) -> Any:
        return -self.sym


def _compare(op: Callable[[Any, Any], Any]) -> Callable[[_Sym, Any], Any]:
    def method(self: _Sym, other: Any) -> Any:
        if isinstance(other, (ca.SX, ca.MX)):
            return op(self.sym, other)
        return op(self.value, other.value if isinstance(other, _Sym) else other)

    return method


def _arithmetic(op: Callable[[Any, Any], Any], reflected: bool) -> Callable[[_Sym, Any], Any]:
    def method(self: _Sym, other: Any) -> Any:
        return op(_u(other), self.sym) if reflected else op(self.sym, _u(other))

    return method


for _name in ("lt", "le", "gt", "ge", "eq", "ne"):
    setattr(_Sym, f"__{_name}__", _compare(getattr(operator, _name)))
for _name in ("add", "sub", "mul", "truediv", "pow"):
    setattr(_Sym, f"__{_name}__", _arithmetic(getattr(operator, _name), False))
    setattr(_Sym, f"__r{_name}__", _arithmetic(getattr(operator, _name), True))


def _unwrapping(func: Callable[..., Any]) -> Callable[..., Any]:
    return lambda *args: func(*(_u(a) for a in args))


def _power(a: Any, b: Any) -> Any:
    """``a ** b`` for ``a >= 0``; with a symbolic exponent, a derivative without NaN at 0.

    ``d(a^b)/db = a^b log(a)`` is ``0 * -inf`` at ``a == 0`` (a ``gbellmf`` at its
    centre); the value there, ``0`` for ``b > 0``, is unchanged.
    """
    a, b = _u(a), _u(b)
    if isinstance(b, (ca.SX, ca.MX)):
        return ca.if_else(a > 0, ca.power(ca.fmax(a, 1e-300), b), 0.0)
    return ca.power(a, b)


_OPS = dataclasses.replace(
    CASADI,
    where=_unwrapping(CASADI.where),
    maximum=_unwrapping(CASADI.maximum),
    minimum=_unwrapping(CASADI.minimum),
    exp=_unwrapping(CASADI.exp),
    abs=_unwrapping(CASADI.abs),
    power=_power,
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
    if [c[0] for c in calls] != [j for j, _ in keys]:  # pragma: no cover - a changed engine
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
        output ``y`` (``n_outputs`` column), SX: ``evalfis(with_parameters(fis,
        p, spec=spec), x)`` wherever ``p`` satisfies the rows of ``spec``.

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
        IPOPT converged (to its tolerance or its acceptable one), or the fit
        stalled (status ``"Stalled"``, see :func:`fit`).
    status : str
        IPOPT's return status, e.g. ``"Solve_Succeeded"``, or ``"Stalled"``.
    message : str
        One sentence on the outcome.
    iterations : int
        IPOPT iterations.
    rms, rms_start : float
        Root-mean-square error of the fitted and of the starting FIS on the
        samples (over points and outputs, in the outputs' units), by evalfis.
    objective : float
        The objective at ``parameters`` (see :func:`fit`).
    constraint_violation : float
        ``spec.violation(parameters)``: 0 when every bound and row holds.
    wall_time : float
        Seconds, building the problem included.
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
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    xa = xa.reshape(-1, 1) if xa.ndim == 1 and n_in == 1 else xa
    ya = ya.reshape(-1, 1) if ya.ndim == 1 and n_out == 1 else ya
    if xa.ndim != 2 or xa.shape[1] != n_in or xa.shape[0] < 1:
        raise ValueError(f"x must have shape (N, {n_in}) (one column per input), got {xa.shape}")
    if ya.shape != (len(xa), n_out):
        raise ValueError(
            f"y must have shape ({len(xa)},) or ({len(xa)}, {n_out}) (one row per sample of x), "
            f"got {np.shape(y)}"
        )
    if not (np.isfinite(xa).all() and np.isfinite(ya).all()):
        raise ValueError("x and y must be finite; got NaN or infinity")
    return xa, ya


def _check_differentiable(fis: FIS, spec: FISParameters) -> None:
    if fis.type == "mamdani" and fis.defuzz_method != "centroid":
        raise ValueError(
            f"fit needs an output differentiable in the parameters; a Mamdani FIS with "
            f"defuzz_method={fis.defuzz_method!r} picks a grid point (piecewise constant, zero "
            "gradient almost everywhere); centroid is differentiable"
        )
    if fis.type == "mamdani" and spec.rules:
        raise ValueError(
            "fit of a Mamdani FIS needs rules=False: the engine samples its output MFs "
            "numerically on the output grid, so their parameters have no derivative"
        )


def _scales(fis: FIS, spec: FISParameters) -> np.ndarray:
    """Per entry: the range width of its variable (the regularisation's unit)."""
    sides = {"input": fis.inputs, "output": fis.outputs}
    tags = [re.match(r"([a-z]+)(\d+)", name) for name in spec.names]  # "input2", "output1"
    return np.array([np.ptp(sides[m[1]][int(m[2]) - 1].range) for m in tags if m])


_STALLED = " (the objective improved by less than 1e-4 in 20 iterations: best iterate kept)"


def _check_options(regularization: Any, max_iter: Any, tol: Any) -> None:
    for name, value, ok, want in (
        ("regularization", regularization, lambda v: math.isfinite(v) and v >= 0, "a number >= 0"),
        ("max_iter", max_iter, lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        ("tol", tol, lambda v: 0 < v < 1, "a number in (0, 1)"),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not ok(value):
            raise ValueError(f"{name} must be {want}, got {value!r}")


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

    Minimises ``J(p) = 1/2 mean(((f(x_i, p) - y_i) / w_out)^2) + regularization / 2
    mean(((p - p0) / w)^2)`` (``w_out``: each output's range width; ``p0``: the
    start's vector; ``w``: each entry's variable's range width) with IPOPT, a
    Gauss-Newton Hessian and exact derivatives through :func:`fis_function`,
    subject to the bounds and rows ``A p <= b`` of :func:`fis_parameters` (MFs
    and peaks stay ordered, input ranges covered).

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
        IPOPT's tolerance (the objective, a mean of squared relative errors, is small).
    num_points : int, default 101
        Samples of each Mamdani output range.

    Returns
    -------
    FitResult
        The fitted FIS and vector, success, status, message, iterations, RMS
        error before and after, constraint violation and time. Status
        ``"Stalled"`` (a success) means the objective improved by less than
        1e-4 (relative) in 20 iterations: a non-zero residual (Gauss-Newton is
        then linear) or samples on the corners of piecewise-linear MFs (a
        non-smooth objective) keep IPOPT from its tight tolerance.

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
    solver, monitor = _solver(fis, spec, xa, ya, float(regularization), max_iter, tol, num_points)
    sol = solver(
        x0=spec.values, lbx=spec.lower, ubx=spec.upper, lbg=-np.inf, ubg=spec.b.reshape(-1, 1)
    )
    stats = solver.stats()
    success = bool(stats["success"]) or monitor.stalled
    status = "Stalled" if monitor.stalled else str(stats["return_status"])
    best = not stats["success"] and monitor.best_f < math.inf  # IPOPT's last iterate is not
    p = monitor.best_x if best else np.asarray(sol["x"], dtype=float).ravel()
    p = np.clip(p, spec.lower, spec.upper)
    fitted = with_parameters(fis, p, spec=spec)
    rms, rms0 = (
        float(np.sqrt(np.mean((evalfis(f, xa, squeeze=False) - ya) ** 2))) for f in (fitted, fis)
    )
    iterations = int(stats["iter_count"])
    note = (
        _STALLED if monitor.stalled else "" if success else " (not converged: best iterate kept)"
    )
    return FitResult(
        fis=fitted,
        parameters=p,
        spec=spec,
        success=success,
        status=status,
        message=f"IPOPT: {status} after {iterations} iterations; RMS error {rms:.3g} "
        f"(start {rms0:.3g}) on {xa.shape[0]} samples{note}",
        iterations=iterations,
        rms=rms,
        rms_start=rms0,
        objective=monitor.best_f if best else float(sol["f"]),
        constraint_violation=spec.violation(p),
        wall_time=time.perf_counter() - start,
    )


class _Monitor(ca.Callback):
    """IPOPT's iteration callback: keeps the best iterate, stops a stalled fit (see fit)."""

    STALL_RTOL = 1e-4
    STALL_ITERATIONS = 20

    def __init__(self, nx: int, ng: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.best_f, self.best_x = math.inf, np.zeros(nx)
        self.ref, self.since, self.stalled = math.inf, 0, False
        self.construct("fit_monitor", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        size = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng}
        return ca.Sparsity.dense(size.get(ca.nlpsol_out(i), 0))

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        names = [ca.nlpsol_out(i) for i in range(len(arg))]
        f = float(arg[names.index("f")])
        if f < self.best_f:
            self.best_f = f
            self.best_x = np.asarray(arg[names.index("x")], dtype=float).ravel().copy()
        if f < self.ref * (1 - self.STALL_RTOL) or self.ref == math.inf:
            self.ref, self.since = f, 0
        else:
            self.since += 1
        self.stalled = self.since >= self.STALL_ITERATIONS
        return [ca.DM(int(self.stalled))]


def _solver(
    fis: FIS,
    spec: FISParameters,
    xa: np.ndarray,
    ya: np.ndarray,
    regularization: float,
    max_iter: int,
    tol: float,
    num_points: int,
) -> tuple[ca.Function, _Monitor]:
    """IPOPT on :func:`fit`'s objective, rows ``A p <= b`` as ``g``, Gauss-Newton's Hessian
    ``J^T J`` (cheap, positive semi-definite, exact at a zero residual)."""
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
    opts["iteration_callback"] = monitor = _Monitor(n, spec.A.shape[0])
    g = ca.mtimes(ca.DM(spec.A), p) if spec.A.size else ca.SX(0, 1)
    return ca.nlpsol("fit", "ipopt", {"x": p, "f": objective, "g": g}, opts), monitor
