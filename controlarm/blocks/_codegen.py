"""Generated C code for CasADi functions, compiled once and cached on disk by content.

Where a C compiler is on the ``PATH`` (``cc``, ``gcc`` or ``clang``), a
function is written out as C with :class:`casadi.CodeGenerator` (with its
Jacobian when asked, so that CVODES and IPOPT get compiled derivatives too),
compiled into a shared library named after the SHA-256 of the source and the
compiler flags, and loaded with :func:`casadi.external`. A second run finds
the library and does not compile again. Without a compiler the function is
returned unchanged (the CasADi virtual machine) after a one-line notice.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

__all__ = [
    "CodegenWarning",
    "cache_dir",
    "compile_function",
    "compile_source",
    "find_compiler",
    "generated_source",
]

CACHE_DIR = Path.home() / ".cache" / "controlarm"
"""Where compiled libraries are kept (tests may point it elsewhere)."""

_DEFAULT_FLAGS = ("-O1", "-shared", "-fPIC")
_loaded: dict[str, ca.Function] = {}
_notified = False


class CodegenWarning(RuntimeWarning):
    """No C compiler was found; the CasADi virtual machine is used instead."""


def find_compiler() -> str | None:
    """Path of a C compiler on the PATH, or None."""
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def cache_dir() -> Path:
    """The directory of compiled libraries (created on demand)."""
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    return CACHE_DIR


def generated_source(write) -> str:
    """Run ``write(filename)`` (a CasADi code generator) in a scratch directory; the C text."""
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            write("generated.c")
            return Path(tmp, "generated.c").read_text()
        finally:
            os.chdir(cwd)


def _source(fn: ca.Function, with_jacobian: bool) -> str:
    def write(filename: str) -> None:
        cg = ca.CodeGenerator(filename, {"with_header": False})
        cg.add(fn)
        if with_jacobian:
            cg.add(fn.jacobian())
        cg.generate()

    return generated_source(write)


def compile_source(name: str, src: str, flags: tuple[str, ...] = _DEFAULT_FLAGS) -> Path:
    """Compile C source into a shared library cached by content; its path.

    Raises ``RuntimeError`` when there is no compiler or compilation fails.
    """
    return compile_keyed(name, src, lambda: src, flags)


def compile_keyed(name: str, key: str, source, flags: tuple[str, ...] = _DEFAULT_FLAGS) -> Path:
    """Like :func:`compile_source`, cached by ``key``: any text that
    determines the source. ``source()`` makes the C text and is called only
    when the library is not in the cache, so a hit costs neither code
    generation nor what precedes it."""
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc, gcc, clang) is on the PATH")
    key = hashlib.sha256("\0".join([key, cc, *flags]).encode()).hexdigest()[:24]
    lib = cache_dir() / f"{name}_{key}.so"
    if not lib.exists():
        src = source()
        with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
            c_file = Path(tmp, f"{name}.c")
            c_file.write_text(src)
            out = Path(tmp, lib.name)
            proc = subprocess.run(
                [cc, *flags, str(c_file), "-o", str(out), "-lm"],
                capture_output=True,
                text=True,
                check=False,
            )
            if proc.returncode != 0:
                raise RuntimeError(
                    f"compiling {name} failed ({cc} exit {proc.returncode}): "
                    f"{proc.stderr.strip()[:500]}"
                )
            os.replace(out, lib)  # atomic: a concurrent run sees all or nothing
    return lib


def compile_function(
    fn: ca.Function,
    *,
    with_jacobian: bool = False,
    flags: tuple[str, ...] = _DEFAULT_FLAGS,
    enabled: bool | None = None,
) -> ca.Function:
    """Return ``fn`` as compiled C (cached on disk), or ``fn`` itself without a compiler.

    Parameters
    ----------
    fn : casadi.Function
        An SX or MX function (no integrators inside).
    with_jacobian : bool
        Also compile ``fn.jacobian()``, for solvers that differentiate ``fn``.
    flags : tuple of str
        Compiler flags; part of the cache key.
    enabled : bool, optional
        False: never compile. None (default): compile when a compiler exists.
        True: compile, and fail if there is no compiler.
    """
    global _notified
    if enabled is False:
        return fn
    cc = find_compiler()
    if cc is None:
        if enabled:
            raise RuntimeError("codegen=True but no C compiler (cc, gcc, clang) is on the PATH")
        if not _notified:
            warnings.warn(
                "controlarm: no C compiler found; using the CasADi virtual machine "
                "(slower, same results)",
                CodegenWarning,
                stacklevel=3,
            )
            _notified = True
        return fn
    lib = compile_source(fn.name(), _source(fn, with_jacobian), flags)
    if str(lib) in _loaded:
        return _loaded[str(lib)]
    ext = ca.external(fn.name(), str(lib))
    _loaded[str(lib)] = ext
    return ext
