"""Simulation of controlarm systems inside CasADi.

:func:`~controlarm.simulate` compiles a system (a block or a diagram of
blocks, see :func:`~controlarm.blocks.compile_system`) and integrates it in
one CasADi call: the whole time grid, not one Python call per step. It
returns a ``control.TimeResponseData`` labelled exactly as
``control.input_output_response`` labels it, so everything downstream
(``.plot()``, ``.outputs``, ``step_info``, :func:`controlarm.step_metrics`)
works unchanged. :func:`~controlarm.simulate_batch` runs many variants of
one system, stacked in CVODES, on forked workers or any executor.

Layout: ``_inputs`` (grid, inputs and state checked and shaped),
``_methods`` (:class:`CVODES`, :class:`RK4` option objects),
``_integrators`` (the compiled functions, also used by the tuner),
``_runner`` (buffers bound to those functions, the checks),
``_api`` (:func:`simulate`), ``_batch`` (:func:`simulate_batch`),
``_parallel`` (forked workers, executors), ``_hybrid`` (sampled-data loops)
and ``_sensors`` (their measurement noise, jitter and computation delay:
:class:`Sensors`, :class:`Timing`).
"""

from ._api import simulate
from ._batch import CHUNK, STACK, BatchResponse, simulate_batch
from ._hybrid import SampledLoop
from ._methods import CVODES, METHODS, RK4
from ._runner import RUNNERS, RunnerPool, SimulationError
from ._sensors import JITTER_DISTRIBUTIONS, Sensors, Timing

__all__ = [
    "CHUNK",
    "CVODES",
    "JITTER_DISTRIBUTIONS",
    "METHODS",
    "RK4",
    "RUNNERS",
    "STACK",
    "BatchResponse",
    "RunnerPool",
    "SampledLoop",
    "Sensors",
    "SimulationError",
    "Timing",
    "simulate",
    "simulate_batch",
]
