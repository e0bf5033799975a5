"""Analyses of an arm model that run the simulator: the audit and the open-loop response.

They sit above both the model (:mod:`controlarm.arm`) and the simulator
(:mod:`controlarm.simulation`) that integrates it, so the model package does
not depend on the simulator it feeds.

* :func:`audit_model` (:class:`AuditResult`): is a model a valid mechanical
  system (``M`` symmetric positive definite, ``dM/dt - 2C`` skew-symmetric,
  energy conserved without input and friction)?
* :func:`open_loop_response` and :func:`plot_open_loop`: an arm (planar or URDF) released at
  rest with zero torque (the paper's Figure 3).
"""

from ._audit import AuditResult, audit_model
from ._openloop import open_loop_response, plot_open_loop

__all__ = ["AuditResult", "audit_model", "open_loop_response", "plot_open_loop"]
