"""The public simulator: one system, one time grid, one compiled run."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import control as ct
import numpy as np

from ..arm._limits import JOINT_LIMIT_OPTIONS, stopped_block
from ..blocks import compile_system
from ._hybrid import SampledLoop, simulate_sampled
from ._inputs import as_grid, as_inputs, as_state, input_segments
from ._methods import CVODES, RK4, method_options
from ._runner import RUNNERS, Stack, run_stack
from ._stickslip import FRICTION_FORMS, dry_layout, sampled_dry, simulate_stickslip

__all__ = ["simulate"]


def simulate(
    sys: Any,
    timepts: Any,
    inputs: Any = 0,
    initial_state: Any = 0,
    params: Mapping[str, Any] | None = None,
    *,
    method: str | CVODES | RK4 = "cvodes",
    rtol: float | None = None,
    atol: float | None = None,
    substeps: int | None = None,
    max_steps: int | None = None,
    codegen: bool | None = None,
    friction: str = "exact",
    joint_limits: str = "ignore",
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
    method : {"cvodes", "rk4"} or CVODES or RK4
        ``"cvodes"``: variable-step BDF with error control (``rtol``,
        ``atol``); ``"rk4"``: fixed-step classical Runge-Kutta with
        ``substeps`` steps per interval of ``timepts``. An option object
        (:class:`~controlarm.simulation.CVODES`,
        :class:`~controlarm.simulation.RK4`) carries the settings itself.
    rtol, atol : float, optional
        Relative and absolute tolerances of ``"cvodes"`` (default 1e-8, 1e-10).
    substeps : int, optional
        RK4 steps per interval of ``timepts`` (``"rk4"`` only; default 1).
    max_steps : int, optional
        CVODES step limit per output interval (default 20000); an
        integration that needs more fails instead of hanging.
    codegen : bool, optional
        Generated C code: None (default) uses it where a C compiler exists
        (compiled once, cached on disk by content), False never, True
        requires it. Without a compiler the CasADi virtual machine runs the
        same functions, after a one-line notice.
    friction : {"exact", "smooth"}
        How an arm with dry friction (:attr:`~controlarm.RigidArm.has_dry_friction`,
        with ``params`` applied) is simulated. ``"exact"`` (default): stick-slip,
        an event-located switched simulation (scipy's LSODA from Python,
        with ``rtol``, ``atol``; no generated code: see
        :mod:`controlarm.simulation._stickslip` for how and what it costs);
        ``"smooth"``: the arm's block as it is, with ``sign(qd)`` regularised
        as ``tanh(qd / eps)`` (``eps`` the arm's ``smoothing_velocity``), in
        one compiled call like every other system. Systems without dry
        friction are simulated the same way with either. Exact stick-slip
        takes continuous-time systems (an arm, a loop of continuous
        controllers) and ``method="cvodes"``.
    joint_limits : {"ignore", "stop"}
        ``"ignore"`` (default): the arms' position limits play no part (as
        before stops were modelled; check a response with
        :func:`~controlarm.arm._limits.limit_violations`). ``"stop"``: each
        arm with limits (``lower``/``upper``, from ``q_min``/``q_max`` or the
        URDF) meets a hard stop at them, a stiff one-sided spring-damper
        torque (critically damped at 50 Hz on the joint's inertia unless the
        arm states ``stop_stiffness``/``stop_damping``; see
        :mod:`controlarm.arm._limits`); arms without limits are unchanged.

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
    KeyboardInterrupt
        On Ctrl-C, within a right-hand-side evaluation of CVODES (never
        reported as a failure of the system).
    NotImplementedError
        For exact friction in a sampled loop (a discrete controller): pass
        ``friction="smooth"``.

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> arm = controlarm.planar_arm()
    >>> resp = controlarm.simulate(arm, np.linspace(0, 1, 101))
    >>> resp.outputs.shape, resp.output_labels[:3]
    ((6, 101), ['q[0]', 'q[1]', 'q[2]'])
    """
    if friction not in FRICTION_FORMS:
        raise ValueError(f"friction must be one of {FRICTION_FORMS}, got {friction!r}")
    if joint_limits not in JOINT_LIMIT_OPTIONS:
        raise ValueError(
            f"joint_limits must be one of {JOINT_LIMIT_OPTIONS}, got {joint_limits!r}"
        )
    if isinstance(sys, SampledLoop):  # a continuous arm and a sampled controller
        arm = sys.arm
        if joint_limits == "stop" and bool(np.any(np.isfinite(np.r_[arm.lower, arm.upper]))):
            raise NotImplementedError(
                f"joint stops are not implemented for the sampled loop {sys.name!r}; pass "
                "joint_limits='ignore'"
            )
        if friction == "exact" and sampled_dry(sys, params):
            raise NotImplementedError(
                f"exact stick-slip friction is not implemented for the sampled loop "
                f"{sys.name!r} (its arm {sys.arm.name!r} has dry friction); pass "
                "friction='smooth' to simulate its smooth form"
            )
        return simulate_sampled(
            sys, timepts, inputs, initial_state, params, method=method, rtol=rtol, atol=atol,
            substeps=substeps, max_steps=max_steps, codegen=codegen,
        )  # fmt: skip
    block = compile_system(sys)
    if joint_limits == "stop":
        block = stopped_block(sys, block)  # the arms' stops added to the right-hand side
    T = as_grid(timepts)
    N = T.size
    U = as_inputs(inputs, block, N)
    X0 = as_state(initial_state, block)
    p = block.param_vector(params)
    options = method_options(method, rtol=rtol, atol=atol, max_steps=max_steps, substeps=substeps)
    layout = dry_layout(sys, block, p) if friction == "exact" else None
    if layout is not None:
        if not isinstance(options, CVODES):
            raise ValueError(
                f"exact stick-slip friction integrates with error control and located "
                f"events; method={options.name!r} is not available with it (pass "
                "friction='smooth' for a fixed-step simulation of the smooth form)"
            )
        X1, Y1, _ = simulate_stickslip(block, layout, T, U, X0, p, rtol=options.rtol,
                                       atol=options.atol, max_steps=options.max_steps)  # fmt: skip
        return _response(sys, block, T, Y1, X1, U, params)
    segments = input_segments(T, U)
    stack = Stack([U], [segments], X0[None], p[None], [""])
    # a large library builds in the background: this run on the virtual machine, same results
    runner = RUNNERS.get(block, T, options, codegen, stack.constant, lazy=True)
    Y = np.empty((1, block.noutputs, N))
    X = np.empty((1, block.nstates, N))
    run_stack(runner, stack, Y, X)
    del stack, segments  # twice the inputs' size: freed before the response copies the signals
    return _response(sys, block, T, Y[0], X[0], U, params)


def _response(
    sys: Any,
    block: Any,
    T: np.ndarray,
    Y: np.ndarray,
    X: np.ndarray,
    U: np.ndarray,
    params: Mapping[str, Any] | None,
) -> ct.TimeResponseData:
    """The response labelled as ``control.input_output_response`` labels it."""
    name = getattr(sys, "name", block.name)
    return ct.TimeResponseData(
        T,
        Y,
        X,
        U,
        params=dict(params or {}),
        output_labels=list(block.outputs),
        input_labels=list(block.inputs),
        state_labels=list(block.states),
        sysname=name,
        title=f"Input/output response for {name}",
        issiso=block.ninputs == 1 and block.noutputs == 1,
    )
