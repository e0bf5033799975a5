"""The planar arm: parameters, Lagrangian dynamics, the IO system.

The model (see :func:`lagrange_model`): a serial planar arm in a vertical
plane, relative joint angles with ``q[0]`` from the horizontal, gravity along
``-y``, a point mass at the end of each link and a rotational inertia per
link; optional viscous friction and a tip payload. The paper's printed
equations are available as ``planar_arm(model="paper")`` for audit only.

The analyses that simulate an arm (the audit, the open-loop response) live
in :mod:`controlarm.analysis`, above the simulator.
"""

from ._chain import LinkInertia, SerialChain
from ._lagrange import ArmModel, lagrange_model
from ._mjcf import MjcfError, mjcf_arm
from ._paper import paper_model
from ._params import ArmParams
from ._system import PlanarArm, arm_labels, planar_arm
from ._urdf_arm import UrdfArm, UrdfError, sample_urdf, urdf_arm

__all__ = [
    "ArmModel",
    "ArmParams",
    "LinkInertia",
    "MjcfError",
    "PlanarArm",
    "SerialChain",
    "UrdfArm",
    "UrdfError",
    "arm_labels",
    "lagrange_model",
    "mjcf_arm",
    "paper_model",
    "planar_arm",
    "sample_urdf",
    "urdf_arm",
]
