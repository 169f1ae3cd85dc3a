"""Convex parts of an object mesh for MuJoCo, which collides the convex hull of each geom.

A user's mesh (a mug, a bottle) is rarely convex: as one geom MuJoCo would fill the
mug's cavity and the space inside its handle. :func:`convex_parts` returns the mesh
itself when it is convex enough (hull volume within :data:`CONVEX_VOLUME_RATIO` of the
mesh's), else a decomposition, one geom per part:

* ``coacd`` (the registry's CoACD, a requirement of this project): approximate convex
  decomposition with the settings of :data:`COACD_SETTINGS` (~1-15 s for a mesh of a
  few thousand triangles on 2 cores);
* the fallback when ``coacd`` cannot be imported: boxes merged greedily from the voxels
  (pitch: the largest extent / :data:`VOXEL_CELLS`) whose centres lie inside the mesh;
  its surface is off by up to half a pitch (~4 mm for a 10 cm object).

Results are cached on disk by the hash of the (scaled, recentred) vertices and faces
and the method's settings: ``$HOIGPT_CACHE_DIR/convex``, else
``$XDG_CACHE_HOME/hoigpt/convex``, else ``~/.cache/hoigpt/convex``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from ...core.errors import InvalidInput
from ...resources import cache_dir

Part = Tuple[np.ndarray, np.ndarray]  # (V, 3) float64 vertices, (F, 3) int32 faces
CONVEX_VOLUME_RATIO = 1.03  # hull volume / mesh volume at most this: used as it is
MAX_PARTS = 32
COACD_SETTINGS = dict(threshold=0.05, max_convex_hull=MAX_PARTS, resolution=1000,
                      mcts_iterations=60, mcts_nodes=10, mcts_max_depth=2, seed=0)
VOXEL_CELLS = 24
MIN_PART_VOLUME_M3 = 1e-9  # slivers below this are dropped (MuJoCo refuses flat meshes)
CACHE_VERSION = 1
METHODS = ("auto", "coacd", "voxel")


def _have_coacd() -> bool:
    try:
        import coacd  # noqa: F401
    except ImportError:
        return False
    return True


def _method(method: str) -> str:
    if method not in METHODS:
        raise InvalidInput(f"must be one of {', '.join(METHODS)}, got {method!r}",
                           "convex_method")
    if method == "auto":
        return "coacd" if _have_coacd() else "voxel"
    return method


def _key(vertices: np.ndarray, faces: np.ndarray, method: str) -> str:
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    settings = COACD_SETTINGS if method == "coacd" else {"cells": VOXEL_CELLS}
    digest.update(json.dumps([CACHE_VERSION, method, settings], sort_keys=True).encode())
    return digest.hexdigest()[:32]


def _is_convex_enough(tm) -> bool:
    if not tm.is_volume:
        return False
    return float(tm.convex_hull.volume) <= CONVEX_VOLUME_RATIO * abs(float(tm.volume))


def convex_parts(vertices: np.ndarray, faces: np.ndarray, method: str = "auto",
                 cache: Optional[Path] = None) -> List[Part]:
    """Convex parts covering the mesh (object frame); ``[(vertices, faces)]`` if convex.

    ``method`` is ``auto`` (coacd when importable, else voxel boxes), ``coacd`` or
    ``voxel``; ``cache`` overrides :func:`cache_dir`.
    """
    import trimesh

    method = _method(method)
    tm = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64),
                         np.asarray(faces, dtype=np.int64), process=False)
    if _is_convex_enough(tm):
        return [(np.asarray(tm.vertices), np.asarray(tm.faces, dtype=np.int32))]
    path = (cache or cache_dir("convex")) / f"{_key(tm.vertices, tm.faces, method)}.npz"
    cached = _load(path)
    if cached is not None:
        return cached
    parts = _coacd(tm) if method == "coacd" else _voxel_boxes(tm)
    _save(path, parts)
    return parts


def _load(path: Path) -> Optional[List[Part]]:
    try:
        with np.load(path) as data:
            count = int(data["count"])
            return [(data[f"v{i}"].astype(np.float64), data[f"f{i}"].astype(np.int32))
                    for i in range(count)]
    except (OSError, KeyError, ValueError):
        return None  # absent or unreadable: decompose again and overwrite


def _save(path: Path, parts: List[Part]) -> None:
    """Write atomically (a temporary file renamed), so a reader never sees half a file."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"count": np.array(len(parts))}
        for i, (v, f) in enumerate(parts):
            arrays[f"v{i}"], arrays[f"f{i}"] = v, f
        fd, tmp = tempfile.mkstemp(suffix=".npz", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only cache only costs the decomposition next time


def _coacd(tm) -> List[Part]:
    import coacd

    coacd.set_log_level("error")
    # Watertight input needs no manifold remeshing (the slow part: 10 s -> 2 min).
    mode = "off" if tm.is_volume else "on"
    result = coacd.run_coacd(coacd.Mesh(np.asarray(tm.vertices), np.asarray(tm.faces)),
                             preprocess_mode=mode, **COACD_SETTINGS)
    parts = [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int32))
             for v, f in result if len(f) >= 4]
    parts = [p for p, vol in zip(parts, _volumes(parts)) if vol >= MIN_PART_VOLUME_M3]
    if not parts:
        raise InvalidInput("the convex decomposition returned no parts", "object.mesh")
    return parts


def _voxel_boxes(tm) -> List[Part]:
    """Greedy box merge of the voxels inside the mesh, coarsened until few enough boxes."""
    lo, hi = np.asarray(tm.bounds)
    cells = VOXEL_CELLS
    while True:
        pitch = float((hi - lo).max()) / cells
        boxes = _merge_boxes(_inside_voxels(tm, lo, hi, pitch))
        if len(boxes) <= MAX_PARTS or cells <= 4:
            break
        cells = int(cells * 0.75)
    if not boxes:
        raise InvalidInput("the mesh encloses no volume (open or flat): it cannot be "
                           "decomposed into boxes", "object.mesh")
    return [_box_part(lo + pitch * np.asarray(a), lo + pitch * np.asarray(b))
            for a, b in boxes]


def _inside_voxels(tm, lo: np.ndarray, hi: np.ndarray, pitch: float) -> np.ndarray:
    shape = np.maximum(np.ceil((hi - lo) / pitch).astype(int), 1)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
    centres = lo + (idx.reshape(-1, 3) + 0.5) * pitch
    return (_winding_numbers(tm, centres) > 0.5).reshape(tuple(shape))


def _winding_numbers(tm, points: np.ndarray, chunk: int = 512) -> np.ndarray:
    """Generalised winding number of each point (1 inside a closed mesh, 0 outside).

    The sum of the triangles' solid angles (Van Oosterom and Strackee) over 4 pi; numpy
    only, so no ray-casting back end is needed.
    """
    tri = np.asarray(tm.triangles, dtype=np.float64)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        r = tri[None] - points[s:s + chunk, None, None, :]  # (P, F, 3, 3)
        n = np.linalg.norm(r, axis=-1)
        det = np.einsum("pfi,pfi->pf", r[:, :, 0], np.cross(r[:, :, 1], r[:, :, 2]))
        dots = [np.einsum("pfi,pfi->pf", r[:, :, a], r[:, :, b]) for a, b in
                ((1, 2), (0, 2), (0, 1))]
        den = (n[..., 0] * n[..., 1] * n[..., 2] + dots[0] * n[..., 0]
               + dots[1] * n[..., 1] + dots[2] * n[..., 2])
        out[s:s + chunk] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


def _merge_boxes(filled: np.ndarray) -> List[Tuple[Tuple[int, ...], Tuple[int, ...]]]:
    """Cover the filled voxels with boxes: grow each along x, then y, then z."""
    free = filled.copy()
    boxes = []
    nx, ny, nz = free.shape
    for i, j, k in zip(*np.nonzero(filled)):
        if not free[i, j, k]:
            continue
        x1 = i + 1
        while x1 < nx and free[x1, j, k]:
            x1 += 1
        y1 = j + 1
        while y1 < ny and free[i:x1, y1, k].all():
            y1 += 1
        z1 = k + 1
        while z1 < nz and free[i:x1, j:y1, z1].all():
            z1 += 1
        free[i:x1, j:y1, k:z1] = False
        boxes.append(((i, j, k), (x1, y1, z1)))
    return boxes


def _volumes(parts: List[Part]) -> np.ndarray:
    """Enclosed volume of each closed part (m^3)."""
    import trimesh

    return np.asarray([abs(float(trimesh.Trimesh(v, f, process=False).volume))
                       for v, f in parts], dtype=np.float64)


def mass_shares(parts: List[Part]) -> np.ndarray:
    """Each part's share of the object's mass, by volume (sums to 1)."""
    vol = np.maximum(_volumes(parts), MIN_PART_VOLUME_M3)
    return vol / vol.sum()


def _box_part(a: np.ndarray, b: np.ndarray) -> Part:
    import trimesh

    box = trimesh.creation.box(bounds=np.stack([a, b]))
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int32)


__all__ = ["COACD_SETTINGS", "CONVEX_VOLUME_RATIO", "MAX_PARTS", "METHODS", "Part",
           "cache_dir", "convex_parts", "mass_shares"]
