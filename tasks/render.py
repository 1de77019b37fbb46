"""Offscreen pictures of episodes: frames, MP4 or GIF (headless, CPU MuJoCo + `mujoco.Renderer`).

The MJX states carry everything a picture needs: `pipeline_state.qpos`, `info["distractors"]` and
the active goal. Frames are drawn from a CPU copy of the scene, `scene.build_mjcf(...,
render_distractors=D)`, whose distractors are collision-free mocap bodies; the active goal is a
translucent sphere added to the rendered scene (coloured like the module's cube; yellow for Reach).

    from curious_bench.tasks import make, render, scripted
    env = make("ModularFetch-4M2D-v2")
    render.record_episode(env, functools.partial(scripted.scripted_action, env),
                          jax.random.PRNGKey(0), module=2, path="pickplace.gif")

OpenGL backend. MuJoCo picks it from `MUJOCO_GL` when `mujoco` is first imported
(`curious_bench.tasks` imports it), and its default is GLFW, which needs a display. When
`MUJOCO_GL` is unset this module switches the Renderer to EGL, which works headless: with a
GPU through its driver, without one through Mesa's software rasteriser (llvmpipe). Set
`MUJOCO_GL` before Python starts to choose another backend (`glfw` with a display; `osmesa`
needs the libosmesa6 package). Debian/Ubuntu packages for headless EGL: libegl1 libopengl0
libegl-mesa0 libgl1-mesa-dri (tools/system-deps.sh). MP4s use the ffmpeg binary of the
imageio-ffmpeg wheel; GIFs are written with Pillow and need nothing else.
"""

from __future__ import annotations

import functools
import os
import pathlib
import platform
import weakref
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from curious_bench.core.errors import UserError

from . import scene
from .modules import CUBE, GRIP

DEFAULT_GL = "egl"
SYSTEM_PACKAGES = "libegl1 libopengl0 libegl-mesa0 libgl1-mesa-dri"  # tools/system-deps.sh's
DEFAULT_WIDTH, DEFAULT_HEIGHT = 320, 240
# A fixed free camera in front of the table (at -x, looking along +x, a little from the side):
# the gripper's workspace in the middle, the distractor lattice (x ~ 0.45..0.65) behind it.
CAMERA = dict(lookat=(0.12, 0.0, 0.47), distance=1.3, azimuth=10.0, elevation=-36.0)
GOAL_RADIUS = 0.02
GOAL_ALPHA = 0.6
_REACH_RGBA = (1.0, 0.85, 0.0)


def use_headless_gl() -> str:
    """Make `mujoco.Renderer` use EGL, or the headless backend `MUJOCO_GL` names; returns it.

    mujoco reads MUJOCO_GL once, at import (which `curious_bench.tasks` does), and without it takes
    GLFW, which needs a display. Renderer looks its GL context class up at construction, so this
    swaps that class in place. Idempotent; called by every renderer this module makes.
    """
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    if platform.system() != "Linux" or wanted not in ("", "egl", "osmesa"):
        return wanted or "default"
    if not wanted:
        wanted = os.environ["MUJOCO_GL"] = DEFAULT_GL  # also for subprocesses
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # older mujoco layouts
        from mujoco import gl_context
    if wanted == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.osmesa import GLContext
    gl_context.GLContext = GLContext
    return wanted


def default_camera(**overrides) -> mujoco.MjvCamera:
    """The fixed free camera (see CAMERA); keyword arguments override its fields."""
    params = {**CAMERA, **overrides}
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = params["lookat"]
    cam.distance = params["distance"]
    cam.azimuth = params["azimuth"]
    cam.elevation = params["elevation"]
    return cam


class Episode(NamedTuple):
    """What a picture needs per frame (numpy, leading axis T frames)."""

    qpos: np.ndarray  # (T, nq)
    distractors: np.ndarray  # (T, D, 3)
    goal: np.ndarray  # (T, 3) the active module's goal
    module: np.ndarray  # (T,) int32
    success: np.ndarray  # (T,) float32, the active module's success


def _state_arrays(state) -> dict[str, jax.Array]:
    """The Episode fields of a (possibly stacked) state, as arrays; traceable."""
    info = state.info
    module = info["module"]
    goals = info["goals"]
    goal = jnp.take_along_axis(goals, module[..., None, None], axis=-2)[..., 0, :]
    return dict(qpos=state.pipeline_state.qpos, distractors=info["distractors"], goal=goal,
                module=module, success=state.metrics["success"])


def episode_from_states(states) -> Episode:
    """An Episode from one state, a state stacked along a leading time axis, or a list of states."""
    if isinstance(states, (list, tuple)):
        parts = [episode_from_states(s) for s in states]
        return Episode(*(np.concatenate(f) for f in zip(*parts)))
    arrays = jax.device_get(_state_arrays(states))
    if np.ndim(arrays["module"]) == 0:
        arrays = {k: np.asarray(v)[None] for k, v in arrays.items()}
    return Episode(**{k: np.asarray(v) for k, v in arrays.items()})


class SceneRenderer:
    """Renders one task's scene from qpos (+ distractors, goal) with a fixed camera."""

    def __init__(self, env, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 camera: mujoco.MjvCamera | None = None, show_goal: bool = True):
        config = env.config
        self.config = config
        self.model = mujoco.MjModel.from_xml_string(scene.build_mjcf(
            config.n_cubes, config.physics, render_distractors=config.n_distractors,
            cube_mass=config.cube_mass))
        self.model.vis.global_.offwidth = max(width, self.model.vis.global_.offwidth)
        self.model.vis.global_.offheight = max(height, self.model.vis.global_.offheight)
        self.model.vis.headlight.ambient[:] = 0.35  # a little brighter than MuJoCo's default
        self.model.vis.headlight.diffuse[:] = 0.5
        self.data = mujoco.MjData(self.model)
        self.camera = camera if camera is not None else default_camera()
        self.show_goal = show_goal
        self._mocap = [int(self.model.body_mocapid[self.model.body(f"distractor{d}").id])
                       for d in range(config.n_distractors)]
        self._goal_rgba = np.array([self._module_rgba(m) for m in config.modules], np.float32)
        try:
            self.gl_backend = use_headless_gl()
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as e:  # PyOpenGL and mujoco raise several kinds when GL is missing
            raise UserError(f"cannot open a headless GL context for rendering "
                            f"(MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}): "
                            f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}; "
                            f"install EGL and Mesa (sh tools/system-deps.sh, or the Debian "
                            f"packages {SYSTEM_PACKAGES})") from None
        # Free the GL context on garbage collection or at exit (not during interpreter teardown).
        self._finalizer = weakref.finalize(self, self.renderer.close)

    def _module_rgba(self, m) -> tuple[float, ...]:
        entity = m.spec.entity
        if entity == GRIP:
            rgb = _REACH_RGBA
        else:
            geom = (self.model.geom(f"cube{m.cube}").id if entity == CUBE else
                    self.model.body_geomadr[self.model.body(f"distractor{m.cube}").id])
            rgb = tuple(self.model.geom_rgba[geom][:3])
        return (*rgb, GOAL_ALPHA)

    def render(self, qpos, distractors=None, goal=None, module=None) -> np.ndarray:
        """One HxWx3 uint8 frame. `goal` (3,) is drawn when given (and show_goal)."""
        qpos = np.asarray(qpos, np.float64)
        if qpos.shape != (self.model.nq,):
            raise ValueError(f"qpos must have shape ({self.model.nq},), got {qpos.shape}")
        self.data.qpos[:] = qpos
        if distractors is not None and self._mocap:
            self.data.mocap_pos[self._mocap] = np.asarray(distractors, np.float64).reshape(-1, 3)
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.camera)
        if self.show_goal and goal is not None:
            rgba = self._goal_rgba[int(module)] if module is not None else (0.1, 0.9, 0.1,
                                                                             GOAL_ALPHA)
            self._add_sphere(np.asarray(goal, np.float64), rgba)
        return self.renderer.render().copy()

    def render_state(self, state) -> np.ndarray:
        ep = episode_from_states(state)
        return self.render(ep.qpos[0], ep.distractors[0], ep.goal[0], ep.module[0])

    def _add_sphere(self, pos, rgba):
        scn = self.renderer.scene
        if scn.ngeom >= scn.maxgeom:
            return
        mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                            np.array([GOAL_RADIUS, 0.0, 0.0]), pos, np.eye(3).reshape(-1),
                            np.asarray(rgba, np.float32))
        scn.ngeom += 1

    def close(self):
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def render_frames(env, states_or_qpos: Any, *, distractors=None, goals=None, modules=None,
                  width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                  camera: mujoco.MjvCamera | None = None, show_goal: bool = True,
                  renderer: SceneRenderer | None = None) -> list[np.ndarray]:
    """HxWx3 uint8 frames of an episode.

    `states_or_qpos` is an `Episode`, a brax State (one, or stacked along a leading time axis), a
    list of States, or a qpos array (T, nq) / (nq,). With qpos, `distractors` (T, D, 3), `goals`
    (T, 3) and `modules` (T,) are optional. Pass `renderer` to reuse a GL context across calls.
    """
    if isinstance(states_or_qpos, Episode):
        ep = states_or_qpos
    elif hasattr(states_or_qpos, "pipeline_state") or (
            isinstance(states_or_qpos, (list, tuple)) and states_or_qpos
            and hasattr(states_or_qpos[0], "pipeline_state")):
        ep = episode_from_states(states_or_qpos)
    else:
        qpos = np.asarray(states_or_qpos)
        qpos = qpos[None] if qpos.ndim == 1 else qpos
        t = qpos.shape[0]

        def per_frame(x, ndim):
            if x is None:
                return [None] * t
            x = np.asarray(x)
            return x[None].repeat(t, 0) if x.ndim == ndim else x

        ep = (qpos, per_frame(distractors, 2), per_frame(goals, 1), per_frame(modules, 0))
    qpos, dis, goal, module = ep[:4]
    own = renderer is None
    renderer = renderer or SceneRenderer(env, width, height, camera, show_goal)
    try:
        return [renderer.render(qpos[i], dis[i], goal[i], module[i]) for i in range(len(qpos))]
    finally:
        if own:
            renderer.close()


FFMPEG_MISSING = ("needs an ffmpeg program (pip install imageio-ffmpeg, or apt-get install "
                  "ffmpeg); save a .gif instead, which needs only Pillow")


def ffmpeg_available() -> bool:
    """Whether imageio-ffmpeg finds an ffmpeg program: $IMAGEIO_FFMPEG_EXE, the static binary
    its wheel ships (a dependency, so a pip install alone can write MP4s), or one on PATH."""
    try:
        import imageio_ffmpeg

        return bool(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        return False


def save_video(frames: Sequence[np.ndarray], path, fps: float = 25) -> pathlib.Path:
    """Write frames to `path`: GIF with Pillow (no ffmpeg needed), anything else (MP4) with
    imageio-ffmpeg (H.264, yuv420p; its bundled ffmpeg binary unless $IMAGEIO_FFMPEG_EXE)."""
    path = pathlib.Path(path)
    frames = [np.asarray(f, np.uint8) for f in frames]
    if not frames:
        raise ValueError("no frames to save")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                       duration=max(int(round(1000 / fps)), 10))
    else:
        if not ffmpeg_available():
            raise RuntimeError(f"writing {path.suffix} {FFMPEG_MISSING}")
        import imageio_ffmpeg

        height, width = frames[0].shape[:2]
        if height % 2 or width % 2:  # H.264 in yuv420p needs even sizes
            raise ValueError(f"MP4 frames need an even width and height, got {width}x{height}; "
                             "render at an even size or save a .gif")
        writer = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps,
                                             macro_block_size=2)
        writer.send(None)  # start the ffmpeg process
        try:
            for frame in frames:
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()
    return path


@functools.partial(jax.jit, static_argnames=("env", "policy_fn", "n_steps"))
def rollout(env, policy_fn: Callable, rng: jax.Array, module, n_steps: int) -> dict:
    """Reset (with `module`, or a drawn one if None) and run `policy_fn(state) -> action` for
    `n_steps` steps under `lax.scan`; the Episode fields of all n_steps + 1 states, stacked.

    Keep `env` and `policy_fn` the same objects across calls to reuse the compiled program.
    """
    state = env.reset(rng, module)

    def body(s, _):
        s = env.step(s, policy_fn(s))
        return s, _state_arrays(s)

    _, traj = jax.lax.scan(body, state, None, length=n_steps)
    first = _state_arrays(state)
    return jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, traj)


def record_episode(env, policy_fn: Callable, rng: jax.Array, module, path, *,
                   n_steps: int | None = None, fps: float | None = None, **render_kwargs
                   ) -> Episode:
    """Roll out `policy_fn(state) -> action` from `env.reset(rng, module)` and save a video.

    `n_steps` defaults to the episode length, `fps` to real time (1 / control dt). E.g.
    `policy_fn=functools.partial(scripted.scripted_action, env)`. Returns the Episode.
    """
    n_steps = env.config.episode_length if n_steps is None else n_steps
    module = None if module is None else jnp.asarray(module, jnp.int32)
    ep = Episode(**{k: np.asarray(v) for k, v in
                    jax.device_get(rollout(env, policy_fn, rng, module, n_steps)).items()})
    frames = render_frames(env, ep, **render_kwargs)
    save_video(frames, path, fps=fps if fps is not None else 1.0 / float(env.dt))
    return ep
