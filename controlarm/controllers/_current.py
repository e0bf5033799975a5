r"""Controllers that command motor current, and the motor drive that turns current into torque.

A joint controller (:func:`~controlarm.pd`, :func:`~controlarm.pid`,
:func:`~controlarm.fuzzy_pd`, :func:`~controlarm.computed_torque`, ...)
writes its law as a joint torque ``tau[i]``. A real drive takes a current:
joint ``k``'s motor of torque constant ``K_t,k`` (N m/A) behind a gear of
ratio ``N_k`` gives the joint ``N_k K_t,k i_k``. Two blocks, both written
once in CasADi:

* :func:`current_output` wraps a controller: the same states, inputs,
  parameters and law, with the outputs ``current[k]`` (A)

  .. math::

      i_k = \frac{\tau_k}{N_k K_{t,k}}

  (``tau_k`` the controller's torque, after its own ``tau_max``), and two
  parameters more, ``gear_ratio`` and ``torque_constant`` (defaults the
  arm's);
* :func:`motor_drive` is the motors: inputs ``current[k]`` and ``qd[k]``,
  outputs ``tau[k]``, the joint torque

  .. math::

      \tau_k = \mathrm{clip}(N_k K_{t,k} i_k,\; N_k lo(N_k \dot q_k),\; N_k hi(N_k \dot q_k))

  with the motor's torque-speed line of :mod:`controlarm.arm._motor`
  (:func:`~controlarm.arm._motor.motor_torque`, the arm's own law), so that
  its output is what the joints receive (``arm.applied_torque``); an arm
  without a motor limit has none, and the drive is the gain ``N_k K_t,k``.

``control.interconnect`` wires controller -> drive -> arm by signal name,
as Simulink blocks (:func:`current_loop` does it as :func:`~controlarm.closed_loop`
does for a torque controller): ``current[k]`` from the controller to the drive,
``tau[k]`` from the drive to the arm, ``q[k]``, ``qd[k]`` back. The arm
applies its torque-speed limit to ``tau[k]`` again, which changes nothing
(a clipped torque is inside the limit). With an ideal motor (no limit) the
current loop is the torque loop: ``N K_t (tau / (N K_t)) = tau`` to
rounding.

The drive's and the wrapped controller's ``gear_ratio`` and
``torque_constant`` are parameters of each block (``"drive.gear_ratio"``,
``"pd.gear_ratio"``), copied from the arm when the blocks are made: a
simulation that overrides the arm's ``"arm.gear_ratio"`` changes neither.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import casadi as ca
import control as ct
import numpy as np

from ..arm._motor import LIMIT_KEYS, MOTOR_DOCS, motor_torque
from ..blocks import CasadiIOSystem, SymbolicBlock
from ._base import ControllerIOSystem
from ._discrete import DiscreteController, discretize

if TYPE_CHECKING:
    from ..arm import RigidArm

__all__ = [
    "current_loop",
    "current_output",
    "drive_side",
    "motor_constants",
    "motor_drive",
    "sampled_drive",
]

_DOCS = {
    "gear_ratio": MOTOR_DOCS["gear_ratio"],
    "torque_constant": "motor torque constant K_t per joint, N m/A",
    **{key: MOTOR_DOCS[key] for key in LIMIT_KEYS},
}
_BOUNDS: dict[str, tuple[float, bool]] = dict.fromkeys(_DOCS, (0.0, True))


def motor_constants(arm: Any) -> dict[str, np.ndarray]:
    """An arm's ``gear_ratio`` and ``torque_constant`` per joint, checked.

    The gear ratio is the arm's block value where it has one (an arm with
    rotor inertia or a motor limit), else its ``gear_ratio`` attribute.

    Raises
    ------
    TypeError
        For an arm without motor constants (not a :class:`~controlarm.RigidArm`).
    ValueError
        When a joint's torque constant is not known (NaN), naming the joint.
    """
    if not (hasattr(arm, "torque_constant") and hasattr(arm, "theta_values")):
        raise TypeError(
            "arm must be a controlarm arm (planar_arm, urdf_arm, mjcf_arm) with motor "
            f"constants, got {type(arm).__name__}"
        )
    kt = np.array(arm.torque_constant, dtype=float)
    unknown = np.isnan(kt)
    if np.any(unknown):
        i = int(np.argmax(unknown))
        raise ValueError(
            f"the torque_constant of joint {i + 1} of arm {arm.name!r} is not known "
            f"(got {kt.tolist()}); give torque_constant= to the arm (ArmParams, urdf_arm)"
        )
    gear = np.array(arm.theta_values().get("gear_ratio", arm.gear_ratio), dtype=float)
    return {"gear_ratio": gear, "torque_constant": kt}


def current_output(
    controller: ControllerIOSystem | DiscreteController,
    arm: RigidArm,
    *,
    name: str | None = None,
) -> ControllerIOSystem | DiscreteController:
    r"""A controller whose outputs are motor currents ``current[k] = tau_k / (N_k K_t,k)``, A.

    The controller's states, inputs, parameters and law are kept (its keys
    too: ``"pd.kp"``); its torque ``tau_k`` (after its ``tau_max``) is
    divided by the gear ratio and the torque constant, two more parameters
    ``"<name>.gear_ratio"`` and ``"<name>.torque_constant"`` whose defaults
    are the arm's. Wire it to :func:`motor_drive` and the arm (see the
    module docstring).

    A sampled controller (``dt=``, :func:`~controlarm.discretize`) gives the
    same controller sampled with the same settings: ``current_output(pid(...,
    dt=dt), arm)`` is ``discretize(current_output(pid(...), arm), dt)``, whose
    law computes the current at each sample and holds it; its loop
    (:func:`current_loop` or :func:`~controlarm.closed_loop`) puts the drive
    on the arm's side, where the torque follows the speed between samples.

    Parameters
    ----------
    controller : ControllerIOSystem or DiscreteController
        A controller with outputs ``tau[k]`` (:func:`~controlarm.pd`,
        :func:`~controlarm.pid`, :func:`~controlarm.fuzzy_pd`,
        :func:`~controlarm.gravity_compensation`,
        :func:`~controlarm.computed_torque`, ...), continuous or sampled.
    arm : RigidArm
        The arm the currents drive: its ``gear_ratio`` and
        ``torque_constant`` (which must be known) per joint.
    name : str, optional
        Block name (default the controller's).

    Returns
    -------
    ControllerIOSystem or DiscreteController
        Inputs the controller's (``q_ref[k]``, ``q[k]``, ``qd[k]``, ...);
        outputs ``current[k]``; the controller's gains as ``tunable``;
        ``options["output"] == "current"``. Sampled if ``controller`` is.

    Raises
    ------
    TypeError
        For a controller that is not a controlarm controller.
    ValueError
        For a controller whose outputs are not ``tau[k]`` of the arm's joints,
        or an arm whose torque constant is not known.

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.planar_arm(controlarm.ArmParams(
    ...     masses=[1], lengths=[0.5], inertias=[0.05], gear_ratio=50, torque_constant=0.1))
    >>> ctrl = controlarm.current_output(controlarm.pd(20.0, 5.0, n=1), arm)
    >>> ctrl.output_labels, ctrl.params["pd.gear_ratio"], ctrl.tunable
    (['current[0]'], array([50.]), ('kp', 'kd'))
    """
    if isinstance(controller, DiscreteController):
        sampling = dict(controller.sampling)
        dt = sampling.pop("dt")
        return discretize(current_output(controller.continuous, arm, name=name), dt, **sampling)
    if not isinstance(controller, ControllerIOSystem):
        raise TypeError(
            "controller must be a controlarm controller (pd, pid, fuzzy_pd, ...), got "
            f"{type(controller).__name__}"
        )
    constants = motor_constants(arm)
    n = arm.n_links
    taus = tuple(f"tau[{k}]" for k in range(n))
    if tuple(controller.output_labels) != taus:
        raise ValueError(
            f"controller {controller.name!r} must output {list(taus)} (the {n} joints of "
            f"arm {arm.name!r}), has {controller.output_labels}"
        )
    block = _current_block(controller.block, constants, controller.name if name is None else name)
    return ControllerIOSystem(
        block,
        n,
        controller.options | {"output": "current"},
        lambda **changes: current_output(controller.with_options(**changes), arm, name=name),
        tunable=controller.tunable,
    )


def _current_block(
    inner: SymbolicBlock, constants: dict[str, np.ndarray], name: str
) -> SymbolicBlock:
    """``inner`` with its output divided by ``gear_ratio * torque_constant``."""
    clash = [key for key in constants if key in {s.key for s in inner.params}]
    if clash:
        raise ValueError(
            f"controller {inner.name!r} already has parameter(s) {clash}; "
            "it cannot take the motor's"
        )
    n = inner.noutputs
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", inner.nstates)
    u = ca.SX.sym("u", inner.ninputs)
    p = {s.key: ca.SX.sym(s.key, s.size) for s in inner.params}
    motor = {key: ca.SX.sym(key, n) for key in constants}
    pvec = ca.vertcat(*p.values()) if p else ca.SX(0, 1)
    tau = inner.out(t, x, u, pvec)
    return SymbolicBlock.from_expressions(
        name,
        t=t,
        x=x,
        u=u,
        p=p | motor,
        defaults={s.key: np.array(s.default) for s in inner.params} | constants,
        xdot=inner.update(t, x, u, pvec),
        y=tau / (motor["gear_ratio"] * motor["torque_constant"]),
        inputs=inner.inputs,
        outputs=[f"current[{k}]" for k in range(n)],
        states=inner.states,
        docs={s.key: s.doc for s in inner.params} | _DOCS,
        bounds={s.key: (s.minimum, s.strict) for s in inner.params if s.minimum is not None}
        | _BOUNDS,
        doc=f"{inner.doc or inner.name}, as motor current",
    )


def motor_drive(arm: RigidArm, *, name: str = "drive", smooth: float = 0.0) -> CasadiIOSystem:
    r"""The motors of an arm as a block: currents ``current[k]`` in, joint torques ``tau[k]`` out.

    ``tau_k = clip(N_k K_t,k i_k, N_k lo(N_k qd_k), N_k hi(N_k qd_k))``: the
    gear and torque constant, then the motor's torque-speed line when the arm
    has one (:func:`~controlarm.arm._motor.motor_torque`); without one,
    ``tau_k = N_k K_t,k i_k``.

    Parameters
    ----------
    arm : RigidArm
        The arm: its ``gear_ratio``, ``torque_constant`` (which must be known)
        and, with a motor limit, ``motor_max_torque`` and ``motor_max_speed``
        are the block's parameter defaults.
    name : str
        Block name: the prefix of its parameter keys (``"drive.gear_ratio"``).
    smooth : float
        0 (default): the exact limit. Above 0: its smooth form (for
        optimisers), as :func:`~controlarm.arm._motor.motor_torque`.

    Returns
    -------
    CasadiIOSystem
        Inputs ``current[k]`` (A) then ``qd[k]`` (rad/s); outputs ``tau[k]``
        (N m); no states.

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.planar_arm(controlarm.ArmParams(
    ...     masses=[1], lengths=[0.5], inertias=[0.05], gear_ratio=50, torque_constant=0.1))
    >>> drive = controlarm.motor_drive(arm)
    >>> drive.input_labels, drive.output_labels
    (['current[0]', 'qd[0]'], ['tau[0]'])
    """
    if not (isinstance(smooth, int | float) and math.isfinite(smooth) and smooth >= 0):
        raise ValueError(f"smooth must be a finite number >= 0, got {smooth!r}")
    values = motor_constants(arm)
    theta = arm.theta_values()
    if "motor_max_torque" in theta:
        values |= {key: np.asarray(theta[key], float) for key in LIMIT_KEYS}
    n = arm.n_links
    p = {key: ca.SX.sym(key, n) for key in values}
    current, qd = ca.SX.sym("current", n), ca.SX.sym("qd", n)
    command = p["gear_ratio"] * p["torque_constant"] * current
    block = SymbolicBlock.from_expressions(
        name,
        t=ca.SX.sym("t"),
        x=ca.SX(0, 1),
        u=ca.vertcat(current, qd),
        p=p,
        defaults=values,
        xdot=ca.SX(0, 1),
        y=motor_torque(command, qd, p, smooth=float(smooth)),
        inputs=[f"current[{k}]" for k in range(n)] + [f"qd[{k}]" for k in range(n)],
        outputs=[f"tau[{k}]" for k in range(n)],
        states=[],
        docs={key: _DOCS[key] for key in values},
        bounds={key: _BOUNDS[key] for key in values},
        doc=f"motor drive of arm {arm.name!r}: current to joint torque",
    )
    return CasadiIOSystem(block)


def current_loop(
    arm: RigidArm,
    controller: ControllerIOSystem | DiscreteController,
    *,
    name: str = "current_loop",
    drive_name: str = "drive",
) -> Any:
    """Close the loop through the motors: controller, ``current[i]``, drive, ``tau[i]``, arm.

    What :func:`~controlarm.closed_loop` is for a torque controller, with
    :func:`current_output` and :func:`motor_drive` between the controller and
    the arm; the same ``control.InterconnectedSystem`` as
    ``control.interconnect`` of the three blocks, that rejects unknown
    parameter keys and unconnected inputs.

    For a sampled controller, a :class:`~controlarm.SampledLoop`: the
    controller computes ``current[i]`` at each sample and the drive holds it;
    the drive is on the arm's side of the loop, so that the joint torque
    ``clip(N K_t i, N lo(N qd), N hi(N qd))`` follows the speed between the
    samples, integrated with the arm (:func:`~controlarm.simulate` runs it as
    any sampled loop; see :func:`sampled_drive` for the checks).

    Parameters
    ----------
    arm : RigidArm
        The arm; its gear ratios and torque constants (which must be known)
        and motor limit go into the controller's currents and the drive.
    controller : ControllerIOSystem or DiscreteController
        A torque controller (outputs ``tau[i]``), continuous or sampled, made
        to output current here, or one :func:`current_output` made (outputs
        ``current[i]``).
    name : str
        Name of the loop.
    drive_name : str
        Name of the drive block (the prefix of its parameter keys).

    Returns
    -------
    ClosedLoop or SampledLoop
        Inputs the controller's references (``q_ref[i]``, ...); outputs
        ``q[i]``, ``qd[i]``, ``current[i]`` (A, the controller's) and
        ``tau[i]`` (N m, the drive's: what the joints receive; sampled, at
        each instant, the torque at the start of the hold).

    Examples
    --------
    >>> import controlarm
    >>> arm = controlarm.planar_arm(controlarm.ArmParams(
    ...     masses=[1], lengths=[0.5], inertias=[0.05], gear_ratio=50, torque_constant=0.1))
    >>> loop = controlarm.current_loop(arm, controlarm.pd(20.0, 5.0, n=1))
    >>> loop.input_labels, loop.output_labels
    (['q_ref[0]'], ['q[0]', 'qd[0]', 'current[0]', 'tau[0]'])
    """
    from .._closed_loop import ClosedLoop, check_connected  # above the controllers

    if getattr(controller, "options", {}).get("output") != "current":
        controller = current_output(controller, arm)
    drive = motor_drive(arm, name=drive_name)
    if isinstance(controller, DiscreteController):
        from ..simulation._hybrid import sampled_loop  # the simulation builds on controllers

        return sampled_loop(arm, controller, name=name, drive=drive)
    names = [arm.name, controller.name, drive.name]
    if len(set(names)) < 3:
        raise ValueError(f"the arm, controller and drive need three names, got {names}")
    n = arm.n_links
    a, c, d = names
    connections = [[f"{a}.tau[{i}]", f"{d}.tau[{i}]"] for i in range(n)]
    connections += [[f"{d}.current[{i}]", f"{c}.current[{i}]"] for i in range(n)]
    connections += [[f"{d}.qd[{i}]", f"{a}.qd[{i}]"] for i in range(n)]
    fed_back = set(arm.output_labels)
    external = [s for s in controller.input_labels if s not in fed_back]
    connections += [[f"{c}.{s}", f"{a}.{s}"] for s in controller.input_labels if s in fed_back]
    signals = {"q": a, "qd": a, "current": c, "tau": d}
    outputs = [f"{s}[{i}]" for s in signals for i in range(n)]
    sys = ClosedLoop(
        [arm, controller, drive],
        connections=connections,
        inplist=[f"{c}.{s}" for s in external],
        outlist=[f"{signals[s]}.{s}[{i}]" for s in signals for i in range(n)],
        inputs=external,
        outputs=outputs,
        name=name,
        connection_type="explicit",
    )
    check_connected(sys)
    return sys


def sampled_drive(arm: Any, controller: Any, drive: Any = None) -> CasadiIOSystem | None:
    """The drive of a sampled loop of ``arm`` and ``controller``, checked; None for torque.

    A controller with outputs ``tau[i]`` drives the arm directly (``drive``
    must then be None). One with outputs ``current[i]`` (:func:`current_output`
    sampled) needs a drive: ``drive`` if given, else ``motor_drive(arm)``.

    Raises
    ------
    ValueError
        For a drive with a torque controller; a current controller whose
        outputs are not one ``current[i]`` per joint of the arm; a drive
        whose signals are not those of the arm's joints, or whose
        ``gear_ratio``, ``torque_constant`` or motor limit differ from the
        arm's (one gear and one motor per joint); a controller whose
        ``gear_ratio`` or ``torque_constant`` differ from the drive's (a
        deliberate mismatch is a simulation's ``params``, e.g.
        ``{"pid.torque_constant": ...}``).
    """
    outputs = list(controller.output_labels)
    if not any(s.startswith("current[") for s in outputs):
        if drive is not None:
            raise ValueError(
                f"drive {drive.name!r} takes currents; controller {controller.name!r} outputs "
                f"{outputs}: give drive= only with a controller that outputs current[i] "
                "(current_output)"
            )
        return None
    n = sum(1 for s in arm.input_labels if s.startswith("tau["))
    currents = [f"current[{k}]" for k in range(n)]
    if outputs != currents:
        raise ValueError(
            f"controller {controller.name!r} must output {currents} (the {n} joints of arm "
            f"{arm.name!r}), has {outputs}"
        )
    mine = motor_drive(arm, name="drive" if drive is None else drive.name)
    if drive is None:
        drive = mine
    _same_drive(arm, drive, mine)
    for key in ("gear_ratio", "torque_constant"):
        got = np.asarray(controller.params.get(f"{controller.name}.{key}"), float)
        want = np.asarray(drive.params[f"{drive.name}.{key}"], float)
        if got.shape != want.shape or not np.array_equal(got, want):
            raise ValueError(
                f"controller {controller.name!r} has {key} = {got.tolist()}, the drive "
                f"{drive.name!r} {want.tolist()}: make the controller with this arm "
                f"(current_output(..., arm)); a deliberate mismatch is a simulation's "
                f'params={{"{controller.name}.{key}": ...}}'
            )
    return drive


def _same_drive(arm: Any, drive: Any, mine: CasadiIOSystem) -> None:
    """``ValueError`` unless ``drive`` has the signals and parameters of ``mine``, the arm's."""
    if not isinstance(drive, CasadiIOSystem):
        raise TypeError(f"drive must be a motor_drive block, got {type(drive).__name__}")
    if (drive.input_labels, drive.output_labels) != (mine.input_labels, mine.output_labels):
        raise ValueError(
            f"drive {drive.name!r} must have inputs {mine.input_labels} and outputs "
            f"{mine.output_labels} (the joints of arm {arm.name!r}), has "
            f"{drive.input_labels} and {drive.output_labels}"
        )
    if set(drive.params) != set(mine.params):
        raise ValueError(
            f"drive {drive.name!r} has parameters {sorted(drive.params)}, arm {arm.name!r}'s "
            f"motors {sorted(mine.params)} (a motor limit on one and not the other?)"
        )
    for key, want in mine.params.items():
        got = np.asarray(drive.params[key], float)
        if not np.array_equal(got, np.asarray(want, float)):
            raise ValueError(
                f"drive {drive.name!r} has {key.split('.', 1)[1]} = {got.tolist()}, arm "
                f"{arm.name!r} {np.asarray(want).tolist()}: the drive must be made for "
                "this arm (motor_drive(arm))"
            )


def drive_side(
    arm: ct.InputOutputSystem, drive: CasadiIOSystem, *, torque: bool = False
) -> ct.InterconnectedSystem:
    """The arm behind its drive: inputs ``current[i]``, outputs ``q[i]``, ``qd[i]``.

    The drive's ``tau[i]`` drive the arm, the arm's ``qd[i]`` feed the drive's
    torque-speed line; states the arm's. With ``torque=True`` the drive's
    ``tau[i]`` are outputs too (after ``qd[i]``): they depend on the current
    directly, so that form is for reading the torque, not for a sampled loop.
    """
    a, d = arm.name, drive.name
    if a == d:
        raise ValueError(f"the arm and the drive need two names, got {a!r} for both")
    n = drive.noutputs
    connections = [[f"{a}.tau[{i}]", f"{d}.tau[{i}]"] for i in range(n)]
    connections += [[f"{d}.qd[{i}]", f"{a}.qd[{i}]"] for i in range(n)]
    outputs = [f"{s}[{i}]" for s in ("q", "qd") for i in range(n)]
    outlist = [f"{a}.{s}" for s in outputs]
    if torque:
        outputs += [f"tau[{i}]" for i in range(n)]
        outlist += [f"{d}.tau[{i}]" for i in range(n)]
    return ct.interconnect(
        [arm, drive],
        connections=connections,
        inplist=[f"{d}.current[{i}]" for i in range(n)],
        inputs=[f"current[{i}]" for i in range(n)],
        outlist=outlist,
        outputs=outputs,
        name=f"{a}_behind_{d}",
    )
