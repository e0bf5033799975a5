"""IPOPT for a tuning NLP: its functions compiled to C once (then cached), or evaluated
in CasADi's virtual machine when the C would be too large or there is no compiler.

An NLP whose scenarios are mapped with CasADi's ``"openmp"`` parallelisation is
compiled with ``-fopenmp`` (when the compiler takes it), so that the generated
``#pragma omp parallel for`` spreads the scenarios over the cores; the flags are
part of the code cache's key. Without the flag the pragma is ignored: the same
loop, serial, the same results.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import subprocess
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import casadi as ca
import numpy as np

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

__all__ = ["code_bytes", "compiled_evaluator", "ipopt_solver"]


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
    if getattr(nlp, "large", False):  # quasi-dense rows detected: see _AMD_ROWS
        opts["ipopt.mumps_pivot_order"] = _QAMD
    elif _AMD_ROWS is not None and nlp.nlp["g"].numel() >= _AMD_ROWS:
        opts["ipopt.mumps_pivot_order"] = 0  # approximate minimum degree: see _AMD_ROWS
    if callback is not None:
        opts["iteration_callback"] = callback
    if codegen is False or (codegen is None and find_compiler() is None):
        return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False

    fis = getattr(getattr(nlp, "coding", None), "fis", None) is not None  # see _FIS_OPTIMIZED_CODE
    # the option that decides which derivatives are generated (no exact Hessian)
    derivatives: dict[str, Any] = {
        "ipopt.hessian_approximation": opts["ipopt.hessian_approximation"]
    }

    def source() -> str:  # CasADi's derivatives of the NLP, as C (slow: hence the key)
        solver = ca.nlpsol("tune", "ipopt", nlp.nlp, derivatives)
        if SHARED_JACOBIAN:
            src = generated_source(lambda f: _write_library(f, solver, nlp.nlp))
        else:  # CasADi's own functions, without its comments (a robust URDF NLP's were
            # 20 of its 46 MB: each operation's index list written out); the same code
            src = generated_source(lambda f: solver.generate_dependencies(f, {"verbose": False}))
        if len(src) > _LARGE_NLP and not (fis and code_bytes(src) <= _FIS_OPTIMIZED_CODE):
            raise _LargeSourceError(src)
        return src

    # keyed by the NLP itself (its serialised expression graph, quick), so that a
    # cached problem skips building the derivatives as well as compiling them
    problem = ca.Function("nlp", [nlp.nlp["x"], nlp.nlp["p"]], [nlp.nlp["f"], nlp.nlp["g"]])
    library = _LIBRARY if SHARED_JACOBIAN else ""
    key = ca.CasadiMeta.version() + repr(derivatives) + library + problem.serialize()
    extra = _parallel_flags(problem)
    try:
        lib = compiled_or_none(
            lambda: compile_keyed("tune_nlp", key, source, (*_FLAGS_NLP, *extra))
        )
    except _LargeSourceError as exc:
        big = exc.source
        # a large NLP (a 6-joint URDF arm's, say: gcc -O1 takes many minutes on it):
        # without optimisation, and with more than SOURCE_LIMIT of code not at all (the
        # virtual machine); its constant arrays (the Jacobian's sparsity pattern, the
        # inputs over the window: most of a robust URDF NLP's) are data gcc reads fast
        size, code = len(big), code_bytes(big)
        if code > SOURCE_LIMIT:
            warnings.warn(
                f"controlarm: the tuning NLP is {code / 2**20:.1f} MB of C code, too large to "
                f"compile (SOURCE_LIMIT {SOURCE_LIMIT / 2**20:.0f} MB); IPOPT evaluates it "
                "in the CasADi virtual machine (slower per iteration, no compile)",
                CodegenWarning,
                stacklevel=2,
            )
            return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False
        notice = (
            f"controlarm: compiling the tuning NLP ({size / 2**20:.1f} MB of C, of which "
            f"{code / 2**20:.1f} MB code, -O0); this is done once, then cached"
        )
        lib = compiled_or_none(
            lambda: compile_keyed(
                "tune_nlp", key, lambda: big, (*_LARGE_FLAGS_NLP, *extra), notice=notice
            )
        )
    if lib is None:  # the cache cannot be written: the virtual machine
        return ca.nlpsol("tune", "ipopt", nlp.nlp, opts), False
    if SHARED_JACOBIAN:
        return _library_solver(str(lib), opts), True
    return ca.nlpsol("tune", "ipopt", str(lib), opts), True


SHARED_JACOBIAN = False
"""Whether the compiled NLP gives IPOPT the objective's gradient and the constraints'
Jacobian from one evaluation (``nlp_fg_jac``, :func:`_write_library`) instead of CasADi's
``nlp_grad_f`` and ``nlp_jac_g``. Off by default: it saves the gradient's reverse sweep
(the paper's PD: 232 ms per point against 227 + 62 ms, a fifth of an iteration's
functions) and gives the same derivatives to rounding, but rounding is enough to move
IPOPT's path where a solve is long: in a whole default run (2026-12-18, cold cache, load
7-9) the PD, PID, quintic PID and pd_gc went the same way as before, while the fuzzy PD's
first solve ended in another local optimum (171 iterations, objective 0.31165, worst
settling 0.795 s, against 138, 0.312 and 0.734 s), and its robust settling went from
0.81 to 0.94 s. To be the default once a result no longer hangs on which of two equal
gradients IPOPT is given (several local starts for the fuzzy PD, say)."""

_LIBRARY = "nlp_fg_jac 1"
"""What the compiled library holds beyond CasADi's own functions (part of the cache key):
``nlp_fg_jac``, the objective's gradient and the constraints' Jacobian from one forward
sweep (:func:`_write_library`)."""


def _write_library(filename: str, solver: ca.Function, nlp: dict) -> None:
    """Write the NLP's library: the functions IPOPT's interface loads from a library
    (``nlp``, ``nlp_f``, ``nlp_g``, ``nlp_grad``) and ``nlp_fg_jac``, which replaces
    CasADi's ``nlp_grad_f`` (reverse mode through the whole window) and ``nlp_jac_g``
    (forward mode, a direction per variable): the forward sweep of the Jacobian of
    ``[f; g]`` gives the gradient as one more row, at no measurable cost, where the
    reverse sweep cost a quarter to a half of the Jacobian again (the paper's PD, one
    scenario, -O1 at load 6: ``nlp_fg_jac`` 232 ms, ``nlp_jac_g`` 227 ms and
    ``nlp_grad_f`` 62 ms; the iterates the same to 4e-10 after 41 iterations). Without
    CasADi's comments: a robust URDF NLP's were 20 of its 46 MB (each operation's index
    list written out); the same code."""
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    jac = ca.jacobian(ca.vertcat(f, g), x)
    fg_jac = ca.Function(
        "nlp_fg_jac",
        [x, p],
        [f, g, jac[0, :].T, jac[1:, :]],
        ["x", "p"],
        ["f", "g", "grad_f_x", "jac_g_x"],
    )
    gen = ca.CodeGenerator(filename, {"with_header": False, "verbose": False})
    gen.add(ca.Function("nlp", [x, p], [f, g], ["x", "p"], ["f", "g"]))
    for name in ("nlp_f", "nlp_g", "nlp_grad"):
        gen.add(solver.get_function(name))
    gen.add(fg_jac)
    gen.generate()


def _library_solver(lib: str, opts: dict[str, Any]) -> ca.Function:
    """IPOPT on a compiled library, its ``grad_f`` and ``jac_g`` the two halves of one
    ``nlp_fg_jac`` evaluation (IPOPT asks for both at each iterate: the second is read
    from the first's result). The callbacks are kept alive with the solver."""
    shared = _SharedJacobian(ca.external("nlp_fg_jac", lib))
    parts = (_JacobianPart(shared, "grad_f"), _JacobianPart(shared, "jac_g"))
    solver = ca.nlpsol("tune", "ipopt", lib, opts | {"grad_f": parts[0], "jac_g": parts[1]})
    solver._controlarm_callbacks = parts  # type: ignore[attr-defined]  # held by reference only
    return solver


class _SharedJacobian:
    """``nlp_fg_jac`` at the last point asked for: evaluated once per point."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self.key: tuple[bytes, bytes] | None = None
        self.value: list[ca.DM] = []

    def at(self, x: ca.DM, p: ca.DM) -> list[ca.DM]:
        key = (np.asarray(x).tobytes(), np.asarray(p).tobytes())
        if key != self.key:
            self.key = None  # a failed evaluation leaves nothing behind
            self.value = self.fn.call([x, p])
            self.key = key
        return self.value


class _JacobianPart(ca.Callback):
    """``(x, p) -> (f, grad_f)`` or ``(x, p) -> (g, jac_g)``, read from the shared
    evaluation."""

    _OUT: ClassVar[dict[str, tuple[tuple[int, int], tuple[str, str]]]] = {
        "grad_f": ((0, 2), ("f", "grad_f_x")),
        "jac_g": ((1, 3), ("g", "jac_g_x")),
    }

    def __init__(self, shared: _SharedJacobian, part: str):
        ca.Callback.__init__(self)
        self.shared = shared
        self.idx, self.names = self._OUT[part]
        self.construct(f"nlp_{part}_shared", {})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 2

    def get_name_in(self, i: int) -> str:
        return ("x", "p")[i]

    def get_name_out(self, i: int) -> str:
        return self.names[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self.shared.fn.sparsity_in(i)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.shared.fn.sparsity_out(self.idx[i])

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        out = self.shared.at(arg[0], arg[1])
        return [out[self.idx[0]], out[self.idx[1]]]


_LARGE_NLP = 8 * 2**20
"""C source above this size (bytes; written without comments) is compiled without
optimisation (``-O0``)."""
_FIS_OPTIMIZED_CODE = 12 * 2**20
"""A FIS tuning's NLP (the fuzzy PD's MFs and rules free) is compiled at ``-O1`` up to
this much code (:func:`code_bytes`) whatever its C's size. Its Jacobian's forward sweep
has a direction per variable (32 against the scaling gains' 9), so its C is 11.6 MB
(9.3 MB code) against 3.8: at ``-O0`` an IPOPT iteration cost 6.1 s (load 3.5) against
2.1-2.6 s at ``-O1`` at load 8, ``nlp_jac_g`` 3.45 s against 1.1-1.4 s, and ``nlp_f``
76 ms against 17-21 ms; gcc -O1 took 321 s on it once (load 9), then cached (2026-12-18).
Other NLPs keep ``_LARGE_NLP``."""
_AMD_ROWS: int | None = None
"""From this many constraint rows on (None: never), MUMPS orders IPOPT's KKT system by
approximate minimum degree. Its automatic choice (METIS here) orders the system of
thousands of envelope rows, each on every gain, into a factor that costs ~3x more to
build and solve with: IPOPT's own time per iteration on the paper's PD, 54 -> 20 ms with
one scenario (6015 rows), 236 -> 79 ms with three, the first 15 iterates the same up to
rounding (2000 is the threshold measured). Off by default: in a whole default run the
robust PD's solves then took another path (round 1 ended at objective 13.97 instead of
9.45) and were slower end to end; to be compared on whole runs before it is the default.
A large arm's NLP (:attr:`~._nlp.ShootingNLP.large`, the URDF arms) is always ordered by
:data:`_QAMD`: with four scenarios METIS's symbolic factorisation of arm6's system ran for
more than 10 minutes before the first iterate; on one scenario (arm6 PD, 98530 rows)
MUMPS's analysis took 27.9 s of CPU with METIS, 3.9 s with AMD and 0.17 s with QAMD, and
5 iterations of arm6 pd_gc 37 s of CPU with METIS, 15-16.5 s with AMD, 11.7 s with QAMD
(of which 11-12 s the constraint Jacobian), the iterates equal to rounding."""
_QAMD = 6
"""MUMPS's ``ICNTL(7)`` for approximate minimum degree with quasi-dense row detection: the
rows of a dense Jacobian block (each envelope row on every gain) are ordered last."""
_FLAGS_NLP = ("-O1", "-shared", "-fPIC")
_LARGE_FLAGS_NLP = ("-O0", "-shared", "-fPIC")
_OPENMP_FLAG = "-fopenmp"


def _parallel_flags(problem: ca.Function) -> tuple[str, ...]:
    """``("-fopenmp",)`` when ``problem`` calls an ``"openmp"`` map (CasADi's ``OmpMap``:
    its derivatives are maps of the same kind) and the compiler builds OpenMP code; else
    ``()``, and the map's loop runs serially."""
    if not any(f.class_name() == "OmpMap" for f in problem.find_functions()):
        return ()
    return (_OPENMP_FLAG,) if _compiler_takes_openmp() and _openmp_runtime_held() else ()


@functools.cache
def _openmp_runtime_held() -> bool:
    """Load the OpenMP runtime (libgomp) once for the whole process, so that freeing a
    solver (its library unloaded) never unloads the runtime under its idle worker threads
    (a segmentation fault, seen at exit); False if it cannot be found."""
    name = ctypes.util.find_library("gomp")
    if name is None:
        return False
    try:
        _HELD.append(ctypes.CDLL(name, mode=ctypes.RTLD_GLOBAL))
    except OSError:
        return False
    return True


_HELD: list[ctypes.CDLL] = []


@functools.cache
def _compiler_takes_openmp() -> bool:
    """Whether the C compiler builds and links a shared library with ``-fopenmp``
    (gcc does; Apple's clang without libomp does not). Once per process."""
    cc = find_compiler()
    if cc is None:
        return False
    code = "#include <omp.h>\nint f(void) { return omp_get_max_threads(); }\n"
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp, "omp.c")
        src.write_text(code)
        cmd = [cc, *_FLAGS_NLP, _OPENMP_FLAG, str(src), "-o", str(Path(tmp, "omp.so"))]
        try:
            proc = subprocess.run(cmd, capture_output=True, check=False, timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            return False
    return proc.returncode == 0


def code_bytes(source: str) -> int:
    """The bytes of ``source`` that are code: without its constant arrays (CasADi writes
    each as ``static const casadi_<type> name[n] =`` and its values on the lines up to
    the one that ends in ``};``)."""
    total, data = 0, False
    for line in source.splitlines(keepends=True):
        if data or (line.startswith("static const casadi_") and "=" in line):
            data = not line.rstrip().endswith("};")  # in an array until its "};"
        else:
            total += len(line)
    return total


class _LargeSourceError(Exception):
    """The NLP's C is large: compile it with other flags, or not at all."""

    def __init__(self, source: str):
        super().__init__(f"{len(source)} bytes of C")
        self.source = source


def compiled_evaluator(nlp: ShootingNLP, samples: int, codegen: bool | None) -> ca.Function:
    """``evaluate`` mapped over ``samples`` points, compiled when possible."""
    mapped = nlp.evaluate.map("evaluate_many", "serial", samples, [1], [], {})
    return compile_function(mapped, enabled=codegen)
