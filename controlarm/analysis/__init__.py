"""Analyses of an arm model that run the simulator: the audit and the open-loop response.

They sit above both the model (:mod:`controlarm.arm`) and the simulator
(:mod:`controlarm.simulation`) that integrates it, so the model package does
not depend on the simulator it feeds.

* :func:`audit_model` (:class:`AuditResult`): is a model a valid mechanical
  system (``M`` symmetric positive definite, ``dM/dt - 2C`` skew-symmetric,
  energy conserved without input and friction)?
* :func:`open_loop_response` and :func:`plot_open_loop`: an arm (planar or URDF) released at
  rest with zero torque (the paper's Figure 3).
* :func:`linearize` and :func:`operating_point`: exact linearisation of any
  controlarm system from its CasADi expressions; the rest state and gravity
  torque of an arm at a pose.
* :func:`loop_margins` (:class:`LoopMargins`), :func:`pose_grid`,
  :func:`margins_table`, :func:`plot_margins`: gain, phase and disk margins of
  each joint loop across the workspace; :func:`classical_margins`,
  :func:`disk_margin` and :func:`multiloop_disk_margin` for any loop.
* :func:`limit_cycle` (:class:`LimitCycle`): does a response end in a
  sustained oscillation (a PID hunting on dry friction), with what amplitude
  and period; :func:`describing_function_pid`
  (:class:`DescribingFunctionCycle`): the describing-function prediction.
"""

from ._audit import AuditResult, audit_model
from ._limit_cycle import (
    DescribingFunctionCycle,
    LimitCycle,
    describing_function_pid,
    limit_cycle,
)
from ._linearize import OperatingPoint, linearize, operating_point, pose_grid
from ._margins import (
    ClassicalMargins,
    LoopMargins,
    classical_margins,
    disk_margin,
    loop_margins,
    margins_table,
    multiloop_disk_margin,
    plot_margins,
)
from ._openloop import open_loop_response, plot_open_loop

__all__ = [
    "AuditResult",
    "ClassicalMargins",
    "DescribingFunctionCycle",
    "LimitCycle",
    "LoopMargins",
    "OperatingPoint",
    "audit_model",
    "classical_margins",
    "describing_function_pid",
    "disk_margin",
    "limit_cycle",
    "linearize",
    "loop_margins",
    "margins_table",
    "multiloop_disk_margin",
    "open_loop_response",
    "operating_point",
    "plot_margins",
    "plot_open_loop",
    "pose_grid",
]
