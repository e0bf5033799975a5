"""Compiled later: the virtual machine now, the library built in the background.

A long arm's closed loop is a megabyte of C that gcc takes 2-15 s to compile
(more for a UR10 at ``-O1`` than for the 7-joint sample at ``-O0``), while its
first simulation on the CasADi virtual machine takes a fraction of a second.
:func:`compile_lazily` gives a caller that cannot wait the functions on the
virtual machine at once and builds the very library
:func:`~controlarm.blocks._codegen.compile_function` would build, with the
same name, flags and cache entry, in a detached process at low priority; a
later call (in this process or the next) loads it (:class:`LazyLibrary`).
Source under :data:`LAZY_LIMIT` is compiled at once, as before.

The background build keeps the cache's promise: it compiles in a scratch
directory of the cache and moves the library, then its checksum, into place
with ``os.replace``, so a build killed at any point leaves the entry complete
or absent (a library without its checksum is rebuilt, never loaded). One
build per entry runs at a time, across processes: the builder holds a lock
file with its process id, and a lock whose process is gone is taken over;
and at most half the machine's cores' builds run at once (one on two cores:
a build of a long arm takes hundreds of MB), the others waiting for a slot
held the same way.

A function with a Jacobian runs on the virtual machine as a twin whose
Jacobian is ``fn.jacobian()``, the function the library holds (CasADi would
otherwise differentiate the expression by its own AD, a different rounding):
CVODES then takes the same steps on both, and the results agree to the bit.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca

from . import _codegen

__all__ = ["LAZY_LIMIT", "LazyLibrary", "compile_lazily", "vm_twin"]

LAZY_LIMIT = 256 * 2**10
"""C source larger than this (bytes) is built in the background by
:func:`compile_lazily`; smaller source (a 3-link loop: 70 kB, under a second of
gcc) is compiled at once, as :func:`~controlarm.blocks._codegen.compile_function`
does: not worth a slower first run."""

# The builder: a stdlib-only script (no controlarm, no casadi to import), run detached.
_BUILDER = r"""
import hashlib, os, shutil, subprocess, sys, time
cc, tmp, lib = sys.argv[1:4]
flags = sys.argv[4:]
lock = lib + ".lock"
# builds at once on this machine, across processes: each needs hundreds of MB
slots = [os.path.join(os.path.dirname(lib), "slot-%d.lock" % k)
         for k in range(max(1, (os.cpu_count() or 2) // 2))]

def take(lock):
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                with open(lock) as f:
                    text = f.read().strip()
                if not text and time.time() - os.stat(lock).st_mtime < 10:
                    return False  # being written now
                if text and alive(int(text)):
                    return False  # its builder runs
                raise ValueError(text)
            except PermissionError:
                return False
            except (OSError, ValueError):
                _drop(lock)  # its builder is gone: take over
                continue
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return True
    return False

def alive(pid):
    try:
        os.kill(pid, 0)
    except PermissionError:
        return True
    except OSError:
        return False
    try:  # a killed builder nobody reaped is a zombie: gone all the same
        with open("/proc/%d/stat" % pid) as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True

def _drop(lock):
    try:
        os.unlink(lock)
    except OSError:
        pass
    return False

def slot():
    while True:
        for path in slots:
            if take(path):
                return path
        time.sleep(0.2)

mine = held = False
try:
    try:
        os.nice(10)
    except OSError:
        pass
    mine = take(lock)
    if mine:
        held = slot()
        name = os.path.basename(lib)
        out = os.path.join(tmp, name)
        with open(os.path.join(tmp, "build.log"), "w") as log:
            rc = subprocess.call(
                [cc, *flags, os.path.join(tmp, "source.c"), "-o", out, "-lm"],
                stdout=log, stderr=log,
            )
        if rc == 0:
            with open(out, "rb") as f:
                digest = hashlib.sha256(f.read()).hexdigest()
            side = os.path.join(tmp, name[:-3] + ".sha256")
            with open(side, "w") as f:
                f.write(digest)
            # the library first, then its checksum: a reader never trusts a partial pair
            os.replace(out, lib)
            os.replace(side, lib[:-3] + ".sha256")
        else:  # the compiler's message, for the next process to show
            shutil.copyfile(os.path.join(tmp, "build.log"), lib[:-3] + ".failed")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
    if held:
        _drop(held)
    if mine:
        _drop(lock)
"""

_spawned: set[str] = set()  # the libraries this process has started building


def vm_twin(fn: ca.Function) -> ca.Function:
    """``fn`` on the virtual machine, differentiated by ``fn.jacobian()``.

    A compiled library of ``fn`` with its Jacobian gives a solver that
    Jacobian; CasADi's own AD of ``fn`` rounds differently (1e-10 apart after
    a CVODES run). The twin evaluates ``fn``'s algorithm and offers exactly
    that Jacobian, so the virtual machine and the library agree to the bit.
    """
    args: list[Any] = list(fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in())
    opts: dict[str, Any] = {
        "custom_jacobian": fn.jacobian(),
        "jac_penalty": 0,
        "enable_forward": False,
        "enable_reverse": False,
    }
    return ca.Function(fn.name(), args, fn.call(args), fn.name_in(), fn.name_out(), opts)


class LazyLibrary:
    """Functions on the virtual machine until their library is in the cache, then compiled.

    Made by :func:`compile_lazily`. Not an instruction to build: the build was
    started when the object was made; this only looks for its result.

    Attributes
    ----------
    library : pathlib.Path or None
        The cache entry (None: nothing is compiled, ever: no compiler, source
        too large or the cache unwritable).
    """

    def __init__(self, vm: Sequence[ca.Function], library: Path | None, single: bool):
        self._vm = list(vm)
        self.library = library
        self._single = single
        self._compiled: list[ca.Function] | None = None

    @property
    def compiled(self) -> bool:
        """Whether the library is built (and now loaded); a stat while it is not."""
        lib = self.library
        if self._compiled is None and lib is not None and lib.with_suffix(".sha256").exists():
            self._compiled = (
                [self._load(lib, f.name()) for f in self._vm] if _codegen._valid(lib) else None
            )
        return self._compiled is not None

    def _load(self, lib: Path, name: str) -> ca.Function:
        key = str(lib) if self._single else f"{lib}:{name}"  # as compile_function(s) key
        if key not in _codegen._loaded:
            _codegen._loaded[key] = ca.external(name, str(lib))
        return _codegen._loaded[key]

    def functions(self) -> list[ca.Function]:
        """The compiled functions where the library is built, else the virtual machine's."""
        return self._compiled if self.compiled else list(self._vm)  # type: ignore[return-value]

    def wait(self, timeout: float = 600.0) -> bool:
        """Wait up to ``timeout`` seconds for the library; whether it is there."""
        end = time.monotonic() + timeout
        while not self.compiled and self.library is not None and time.monotonic() < end:
            time.sleep(0.05)
        return self.compiled


def compile_lazily(
    fns: Sequence[ca.Function],
    *,
    name: str,
    with_jacobian: bool = False,
    limit: int | None = None,
) -> LazyLibrary:
    """``fns`` in one library, built in the background when it is large (see the module).

    Parameters
    ----------
    fns : sequence of casadi.Function
        One function (compiled as :func:`~controlarm.blocks._codegen.compile_function`
        compiles it, into the same cache entry) or several without Jacobians
        (as :func:`~controlarm.blocks._codegen.compile_functions`).
    name : str
        The library's name when there are several functions.
    with_jacobian : bool
        Also compile ``fn.jacobian()`` (one function only); the virtual
        machine then runs :func:`vm_twin`.
    limit : int, optional
        Source up to this many bytes is compiled at once (default
        :data:`LAZY_LIMIT`; 0: always in the background).

    Returns
    -------
    LazyLibrary
        Compiled already when the cache holds the library or the source is
        below :data:`LAZY_LIMIT`; otherwise on the virtual machine until the
        background build has written it.
    """
    single = len(fns) == 1
    if with_jacobian and not single:
        raise ValueError(f"with_jacobian takes one function, got {len(fns)}")
    vm = [vm_twin(f) for f in fns] if with_jacobian else list(fns)
    cc = _codegen.find_compiler()
    if cc is None:
        _codegen.notify_no_compiler()
        return LazyLibrary(vm, None, single)
    if single:
        plan = _codegen.plan_build(fns[0], with_jacobian)
        if plan is None:
            return LazyLibrary(vm, None, single)
        src, flags, notice = plan
        name = fns[0].name()
    else:
        src, flags, notice = _codegen._source_of(list(fns)), _codegen._DEFAULT_FLAGS, None
    try:
        if len(src) <= (LAZY_LIMIT if limit is None else limit):
            lib = _codegen.compile_source(name, src, flags, notice=notice)
        else:
            lib = _codegen.library_path(name, src, cc, flags)
            failed = lib.with_suffix(".failed")
            if failed.exists():  # a background build failed: build here, raising its error
                failed.unlink(missing_ok=True)
                lib = _codegen.compile_source(name, src, flags, notice=notice)
            elif not _codegen._valid(lib) and str(lib) not in _spawned:
                _spawn(cc, src, flags, lib, notice)
    except _codegen.CacheUnwritableError as exc:
        _codegen.notify_unwritable(exc)
        return LazyLibrary(vm, None, single)
    return LazyLibrary(vm, lib, single)


def _spawn(cc: str, src: str, flags: tuple[str, ...], lib: Path, notice: str | None) -> None:
    """Start the detached builder of ``lib`` (the shell backgrounds it and returns at once)."""
    sh = shutil.which("sh")
    if sh is None:  # nothing to detach with: build now, as compile_function would
        _codegen.compile_source(lib.name.rsplit("_", 1)[0], src, flags, notice=notice)
        return
    try:
        tmp = tempfile.mkdtemp(dir=lib.parent, prefix=_codegen._BUILD_PREFIX)
        Path(tmp, "source.c").write_text(src)
    except OSError as exc:
        raise _codegen.CacheUnwritableError(f"the code cache cannot be written: {exc}") from None
    if notice:
        warnings.warn(
            notice.replace("controlarm: compiling", "controlarm: compiling in the background")
            + "; the virtual machine runs meanwhile",
            _codegen.CodegenNotice,
            stacklevel=4,
        )
    builder = [sys.executable, "-c", _BUILDER, cc, tmp, str(lib), *flags]
    subprocess.run(
        [sh, "-c", '"$@" </dev/null >/dev/null 2>&1 &', "sh", *builder],
        check=False,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _spawned.add(str(lib))
