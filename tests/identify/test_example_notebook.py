"""The identify-to-tune notebook (docs/identify_to_tune.ipynb) is whole, not run here.

The notebook tunes twice (minutes), so neither the test suite nor the docs
build runs it (its ``mystnb`` metadata turns execution off; the docs show the
outputs stored in it). This checks what a reader relies on: it is a valid
notebook, its steps are there in order, every code cell has run (in order,
from one kernel) and stored its output, and none of the outputs is an error.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "identify_to_tune.ipynb"

# what the notebook's code must do, in this order
STEPS = (
    "excitation(",
    "held_out_log(",
    "identify(",
    "write_model(",
    '"--model"',
    "load_controller(",
    "controlarm.simulate(",
    "solve_ivp(",
    "savefig(",
)


@pytest.fixture(scope="module")
def notebook() -> dict:
    if not NOTEBOOK.is_file():
        pytest.skip(f"{NOTEBOOK} is not in this checkout")
    return json.loads(NOTEBOOK.read_text())


def test_the_notebook_is_a_v4_notebook_the_docs_do_not_execute(notebook):
    assert notebook["nbformat"] == 4
    assert notebook["metadata"]["mystnb"]["execution_mode"] == "off"
    kinds = {cell["cell_type"] for cell in notebook["cells"]}
    assert kinds == {"markdown", "code"}
    assert notebook["cells"][0]["cell_type"] == "markdown"


def test_its_steps_are_there_in_order(notebook):
    code = "\n".join(
        "".join(cell["source"]) for cell in notebook["cells"] if cell["cell_type"] == "code"
    )
    where = [code.find(step) for step in STEPS]
    missing = [s for s, w in zip(STEPS, where, strict=True) if w < 0]
    assert not missing, f"steps missing from the notebook: {missing}"
    assert where == sorted(where), dict(zip(STEPS, where, strict=True))


def test_every_code_cell_ran_in_order_and_none_failed(notebook):
    code = [cell for cell in notebook["cells"] if cell["cell_type"] == "code"]
    counts = [cell["execution_count"] for cell in code]
    assert counts == list(range(1, len(code) + 1)), counts
    errors = [o for cell in code for o in cell["outputs"] if o["output_type"] == "error"]
    assert not errors, [e["ename"] + ": " + e["evalue"] for e in errors]
    images = [o for cell in code for o in cell["outputs"] if "image/png" in o.get("data", {})]
    assert images, "the step responses' figure is not stored"
