"""Wiring an arm and a controller into a closed loop with ``control.interconnect``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import control as ct

from ._validation import reject_unknown
from .blocks._compile import check_connected
from .controllers._discrete import DiscreteController
from .simulation._hybrid import SampledLoop, sampled_loop

__all__ = ["ClosedLoop", "check_connected", "closed_loop"]


class ClosedLoop(ct.InterconnectedSystem):
    """A ``control.InterconnectedSystem`` that rejects unknown parameter keys.

    python-control silently ignores a misspelled key passed to
    ``input_output_response(params=...)``; this class raises ``ValueError``
    naming it and the keys that exist. Otherwise it is the system
    ``control.interconnect`` builds from the same connections:
    :func:`closed_loop` constructs it with python-control's own
    ``InterconnectedSystem`` constructor, from fully qualified signal names.
    """

    def _update_params(self, params: Mapping[str, Any] | None) -> None:
        if params:
            reject_unknown("parameter key", params, self.params)
        super()._update_params(params)


def closed_loop(
    arm: ct.InputOutputSystem,
    controller: ct.InputOutputSystem,
    *,
    disturbance: bool = False,
    name: str = "closed_loop",
) -> ClosedLoop | SampledLoop:
    """Close the loop around an arm, wiring signals by name like Simulink blocks.

    The controller's ``tau[i]`` drive the arm; the arm's ``q[i]`` and
    ``qd[i]`` feed back into the controller; the remaining controller inputs
    (``q_ref[i]``, and ``qd_ref[i]``, ``qdd_ref[i]`` for computed torque)
    become the loop's inputs.

    Parameters
    ----------
    arm : PlanarArm
        From :func:`controlarm.planar_arm`.
    controller : ControllerIOSystem
        From :func:`controlarm.pd`, :func:`controlarm.pid`,
        :func:`controlarm.fuzzy_pd`, :func:`controlarm.computed_torque`, ...
    disturbance : bool
        Add inputs ``d[i]``, a torque disturbance added at the arm's joints
        (for a sampled controller: to the torque held over each sample).
    name : str
        Name of the closed loop.

    Returns
    -------
    ClosedLoop
        A ``control.InterconnectedSystem``: inputs ``q_ref[i]`` (then
        ``qd_ref[i]``, ``qdd_ref[i]`` if the controller uses them, then
        ``d[i]``), outputs ``q[i]``, ``qd[i]``, ``tau[i]`` (the controller's
        torque), states the arm's then the controller's. For a sampled
        controller (``dt=``, :func:`~controlarm.discretize`) a
        :class:`~controlarm.SampledLoop` with the same labels, which
        :func:`~controlarm.simulate` runs as a sampled-data loop
        (``control.interconnect`` refuses to mix a continuous arm and a
        discrete controller: "Systems have incompatible timebases"). A
        sampled controller of motor current
        (:func:`~controlarm.current_output`) holds ``current[i]`` and gets
        the motor drive on the arm's side (outputs ``q``, ``qd``,
        ``current``, ``tau``); a continuous one is wired by
        :func:`~controlarm.current_loop`.

    Raises
    ------
    ValueError
        If the blocks' signals do not match (a mistyped or missing signal).

    Examples
    --------
    >>> import controlarm
    >>> loop = controlarm.closed_loop(controlarm.planar_arm(),
    ...                               controlarm.pid(**controlarm.PAPER_GAINS["pid"]))
    >>> loop.input_labels
    ['q_ref[0]', 'q_ref[1]', 'q_ref[2]']
    >>> loop.output_labels[-3:]
    ['tau[0]', 'tau[1]', 'tau[2]']
    """
    for role, sys in (("arm", arm), ("controller", controller)):
        if not isinstance(sys, ct.InputOutputSystem):
            raise TypeError(f"{role} must be a python-control system, got {type(sys).__name__}")
    if arm.name == controller.name:
        raise ValueError(f"arm and controller have the same name {arm.name!r}; rename one")
    if isinstance(controller, DiscreteController):
        return sampled_loop(arm, controller, name=name, disturbance=disturbance)
    n = sum(1 for s in arm.input_labels if s.startswith("tau["))
    taus = [f"tau[{i}]" for i in range(n)]
    fed_back = set(arm.output_labels)
    missing = [s for s in taus if s not in controller.output_labels]
    if missing or n == 0:
        raise ValueError(
            f"controller {controller.name!r} must output {taus}, has {controller.output_labels}"
        )
    connections = [[f"{arm.name}.{s}", f"{controller.name}.{s}"] for s in taus]
    external = []
    for s in controller.input_labels:
        if s in fed_back:
            connections.append([f"{controller.name}.{s}", f"{arm.name}.{s}"])
        else:
            external.append(s)
    unknown = [s for s in external if s.split("[")[0] not in ("q_ref", "qd_ref", "qdd_ref")]
    if unknown:
        raise ValueError(
            f"controller input(s) {unknown} match no arm output ({arm.output_labels}) "
            "and are not references q_ref/qd_ref/qdd_ref"
        )
    inplist = [f"{controller.name}.{s}" for s in external]
    inputs = list(external)
    if disturbance:
        inplist += [f"{arm.name}.{s}" for s in taus]
        inputs += [f"d[{i}]" for i in range(n)]
    outputs = [f"q[{i}]" for i in range(n)] + [f"qd[{i}]" for i in range(n)] + taus
    outlist = (
        [f"{arm.name}.q[{i}]" for i in range(n)]
        + [f"{arm.name}.qd[{i}]" for i in range(n)]
        + [f"{controller.name}.{s}" for s in taus]
    )
    # Every spec above is one fully qualified signal ("arm.tau[0]"), which
    # InterconnectedSystem's constructor parses itself: this is the system
    # control.interconnect would build from these arguments (its extra work, implicit
    # wiring by name and the unused-signal warning, is done here and just below),
    # constructed as a ClosedLoop from the start.
    sys = ClosedLoop(
        [arm, controller],
        connections=connections,
        inplist=inplist,
        outlist=outlist,
        inputs=inputs,
        outputs=outputs,
        name=name,
        connection_type="explicit",
    )
    check_connected(sys)
    return sys
