"""Scenarios written whole into a tuned controller's record, read back as the same
:class:`~controlarm.tune.Scenario`, and started as the tuner's verification starts them.

A scenario's record holds its name, amplitude, initial angles and weight, a
trajectory's kind and values flat (``trajectory_times = [...]``), a disturbance's
torques (``disturbance = [...]``, N m) and the mass a scenario picks up (``payload``,
kg). A run starts at rest at the initial angles, or, for a disturbance or payload
scenario, at the loop's held equilibrium there (on the arm without the payload), with
the constant reference at the initial angles and the torques ``d[i]`` (and the payload)
from t = 0 (the functions of :mod:`._disturbance`, which the verification uses).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .._closed_loop import ClosedLoop
from ..controllers import Reference, quintic, step
from ..simulation import SampledLoop
from ._disturbance import disturbance_inputs, held_inputs, held_start
from ._equilibrium import LoopRest
from ._scenarios import Scenario

__all__ = [
    "fed_reference",
    "read_scenario",
    "scenario_record",
    "scenario_reference",
    "scenario_start",
]


def scenario_reference(
    reference: str, reference_time: float, initial: Sequence[float], amplitude: Sequence[float]
) -> Reference:
    """The reference a controller is fed on a step from ``initial`` by ``amplitude``: the step
    itself, or the quintic move to it over ``reference_time`` (``reference="quintic"``)."""
    q0 = np.array(initial, float)
    qf = q0 + np.array(amplitude, float)
    if reference == "quintic":
        return quintic(q0, qf, t0=0.0, tf=float(reference_time))
    return step(qf - q0, initial=q0)


def scenario_record(sc: Any) -> dict[str, Any]:
    """Name, amplitude, initial position and weight; a trajectory's kind and values flat
    (``trajectory = "quintic_waypoints"``, ``trajectory_times = [...]``, ...); a
    disturbance's torques (``disturbance = [...]``, N m); the mass a scenario picks up
    (``payload``, kg)."""
    out: dict[str, Any] = {"name": sc.name, "amplitude": list(sc.amplitude)}
    out["initial"] = list(sc.initial)
    out["weight"] = float(sc.weight)
    ref = getattr(sc, "reference", None)
    if ref is not None:
        out["trajectory"] = ref.kind
        out |= {f"trajectory_{k}": list(v) for k, v in dict(ref.values).items()}
    if getattr(sc, "disturbance", None) is not None:
        out["disturbance"] = [float(v) for v in sc.disturbance]
    if getattr(sc, "payload", None) is not None:
        out["payload"] = float(sc.payload)
    return out


def read_scenario(where: str, rec: Mapping[str, Any]) -> Scenario:
    """The :class:`Scenario` a scenario record holds (its arm: the controller's)."""
    try:
        return Scenario(
            amplitude=tuple(rec["amplitude"]),
            initial=tuple(rec["initial"]),
            weight=float(rec.get("weight", 1.0)),
            name=str(rec.get("name", "step")),
            reference=_scenario_trajectory(rec),
            disturbance=rec.get("disturbance"),
            payload=rec.get("payload"),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: a scenario record {dict(rec)!r} is not valid: {exc}") from None


def fed_reference(rec: Mapping[str, Any], sc: Scenario) -> Reference:
    """What the controller is fed in ``sc``: its trajectory, the step or quintic move of
    the record's reference, or a disturbance scenario's constant reference at its
    initial angles (as :func:`~._disturbance.disturbance_inputs` feeds it)."""
    if sc.reference is not None:
        return sc.reference
    if sc.disturbance is not None:
        return scenario_reference("step", 0.0, sc.initial, (0.0,) * len(sc.initial))
    return scenario_reference(rec["reference"], rec["reference_time"], sc.initial, sc.amplitude)


def scenario_start(
    loop: ClosedLoop | SampledLoop, scenario: Scenario, params: Mapping[str, Any] | None = None
) -> np.ndarray:
    """The state a scenario's run starts from, as the tuner's verification starts it.

    At rest at the scenario's ``initial`` angles; for a disturbance scenario, the
    loop's held equilibrium there (:func:`~._disturbance.held_start`: the rest under
    the constant reference with every ``d[i]`` zero, and for a payload scenario on the
    arm without the payload), or rest at ``initial`` where it has no stable one (the
    verification then fails the disturbance's requirements).

    Parameters
    ----------
    loop : ClosedLoop or SampledLoop
        The scenario's exact loop (with inputs ``d[i]`` for a disturbance; its arm
        carrying a payload scenario's payload: :func:`~._disturbance.scenario_loop`).
    scenario : Scenario
    params : mapping, optional
        The loop's parameters (the gains), over its defaults.

    Returns
    -------
    numpy.ndarray, shape (loop.nstates,)
    """
    x0 = np.zeros(loop.nstates)
    x0[: len(scenario.initial)] = scenario.initial
    if scenario.disturbance is None:
        return x0
    rest = LoopRest(loop)
    u_hold = held_inputs(disturbance_inputs(scenario, np.zeros(1), loop), loop.input_labels)
    held = held_start(rest, scenario, u_hold, rest.param_vector(dict(params or {})))
    return x0 if held is None else held


def _scenario_trajectory(sc: Mapping[str, Any]) -> Reference | None:
    """The trajectory a scenario record holds (None: it follows the problem's reference)."""
    if "trajectory" not in sc:
        return None
    values = tuple(
        (k[len("trajectory_") :], tuple(float(x) for x in v))
        for k, v in sc.items()
        if k.startswith("trajectory_")
    )
    return Reference(str(sc["trajectory"]), len(sc["initial"]), values)
