"""Sampled-data controllers: a controller's law updated once per sample, its torque held.

A :class:`DiscreteController` is made from a continuous controller (any of
:func:`~controlarm.pd`, :func:`~controlarm.pid`, :func:`~controlarm.fuzzy_pd`,
:func:`~controlarm.gravity_compensation`, :func:`~controlarm.computed_torque`)
by :func:`discretize`, or by giving the factory ``dt=``. The law per sample is
written once, in CasADi, from the continuous block's own functions ``f`` (state
derivative) and ``h`` (torque)::

    m_k     = (q_ref_k, Q(q_k), qd_k)                   measured inputs (Q: encoder quantisation)
    v_k     = x_k + c dt f(x_k, m_k)                    the integrator as the torque sees it
    tau_k   = h(v_k, m_k)                               held until the next sample
    x_{k+1} = x_k + dt f(v_k, m_k)

with ``c = 0`` (forward Euler, the default of MATLAB's discrete PID block),
``c = 1/2`` (Tustin, trapezoidal) or ``c = 1`` (backward Euler) for the
integrator states ``xi[i]``; other states (the derivative filter ``xf[i]``)
always step by forward Euler (``c = 0``). For the PID with the defaults this is
exactly::

    e_k     = q_ref_k - q_k
    u_k     = kp e_k + ki z_k - kd qd_k,      tau_k = clip(u_k, -tau_max, tau_max)
    z_{k+1} = z_k + dt e_k

and with ``anti_windup="conditional"`` the increment is skipped while
``|u_k| > tau_max`` and ``e_k u_k > 0``.

A controller made by :func:`~controlarm.current_output` is sampled the same
way: its ``h`` is the motor current ``tau / (N K_t)``, so the held signal is
``current[i]`` (and with ``delay=True`` the states ``tau_prev[i]`` hold the
previous currents); its loop puts the drive on the arm's side
(:mod:`controlarm.simulation._driven`).

With ``velocity_cutoff=f_c`` (Hz) the law does not read ``qd``: it estimates
it from the quantised ``q`` by a first-order filtered backward difference, as
drives do (the ``qd[i]`` inputs are then unused)::

    v_k = a v_{k-1} + (1 - a) (Q(q_k) - Q(q_{k-1})) / dt,    a = exp(-2 pi f_c dt)

(the pole of ``1 / (1 + s / (2 pi f_c))`` mapped by ``z = exp(s dt)``, unit
gain at rest), with ``v_0 = 0`` at the first sample after a reset. The
estimator is part of the law (states ``qd_est[i]``, ``q_prev[i]``,
``est_ready``, before ``tau_prev[i]``), so :func:`~controlarm.export_c`
generates it too.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from .._typing import PerLink
from .._validation import as_per_link, did_you_mean
from ..blocks import SymbolicBlock
from ..blocks._block import function_name
from ._base import ControllerIOSystem

__all__ = ["INTEGRATORS", "DiscreteController", "check_dt", "discretize"]

INTEGRATORS = ("forward", "backward", "tustin")
"""Integrator methods of a sampled controller, as MATLAB's discrete PID block names them:
forward Euler (default), backward Euler, Tustin (trapezoidal)."""

_WEIGHT = {"forward": 0.0, "backward": 1.0, "tustin": 0.5}
SAMPLING_KEYS = ("dt", "integrator", "delay", "quantization", "velocity_cutoff")


def check_dt(dt: Any) -> float:
    """``dt`` as a positive finite float, or ``ValueError`` naming it and the value."""
    if isinstance(dt, bool):
        raise ValueError(f"dt (the sample time, s) must be a positive finite number, got {dt!r}")
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise ValueError(
            f"dt (the sample time, s) must be a positive finite number, got {dt!r}"
        ) from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"dt (the sample time, s) must be a positive finite number, got {dt!r}")
    return value


def _check_cutoff(cutoff: Any, continuous: ControllerIOSystem) -> float | None:
    """``velocity_cutoff`` as a positive finite float (or None); ``ValueError`` naming it."""
    if cutoff is None:
        return None
    msg = f"velocity_cutoff (Hz) must be a positive finite number or None, got {cutoff!r}"
    if isinstance(cutoff, bool):
        raise ValueError(msg)
    try:
        value = float(cutoff)
    except (TypeError, ValueError):
        raise ValueError(msg) from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(msg)
    need = [f"{s}[{i}]" for s in ("q", "qd") for i in range(continuous.n_links)]
    if any(s not in continuous.block.inputs for s in need):
        raise ValueError(
            f"velocity_cutoff needs a controller with inputs q[i] and qd[i]; "
            f"{continuous.name!r} has {list(continuous.block.inputs)}"
        )
    return value


def _sampled_block(
    block: SymbolicBlock,
    n: int,
    dt: float,
    integrator: str,
    delay: bool,
    quantization: np.ndarray | None,
    velocity_cutoff: float | None = None,
) -> SymbolicBlock:
    """The per-sample law as a block (``dt`` set): ``update`` is the next state, ``out``
    the held torque."""
    nx, nu = block.nstates, block.ninputs
    ne = 0 if velocity_cutoff is None else 2 * n + 1
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nx + ne + (n if delay else 0))
    u = ca.SX.sym("u", nu)
    p = ca.SX.sym("p", block.nparams)
    meas = [u[i] for i in range(nu)]
    if quantization is not None:
        for i in range(n):
            j = block.inputs.index(f"q[{i}]")
            res = float(quantization[i])
            meas[j] = res * ca.floor(u[j] / res + 0.5)
    est_next = ca.SX(0, 1)
    if velocity_cutoff is not None:
        est_next = _estimate_velocity(block, meas, x[nx : nx + ne], n, dt, velocity_cutoff)
    m = ca.vertcat(*meas) if meas else ca.SX(0, 1)
    xc = x[:nx]
    f0 = block.update(t, xc, m, p)
    weight = np.array([_WEIGHT[integrator] if s.startswith("xi[") else 0.0 for s in block.states])
    if nx and np.any(weight):
        v = xc + ca.DM(weight) * dt * f0
        f1 = block.update(t, v, m, p)
    else:
        v, f1 = xc, f0
    tau = block.out(t, v, m, p)
    x_next = ca.vertcat(xc + dt * f1 if nx else ca.SX(0, 1), est_next)
    if delay:
        y = x[nx + ne :]
        x_next = ca.vertcat(x_next, tau)
    else:
        y = tau
    names = ["t", "x", "u", "p"]
    states = list(block.states)
    if velocity_cutoff is not None:
        states += [f"qd_est[{i}]" for i in range(n)] + [f"q_prev[{i}]" for i in range(n)]
        states += ["est_ready"]
    states += [f"tau_prev[{i}]" for i in range(n)] if delay else []
    return SymbolicBlock(
        name=block.name,
        inputs=block.inputs,
        outputs=block.outputs,
        states=tuple(states),
        params=block.params,
        update=ca.Function(
            function_name(block.name, "update"), [t, x, u, p], [x_next], names, ["x_next"]
        ),
        out=ca.Function(function_name(block.name, "held"), [t, x, u, p], [y], names, ["tau"]),
        doc=f"{block.doc}, sampled every {dt} s",
        dt=dt,
    )


def _estimate_velocity(
    block: SymbolicBlock, meas: list, xe: ca.SX, n: int, dt: float, cutoff: float
) -> ca.SX:
    """Replace ``meas``'s ``qd[i]`` by the filtered backward difference of its ``q[i]``.

    ``xe`` is ``(v_{k-1}, qhat_{k-1}, ready)``; returns the next ``xe``. At the
    first sample (``ready = 0``, as after a reset) the estimate is 0 and the
    difference starts from the sample read then.
    """
    a = math.exp(-2.0 * math.pi * cutoff * dt)
    ready = xe[2 * n]
    v_next, q_next = [], []
    for i in range(n):
        jq, jd = block.inputs.index(f"q[{i}]"), block.inputs.index(f"qd[{i}]")
        qhat = meas[jq]
        diff = (qhat - xe[n + i]) / dt
        v = ca.if_else(ready > 0.5, a * xe[i] + (1.0 - a) * diff, 0.0)
        meas[jd] = v
        v_next.append(v)
        q_next.append(qhat)
    return ca.vertcat(*v_next, *q_next, ca.SX(1.0))


class DiscreteController(ct.NonlinearIOSystem):
    r"""A controller updated at sample instants ``t_k = t_0 + k dt``, its torque held.

    A discrete-time ``control.NonlinearIOSystem`` (its ``dt`` is the sample
    time) with the signals and parameter keys of the continuous controller it
    was made from (inputs ``q_ref[i]``, ``q[i]``, ``qd[i]``, outputs
    ``tau[i]``, parameters ``"pid.kp"``...). Its update function gives
    ``x_{k+1}``, its output function ``tau_k`` (see
    :mod:`controlarm.controllers._discrete` for the law). Made by
    :func:`discretize` or by a factory's ``dt=``, not by hand.

    Parameters
    ----------
    continuous : ControllerIOSystem
        The continuous-time controller whose law is sampled.
    dt : float
        Sample time, s.
    integrator : {"forward", "backward", "tustin"}
        Discretisation of the integrator states.
    delay : bool
        One sample of computation delay.
    quantization : sequence of float or None
        Encoder resolution per joint, rad.
    velocity_cutoff : float or None
        Cut-off of the filtered-difference velocity estimator, Hz (None: ``qd``
        measured); see :func:`discretize`.

    Attributes
    ----------
    continuous : ControllerIOSystem
    sampled_block : SymbolicBlock
        The law per sample (its ``dt`` set): ``update(t, x, u, p)`` is ``x_{k+1}``,
        ``out(t, x, u, p)`` is ``tau_k`` (``t`` unused).
    dt, integrator, delay, quantization, velocity_cutoff
        The sampling settings.

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.pid(**controlarm.PAPER_GAINS["pid"], dt=0.001)
    >>> ctrl.dt, ctrl.isdtime(), ctrl.state_labels
    (0.001, True, ['xi[0]', 'xi[1]', 'xi[2]'])
    """

    def __init__(
        self,
        continuous: ControllerIOSystem,
        dt: float,
        *,
        integrator: str = "forward",
        delay: bool = False,
        quantization: PerLink | None = None,
        velocity_cutoff: float | None = None,
    ):
        if not isinstance(continuous, ControllerIOSystem):
            raise TypeError(
                "a sampled controller is made from a controlarm controller (pd, pid, fuzzy_pd, "
                f"gravity_compensation, computed_torque), got {type(continuous).__name__}"
            )
        dt = check_dt(dt)
        if integrator not in INTEGRATORS:
            raise ValueError(
                f"integrator must be one of {INTEGRATORS}, got {integrator!r}"
                f"{did_you_mean(str(integrator), INTEGRATORS)}"
            )
        if not isinstance(delay, bool | np.bool_):
            raise ValueError(f"delay must be True or False (one sample), got {delay!r}")
        n = continuous.n_links
        quant = None
        if quantization is not None:
            quant = as_per_link("quantization", quantization, n, minimum=0, strict=True)
            if not np.all(np.isfinite(quant)):
                raise ValueError(f"quantization must be finite, got {quant.tolist()}")
        cutoff = _check_cutoff(velocity_cutoff, continuous)
        self.continuous = continuous
        self.n_links = n
        self.integrator = integrator
        self.delay = bool(delay)
        self.quantization = None if quant is None else tuple(float(v) for v in quant)
        self.velocity_cutoff = cutoff
        self.sampled_block = _sampled_block(
            continuous.block, n, dt, integrator, self.delay, quant, cutoff
        )
        blk = self.sampled_block
        self._pvec = blk.param_vector()
        kw: dict[str, Any] = {
            "inputs": list(blk.inputs),
            "outputs": list(blk.outputs),
            "name": blk.name,
            "params": blk.default_params(),
            "dt": dt,
        }
        if blk.nstates:
            kw["states"] = list(blk.states)
        super().__init__(self._updfcn if blk.nstates else None, self._outfcn, **kw)

    def _updfcn(self, t, x, u, params):
        p = self.sampled_block.param_vector(params, strict=False)
        return np.asarray(self.sampled_block.update(t, x, u, p), dtype=float).ravel()

    def _outfcn(self, t, x, u, params):
        p = self.sampled_block.param_vector(params, strict=False)
        return np.asarray(self.sampled_block.out(t, x, u, p), dtype=float).ravel()

    # -- the continuous controller's view ------------------------------------
    @property
    def options(self) -> dict[str, Any]:
        """The continuous controller's options and the sampling settings."""
        return dict(self.continuous.options) | self.sampling

    @property
    def sampling(self) -> dict[str, Any]:
        """``dt``, ``integrator``, ``delay``, ``quantization``, ``velocity_cutoff``:
        how the law is sampled."""
        return {
            "dt": self.dt,
            "integrator": self.integrator,
            "delay": self.delay,
            "quantization": self.quantization,
            "velocity_cutoff": self.velocity_cutoff,
        }

    @property
    def tunable(self) -> tuple[str, ...]:
        """As :attr:`ControllerIOSystem.tunable` of the continuous controller."""
        return self.continuous.tunable

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """As :attr:`ControllerIOSystem.gains` of the continuous controller."""
        return self.continuous.gains

    def with_options(self, **changes: Any) -> DiscreteController:
        """The same controller rebuilt with factory or sampling arguments changed."""
        sampling = self.sampling | {k: changes.pop(k) for k in SAMPLING_KEYS if k in changes}
        cont = self.continuous.with_options(**changes) if changes else self.continuous
        dt = sampling.pop("dt")
        return discretize(cont, dt, **sampling)

    @functools.cached_property
    def step_function(self) -> ca.Function:
        """``step(x, u, p) -> (x_next, tau)``: one sample of the law (CasADi)."""
        blk = self.sampled_block
        x = ca.SX.sym("x", blk.nstates)
        u = ca.SX.sym("u", blk.ninputs)
        p = ca.SX.sym("p", blk.nparams)
        return ca.Function(
            function_name(blk.name, "step"),
            [x, u, p],
            [blk.update(0, x, u, p), blk.out(0, x, u, p)],
            ["x", "u", "p"],
            ["x_next", "tau"],
        )

    def param_vector(self, params: Mapping[str, Any] | None = None) -> np.ndarray:
        """The parameter vector from the defaults and ``params`` (keys ``"pid.kp"``...)."""
        return self.sampled_block.param_vector(params)


def discretize(
    controller: ControllerIOSystem,
    dt: float,
    *,
    integrator: str = "forward",
    delay: bool = False,
    quantization: PerLink | None = None,
    velocity_cutoff: float | None = None,
) -> DiscreteController:
    r"""A controller sampled every ``dt``: its law updated at the instants, its torque held.

    The options, as for MATLAB's discrete PID block:

    * ``integrator``: how the integrator states ``xi[i]`` step. ``"forward"``
      (default, forward Euler): the torque at sample k uses ``z_k``, and
      ``z_{k+1} = z_k + dt e_k``. ``"backward"`` (backward Euler): the torque
      uses ``z_k + dt e_k``, the integral including the current error.
      ``"tustin"`` (trapezoidal): the torque uses ``z_k + dt e_k / 2``, so that
      the integral grows by ``dt (e_{k-1} + e_k) / 2``. The derivative filter
      (``derivative="error"``) steps by forward Euler in every method; with
      anti-windup, the hold (or back-calculation) uses the torque applied.
    * ``delay=True``: one sample of computation delay, as on a target that
      writes the torque computed from sample k at sample k + 1. The torque
      applied at sample k is the law's output at k - 1 (zero at the first
      sample); the previous torques are states ``tau_prev[i]``.
    * ``quantization``: encoder resolution per joint, rad (``2 pi / counts``):
      the law sees ``res round(q / res)`` instead of ``q``; ``qd`` is used as
      measured, or with ``velocity_cutoff`` estimated from the quantised ``q``
      by a filtered difference (see the module docstring).

    Parameters
    ----------
    controller : ControllerIOSystem
        A continuous controller from :func:`~controlarm.pd`,
        :func:`~controlarm.pid`, :func:`~controlarm.fuzzy_pd`,
        :func:`~controlarm.gravity_compensation` or
        :func:`~controlarm.computed_torque`.
    dt : float
        Sample time, s (positive, finite).
    integrator : {"forward", "backward", "tustin"}
        Discretisation of the integrator.
    delay : bool
        One sample of computation delay.
    quantization : float or sequence, optional
        Encoder resolution per joint, rad.
    velocity_cutoff : float, optional
        Cut-off of the velocity estimator, Hz; None (default): ``qd`` measured.

    Returns
    -------
    DiscreteController
        A discrete-time ``control.NonlinearIOSystem`` with the same signals and
        parameter keys, ``dt`` the sample time.

    Raises
    ------
    ValueError
        For a non-positive or non-finite ``dt`` or ``velocity_cutoff``, an
        unknown ``integrator``, a non-positive resolution.

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.discretize(controlarm.pd(50.0, 10.0, n=3), 0.002)
    >>> ctrl.dt, sorted(ctrl.params)
    (0.002, ['pd.kd', 'pd.kp', 'pd.setpoint_weight'])
    """
    if isinstance(controller, DiscreteController):
        raise TypeError(
            f"controller {controller.name!r} is already sampled (dt = {controller.dt}); "
            "use its with_options(dt=...) to change the sample time"
        )
    return DiscreteController(
        controller,
        dt,
        integrator=integrator,
        delay=delay,
        quantization=quantization,
        velocity_cutoff=velocity_cutoff,
    )
