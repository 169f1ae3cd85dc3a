"""Headless rendering of HOI sequences with MuJoCo (GIF, MP4 or PNG).

Each sequence becomes a MuJoCo model built with ``MjSpec``: a checkered table plane at
z = 0, one mocap body per hand capsule (:func:`hoigpt_ros.core.hand.hand_capsules`;
left hand blue, right hand orange, brighter while in contact) and one per object
primitive (or mesh, or a cloud of small spheres when the sequence carries only
``object_points``). Nothing is simulated: every frame sets the mocap poses, runs
``mj_kinematics`` and renders offscreen from one fixed camera framing the whole
sequence. A side-by-side comparison renders a second sequence into its own panel with
the same camera.

The OpenGL context is made here rather than by ``mujoco.Renderer`` so the backend can
fall back: EGL first (``MUJOCO_GL`` defaults to ``egl``), then OSMesa.
"""

from __future__ import annotations

import os  # noqa: F401  (``render.os`` is read by cli.render)

from ...core import headless  # noqa: F401  (MUJOCO_GL is set before mujoco loads)
from .scene import (CONTACT_GAIN, FORMATS, HAND_RGBA, MAX_POINTS, MAX_SIZE, MIN_SIZE, OBJECT_RGBA,
                    POINT_RADIUS, POINT_RGBA, PartPoses, RenderResult, build_scene)
from .frames import (create_gl_context, framing_camera, iter_frames, output_frame_indices,
                     render_images)
from .files import output_format, render_to_file

__all__ = [
    "CONTACT_GAIN", "FORMATS", "HAND_RGBA", "MAX_POINTS", "MAX_SIZE", "MIN_SIZE", "OBJECT_RGBA",
    "POINT_RADIUS", "POINT_RGBA", "PartPoses", "RenderResult", "build_scene", "create_gl_context",
    "framing_camera", "iter_frames", "output_frame_indices", "render_images", "output_format",
    "render_to_file",
]
