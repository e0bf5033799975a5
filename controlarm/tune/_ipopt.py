"""IPOPT for a tuning NLP: its functions compiled to C once (then cached), or evaluated
in CasADi's virtual machine when the C would be too large or there is no compiler."""

from __future__ import annotations

import warnings
from typing import Any

import casadi as ca

from ..blocks._codegen import (
    SOURCE_LIMIT,
    CodegenWarning,
    compile_function,
    compile_keyed,
    compiled_or_none,
    find_compiler,
    generated_source,
)
from ._nlp import ShootingNLP

__all__ = ["compiled_evaluator", "ipopt_solver"]


def ipopt_solver(
    nlp: ShootingNLP, *, max_iter: int, codegen: bool | None, callback: Any = None
) -> tuple[ca.Function, bool]:
    """IPOPT for the NLP, its functions compiled to C when possible; (solver, compiled)."""
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.max_iter": int(max_iter),
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.tol": 1e-6,
        "ipopt.acceptable_tol": 1e-4,
        "ipopt.sb": "yes",
        "show_eval_warnings": False,  # an unstable trial point is rejected by the line search
    }
    if callback is not None:
        opts["iteration_callback"] = callback
    if codegen is False or (codegen is None and find_compiler() is None):
        return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False

    # the option that decides which derivatives are generated (no exact Hessian)
    derivatives: dict[str, Any] = {
        "ipopt.hessian_approximation": opts["ipopt.hessian_approximation"]
    }

    def source() -> str:  # CasADi's derivatives of the NLP, as C (slow: hence the key)
        solver = ca.nlpsol("tune", "ipopt", nlp.nlp, derivatives)
        src = generated_source(solver.generate_dependencies)
        if len(src) > _LARGE_NLP:
            raise _LargeSourceError(src)
        return src

    # keyed by the NLP itself (its serialised expression graph, quick), so that a
    # cached problem skips building the derivatives as well as compiling them
    problem = ca.Function("nlp", [nlp.nlp["x"], nlp.nlp["p"]], [nlp.nlp["f"], nlp.nlp["g"]])
    key = ca.CasadiMeta.version() + repr(derivatives) + problem.serialize()
    try:
        lib = compiled_or_none(lambda: compile_keyed("tune_nlp", key, source))
    except _LargeSourceError as exc:
        big = exc.source
        # a large NLP (a 6-joint URDF arm's, say: gcc -O1 takes many minutes on it):
        # without optimisation, and above SOURCE_LIMIT not at all (the virtual machine)
        size = len(big)
        if size > SOURCE_LIMIT:
            warnings.warn(
                f"controlarm: the tuning NLP is {size / 2**20:.1f} MB of C, too large to "
                f"compile (SOURCE_LIMIT {SOURCE_LIMIT / 2**20:.0f} MB); IPOPT evaluates it "
                "in the CasADi virtual machine (slower per iteration, no compile)",
                CodegenWarning,
                stacklevel=2,
            )
            return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False
        notice = (
            f"controlarm: compiling the tuning NLP ({size / 2**20:.1f} MB of C, -O0); this "
            "is done once, then cached"
        )
        lib = compiled_or_none(
            lambda: compile_keyed("tune_nlp", key, lambda: big, _LARGE_FLAGS_NLP, notice=notice)
        )
    if lib is None:  # the cache cannot be written: the virtual machine
        return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False
    return ca.nlpsol("tune", "ipopt", str(lib), opts), True


_LARGE_NLP = 12 * 2**20
"""C source above this size (bytes) is compiled without optimisation (``-O0``)."""
_LARGE_FLAGS_NLP = ("-O0", "-shared", "-fPIC")


class _LargeSourceError(Exception):
    """The NLP's C is large: compile it with other flags, or not at all."""

    def __init__(self, source: str):
        super().__init__(f"{len(source)} bytes of C")
        self.source = source


def compiled_evaluator(nlp: ShootingNLP, samples: int, codegen: bool | None) -> ca.Function:
    """``evaluate`` mapped over ``samples`` points, compiled when possible."""
    mapped = nlp.evaluate.map("evaluate_many", "serial", samples, [1], [], {})
    return compile_function(mapped, enabled=codegen)
