"""Numeric calls bound to numpy memory: the same numbers as CasADi's own call, checked binding."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from controlarm.blocks._buffer import BoundFunction, BufferedFunction


def _fn():
    x = ca.SX.sym("x", 2)
    A = ca.SX.sym("A", 2, 2)
    return ca.Function("f", [x, A], [A @ x, ca.sumsqr(x) * A], ["x", "A"], ["y", "B"])


def test_buffered_function_equals_the_casadi_call():
    f = _fn()
    call = BufferedFunction(f)
    x = np.array([0.5, -2.0])
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    y, B = call(x, A)
    assert_allclose(y.ravel(), np.array(f(x, A)[0]).ravel(), rtol=1e-15)
    assert_allclose(B, np.array(f(x, A)[1]), rtol=1e-15)  # column-major handled
    y1 = call(x, A)[0]
    y1[:] = 99.0  # a copy: the next call is not affected
    assert_allclose(call(x, A)[0].ravel(), (A @ x), rtol=1e-15)
    (only_B,) = call(x, A, outputs=(1,))
    assert only_B.shape == (2, 2)


def test_bound_function_reads_and_writes_the_arrays_in_place():
    f = _fn()
    bound = BoundFunction(f)
    x, A, y, B = np.zeros(2), np.zeros((2, 2)), np.zeros(2), np.zeros((2, 2))
    for name, arr in (("x", x), ("A", A)):
        bound.arg(name, arr)
    bound.res("y", y)
    bound.res("B", B)
    x[:] = [1.0, 1.0]
    A[:] = [[1.0, 0.0], [0.0, 3.0]]  # symmetric here: layout does not matter
    bound.eval()
    assert_allclose(y, [1.0, 3.0], rtol=1e-15)
    assert_allclose(B, 2.0 * A, rtol=1e-15)


@pytest.mark.parametrize(
    "array",
    [np.zeros(3), np.zeros(2, dtype=np.float32), np.zeros((2, 2))[:, 0]],
    ids=["wrong size", "wrong dtype", "not contiguous"],
)
def test_a_wrong_array_is_refused_with_its_shape(array):
    bound = BoundFunction(_fn())
    with pytest.raises(ValueError, match=r"cannot bind input 0 of f \(2 values\)"):
        bound.arg("x", array)


def test_sparse_functions_are_refused():
    x = ca.SX.sym("x", 2)
    sparse = ca.Function("s", [x], [ca.diag(x)])
    with pytest.raises(ValueError, match="output o0 of s is not dense"):
        BufferedFunction(sparse)
