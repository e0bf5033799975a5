"""Step-response metrics per link, and comparison tables between controllers.

Computation only: rendering lives in :mod:`controlarm.report`, figures in
:mod:`controlarm.plotting`.

Conventions follow MATLAB's ``stepinfo`` with its initial value ``yinit``:
every level is measured from ``yinit`` towards a *target* value (the
reference, or the final value of the response), crossings are interpolated
linearly between samples, and percentages are percent of the step
``|target - yinit|`` in the direction of the step, so a negative step gives the
same (positive) numbers as its mirror image.  python-control's
:func:`control.step_info` measures from zero, does not interpolate and has no
steady-state error; :meth:`LinkMetrics.to_step_info` gives its keys.
"""

from ._compare import COMPARE_METRICS, Comparison, compare
from ._envelope import EnvelopeSegment, StepEnvelope
from ._step import step_metrics
from ._types import METRIC_NAMES, LinkMetrics, StepMetrics, metric_label, metric_unit

__all__ = [
    "COMPARE_METRICS",
    "METRIC_NAMES",
    "Comparison",
    "EnvelopeSegment",
    "LinkMetrics",
    "StepEnvelope",
    "StepMetrics",
    "compare",
    "metric_label",
    "metric_unit",
    "step_metrics",
]

# The docstrings of these objects live in the private modules, where doctest.testmod
# finds them; listed here, they are also run by doctest.testmod(controlarm.metrics).
__test__ = {name: globals()[name] for name in __all__ if callable(globals()[name])}
