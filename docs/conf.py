"""Sphinx configuration of the controlarm documentation.

Build (figures first, then the pages)::

    python docs/make_figures.py
    python -m sphinx -W -b html docs docs/_build/html

What the build runs, and what it only reads:

* the gallery (sphinx-gallery) runs every ``examples/*.py`` and shows its
  output and figure (``docs/auto_examples/``, generated);
* the notebooks in ``docs/notebooks/`` are executed by MyST-NB during the
  build (an error in a cell fails the build), then rendered with their
  outputs;
* the figures on the guide pages are made by ``docs/make_figures.py``; a
  figure that has not been made is replaced by a note on its page by the
  ``example-figure`` directive below;
* the performance page reads ``docs/_static/benchmarks.json`` (the
  ``benchmark-tables`` directive below) and shows
  ``docs/_static/benchmarks.svg``, both written by
  ``python benchmarks/run_all.py --out docs/_static/benchmarks.txt`` and
  committed, so no benchmark runs here.

Mathematics is rendered by a MathJax 3 copy that ``sphinx-mathjax-offline``
installs from PyPI and this build copies into ``_static/mathjax``: pages
fetch no script from the internet.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from sphinx.directives.code import LiteralInclude
from sphinx.directives.patches import Figure
from sphinx.util import logging

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout, even without an installed package
sys.path.insert(0, str(Path(__file__).resolve().parent))  # _gallery_hooks
os.environ.setdefault("MPLBACKEND", "Agg")

import controlarm  # noqa: E402

project = "controlarm"
author = "the controlarm developers"
copyright = "the controlarm developers"
version = release = controlarm.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 from the wheel, copied into _static/mathjax
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_nb",
]

root_doc = "index"
exclude_patterns = [
    "_build",
    "generated/*.tmp",
    "auto_examples/*.ipynb",  # sphinx-gallery's downloads, not pages
    "auto_examples/*.py",
    "**/.ipynb_checkpoints",
    "**.ipynb.tmp",
]
html_static_path = ["_static"]
html_css_files = ["controlarm.css"]
templates_path = ["_templates"]  # autosummary/class.rst: one class, its own members

# furo: responsive, light and dark; the code font a little smaller so that
# 88-column code blocks fit the content column at 1280 px (controlarm.css).
html_theme = "furo"
html_title = f"controlarm {release}"
html_theme_options = {
    "navigation_with_keys": True,
    "top_of_page_buttons": [],
}
pygments_style = "friendly"
pygments_dark_style = "monokai"

# math: offline MathJax (sphinx-mathjax-offline copies it; the path is relative to _static)
mathjax_path = "mathjax/tex-chtml.js"

# sphinx-gallery: every examples/*.py is run and shown with its output and
# the PNG it writes (the examples save their figure rather than leave it open)
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"\.py$",
    "reset_argv": "_gallery_hooks.reset_argv",
    "image_scrapers": ("_gallery_hooks.written_png_scraper",),
    "reset_modules": ("matplotlib", "_gallery_hooks.close_figures"),
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "min_reported_time": 1000,
    "write_computation_times": False,
    "abort_on_example_error": True,
}

# MyST-NB: the notebooks run at every build (cached by content in _build);
# an error in a cell fails the build
nb_execution_mode = "cache"
nb_execution_cache_path = str(Path(__file__).resolve().parent / "_build" / ".jupyter_cache")
nb_execution_timeout = 180
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
nb_render_markdown_format = "myst"  # Markdown outputs (the metric tables) with tables
myst_enable_extensions = ["dollarmath"]
suppress_warnings = ["mystnb.unknown_mime_type"]

# autodoc / autosummary: one page per public name, generated into docs/generated/
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
autodoc_inherit_docstrings = False  # python-control's long docstrings stay out

# numpydoc
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False

_logger = logging.getLogger(__name__)


def _missing_note(what: str, path: str, how: str) -> list[nodes.Node]:
    """A note in place of a file that is not there: what, and the command that makes it."""
    para = nodes.paragraph()
    para += nodes.Text(f"{what} {path} has not been made yet: run ")
    para += nodes.literal(text=how)
    para += nodes.Text(", then build the documentation again.")
    return [nodes.note("", para)]


class ExampleFigure(Figure):
    """``figure`` that becomes a note when its image file does not exist.

    The images are made by ``python docs/make_figures.py``, not by the build.
    """

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        rel, path = env.relfn2path(self.arguments[0], env.docname)
        if not Path(path).is_file():
            _logger.info("example-figure: %s not found; showing a note instead", path)
            env.note_dependency(rel)  # a missing dependency makes Sphinx read the page again
            return _missing_note("The figure", self.arguments[0], "python docs/make_figures.py")
        return super().run()


class OptionalLiteralInclude(LiteralInclude):
    """``literalinclude`` that becomes a note when the file does not exist."""

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        rel, path = env.relfn2path(self.arguments[0], env.docname)
        env.note_dependency(rel)  # re-read the page when the file appears or changes
        if not Path(path).is_file():
            _logger.info("optional-literalinclude: %s not found; showing a note instead", path)
            return _missing_note(
                "The file", self.arguments[0], self.options.get("how", "the command that makes it")
            )
        return super().run()


OptionalLiteralInclude.option_spec = dict(LiteralInclude.option_spec, how=directives.unchanged)


def _seconds(value: float) -> str:
    if value < 1e-3:
        return f"{value * 1e6:.2f} us"
    if value < 1:
        return f"{value * 1e3:.2f} ms"
    return f"{value:.2f} s"


def _ratio(value: float) -> str:
    return f"{value:,.0f}x" if value >= 100 else f"{value:.1f}x"


def _table(title: str, header: list[str], rows: list[list[str]], numeric: set[int]) -> nodes.table:
    """A docutils table (HTML ``<table>``) with a caption; ``numeric`` columns align right."""
    table = nodes.table(classes=["benchmark-table"])
    table += nodes.title(text=title)
    group = nodes.tgroup(cols=len(header))
    table += group
    for width in (34, 11, 11, 9, 40, 12)[: len(header)]:
        group += nodes.colspec(colwidth=width)
    for part, lines in ((nodes.thead(), [header]), (nodes.tbody(), rows)):
        for line in lines:
            row = nodes.row()
            for i, text in enumerate(line):
                entry = nodes.entry(classes=["num"] if i in numeric else [])
                entry += nodes.paragraph(text=text)
                row += entry
            part += row
        group += part
    return table


class BenchmarkTables(Directive):
    """The tables of a ``benchmarks/run_all.py`` run, from its JSON file, as HTML tables.

    ``.. benchmark-tables:: _static/benchmarks.json`` -- one table per
    benchmark script (speed-up = baseline time / controlarm time), then the
    machine, the date and the command of the run. A missing file becomes a
    note naming the command that writes it.
    """

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        rel, path = env.relfn2path(self.arguments[0], env.docname)
        env.note_dependency(rel)
        if not Path(path).is_file():
            return _missing_note(
                "The file",
                self.arguments[0],
                "python benchmarks/run_all.py --out docs/_static/benchmarks.txt",
            )
        data = json.loads(Path(path).read_text())
        header = ["benchmark", "controlarm", "baseline", "speed-up", "baseline is", "target"]
        out: list[nodes.Node] = []
        for table in data["tables"]:
            rows = [
                [
                    row["what"],
                    _seconds(row["ours_s"]),
                    _seconds(row["baseline_s"]),
                    _ratio(row["speedup"]),
                    row["baseline"],
                    row["target"] or "",
                ]
                for row in table["rows"]
            ]
            out.append(_table(table["title"], header, rows, numeric={1, 2, 3}))
            if table.get("note"):
                out.append(nodes.paragraph(text=table["note"]))
        para = nodes.paragraph()
        para += nodes.Text(f"Measured on {data['machine']}, {data['date']}, with ")
        para += nodes.literal(text=data["command"])
        para += nodes.Text(".")
        out.append(para)
        return out


def _defining_module_doc(name: str, obj: object) -> list[str] | None:
    """The ``#:`` comment or string literal documenting a re-exported constant.

    ``controlarm.PAPER_GAINS`` is documented where it is defined
    (``controlarm.controllers._paper_gains``), not in ``controlarm/__init__.py``
    where autodoc looks; find the module that defines the same object under
    the same name and has a documentation comment for it.
    """
    from sphinx.pycode import ModuleAnalyzer

    for modname, module in sorted(sys.modules.items()):
        if not modname.startswith("controlarm") or getattr(module, name, None) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # no source (compiled, namespace package)
            continue
        if ("", name) in docs:
            return list(docs[("", name)])
    return None


def _data_docstring(app, what, name, obj, options, lines):
    """Document constants with their own comment, never with their type's docstring."""
    if what not in ("data", "attribute"):
        return
    short = name.rpartition(".")[2]
    own = _defining_module_doc(short, obj) if what == "data" else None
    doc = getattr(type(obj), "__doc__", None)  # a slot of some types, not a string
    type_doc = doc.strip() if isinstance(doc, str) else ""
    if own:
        lines[:] = own
    elif type_doc and lines and type_doc.splitlines()[0].strip() == lines[0].strip():
        lines[:] = []  # autodoc fell back to the docstring of the value's type


def setup(app):
    app.connect("autodoc-process-docstring", _data_docstring)
    app.add_directive("example-figure", ExampleFigure)
    app.add_directive("optional-literalinclude", OptionalLiteralInclude)
    app.add_directive("benchmark-tables", BenchmarkTables)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
