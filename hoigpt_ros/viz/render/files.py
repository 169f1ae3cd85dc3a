"""Rendered frames to files: GIF, MP4 or PNG."""

from __future__ import annotations

import os
from typing import Any, Dict, Optional

import numpy as np

from ...core.errors import InvalidInput
from ...core.sequence import HOISequence
from .scene import FORMATS, RenderResult
from .frames import iter_frames, output_frame_indices, _check_size


def output_format(path: str) -> str:
    """Return the format of ``path`` from its extension (gif, mp4 or png)."""
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise InvalidInput(f"extension must be one of {', '.join(FORMATS)}, got {path!r}",
                           "out")
    return ext


def _mp4_writer(path: str, fps: float):
    import imageio.v2 as imageio
    try:
        import imageio_ffmpeg  # noqa: F401  (the plugin imageio uses for MP4)
    except ImportError as exc:
        raise InvalidInput("MP4 output needs the imageio-ffmpeg package; write a .gif or "
                           ".png instead", "out") from exc
    return imageio.get_writer(path, fps=fps, codec="libx264", quality=7,
                              macro_block_size=1)


def render_to_file(seq: HOISequence, out: str, other: Optional[HOISequence] = None,
                   fps: Optional[float] = None, width: int = 640, height: int = 480,
                   strip: int = 1, progress: bool = True) -> RenderResult:
    """Render ``seq`` (and ``other`` side by side) to ``out`` (.gif, .mp4 or .png).

    ``fps`` is the output frame rate (default the sequence's; frames are resampled in
    time). A PNG holds the middle frame, or ``strip`` evenly spaced frames next to each
    other (each ``width`` x ``height``).
    """
    kind = output_format(out)
    _check_size(width, height)
    if int(strip) < 1:
        raise InvalidInput(f"must be >= 1, got {strip}", "strip")
    seqs = [seq] + ([other] if other is not None else [])
    rate = float(fps) if fps is not None else float(seq.fps)
    frames = [output_frame_indices(s, rate if fps is not None or s is not seq else None)
              for s in seqs]
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    info: Dict[str, Any] = {}
    if kind == "png":
        count = _write_png(seqs, frames, out, width, height, int(strip), info)
    else:
        count = _write_movie(seqs, frames, out, kind, rate, width, height, progress, info)
    return RenderResult(out, count, width * (int(strip) if kind == "png" else 1), height,
                        info.get("backend", ""))


def _write_png(seqs, frames, out: str, width: int, height: int, strip: int,
               info: Dict[str, Any]) -> int:
    import imageio.v2 as imageio
    longest = max(len(f) for f in frames)
    picks = (np.array([longest // 2]) if strip == 1
             else np.linspace(0, longest - 1, strip).round().astype(int))
    chosen = [[f[min(p, len(f) - 1)] for p in picks] for f in frames]
    images = list(iter_frames(seqs, chosen, width, height, info=info))
    imageio.imwrite(out, np.concatenate(images, axis=1))
    return len(images)


def _write_movie(seqs, frames, out: str, kind: str, fps: float, width: int, height: int,
                 progress: bool, info: Dict[str, Any]) -> int:
    import imageio.v2 as imageio
    if kind == "mp4":
        writer = _mp4_writer(out, fps)
    else:  # the pillow GIF plugin takes the frame duration in milliseconds
        writer = imageio.get_writer(out, mode="I", duration=1000.0 / fps, loop=0)
    count = 0
    try:
        for image in iter_frames(seqs, frames, width, height, progress, info):
            writer.append_data(image)
            count += 1
    finally:
        writer.close()
    return count
