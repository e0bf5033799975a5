"""Model-based controllers: gravity compensation and computed torque."""

from __future__ import annotations

from typing import Any

import casadi as ca

from .._typing import ArmLike, PerLink
from .._validation import as_per_link
from ._base import ControllerIOSystem, ControllerSignals, make_controller
from ._discrete import DiscreteController, discretize
from ._model_terms import controller_model, gravity_terms

__all__ = ["computed_torque", "gravity_compensation"]


def gravity_compensation(
    arm: ArmLike,
    controller: ControllerIOSystem | DiscreteController | None = None,
    *,
    name: str | None = None,
    tau_max: PerLink | None = None,
    dt: float | None = None,
) -> ControllerIOSystem | DiscreteController:
    r"""Gravity feed-forward ``g(q)``, alone or added to a PD or PID controller.

    With a ``controller`` (from :func:`pd` or :func:`pid`) the result is that
    controller with ``g(q)`` added before its torque limit and anti-windup::

        tau = clip(u_pid + g(q), -tau_max, tau_max)

    Without one it is the feed-forward alone, ``tau = g(q)`` (optionally
    limited), with the same signals as every controller.

    Parameters
    ----------
    arm : PlanarArm or ArmParams
        Model of the gravity torques; its values become the controller's
        parameters ``"<name>.model_m"``, ``"<name>.model_L"``, ...
    controller : ControllerIOSystem or DiscreteController, optional
        A :func:`pd` or :func:`pid` controller; a sampled one stays sampled
        (same sample time and options).
    name : str, optional
        Block name (default: the controller's name, or ``"gravity"``).
    tau_max : float or sequence, optional
        Torque limit of the feed-forward alone (a controller keeps its own).
    dt : float, optional
        Sample time, s: the result sampled (see :func:`~controlarm.discretize`).

    Returns
    -------
    ControllerIOSystem
        Inputs ``q_ref[i]``, ``q[i]``, ``qd[i]``; outputs ``tau[i]``.

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.planar_arm()
    >>> ctrl = controlarm.gravity_compensation(arm, controlarm.pd(50, 10, n=3))
    >>> ctrl.options["gravity_compensation"]
    True
    """
    if isinstance(controller, DiscreteController):
        if dt is not None and dt != controller.dt:
            raise ValueError(
                f"controller {controller.name!r} is sampled at dt = {controller.dt}; "
                f"dt = {dt} disagrees (change it with controller.with_options(dt=...))"
            )
        sampling = controller.sampling
        cont = gravity_compensation(arm, controller.continuous, name=name, tau_max=tau_max)
        return discretize(cont, **sampling)
    if dt is not None:
        return discretize(gravity_compensation(arm, controller, name=name, tau_max=tau_max), dt)
    if controller is not None:
        # pd and pid add the feed-forward themselves (their arm=); a fuzzy_pd's arm= only
        # sets its default output gain, so it must not be rebuilt with one here
        if not isinstance(controller, ControllerIOSystem):
            raise TypeError(
                "controller must come from controlarm.pd or controlarm.pid, got "
                f"{type(controller).__name__}"
            )
        if "gravity_compensation" not in controller.options or "fuzzy" in controller.options:
            raise TypeError(
                f"controller must come from controlarm.pd or controlarm.pid; {controller.name!r} "
                f"(options {dict(controller.options)}) cannot take a gravity feed-forward"
            )
        if tau_max is not None:
            raise ValueError("give the torque limit to the controller, not to the feed-forward")
        changes: dict[str, Any] = {"arm": arm}
        if name is not None:
            changes["name"] = name
        return controller.with_options(**changes)
    return _gravity_only(arm, name or "gravity", tau_max, 0.0)


def _gravity_only(
    arm: ArmLike, name: str, tau_max: PerLink | None, smooth: float
) -> ControllerIOSystem:
    model, *_ = controller_model(arm)
    sig = ControllerSignals.create(model.n)
    g, params, defaults = gravity_terms(arm, sig.q)
    block, _ = make_controller(
        name,
        sig,
        params=params,
        defaults=defaults,
        docs={k: f"gravity model: {k[len('model_') :]}" for k in params},
        u=g,
        tau_max=tau_max,
        smooth=smooth,
        doc="gravity feed-forward",
    )
    args = {"arm": arm, "name": name, "tau_max": tau_max, "smooth": smooth}
    return ControllerIOSystem(
        block,
        model.n,
        {"gravity_only": True},
        lambda **ch: _gravity_only(**(args | ch)),
    )


def computed_torque(
    arm: ArmLike,
    kp: PerLink,
    kd: PerLink,
    *,
    name: str = "computed_torque",
    tau_max: PerLink | None = None,
    smooth: float = 0.0,
    dt: float | None = None,
) -> ControllerIOSystem | DiscreteController:
    r"""Computed-torque (inverse dynamics) control with the controller's own arm model.

    ::

        tau = M(q) (qdd_ref + kp e + kd de) + C(q, qd) qd + g(q),
        e = q_ref - q,  de = qd_ref - qd

    With an exact model each joint error obeys ``e'' + kd e' + kp e = 0``.
    The reference velocity and acceleration are inputs ``qd_ref[i]`` and
    ``qdd_ref[i]`` (zero for a set-point: :func:`closed_loop` feeds them from a
    :class:`~controlarm.Reference`).

    Parameters
    ----------
    arm : PlanarArm or ArmParams
        The model used by the controller (parameters ``"<name>.model_*"``).
    kp, kd : float or sequence of float
        Outer-loop gains per link, 1/s^2 and 1/s.
    name : str
        Block name (parameters ``"<name>.kp"``, ``"<name>.kd"``, ...).
    tau_max : float or sequence, optional
        Torque limit per joint, N m.
    smooth : float
        Smoothing width of the limit (optimisers only).
    dt : float, optional
        Sample time, s: the law evaluated every ``dt``, the torque held (see
        :func:`~controlarm.discretize`).

    Returns
    -------
    ControllerIOSystem
        Inputs ``q_ref[i]``, ``qd_ref[i]``, ``qdd_ref[i]``, ``q[i]``, ``qd[i]``;
        outputs ``tau[i]``.

    Examples
    --------
    >>> import controlarm
    >>> ctrl = controlarm.computed_torque(controlarm.planar_arm(), kp=100, kd=20)
    >>> ctrl.input_labels[3:6], ctrl.block.param_key("kp")
    (['qd_ref[0]', 'qd_ref[1]', 'qd_ref[2]'], 'computed_torque.kp')
    """
    model, mparams, mdefaults, theta = controller_model(arm)
    n = model.n
    sig = ControllerSignals.create(n, extra=("qd_ref", "qdd_ref"))
    params = {"kp": ca.SX.sym("kp", n), "kd": ca.SX.sym("kd", n)} | mparams
    defaults = {
        "kp": as_per_link("kp", kp, n, minimum=0),
        "kd": as_per_link("kd", kd, n, minimum=0),
    } | mdefaults
    e = sig.q_ref - sig.q
    de = sig.extra["qd_ref"] - sig.qd
    v = sig.extra["qdd_ref"] + params["kp"] * e + params["kd"] * de
    M = model.mass_matrix(sig.q, theta)
    u = M @ v + model.coriolis_vector(sig.q, sig.qd, theta) + model.gravity(sig.q, theta)
    u = u + params["model_b"] * sig.qd
    docs = {"kp": "outer-loop stiffness, 1/s^2", "kd": "outer-loop damping, 1/s"}
    docs |= {k: f"controller model: {k[len('model_') :]}" for k in mparams}
    block, _ = make_controller(
        name,
        sig,
        params=params,
        defaults=defaults,
        docs=docs,
        u=u,
        tau_max=tau_max,
        smooth=smooth,
        doc="computed-torque controller",
    )
    args = {"arm": arm, "kp": kp, "kd": kd, "name": name, "tau_max": tau_max, "smooth": smooth}
    ctrl = ControllerIOSystem(
        block,
        n,
        {"computed_torque": True, "saturation": tau_max is not None},
        lambda **ch: computed_torque(**(args | ch)),
        tunable=("kp", "kd"),
    )
    return ctrl if dt is None else discretize(ctrl, dt)
