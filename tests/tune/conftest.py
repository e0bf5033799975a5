"""The tuner's tests compile their NLPs: the compile notice says nothing is wrong."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items):
    # CodegenNotice ("compiling ... once, then cached") is informational; with
    # filterwarnings = error it would stop the compilation it announces
    for item in items:
        if "tests/tune/" in str(item.fspath):
            item.add_marker(
                pytest.mark.filterwarnings("ignore::controlarm.blocks._codegen.CodegenNotice")
            )
