"""Seeing the arm: a stick figure at a pose, and an animation along a response.

Any arm with ``joint_positions(q)`` is drawn from its own forward
kinematics: a planar arm (:func:`~controlarm.planar_arm`, positions 2 x n)
in its plane, a URDF arm (:func:`~controlarm.urdf_arm`, positions
3 x (n + 1)) in 3-D. Nothing here computes kinematics of its own.

* :func:`draw_arm`: one pose (and a reference pose, dashed);
* :func:`animate`: a ``FuncAnimation`` along a simulated response;
* :func:`save_animation`: that animation written to a ``.gif`` (pillow) or
  ``.mp4`` (ffmpeg) file, atomically and, unless asked, never over an
  existing file: what the command lines' ``--out`` use.

matplotlib is imported when a function runs, not with the package.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import uuid
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._typing import ArrayLike

__all__ = ["animate", "arm_points", "draw_arm", "save_animation"]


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
        # constrained: the 2-D axis labels inside the figure; mplot3d places its own
        fig = plt.figure(figsize=(5, 5), layout=None if dim == 3 else "constrained")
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

    _check_timing(fps, speed)
    if filename is not None:
        _check_suffix(filename, "filename")
    scene = _scene(response, arm, reference=reference, fps=fps, speed=speed, title=title)
    anim = animation.FuncAnimation(
        scene.fig, scene.update, frames=scene.frames, interval=1000 / fps, blit=False, repeat=False
    )
    if filename is not None:
        _write(scene, Path(filename), fps=fps, dpi=None, force=True)
    return anim


def _check_timing(fps: Any, speed: Any) -> None:
    if not (isinstance(fps, int) and fps > 0):
        raise ValueError(f"fps must be a positive integer, got {fps!r}")
    if not (isinstance(speed, int | float) and np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be a positive number, got {speed!r}")


@dataclass(frozen=True)
class _Scene:
    """A figure ready to animate: ``update(k)`` poses frame ``k`` of ``frames``."""

    fig: Any
    ax: Any
    frames: int
    update: Callable[[int], list[Any]]
    moving: tuple[Any, ...]  # the artists update changes (the lines and the title)


def _scene(
    response: Any,
    arm: Any,
    *,
    reference: ArrayLike | None,
    fps: int,
    speed: float,
    title: str | None,
) -> _Scene:
    n = arm.n_links
    Q = _joint_angles(response, n, "q")
    if Q is None:
        raise ValueError(
            f"the response has no outputs q[0] ... q[{n - 1}] for the {n}-joint arm "
            f"(outputs {list(response.output_labels or [])})"
        )
    t = np.asarray(response.time, dtype=float)
    R: np.ndarray | None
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
    arm_line = _line(ax, pts[0], **_ARM)
    ref_line = _line(ax, refs[0], **_REF) if refs else None
    ax.legend(loc="upper right")
    ax.set_title((title + "\n" if title else "") + f"t = {tf[0]:.2f} s")
    lines = [arm_line] if ref_line is None else [arm_line, ref_line]

    def update(k: int) -> list[Any]:
        _set(arm_line, pts[k])
        if ref_line is not None:
            _set(ref_line, refs[k])
        ax.set_title((title + "\n" if title else "") + f"t = {tf[k]:.2f} s")
        return lines

    return _Scene(ax.figure, ax, frames, update, (*lines, ax.title))


def _frames(scene: _Scene, dpi: float | None) -> Generator[np.ndarray, None, None]:
    """Every frame as RGBA pixels (h, w, 4): the still parts drawn once, the moving ones blitted.

    matplotlib's own ``Animation.save`` redraws the whole figure twice per
    frame (axes, ticks, legend: the costly part); here the figure is drawn
    once without the moving artists, and each frame restores that
    background and draws only the lines and the title on it. Each array is
    a view of the canvas, valid until the next frame is asked for.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, ax = scene.fig, scene.ax
    if dpi is not None:
        fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)  # Agg, whatever the backend: no display needed
    # the layout, with the moving artists in it, then kept; this draw also starts the
    # FuncAnimation of animate() on this figure (matplotlib warns when one is deleted
    # unstarted)
    canvas.draw()
    fig.set_layout_engine("none")
    for artist in scene.moving:
        artist.set_animated(True)  # left out of the background
    try:
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for k in range(scene.frames):
            canvas.restore_region(background)
            scene.update(k)
            for artist in scene.moving:
                ax.draw_artist(artist)
            yield np.asarray(canvas.buffer_rgba())
    finally:
        for artist in scene.moving:
            artist.set_animated(False)


def _save_gif(frames: Iterator[np.ndarray], path: Path, fps: int, target: Path) -> None:
    """A looping GIF with pillow, every frame on the first frame's palette.

    The first frame has every colour the figure uses; quantising each frame
    on its own would be most of the time the GIF takes to write.
    """
    from PIL import Image

    images: list[Any] = []
    for rgba in frames:
        rgb = Image.fromarray(rgba).convert("RGB")
        if not images:
            palette = rgb.quantize(255)  # median cut, once
        images.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    first, *rest = images
    first.save(
        path, format="GIF", save_all=True, append_images=rest, duration=round(1000 / fps), loop=0
    )


def _save_mp4(frames: Iterator[np.ndarray], path: Path, fps: int, target: Path) -> None:
    """An H.264 MP4: the raw frames piped to ffmpeg, as matplotlib's FFMpegWriter does.

    ``path`` is the file ffmpeg writes, ``target`` the one an error names.
    """
    from matplotlib import animation

    proc = None
    try:
        for rgba in frames:
            if proc is None:
                h, w = rgba.shape[:2]
                # the arguments of FFMpegWriter, with odd sizes padded (yuv420p needs even)
                args = [
                    animation.FFMpegWriter.bin_path(),
                    *("-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}"),
                    *("-pix_fmt", "rgba", "-r", str(fps), "-loglevel", "error", "-i", "pipe:"),
                    *("-vcodec", "h264", "-pix_fmt", "yuv420p"),
                    *("-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-y", str(path)),
                ]
                proc = subprocess.Popen(
                    args,
                    stdin=subprocess.PIPE,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                )
            try:
                proc.stdin.write(rgba.tobytes())  # type: ignore[union-attr]  # stdin=PIPE
            except BrokenPipeError:
                break  # ffmpeg stopped: its message below
        if proc is None:
            return
        _, err = proc.communicate()
        if proc.returncode != 0:
            lines = err.decode(errors="replace").strip().splitlines()
            raise RuntimeError(
                f"ffmpeg failed writing {target} (exit {proc.returncode}): "
                + (lines[-1] if lines else "no message")
            )
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()


def _check_suffix(path: str | os.PathLike, what: str) -> str:
    """``.gif`` or ``.mp4`` (with ffmpeg on the PATH), else the error that says which."""
    from matplotlib import animation

    suffix = Path(path).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"{what} must end in .gif or .mp4, got {str(path)!r}")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise RuntimeError(
            f"writing {str(path)!r} needs ffmpeg on the PATH (as matplotlib's "
            "animation.ffmpeg_path names it), which was not found; install ffmpeg or "
            "write a .gif instead"
        )
    return suffix


def _exists_error(path: Path) -> FileExistsError:
    return FileExistsError(f"{path} exists; pass --force (force=True) to overwrite it")


def _write(scene: _Scene, path: Path, *, fps: int, dpi: float | None, force: bool) -> None:
    """Render ``scene`` into ``path`` through a temporary file beside it; close its figure.

    The frames of :func:`_frames`, saved by pillow (``.gif``, looping, one
    frame every ``1 / fps`` s) or piped to ffmpeg (``.mp4``). The temporary
    file keeps the suffix (ffmpeg reads the format from it). Without
    ``force`` an existing ``path`` raises ``FileExistsError``, checked before
    rendering and again before the rename.
    """
    from matplotlib import pyplot as plt

    try:
        suffix = _check_suffix(path, "path")
        if not force and path.exists():
            raise _exists_error(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{suffix}")
        try:
            save = _save_gif if suffix == ".gif" else _save_mp4
            with contextlib.closing(_frames(scene, dpi)) as frames:
                save(frames, tmp, fps, path)
            if not force and path.exists():  # appeared while we rendered
                raise _exists_error(path)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
    finally:
        plt.close(scene.fig)


def save_animation(
    path: str | os.PathLike,
    response: Any,
    arm: Any,
    *,
    reference: ArrayLike | None = None,
    fps: int = 10,
    speed: float = 1.0,
    dpi: float = 72,
    title: str | None = None,
    force: bool = False,
) -> Path:
    """Write the animation of an arm along a response to a ``.gif`` or ``.mp4`` file.

    :func:`animate`, saved with the writer the suffix names: ``.gif`` with
    pillow, ``.mp4`` with ffmpeg (which must be on the PATH). The file is
    written to a temporary file in the same directory and renamed into place,
    so it appears whole or not at all; an existing file is kept unless
    ``force``. The defaults keep it small and quick: 10 frames per simulated
    second, 72 dpi (a 5 x 5 in figure, 360 x 360 pixels); the paper's 5 s
    step takes about two seconds to write.

    Parameters
    ----------
    path : str or path
        The file, ending in ``.gif`` or ``.mp4``; its directory is created.
    response : control.TimeResponseData
        From :func:`~controlarm.simulate`, with outputs ``q[i]`` (and, for
        the reference, inputs ``q_ref[i]``), as for :func:`animate`.
    arm : PlanarArm or UrdfArm
        The arm that was simulated.
    reference : array_like (n,), optional
        A fixed reference pose instead of the response's ``q_ref[i]``.
    fps : int
        Frames per second of animation (the response is resampled to them).
    speed : float
        Simulated seconds per second of animation.
    dpi : float
        Resolution of the frames.
    title : str, optional
        Axes title, above the time.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    FileExistsError
        If ``path`` exists and ``force`` is false (nothing rendered).
    ValueError
        For a suffix other than ``.gif`` or ``.mp4``, a response without the
        arm's ``q[i]``, or a bad ``fps`` or ``speed``.
    RuntimeError
        For ``.mp4`` when ffmpeg is not on the PATH (the message names it).

    Examples
    --------
    >>> import numpy as np, controlarm, tempfile, pathlib
    >>> from controlarm.animation import save_animation
    >>> arm = controlarm.planar_arm()
    >>> loop = controlarm.closed_loop(arm, controlarm.pid(**controlarm.PAPER_GAINS["pid"]))
    >>> resp = controlarm.simulate(loop, np.linspace(0, 1, 101), 1.0)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "step.gif"
    >>> save_animation(out, resp, arm).read_bytes()[:6]
    b'GIF89a'
    >>> save_animation(out, resp, arm)
    Traceback (most recent call last):
    ...
    FileExistsError: ... exists; pass --force (force=True) to overwrite it
    """
    path = Path(path)
    _check_suffix(path, "path")
    if not force and path.exists():
        raise _exists_error(path)
    _check_timing(fps, speed)
    if not (isinstance(dpi, int | float) and np.isfinite(dpi) and dpi > 0):
        raise ValueError(f"dpi must be a positive number, got {dpi!r}")
    scene = _scene(response, arm, reference=reference, fps=fps, speed=speed, title=title)
    _write(scene, path, fps=fps, dpi=dpi, force=force)
    return path
