"""Sphere proxies fitted to a URDF's collision meshes (third-party hands ship meshes only).

The retargeter's collision queries run on spheres (:mod:`.collisions`): signed distance of a
sphere centre to the object, sphere-sphere gaps between fingers, all batched over frames.
A collision mesh is replaced by spheres once per file: its minimum-volume oriented box
gives the axes; a long, round link (two smaller extents within :data:`ROUND_RATIO`) becomes
a capsule - a chain of spheres along the long axis, inscribed at the ends, with the
cross-section's mean radius. A flat one is a grid of spheres as thick as the slab over
its two larger extents on a finger (the finger-finger checks need radii), and on the palm
(``faces``) is treated like a URDF box: points of zero radius on a grid over the box's
faces (inscribed spheres would leave the rim, where a palm's edge meets an object,
uncovered). Queries then cost the same as on the built-in hands' primitives, whatever the
meshes' triangle counts.
"""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from typing import List, Tuple

import numpy as np

from ...core.errors import InvalidInput

ROUND_RATIO = 1.5  # second / third extent at most this: a round cross-section (capsule)
SPACING = 1.0  # sphere centre spacing, in radii (neighbours overlap by one radius)


def _axis_centres(length: float, radius: float) -> np.ndarray:
    """Centres along one axis of ``length`` covered by spheres of ``radius`` (ends inscribed)."""
    half = max(length / 2.0 - radius, 0.0)
    count = max(1, int(np.ceil(2.0 * half / (SPACING * radius))) + 1) if half > 0 else 1
    return np.linspace(-half, half, count)


def box_surface_points(size: np.ndarray, per_edge: int = 5) -> np.ndarray:
    """Points (S, 3) of a ``per_edge``-per-edge grid on the faces of a box of ``size`` at 0."""
    grid = np.stack(np.meshgrid(*[np.linspace(-0.5, 0.5, per_edge)] * 3, indexing="ij"),
                    -1).reshape(-1, 3)
    return grid[np.abs(grid).max(axis=1) >= 0.5 - 1e-9] * np.asarray(size)


def spheres_for_box(extents: np.ndarray, faces: bool = False
                    ) -> Tuple[np.ndarray, np.ndarray]:
    """Sphere centres (S, 3) and radii (S,) for an axis-aligned box of ``extents`` at 0.

    ``faces``: a flat box becomes zero-radius points on its faces (a palm), else a grid of
    spheres inscribed in the slab.
    """
    order = np.argsort(extents)[::-1]
    e1, e2, e3 = extents[order]
    if e2 <= ROUND_RATIO * e3:  # a capsule along the longest axis
        radius = 0.25 * (e2 + e3)
        grid = [_axis_centres(e1, radius), [0.0], [0.0]]
    elif faces:
        points = box_surface_points(extents)
        return points, np.zeros(len(points))
    else:  # a slab: its thickness sets the radius, a grid covers the two larger extents
        radius = 0.5 * e3
        grid = [_axis_centres(e1, radius), _axis_centres(e2, radius), [0.0]]
    mesh = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1).reshape(-1, 3)
    centres = np.zeros_like(mesh)
    centres[:, order] = mesh
    return centres, np.full(len(centres), radius)


@functools.lru_cache(maxsize=256)
def _fitted(path: str, mtime: float, scale: Tuple[float, float, float], faces: bool
            ) -> Tuple[np.ndarray, np.ndarray]:
    """Spheres (centres (S, 3) in the mesh frame, radii (S,)) of one mesh file, cached."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for a bad file; name the file
        raise InvalidInput(f"cannot read collision mesh {path}: {exc}", "urdf") from None
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    if len(vertices) < 4 or not np.isfinite(vertices).all():
        raise InvalidInput(f"collision mesh {path} has no usable vertices", "urdf")
    points = trimesh.PointCloud(vertices * np.asarray(scale))
    to_box, extents = trimesh.bounds.oriented_bounds(points)
    centres, radii = spheres_for_box(np.maximum(np.asarray(extents), 1e-4), faces)
    from_box = np.linalg.inv(to_box)
    return centres @ from_box[:3, :3].T + from_box[:3, 3], radii


def mesh_spheres(urdf_path: str, mesh: ET.Element, origin: np.ndarray, palm: bool = False
                 ) -> List[Tuple[np.ndarray, float]]:
    """Spheres ``(centre in the link frame, radius)`` standing in for one ``<mesh>``.

    ``palm``: the mesh is on a link no joint moves (a flat one then gets face points).
    """
    from ..retarget_kinematics import resolve_mesh_path

    path = resolve_mesh_path(urdf_path, mesh.get("filename", ""))
    if not os.path.isfile(path):
        raise InvalidInput(f"collision mesh {mesh.get('filename')!r} of {urdf_path} not "
                           f"found (looked for {path})", "urdf")
    try:
        scale = tuple(float(v) for v in (mesh.get("scale") or "1 1 1").split())
    except ValueError:
        scale = ()
    if len(scale) != 3:
        raise InvalidInput(f"{urdf_path}: mesh scale must be three numbers, got "
                           f"{mesh.get('scale')!r}", "urdf")
    centres, radii = _fitted(path, os.path.getmtime(path), scale, palm)
    placed = centres @ origin[:3, :3].T + origin[:3, 3]
    return [(c, float(r)) for c, r in zip(placed, radii)]
