"""The compiled simulator: labels, methods, inputs, codegen, batches, failures."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm import PAPER_GAINS
from controlarm.blocks import _codegen


@pytest.fixture(scope="module")
def pid_loop():
    return controlarm.closed_loop(controlarm.planar_arm(), controlarm.pid(**PAPER_GAINS["pid"]))


def test_labels_match_input_output_response(pid_loop):
    T = np.linspace(0, 3, 51)
    ours = controlarm.simulate(pid_loop, T, 1.0)
    theirs = ct.input_output_response(pid_loop, T, 1.0)
    for attr in ("output_labels", "input_labels", "state_labels", "sysname", "title"):
        assert getattr(ours, attr) == getattr(theirs, attr), attr
    assert ours.outputs.shape == theirs.outputs.shape == (9, 51)
    assert ours.states.shape == theirs.states.shape
    assert_allclose(ours.inputs, theirs.inputs)
    # downstream python-control tools work unchanged
    info = ct.step_info(ours.outputs[1], T, yfinal=1.0)
    assert info["RiseTime"] > 0
    ours.plot()


def test_methods_and_codegen_agree(pid_loop):
    T = np.linspace(0, 2, 401)
    ref = controlarm.simulate(pid_loop, T, 1.0, rtol=1e-11, atol=1e-12)
    vm = controlarm.simulate(pid_loop, T, 1.0, rtol=1e-11, atol=1e-12, codegen=False)
    assert_allclose(vm.outputs, ref.outputs, atol=1e-9)  # same maths, VM or C
    rk = controlarm.simulate(pid_loop, T, 1.0, method="rk4", substeps=8)
    assert_allclose(rk.outputs[:6], ref.outputs[:6], atol=1e-6)

    # RK4 is fourth order: halving the step divides the error by about 16
    def err(substeps):
        out = controlarm.simulate(pid_loop, T, 1.0, method="rk4", substeps=substeps).outputs
        return np.abs(out[:6] - ref.outputs[:6]).max()

    assert 10 < err(2) / err(4) < 32


def test_time_varying_inputs_are_interpolated_like_python_control():
    # a first-order lag driven by a ramp-then-hold input, against its exact solution
    lag = ct.ss([[-2.0]], [[2.0]], [[1.0]], [[0.0]], inputs=["u"], outputs=["y"], name="lag")
    loop = ct.interconnect([lag], inputs=["u"], outputs=["y"], name="lagloop")
    T = np.linspace(0, 3, 31)
    U = np.minimum(T, 1.0)
    ours = controlarm.simulate(loop, T, U, rtol=1e-12, atol=1e-12)
    theirs = ct.input_output_response(
        loop, T, U, solve_ivp_kwargs={"rtol": 1e-12, "atol": 1e-12, "method": "LSODA"}
    )
    assert_allclose(ours.outputs, theirs.outputs, atol=1e-8)
    # exact: y' = -2 y + 2 t for t < 1: y = t - 1/2 + e^{-2t}/2
    t1 = T[T <= 1]
    y = np.ravel(ours.outputs)  # a SISO response squeezes, as python-control's does
    assert ours.outputs.shape == theirs.outputs.shape == (31,)
    assert_allclose(y[T <= 1], t1 - 0.5 + 0.5 * np.exp(-2 * t1), atol=1e-9)


def test_input_and_state_forms(pid_loop):
    T = np.linspace(0, 0.5, 11)
    a = controlarm.simulate(pid_loop, T, [1.0, 1.0, 1.0])
    b = controlarm.simulate(pid_loop, T, np.ones((3, 11)))
    c = controlarm.simulate(pid_loop, T, 1.0, [np.zeros(6), np.zeros(3)])
    assert_allclose(a.outputs, b.outputs)
    assert_allclose(a.outputs, c.outputs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"timepts": [0.0]}, "at least 2 times"),
        ({"timepts": [0.0, 1.0, 0.5]}, r"strictly increasing; timepts\[2\] = 0.5"),
        ({"inputs": np.ones((2, 11))}, r"inputs must be .*shape \(3, 11\).*got shape \(2, 11\)"),
        ({"initial_state": np.zeros(4)}, "initial_state must have 9 entries"),
        ({"method": "rk5"}, r"method must be one of .*did you mean 'rk4'"),
        ({"method": "rk4", "substeps": 0}, "substeps must be a positive integer"),
    ],
)
def test_bad_arguments(pid_loop, kwargs, match):
    args = {"timepts": np.linspace(0, 1, 11), "inputs": 1.0} | kwargs
    with pytest.raises(ValueError, match=match):
        controlarm.simulate(pid_loop, **args)


def test_blow_up_names_signal_and_time():
    unstable = ct.ss(
        [[1.0]],
        [[0.0]],
        [[1.0]],
        [[0.0]],
        inputs=["u"],
        outputs=["y"],
        states=["x"],
        name="unstable",
    )
    loop = ct.interconnect([unstable], inputs=["u"], outputs=["y"])
    with pytest.raises(
        controlarm.SimulationError,
        match=r"state 'unstable_x' became unbounded"
        r" .* at t = 1[89]",
    ):
        controlarm.simulate(loop, np.linspace(0, 30, 301), 0.0, 1.0)


def test_integration_failure_is_located():
    paper = controlarm.planar_arm(model="paper")
    with pytest.raises(controlarm.SimulationError, match=r"failed between t = 0.3\d* s"):
        controlarm.simulate(paper, np.linspace(0, 2, 201))


def test_non_compilable_system_is_a_type_error():
    plain = ct.nlsys(lambda t, x, u, p: -x, None, states=1, inputs=1, outputs=1, name="plain")
    with pytest.raises(TypeError, match="cannot compile system 'plain'"):
        controlarm.simulate(plain, [0, 1])


def test_codegen_cache_and_no_compiler_fallback(tmp_path, monkeypatch, pid_loop):
    monkeypatch.setattr(_codegen, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(_codegen, "_loaded", {})
    import casadi as ca

    x = ca.SX.sym("x", 2)
    fn = ca.Function("cachetest", [x], [ca.sin(x) * 2])
    if _codegen.find_compiler() is not None:
        c1 = _codegen.compile_function(fn)
        libs = list(tmp_path.glob("cachetest_*.so"))
        assert len(libs) == 1
        mtime = libs[0].stat().st_mtime_ns
        monkeypatch.setattr(_codegen, "_loaded", {})
        c2 = _codegen.compile_function(fn)  # found on disk, not compiled again
        assert libs[0].stat().st_mtime_ns == mtime
        assert_allclose(np.array(c1([0.3, 0.4])), np.array(fn([0.3, 0.4])), rtol=1e-15)
        assert_allclose(np.array(c2([0.3, 0.4])), np.array(fn([0.3, 0.4])), rtol=1e-15)
    monkeypatch.setattr(_codegen, "find_compiler", lambda: None)
    monkeypatch.setattr(_codegen, "_notified", False)
    with pytest.warns(_codegen.CodegenWarning, match="no C compiler found"):
        assert _codegen.compile_function(fn) is fn
    with pytest.raises(RuntimeError, match="no C compiler"):
        _codegen.compile_function(fn, enabled=True)


def test_inputs_changed_in_place_are_seen_by_the_next_run(pid_loop):
    T = np.linspace(0, 1, 101)
    U = np.ones((3, T.size))
    first = controlarm.simulate(pid_loop, T, U).outputs.copy()
    U *= 0.5  # the same array object, new values
    second = controlarm.simulate(pid_loop, T, U).outputs
    fresh = controlarm.simulate(pid_loop, T, U.copy()).outputs
    assert_allclose(second, fresh)
    assert not np.allclose(first, second)
    b1 = controlarm.simulate_batch(pid_loop, T, U, params=[{}] * 10).outputs.copy()
    U *= 2.0
    b2 = controlarm.simulate_batch(pid_loop, T, U, params=[{}] * 10).outputs
    assert_allclose(b1[3], second, rtol=1e-4, atol=1e-6)
    assert_allclose(b2[9], first, rtol=1e-4, atol=1e-6)


def test_method_option_objects_equal_their_keywords(pid_loop):
    from controlarm.simulation import CVODES, RK4

    T = np.linspace(0, 1, 101)
    by_kw = controlarm.simulate(pid_loop, T, 1.0, rtol=1e-9, atol=1e-11)
    by_obj = controlarm.simulate(pid_loop, T, 1.0, method=CVODES(rtol=1e-9, atol=1e-11))
    assert_allclose(by_obj.outputs, by_kw.outputs, rtol=0, atol=0)
    rk_kw = controlarm.simulate(pid_loop, T, 1.0, method="rk4", substeps=3)
    rk_obj = controlarm.simulate(pid_loop, T, 1.0, method=RK4(3))
    assert_allclose(rk_obj.outputs, rk_kw.outputs, rtol=0, atol=0)
    with pytest.raises(ValueError, match=r"give \['rtol'\] inside method="):
        controlarm.simulate(pid_loop, T, 1.0, method=CVODES(), rtol=1e-6)
    with pytest.raises(ValueError, match="method 'rk4' takes no rtol"):
        controlarm.simulate(pid_loop, T, 1.0, method="rk4", rtol=1e-6)
    with pytest.raises(ValueError, match="CVODES: rtol must be a positive number, got -1"):
        CVODES(rtol=-1)
    with pytest.raises(ValueError, match="max_steps must be a positive integer, got 0"):
        CVODES(max_steps=0)
