"""Generated C code for CasADi functions, compiled once and cached on disk by content.

Where a C compiler is on the ``PATH`` (``cc``, ``gcc`` or ``clang``), a
function is written out as C with :class:`casadi.CodeGenerator` (with its
Jacobian when asked, so that CVODES and IPOPT get compiled derivatives too),
compiled into a shared library named after the SHA-256 of the source and the
compiler flags, and loaded with :func:`casadi.external`. A second run finds
the library and does not compile again. Without a compiler the function is
returned unchanged (the CasADi virtual machine) after a one-line notice.

The cache says the truth about what it holds: each library has a sidecar
``.sha256`` with the checksum of its bytes, written after a complete build;
a library whose checksum does not match (cut short, overwritten, a build
killed midway) is rebuilt, never loaded. When the cache cannot be written
(a read-only HOME, a full disk) the function runs on the CasADi virtual
machine after a one-line :class:`CodegenWarning`. The cache is kept within
:data:`CACHE_LIMIT` bytes, least recently used libraries first out, and
:func:`clear_cache` empties it.

Size: a function with more live values than :data:`OPTIMIZE_LIMIT` is compiled
without optimisation (the compiler's time, not the code's, is what grows with
a long arm), with a one-line :class:`CodegenNotice` while it builds; C source
above :data:`SOURCE_LIMIT` is not compiled at all and the virtual machine runs
it, after a one-line :class:`CodegenWarning`.

Callers that cannot wait for a long build (the first simulation of a long
arm) use :func:`~controlarm.blocks._background.compile_lazily`: the virtual
machine at once, the same library built in the background into this cache.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import casadi as ca

__all__ = [
    "CACHE_LIMIT",
    "OPTIMIZE_LIMIT",
    "SOURCE_LIMIT",
    "CodegenNotice",
    "CodegenWarning",
    "cache_dir",
    "clear_cache",
    "compile_function",
    "compile_functions",
    "compile_source",
    "find_compiler",
    "generated_source",
]

CACHE_DIR = Path.home() / ".cache" / "controlarm"
"""Where compiled libraries are kept (tests may point it elsewhere)."""

CACHE_LIMIT = 512 * 2**20
"""Largest total size of the cached libraries, bytes; beyond it the least
recently used ones are removed after a build."""

OPTIMIZE_LIMIT = 2000
"""A function whose evaluation needs more work variables than this (CasADi's
``sz_w``, of the function or its Jacobian: how many values are live at once) is
compiled without optimisation (``-O0``). The C compiler's register allocation
grows much faster than linearly with that number on the long straight-line
functions CasADi generates, while the code it gives is barely slower; a batch
stack of small systems stays below it, optimised."""

SOURCE_LIMIT = 16 * 2**20
"""C source larger than this (bytes) is not compiled at all: the function runs
on the CasADi virtual machine after a one-line :class:`CodegenWarning`."""

_DEFAULT_FLAGS = ("-O1", "-shared", "-fPIC")
_LARGE_FLAGS = ("-O0", "-shared", "-fPIC")
_BUILD_PREFIX = "build-"  # scratch directories of builds under way
_STALE = 3600.0  # a build directory this old (s) was left by a killed build
_loaded: dict[str, ca.Function] = {}
_notified = False
_unwritable_notified = False


class CodegenWarning(RuntimeWarning):
    """No C compiler was found, or the cache cannot be written: the CasADi
    virtual machine is used instead (same results, slower)."""


class CodegenNotice(UserWarning):
    """A large function is being compiled now (once; cached afterwards). Nothing
    is wrong: the notice says why the first run takes longer."""


class CacheUnwritableError(OSError):
    """The code cache cannot be written (read-only, full, not a directory)."""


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


def clear_cache() -> int:
    """Remove every compiled library (and leftovers of builds) from the cache; bytes freed."""
    freed = 0
    if not CACHE_DIR.is_dir():
        return 0
    for path in CACHE_DIR.iterdir():
        try:
            if path.is_dir():
                freed += sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
                shutil.rmtree(path, ignore_errors=True)
            elif path.suffix in (".so", ".sha256", ".lock", ".failed") or path.name.endswith(
                ".tmp"
            ):
                freed += path.stat().st_size
                path.unlink()
        except OSError:
            continue
    _loaded.clear()
    return freed


def _forget(lib: Path) -> None:
    """Drop the loaded functions of ``lib`` (one, or several by ``"<lib>:<name>"``)."""
    for key in [k for k in _loaded if k == str(lib) or k.startswith(f"{lib}:")]:
        del _loaded[key]


def _checksum(lib: Path) -> str:
    return hashlib.sha256(lib.read_bytes()).hexdigest()


def _valid(lib: Path) -> bool:
    """Whether ``lib`` is a complete build: its checksum is the one written after it."""
    try:
        expected = lib.with_suffix(".sha256").read_text().strip()
        return lib.stat().st_size > 0 and _checksum(lib) == expected
    except OSError:
        return False


def _tidy(directory: Path, keep: Path) -> None:
    """Remove leftovers of killed builds and keep the cache within :data:`CACHE_LIMIT`."""
    now = time.time()
    libs = []
    for path in directory.iterdir():
        try:
            st = path.stat()
            if (
                path.is_dir()
                and path.name.startswith(_BUILD_PREFIX)
                and now - st.st_mtime > _STALE
            ):
                shutil.rmtree(path, ignore_errors=True)
            elif path.suffix == ".so":
                libs.append((st.st_atime, st.st_size, path))
        except OSError:
            continue
    total = sum(size for _, size, _ in libs)
    for _, size, path in sorted(libs):  # least recently used first
        if total <= CACHE_LIMIT:
            break
        if path == keep:
            continue
        for p in (path, path.with_suffix(".sha256")):
            p.unlink(missing_ok=True)
        _forget(path)
        total -= size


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


def _source_of(fns: list[ca.Function]) -> str:
    def write(filename: str) -> None:
        cg = ca.CodeGenerator(filename, {"with_header": False})
        for f in fns:
            cg.add(f)
        cg.generate()

    return generated_source(write)


def compile_source(
    name: str, src: str, flags: tuple[str, ...] = _DEFAULT_FLAGS, *, notice: str | None = None
) -> Path:
    """Compile C source into a shared library cached by content; its path.

    Raises ``RuntimeError`` when there is no compiler or compilation fails.
    """
    return compile_keyed(name, src, lambda: src, flags, notice=notice)


def compile_keyed(
    name: str,
    key: str,
    source,
    flags: tuple[str, ...] = _DEFAULT_FLAGS,
    *,
    notice: str | None = None,
) -> Path:
    """Like :func:`compile_source`, cached by ``key``: any text that
    determines the source. ``source()`` makes the C text and is called only
    when the library is not in the cache, so a hit costs neither code
    generation nor what precedes it. ``notice``: a :class:`CodegenNotice`
    issued when, and only when, the library is built."""
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc, gcc, clang) is on the PATH")
    lib = library_path(name, key, cc, flags)
    directory = lib.parent
    if _valid(lib):
        with contextlib.suppress(OSError):  # used now (atime): evicted last; mtime kept
            os.utime(lib, ns=(time.time_ns(), lib.stat().st_mtime_ns))
        return lib
    _forget(lib)  # a damaged or missing entry: build it (again)
    src = source()
    if notice:
        warnings.warn(notice, CodegenNotice, stacklevel=4)
    try:
        with tempfile.TemporaryDirectory(dir=directory, prefix=_BUILD_PREFIX) as tmp:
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
            digest = Path(tmp, lib.with_suffix(".sha256").name)
            digest.write_text(_checksum(out))
            # library first, then its checksum: a reader never trusts a partial pair
            os.replace(out, lib)
            os.replace(digest, lib.with_suffix(".sha256"))
    except OSError as exc:
        msg = f"the code cache {directory} cannot be written: {exc}"
        raise CacheUnwritableError(msg) from None
    _tidy(directory, keep=lib)
    return lib


def library_path(name: str, key: str, cc: str, flags: tuple[str, ...]) -> Path:
    """Where the library of ``name`` built from ``key`` (its source) by ``cc`` with
    ``flags`` lives in the cache (created on demand; :class:`CacheUnwritableError`
    when it cannot be)."""
    digest = hashlib.sha256("\0".join([key, cc, *flags]).encode()).hexdigest()[:24]
    try:
        directory = cache_dir()
    except OSError as exc:
        msg = f"the code cache {CACHE_DIR} cannot be created: {exc}"
        raise CacheUnwritableError(msg) from None
    return directory / f"{name}_{digest}.so"


def plan_build(
    fn: ca.Function,
    with_jacobian: bool,
    flags: tuple[str, ...] = _DEFAULT_FLAGS,
    enabled: bool | None = None,
) -> tuple[str, tuple[str, ...], str | None] | None:
    """The C source of ``fn`` (and its Jacobian), the flags it is built with and the
    notice of a large build; None (after a :class:`CodegenWarning`) above
    :data:`SOURCE_LIMIT`, which raises instead with ``enabled=True``."""
    fns = [fn, fn.jacobian()] if with_jacobian else [fn]
    src = _source_of(fns)
    size = len(src)
    work = max(f.sz_w() for f in fns)
    if size > SOURCE_LIMIT:
        if enabled:
            raise RuntimeError(
                f"codegen=True but {fn.name()} is {size / 2**20:.1f} MB of C, above "
                f"controlarm.blocks._codegen.SOURCE_LIMIT ({SOURCE_LIMIT / 2**20:.0f} MB)"
            )
        warnings.warn(
            f"controlarm: {fn.name()} is {size / 2**20:.1f} MB of C, too large to compile "
            f"(SOURCE_LIMIT {SOURCE_LIMIT / 2**20:.0f} MB); using the CasADi virtual machine "
            "(slower, same results)",
            CodegenWarning,
            stacklevel=4,
        )
        return None
    notice = None
    if work > OPTIMIZE_LIMIT and flags == _DEFAULT_FLAGS:
        flags = _LARGE_FLAGS
        notice = (
            f"controlarm: compiling {fn.name()} ({size / 2**20:.1f} MB of C, {work} work "
            f"variables, {flags[0]}); this is done once, then cached"
        )
    return src, flags, notice


def notify_no_compiler() -> None:
    """The one-line :class:`CodegenWarning` that no compiler was found (once per process)."""
    global _notified
    if not _notified:
        warnings.warn(
            "controlarm: no C compiler found; using the CasADi virtual machine "
            "(slower, same results)",
            CodegenWarning,
            stacklevel=4,
        )
        _notified = True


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
    if enabled is False:
        return fn
    cc = find_compiler()
    if cc is None:
        if enabled:
            raise RuntimeError("codegen=True but no C compiler (cc, gcc, clang) is on the PATH")
        notify_no_compiler()
        return fn
    plan = plan_build(fn, with_jacobian, flags, enabled)
    if plan is None:
        return fn
    src, flags, notice = plan
    try:
        lib = compile_source(fn.name(), src, flags, notice=notice)
    except CacheUnwritableError as exc:
        if enabled:
            raise
        notify_unwritable(exc)
        return fn
    if str(lib) in _loaded:
        return _loaded[str(lib)]
    ext = ca.external(fn.name(), str(lib))
    _loaded[str(lib)] = ext
    return ext


def compile_functions(
    fns: list[ca.Function], *, name: str, enabled: bool | None = None
) -> list[ca.Function]:
    """Several functions compiled into one library (one compiler run), loaded each.

    As :func:`compile_function` for each of ``fns`` (no Jacobians), in the
    same order; the functions themselves where nothing is compiled.
    """
    if enabled is False:
        return list(fns)
    if find_compiler() is None:
        return [compile_function(f, enabled=enabled) for f in fns]  # its notice or error

    try:
        lib = compile_source(name, _source_of(fns))
    except CacheUnwritableError as exc:
        if enabled:
            raise
        notify_unwritable(exc)
        return list(fns)
    out = []
    for f in fns:
        key = f"{lib}:{f.name()}"
        if key not in _loaded:
            _loaded[key] = ca.external(f.name(), str(lib))
        out.append(_loaded[key])
    return out


def notify_unwritable(exc: OSError) -> None:
    global _unwritable_notified
    if not _unwritable_notified:
        warnings.warn(
            f"controlarm: {exc}; using the CasADi virtual machine (slower, same results)",
            CodegenWarning,
            stacklevel=4,
        )
        _unwritable_notified = True


def compiled_or_none(build: Callable[[], Path]) -> Path | None:
    """``build()`` (a :func:`compile_keyed` call), or None after a one-line notice when
    the cache cannot be written, for callers that then use the virtual machine."""
    try:
        return build()
    except CacheUnwritableError as exc:
        notify_unwritable(exc)
        return None
