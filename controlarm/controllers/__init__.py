"""Controllers and signal blocks: PD, PID, gravity compensation, computed torque, fuzzy PD,
saturation and references (steps, ramps, quintic moves, waypoint trajectories). Every
controller has inputs ``q_ref[i]``, ``q[i]``, ``qd[i]`` and outputs ``tau[i]``, so
:func:`controlarm.closed_loop` takes any."""

from ._base import ControllerIOSystem, ControllerSignals, make_controller
from ._current import current_loop, current_output, motor_drive
from ._discrete import INTEGRATORS, DiscreteController, discretize
from ._fuzzy_pd import default_ku, fuzzy_pd
from ._model_based import computed_torque, gravity_compensation
from ._paper_gains import PAPER_GAINS
from ._pid import pd, pid
from ._references import Reference, quintic, ramp, step
from ._saturation import saturation
from ._waypoints import waypoints

__all__ = [
    "INTEGRATORS",
    "PAPER_GAINS",
    "ControllerIOSystem",
    "ControllerSignals",
    "DiscreteController",
    "Reference",
    "computed_torque",
    "current_loop",
    "current_output",
    "default_ku",
    "discretize",
    "fuzzy_pd",
    "gravity_compensation",
    "make_controller",
    "motor_drive",
    "pd",
    "pid",
    "quintic",
    "ramp",
    "saturation",
    "step",
    "waypoints",
]
