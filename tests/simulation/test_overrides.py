"""Parameter overrides get the factories' checks, on every path that takes them."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS
from controlarm.simulation import simulate_batch

T = np.linspace(0, 0.5, 51)

BAD = [
    ({"arm.m": [-1, 1, 1]}, "'arm.m'.*positive"),
    ({"arm.L": [0.5, 0, 0.5]}, "'arm.L'.*positive"),
    ({"arm.J": -0.1}, "'arm.J'.*non-negative"),
    ({"arm.b": [0, 0, -1]}, "'arm.b'.*non-negative"),
    ({"arm.payload": -2}, "'arm.payload'.*non-negative"),
    ({"pid.tau_max": [-1] * 3}, "'pid.tau_max'.*positive"),
    ({"pid.tau_max": 0}, "'pid.tau_max'.*positive"),
]


@pytest.fixture(scope="module")
def loop():
    return controlarm.closed_loop(
        controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"], tau_max=100)
    )


@pytest.mark.parametrize(("params", "match"), BAD)
def test_simulate_rejects_unphysical_override(loop, params, match):
    with pytest.raises(ValueError, match=match):
        controlarm.simulate(loop, T, 1.0, params=params)


@pytest.mark.parametrize(("params", "match"), BAD[:1] + BAD[5:6])
def test_batch_and_python_control_reject_it_too(loop, params, match):
    with pytest.raises(ValueError, match=match):
        simulate_batch(loop, T, 1.0, params=[{}, params])
    with pytest.raises(ValueError, match=match):
        ct.input_output_response(loop, T, np.ones((3, T.size)), params=params)


def test_model_parameters_of_a_controller_are_bounded_as_the_arm():
    arm = controlarm.planar_arm()
    loop = controlarm.closed_loop(arm, controlarm.pd(**PAPER_GAINS["pd"], arm=arm))
    with pytest.raises(ValueError, match=r"'pd.model_m'.*positive"):
        controlarm.simulate(loop, T, 1.0, params={"pd.model_m": [1, -1, 1]})


def test_pid_filter_time_and_saturation_block_are_bounded():
    ctrl = controlarm.pid(**PAPER_GAINS["pid"], derivative="error", filter_time=0.01)
    with pytest.raises(ValueError, match=r"'pid.filter_time'.*positive"):
        ctrl.block.param_vector({"pid.filter_time": 0.0})
    sat = controlarm.saturation(10.0, n=3)
    with pytest.raises(ValueError, match=r"'sat.tau_max'.*positive"):
        sat.block.param_vector({"sat.tau_max": -1.0})


def test_gains_and_valid_overrides_still_run(loop):
    # a negative gain is a legitimate experiment (an unstable loop); heavier arms are physical
    neg = controlarm.simulate(loop, T, 1.0, params={"pid.kp": [-1.0] * 3})
    assert np.all(np.isfinite(neg.outputs))
    heavy = controlarm.simulate(loop, T, 1.0, params={"arm.m": [2, 1, 1], "arm.b": 0.1})
    ref = controlarm.simulate(
        controlarm.closed_loop(
            controlarm.planar_arm(
                controlarm.ArmParams.paper().replace(masses=(2, 1, 1), friction=0.1)
            ),
            controlarm.pid(**PAPER_GAINS["pid"], tau_max=100),
        ),
        T,
        1.0,
    )
    assert_allclose(heavy.outputs, ref.outputs, rtol=1e-6, atol=1e-8)
