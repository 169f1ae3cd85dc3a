"""Render a verification replay offscreen to a GIF (imageio) or MP4 (needs imageio-ffmpeg).

The hands are drawn with their URDFs' visual meshes where they have them (the collision
geometry, which the replay measures, is then hidden); otherwise with collision geometry.

Rendering is headless: ``MUJOCO_GL`` defaults to ``egl`` (set before mujoco is imported);
where EGL is missing, run with ``MUJOCO_GL=osmesa``.
"""

from __future__ import annotations

import os
from typing import Any, List, Mapping

import numpy as np

from ..core import headless  # noqa: F401  (MUJOCO_GL is set before mujoco loads)
from ..core.errors import InvalidInput
from ..core.progress import progress_bar
from ..robot import mujoco_scene as ms
from ..robot import verification as ver
from .hand_view import has_visual_geoms, offscreen_renderer, visible_options

import mujoco  # noqa: E402  (after headless)

VIDEO_FORMATS = (".gif", ".mp4")


def _check_output(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext not in VIDEO_FORMATS:
        raise InvalidInput(f"must end in {' or '.join(VIDEO_FORMATS)}, got {path!r}", "render")
    if ext == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401  (the MP4 writer of imageio)
        except ImportError as exc:
            raise InvalidInput("MP4 needs the imageio-ffmpeg package; write a .gif instead",
                               "render") from exc
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InvalidInput(f"no such folder: {folder}", "render")
    return ext


def _camera(tl: ver.Timeline) -> Any:
    cam = mujoco.MjvCamera()
    wrists = np.concatenate([h.wrist_pos for h in tl.hands.values()], axis=0)
    points = np.concatenate([wrists, tl.obj_pos], axis=0)
    cam.lookat[:] = 0.5 * (points.min(axis=0) + points.max(axis=0))
    extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
    cam.distance = max(0.45, 1.6 * extent)
    cam.azimuth, cam.elevation = 150.0, -25.0
    return cam


def render_replay(results: Mapping[str, Any], seq: Any, hand: Any, path: str,
                  config: Any = None, mode: str = "free", fps: float = 30.0,
                  width: int = 480, height: int = 360, obj: Any = None,
                  progress: bool = True) -> str:
    """Replay the plan (``mode`` 'free' or 'scripted') and write the frames to ``path``."""
    import imageio.v2 as imageio
    if mode not in ("free", "scripted"):
        raise InvalidInput(f"must be 'free' or 'scripted', got {mode!r}", "mode")
    if not (0 < fps <= 120) or not (16 <= width <= 1280) or not (16 <= height <= 960):
        raise InvalidInput(f"fps {fps}, size {width}x{height} out of range", "render")
    ext = _check_output(path)
    cfg = ver.load_config(config)
    descs = [ms.describe_hand(hand, side) for side in results]
    geometry = ms.object_geometry(obj) if obj is not None else ms.object_for_sequence(seq)
    options = cfg.scene_options(descs[0].name, mode if geometry else "none")
    options.visual = True  # draw the URDFs' visual meshes; they never collide
    scene = ms.build_scene(descs, geometry, options)
    tl = ver.build_timeline(results, seq, scene, cfg.simulation.settle_time_s)
    frames = _render_frames(scene, tl, fps, width, height, progress)
    if ext == ".gif":
        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps)
    return path


def _render_frames(scene: ms.HandScene, tl: ver.Timeline, fps: float, width: int,
                   height: int, progress: bool) -> List[np.ndarray]:
    every = max(1, int(round(1.0 / (fps * tl.timestep))))
    renderer = offscreen_renderer(scene.model, height, width)
    camera, shown = _camera(tl), visible_options(has_visual_geoms(scene))
    frames: List[np.ndarray] = []
    n = len(tl.step_time)
    bar = progress_bar(total=len(range(0, n, every)) + (1 if (n - 1) % every else 0),
                       desc="rendering", unit="frame", enabled=progress)

    def grab(data: Any, step: int) -> None:
        renderer.update_scene(data, camera, scene_option=shown)
        frames.append(renderer.render().copy())
        bar.update(1)

    try:
        ver.replay(scene, tl, every, on_sample=grab)
    finally:
        renderer.close()
        bar.close()
    return frames
