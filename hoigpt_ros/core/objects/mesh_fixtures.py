"""Real-shaped test objects as mesh files: a mug, a bottle and a banana.

:func:`write_object_mesh` writes one of :data:`FIXTURE_KINDS` as an OBJ file (metres,
z up, resting on z = 0) for the tests, the docs and the hands benchmark. They are
built here from closed, consistently wound surfaces so that their signed distance is
exact, and none is convex, so MuJoCo needs their decomposition (robot/mujoco_scene/
convex.py):

* ``mug``: a revolved cup (hollow, 4 mm wall) with a tube handle sunk into its wall;
* ``bottle``: a revolved profile (body, shoulder, neck, cap);
* ``banana``: a tapered tube swept along a curved centre line.

Each file is a few tens of KB and the same bytes on every call (the decomposition
cache is keyed by content).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Callable, Dict, List, Sequence, Tuple

import numpy as np

from ..errors import InvalidInput

SEGMENTS = 40  # vertices around each revolved ring or tube cross-section


def _revolve(profile: Sequence[Tuple[float, float]], segments: int = SEGMENTS):
    """Vertices and faces of a closed profile (r, z) revolved about z.

    The profile starts and ends on the axis (r = 0); those two points become poles.
    """
    pts = np.asarray(profile, dtype=np.float64)
    if pts[0, 0] != 0.0 or pts[-1, 0] != 0.0:
        raise InvalidInput("a revolved profile must start and end on the axis", "profile")
    ang = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    rings = pts[1:-1]
    ring_v = np.stack([rings[:, None, 0] * np.cos(ang)[None],
                       rings[:, None, 0] * np.sin(ang)[None],
                       np.repeat(rings[:, None, 1], segments, axis=1)], axis=-1)
    vertices = np.concatenate([[[0.0, 0.0, pts[0, 1]]], ring_v.reshape(-1, 3),
                               [[0.0, 0.0, pts[-1, 1]]]])
    return vertices, _tube_faces(len(rings), segments, closed_ends=True)


def _tube_faces(rings: int, segments: int, closed_ends: bool) -> np.ndarray:
    """Faces joining ``rings`` rings of ``segments`` vertices (index 0 and last: poles)."""
    faces: List[Tuple[int, int, int]] = []

    def ring(i: int, j: int) -> int:
        return 1 + i * segments + (j % segments)

    for j in range(segments):
        faces.append((0, ring(0, j + 1), ring(0, j)))
        for i in range(rings - 1):
            a, b = ring(i, j), ring(i, j + 1)
            c, d = ring(i + 1, j), ring(i + 1, j + 1)
            faces += [(a, b, d), (a, d, c)]
        if closed_ends:
            faces.append((1 + rings * segments, ring(rings - 1, j), ring(rings - 1, j + 1)))
    return np.asarray(faces, dtype=np.int64)


def _sweep(centre: np.ndarray, radii: np.ndarray, up: np.ndarray,
           segments: int = SEGMENTS):
    """Sweep circles (``radii``) along a polyline ``centre`` (N, 3): a tube capped by poles."""
    tangent = np.gradient(centre, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.cross(tangent, up)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    normal = np.cross(side, tangent)
    ang = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    ring_v = (centre[:, None] + radii[:, None, None]
              * (np.cos(ang)[None, :, None] * side[:, None]
                 + np.sin(ang)[None, :, None] * normal[:, None]))
    start = centre[0] - tangent[0] * radii[0] * 0.5
    end = centre[-1] + tangent[-1] * radii[-1] * 0.5
    vertices = np.concatenate([[start], ring_v.reshape(-1, 3), [end]])
    return vertices, _tube_faces(len(centre), segments, closed_ends=True)


def _mug():
    radius, height, wall, floor = 0.042, 0.100, 0.004, 0.006
    cup = _revolve([(0.0, 0.0), (radius - 0.003, 0.0), (radius, 0.003), (radius, height),
                    (radius - wall, height), (radius - wall, floor), (0.0, floor)])
    # The handle's ends lie inside the wall, so the surface outside the mug is closed.
    theta = np.linspace(-math.pi / 2, math.pi / 2, 25)
    x0 = radius - wall / 2
    centre = np.stack([x0 + 0.032 * np.cos(theta), np.zeros_like(theta),
                       height / 2 + 0.030 * np.sin(theta)], axis=-1)
    handle = _sweep(centre, np.full(len(theta), 0.0065), np.array([0.0, 1.0, 0.0]), 16)
    return [cup, handle]


def _bottle():
    profile = [(0.0, 0.0), (0.033, 0.0), (0.036, 0.004), (0.036, 0.150)]
    for k in range(1, 7):  # the shoulder: a quarter ellipse from body to neck
        a = k / 6 * math.pi / 2
        profile.append((0.013 + 0.023 * math.cos(a), 0.150 + 0.035 * math.sin(a)))
    profile += [(0.013, 0.210), (0.0155, 0.211), (0.0155, 0.232), (0.013, 0.234),
                (0.0, 0.234)]
    return [_revolve(profile)]


def _banana():
    length, bend, thick = 0.19, 1.1, 0.019
    s = np.linspace(0.0, 1.0, 41)
    arc_r = length / bend
    ang = (s - 0.5) * bend
    radii = thick * (1.0 - 0.62 * (2.0 * s - 1.0) ** 2)
    centre = np.stack([arc_r * np.sin(ang), -arc_r * (1.0 - np.cos(ang)),
                       thick + 0.25 * thick * (2.0 * s - 1.0) ** 2], axis=-1)
    return [_sweep(centre, radii, np.array([0.0, 0.0, 1.0]))]


_BUILDERS: Dict[str, Callable[[], list]] = {"mug": _mug, "bottle": _bottle, "banana": _banana}
FIXTURE_KINDS = tuple(_BUILDERS)


def fixture_mesh(kind: str):
    """Return the ``trimesh.Trimesh`` of fixture ``kind`` (outward normals, z >= 0)."""
    import trimesh

    if kind not in _BUILDERS:
        raise InvalidInput(f"unknown fixture {kind!r}; one of {', '.join(FIXTURE_KINDS)}",
                           "kind")
    parts = []
    for vertices, faces in _BUILDERS[kind]():
        part = trimesh.Trimesh(vertices, faces, process=True)
        trimesh.repair.fix_normals(part)
        parts.append(part)
    mesh = trimesh.util.concatenate(parts)
    mesh.vertices = np.asarray(mesh.vertices) - [0.0, 0.0, float(mesh.bounds[0, 2])]
    return mesh


def write_object_mesh(kind: str, out_dir: os.PathLike) -> Path:
    """Write fixture ``kind`` as ``<out_dir>/<kind>.obj``; return its path."""
    mesh = fixture_mesh(kind)
    os.makedirs(out_dir, exist_ok=True)
    path = Path(out_dir) / f"{kind}.obj"
    lines = [f"# hoigpt fixture {kind}: metres, z up"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(mesh.vertices)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces)]
    path.write_text("\n".join(lines) + "\n")
    return path


__all__ = ["FIXTURE_KINDS", "fixture_mesh", "write_object_mesh"]
