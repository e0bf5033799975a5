"""The arm's numeric methods at compiled speed give the model's values: one state or many,
on the virtual machine or compiled, in threads; against Pinocchio where it is installed."""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import controlarm
from controlarm.arm import _numeric, sample_urdf
from controlarm.blocks import _codegen

METHODS = {  # method -> (model function, number of (n,) arguments, matrix result)
    "mass_matrix": ("mass_matrix", 1, True),
    "gravity": ("gravity", 1, False),
    "coriolis_matrix": ("coriolis_matrix", 2, True),
    "coriolis_vector": ("coriolis_vector", 2, False),
    "forward_dynamics": ("forward_dynamics", 3, False),
    "inverse_dynamics": ("inverse_dynamics", 3, False),
    "joint_positions": ("joint_positions", 1, True),
}


@pytest.fixture(scope="module")
def arm6():
    return controlarm.urdf_arm(sample_urdf("arm6"))


def _direct(arm, method, *args):
    """The path the methods took before: a CasADi call (DM in and out)."""
    fn = getattr(arm.model, METHODS[method][0])
    return np.array(fn(*args, arm.theta))


def _states(rng, n, k):
    return [rng.uniform(-1, 1, n) for _ in range(k)]


@pytest.mark.parametrize("which", ["planar", "arm6"])
def test_one_state_and_many_give_the_model_functions_values(which, arm6):
    arm = controlarm.planar_arm() if which == "planar" else arm6
    n = arm.n_links
    rng = np.random.default_rng(1)
    for method, (_, k, matrix) in METHODS.items():
        f = getattr(arm, method)
        for _ in range(3):  # the first call and the bound fast path after it
            args = _states(rng, n, k)
            want = _direct(arm, method, *args)
            got = f(*args)
            assert_allclose(got, want if matrix else want.ravel(), rtol=1e-14, atol=1e-14)
        # many states: (N, n) arrays, a (n,) array broadcast against them
        N = 37
        batch = [rng.uniform(-1, 1, (N, n)) for _ in range(max(k - 1, 1))]
        batch += [args[-1]] if k > 1 else []
        out = f(*batch)
        for i in (0, 17, N - 1):
            one = f(*[b[i] if b.ndim == 2 else b for b in batch])
            assert_allclose(out[i], one, rtol=1e-14, atol=1e-14)
    assert arm.mass_matrix(np.zeros((5, n))).shape == (5, n, n)
    assert arm.gravity([0.0] * n).shape == (n,)  # lists too


def test_batches_of_many_chunks_and_a_lone_state():
    arm = controlarm.planar_arm()
    rng = np.random.default_rng(2)
    for N in (1, 2, 255, 256, 257, 600):
        Q, QD, TAU = rng.normal(size=(3, N, 3))
        qdd = arm.forward_dynamics(Q, QD, TAU)
        assert qdd.shape == (N, 3)
        # forward and inverse dynamics are inverse to each other, state by state
        assert_allclose(arm.inverse_dynamics(Q, QD, qdd), TAU, rtol=1e-10, atol=1e-10)
        M = arm.mass_matrix(Q)
        assert_allclose(M, np.transpose(M, (0, 2, 1)), rtol=0, atol=1e-14)  # symmetric
        assert_allclose(M[-1], _direct(arm, "mass_matrix", Q[-1]), rtol=1e-14)


def test_wrong_shapes_are_refused_naming_the_argument():
    arm = controlarm.planar_arm()
    with pytest.raises(ValueError, match=r"qd must have shape \(3,\) or \(N, 3\), got \(2,\)"):
        arm.forward_dynamics(np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="same length, got \\[2, 4\\]"):
        arm.forward_dynamics(np.zeros((2, 3)), np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="q must have shape"):
        arm.gravity(np.zeros((2, 2, 3)))
    assert_allclose(arm.gravity(np.zeros(3)), _direct(arm, "gravity", np.zeros(3)).ravel())


def test_a_hot_function_is_compiled_in_the_background_to_the_same_values(tmp_path, monkeypatch):
    if _codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")
    monkeypatch.setattr(_codegen, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(_numeric, "HOT", 20)
    monkeypatch.setattr(_numeric, "_RECHECK", 0.0)
    arm = controlarm.planar_arm(controlarm.ArmParams.paper().replace(masses=[1.5, 1.0, 0.5]))
    entry = _numeric.shared_entry(arm.model.numeric, arm.model.gravity)
    if entry.compiled is not None:  # built by an earlier test with the same model
        pytest.skip("the model's gravity is compiled already in this process")
    rng = np.random.default_rng(4)
    qs = rng.uniform(-2, 2, (30, 3))
    vm = [arm.gravity(q) for q in qs]  # hot after 20: the build starts
    assert entry.lib is not None
    assert entry.lib.wait(120)
    for q, before in zip(qs, vm, strict=True):
        assert_allclose(arm.gravity(q), before, rtol=0, atol=0)  # the same to the bit
    assert entry.compiled is not None
    assert "External" in str(entry.compiled)
    assert_allclose(arm.gravity(qs), np.array(vm), rtol=0, atol=0)  # and the batch


def test_threads_evaluate_with_their_own_buffers():
    arm = controlarm.planar_arm()
    rng = np.random.default_rng(5)
    qs = rng.uniform(-2, 2, (400, 3))
    want = np.array([_direct(arm, "gravity", q).ravel() for q in qs])
    results: dict[int, np.ndarray] = {}

    def work(k: int) -> None:
        results[k] = np.array([arm.gravity(q) for q in qs[k::4]])

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(4):
        assert_allclose(results[k], want[k::4], rtol=1e-14, atol=1e-14)


def test_the_methods_agree_with_pinocchio(arm6):
    pin = pytest.importorskip("pinocchio")
    full = pin.buildModelFromUrdf(str(sample_urdf("arm6")))
    data = full.createData()
    rng = np.random.default_rng(6)
    b = arm6.theta_values()["b"]
    for _ in range(5):
        q, qd, x = rng.uniform(-1, 1, 6), rng.normal(size=6), rng.normal(size=6)
        qp = np.concatenate(
            [
                [np.cos(a), np.sin(a)] if j.nq == 2 else [a]
                for j, a in zip(full.joints[1:], q, strict=True)
            ]
        )
        M = pin.crba(full, data, qp)
        assert_allclose(arm6.mass_matrix(q), np.triu(M) + np.triu(M, 1).T, rtol=1e-9, atol=1e-9)
        g = pin.computeGeneralizedGravity(full, data, qp)
        assert_allclose(arm6.gravity(q), g, rtol=1e-9, atol=1e-9)
        acc = pin.aba(full, data, qp, qd, x - b * qd)
        assert_allclose(arm6.forward_dynamics(q, qd, x), acc, rtol=1e-9, atol=1e-9)
        tau = pin.rnea(full, data, qp, qd, x) + b * qd
        assert_allclose(arm6.inverse_dynamics(q, qd, x), tau, rtol=1e-9, atol=1e-9)


def test_sparse_outputs_are_densified_with_the_same_values():
    q = ca.SX.sym("q", 2)
    th = ca.SX.sym("theta", 1)
    J = ca.SX(2, 2)  # structural zeros off the diagonal
    J[0, 0] = q[0] * th
    J[1, 1] = q[1]
    fn = ca.Function("J", [q, th], [J])
    assert not fn.sparsity_out(0).is_dense()
    calls = _numeric.NumericCalls(np.array([2.0]), 2, {})
    assert_allclose(calls(fn, ([3.0, 4.0],), True), [[6.0, 0.0], [0.0, 4.0]], rtol=0)
    many = calls(fn, (np.array([[3.0, 4.0], [1.0, 1.0]]),), True)
    assert_allclose(many, [[[6.0, 0.0], [0.0, 4.0]], [[2.0, 0.0], [0.0, 1.0]]], rtol=0)
