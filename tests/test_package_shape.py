"""The shape of the package: no public module shadowed by another attribute, commands run."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys
import types

import pytest

import controlarm


def _public_submodules(package: types.ModuleType) -> list[str]:
    """Every public (no leading underscore) module below ``package``, recursively."""
    names = []
    for info in pkgutil.walk_packages(package.__path__, prefix=f"{package.__name__}."):
        if any(part.startswith("_") for part in info.name.split(".")[1:]):
            continue
        names.append(info.name)
    return names


SUBMODULES = _public_submodules(controlarm)


def test_the_public_modules_are_found():
    for name in ("controlarm.tune", "controlarm.simulation", "controlarm.metrics"):
        assert name in SUBMODULES


@pytest.mark.parametrize("name", SUBMODULES)
def test_no_public_module_is_shadowed_by_another_attribute(name):
    module = importlib.import_module(name)
    parent_name, _, attr = name.rpartition(".")
    parent = sys.modules[parent_name]
    # importing the module rebinds the parent's attribute to it: it must already be it
    assert getattr(parent, attr) is module, (
        f"{parent_name}.{attr} is {getattr(parent, attr)!r}, not the module {name}"
    )


def test_tune_is_callable_as_the_function_and_is_the_package():
    import controlarm.tune as package

    assert controlarm.tune is package
    assert package.TuningProblem is controlarm.TuningProblem
    assert callable(controlarm.tune)


@pytest.mark.parametrize("command", ["controlarm.tune", "controlarm.paper", "controlarm.audit"])
def test_commands_answer_help(command):
    out = subprocess.run(
        [sys.executable, "-m", command, "--help"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert f"python -m {command}" in out.stdout
    assert out.stderr == ""  # no RuntimeWarning about __main__ being imported twice
