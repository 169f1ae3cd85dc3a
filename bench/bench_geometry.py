#!/usr/bin/env python3
"""Signed-distance throughput: analytic SDF vs point-cloud KD-tree vs mesh queries.

Usage: ``python bench/bench_geometry.py [--points 1000000] [--objects can,mug,...]``.

For each object it times, on the same random points around the object:
  * ``analytic``: :meth:`ObjectModel.signed_distance` (exact union of primitives, with
    closest points and normals) -- the baseline of the ratios;
  * ``cloud``: :func:`geometry.point_cloud_distance` against the object's 1024-point
    surface cloud (scipy cKDTree, all cores) -- the tokenizer's representation;
  * ``cloud-torch``: the torch version (``torch.cdist`` in blocks);
  * ``mesh``: :class:`objects.MeshObject` (KD-tree candidates + exact triangles) on the
    object's triangle mesh;
  * ``trimesh``: ``trimesh.proximity.signed_distance`` (needs the optional ``rtree``;
    reported as n/a without it), on a subset of the points.
Figures are queries per second; ``x analytic`` is the ratio to the analytic baseline.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hoigpt_ros.core import geometry as G  # noqa: E402
from hoigpt_ros.core import objects as objlib  # noqa: E402

DEFAULT_OBJECTS = "ball,can,bottle,mug,banana,laptop"


def _rate(fn: Callable[[np.ndarray], object], points: np.ndarray) -> float:
    """Return queries per second of ``fn`` over ``points`` (best of 2 after a warm-up)."""
    fn(points[:1000])
    best = float("inf")
    for _ in range(2):
        start = time.perf_counter()
        fn(points)
        best = min(best, time.perf_counter() - start)
    return len(points) / best


def _trimesh_rate(mesh, points: np.ndarray) -> Optional[float]:
    try:
        import rtree  # noqa: F401  (trimesh.proximity needs it)
    except ImportError:
        return None
    import trimesh
    sub = points[: max(1000, len(points) // 100)]
    return _rate(lambda p: trimesh.proximity.signed_distance(mesh, p), sub)


def _mesh_object(obj: objlib.ObjectModel, art: float, workdir: str) -> objlib.ObjectModel:
    path = os.path.join(workdir, f"{obj.id}.ply")
    obj.mesh(art).export(path)
    return objlib.load_mesh_object(path, object_id=obj.id, recenter=False)


def bench_object(oid: str, n_points: int, workdir: str) -> Dict[str, Optional[float]]:
    """Rates (queries/s) of every method for one object."""
    import torch
    obj = objlib.get_object(oid)
    art = 1.0 if obj.articulated else 0.0
    lo, hi = obj.bounding_box(art)
    rng = np.random.default_rng(0)
    points = lo - 0.05 + rng.random((n_points, 3)) * (hi - lo + 0.1)
    cloud, normals = obj.sample_surface(1024, articulation=art, seed=0)
    mesh_obj = _mesh_object(obj, art, workdir)
    cloud_t, normals_t = torch.tensor(cloud), torch.tensor(normals)
    sub = points[: max(1000, n_points // 5)]
    return {
        "analytic": _rate(lambda p: obj.signed_distance(p, art), points),
        "cloud": _rate(lambda p: G.point_cloud_distance(p, cloud, normals), points),
        "cloud-torch": _rate(lambda p: G.point_cloud_distance_torch(
            torch.from_numpy(p), cloud_t, normals_t), sub),
        "mesh": _rate(lambda p: mesh_obj.signed_distance(p), sub),
        "trimesh": _trimesh_rate(obj.mesh(art), points),
    }


def _fmt(rate: Optional[float], base: float) -> str:
    if rate is None:
        return f"{'n/a':>10} {'':>7}"
    return f"{rate / 1e6:9.2f}M {rate / base:6.2f}x"


def main(argv: Optional[List[str]] = None) -> int:
    """Run the benchmark and print one row per object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--objects", default=DEFAULT_OBJECTS)
    args = parser.parse_args(argv)
    import torch
    print(f"{args.points} query points per object; {os.cpu_count()} CPU cores, "
          f"torch threads {torch.get_num_threads()}; queries/s (M) and ratio to analytic")
    methods = ["analytic", "cloud", "cloud-torch", "mesh", "trimesh"]
    print(f"{'object':13s}" + "".join(f"{m:>19s}" for m in methods))
    with tempfile.TemporaryDirectory() as workdir:
        for oid in args.objects.split(","):
            rates = bench_object(oid.strip(), args.points, workdir)
            base = rates["analytic"]
            print(f"{oid:13s}" + "".join(f"{_fmt(rates[m], base):>19s}" for m in methods),
                  flush=True)
    print("trimesh n/a: trimesh.proximity needs the optional 'rtree' package")
    return 0


if __name__ == "__main__":
    sys.exit(main())
