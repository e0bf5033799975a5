"""Simulation of controlarm systems inside CasADi: :func:`simulate`, :func:`simulate_batch`."""

from ._simulate import METHODS, STACK, BatchResponse, SimulationError, simulate, simulate_batch

__all__ = ["METHODS", "STACK", "BatchResponse", "SimulationError", "simulate", "simulate_batch"]
