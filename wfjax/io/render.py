"""Offscreen MuJoCo rendering of a humanoid learner's greedy episode: a video (GIF, or MP4 when
``imageio`` with ffmpeg is installed) and a PNG strip of key frames.

The episode is the evaluation's (:func:`wfjax.train.rollout.rollouts`, recording ``qpos`` after
every control step); the frames are then drawn by C MuJoCo (``mujoco.Renderer``) from those
positions (``mj_forward`` per frame, a camera tracking the torso).

GL backend: ``MUJOCO_GL=egl`` by default (headless, no X server; Mesa's software EGL is enough:
Debian/Ubuntu ``apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri``), or ``MUJOCO_GL=osmesa``
(``apt-get install libosmesa6``). The backend is chosen here even when MuJoCo was imported before
with another default (GLFW needs a display). GIFs are written with Pillow (a matplotlib dependency);
MP4 needs ``pip install imageio[ffmpeg]``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .checkpoint import CheckpointError

BACKENDS = ("egl", "osmesa", "glfw")
# what ``import mujoco`` accepts in $MUJOCO_GL on Linux (anything else makes the import itself fail)
MUJOCO_GL_VALUES = ("", "enable", "enabled", "on", "true", "1", "glfw", "glx", "egl", "osmesa",
                    "disable", "disabled", "off", "false", "0")


class RenderError(CheckpointError):
    """Rendering is not possible here (missing GL backend, bad model, unwritable output); one line."""


def check_gl_env() -> None:
    """$MUJOCO_GL must be a value MuJoCo accepts, else ``import mujoco`` raises mid-run: a one-line
    RenderError up front instead (call before anything imports mujoco)."""
    value = os.environ.get("MUJOCO_GL")
    if value is not None and value.lower().strip() not in MUJOCO_GL_VALUES:
        raise RenderError(f"MUJOCO_GL={value!r} is not a MuJoCo GL backend; use egl or osmesa, or unset it")


def _probe(GLContext, backend: str) -> None:
    """Create and free a 1x1 context: a backend whose library is missing fails here, in one line."""
    ctx = GLContext.__new__(GLContext)
    try:
        ctx.__init__(1, 1)
        ctx.make_current()
        ctx.free()
    except Exception as e:  # noqa: BLE001
        ctx.free = lambda: None  # a half-made context must not raise again from __del__
        pkg = {"egl": "libegl1 libegl-mesa0", "osmesa": "libosmesa6", "glfw": "a display (X server)"}[backend]
        raise RenderError(f"MuJoCo GL backend {backend!r} cannot create a context ({type(e).__name__}: "
                          f"{str(e).strip().splitlines()[0] if str(e).strip() else ''}); install {pkg} "
                          f"or set MUJOCO_GL=egl/osmesa") from None


def gl_backend(backend: str | None = None) -> str:
    """Select the MuJoCo GL backend (``backend``, else $MUJOCO_GL, else egl) for ``mujoco.Renderer``
    and check that it can create a context (a one-line RenderError otherwise)."""
    backend = (backend or os.environ.get("MUJOCO_GL") or "egl").lower()
    if backend not in BACKENDS:
        raise RenderError(f"MUJOCO_GL={backend!r} is not supported here; use egl or osmesa")
    os.environ.setdefault("MUJOCO_GL", backend)
    try:
        from mujoco.rendering.classic import gl_context

        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        gl_context.GLContext = GLContext  # mujoco.Renderer looks it up when it is constructed
    except Exception as e:  # noqa: BLE001
        pkg = {"egl": "libegl1 libegl-mesa0", "osmesa": "libosmesa6", "glfw": "a display (X server)"}[backend]
        raise RenderError(f"MuJoCo GL backend {backend!r} unavailable ({type(e).__name__}: "
                          f"{str(e).strip().splitlines()[0] if str(e).strip() else ''}); install {pkg} "
                          f"or set MUJOCO_GL=egl/osmesa") from None
    _probe(GLContext, backend)
    return backend


def robot_height(model) -> float:
    """The vertical span [m] of the geoms not fixed to the world (the robot, not its floor) at the
    model's reference pose."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mine = model.geom_bodyid > 0
    z, r = data.geom_xpos[mine, 2], model.geom_rbound[mine]
    return float((z + r).max() - (z - r).min()) if mine.any() else 1.0


def camera_distance(model) -> float:
    """The tracking camera's distance: 0.65 m for the 0.35 m humanoid, so that it fills most of
    the frame whether it stands, crawls or jumps, and 1.65 × the robot's height for taller robots."""
    return max(0.65, 1.65 * robot_height(model))


def render_frames(model, qpos: np.ndarray, width: int = 480, height: int = 360, track_body: int = 1,
                  distance: float | None = None, azimuth: float = 130.0, elevation: float = -12.0,
                  backend: str | None = None) -> np.ndarray:
    """RGB frames (T, height, width, 3) uint8 of a C MuJoCo ``model`` at the positions ``qpos`` (T, nq),
    seen by a camera that follows the torso (``track_body``) at ``distance`` metres (None:
    :func:`camera_distance`). The model's lights follow
    its centre of mass while rendering (a crawl ends metres from the light over the origin); the
    caller's ``model`` is left unchanged (the settings go to a copy)."""
    import copy

    import mujoco

    gl_backend(backend)
    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise RenderError(f"qpos must have shape (T, {model.nq}), got {qpos.shape}")
    model = copy.copy(model)  # MjModel's copy is a full copy
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    model.light_mode[:] = mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM  # rendering only: lights do not act on physics
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as e:  # noqa: BLE001
        raise RenderError(f"cannot create an offscreen MuJoCo renderer (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): "
                          f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''}") from None
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = track_body
    cam.distance = camera_distance(model) if distance is None else distance
    cam.azimuth, cam.elevation = azimuth, elevation
    data = mujoco.MjData(model)
    frames = np.empty((len(qpos), height, width, 3), np.uint8)
    try:
        for t, q in enumerate(qpos):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            frames[t] = renderer.render()
    finally:
        renderer.close()
    return frames


def write_video(frames: np.ndarray, path, fps: int = 50) -> Path:
    """GIF (Pillow) or MP4 (imageio + ffmpeg) by the file extension; written atomically."""
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    if path.suffix == ".gif":
        from PIL import Image

        imgs = [Image.fromarray(f) for f in frames]
        imgs[0].save(tmp, save_all=True, append_images=imgs[1:], duration=max(1, round(1000 / fps)), loop=0)
    elif path.suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise RenderError("mp4 needs imageio with ffmpeg (pip install 'imageio[ffmpeg]'); "
                              "use video_format=gif") from None
        try:
            imageio.mimwrite(tmp, list(frames), fps=fps, macro_block_size=1)
        except Exception as e:  # noqa: BLE001
            raise RenderError(f"cannot write {path}: {type(e).__name__}: {e}") from None
    else:
        raise RenderError(f"unknown video format {path.suffix!r}; use .gif or .mp4")
    os.replace(tmp, path)
    return path


def frame_strip(frames: np.ndarray, times: np.ndarray, path, count: int = 6, title: str = "") -> Path:
    """PNG of ``count`` evenly spaced key frames labelled with their time."""
    from . import plotting

    plt = plotting.pyplot()
    idx = np.unique(np.linspace(0, len(frames) - 1, count).round().astype(int))
    fig, axes = plt.subplots(1, len(idx), figsize=(2.6 * len(idx), 2.4), squeeze=False)
    for ax, i in zip(axes[0], idx):
        ax.imshow(frames[i])
        ax.set_title(f"t = {times[i]:.2f} s", fontsize=9)
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    plotting._save(fig, path)
    return Path(path)


def render_learner(run, learner: int, qpos, ret: float, video_path, strip_path, fps: int = 50,
                   width: int = 480, height: int = 360) -> dict:
    """Video and key-frame strip of learner ``learner``'s greedy episode (humanoid runs): its
    positions ``qpos`` (T+1, nq) after reset and every control step, as
    :func:`wfjax.train.rollout.rollouts` records them, and its return ``ret``."""
    env = run.env
    if not env.capabilities.renders_video:
        raise RenderError(f"task {run.config.task} has no MuJoCo model to render")
    qpos = np.asarray(qpos)
    stride = max(1, round(1.0 / (fps * env.control_dt)))
    idx = np.arange(0, len(qpos), stride)
    frames = render_frames(env.mj_model, qpos[idx], width, height)
    times = idx * env.control_dt
    fps_eff = max(1, round(1.0 / (stride * env.control_dt)))
    v = write_video(frames, video_path, fps_eff)
    s = frame_strip(frames, times, strip_path,
                    title=f"learner {learner}: greedy {run.config.task}, return {ret:.3f}")
    return {"video": str(v), "frames": str(s)}
