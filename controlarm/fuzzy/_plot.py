"""Control-surface plot of a FIS (matplotlib imported lazily)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ._inference import DEFAULT_NUM_POINTS, evalfis
from ._model import FIS

__all__ = ["plot_surface"]


def _index(fis: FIS, which: int | str, role: str) -> int:
    names = fis.input_names if role == "input" else fis.output_names
    if isinstance(which, str):
        if which not in names:
            raise ValueError(f"unknown {role} {which!r}; the FIS has {', '.join(names)}")
        return names.index(which)
    if isinstance(which, bool) or not isinstance(which, int) or not 0 <= which < len(names):
        raise ValueError(f"{role} index must be in 0..{len(names) - 1}, got {which!r}")
    return which


def plot_surface(
    fis: FIS,
    *,
    inputs: tuple[int | str, int | str] = (0, 1),
    output: int | str = 0,
    grid_points: int = 41,
    fixed: Mapping[str, float] | None = None,
    num_points: int = DEFAULT_NUM_POINTS,
    ax: Any = None,
) -> Any:
    """Plot the control surface: one output over two inputs.

    Each plotted input spans its range on ``grid_points`` points; other
    inputs are held at ``fixed[name]`` or at the middle of their range. A
    single-input FIS gives a curve instead of a surface. The function never
    calls ``show()``.

    Parameters
    ----------
    fis : FIS
        The system.
    inputs : (int or str, int or str), default (0, 1)
        The two inputs on the x and y axes, by index or name.
    output : int or str, default 0
        The output on the z axis.
    grid_points : int, default 41
        Points per input axis.
    fixed : mapping of str to float, optional
        Values of the inputs that are not plotted.
    num_points : int, default 101
        Samples of a Mamdani output range.
    ax : matplotlib Axes, optional
        Axes to draw into (3-D axes for a surface); default: a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from controlarm.fuzzy import paper_fis, plot_surface
    >>> fig = plot_surface(paper_fis(), grid_points=11)
    >>> fig.axes[0].get_zlabel()
    'u'
    """
    # lazy: only plotting needs matplotlib, so controlarm's import does not add it
    import matplotlib.pyplot as plt

    if isinstance(grid_points, bool) or not isinstance(grid_points, int) or grid_points < 2:
        raise ValueError(f"grid_points must be an integer >= 2, got {grid_points!r}")
    fixed = dict(fixed or {})
    for name in fixed:
        if name not in fis.input_names:
            raise ValueError(
                f"fixed names unknown input {name!r}; the FIS has {', '.join(fis.input_names)}"
            )
    k_out = _index(fis, output, "output")
    base = np.array(
        [fixed.get(v.name, (v.range[0] + v.range[1]) / 2) for v in fis.inputs], dtype=float
    )
    out_name = fis.outputs[k_out].name

    if len(fis.inputs) == 1:
        var = fis.inputs[0]
        xs = np.linspace(*var.range, grid_points)
        ys = evalfis(fis, xs.reshape(-1, 1), num_points=num_points, squeeze=False)[:, k_out]
        if ax is None:
            fig, ax = plt.subplots()
        ax.plot(xs, ys)
        ax.set_xlabel(var.name)
        ax.set_ylabel(out_name)
        return ax.figure

    i, j = (_index(fis, w, "input") for w in inputs)
    if i == j:
        raise ValueError(f"inputs must be two different inputs, got {inputs!r}")
    for k in (i, j):
        if fis.inputs[k].name in fixed:
            raise ValueError(f"input {fis.inputs[k].name!r} is plotted; do not also fix it")
    gx = np.linspace(*fis.inputs[i].range, grid_points)
    gy = np.linspace(*fis.inputs[j].range, grid_points)
    mx, my = np.meshgrid(gx, gy)
    pts = np.tile(base, (mx.size, 1))
    pts[:, i] = mx.ravel()
    pts[:, j] = my.ravel()
    z = evalfis(fis, pts, num_points=num_points, squeeze=False)[:, k_out].reshape(mx.shape)
    if ax is None:
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
    ax.plot_surface(mx, my, z, cmap="viridis")
    ax.set_xlabel(fis.inputs[i].name)
    ax.set_ylabel(fis.inputs[j].name)
    ax.set_zlabel(out_name)
    ax.set_title(fis.name or "FIS")
    return ax.figure
