"""Mesh-backed objects: exact signed distance to a triangle mesh, loading and checks."""

from __future__ import annotations

import functools
import hashlib
import json
import os
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..errors import InvalidInput
from .sdf import _CHUNK
from .model import (Grasp, MAX_EXTENT_M, MIN_EXTENT_M, ObjectModel, SPEC_VERSION, _grasp,
                    _scale_vector, _validate_points)

# Most triangles of a user mesh: the exact signed distance and the convex decomposition
# (robot/mujoco_scene/convex.py) take seconds per 10^4 triangles; decimate bigger scans.
MAX_MESH_TRIANGLES = 200000


# ============================================================ mesh-backed objects
def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Closest points on triangles (a, b, c) to p, all (M, 3) (Voronoi-region test)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2

    def safe(x):
        return np.where(np.abs(x) > 1e-300, x, 1.0)

    denom = safe(va + vb + vc)
    res = a + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]
    # Apply the region tests in reverse priority so the earliest test wins.
    e_bc = (d4 - d3) / safe((d4 - d3) + (d5 - d6))
    res = np.where(((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0))[:, None],
                   b + (c - b) * e_bc[:, None], res)
    res = np.where(((vb <= 0) & (d2 >= 0) & (d6 <= 0))[:, None],
                   a + ac * (d2 / safe(d2 - d6))[:, None], res)
    res = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, res)
    res = np.where(((vc <= 0) & (d1 >= 0) & (d3 <= 0))[:, None],
                   a + ab * (d1 / safe(d1 - d3))[:, None], res)
    res = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, res)
    res = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, res)
    return res


def _face_rings(tm, max_width: int = 32) -> np.ndarray:
    """(F, W) faces sharing a vertex with each face (padded by repeating the face itself).

    Rows wider than ``max_width`` (very high vertex valence) keep the faces whose centroids
    are closest.
    """
    vf = np.asarray(tm.vertex_faces)  # (V, valence), padded with -1
    ring = vf[np.asarray(tm.faces)].reshape(len(tm.faces), -1)
    own = np.arange(len(tm.faces))[:, None]
    ring = np.where(ring < 0, own, ring)
    ring = np.sort(ring, axis=1)
    dup = np.zeros_like(ring, dtype=bool)
    dup[:, 1:] = ring[:, 1:] == ring[:, :-1]
    # Rank the distinct faces by centroid distance (duplicates last), then trim the
    # width to the largest distinct count (at most max_width).
    cen = tm.triangles_center
    d = np.where(dup, np.inf, np.linalg.norm(cen[ring] - cen[:, None, :], axis=-1))
    order = np.argsort(d, axis=1, kind="stable")
    ring = np.take_along_axis(np.where(dup, own, ring), order, axis=1)
    width = min(max_width, int((~dup).sum(axis=1).max()))
    return ring[:, :width]


class MeshObject(ObjectModel):
    """An object backed by a user triangle mesh (rigid, canonical frame as loaded).

    Signed distance: a KD-tree over face centroids and surface samples finds the nearest
    samples; the candidate triangles are the one-ring (faces sharing a vertex) of the
    nearest sample's face plus the faces of the next nearest samples; the exact
    point-triangle distance picks the closest, and the sign comes from that triangle's
    normal (among tied triangles, the one facing the point most directly), which is
    exact for closed, consistently wound meshes. The distance is exact whenever the true
    closest triangle is among the candidates (almost always); otherwise the error is
    bounded by the sample spacing. Throughput is a few 10^4 queries/s on 2 cores (see
    bench/bench_geometry.py): use it for metrics, not in training loops.

    :meth:`primitives` returns one entry ``{type: 'mesh', vertices (V, 3), faces (F, 3),
    pos, quat, part: 'base'}`` (no convex decomposition: none ships with trimesh without
    extra dependencies).
    """

    def __init__(self, object_id: str, tm, path: str, scale: np.ndarray, recenter: bool,
                 density: float = 500.0, extra_samples: int = 3) -> None:
        from scipy.spatial import cKDTree
        self.id, self.name, self.category = object_id, object_id.replace("_", " "), "mesh"
        self.hinge = None
        self.path, self.scale, self.recenter = path, scale, recenter
        self._tm = tm
        self._tri = tm.triangles.copy()
        self._fn = tm.face_normals.copy()
        self.density = density
        self._k = 1 + extra_samples
        self._ring = _face_rings(tm)
        # Few samples (centroids + 2 per face): the one-ring supplies the neighbours, and a
        # small tree keeps queries far from the surface (inside a shell) cheap.
        count = int(np.clip(2 * len(tm.faces), 2000, 200000))
        pts, face = tm.sample(count, return_index=True, seed=0)
        self._sample_face = np.concatenate([face, np.arange(len(tm.faces))])
        self._tree = cKDTree(np.concatenate([pts, tm.triangles_center]))
        self._mass: Optional[float] = None

    def signed_distance(self, points_local: Any, articulation: Any = 0.0):
        """Signed distance to the mesh surface (negative inside); see the class docstring."""
        p = _validate_points(points_local)
        self._check_articulation(articulation)
        shape = p.shape[:-1]
        flat = p.reshape(-1, 3)
        sd, cl, nr = np.empty(len(flat)), np.empty_like(flat), np.empty_like(flat)
        for s in range(0, len(flat), _CHUNK):
            blk = slice(s, s + _CHUNK)
            sd[blk], cl[blk], nr[blk] = self._sdf_block(flat[blk])
        return sd.reshape(shape), cl.reshape(shape + (3,)), nr.reshape(shape + (3,))

    def _sdf_block(self, p: np.ndarray):
        k = min(self._k, self._tree.n)
        _, idx = self._tree.query(p, k=k, workers=-1)
        idx = idx.reshape(len(p), k)
        near_faces = self._sample_face[idx]  # (M, k)
        faces = np.concatenate([self._ring[near_faces[:, 0]], near_faces[:, 1:]], axis=1)
        width = faces.shape[1]
        tri = self._tri[faces.reshape(-1)]
        rep = np.repeat(p, width, axis=0)
        c = _closest_on_triangles(rep, tri[:, 0], tri[:, 1], tri[:, 2]).reshape(
            len(p), width, 3)
        diff = p[:, None, :] - c
        dist = np.linalg.norm(diff, axis=-1)
        fn = self._fn[faces]
        cosang = np.einsum("mkj,mkj->mk", diff, fn) / np.maximum(dist, 1e-300)
        best = dist.min(axis=1, keepdims=True)
        tied = dist <= best * (1.0 + 1e-9) + 1e-12
        pick = np.argmax(np.where(tied, np.abs(cosang), -1.0), axis=1)
        rows = np.arange(len(p))
        d, cc, sign_cos = dist[rows, pick], c[rows, pick], cosang[rows, pick]
        sign = np.where(sign_cos < 0, -1.0, 1.0)
        face_n = fn[rows, pick]
        # Normal: the direction away from the surface where defined, else the face normal.
        away = diff[rows, pick] * (sign / np.maximum(d, 1e-300))[:, None]
        normal = np.where((d > 1e-9)[:, None], away, face_n)
        return sign * d, cc, normal

    def sample_surface(self, n: int = 1024, articulation: float = 0.0, seed: int = 0):
        """Area-uniform samples of the mesh and their face normals."""
        if int(n) != n or n <= 0:
            raise InvalidInput(f"must be a positive integer, got {n}", "n")
        pts, face = self._tm.sample(int(n), return_index=True, seed=seed)
        return np.asarray(pts, dtype=np.float64), self._fn[face].copy()

    def mesh(self, articulation: float = 0.0):
        """Return a copy of the (scaled, recentred) mesh."""
        return self._tm.copy()

    def primitives(self, articulation: float = 0.0) -> List[Dict[str, Any]]:
        """One ``'mesh'`` entry with the vertices and faces (object frame)."""
        return [dict(type="mesh", vertices=np.asarray(self._tm.vertices).copy(),
                     faces=np.asarray(self._tm.faces).copy(), size=np.zeros(3),
                     pos=np.zeros(3), quat=np.array([1.0, 0.0, 0.0, 0.0]), part="base")]

    def bounding_box(self, articulation: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of the vertices."""
        b = np.asarray(self._tm.bounds, dtype=np.float64)
        return b[0].copy(), b[1].copy()

    def grasp_candidates(self, articulation: float = 0.0) -> List[Grasp]:
        """Return generic grasps from the bounding box: a top pinch and a side grasp."""
        lo, hi = self.bounding_box()
        ext, mid = hi - lo, (hi + lo) / 2.0
        narrow = [1, 0, 0] if ext[0] <= ext[1] else [0, 1, 0]
        top = [mid[0], mid[1], lo[2] + 0.8 * ext[2]]
        return [_grasp("top", top, [0, 0, -1], narrow, float(min(ext[0], ext[1]))),
                _grasp("side_front", mid, [0, 1, 0], [1, 0, 0], float(ext[0]))]

    def volume(self) -> float:
        """Return the enclosed volume in m^3 (Monte-Carlo for open meshes)."""
        if self._tm.is_volume:
            return float(abs(self._tm.volume))
        return super().volume()

    def spec(self) -> Dict[str, Any]:
        """``{format_version, kind: 'mesh', object_id, path, scale, recenter}``."""
        return dict(format_version=SPEC_VERSION, kind="mesh", object_id=self.id,
                    path=self.path, scale=[float(v) for v in self.scale],
                    recenter=self.recenter)


def _read_mesh(path: str):
    import trimesh
    if not isinstance(path, (str, os.PathLike)) or not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", "path")
    try:
        loaded = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many types on malformed files
        raise InvalidInput(f"cannot read mesh {path}: {exc}", "path") from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise InvalidInput(f"{path} holds no triangle mesh", "path")
    return loaded


def _checked_mesh(tm, path: str):
    import trimesh
    v = np.asarray(tm.vertices, dtype=np.float64)
    f = np.asarray(tm.faces, dtype=np.int64)
    if len(v) == 0 or len(f) == 0:
        raise InvalidInput(f"{path} has no triangles", "mesh.faces")
    if len(f) > MAX_MESH_TRIANGLES:
        raise InvalidInput(f"{path} has {len(f)} triangles, more than {MAX_MESH_TRIANGLES}; "
                           "decimate it first (e.g. a quadric decimation to 20000)",
                           "mesh.faces")
    if not np.all(np.isfinite(v)):
        raise InvalidInput(f"{path} has non-finite vertex coordinates", "mesh.vertices")
    if f.min() < 0 or f.max() >= len(v):
        raise InvalidInput(f"{path} has face indices outside the vertex list", "mesh.faces")
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                axis=-1)
    scale_len = max(float(np.ptp(v, axis=0).max()), 1e-300)
    good = area > 1e-12 * scale_len ** 2
    if not good.any():
        raise InvalidInput(f"{path}: every triangle is degenerate (zero area)", "mesh.faces")
    if float(np.ptp(v, axis=0).min()) < 1e-6 * scale_len:
        raise InvalidInput(f"{path} is flat (no thickness along one axis): an object the "
                           "hands hold needs a volume", "mesh.vertices")
    return trimesh.Trimesh(vertices=v, faces=f[good], process=True)


def load_mesh_object(path: str, object_id: Optional[str] = None, scale: Any = 1.0,
                     recenter: bool = True) -> ObjectModel:
    """Load an :class:`ObjectModel` backed by an OBJ/STL/PLY mesh (metres after ``scale``).

    With ``recenter`` the mesh is shifted so that its footprint centre is the origin and
    its lowest point is at z = 0 (the project's canonical frame). Errors raise
    :class:`InvalidInput` naming ``path``, ``mesh.faces``, ``mesh.vertices`` or ``scale``.
    """
    s = _scale_vector(scale)
    tm = _checked_mesh(_read_mesh(path), str(path))
    tm.vertices = np.asarray(tm.vertices) * s
    if recenter:
        lo, hi = tm.bounds
        tm.vertices = np.asarray(tm.vertices) - np.array(
            [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    extent = float(np.max(np.ptp(np.asarray(tm.vertices), axis=0)))
    if extent > MAX_EXTENT_M or extent < MIN_EXTENT_M:
        raise InvalidInput(
            f"mesh size {extent:.4g} m after scale {s.tolist()} is outside "
            f"[{MIN_EXTENT_M}, {MAX_EXTENT_M}] m; pass --scale (e.g. 0.001 for millimetres)",
            "scale")
    if object_id is None:
        object_id = os.path.splitext(os.path.basename(str(path)))[0] or "mesh"
    return MeshObject(str(object_id), tm, os.fspath(path), s, recenter)


def _file_stamp(path: Any) -> Tuple[int, int]:
    """(size, mtime in ns) of a file, (-1, -1) when it cannot be read (the load says why)."""
    try:
        st = os.stat(path)
    except (OSError, TypeError, ValueError):
        return -1, -1
    return int(st.st_size), int(st.st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _cached(path: str, stamp: Tuple[int, int], object_id: Optional[str],
            scale: Tuple[float, ...], recenter: bool) -> ObjectModel:
    return load_mesh_object(path, object_id, scale, recenter)


def cached_mesh_object(path: Any, object_id: Optional[str] = None, scale: Any = 1.0,
                       recenter: bool = True) -> ObjectModel:
    """:func:`load_mesh_object`, loaded once per file version (size and mtime).

    The retargeter, the gate and the renders each rebuild a sequence's object from its
    spec; a mesh costs a KD-tree and face rings each time, so they share one.
    """
    s = tuple(_scale_vector(scale).tolist())
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidInput(f"must be a file name, got {type(path).__name__}", "path")
    return _cached(os.fspath(path), _file_stamp(path), object_id, s, bool(recenter))


def mesh_spec(path: Any, scale: Any = 1.0, object_id: Optional[str] = None) -> Dict[str, Any]:
    """Return the spec of a user mesh file, after loading it (so every error shows here).

    Errors are :class:`InvalidInput` naming ``path`` (missing or unreadable),
    ``mesh.faces`` (no triangles, more than :data:`MAX_MESH_TRIANGLES`),
    ``mesh.vertices`` (not finite) or ``scale`` (not positive, or a size outside
    [MIN_EXTENT_M, MAX_EXTENT_M] after scaling).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidInput(f"must be a file name, got {type(path).__name__}", "path")
    s = _scale_vector(scale)
    name = object_id or os.path.splitext(os.path.basename(os.fspath(path)))[0] or "mesh"
    full = os.path.abspath(os.fspath(path))
    cached_mesh_object(full, name, s)
    return dict(format_version=SPEC_VERSION, kind="mesh", object_id=name, path=full,
                scale=[float(v) for v in s], recenter=True)


def mesh_key(spec: Dict[str, Any]) -> str:
    """Identity of a mesh spec: the file's sha256, the scale and the recentring."""
    digest = hashlib.sha256()
    try:
        with open(spec["path"], "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except (OSError, KeyError, TypeError) as exc:
        raise InvalidInput(f"cannot read mesh {spec.get('path')!r}: {exc}", "path") from exc
    scale = _scale_vector(spec.get("scale", 1.0)).round(9).tolist()
    return json.dumps(["mesh", digest.hexdigest(), scale, bool(spec.get("recenter", True))])
