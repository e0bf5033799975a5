"""Control surface of the paper's fuzzy PD law (Table 1 rules, Sugeno)
===================================================================

Reads the packaged ``paper_flc.fis`` (MATLAB format), checks it equals
:func:`controlarm.fuzzy.paper_fis`, prints a few evaluations and plots the
output ``u`` over the two inputs ``e`` and ``de`` with
:func:`controlarm.fuzzy.plot_surface`. Inside the range the surface is the
plane ``u = (e + de) / 2``.

Run: ``python examples/fuzzy_surface.py [OUT.png]`` (default ``fuzzy_surface.png``).
"""

from __future__ import annotations

import argparse
from importlib.resources import files
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # plot_surface draws through pyplot; no display needed

import matplotlib.pyplot as plt

from controlarm.fuzzy import evalfis, paper_fis, plot_surface, read_fis


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    parser.add_argument("out", nargs="?", default="fuzzy_surface.png", help="PNG file to write")
    args = parser.parse_args(argv)
    out = Path(args.out)

    fis = read_fis(files("controlarm") / "data" / "paper_flc.fis")
    if fis != paper_fis():
        raise AssertionError("paper_flc.fis differs from paper_fis()")
    print(
        f"{fis.name}: {fis.type}, inputs {fis.input_names}, output {fis.output_names}, "
        f"{len(fis.rules)} rules, AND {fis.and_method}, defuzzification {fis.defuzz_method}"
    )
    for point in ([0.5, 0.0], [0.5, -0.25], [1.0, 1.0], [3.0, 0.0]):
        print(f"  u(e={point[0]:+.2f}, de={point[1]:+.2f}) = {float(evalfis(fis, point)):+.4f}")

    fig = plot_surface(fis, grid_points=41)
    fig.set_size_inches(6.4, 5.0)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    # not SystemExit(0): the docs' gallery runs this block in the build's process
    if status := main():
        raise SystemExit(status)
