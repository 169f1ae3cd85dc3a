"""Pictures of a robot hand alone (``hoigpt hand check``): poses side by side, one PNG.

The hand is drawn with its URDF's visual meshes when it has them (collision geometry
otherwise), with the wrist frame's axes (x red, y green, z blue) at the wrist.
"""

from __future__ import annotations

import os
from typing import Any, List, Sequence, Tuple

import numpy as np

from ..core import headless  # noqa: F401  (MUJOCO_GL is set before mujoco loads)
from ..core.errors import HOIError, InvalidInput
from ..robot import mujoco_scene as ms
from ..robot.mujoco_scene.description import COLLISION_GROUP

import mujoco  # noqa: E402  (after headless)

AXIS_SHARE = 0.8  # axis length as a share of the hand's extent (long enough to show)
AXIS_RGBA = ((0.9, 0.15, 0.15, 1.0), (0.15, 0.75, 0.15, 1.0), (0.15, 0.3, 0.95, 1.0))
WRIST_HEIGHT_M = 0.3  # above the table plane, so the table does not hide the hand
HAND_RGBA = (0.62, 0.62, 0.68, 0.5)  # see-through, so the wrist axes inside the palm show


def has_visual_geoms(scene: ms.HandScene) -> bool:
    """Whether the scene's hands kept visual geoms (built with ``SceneOptions.visual``)."""
    hand = np.isin(scene.geom_category, list(ms.CAT_HAND.values()))
    return bool(scene.options.visual
                and np.any(scene.model.geom_group[hand] != COLLISION_GROUP))


def visual_scene(hand: Any, side: str) -> Tuple[ms.HandScene, bool]:
    """Build a scene of the hand alone with its visual meshes; say whether it has any."""
    desc = ms.describe_hand(hand, side)
    scene = ms.build_scene([desc], None, ms.SceneOptions(object_mode="none", visual=True))
    return scene, has_visual_geoms(scene)


def visible_options(has_visual: bool) -> Any:
    """Scene options that hide the collision geoms when visual ones exist."""
    opt = mujoco.MjvOption()  # MuJoCo's default shows groups 0-2 only
    opt.geomgroup[COLLISION_GROUP] = 0 if has_visual else 1
    return opt


def offscreen_renderer(model: Any, height: int, width: int) -> Any:
    """Open a ``mujoco.Renderer``; a missing GL platform is an HOIError saying what to try."""
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # no GL platform: EGL / OSMesa missing on this machine
        raise HOIError(f"offscreen rendering failed with MUJOCO_GL="
                       f"{os.environ.get('MUJOCO_GL')}: {exc}; try MUJOCO_GL=osmesa",
                       "render") from exc


def _add_axes(viewer_scene: Any, origin: np.ndarray, rotation: np.ndarray,
              length: float) -> None:
    for axis in range(3):
        if viewer_scene.ngeom >= viewer_scene.maxgeom:
            return
        geom = viewer_scene.geoms[viewer_scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                            np.zeros(9), np.asarray(AXIS_RGBA[axis], dtype=np.float32))
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.005, origin,
                             origin + length * rotation[:, axis])
        viewer_scene.ngeom += 1


def _camera(scene: ms.HandScene, data: Any, side: str) -> Tuple[Any, float]:
    """Aim a camera at the hand's geoms; return it and the hand's extent (m)."""
    geoms = np.flatnonzero(scene.geom_category == ms.CAT_HAND[side])
    points = data.geom_xpos[geoms]
    extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
    cam = mujoco.MjvCamera()
    cam.lookat[:] = 0.5 * (points.min(axis=0) + points.max(axis=0))
    cam.distance = max(0.3, 2.4 * extent)
    cam.azimuth, cam.elevation = (-130.0 if side == "right" else 130.0), -30.0
    return cam, extent


def _label(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    font = ImageFont.load_default(size=15)
    for row, text in enumerate(lines):
        xy = (8, 6 + 19 * row)
        draw.rectangle(draw.textbbox(xy, text, font=font), fill=(255, 255, 255))
        draw.text(xy, text, fill=(20, 20, 20), font=font)
    return np.asarray(picture)


def render_hand_poses(hand: Any, side: str, poses: Sequence[Tuple[str, np.ndarray]],
                      path: str, width: int = 480, height: int = 400) -> str:
    """Write one PNG with the hand at each ``(label, joints (J,))`` pose, side by side."""
    if not path.lower().endswith(".png"):
        raise InvalidInput(f"must end in .png, got {path!r}", "out")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InvalidInput(f"no such folder: {folder}", "out")
    scene, has_visual = visual_scene(hand, side)
    material = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_MATERIAL, "hand_mat")
    scene.model.mat_rgba[material] = HAND_RGBA
    data = scene.make_data()
    renderer = offscreen_renderer(scene.model, height, width)
    panels: List[np.ndarray] = []
    wrist = np.array([0.0, 0.0, WRIST_HEIGHT_M])
    try:
        for label, joints in poses:
            ms.set_hand_pose(scene, data, side, wrist, np.array([1.0, 0, 0, 0]), joints)
            mujoco.mj_kinematics(scene.model, data)
            camera, extent = _camera(scene, data, side)
            renderer.update_scene(data, camera, scene_option=visible_options(has_visual))
            _add_axes(renderer.scene, wrist, np.eye(3), AXIS_SHARE * extent)
            geometry = "visual meshes" if has_visual else "collision geometry"
            panels.append(_label(renderer.render().copy(), [
                f"{label} ({geometry})", "wrist frame: x red, y green, z blue"]))
    finally:
        renderer.close()
    import imageio.v2 as imageio
    imageio.imwrite(path, np.concatenate(panels, axis=1))
    return path
