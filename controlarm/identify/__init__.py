"""Identification: an arm model from a robot's log (issue 26).

``identify(arm, data)`` turns a log of time, joint positions and torques into
an arm: weighted least squares on the base parameters (rigid body, viscous
and Coulomb friction, a torque offset per joint), then a physically
consistent fit of the full parameters with CasADi/IPOPT. Logs are read from
CSV, ``.npz`` or a pandas DataFrame (:func:`read_log`, :func:`as_data`);
results are written as a TOML model file (:func:`write_model`) that
:func:`load_model` reads back as an arm. ``python -m controlarm.identify LOG
--out model.toml`` does it from the command line. :func:`excitation` designs
the trajectory to log: a Fourier series optimised for the condition number
of the identification regressor, within the joint limits.

The package is callable as the function :func:`identify`::

    import controlarm.identify
    result = controlarm.identify(arm, "log.csv")
"""

import inspect as _inspect
import sys as _sys
import types as _types

from ._data import IdentificationData, as_data, read_log, write_log
from ._design import Excitation, excitation
from ._excitation import FourierReference, fourier_reference
from ._identify import IdentificationResult, identify
from ._model_file import load_model, read_model, write_model

__all__ = [
    "Excitation",
    "FourierReference",
    "IdentificationData",
    "IdentificationResult",
    "as_data",
    "excitation",
    "fourier_reference",
    "identify",
    "load_model",
    "read_log",
    "read_model",
    "write_log",
    "write_model",
]


class _CallablePackage(_types.ModuleType):
    """The ``controlarm.identify`` package, callable as the :func:`identify` function."""

    def __call__(self, *args, **kwargs) -> IdentificationResult:
        return identify(*args, **kwargs)


__signature__ = _inspect.signature(identify)
_sys.modules[__name__].__class__ = _CallablePackage
