"""Offscreen rendering: a short scripted episode to a GIF, frames from raw qpos, MP4 via ffmpeg."""

import functools

import jax
import numpy as np
import pytest
from PIL import Image, ImageSequence

from curious_bench.tasks import render, scripted

W, H = 160, 120


def _decode_gif(path):
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]


@pytest.mark.slow
def test_record_scripted_episode(paper_env, tmp_path):
    path = tmp_path / "pickplace.gif"
    policy = functools.partial(scripted.scripted_action, paper_env)
    ep = render.record_episode(paper_env, policy, jax.random.PRNGKey(0), module=2, path=path,
                               n_steps=15, width=W, height=H)
    assert ep.qpos.shape == (16, paper_env.mj_model.nq)
    assert ep.distractors.shape == (16, 2, 3)
    assert (ep.module == 2).all()
    assert path.stat().st_size > 0
    frames = _decode_gif(path)
    assert len(frames) >= 2 and frames[0].shape == (H, W, 3)
    assert any(not np.array_equal(frames[0], f) for f in frames[1:])
    assert frames[0].std() > 10  # a scene, not a blank image


def test_render_frames_from_qpos(paper_env):
    env = paper_env
    q = np.array(env.mj_model.qpos0)
    dis = np.array([[0.5, 0.1, 0.425], [0.6, -0.2, 0.425]])
    goal = np.array([0.0, 0.1, 0.6])
    with render.SceneRenderer(env, W, H) as r:
        assert r.gl_backend != "" and r.model.nq == q.shape[0]
        plain = r.render(q, dis)
        with_goal = r.render(q, dis, goal, module=0)
        moved = r.render(q, dis + [0.0, 0.05, 0.0])
        frames = render.render_frames(env, np.stack([q, q]), distractors=dis, goals=goal,
                                      renderer=r)
    assert plain.shape == (H, W, 3) and plain.dtype == np.uint8
    assert not np.array_equal(plain, with_goal)  # the goal marker is drawn
    assert not np.array_equal(plain, moved)  # distractors are placed from their positions
    assert len(frames) == 2 and np.array_equal(frames[0], frames[1])
    with pytest.raises(ValueError, match="qpos must have shape"):
        render.render_frames(env, np.zeros(3), width=W, height=H)


def test_save_mp4(tmp_path):
    import imageio_ffmpeg

    frames = [np.full((H, W, 3), 40 * i, np.uint8) for i in range(5)]
    path = render.save_video(frames, tmp_path / "clip.mp4", fps=25)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    decoded = [np.frombuffer(f, np.uint8).reshape(H, W, 3) for f in reader]
    assert tuple(meta["size"]) == (W, H) and len(decoded) == 5
    # Lossy, but each frame keeps its grey level (0, 40, ..., 160) to within a few units.
    assert np.allclose([f.mean() for f in decoded], [40 * i for i in range(5)], atol=4)


def test_mp4_without_ffmpeg_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setattr(render, "ffmpeg_available", lambda: False)
    with pytest.raises(RuntimeError, match="pip install imageio-ffmpeg"):
        render.save_video([np.zeros((H, W, 3), np.uint8)], tmp_path / "clip.mp4")


def test_mp4_refuses_odd_sizes_in_one_line(tmp_path):
    with pytest.raises(ValueError, match="even width and height, got 161x120"):
        render.save_video([np.zeros((H, W + 1, 3), np.uint8)], tmp_path / "odd.mp4")


def _project(scene, point, width, height):
    """Pixel (column, row) of a world point through the scene's OpenGL camera: a mono frame is
    drawn from the average of the two eye cameras (`mjv_averageCamera`), a pinhole with its
    frustum at the near plane (a zero frustum width means: from the aspect ratio)."""
    import mujoco

    cam = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
    forward, up = np.asarray(cam.forward), np.asarray(cam.up)
    right = np.cross(forward, up)
    v = np.asarray(point) - np.asarray(cam.pos)
    depth = v @ forward
    x, y = (v @ right) * cam.frustum_near / depth, (v @ up) * cam.frustum_near / depth
    half_height = (cam.frustum_top - cam.frustum_bottom) / 2
    half_width = cam.frustum_width or half_height * width / height
    column = (x - (cam.frustum_center - half_width)) / (2 * half_width) * width
    row = (cam.frustum_top - y) / (cam.frustum_top - cam.frustum_bottom) * height
    return np.array([column, row])


@pytest.mark.parametrize("goal", [(0.0, 0.1, 0.6), (0.25, -0.15, 0.45), (0.12, 0.0, 0.47)])
def test_the_goal_marker_is_drawn_where_the_camera_projects_the_goal(paper_env, goal):
    # Known answer: the pixels the marker changes centre on the goal's projection through the
    # camera the frame was rendered with (so a goal drawn at a wrong position, or a camera
    # other than the one reported, fails).
    q = np.array(paper_env.mj_model.qpos0)
    with render.SceneRenderer(paper_env, W, H) as r:
        plain = r.render(q)
        marked = r.render(q, goal=np.array(goal), module=0)
        expected = _project(r.renderer.scene, goal, W, H)
    # Reach's marker is yellow: the pixels that turned yellower (the marker's shadow on the
    # table only darkens), as (row, column)
    d = marked.astype(int) - plain
    changed = np.argwhere(d[..., 0] + d[..., 1] - 2 * d[..., 2] > 60)
    assert 4 <= len(changed) < 0.05 * W * H  # a small disc, not the whole frame
    centre = changed.mean(0)[::-1]  # (column, row)
    assert np.abs(centre - expected).max() < 2.0, (centre, expected)


def test_missing_gl_is_one_line_naming_the_fix(paper_env, monkeypatch):
    from curious_bench.core.errors import UserError

    def no_gl(*args, **kwargs):
        raise RuntimeError("cannot initialize EGL\nsecond line")

    monkeypatch.setattr(render.mujoco, "Renderer", no_gl)
    with pytest.raises(UserError) as e:
        render.SceneRenderer(paper_env, W, H)
    assert "\n" not in str(e.value) and "cannot initialize EGL" in str(e.value)
    assert "tools/system-deps.sh" in str(e.value)
