"""Figures of closed-loop responses, torques and step metrics (matplotlib).

matplotlib is imported inside the functions, so ``import controlarm`` does
not load it.  Figures are built with :class:`matplotlib.figure.Figure`, which
needs no display and no pyplot state: save them with ``fig.savefig(...)``
or show them in a notebook.  Pass ``pyplot=True`` to create them through
:mod:`matplotlib.pyplot` instead, so that ``plt.show()`` displays them.
No function calls ``show()``.

Titles say "Link 1", "Link 2", ... as the paper does; ``links`` arguments
are 0-based signal indices, as in ``q[0]``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from controlarm._typing import ArrayLike, PerLink
from controlarm._validation import as_per_link
from controlarm.metrics import LinkMetrics, StepEnvelope, StepMetrics, step_metrics
from controlarm.metrics._signals import _joint_outputs, _response_arrays

if TYPE_CHECKING:
    import control as ct
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_responses", "plot_step_metrics", "plot_torques"]

Layout = Literal["rows", "figures"]
_ENVELOPE_LABELS = {
    "overshoot": "Overshoot bound",
    "undershoot": "Undershoot bound",
    "rise": "Rise bound",
    "settling": "Settling band",
}


def _new_figure(figsize: tuple[float, float] | None, pyplot: bool) -> Figure:
    # lazy: only plotting needs matplotlib, so controlarm's import does not add it
    if pyplot:
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize, layout="constrained")
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _axes_grid(
    n: int, layout: Layout, figsize: tuple[float, float] | None, pyplot: bool
) -> tuple[list[Figure], list[Axes]]:
    if layout == "rows":
        size = figsize or (7.0, 2.6 * n + 0.6)
        fig = _new_figure(size, pyplot)
        axes = list(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
        return [fig], axes
    if layout == "figures":
        figs = [_new_figure(figsize or (7.0, 3.6), pyplot) for _ in range(n)]
        return figs, [fig.add_subplot() for fig in figs]
    raise ValueError(f"layout must be 'rows' or 'figures', got {layout!r}")


def _check_results(results: Any, what: str) -> dict[str, Any]:
    if not isinstance(results, Mapping) or not results:
        raise TypeError(
            f"{what} needs a non-empty mapping of controller name to TimeResponseData, "
            f"got {type(results).__name__}"
        )
    return {str(name): _response_arrays(res) for name, res in results.items()}


def _select_links(links: Sequence[int] | None, n: int) -> list[int]:
    if links is None:
        return list(range(n))
    chosen = [int(i) for i in links]
    for i in chosen:
        if not 0 <= i < n:
            raise ValueError(f"links must be 0-based link indices in [0, {n - 1}], got {i}")
    if not chosen:
        raise ValueError("links must select at least one link, got none")
    return chosen


def _result(fig_axes: tuple[list[Figure], list[Axes]], layout: Layout) -> Figure | list[Figure]:
    figs, _ = fig_axes
    return figs[0] if layout == "rows" else figs


def _envelope_per_link(
    envelopes: StepEnvelope | Sequence[StepEnvelope | None] | None, n: int
) -> list[StepEnvelope | None]:
    if envelopes is None:
        return [None] * n
    if isinstance(envelopes, StepEnvelope):
        return [envelopes] * n
    envs = list(envelopes)
    if len(envs) != n:
        raise ValueError(
            f"envelopes must be one StepEnvelope or one per link ({n}), got {len(envs)}"
        )
    for k, env in enumerate(envs):
        if env is not None and not isinstance(env, StepEnvelope):
            raise TypeError(
                f"envelopes[{k}] must be a StepEnvelope or None, got {type(env).__name__}"
            )
    return envs


def _draw_envelope(ax: Axes, env: StepEnvelope, link: LinkMetrics, end_time: float) -> None:
    drawn = set()
    for seg in env.segments(link.yinit, link.reference, link.step_time, end_time):
        label = _ENVELOPE_LABELS[seg.kind]
        ax.plot(
            [seg.start, seg.end],
            [seg.value, seg.value],
            color="tab:red",
            linestyle=":",
            linewidth=1.5,
            label=label if label not in drawn else "_nolegend_",
        )
        drawn.add(label)


@overload
def plot_responses(
    results: Mapping[str, ct.TimeResponseData],
    *,
    links: Sequence[int] | None = ...,
    layout: Literal["rows"] = ...,
    envelopes: StepEnvelope | Sequence[StepEnvelope | None] | None = ...,
    reference: bool = ...,
    figsize: tuple[float, float] | None = ...,
    pyplot: bool = ...,
) -> Figure: ...
@overload
def plot_responses(
    results: Mapping[str, ct.TimeResponseData],
    *,
    links: Sequence[int] | None = ...,
    layout: Literal["figures"],
    envelopes: StepEnvelope | Sequence[StepEnvelope | None] | None = ...,
    reference: bool = ...,
    figsize: tuple[float, float] | None = ...,
    pyplot: bool = ...,
) -> list[Figure]: ...
def plot_responses(
    results: Mapping[str, ct.TimeResponseData],
    *,
    links: Sequence[int] | None = None,
    layout: Layout = "rows",
    envelopes: StepEnvelope | Sequence[StepEnvelope | None] | None = None,
    reference: bool = True,
    figsize: tuple[float, float] | None = None,
    pyplot: bool = False,
) -> Figure | list[Figure]:
    """Plot the joint angles of several controllers, link by link (the paper's Figures 8-10).

    Parameters
    ----------
    results : mapping of str to control.TimeResponseData
        Controller name to closed-loop response (outputs ``q[i]``, inputs
        ``q_ref[i]``); all with the same number of links.
    links : sequence of int, optional
        0-based links to plot (default all).
    layout : {"rows", "figures"}
        One figure with a row of axes per link, or one figure per link.
    envelopes : StepEnvelope or sequence of (StepEnvelope or None), optional
        Requirements drawn as dotted bounds (overshoot bound, undershoot
        bound, rise bound, settling band), the same for every link or one
        per link of the response.  They are placed with the first
        response's reference, initial value and step time.
    reference : bool
        Draw the reference ``q_ref[i]`` (of the first response that has it).
    figsize : (float, float), optional
        Size of each figure, inches.
    pyplot : bool
        Create the figures with :mod:`matplotlib.pyplot` (so ``plt.show()``
        shows them) instead of as stand-alone figures.

    Returns
    -------
    matplotlib.figure.Figure or list of Figure
        A Figure for ``layout="rows"``, a list (one per link) for
        ``layout="figures"``.  Axes titles are ``"Link 1"``, ...; lines are
        labelled with the controller names, ``"Reference"`` and the bound
        names.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from controlarm.plotting import plot_responses
    >>> sys = ct.ss(ct.tf([4], [1, 2, 4]), inputs=["q_ref[0]"], outputs=["q[0]"])
    >>> t = np.linspace(0, 5, 501)
    >>> resp = ct.input_output_response(sys, t, np.ones_like(t))
    >>> fig = plot_responses({"PD": resp})
    >>> [ax.get_title() for ax in fig.axes]
    ['Link 1']
    """
    data = _check_results(results, "plot_responses")
    names = {name: _joint_outputs(resp) for name, resp in data.items()}
    n = _same_link_count(names)
    chosen = _select_links(links, n)
    envs = _envelope_per_link(envelopes, n)
    placed = None
    if any(env is not None for env in envs):
        placed = step_metrics(next(iter(results.values())))

    end = min(float(resp.time[-1]) for resp in data.values())
    grid = _axes_grid(len(chosen), layout, figsize, pyplot)
    for ax, i in zip(grid[1], chosen, strict=True):
        for name, resp in data.items():
            ax.plot(resp.time, resp.outputs[f"q[{i}]"], label=name)
        if reference:
            for resp in data.values():
                if f"q_ref[{i}]" in resp.inputs:
                    ax.plot(
                        resp.time,
                        resp.inputs[f"q_ref[{i}]"],
                        color="black",
                        linestyle="--",
                        linewidth=1.0,
                        label="Reference",
                    )
                    break
        env = envs[i]
        if env is not None and placed is not None:
            _draw_envelope(ax, env, placed[i], end)
        ax.set_title(f"Link {i + 1}")
        ax.set_ylabel(f"q[{i}] (rad)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    for ax in _bottom_axes(grid, layout):
        ax.set_xlabel("Time (s)")
    return _result(grid, layout)


def _same_link_count(names: Mapping[str, Sequence[str]]) -> int:
    counts = {name: len(v) for name, v in names.items()}
    if len(set(counts.values())) != 1:
        got = ", ".join(f"{k}: {v}" for k, v in counts.items())
        raise ValueError(f"every response must have the same number of links, got {got}")
    return next(iter(counts.values()))


def _bottom_axes(grid: tuple[list[Figure], list[Axes]], layout: Layout) -> list[Axes]:
    return grid[1][-1:] if layout == "rows" else grid[1]


@overload
def plot_torques(
    results: Mapping[str, ct.TimeResponseData],
    *,
    links: Sequence[int] | None = ...,
    layout: Literal["rows"] = ...,
    tau_max: PerLink | None = ...,
    figsize: tuple[float, float] | None = ...,
    pyplot: bool = ...,
) -> Figure: ...
@overload
def plot_torques(
    results: Mapping[str, ct.TimeResponseData],
    *,
    links: Sequence[int] | None = ...,
    layout: Literal["figures"],
    tau_max: PerLink | None = ...,
    figsize: tuple[float, float] | None = ...,
    pyplot: bool = ...,
) -> list[Figure]: ...
def plot_torques(
    results: Mapping[str, ct.TimeResponseData],
    *,
    links: Sequence[int] | None = None,
    layout: Layout = "rows",
    tau_max: PerLink | None = None,
    figsize: tuple[float, float] | None = None,
    pyplot: bool = False,
) -> Figure | list[Figure]:
    """Plot the joint torques ``tau[i]`` of several controllers, link by link.

    Parameters
    ----------
    results : mapping of str to control.TimeResponseData
        Controller name to closed-loop response with outputs ``tau[i]``.
    links : sequence of int, optional
        0-based links to plot (default all).
    layout : {"rows", "figures"}
        One figure with a row per link, or one figure per link.
    tau_max : float or sequence of float, optional
        Torque limit (N m), the same for every link or one per link (as the
        controllers' ``tau_max``), drawn as dotted lines at +-tau_max
        labelled ``"Torque limit"``.
    figsize : (float, float), optional
        Size of each figure, inches.
    pyplot : bool
        Create the figures with :mod:`matplotlib.pyplot`.

    Returns
    -------
    matplotlib.figure.Figure or list of Figure
        As :func:`plot_responses`.
    """
    data = _check_results(results, "plot_torques")
    names = {name: _joint_outputs(resp, "tau") for name, resp in data.items()}
    n = _same_link_count(names)
    chosen = _select_links(links, n)
    lims: list[float | None] = [None] * n
    if tau_max is not None:
        lims = [float(v) for v in as_per_link("tau_max", tau_max, n, minimum=0.0, strict=True)]

    grid = _axes_grid(len(chosen), layout, figsize, pyplot)
    for ax, i in zip(grid[1], chosen, strict=True):
        for name, resp in data.items():
            ax.plot(resp.time, resp.outputs[f"tau[{i}]"], label=name)
        lim = lims[i]
        if lim is not None:
            for sign, label in ((1.0, "Torque limit"), (-1.0, "_nolegend_")):
                ax.axhline(sign * lim, color="tab:red", linestyle=":", label=label)
        ax.set_title(f"Link {i + 1}")
        ax.set_ylabel(f"tau[{i}] (N m)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    for ax in _bottom_axes(grid, layout):
        ax.set_xlabel("Time (s)")
    return _result(grid, layout)


def plot_step_metrics(
    response_or_array: ct.TimeResponseData | ArrayLike,
    *,
    metrics: StepMetrics | LinkMetrics | None = None,
    timepts: ArrayLike | None = None,
    figsize: tuple[float, float] | None = None,
    pyplot: bool = False,
) -> Figure:
    """Plot responses with their rise, peak and settling marked, a row per link.

    Parameters
    ----------
    response_or_array : control.TimeResponseData or array_like, shape (N,) or (n, N)
        The response the metrics were computed from (outputs ``q[i]``), or
        the array of signals (with ``timepts``).
    metrics : StepMetrics or LinkMetrics, optional
        Metrics of the response; default ``step_metrics(response_or_array,
        timepts)`` (which, for arrays, needs ``band="final"`` metrics or a
        reference: pass them explicitly then).  Each link is matched to its
        signal by name (``q[1]`` or ``y[1]``); a 1-D array is the signal of
        a single LinkMetrics.
    timepts : array_like, optional
        Sample times, for array data.
    figsize : (float, float), optional
        Figure size, inches.
    pyplot : bool
        Create the figure with :mod:`matplotlib.pyplot`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per link, titled ``"Link 1"``, ..., with lines
        ``"Response"``, ``"Target"``, ``"Settling band"`` (the band
        edges), ``"Rise"`` (the two rise crossings), ``"Peak"`` and
        ``"Settling time"`` (when finite).
    """
    if metrics is None:
        metrics = step_metrics(response_or_array, timepts)
    link_list = [metrics] if isinstance(metrics, LinkMetrics) else list(metrics)
    if not all(isinstance(lk, LinkMetrics) for lk in link_list):
        raise TypeError(
            f"metrics must be a StepMetrics or LinkMetrics, got {type(metrics).__name__}"
        )

    if hasattr(response_or_array, "output_labels"):
        resp = _response_arrays(response_or_array)
        t = resp.time
        signals = resp.outputs
    else:
        if timepts is None:
            raise ValueError("timepts is required for array data")
        t = np.asarray(timepts, dtype=float)
        y = np.atleast_2d(np.asarray(response_or_array, dtype=float))
        if y.shape[-1] != t.size:
            raise ValueError(
                f"the array has {y.shape[-1]} samples per signal but timepts has {t.size}"
            )
        signals = {f"y[{k}]": row for k, row in enumerate(y)}
        if y.shape[0] == 1 and len(link_list) == 1:
            signals[link_list[0].signal] = y[0]

    grid = _axes_grid(len(link_list), "rows", figsize, pyplot)
    for ax, link in zip(grid[1], link_list, strict=True):
        if link.signal not in signals:
            raise ValueError(
                f"{link.label}: signal {link.signal!r} not in the data (have {', '.join(signals)})"
            )
        _mark_link(ax, t, signals[link.signal], link)
    grid[1][-1].set_xlabel("Time (s)")
    return grid[0][0]


def _mark_link(ax: Axes, t: np.ndarray, y: np.ndarray, link: LinkMetrics) -> None:
    t0 = link.step_time
    step = link.target - link.yinit
    band = link.settling_threshold * abs(step)
    ax.plot(t, y, color="tab:blue", label="Response")
    ax.axhline(link.target, color="black", linestyle="--", linewidth=1.0, label="Target")
    for sign, label in ((1.0, "Settling band"), (-1.0, "_nolegend_")):
        ax.axhline(
            link.target + sign * band,
            color="tab:green",
            linestyle=":",
            linewidth=1.0,
            label=label,
        )
    if np.isfinite(link.rise_time):
        lo, hi = link.rise_limits
        ax.plot(
            [t0 + link.rise_start_time, t0 + link.rise_start_time + link.rise_time],
            [link.yinit + lo * step, link.yinit + hi * step],
            linestyle="none",
            marker="o",
            color="tab:orange",
            label="Rise",
        )
    ax.plot(
        [t0 + link.peak_time],
        [link.peak],
        linestyle="none",
        marker="^",
        color="tab:red",
        label="Peak",
    )
    if np.isfinite(link.settling_time):
        ax.axvline(
            t0 + link.settling_time, color="tab:green", linestyle="-.", label="Settling time"
        )
    ax.set_title(link.label)
    ax.set_ylabel(f"{link.signal} (rad)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
