"""Decentralised PD and PID control, one loop per link (the paper's eqs. 18-19)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._typing import ArmLike, PerLink
from .._validation import as_per_link, did_you_mean
from ..blocks._ops import smooth_abs, step_gate
from ._base import ControllerIOSystem, ControllerSignals, link_count, make_controller
from ._discrete import DiscreteController, discretize
from ._model_terms import gravity_terms

__all__ = ["pd", "pid"]

_DERIVATIVE = ("measurement", "error")
_ANTI_WINDUP = ("none", "conditional", "back-calculation")


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(
            f"{name} must be one of {choices}, got {value!r}{did_you_mean(str(value), choices)}"
        )
    return value


def _check_options(
    kind: str,
    *,
    name: str,
    derivative: str,
    tau_max: PerLink | None,
    anti_windup: str,
    kb: PerLink | None,
) -> tuple[str, str]:
    """The checked ``derivative`` and ``anti_windup``; the options that do not go together
    refused."""
    derivative = _choice("derivative", derivative, _DERIVATIVE)
    anti_windup = _choice("anti_windup", anti_windup, _ANTI_WINDUP)
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if anti_windup != "none" and kind != "pid":
        raise ValueError("anti_windup applies to pid only: pd has no integrator")
    if anti_windup != "none" and tau_max is None:
        raise ValueError(f"anti_windup={anti_windup!r} needs a torque limit: give tau_max")
    if kb is not None and anti_windup != "back-calculation":
        raise ValueError(
            "kb is the back-calculation gain: use it with anti_windup='back-calculation'"
        )
    return derivative, anti_windup


@dataclass(frozen=True)
class _Parameters:
    """The block's parameters in declaration order: symbols, default values, documentation."""

    sym: dict[str, ca.SX]
    default: dict[str, Any]
    doc: dict[str, str]


def _gains(
    n: int, kp: PerLink, ki: PerLink | None, kd: PerLink, setpoint_weight: PerLink, has_i: bool
) -> _Parameters:
    """The gains (``kp``, ``kd``, and ``ki`` with an integrator) and the setpoint weight."""
    gains: dict[str, PerLink] = {"kp": kp, "kd": kd}
    if has_i:
        if ki is None:
            raise ValueError(f"ki must be a number or a sequence of numbers, got {ki!r}")
        gains["ki"] = ki
    params = {k: ca.SX.sym(k, n) for k in gains}
    defaults = {k: as_per_link(k, v, n, minimum=0) for k, v in gains.items()}
    docs = {
        "kp": "proportional gain per link, N m/rad",
        "ki": "integral gain per link, N m/(rad s)",
        "kd": "derivative gain per link, N m s/rad",
    }
    params["setpoint_weight"] = ca.SX.sym("setpoint_weight", n)
    defaults["setpoint_weight"] = as_per_link("setpoint_weight", setpoint_weight, n)
    docs["setpoint_weight"] = "weight of the reference in the proportional term (1: on error)"
    return _Parameters(params, defaults, docs)


@dataclass(frozen=True)
class _Law:
    """The law before the limit and its states: ``u``, the error, the state symbols."""

    u: ca.SX
    e: ca.SX
    xs: list[ca.SX]  # xi (with an integrator), then xf (derivative on the error)
    labels: list[str]
    xf: ca.SX | None


def _law(
    sig: ControllerSignals,
    p: _Parameters,
    *,
    n: int,
    derivative: str,
    filter_time: PerLink,
    has_i: bool,
) -> _Law:
    """The PID law without feed-forward, declaring the filter time when the derivative
    is filtered."""
    params = p.sym
    e = sig.q_ref - sig.q
    u = params["kp"] * (params["setpoint_weight"] * sig.q_ref - sig.q)
    xs, labels = [], []
    if derivative == "measurement":
        u = u - params["kd"] * sig.qd
        xf = None
    else:
        params["filter_time"] = ca.SX.sym("filter_time", n)
        p.default["filter_time"] = as_per_link(
            "filter_time", filter_time, n, minimum=0, strict=True
        )
        p.doc["filter_time"] = "time constant of the derivative filter, s"
        xf = ca.SX.sym("xf", n)
        xs.append(xf)
        labels += [f"xf[{i}]" for i in range(n)]
        u = u + params["kd"] * (e - xf) / params["filter_time"]
    if has_i:
        xi = ca.SX.sym("xi", n)
        xs.insert(0, xi)
        labels = [f"xi[{i}]" for i in range(n)] + labels
        u = u + params["ki"] * xi
    return _Law(u, e, xs, labels, xf)


def _back_calculation_gain(p: _Parameters, kb: PerLink | None, n: int) -> PerLink:
    """Declare ``kb``; by default from the tracking time ``T_t = sqrt(T_i T_d)``
    (Astrom and Hagglund). Returns its value."""
    p.sym["kb"] = ca.SX.sym("kb", n)
    if kb is None:
        ki_kd = p.default["ki"] * p.default["kd"]
        kb = np.where(
            ki_kd > 0,
            1.0 / np.sqrt(np.where(ki_kd > 0, ki_kd, 1.0)),
            1.0 / p.default["kp"].clip(min=1e-9),
        )
    p.default["kb"] = as_per_link("kb", kb, n, minimum=0)
    p.doc["kb"] = "back-calculation gain, rad/(N m)"
    return kb


def _state_law(
    law: _Law, *, has_i: bool, anti_windup: str, smooth: float
) -> Callable[[ca.SX, ca.SX, Mapping[str, ca.SX]], ca.SX]:
    """``xdot(u_unsat, tau, params)``: the integrator (with its anti-windup) and the filter."""
    e, xf = law.e, law.xf

    def xdot(u_unsat: ca.SX, tau: ca.SX, params: Mapping[str, ca.SX]) -> ca.SX:
        parts = []
        if has_i:
            if anti_windup == "none":
                parts.append(e)
            elif anti_windup == "conditional":
                # hold the integrator while saturated and the error pushes further out
                excess = smooth_abs(u_unsat, smooth) - params["tau_max"]
                hold = step_gate(excess, smooth) * step_gate(e * u_unsat, smooth * 1e-2)
                parts.append(e * (1 - hold))
            else:
                parts.append(e + params["kb"] * (tau - u_unsat))
        if xf is not None:
            parts.append((e - xf) / params["filter_time"])
        return ca.vertcat(*parts)

    return xdot


def _build(
    kind: str,
    kp: PerLink,
    ki: PerLink | None,
    kd: PerLink,
    *,
    n: int | None,
    name: str,
    derivative: str,
    filter_time: PerLink,
    tau_max: PerLink | None,
    anti_windup: str,
    kb: PerLink | None,
    setpoint_weight: PerLink,
    arm: ArmLike | None,
    smooth: float,
) -> ControllerIOSystem:
    n = link_count(n, kp=kp, ki=ki, kd=kd)
    derivative, anti_windup = _check_options(
        kind, name=name, derivative=derivative, tau_max=tau_max, anti_windup=anti_windup, kb=kb
    )
    has_i = kind == "pid"
    sig = ControllerSignals.create(n)
    p = _gains(n, kp, ki, kd, setpoint_weight, has_i)
    law = _law(sig, p, n=n, derivative=derivative, filter_time=filter_time, has_i=has_i)
    u = law.u
    if arm is not None:
        g, theta, theta_defaults = gravity_terms(arm, sig.q)
        u = u + g
        p.sym.update(theta)
        p.default.update(theta_defaults)
        p.doc.update({k: f"gravity-compensation model: {k[len('model_') :]}" for k in theta})
    if anti_windup == "back-calculation":
        kb = _back_calculation_gain(p, kb, n)

    block, _ = make_controller(
        name,
        sig,
        params=p.sym,
        defaults=p.default,
        docs=p.doc,
        u=u,
        states=law.labels,
        x=ca.vertcat(*law.xs) if law.xs else None,
        xdot=_state_law(law, has_i=has_i, anti_windup=anti_windup, smooth=smooth),
        tau_max=tau_max,
        smooth=smooth,
        bounds={"filter_time": (0.0, True), "kb": (0.0, False)},
        doc=f"{kind.upper()} controller, {n} links",
    )
    options = {
        "derivative": derivative,
        "anti_windup": anti_windup,
        "saturation": tau_max is not None,
        "gravity_compensation": arm is not None,
    }
    args = {
        "kp": kp,
        "ki": ki,
        "kd": kd,
        "n": n,
        "name": name,
        "derivative": derivative,
        "filter_time": filter_time,
        "tau_max": tau_max,
        "anti_windup": anti_windup,
        "kb": kb,  # the default computed above, when it was not given
        "setpoint_weight": setpoint_weight,
        "arm": arm,
        "smooth": smooth,
    }

    def with_options(**changes: Any) -> ControllerIOSystem:
        return _build(kind, **(args | changes))

    return ControllerIOSystem(
        block, n, options, with_options, tunable=("kp", "ki", "kd") if has_i else ("kp", "kd")
    )


def pid(
    kp: PerLink,
    ki: PerLink,
    kd: PerLink,
    *,
    n: int | None = None,
    name: str = "pid",
    derivative: str = "measurement",
    filter_time: PerLink = 0.01,
    tau_max: PerLink | None = None,
    anti_windup: str = "none",
    kb: PerLink | None = None,
    setpoint_weight: PerLink = 1.0,
    arm: ArmLike | None = None,
    smooth: float = 0.0,
    dt: float | None = None,
) -> ControllerIOSystem | DiscreteController:
    r"""Decentralised PID controller, one loop per link (the paper's eq. 19).

    With the defaults the law is exactly the textbook PID with the derivative
    taken on the measurement (no derivative kick on a step), no filter and no
    limit::

        e_i     = q_ref_i - q_i
        tau_i   = kp_i e_i + ki_i xi_i - kd_i qd_i,      d xi_i / dt = e_i

    Options:

    * ``derivative="error"``: ``kd_i s / (T_f s + 1)`` applied to ``e_i``
      (``filter_time`` ``T_f``, state ``xf[i]``) instead of ``-kd_i qd_i``;
    * ``setpoint_weight`` ``b_i``: proportional term ``kp_i (b_i q_ref_i - q_i)``;
    * ``tau_max``: the output is saturated, ``tau = clip(u, -tau_max, tau_max)``;
    * ``anti_windup`` (needs ``tau_max``): ``"conditional"`` holds the
      integrator while the torque is saturated and the error pushes it further
      out (``|u| > tau_max`` and ``e u > 0``); ``"back-calculation"`` integrates
      ``e + kb (tau - u)``, by default with the tracking time
      ``T_t = sqrt(T_i T_d)``, i.e. ``kb = 1 / sqrt(ki kd)`` (``1 / kp`` when
      ``ki kd = 0``);
    * ``arm``: an arm (or :class:`~controlarm.ArmParams`) whose ``g(q)`` is
      added as feed-forward before the limit (see
      :func:`~controlarm.gravity_compensation`).

    Parameters
    ----------
    kp, ki, kd : float or sequence of float
        Gains, one value per link (a scalar needs ``n``); N m/rad,
        N m/(rad s), N m s/rad.
    n : int, optional
        Number of links, when every gain is a scalar.
    name : str
        Block name; its parameters are ``"<name>.kp"``, ``"<name>.ki"``,
        ``"<name>.kd"``, ``"<name>.setpoint_weight"`` and, as the options
        require, ``"<name>.tau_max"``, ``"<name>.filter_time"``,
        ``"<name>.kb"``, ``"<name>.model_*"``.
    derivative : {"measurement", "error"}
    filter_time : float or sequence, s
        Derivative filter time constant (``derivative="error"`` only).
    tau_max : float or sequence, N m, optional
        Torque limit per joint.
    anti_windup : {"none", "conditional", "back-calculation"}
    kb : float or sequence, optional
        Back-calculation gain.
    setpoint_weight : float or sequence
    arm : PlanarArm or ArmParams, optional
        An arm (or ArmParams) whose ``g(q)`` is added as feed-forward; its
        values become the parameters ``"<name>.model_*"``.
    smooth : float
        Width of smooth approximations of the limit and the anti-windup
        switch, for optimisers only; 0 (default) is the exact law.
    dt : float, optional
        Sample time, s: the law updated every ``dt`` with the torque held
        (forward-Euler integrator, as MATLAB's discrete PID block:
        ``z_{k+1} = z_k + dt e_k``); a :class:`~controlarm.DiscreteController`.
        Other sampling options: :func:`~controlarm.discretize`.

    Returns
    -------
    ControllerIOSystem
        Inputs ``q_ref[i]``, ``q[i]``, ``qd[i]``; outputs ``tau[i]``; states
        ``xi[i]`` (and ``xf[i]``).

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.pid(**controlarm.PAPER_GAINS["pid"])
    >>> ctrl.input_labels[:3], ctrl.output_labels
    (['q_ref[0]', 'q_ref[1]', 'q_ref[2]'], ['tau[0]', 'tau[1]', 'tau[2]'])
    >>> sorted(ctrl.params)
    ['pid.kd', 'pid.ki', 'pid.kp', 'pid.setpoint_weight']
    """
    ctrl = _build(
        "pid",
        kp,
        ki,
        kd,
        n=n,
        name=name,
        derivative=derivative,
        filter_time=filter_time,
        tau_max=tau_max,
        anti_windup=anti_windup,
        kb=kb,
        setpoint_weight=setpoint_weight,
        arm=arm,
        smooth=smooth,
    )
    return ctrl if dt is None else discretize(ctrl, dt)


def pd(
    kp: PerLink,
    kd: PerLink,
    *,
    n: int | None = None,
    name: str = "pd",
    derivative: str = "measurement",
    filter_time: PerLink = 0.01,
    tau_max: PerLink | None = None,
    setpoint_weight: PerLink = 1.0,
    arm: ArmLike | None = None,
    smooth: float = 0.0,
    dt: float | None = None,
) -> ControllerIOSystem | DiscreteController:
    r"""Decentralised PD controller, one loop per link (the paper's eq. 18).

    With the defaults::

        tau_i = kp_i (q_ref_i - q_i) - kd_i qd_i

    the derivative taken on the measurement. The options are those of
    :func:`pid` without the integrator: ``derivative="error"`` with a
    first-order filter, ``setpoint_weight``, ``tau_max``, ``arm``.

    Parameters
    ----------
    kp, kd : float or sequence of float
        Gains per link, N m/rad and N m s/rad.
    n, name, derivative, filter_time, tau_max, setpoint_weight, arm, smooth, dt
        As for :func:`pid`.

    Returns
    -------
    ControllerIOSystem
        Inputs ``q_ref[i]``, ``q[i]``, ``qd[i]``; outputs ``tau[i]``.

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.pd(**controlarm.PAPER_GAINS["pd"])
    >>> ctrl.nstates, ctrl.noutputs
    (0, 3)
    """
    ctrl = _build(
        "pd",
        kp,
        None,
        kd,
        n=n,
        name=name,
        derivative=derivative,
        filter_time=filter_time,
        tau_max=tau_max,
        anti_windup="none",
        kb=None,
        setpoint_weight=setpoint_weight,
        arm=arm,
        smooth=smooth,
    )
    return ctrl if dt is None else discretize(ctrl, dt)
