"""Seeing the arm: a stick figure at a pose, and an animation along a response.

Any arm with ``joint_positions(q)`` is drawn from its own forward
kinematics: a planar arm (:func:`~controlarm.planar_arm`, positions 2 x n)
in its plane, a URDF arm (:func:`~controlarm.urdf_arm`, positions
3 x (n + 1)) in 3-D. Nothing here computes kinematics of its own.

matplotlib is imported when a function runs, not with the package.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ._typing import ArrayLike

__all__ = ["animate", "arm_points", "draw_arm"]


def arm_points(arm: Any, q: ArrayLike) -> np.ndarray:
    """The stick figure's vertices at pose ``q``: the base, each joint, the tip.

    Parameters
    ----------
    arm : PlanarArm or UrdfArm
        The arm.
    q : array_like (n,)
        Joint positions, rad (m for prismatic joints).

    Returns
    -------
    ndarray (k, 2) or (k, 3)
        Vertices in the base frame, m: 2-D for a planar arm, 3-D for a URDF arm.

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.animation import arm_points
    >>> arm_points(controlarm.planar_arm(), [0, 0, 0]).tolist()
    [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0]]
    """
    P = np.asarray(arm.joint_positions(q), dtype=float)
    base = np.zeros((P.shape[0], 1))
    return np.hstack([base, P]).T


def _joint_angles(response: Any, n: int, prefix: str) -> np.ndarray | None:
    """Rows ``prefix[i]`` of a response's outputs, else of its inputs; None if absent."""
    for labels, values in (
        (response.output_labels, response.outputs),
        (response.input_labels, response.inputs),
    ):
        labels = list(labels or [])
        want = [f"{prefix}[{i}]" for i in range(n)]
        if all(w in labels for w in want):
            values = np.atleast_2d(values)
            return np.vstack([values[labels.index(w)] for w in want])
    return None


def _setup_axes(ax: Any, dim: int, points: np.ndarray) -> Any:
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(5, 5))
        ax = fig.add_subplot(projection="3d" if dim == 3 else None)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    half = max(float(np.max(hi - lo)) / 2, 1e-3) * 1.1
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if dim == 3:
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_zlabel("z (m)")
        ax.set_box_aspect((1, 1, 1))
    else:
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
    return ax


def _line(ax: Any, pts: np.ndarray, **style: Any) -> Any:
    (line,) = ax.plot(*pts.T, **style)
    return line


def _set(line: Any, pts: np.ndarray) -> None:
    if pts.shape[1] == 3:
        line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
    else:
        line.set_data(pts[:, 0], pts[:, 1])


_ARM = {"color": "C0", "linewidth": 3, "marker": "o", "markersize": 5, "label": "arm"}
_REF = {"color": "C3", "linewidth": 1.5, "linestyle": "--", "marker": ".", "label": "reference"}


def draw_arm(
    arm: Any,
    q: ArrayLike,
    *,
    reference: ArrayLike | None = None,
    ax: Any = None,
    title: str | None = None,
) -> Any:
    """Draw an arm as a stick figure at pose ``q`` (and a reference pose, dashed).

    Parameters
    ----------
    arm : PlanarArm or UrdfArm
        The arm; a planar arm is drawn in 2-D, a URDF arm in 3-D.
    q : array_like (n,)
        Joint positions.
    reference : array_like (n,), optional
        A second pose drawn dashed (the set-point).
    ax : matplotlib Axes, optional
        Where to draw (a 3-D Axes for a URDF arm); default a new figure.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import controlarm
    >>> from controlarm.animation import draw_arm
    >>> ax = draw_arm(controlarm.planar_arm(), [0.5, 0.3, 0.2], reference=[1, 0, 0])
    >>> [line.get_label() for line in ax.get_lines()]
    ['arm', 'reference']
    """
    pts = arm_points(arm, q)
    shown = [pts]
    ref = None if reference is None else arm_points(arm, reference)
    if ref is not None:
        shown.append(ref)
    ax = _setup_axes(ax, pts.shape[1], np.vstack(shown))
    _line(ax, pts, **_ARM)
    if ref is not None:
        _line(ax, ref, **_REF)
    ax.legend(loc="upper right")
    if title:
        ax.set_title(title)
    return ax


def animate(
    response: Any,
    arm: Any,
    *,
    reference: ArrayLike | None = None,
    filename: str | os.PathLike | None = None,
    fps: int = 20,
    speed: float = 1.0,
    title: str | None = None,
) -> Any:
    """Animate an arm along a simulated response, with the reference pose shown.

    Parameters
    ----------
    response : control.TimeResponseData
        From :func:`~controlarm.simulate` of the arm or of a closed loop: its
        outputs ``q[i]`` give the pose, its inputs ``q_ref[i]`` (when the loop
        has them) the reference at each instant.
    arm : PlanarArm or UrdfArm
        The arm that was simulated (2-D for a planar arm, 3-D for URDF).
    reference : array_like (n,), optional
        A fixed reference pose instead of the response's ``q_ref[i]``.
    filename : str or path, optional
        Write the animation there: ``.gif`` (pillow) or ``.mp4`` (needs
        ffmpeg on the PATH). Default: only return it.
    fps : int
        Frames per second of the animation.
    speed : float
        Simulated seconds per second of animation (2: twice as fast).
    title : str, optional
        Axes title; the time is shown below it.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        The animation (``.to_jshtml()`` shows it in a notebook). Its figure
        is left open; close it with ``matplotlib.pyplot.close(anim._fig)``.

    Raises
    ------
    ValueError
        If the response has no outputs ``q[0]``, ... for the arm's joints, or
        on a bad ``fps``, ``speed`` or file suffix.
    RuntimeError
        For ``.mp4`` without ffmpeg.

    Examples
    --------
    >>> import numpy as np, controlarm
    >>> arm = controlarm.planar_arm()
    >>> loop = controlarm.closed_loop(arm, controlarm.pid(**controlarm.PAPER_GAINS["pid"]))
    >>> resp = controlarm.simulate(loop, np.linspace(0, 1, 101), 1.0)
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "step.gif"
    >>> anim = controlarm.animate(resp, arm, fps=10, filename=out)
    >>> out.read_bytes()[:6]
    b'GIF89a'
    """
    from matplotlib import animation
    from matplotlib import pyplot as plt

    n = arm.n_links
    if not (isinstance(fps, int) and fps > 0):
        raise ValueError(f"fps must be a positive integer, got {fps!r}")
    if not (isinstance(speed, int | float) and np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be a positive number, got {speed!r}")
    suffix = None
    if filename is not None:
        suffix = Path(filename).suffix.lower()
        if suffix not in (".gif", ".mp4"):
            raise ValueError(f"filename must end in .gif or .mp4, got {str(filename)!r}")
        if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
            raise RuntimeError("writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
    Q = _joint_angles(response, n, "q")
    if Q is None:
        raise ValueError(
            f"the response has no outputs q[0] ... q[{n - 1}] for the {n}-joint arm "
            f"(outputs {list(response.output_labels or [])})"
        )
    t = np.asarray(response.time, dtype=float)
    if reference is not None:
        R = np.tile(np.asarray(reference, dtype=float).reshape(n, 1), (1, t.size))
    else:
        R = _joint_angles(response, n, "q_ref")
    frames = max(2, round(float(t[-1] - t[0]) / speed * fps) + 1)
    tf = np.linspace(t[0], t[-1], frames)
    Qf = np.vstack([np.interp(tf, t, row) for row in Q])
    Rf = None if R is None else np.vstack([np.interp(tf, t, row) for row in R])
    pts = [arm_points(arm, Qf[:, k]) for k in range(frames)]
    refs = [] if Rf is None else [arm_points(arm, Rf[:, k]) for k in range(frames)]
    ax = _setup_axes(None, pts[0].shape[1], np.vstack(pts + refs))
    fig = ax.figure
    arm_line = _line(ax, pts[0], **_ARM)
    ref_line = _line(ax, refs[0], **_REF) if refs else None
    ax.legend(loc="upper right")
    ax.set_title((title + "\n" if title else "") + f"t = {tf[0]:.2f} s")

    def update(k: int) -> list[Any]:
        _set(arm_line, pts[k])
        if ref_line is not None:
            _set(ref_line, refs[k])
        ax.set_title((title + "\n" if title else "") + f"t = {tf[k]:.2f} s")
        return [arm_line] if ref_line is None else [arm_line, ref_line]

    anim = animation.FuncAnimation(
        fig, update, frames=frames, interval=1000 / fps, blit=False, repeat=False
    )
    if filename is not None:
        writer = (
            animation.PillowWriter(fps=fps)
            if suffix == ".gif"
            else animation.FFMpegWriter(fps=fps)
        )
        anim.save(str(filename), writer=writer)
        plt.close(fig)
    return anim
