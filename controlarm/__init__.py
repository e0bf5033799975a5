"""controlarm: robot-arm control on python-control, written once in CasADi.

Every block (arm, controllers) is defined by CasADi expressions; from that
one definition come a python-control ``NonlinearIOSystem`` that composes with
``control.interconnect`` and a compiled closed loop that :func:`simulate`
integrates in one CasADi call.
"""

from . import (
    fuzzy,
    identify,  # the package, callable as the function identify(arm, data)
    tune,  # the package, callable as the function tune(problem)
)
from ._closed_loop import ClosedLoop, closed_loop
from ._export import CExport, export_c
from .analysis import (
    AuditResult,
    ClassicalMargins,
    LoopMargins,
    OperatingPoint,
    audit_model,
    classical_margins,
    disk_margin,
    linearize,
    loop_margins,
    margins_table,
    multiloop_disk_margin,
    open_loop_response,
    operating_point,
    plot_margins,
    plot_open_loop,
    pose_grid,
)
from .animation import animate, draw_arm, save_animation
from .arm import (
    ArmParams,
    LimitViolations,
    PlanarArm,
    RigidArm,
    UrdfArm,
    limit_violations,
    mjcf_arm,
    planar_arm,
    urdf_arm,
)
from .blocks import CasadiIOSystem, SymbolicBlock, compile_system
from .controllers import (
    PAPER_GAINS,
    ControllerIOSystem,
    ControllerSignals,
    DiscreteController,
    Reference,
    computed_torque,
    default_ku,
    discretize,
    fuzzy_pd,
    gravity_compensation,
    make_controller,
    pd,
    pid,
    quintic,
    ramp,
    saturation,
    step,
    waypoints,
)
from .identify import excitation
from .metrics import Comparison, LinkMetrics, StepEnvelope, StepMetrics, compare, step_metrics
from .simulation import (
    BatchResponse,
    SampledLoop,
    Sensors,
    SimulationError,
    Timing,
    simulate,
    simulate_batch,
)
from .tune import LoadedController, TuningProblem, TuningResult, load_controller

__version__ = "0.1.0"

__all__ = [
    "PAPER_GAINS",
    "ArmParams",
    "AuditResult",
    "BatchResponse",
    "CExport",
    "CasadiIOSystem",
    "ClassicalMargins",
    "ClosedLoop",
    "Comparison",
    "ControllerIOSystem",
    "ControllerSignals",
    "DiscreteController",
    "LimitViolations",
    "LinkMetrics",
    "LoadedController",
    "LoopMargins",
    "OperatingPoint",
    "PlanarArm",
    "Reference",
    "RigidArm",
    "SampledLoop",
    "Sensors",
    "SimulationError",
    "StepEnvelope",
    "StepMetrics",
    "SymbolicBlock",
    "Timing",
    "TuningProblem",
    "TuningResult",
    "UrdfArm",
    "animate",
    "audit_model",
    "classical_margins",
    "closed_loop",
    "compare",
    "compile_system",
    "computed_torque",
    "default_ku",
    "discretize",
    "disk_margin",
    "draw_arm",
    "excitation",
    "export_c",
    "fuzzy",
    "fuzzy_pd",
    "gravity_compensation",
    "identify",
    "limit_violations",
    "linearize",
    "load_controller",
    "loop_margins",
    "make_controller",
    "margins_table",
    "mjcf_arm",
    "multiloop_disk_margin",
    "open_loop_response",
    "operating_point",
    "pd",
    "pid",
    "planar_arm",
    "plot_margins",
    "plot_open_loop",
    "pose_grid",
    "quintic",
    "ramp",
    "saturation",
    "save_animation",
    "simulate",
    "simulate_batch",
    "step",
    "step_metrics",
    "tune",
    "urdf_arm",
    "waypoints",
]
