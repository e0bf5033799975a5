"""A large arm's NLP is ordered by approximate minimum degree with quasi-dense rows in MUMPS
(METIS's nested dissection of arm6's KKT system took minutes of symbolic factorisation);
the iterates are the same, the paper arm's NLPs keep MUMPS's own choice."""

from __future__ import annotations

import casadi as ca
import numpy as np

import controlarm.tune._ipopt as ipopt
import controlarm.tune._shooting as shooting
from controlarm.tune._nlp import build_nlp

from ._small import small


def _solvers(monkeypatch, split: bool):
    if split:
        monkeypatch.setattr(shooting, "_SPLIT_INSTRUCTIONS", 0)
    nlp = build_nlp(small())
    seen: list[dict] = []
    real = ca.nlpsol

    def recording(name, plugin, problem, opts):
        seen.append(dict(opts))
        return real(name, plugin, problem, opts)

    monkeypatch.setattr(ipopt.ca, "nlpsol", recording)
    solver, compiled = ipopt.ipopt_solver(nlp, max_iter=4, codegen=False)
    assert not compiled
    return nlp, solver, seen[-1]


def test_a_large_arms_nlp_is_ordered_by_qamd_with_the_same_iterates(monkeypatch):
    nlp, solver, opts = _solvers(monkeypatch, split=True)
    assert nlp.large
    assert opts["ipopt.mumps_pivot_order"] == 6  # QAMD
    x0 = nlp.coding.encode({"kp": (60.0,), "kd": (8.0,)})
    args = {"x0": x0, "lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": 0,
            "p": nlp.parameter(None, 1, 0.0)}  # fmt: skip
    qamd = np.array(solver(**args)["x"]).ravel()
    metis_opts = {k: v for k, v in opts.items() if k != "ipopt.mumps_pivot_order"}
    metis = ca.nlpsol("metis", "ipopt", nlp.nlp, metis_opts)
    np.testing.assert_allclose(qamd, np.array(metis(**args)["x"]).ravel(), rtol=1e-8)
    assert not np.allclose(qamd, x0)  # IPOPT moved: the comparison means something


def test_the_paper_arms_nlp_keeps_mumps_own_ordering(monkeypatch):
    nlp, _, opts = _solvers(monkeypatch, split=False)
    assert not nlp.large
    assert "ipopt.mumps_pivot_order" not in opts
