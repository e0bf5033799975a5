"""IPOPT on a compiled NLP: an OpenMP scenario map built with -fopenmp, and the MUMPS
ordering of large KKT systems, against the optimum derived by hand."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from controlarm.blocks._codegen import find_compiler
from controlarm.tune import _ipopt

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _toy(parallel: str, rows: int = 1):
    """min over x of sum_k |x - a_k|^2 subject to x0 + x1 <= 1 (and ``rows - 1`` looser bounds):
    the scenarios' centres a_k are the columns of p, mapped with ``parallel``. By hand:
    the mean of the a_k, projected onto the half-plane x0 + x1 <= 1."""
    x, th = ca.MX.sym("x", 2), ca.MX.sym("theta", 2)
    scenario = ca.Function("scenario", [x, th], [ca.sumsqr(x - th)])
    K = 3
    p = ca.MX.sym("p", 2, K)
    J = scenario.map(K, parallel)(x, p)
    g = x[0] + x[1] - 1.0 - 0.01 * ca.DM(np.arange(rows))  # the first one binds
    nlp = {"x": x, "p": ca.vec(p), "f": ca.sum2(J), "g": g}
    return SimpleNamespace(nlp=nlp), ca.Function("nlp", [x, nlp["p"]], [nlp["f"], g])


def _by_hand(a: np.ndarray) -> np.ndarray:
    m = a.mean(axis=1)
    excess = m.sum() - 1.0
    return m - max(excess, 0.0) / 2.0  # the projection along the normal (1, 1)


A = np.array([[0.9, 1.4, 0.7], [0.8, 0.3, 1.1]])  # mean (1.0, 0.733): the bound is active


@pytest.mark.parametrize("parallel", ["openmp", "serial"])
def test_a_mapped_nlp_compiles_and_meets_the_optimum_by_hand(parallel):
    nlp, problem = _toy(parallel)
    flags = _ipopt._parallel_flags(problem)
    if parallel == "openmp" and _ipopt._compiler_takes_openmp():
        assert flags == ("-fopenmp",)
    else:
        assert flags == ()
    solver, compiled = _ipopt.ipopt_solver(nlp, max_iter=50, codegen=None)
    assert compiled
    sol = solver(x0=[0.0, 0.0], p=A.ravel(order="F"), lbg=-np.inf, ubg=0.0)
    assert solver.stats()["success"]
    np.testing.assert_allclose(sol["x"].full().ravel(), _by_hand(A), atol=1e-6)


def test_a_large_kkt_system_is_ordered_by_minimum_degree_and_meets_the_optimum(monkeypatch):
    monkeypatch.setattr(_ipopt, "_AMD_ROWS", 2000)  # opted in (off by default)
    nlp, _ = _toy("serial", rows=_ipopt._AMD_ROWS)
    seen: list[dict] = []
    nlpsol = ca.nlpsol

    def spy(name, plugin, what, opts=None):
        seen.append(dict(opts or {}))
        return nlpsol(name, plugin, what, opts)

    monkeypatch.setattr(ca, "nlpsol", spy)
    solver, _ = _ipopt.ipopt_solver(nlp, max_iter=50, codegen=None)
    assert seen[-1]["ipopt.mumps_pivot_order"] == 0
    small, _ = _toy("serial")
    _ipopt.ipopt_solver(small, max_iter=50, codegen=None)
    assert "ipopt.mumps_pivot_order" not in seen[-1]  # IPOPT's default below _AMD_ROWS
    sol = solver(x0=[0.0, 0.0], p=A.ravel(order="F"), lbg=-np.inf, ubg=0.0)
    assert solver.stats()["success"]
    np.testing.assert_allclose(sol["x"].full().ravel(), _by_hand(A), atol=1e-6)


def test_code_bytes_leave_out_the_constant_arrays():
    """What decides the virtual machine is code: CasADi's constant arrays (a robust URDF
    NLP's sparsity patterns, most of its C) are counted out, here of a generated file."""
    from controlarm.blocks._codegen import generated_source
    from controlarm.tune._ipopt import code_bytes

    x = ca.MX.sym("x", 300)
    f = ca.Function("f", [x], [ca.sin(x) * ca.DM(np.arange(300.0))])
    src = generated_source(lambda name: f.generate(name, {"verbose": False}))
    lines = src.splitlines(keepends=True)
    starts = [k for k, line in enumerate(lines) if line.startswith("static const casadi_")]
    assert len(starts) >= 2  # a sparsity pattern and the constant vector (many lines)
    # the code alone: the arrays' lines (each from its declaration to its "};") by hand
    data = set()
    for k in starts:
        j = k
        while not lines[j].rstrip().endswith("};"):
            j += 1
        data |= set(range(k, j + 1))
    assert max(len(data) - len(starts), 0) > 10  # the vector spans many lines
    code = "".join(line for k, line in enumerate(lines) if k not in data)
    assert code_bytes(src) == len(code)
    assert " 299.};" in src
    assert " 299.};" not in code


def test_the_compiled_gradient_and_jacobian_are_one_evaluation_equal_to_casadis_own(
    monkeypatch,
):
    """The library's ``nlp_fg_jac`` gives IPOPT the objective's gradient and the constraints'
    Jacobian from one evaluation per point; both equal CasADi's own derivatives (the
    virtual machine's ``nlp_grad_f``/``nlp_jac_g``) and the solve ends at the optimum by
    hand."""
    monkeypatch.setattr(_ipopt, "SHARED_JACOBIAN", True)  # opted in (off by default)
    nlp, _ = _toy("serial", rows=4)
    solver, compiled = _ipopt.ipopt_solver(nlp, max_iter=50, codegen=None)
    assert compiled
    grad_f, jac_g = solver._controlarm_callbacks
    own = ca.nlpsol("own", "ipopt", nlp.nlp, {"ipopt.hessian_approximation": "limited-memory"})
    x, p = ca.DM([0.3, -0.2]), ca.DM(A.ravel(order="F"))
    shared, evaluations = grad_f.shared, []
    real = shared.fn

    class Counted:  # the library's function, its evaluations counted
        def call(self, args):
            evaluations.append(1)
            return real.call(args)

    shared.fn = Counted()
    f, gf = grad_f(x, p)
    g, jg = jac_g(x, p)
    assert len(evaluations) == 1  # the second half is read from the first's result
    f_own, gf_own = own.get_function("nlp_grad_f")(x, p)
    g_own, jg_own = own.get_function("nlp_jac_g")(x, p)
    np.testing.assert_allclose(float(f), float(f_own), rtol=1e-15)
    np.testing.assert_allclose(gf.full(), gf_own.full(), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(g.full(), g_own.full(), rtol=1e-15)
    np.testing.assert_allclose(jg.full(), jg_own.full(), rtol=1e-15)
    jac_g(x + 0.1, p)
    assert len(evaluations) == 2  # another point: evaluated again
    shared.fn = real
    sol = solver(x0=[0.0, 0.0], p=A.ravel(order="F"), lbg=-np.inf, ubg=0.0)
    assert solver.stats()["success"]
    np.testing.assert_allclose(sol["x"].full().ravel(), _by_hand(A), atol=1e-6)
