"""Simulation of controlarm systems inside CasADi.

:func:`simulate` compiles a system (a block or a diagram of blocks, see
:func:`~controlarm.blocks.compile_system`) and integrates it in one CasADi
call: the whole time grid, not one Python call per step. It returns a
``control.TimeResponseData`` labelled exactly as
``control.input_output_response`` labels it, so everything downstream
(``.plot()``, ``.outputs``, ``step_info``, :func:`controlarm.step_metrics`)
works unchanged.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from .._validation import did_you_mean
from ..blocks import SymbolicBlock, compile_system
from ..blocks._block import function_name
from ..blocks._buffer import BoundFunction
from ..blocks._codegen import compile_function

__all__ = ["METHODS", "BatchResponse", "SimulationError", "simulate", "simulate_batch"]

METHODS = ("cvodes", "rk4")
"""Integration methods: ``"cvodes"`` (variable-step BDF with error control,
SUNDIALS CVODES) and ``"rk4"`` (classical fixed-step Runge-Kutta)."""

_BLOWUP = 1e8


class SimulationError(RuntimeError):
    """An integration failed or a signal became non-finite or unbounded."""


def _as_grid(timepts: Any) -> np.ndarray:
    T = np.asarray(timepts, dtype=float)
    if T.ndim != 1 or T.size < 2:
        raise ValueError(f"timepts must be a 1-D array of at least 2 times, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError("timepts must be finite")
    if np.any(np.diff(T) <= 0):
        k = int(np.argmax(np.diff(T) <= 0))
        raise ValueError(
            f"timepts must be strictly increasing; timepts[{k + 1}] = {T[k + 1]} follows {T[k]}"
        )
    return T


def _as_inputs(inputs: Any, block: SymbolicBlock, N: int) -> np.ndarray:
    nu = block.ninputs
    U = np.asarray(inputs, dtype=float)
    if U.ndim == 0:
        return np.full((nu, N), float(U))
    if U.ndim == 1:
        if U.size == nu and not (nu == 1 and N == 1):
            return np.repeat(U[:, None], N, axis=1)
        if nu == 1 and U.size == N:
            return U[None, :]
    if U.ndim == 2 and U.shape == (nu, N):
        return U
    raise ValueError(
        f"inputs must be a scalar, a vector of {nu} values or an array of shape "
        f"({nu}, {N}) (inputs {list(block.inputs)} at {N} times), got shape {U.shape}"
    )


def _as_state(initial_state: Any, block: SymbolicBlock) -> np.ndarray:
    nx = block.nstates
    if (
        isinstance(initial_state, Sequence)
        and not isinstance(initial_state, str)
        and any(np.ndim(v) > 0 for v in initial_state)
    ):
        initial_state = np.concatenate([np.ravel(v) for v in initial_state])
    X0 = np.asarray(initial_state, dtype=float)
    if X0.ndim == 0:
        return np.full(nx, float(X0))
    if X0.size != nx:
        raise ValueError(
            f"initial_state must have {nx} entries (states {list(block.states)}), got {X0.size}"
        )
    return X0.ravel()


@functools.lru_cache(maxsize=64)
def _rk4_step(block: SymbolicBlock) -> ca.Function:
    """One RK4 step with inputs linear between the interval's end values."""
    x = ca.SX.sym("x", block.nstates)
    u0 = ca.SX.sym("u0", block.ninputs)
    u1 = ca.SX.sym("u1", block.ninputs)
    t = ca.SX.sym("t")
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", block.nparams)

    def f(tt, xx, uu):
        return block.rhs(tt, xx, uu, p)

    um = 0.5 * (u0 + u1)
    k1 = f(t, x, u0)
    k2 = f(t + h / 2, x + h / 2 * k1, um)
    k3 = f(t + h / 2, x + h / 2 * k2, um)
    k4 = f(t + h, x + h * k3, u1)
    return ca.Function(
        "rk4_step",
        [x, u0, u1, t, h, p],
        [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
        ["x", "u0", "u1", "t", "h", "p"],
        ["xf"],
    )


@functools.lru_cache(maxsize=32)
def _rk4_interval(block: SymbolicBlock, substeps: int, codegen: bool | None) -> ca.Function:
    """One interval of the output grid: ``substeps`` RK4 steps, inputs linear."""
    step = _rk4_step(block)
    x = ca.SX.sym("x", block.nstates)
    u0 = ca.SX.sym("u0", block.ninputs)
    u1 = ca.SX.sym("u1", block.ninputs)
    t = ca.SX.sym("t")
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", block.nparams)
    xk = x
    hs = h / substeps
    for j in range(substeps):
        a = j / substeps
        b = (j + 1) / substeps
        xk = step(xk, u0 + a * (u1 - u0), u0 + b * (u1 - u0), t + j * hs, hs, p)
    fn = ca.Function(
        function_name(block.name, f"rk4x{substeps}"),
        [x, u0, u1, t, h, p],
        [xk],
        ["x", "u0", "u1", "t", "h", "p"],
        ["xf"],
    )
    return compile_function(fn, enabled=codegen)


STACK = 8
"""Simulations that :func:`simulate_batch` integrates together, as one ODE in
one CVODES instance (tolerances divided by the square root of the count, so
that each one's error test is at least as strict as alone)."""


def _slices(n: int, stack: int) -> list[slice]:
    return [slice(k * n, (k + 1) * n) for k in range(stack)]


@functools.lru_cache(maxsize=64)
def _ode_function(block: SymbolicBlock, codegen: bool | None, stack: int = 1) -> ca.Function:
    """``ode(x, ab, p, t)``: the right-hand side with inputs ``u = a + b t``;
    for ``stack`` copies of the system, each with its states, inputs and
    parameters (concatenated)."""
    nx, nu, npar = block.nstates, block.ninputs, block.nparams
    x = ca.SX.sym("x", nx * stack)
    ab = ca.SX.sym("ab", 2 * nu * stack)
    p = ca.SX.sym("p", npar * stack)
    t = ca.SX.sym("t")
    rhs = []
    for xs, abs_, ps in zip(
        _slices(nx, stack), _slices(2 * nu, stack), _slices(npar, stack), strict=True
    ):
        u = ab[abs_][:nu] + ab[abs_][nu:] * t
        rhs.append(block.rhs(t, x[xs], u, p[ps]))
    fn = ca.Function(
        function_name(block.name, "ode" if stack == 1 else f"ode{stack}"),
        [x, ab, p, t],
        [ca.vertcat(*rhs)],
        ["x", "ab", "p", "t"],
        ["ode"],
    )
    return compile_function(fn, with_jacobian=True, enabled=codegen)


@functools.lru_cache(maxsize=32)
def _cvodes_integrator(
    block: SymbolicBlock,
    grid: bytes,
    rtol: float,
    atol: float,
    max_steps: int,
    codegen: bool | None = None,
    constant_input: bool = False,
    stack: int = 1,
) -> ca.Function:
    """CVODES over the grid; inputs ``u = a + b t`` change per interval (``u``)
    or, with ``constant_input``, are fixed over the whole grid (part of ``p``),
    which spares the solver a restart at every output time.

    With ``stack`` > 1 the integrator carries that many copies of the system.
    CVODES measures the error in the root mean square over all states, so
    each copy's error can be up to ``sqrt(stack)`` times the mean; the
    tolerances are divided by that factor.
    """
    T = np.frombuffer(grid)
    ode = _ode_function(block, codegen, stack)
    x = ca.MX.sym("x", block.nstates * stack)
    ab = ca.MX.sym("ab", 2 * block.ninputs * stack)  # u(t) = a + b t on each interval
    p = ca.MX.sym("p", block.nparams * stack)
    t = ca.MX.sym("t")
    if constant_input:
        dae = {"x": x, "p": ca.vertcat(ab, p), "t": t, "ode": ode(x, ab, p, t)}
    else:
        dae = {"x": x, "u": ab, "p": p, "t": t, "ode": ode(x, ab, p, t)}
    scale = float(np.sqrt(stack))
    opts = {
        "reltol": rtol / scale,
        "abstol": atol / scale,
        "max_num_steps": max_steps,
        "disable_internal_warnings": True,
        "regularity_check": False,  # non-finite values are caught after the run
        "show_eval_warnings": False,
    }
    return ca.integrator("cvodes", "cvodes", dae, float(T[0]), T[1:], opts)


@functools.lru_cache(maxsize=64)
def _output_map(block: SymbolicBlock, N: int, codegen: bool | None, stack: int = 1) -> ca.Function:
    """All outputs at the ``N`` points of a grid, in one compiled call.

    ``y(t, x, u, p)`` mapped over the grid with ``p`` shared by all points:
    takes the grid ``t`` (1, N), the states (nstates, N) and the inputs
    (ninputs, N), returns (noutputs, N); with ``stack`` copies of the
    system, their states, inputs, parameters and outputs are concatenated
    per point. Outputs that are states cost a copy in C.
    """
    nx, nu, npar = block.nstates, block.ninputs, block.nparams
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nx * stack)
    u = ca.SX.sym("u", nu * stack)
    p = ca.SX.sym("p", npar * stack)
    ys = [
        block.out(t, x[xs], u[us], p[ps])
        for xs, us, ps in zip(
            _slices(nx, stack), _slices(nu, stack), _slices(npar, stack), strict=True
        )
    ]
    y = ca.Function("y", [t, x, u, p], [ca.vertcat(*ys)], ["t", "x", "u", "p"], ["y"])
    name = function_name(block.name, f"outputs{N}" + ("" if stack == 1 else f"x{stack}"))
    return compile_function(y.map(name, "serial", N, [3], [], {}), enabled=codegen)


class _Run:
    """Simulations in two compiled calls: integrate, then all outputs.

    The integrator writes the states time-major (one row per grid point)
    into an array that the output function reads in place; one numpy copy
    transposes the outputs into the caller's array (faster than generated
    C at it). No Python and no copy per step or per output point.
    ``stack`` simulations run together as one ODE (see :data:`STACK`).

    With ``constant`` segments (inputs ``a + b t`` with the same ``a`` and
    ``b`` over the whole grid) CVODES takes them as parameters, which spares
    it a restart at every output time.
    """

    def __init__(
        self,
        block: SymbolicBlock,
        T: np.ndarray,
        method: str,
        solver: tuple,
        codegen: bool | None,
        constant: bool,
        stack: int = 1,
    ):
        N, K = T.size, stack
        nx, nu, npar = block.nstates, block.ninputs, block.nparams
        self.method, self.constant, self.stack = method, constant, K
        self.XT = np.zeros((N, K * nx))  # the states, time-major
        self.YT = np.zeros((N, K * block.noutputs))  # the outputs, time-major
        self.UT = np.zeros((N, K * nu))
        self.x0 = np.zeros((K, nx))
        self._T = np.array(T, dtype=float)
        self._integrate = None
        if nx and method == "rk4":
            if K != 1:
                raise ValueError("rk4 runs one simulation at a time")
            (substeps,) = solver
            step = _rk4_interval(block, substeps, codegen).mapaccum("rk4", N - 1, [0], [0])
            self.p = np.zeros((1, npar))
            self._P = np.zeros((N - 1, npar))
            self._integrate = BoundFunction(step)
            self._integrate.arg("x", self.x0)
            self._integrate.arg("u0", self.UT[:-1])
            self._integrate.arg("u1", self.UT[1:])
            self._integrate.arg("t", self._T[:-1])
            self._integrate.arg("h", np.diff(self._T))
            self._integrate.arg("p", self._P)
        elif nx:
            rtol, atol, max_steps = solver
            F = _cvodes_integrator(block, T.tobytes(), rtol, atol, max_steps, codegen, constant, K)
            self._integrate = BoundFunction(F)
            if constant:  # p = [a, b of each; parameters of each]
                pfull = np.zeros(K * (2 * nu + npar))
                self._ab = pfull[: 2 * nu * K].reshape(K, 2 * nu)
                self.p = pfull[2 * nu * K :].reshape(K, npar)
                self._integrate.arg("p", pfull)
            else:  # u = [a, b of each], per interval
                self._ab = np.zeros((N - 1, K, 2 * nu))
                self.p = np.zeros((K, npar))
                self._integrate.arg("u", self._ab)
                self._integrate.arg("p", self.p)
            self._integrate.arg("x0", self.x0)
            for name in F.name_in():  # unused inputs (z0, adjoint seeds) stay zero
                if name not in ("x0", "p", "u") and F.nnz_in(name):
                    self._integrate.arg(name, np.zeros(F.nnz_in(name)))
        else:
            self.p = np.zeros((K, npar))
        if self._integrate is not None:
            self._integrate.res("xf", self.XT[1:])
        self._outputs = BoundFunction(_output_map(block, N, codegen, K))
        self._outputs.arg("t", self._T)
        self._outputs.arg("x", self.XT)
        self._outputs.arg("u", self.UT)
        self._outputs.arg("p", self.p)
        self._outputs.res("y", self.YT)

    def __call__(
        self,
        x0,
        U,
        segments,
        p,
        Y: np.ndarray,
        X: np.ndarray | None = None,
        copy_inputs: bool = True,
    ) -> None:
        """Simulate ``stack`` systems: initial states ``x0`` (stack, nstates),
        a sequence of inputs ``U`` (ninputs, N) and of their ``segments``,
        parameters ``p`` (stack, nparams); write the outputs into ``Y``
        (stack, noutputs, N) and, if given, the states into
        ``X`` (stack, nstates, N). The states stay in ``self.XT``
        (time-major) until the next call. ``copy_inputs=False`` keeps the
        inputs of the previous call (a batch with shared inputs)."""
        K = self.stack
        self.x0[:] = x0
        self.p[:] = p
        if copy_inputs and self.UT.size:
            self.UT.reshape(-1, K, U[0].shape[0])[:] = np.stack(U, axis=2).transpose(1, 2, 0)
        self.XT[0] = self.x0.reshape(-1)
        if self._integrate is not None:
            if self.method == "rk4":
                self._P[:] = self.p[0]
            elif self.constant:
                self._ab[:] = [s[1][:, 0] for s in segments]
            else:
                self._ab[:] = np.stack([s[1] for s in segments], axis=2).transpose(1, 2, 0)
            self._integrate.eval()
        self._outputs.eval()
        np.copyto(Y.reshape(-1, self.YT.shape[0]), self.YT.T)
        if X is not None:
            nx = self.x0.shape[1]
            for k in range(K):
                X[k] = self.XT[:, k * nx : (k + 1) * nx].T


@functools.lru_cache(maxsize=32)
def _run(
    block: SymbolicBlock,
    grid: bytes,
    method: str,
    solver: tuple,
    codegen: bool | None,
    constant: bool,
    stack: int = 1,
) -> _Run:
    return _Run(block, np.frombuffer(grid), method, solver, codegen, constant, stack)


def simulate(
    sys: Any,
    timepts: Any,
    inputs: Any = 0,
    initial_state: Any = 0,
    params: Mapping[str, Any] | None = None,
    *,
    method: str = "cvodes",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    substeps: int = 1,
    max_steps: int = 20_000,
    codegen: bool | None = None,
) -> ct.TimeResponseData:
    """Simulate a controlarm system over a time grid, in one CasADi call.

    Parameters
    ----------
    sys : controlarm block or diagram
        A system made by controlarm factories, or a ``control.interconnect``
        of them (and of continuous-time ``StateSpace`` systems).
    timepts : array_like, shape (N,)
        Strictly increasing times at which the response is returned, s.
    inputs : float, array_like of shape (ninputs,) or (ninputs, N)
        Input values at ``timepts``, linearly interpolated in between (as
        ``control.input_output_response`` does); a scalar or a vector is held
        constant.
    initial_state : float or array_like
        Initial state (a scalar for all states, a vector, or a list of
        per-subsystem vectors as python-control accepts).
    params : dict, optional
        Parameter values keyed as the system's ``params`` (``"pid.kp"``,
        ``"arm.m"``...). An unknown key raises ``ValueError``.
    method : {"cvodes", "rk4"}
        ``"cvodes"``: variable-step BDF with error control (``rtol``,
        ``atol``); ``"rk4"``: fixed-step classical Runge-Kutta with
        ``substeps`` steps per interval of ``timepts``.
    rtol, atol : float
        Relative and absolute tolerances of ``"cvodes"``.
    substeps : int
        RK4 steps per interval of ``timepts`` (``"rk4"`` only).
    max_steps : int
        CVODES step limit per output interval; an integration that needs more
        fails instead of hanging.
    codegen : bool, optional
        Generated C code: None (default) uses it where a C compiler exists
        (compiled once, cached on disk by content), False never, True
        requires it. Without a compiler the CasADi virtual machine runs the
        same functions, after a one-line notice.

    Returns
    -------
    control.TimeResponseData
        ``time``, ``outputs``, ``states``, ``inputs`` with the system's labels,
        ``sysname`` and ``params``, as ``control.input_output_response``.

    Raises
    ------
    SimulationError
        If the integrator fails or a state becomes non-finite or exceeds
        1e8 in magnitude; the message gives the time and the signal.

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> arm = controlarm.planar_arm()
    >>> resp = controlarm.simulate(arm, np.linspace(0, 1, 101))
    >>> resp.outputs.shape, resp.output_labels[:3]
    ((6, 101), ['q[0]', 'q[1]', 'q[2]'])
    """
    block = compile_system(sys)
    T = _as_grid(timepts)
    N = T.size
    U = _as_inputs(inputs, block, N)
    X0 = _as_state(initial_state, block)
    p = block.param_vector(params)
    if method not in METHODS:
        raise ValueError(
            f"method must be one of {METHODS}, got {method!r}{did_you_mean(str(method), METHODS)}"
        )
    if not (isinstance(substeps, int | np.integer) and substeps >= 1):
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    Y = np.empty((1, block.noutputs, N))
    X = np.empty((1, block.nstates, N))
    solver = (int(substeps),) if method == "rk4" else (float(rtol), float(atol), int(max_steps))
    _simulate_into(block, T, [U], X0[None], p[None], method, solver, codegen, Y, X)
    Y, X = Y[0], X[0]
    return ct.TimeResponseData(
        T,
        Y,
        X,
        U,
        params=dict(params or {}),
        output_labels=list(block.outputs),
        input_labels=list(block.inputs),
        state_labels=list(block.states),
        sysname=getattr(sys, "name", block.name),
        title=f"Input/output response for {getattr(sys, 'name', block.name)}",
        issiso=block.ninputs == 1 and block.noutputs == 1,
    )


def _input_segments(T: np.ndarray, U: np.ndarray) -> tuple[bool, np.ndarray]:
    """Inputs as ``a + b t`` per interval; whether they are constant over the grid."""
    slope = np.diff(U, axis=1) / np.diff(T)
    offset = U[:, :-1] - slope * T[:-1]
    ab = np.vstack([offset, slope])
    return bool(np.all(ab == ab[:, :1])), ab  # held inputs: no restart at output times


def _simulate_into(
    block,
    T,
    U,
    X0,
    p,
    method,
    solver,
    codegen,
    Y,
    X=None,
    segments=None,
    run=None,
    labels=None,
    copy_inputs=True,
) -> None:
    """Simulations (a stack of them, one CasADi run), written into ``Y`` and
    ``X``, with the checks of :func:`simulate`.

    ``U`` and ``segments`` are sequences with one entry per simulation,
    ``X0`` and ``p`` arrays with one row; ``labels`` name the simulations in
    error messages. If a stack fails, its simulations are run one by one, so
    that an error names the one that failed and the others still finish.
    """
    K = len(U)
    labels = labels or [""] * K
    segments = [_input_segments(T, u) for u in U] if segments is None else segments
    if run is None:
        constant = all(s[0] for s in segments)
        run = _run(block, T.tobytes(), method, solver, codegen, constant, K)
    try:
        run(X0, U, segments, p, Y, X, copy_inputs)
        failed = None
    except RuntimeError as exc:
        failed = exc
    if K > 1:
        if failed is not None or not (_finite(run.XT) and _finite(Y)):
            for k in range(K):
                _simulate_into(
                    block,
                    T,
                    U[k : k + 1],
                    X0[k : k + 1],
                    p[k : k + 1],
                    method,
                    solver,
                    codegen,
                    Y[k : k + 1],
                    None if X is None else X[k : k + 1],
                    segments[k : k + 1],
                    labels=labels[k : k + 1],
                )
        return
    if failed is not None:
        if method == "rk4":  # no solver failure to locate: report CasADi's message
            msg = f"integration of {block.name!r} failed: {failed}"
        else:
            msg = _cvodes_failure(
                block, T, segments[0][1], X0[0], p[0], (*solver, codegen), failed
            )
        raise SimulationError(msg + labels[0]) from None
    _check_finite(run.XT.T, T, block.states, "state" + labels[0])
    _check_finite(Y[0], T, block.outputs, "output" + labels[0])


def _finite(X: np.ndarray) -> bool:
    """Whether every entry is finite and at most 1e8 in magnitude.

    max and min, not a BLAS dot product: BLAS thread pools stall in forked
    workers.
    """
    flat = np.ravel(X, order="K")  # a view for C- and F-ordered arrays
    return flat.size == 0 or bool(flat.max() <= _BLOWUP and flat.min() >= -_BLOWUP)  # NaN: False


def _check_finite(X: np.ndarray, T: np.ndarray, labels: Sequence[str], kind: str) -> None:
    """Raise if an entry of ``X`` (signals x times) is non-finite or above 1e8."""
    if _finite(X):
        return
    bad = ~np.isfinite(X) | (np.abs(X) > _BLOWUP)
    if bad.any():
        k = int(np.argmax(bad.any(axis=0)))
        i = int(np.argmax(bad[:, k]))
        what = "non-finite" if not np.isfinite(X[i, k]) else "unbounded"
        raise SimulationError(
            f"{kind} {labels[i]!r} became {what} "
            f"({X[i, k]:.3g}) at t = {T[k]:.6g} s; the system is unstable or the step too large"
        )


def _cvodes_failure(block, T, ab, X0, p, args, exc: Exception) -> str:
    """Locate a CVODES failure to one interval of ``T`` by bisection."""
    import re

    flag = re.search(r"(CV_[A-Z_]+)", str(exc))
    reason = flag.group(1) if flag else "integrator error"
    good, bad = 1, T.size  # T[:good] integrates, T[:bad] fails
    last = X0
    rtol, atol, max_steps, codegen = args
    args = (rtol, atol, min(max_steps, 2000), codegen)  # failing runs spend all their steps
    while bad - good > 1:
        mid = (good + bad) // 2
        F = _cvodes_integrator(block, T[:mid].tobytes(), *args)
        try:
            last = np.array(F(x0=X0, u=ab[:, : mid - 1], p=p)["xf"])[:, -1]
            good = mid
        except RuntimeError:
            bad = mid
    i = int(np.argmax(np.abs(last)))
    return (
        f"integration of {block.name!r} failed between t = {T[good - 1]:.6g} s and "
        f"t = {T[good]:.6g} s ({reason}); the largest state there is "
        f"{block.states[i]!r} = {last[i]:.3g}: the system is diverging or singular"
    )


@dataclass(frozen=True, eq=False)
class BatchResponse:
    """Responses of one system to many parameter sets, inputs or initial states.

    Attributes
    ----------
    time : ndarray (N,)
    outputs : ndarray (B, noutputs, N)
    states : ndarray (B, nstates, N) or None
        Only with ``return_states=True``.
    inputs : ndarray (B, ninputs, N)
    params : tuple of dict
        The parameter overrides of each simulation.
    output_labels, state_labels, input_labels : tuple of str
    sysname : str

    Indexing gives the k-th response as a ``control.TimeResponseData``, so
    :func:`controlarm.step_metrics` and plots take it unchanged.
    """

    time: np.ndarray
    outputs: np.ndarray
    states: np.ndarray | None
    inputs: np.ndarray
    params: tuple[dict, ...]
    output_labels: tuple[str, ...]
    state_labels: tuple[str, ...]
    input_labels: tuple[str, ...]
    sysname: str

    def __len__(self) -> int:
        return self.outputs.shape[0]

    def __getitem__(self, k: int) -> ct.TimeResponseData:
        k = range(len(self))[k]
        return ct.TimeResponseData(
            self.time,
            self.outputs[k],
            None if self.states is None else self.states[k],
            self.inputs[k],
            params=self.params[k],
            output_labels=list(self.output_labels),
            input_labels=list(self.input_labels),
            state_labels=list(self.state_labels) if self.states is not None else None,
            sysname=self.sysname,
            title=f"Input/output response for {self.sysname}",
        )

    def __iter__(self):
        return (self[k] for k in range(len(self)))


def _batch_size(*sizes: int | None) -> int:
    given = {s for s in sizes if s is not None}
    if len(given) > 1:
        raise ValueError(f"batched arguments disagree on the batch size: {sorted(given)}")
    return given.pop() if given else 1


def simulate_batch(
    sys: Any,
    timepts: Any,
    inputs: Any = 0,
    initial_state: Any = 0,
    params: Sequence[Mapping[str, Any]] | None = None,
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 20_000,
    workers: int | None = None,
    return_states: bool = False,
    codegen: bool | None = None,
) -> BatchResponse:
    """Simulate many variants of one system, on all cores.

    The simulations are integrated :data:`STACK` at a time as one ODE, by
    one compiled CVODES integrator (no Python per step, nothing compiled
    twice; the tolerances are tightened so that each simulation's error test
    is at least as strict as alone), and the stacks are split between worker
    processes. A stack that fails is rerun one simulation at a time, so an
    error names the simulation it comes from.

    Parameters
    ----------
    sys : controlarm block or diagram
    timepts : array_like (N,)
    inputs : array_like
        Shared by all (as for :func:`simulate`) or one per simulation, shape
        (B, ninputs, N).
    initial_state : array_like
        Shared, or shape (B, nstates).
    params : sequence of dict, optional
        One parameter override per simulation (keys as for :func:`simulate`).
    rtol, atol, max_steps : float, float, int
        CVODES settings (looser defaults than :func:`simulate`, for speed:
        batches serve Monte Carlo studies and searches).
    workers : int, optional
        Worker processes (forked, writing into shared memory; default: all
        cores). 1 runs in this process.
    return_states : bool
        Keep the states (memory: B x nstates x N floats).
    codegen : bool, optional
        As for :func:`simulate`.

    Returns
    -------
    BatchResponse

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> loop = controlarm.closed_loop(controlarm.planar_arm(),
    ...                               controlarm.pd(**controlarm.PAPER_GAINS["pd"]))
    >>> gains = [{"pd.kp": [k, k, k]} for k in (50.0, 100.0, 200.0)]
    >>> batch = controlarm.simulate_batch(loop, np.linspace(0, 2, 201), 1.0, params=gains)
    >>> len(batch), batch.outputs.shape
    (3, (3, 9, 201))
    """
    import os

    block = compile_system(sys)
    T = _as_grid(timepts)
    N = T.size
    U_in = np.asarray(inputs, dtype=float)
    X_in = np.asarray(initial_state, dtype=float)
    B = _batch_size(
        None if params is None else len(params),
        U_in.shape[0] if U_in.ndim == 3 else None,
        X_in.shape[0] if X_in.ndim == 2 else None,
    )
    params = tuple(dict(p) for p in params) if params is not None else ({},) * B
    P = (
        np.column_stack([block.param_vector(p) for p in params])
        if block.nparams
        else np.zeros((0, B))
    )
    if U_in.ndim == 3:
        U = np.stack([_as_inputs(u, block, N) for u in U_in])
        U_shared = None
    else:
        U_shared = _as_inputs(U_in, block, N)
        U = np.broadcast_to(U_shared, (B, block.ninputs, N))
    if X_in.ndim == 2:
        X0 = np.column_stack([_as_state(x, block) for x in X_in])
    else:
        X0 = np.repeat(_as_state(initial_state, block)[:, None], B, axis=1)
    ny, nx = block.noutputs, block.nstates
    K = STACK if B > 1 else 1
    starts = range(0, B, K)
    nw = max(1, min(int(workers or os.cpu_count() or 1), len(starts)))
    Y = _shared_array((B, ny, N), nw)
    X = _shared_array((B, nx, N), nw) if return_states else None

    shared = U_shared is not None
    if shared:
        segments = [_input_segments(T, U_shared)] * B
        inputs = [U_shared] * B  # the same object: copied into the run once
    else:
        segments = [_input_segments(T, u) for u in U]
        inputs = list(U)
    X0, P = X0.T, P.T  # one row per simulation
    solver = (float(rtol), float(atol), int(max_steps))

    def chunk(c: int) -> tuple[list[int], bool]:
        ks = list(range(c, min(c + K, B)))
        ks += ks[-1:] * (K - len(ks))  # pad the last stack with copies
        return ks, all(segments[k][0] for k in ks)

    # build the compiled calls before forking, so that every worker shares them
    runs = {
        constant: _run(block, T.tobytes(), "cvodes", solver, codegen, constant, K)
        for constant in {chunk(c)[1] for c in starts}
    }

    def run(cs: Sequence[int]) -> None:
        pad_Y = np.empty((K, ny, N))
        pad_X = np.empty((K, nx, N)) if X is not None else None
        for j, c in enumerate(cs):
            ks, constant = chunk(c)
            n = min(K, B - c)
            whole = n == K
            Yc = Y[c : c + K] if whole else pad_Y
            Xc = (X[c : c + K] if whole else pad_X) if X is not None else None
            _simulate_into(
                block,
                T,
                [inputs[k] for k in ks],
                X0[ks],
                P[ks],
                "cvodes",
                solver,
                codegen,
                Yc,
                Xc,
                segments=[segments[k] for k in ks],
                run=runs[constant],
                labels=[f" (simulation {k})" for k in ks],
                copy_inputs=j == 0 or not shared,  # shared inputs: once per worker
            )
            if not whole:
                Y[c : c + n] = pad_Y[:n]
                if X is not None:
                    X[c : c + n] = pad_X[:n]

    _run_parallel(run, starts, nw)
    return BatchResponse(
        T,
        Y,
        X,
        U,
        params,
        tuple(block.outputs),
        tuple(block.states),
        tuple(block.inputs),
        getattr(sys, "name", block.name),
    )


def _shared_array(shape: tuple[int, ...], workers: int) -> np.ndarray:
    """A numpy array that forked worker processes can write into.

    Anonymous shared memory also for one worker: on this kind of machine its
    pages fault in several times faster than ``np.empty``'s (0.16 s against
    0.9 s for the 360 MB of 1000 responses of 5001 points).
    """
    import mmap

    buf = mmap.mmap(-1, max(1, int(np.prod(shape)) * 8))
    return np.frombuffer(buf, dtype=float, count=int(np.prod(shape))).reshape(shape)


def _run_parallel(run, items: Sequence, workers: int) -> None:
    """Run ``run(part)`` over parts of ``items``: in this process, or in forked workers."""
    if workers == 1:
        run(items)
        return
    import multiprocessing as mp
    import traceback

    ctx = mp.get_context("fork")
    chunks = [items[w::workers] for w in range(workers)]
    procs, pipes = [], []
    for chunk in chunks:
        recv, send = ctx.Pipe(duplex=False)

        def target(chunk=chunk, send=send):
            try:
                run(chunk)
                send.send(None)
            except BaseException as exc:  # report to the parent, never hang it
                send.send((type(exc).__name__, str(exc), traceback.format_exc()))

        proc = ctx.Process(target=target, daemon=True)
        proc.start()
        send.close()  # only the worker writes: a worker that dies closes the pipe
        procs.append(proc)
        pipes.append(recv)
    errors = []
    for proc, recv in zip(procs, pipes, strict=True):
        try:
            msg = recv.recv()
        except EOFError:
            msg = ("RuntimeError", "a worker process died without a result", "")
        proc.join()
        if msg is not None:
            errors.append(msg)
    if errors:
        name, text, _ = errors[0]
        if name == "SimulationError":
            raise SimulationError(text)
        raise RuntimeError(f"a batch worker failed: {name}: {text}")
