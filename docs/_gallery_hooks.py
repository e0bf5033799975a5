"""sphinx-gallery hooks for ``examples/``: where each example writes its PNG, and picking it up.

Every ``examples/NAME.py`` has ``main(argv)`` taking the PNG path to write
(``tests/test_examples.py`` and ``docs/make_figures.py`` call it that way).
The gallery runs the script as ``__main__``; :func:`reset_argv` hands it a
path in a scratch directory, and :func:`written_png_scraper` moves the PNG
found there into the gallery (its thumbnail and the image under the code).
The hooks are named in ``conf.py`` by their qualified names, so the
configuration stays picklable.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

_SCRATCH = Path(tempfile.mkdtemp(prefix="controlarm-gallery-"))


def _written(src_file: str) -> Path:
    return _SCRATCH / f"{Path(src_file).stem}.png"


def reset_argv(gallery_conf: dict, script_vars: dict) -> list[str]:
    """``sys.argv[1:]`` for an example: the PNG path it is to write."""
    return [str(_written(script_vars["src_file"]))]


def written_png_scraper(block, block_vars: dict, gallery_conf: dict) -> str:
    """The PNG the example wrote, as the gallery's image (and thumbnail) of its code block."""
    from sphinx_gallery.scrapers import figure_rst

    png = _written(block_vars["src_file"])
    if not png.is_file():
        return ""
    dest = Path(next(block_vars["image_path_iterator"]))
    shutil.move(png, dest)
    return figure_rst([dest], gallery_conf["src_dir"])


def close_figures(gallery_conf: dict, fname: str) -> None:
    """Close the figures an example left open (its PNG is already written)."""
    import matplotlib.pyplot as plt

    plt.close("all")
