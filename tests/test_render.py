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
