"""The arms: one :class:`RigidArm` per model, built from its parameters or a chain.

Every arm is a :class:`RigidArm`: a python-control system whose block
evaluates one symbolic :class:`ArmModel` with the arm's physical parameters
(:meth:`RigidArm.theta_values`), and whose variants (:meth:`RigidArm.scaled`)
share that model. :class:`PlanarArm` is the paper's, :class:`UrdfArm` a
chain of rigid bodies read by a reader per format (:func:`urdf_arm`,
:func:`mjcf_arm`) into one :class:`SerialChain`; :func:`as_arm` turns an
:class:`ArmParams` into its planar arm.

The planar model (see :func:`lagrange_model`): a serial planar arm in a vertical
plane, relative joint angles with ``q[0]`` from the horizontal, gravity along
``-y``, a point mass at the end of each link and a rotational inertia per
link; optional viscous and dry joint friction (:mod:`._friction`: Coulomb,
static, Stribeck), reflected rotor inertia and motor torque-speed limits
(``controlarm.arm._motor``), joint limits as stops in simulation
(:func:`stop_parameters`, :func:`limit_violations`) and a tip payload. The paper's printed
equations are available as ``planar_arm(model="paper")`` for audit only.

The analyses that simulate an arm (the audit, the open-loop response) live
in :mod:`controlarm.analysis`, above the simulator.
"""

from ._chain import LinkInertia, SerialChain
from ._lagrange import lagrange_model
from ._limits import (
    STOP_DAMPING_RATIO,
    STOP_FREQUENCY,
    LimitViolations,
    limit_violations,
    stop_parameters,
)
from ._mjcf import MjcfError, mjcf_arm
from ._model import ArmModel
from ._paper import paper_model
from ._params import ArmParams
from ._regressor import (
    BaseParameters,
    base_parameters,
    parameter_names,
    parameter_vector,
    regressor,
)
from ._rigid import RigidArm
from ._system import PlanarArm, arm_labels, as_arm, planar_arm
from ._urdf_arm import UrdfArm, UrdfError, sample_urdf, urdf_arm

__all__ = [
    "STOP_DAMPING_RATIO",
    "STOP_FREQUENCY",
    "ArmModel",
    "ArmParams",
    "BaseParameters",
    "LimitViolations",
    "LinkInertia",
    "MjcfError",
    "PlanarArm",
    "RigidArm",
    "SerialChain",
    "UrdfArm",
    "UrdfError",
    "arm_labels",
    "as_arm",
    "base_parameters",
    "lagrange_model",
    "limit_violations",
    "mjcf_arm",
    "paper_model",
    "parameter_names",
    "parameter_vector",
    "planar_arm",
    "regressor",
    "sample_urdf",
    "stop_parameters",
    "urdf_arm",
]
