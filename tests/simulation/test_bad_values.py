"""Values that cannot be simulated are refused up front, each with what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

import controlarm
from controlarm import PAPER_GAINS
from controlarm.simulation import simulate_batch

T = np.linspace(0, 1, 101)


@pytest.fixture(scope="module")
def loop():
    return controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"]))


@pytest.mark.parametrize(
    "kwargs",
    [{"params": []}, {"inputs": np.zeros((0, 3, 101))}, {"initial_state": np.zeros((0, 9))}],
)
def test_an_empty_batch_is_a_clear_error(loop, kwargs):
    with pytest.raises(ValueError, match="needs at least one simulation"):
        simulate_batch(loop, T, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_steps": 0}, "max_steps must be a positive integer, got 0"),
        ({"rtol": -1}, "rtol must be a positive number, got -1"),
        ({"atol": float("nan")}, "atol must be a positive number, got nan"),
    ],
)
def test_solver_options_are_checked_on_both_paths(loop, kwargs, match):
    with pytest.raises(ValueError, match=match):
        controlarm.simulate(loop, T, 1.0, **kwargs)
    with pytest.raises(ValueError, match=match):
        simulate_batch(loop, T, 1.0, params=[{}], **kwargs)


def test_nan_inputs_are_named_as_such_not_as_a_diverging_system(loop):
    U = np.ones((3, T.size))
    U[1, 50] = np.nan
    with pytest.raises(ValueError, match=r"input 'q_ref\[1\]' is nan at point 50"):
        controlarm.simulate(loop, T, U)
    with pytest.raises(ValueError, match=r"input 'q_ref\[0\]' is inf at point 0"):
        controlarm.simulate(loop, T, np.inf)
    with pytest.raises(ValueError, match=r"input 'q_ref\[1\]' is nan"):
        simulate_batch(loop, T, np.stack([np.ones((3, T.size)), U]))
    with pytest.raises(ValueError, match=r"initial_state must be finite: state 'arm_q\[0\]'"):
        controlarm.simulate(loop, T, 1.0, np.full(loop.nstates, np.nan))


def test_a_failure_is_still_located(loop):
    # the bisection that names where an integration failed (its integrators are cached too)
    with pytest.raises(controlarm.simulation.SimulationError, match="failed between t ="):
        controlarm.simulate(
            loop, np.linspace(0, 20, 201), 1.0, params={"pid.kp": [-500.0] * 3}, max_steps=500
        )
