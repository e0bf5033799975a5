"""Drawing and animating arms: the figure follows the arm's own kinematics."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib import animation
from numpy.testing import assert_allclose

import controlarm
from controlarm.animation import arm_points, draw_arm


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def planar_step():
    arm = controlarm.planar_arm()
    loop = controlarm.closed_loop(arm, controlarm.pid(**controlarm.PAPER_GAINS["pid"]))
    return arm, controlarm.simulate(loop, np.linspace(0.0, 1.0, 201), [1.0, 0.5, -0.5])


def test_planar_points_are_the_link_ends():
    arm = controlarm.planar_arm()
    q = np.array([0.3, -0.2, 0.5])
    pts = arm_points(arm, q)
    assert pts.shape == (4, 2)
    phi = np.cumsum(q)
    ends = np.cumsum(0.5 * np.column_stack([np.cos(phi), np.sin(phi)]), axis=0)
    assert_allclose(pts[1:], ends, atol=1e-14)
    assert_allclose(pts[0], [0.0, 0.0])


def test_urdf_points_are_3d_and_end_at_the_tip():
    pytest.importorskip("yourdfpy")
    arm = controlarm.urdf_arm(controlarm.arm.sample_urdf("arm6"))
    q = np.linspace(-1, 1, 6)
    pts = arm_points(arm, q)
    assert pts.shape == (8, 3)
    assert_allclose(pts[-1], arm.tip_pose(q)[:3, 3], atol=1e-14)
    ax = draw_arm(arm, q, reference=np.zeros(6), title="arm6")
    assert ax.name == "3d"
    assert [line.get_label() for line in ax.get_lines()] == ["arm", "reference"]


def test_draw_planar_with_reference():
    arm = controlarm.planar_arm()
    ax = draw_arm(arm, [0.1, 0.2, 0.3], reference=[1.0, 0.0, 0.0])
    arm_line, ref_line = ax.get_lines()
    assert_allclose(np.column_stack(arm_line.get_data()), arm_points(arm, [0.1, 0.2, 0.3]))
    assert_allclose(np.column_stack(ref_line.get_data()), arm_points(arm, [1.0, 0.0, 0.0]))


def test_animation_follows_the_response(planar_step, tmp_path):
    arm, resp = planar_step
    out = tmp_path / "step.gif"
    anim = controlarm.animate(resp, arm, fps=10, filename=out)
    assert isinstance(anim, animation.FuncAnimation)
    assert out.read_bytes()[:6] == b"GIF89a"
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 11  # 1 s at 10 frames per second, both ends
    # the last frame draws the final pose and the reference from the loop's q_ref inputs
    anim2 = controlarm.animate(resp, arm, fps=10)
    anim2._func(10)
    ax = anim2._fig.axes[0]
    arm_line, ref_line = ax.get_lines()
    assert_allclose(np.column_stack(arm_line.get_data()), arm_points(arm, resp.outputs[:3, -1]))
    assert_allclose(np.column_stack(ref_line.get_data()), arm_points(arm, [1.0, 0.5, -0.5]))
    assert "t = 1.00 s" in ax.get_title()
    anim2.save(str(tmp_path / "again.gif"), writer=animation.PillowWriter(fps=10))


def test_mp4_needs_ffmpeg(planar_step, tmp_path):
    arm, resp = planar_step
    if animation.writers.is_available("ffmpeg"):
        controlarm.animate(resp, arm, fps=5, filename=tmp_path / "step.mp4")
        assert (tmp_path / "step.mp4").stat().st_size > 0
    else:
        with pytest.raises(RuntimeError, match="needs ffmpeg"):
            controlarm.animate(resp, arm, filename=tmp_path / "step.mp4")


def test_bad_arguments(planar_step, tmp_path):
    arm, resp = planar_step
    with pytest.raises(ValueError, match=r"end in \.gif or \.mp4"):
        controlarm.animate(resp, arm, filename=tmp_path / "step.png")
    with pytest.raises(ValueError, match="fps must be a positive integer"):
        controlarm.animate(resp, arm, fps=0)
    with pytest.raises(ValueError, match="speed must be a positive number"):
        controlarm.animate(resp, arm, speed=-1)
    other = controlarm.planar_arm(controlarm.ArmParams([1, 1], [0.5, 0.5], [0.1, 0.1]))
    wrong = controlarm.simulate(other, np.linspace(0, 0.1, 11), 0.0)
    with pytest.raises(ValueError, match=r"no outputs q\[0\] \.\.\. q\[2\]"):
        controlarm.animate(wrong, arm)  # a 2-link response for the 3-link arm


# -- writing the animation: save_animation --------------------------------------------


def _listing(directory):
    return sorted(p.name for p in directory.iterdir())


def test_save_animation_writes_a_small_gif_atomically(planar_step, tmp_path):
    from PIL import Image

    from controlarm.animation import save_animation

    arm, resp = planar_step
    out = tmp_path / "sub" / "step.gif"
    assert save_animation(out, resp, arm, title="PID") == out  # the directory is created
    assert out.read_bytes()[:6] == b"GIF89a"
    with Image.open(out) as im:
        assert im.n_frames == 11  # 1 s at the default 10 frames per second
        assert im.size == (360, 360)  # 5 x 5 in at the default 72 dpi
        assert im.info["duration"] == 100
    assert _listing(out.parent) == ["step.gif"]  # no temporary file left
    assert plt.get_fignums() == []  # its figure closed


def test_save_animation_never_overwrites_without_force(planar_step, tmp_path):
    from controlarm.animation import save_animation

    arm, resp = planar_step
    out = tmp_path / "step.gif"
    out.write_bytes(b"previous")
    with pytest.raises(FileExistsError, match=r"step\.gif exists; pass --force"):
        save_animation(out, resp, arm)
    assert out.read_bytes() == b"previous"
    save_animation(out, resp, arm, force=True)
    assert out.read_bytes()[:6] == b"GIF89a"
    assert _listing(tmp_path) == ["step.gif"]


def test_a_failed_write_leaves_nothing(planar_step, tmp_path, monkeypatch):
    from controlarm import animation as module

    arm, resp = planar_step
    real = module._frames

    def interrupted(scene, dpi):
        for k, frame in enumerate(real(scene, dpi)):
            if k == 5:
                raise KeyboardInterrupt  # half-way through, while the file is written
            yield frame

    monkeypatch.setattr(module, "_frames", interrupted)
    out = tmp_path / "step.gif"
    out.write_bytes(b"previous")
    with pytest.raises(KeyboardInterrupt):
        module.save_animation(out, resp, arm, force=True)
    assert out.read_bytes() == b"previous"  # the old file whole, no temporary beside it
    assert _listing(tmp_path) == ["step.gif"]
    assert plt.get_fignums() == []


def test_blitted_frames_are_the_full_drawing(planar_step):
    """Each frame redrawn whole looks like the frame the writer blitted (no stale pixels)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from controlarm.animation import _frames, _scene

    arm, resp = planar_step
    scene = _scene(resp, arm, reference=None, fps=10, speed=1.0, title="PID")
    frames = [rgba[..., :3].astype(int) for rgba in _frames(scene, 72)]
    assert len(frames) == 11
    assert frames[0].shape == (360, 360, 3)
    canvas = FigureCanvasAgg(scene.fig)
    for k in (0, 4, 10):
        scene.update(k)
        canvas.draw()
        full = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
        assert_allclose(frames[k], full, atol=0)  # the same pixels
    assert np.mean(np.abs(frames[10] - frames[0]).max(axis=2) > 48) > 0.005  # it moved


def test_save_animation_of_a_urdf_arm_in_3d(tmp_path):
    pytest.importorskip("yourdfpy")
    from controlarm.animation import save_animation

    arm = controlarm.urdf_arm(controlarm.arm.sample_urdf("arm6"))
    resp = controlarm.open_loop_response(arm, duration=0.5, dt=0.01)
    out = save_animation(tmp_path / "fall.gif", resp, arm, reference=np.zeros(6), fps=8)
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 5  # 0.5 s at 8 frames per second, both ends


def test_save_animation_picks_the_writer_from_the_suffix(planar_step, tmp_path, monkeypatch):
    from controlarm.animation import save_animation

    arm, resp = planar_step
    with pytest.raises(ValueError, match=r"path must end in \.gif or \.mp4, got '.*step\.png'"):
        save_animation(tmp_path / "step.png", resp, arm)
    with pytest.raises(ValueError, match="dpi must be a positive number"):
        save_animation(tmp_path / "step.gif", resp, arm, dpi=0)
    if animation.writers.is_available("ffmpeg"):
        out = save_animation(tmp_path / "step.mp4", resp, arm, fps=5)
        assert out.stat().st_size > 0
    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    with pytest.raises(RuntimeError, match="needs ffmpeg on the PATH"):
        save_animation(tmp_path / "none.mp4", resp, arm)
    assert not (tmp_path / "none.mp4").exists()


def test_a_failing_ffmpeg_is_an_error_and_leaves_nothing(planar_step, tmp_path, monkeypatch):
    """ffmpeg found but failing (here: the command ``false``) names it, writes nothing."""
    import shutil

    from controlarm.animation import save_animation

    false = shutil.which("false")
    if false is None:
        pytest.skip("no 'false' command")
    arm, resp = planar_step
    monkeypatch.setattr(animation.writers, "is_available", lambda name: True)
    monkeypatch.setattr(animation.FFMpegWriter, "bin_path", classmethod(lambda cls: false))
    with pytest.raises(RuntimeError, match=r"ffmpeg failed writing .*step\.mp4 \(exit 1\)"):
        save_animation(tmp_path / "step.mp4", resp, arm)
    assert _listing(tmp_path) == []
    assert plt.get_fignums() == []
