"""Conventions of the public fuzzy API: documented, typed, examples that run."""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import inspect
import sys
from pathlib import Path

import pytest

import controlarm.fuzzy as fz

MODULES = [
    "controlarm.fuzzy",
    "controlarm.fuzzy._engine",
    "controlarm.fuzzy._fit",
    "controlarm.fuzzy._fisfile",
    "controlarm.fuzzy._fiswriter",
    "controlarm.fuzzy._inference",
    "controlarm.fuzzy._membership",
    "controlarm.fuzzy._mf_formulas",
    "controlarm.fuzzy._model",
    "controlarm.fuzzy._paper",
    "controlarm.fuzzy._parameters",
    "controlarm.fuzzy._plot",
]
PUBLIC_FUNCTIONS = [name for name in fz.__all__ if inspect.isfunction(getattr(fz, name))]
BENCH = Path(__file__).parents[2] / "benchmarks" / "bench_fuzzy.py"


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples_run(module):
    import matplotlib

    matplotlib.use("Agg")
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_all_is_explicit_and_complete():
    assert len(fz.__all__) == len(set(fz.__all__))
    for name in fz.__all__:
        assert hasattr(fz, name), name
    public = {n for n in dir(fz) if not n.startswith("_") and not inspect.ismodule(getattr(fz, n))}
    assert public <= set(fz.__all__) | {"annotations"}


@pytest.mark.parametrize("name", PUBLIC_FUNCTIONS)
def test_public_functions_are_typed_and_have_examples(name):
    func = getattr(fz, name)
    doc = inspect.getdoc(func) or ""
    assert "Examples" in doc, f"{name} has no Examples section"
    assert ">>>" in doc, f"{name} has no runnable example"
    sig = inspect.signature(func)
    assert sig.return_annotation is not inspect.Signature.empty, f"{name} has no return type"
    for p in sig.parameters.values():
        assert p.annotation is not inspect.Parameter.empty, f"{name}({p.name}) has no type"


@pytest.mark.parametrize("name", ["FIS", "Variable", "MembershipFunction", "Rule"])
def test_data_classes_are_frozen_and_documented(name):
    cls = getattr(fz, name)
    assert cls.__dataclass_params__.frozen
    doc = inspect.getdoc(cls) or ""
    assert "Parameters" in doc
    assert ">>>" in doc


def test_benchmark_is_importable_and_runs_small(monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("bench_fuzzy", BENCH)
    assert spec is not None
    assert spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_fuzzy", bench)  # dataclasses look it up
    spec.loader.exec_module(bench)
    assert inspect.signature(bench.main).return_annotation in (int, "int")
    assert bench.main(["--points", "0"]) == 2  # bad usage
    assert bench.main(["--points", "20", "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    assert "controlarm evalfis (numpy, batch)" in out
    assert "us per evalfis_scalar call" in out
