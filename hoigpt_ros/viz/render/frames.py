"""Offscreen frames: the GL context (EGL, then OSMesa), the camera, panels side by side."""

from __future__ import annotations

import importlib.util
import os
import sys
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import mujoco
import numpy as np

from ...core.errors import INTERNAL_ERROR, HOIError, InvalidInput
from ...core.progress import progress_bar
from ...core.sequence import HOISequence
from .scene import MAX_SIZE, MIN_SIZE, build_scene, _Scene


def _backend_order() -> List[str]:
    preferred = os.environ.get("MUJOCO_GL", "egl").strip().lower()
    order = [preferred] if preferred in ("egl", "osmesa") else []
    return order + [b for b in ("egl", "osmesa") if b not in order]


def _preload_triton() -> None:
    """Load triton (torch's compiler, if installed) before any GL context exists.

    Mesa's EGL/OSMesa drivers load their own LLVM; importing triton's native library
    after a context was created crashes the process (seen with torch 2.15 + mesa), so a
    later first use of ``torch.optim`` would segfault. Loading it first is harmless.
    """
    if "triton" in sys.modules or importlib.util.find_spec("triton") is None:
        return
    try:
        importlib.import_module("triton")
    except Exception:  # a broken triton install must not stop rendering
        pass


def create_gl_context(width: int, height: int) -> Tuple[str, Any]:
    """Make an offscreen OpenGL context current (EGL, then OSMesa); ``(backend, ctx)``."""
    _preload_triton()
    errors = []
    for backend in _backend_order():
        try:
            module = importlib.import_module(f"mujoco.{backend}")
            context = module.GLContext(width, height)
            context.make_current()
            return backend, context
        except Exception as exc:  # each backend fails in its own way (OSError, GLError...)
            errors.append(f"{backend}: {type(exc).__name__}: {exc}")
    raise HOIError("no headless OpenGL backend works (" + "; ".join(errors) + "); install "
                   "EGL (libegl1) or OSMesa (libosmesa6)", "render", INTERNAL_ERROR)


class _Panel:
    """Offscreen rendering state for one scene (needs a current GL context)."""

    def __init__(self, scene: _Scene, camera: Any, width: int, height: int) -> None:
        self.scene, self.camera = scene, camera
        self.viewport = mujoco.MjrRect(0, 0, width, height)
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        self.mjv_scene = mujoco.MjvScene(scene.model, maxgeom=max(1000, 2 * scene.model.ngeom))
        self.context = mujoco.MjrContext(scene.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.pixels = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, t: int) -> np.ndarray:
        self.scene.set_frame(t)
        mujoco.mjv_updateScene(self.scene.model, self.scene.data, self.option, self.perturb,
                               self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.mjv_scene)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        mujoco.mjr_render(self.viewport, self.mjv_scene, self.context)
        mujoco.mjr_readPixels(self.pixels, None, self.viewport, self.context)
        return np.flipud(self.pixels).copy()  # OpenGL rows start at the bottom

    def free(self) -> None:
        self.context.free()


def framing_camera(scenes: Sequence[_Scene], aspect: float) -> Any:
    """Return a fixed camera that sees every body of every scene over the whole sequence."""
    low = np.min([s.bounds[0] for s in scenes], axis=0)
    high = np.max([s.bounds[1] for s in scenes], axis=0)
    low, high = np.minimum(low, high), np.maximum(low, high)
    centre = (low + high) / 2.0
    radius = max(float(np.linalg.norm(high - low)) / 2.0 + 0.08, 0.15)
    fovy = np.radians(45.0)
    fit = radius / np.sin(fovy / 2.0) * (1.0 if aspect >= 1.0 else 1.0 / aspect)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = centre
    camera.distance = fit * 0.85
    camera.azimuth = 150.0
    camera.elevation = -35.0
    return camera


def _check_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or not MIN_SIZE <= value <= MAX_SIZE:
            raise InvalidInput(f"must be an integer in [{MIN_SIZE}, {MAX_SIZE}], got {value!r}",
                               name)


def output_frame_indices(seq: HOISequence, fps: Optional[float] = None) -> np.ndarray:
    """Source frame of every output frame when playing ``seq`` at ``fps`` (default: its own)."""
    if fps is None:
        return np.arange(seq.num_frames)
    if not np.isfinite(fps) or fps <= 0:
        raise InvalidInput(f"must be > 0, got {fps}", "fps")
    count = max(1, int(round(seq.duration * fps)))
    src = np.round(np.arange(count) / fps * seq.fps).astype(int)
    return np.minimum(src, seq.num_frames - 1)


def _panel_widths(width: int, panels: int) -> List[int]:
    base = width // panels
    widths = [base] * panels
    widths[-1] += width - base * panels
    if base < MIN_SIZE:
        raise InvalidInput(f"too narrow for {panels} panels", "width")
    return widths


def iter_frames(seqs: Sequence[HOISequence], frames: Sequence[Sequence[int]], width: int,
                height: int, progress: bool = False,
                info: Optional[Dict[str, Any]] = None) -> Iterator[np.ndarray]:
    """Yield (height, width, 3) uint8 images; panel ``i`` shows ``seqs[i]`` at ``frames[i]``.

    Panels sit side by side and share one camera; ``info['backend']`` receives the
    OpenGL backend used.
    """
    _check_size(width, height)
    widths = _panel_widths(width, len(seqs))
    scenes = [build_scene(s.validate(), w, height) for s, w in zip(seqs, widths)]
    camera = framing_camera(scenes, widths[0] / height)
    count = max(len(f) for f in frames)
    backend, context = create_gl_context(max(widths), height)
    if info is not None:
        info["backend"] = backend
    panels = []
    try:
        panels = [_Panel(s, camera, w, height) for s, w in zip(scenes, widths)]
        for i in progress_bar(range(count), desc="render", unit="frame", enabled=progress):
            images = [p.render(int(f[min(i, len(f) - 1)])) for p, f in zip(panels, frames)]
            yield np.concatenate(images, axis=1)
    finally:
        for panel in panels:
            panel.free()
        context.free()


def render_images(seq: HOISequence, frames: Optional[Sequence[int]] = None,
                  width: int = 640, height: int = 480,
                  other: Optional[HOISequence] = None) -> np.ndarray:
    """Render frames (default all) of ``seq`` (and ``other`` beside it) -> (N, H, W, 3)."""
    frames = list(range(seq.num_frames)) if frames is None else [int(f) for f in frames]
    for f in frames:
        if not 0 <= f < seq.num_frames:
            raise InvalidInput(f"frame {f} outside [0, {seq.num_frames})", "frames")
    seqs = [seq] + ([other] if other is not None else [])
    per_panel = [frames] + ([[min(f, other.num_frames - 1) for f in frames]]
                            if other is not None else [])
    return np.stack(list(iter_frames(seqs, per_panel, width, height)))
