"""The code cache says the truth: damaged entries are rebuilt, an unwritable cache falls back."""

from __future__ import annotations

import os
import time
import warnings

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from controlarm.blocks import _codegen

pytestmark = pytest.mark.skipif(_codegen.find_compiler() is None, reason="needs a C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(_codegen, "CACHE_DIR", tmp_path / "cache")
    monkeypatch.setattr(_codegen, "_loaded", {})
    monkeypatch.setattr(_codegen, "_unwritable_notified", False)
    return tmp_path / "cache"


def _fn(name="damage"):
    x = ca.SX.sym("x", 2)
    return ca.Function(name, [x], [ca.cos(x) * 3])


def _check(fn):
    assert_allclose(np.array(fn([0.1, 0.2])).ravel(), 3 * np.cos([0.1, 0.2]), rtol=1e-15)


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage", "no checksum"])
def test_a_damaged_library_is_rebuilt_not_loaded(cache, monkeypatch, damage):
    _check(_codegen.compile_function(_fn()))
    (lib,) = cache.glob("damage_*.so")
    good = lib.read_bytes()
    bad = {"empty": b"", "truncated": good[: len(good) // 3], "garbage": os.urandom(len(good))}
    if damage in bad:
        # a new file in its place (this process has the old one mapped: never write into it)
        tmp = lib.with_name("replacement")
        tmp.write_bytes(bad[damage])
        os.replace(tmp, lib)
    else:
        lib.with_suffix(".sha256").unlink()
    monkeypatch.setattr(_codegen, "_loaded", {})  # a new process
    _check(_codegen.compile_function(_fn()))
    assert lib.read_bytes() == good  # rebuilt: the same library again


def test_an_unwritable_cache_falls_back_to_the_virtual_machine(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setattr(_codegen, "CACHE_DIR", blocker / "cache")  # cannot be created
    monkeypatch.setattr(_codegen, "_loaded", {})
    monkeypatch.setattr(_codegen, "_unwritable_notified", False)
    fn = _fn("fallback")
    with pytest.warns(_codegen.CodegenWarning, match="cannot be created.*virtual machine"):
        got = _codegen.compile_function(fn)
    assert got is fn
    _check(got)
    with pytest.raises(_codegen.CacheUnwritableError):
        _codegen.compile_function(fn, enabled=True)


def test_leftovers_of_killed_builds_are_removed_and_the_cache_is_bounded(cache, monkeypatch):
    _codegen.compile_function(_fn("first"))
    stale = cache / f"{_codegen._BUILD_PREFIX}killed"
    stale.mkdir()
    (stale / "huge.c").write_text("int x;\n" * 1000)
    old = time.time() - 2 * _codegen._STALE
    os.utime(stale, (old, old))
    (lib1,) = cache.glob("first_*.so")
    os.utime(lib1, (old, old))  # used long ago
    monkeypatch.setattr(_codegen, "CACHE_LIMIT", 1)  # room for the newest library only
    _codegen.compile_function(_fn("second"))
    assert not stale.exists()
    assert not lib1.exists()
    assert not lib1.with_suffix(".sha256").exists()
    assert len(list(cache.glob("second_*.so"))) == 1
    freed = _codegen.clear_cache()
    assert freed > 0
    assert not list(cache.glob("*.so"))


def test_a_library_cut_short_breaks_no_later_run(tmp_path):
    """The reported failure: a .so cut to 20 kB gave a bus error on every later run."""
    import subprocess
    import sys

    script = (
        "import casadi as ca, numpy as np\n"
        "from controlarm.blocks import _codegen\n"
        f"_codegen.CACHE_DIR = __import__('pathlib').Path({str(tmp_path)!r})\n"
        "x = ca.SX.sym('x', 2)\n"
        "f = _codegen.compile_function(ca.Function('cut', [x], [ca.sin(x) * 2]))\n"
        "print(float(np.array(f([0.5, 0.0]))[0, 0]))\n"
    )
    run = [sys.executable, "-c", script]
    first = subprocess.run(run, capture_output=True, text=True, timeout=120, check=True)
    (lib,) = tmp_path.glob("cut_*.so")
    lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])
    again = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert float(again.stdout) == pytest.approx(2 * np.sin(0.5), rel=1e-15)
    assert again.stdout == first.stdout


def test_a_large_source_is_compiled_unoptimised_with_a_notice(cache, monkeypatch):
    monkeypatch.setattr(_codegen, "OPTIMIZE_LIMIT", 0)  # every function is "large"
    calls = []
    real_run = _codegen.subprocess.run

    def run(cmd, **kw):
        calls.append(cmd)
        return real_run(cmd, **kw)

    monkeypatch.setattr(_codegen.subprocess, "run", run)
    with pytest.warns(_codegen.CodegenNotice, match=r"compiling large .*work variables, -O0"):
        fn = _codegen.compile_function(_fn("large"))
    _check(fn)
    assert calls[0][1] == "-O0"
    monkeypatch.setattr(_codegen, "_loaded", {})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a cache hit builds nothing and says nothing
        _check(_codegen.compile_function(_fn("large")))
    assert len(calls) == 1


def test_a_source_above_the_limit_runs_on_the_virtual_machine(cache, monkeypatch):
    monkeypatch.setattr(_codegen, "SOURCE_LIMIT", 100)
    fn = _fn("huge")
    with pytest.warns(_codegen.CodegenWarning, match=r"huge is .*too large.*virtual machine"):
        out = _codegen.compile_function(fn)
    assert out is fn
    _check(out)
    assert not cache.exists() or not list(cache.glob("huge_*"))  # nothing built
    with pytest.raises(RuntimeError, match=r"codegen=True but huge is .*SOURCE_LIMIT"):
        _codegen.compile_function(fn, enabled=True)
