"""Procedural and mesh-backed object models with exact signed distances.

Conventions (shared with the whole project):
  * metres and radians; each object's canonical frame has z up and its origin at the
    centre of its base footprint, so an object resting upright on the table (z = 0) has
    translation z = 0 and identity rotation;
  * articulated objects have one revolute hinge, angle 0 = closed, and every primitive
    belongs to the ``'base'`` part or to the ``'moving'`` part; moving primitives are
    stored at angle 0 and rotated about the hinge (axis and origin in the base frame);
  * primitive sizes follow MuJoCo: box half-extents, cylinder/capsule
    ``[radius, half-length]`` along the primitive's local z, sphere ``[radius]``,
    ellipsoid radii; quaternions in :meth:`ObjectModel.primitives` are ``(w, x, y, z)``
    as MuJoCo wants them (the rest of the project uses ``(x, y, z, w)``).

The signed distance of a procedural object is the minimum over its primitives' exact
signed distances (negative inside). Outside the object that is the exact distance to the
union; inside, where primitives overlap, it is a lower bound of the depth (the depth of
the most-penetrated primitive), which keeps penetration figures conservative.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import rotations as rot
from .errors import UNKNOWN_OBJECT, HOIError, InvalidInput

SPEC_VERSION = 1
PRIMITIVE_TYPES = ("box", "cylinder", "sphere", "capsule", "ellipsoid")
PARTS = ("base", "moving")
MIN_EXTENT_M = 0.01
MAX_EXTENT_M = 2.0
_CHUNK = 1 << 16  # points per SDF block: keeps temporaries in cache
_TINY = 1e-12
_EZ = np.array([0.0, 0.0, 1.0])

Grasp = Dict[str, Any]


# ============================================================ rotations helpers
def _rot_z_to(direction: Sequence[float]) -> np.ndarray:
    """Rotation matrix that takes the local z axis onto ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    axis = np.cross(_EZ, d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.eye(3) if d[2] > 0 else np.diag([1.0, -1.0, -1.0])
    angle = math.atan2(s, float(d[2]))
    return rot.axis_angle_to_matrix(axis / s * angle)


def _rotate_about(vectors: np.ndarray, axis: np.ndarray, angle) -> np.ndarray:
    """Rotate (M, 3) ``vectors`` about unit ``axis`` by ``angle`` (scalar or (M,))."""
    ang = np.asarray(angle, dtype=np.float64)
    if ang.ndim:
        ang = ang[:, None]
    c, s = np.cos(ang), np.sin(ang)
    cross = np.cross(axis, vectors)
    dot = vectors @ axis
    return vectors * c + cross * s + (1.0 - c) * dot[..., None] * axis


def _is_identity(m: np.ndarray) -> bool:
    return bool(np.array_equal(m, np.eye(3)))


def _times3(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v @ m`` for (M, 3) x (3, 3), written out: avoids BLAS threading overhead."""
    return v[:, 0:1] * m[0] + v[:, 1:2] * m[1] + v[:, 2:3] * m[2]


def _quat_wxyz(rotmat: np.ndarray) -> np.ndarray:
    q = rot.matrix_to_quaternion(rotmat)
    return np.array([q[3], q[0], q[1], q[2]])


# ============================================================ primitive SDFs
def _sdf_sphere(q: np.ndarray, size: np.ndarray):
    dist = np.linalg.norm(q, axis=-1)
    safe = np.where(dist > _TINY, dist, 1.0)
    n = np.where((dist > _TINY)[:, None], q / safe[:, None], np.array([0.0, 0.0, 1.0]))
    return dist - size[0], n * size[0], n


def _sdf_box(q: np.ndarray, size: np.ndarray):
    h = size[:3]
    d = np.abs(q) - h
    sgn = np.where(q < 0, -1.0, 1.0)
    clamped = np.clip(q, -h, h)
    diff = q - clamped
    out_dist = np.linalg.norm(diff, axis=-1)
    # Points within 1e-12 m outside use the face branch, which has a defined normal.
    outside = out_dist > _TINY
    # Inside: the nearest face is the one with the largest (least negative) d.
    face = np.argmax(d, axis=-1)
    rows = np.arange(q.shape[0])
    in_n = np.zeros_like(q)
    in_n[rows, face] = sgn[rows, face]
    in_c = q.copy()
    in_c[rows, face] = sgn[rows, face] * h[face]
    safe = np.where(out_dist > _TINY, out_dist, 1.0)[:, None]
    sd = np.where(outside, out_dist, d[rows, face])
    closest = np.where(outside[:, None], clamped, in_c)
    normal = np.where(outside[:, None], diff / safe, in_n)
    return sd, closest, normal


def _radial(q: np.ndarray):
    rho = np.hypot(q[:, 0], q[:, 1])
    ok = rho > _TINY
    safe = np.where(ok, rho, 1.0)
    u = np.stack([np.where(ok, q[:, 0] / safe, 1.0), np.where(ok, q[:, 1] / safe, 0.0)], -1)
    return rho, u


def _sdf_cylinder(q: np.ndarray, size: np.ndarray):
    r, h = size[0], size[1]
    rho, u = _radial(q)
    z = q[:, 2]
    dr, dz = rho - r, np.abs(z) - h
    zs = np.where(z < 0, -1.0, 1.0)
    # Outside: nearest point of the (rho, z) rectangle, mapped back to 3D.
    rc, zc = np.minimum(rho, r), np.clip(z, -h, h)
    er, ez = rho - rc, z - zc
    out_dist = np.hypot(er, ez)
    outside = out_dist > _TINY
    safe = np.where(out_dist > _TINY, out_dist, 1.0)
    out_n = np.concatenate([u * (er / safe)[:, None], (ez / safe)[:, None]], -1)
    out_c = np.concatenate([u * rc[:, None], zc[:, None]], -1)
    side = dr > dz
    side_c = np.concatenate([u * r, z[:, None]], -1)
    cap_c = np.stack([q[:, 0], q[:, 1], zs * h], -1)
    in_c = np.where(side[:, None], side_c, cap_c)
    in_n = np.where(side[:, None], np.concatenate([u, np.zeros((len(q), 1))], -1),
                    np.stack([0 * z, 0 * z, zs], -1))
    sd = np.where(outside, out_dist, np.maximum(dr, dz))
    return (sd, np.where(outside[:, None], out_c, in_c),
            np.where(outside[:, None], out_n, in_n))


def _sdf_capsule(q: np.ndarray, size: np.ndarray):
    r, h = size[0], size[1]
    seg = np.zeros_like(q)
    seg[:, 2] = np.clip(q[:, 2], -h, h)
    v = q - seg
    dist = np.linalg.norm(v, axis=-1)
    ok = dist > _TINY
    safe = np.where(ok, dist, 1.0)
    n = np.where(ok[:, None], v / safe[:, None], np.array([1.0, 0.0, 0.0]))
    return dist - r, seg + r * n, n


def _ellipsoid_root(y: np.ndarray, e: np.ndarray, iters: int = 200) -> np.ndarray:
    """Shifted root ``s = t + min(e)^2`` of sum((e_i y_i / (t + e_i^2))^2) = 1, y >= 0.

    This is Eberly's formulation: the function is convex and decreasing for s > 0, and
    Newton started at the lower bound max_i(e_i y_i - e_i^2) (where one term alone is 1)
    climbs monotonically to the root without overshooting. Working in ``s`` keeps full
    precision when the root sits next to the pole (points on a symmetry plane), where
    each step only grows ``s`` by about 1.5x: hence the generous iteration cap.
    """
    shift = e * e - np.min(e) ** 2  # exactly 0 for the smallest radius
    s = np.max(e * y - shift, axis=-1)
    active = np.ones(len(s), dtype=bool)
    for _ in range(iters):
        ss = s[active]
        den = ss[:, None] + shift
        ratio = e * y[active] / den
        f = np.sum(ratio * ratio, axis=-1) - 1.0
        df = -2.0 * np.sum(ratio * ratio / den, axis=-1)
        step = -f / df
        s[active] = ss + step
        done = np.abs(step) <= 1e-15 * np.abs(ss) + 1e-300
        idx = np.flatnonzero(active)
        active[idx[done]] = False
        if not active.any():
            break
    return s


def _sdf_ellipsoid(q: np.ndarray, size: np.ndarray):
    e = size[:3]
    sgn = np.where(q < 0, -1.0, 1.0)
    # A tiny floor keeps the root finite on the symmetry planes; the closest point then
    # follows the correct limit (Eberly's degenerate case) to ~1e-12 m.
    y = np.maximum(np.abs(q), 1e-12 * float(np.max(e)))
    s = _ellipsoid_root(y, e)
    x = e * e * y / (s[:, None] + (e * e - np.min(e) ** 2)) * sgn
    grad = x / (e * e)
    n = grad / np.linalg.norm(grad, axis=-1, keepdims=True)
    inside = np.sum((q / e) ** 2, axis=-1) < 1.0
    dist = np.linalg.norm(q - x, axis=-1)
    return np.where(inside, -dist, dist), x, n


_SDF = {"sphere": _sdf_sphere, "box": _sdf_box, "cylinder": _sdf_cylinder,
        "capsule": _sdf_capsule, "ellipsoid": _sdf_ellipsoid}


# ============================================================ primitive sampling
def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), _TINY)


def _fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def _ellipsoid_area(e: np.ndarray) -> float:
    # dA = abc * |E^-1 u| dA_sphere; integrate over a dense deterministic sphere grid.
    u = _fibonacci_sphere(20000)
    return float(4.0 * math.pi * np.prod(e) * np.mean(np.linalg.norm(u / e, axis=-1)))


def _sample_box(rng, n, size):
    h = size[:3]
    areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])
    axis = rng.choice(3, size=n, p=areas / areas.sum())
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    pts = (rng.random((n, 3)) * 2.0 - 1.0) * h
    rows = np.arange(n)
    pts[rows, axis] = sign * h[axis]
    nrm = np.zeros((n, 3))
    nrm[rows, axis] = sign
    return pts, nrm


def _sample_sphere(rng, n, size):
    u = _unit_vectors(rng, n)
    return u * size[0], u


def _sample_cylinder(rng, n, size):
    r, h = size[0], size[1]
    side_area, cap_area = 4.0 * math.pi * r * h, math.pi * r * r
    on_side = rng.random(n) < side_area / (side_area + 2.0 * cap_area)
    ang = rng.random(n) * 2.0 * math.pi
    rad = np.where(on_side, r, r * np.sqrt(rng.random(n)))
    cap_sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    z = np.where(on_side, (rng.random(n) * 2.0 - 1.0) * h, cap_sign * h)
    pts = np.stack([rad * np.cos(ang), rad * np.sin(ang), z], -1)
    nrm = np.where(on_side[:, None], np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1),
                   np.stack([0 * ang, 0 * ang, cap_sign], -1))
    return pts, nrm


def _sample_capsule(rng, n, size):
    r, h = size[0], size[1]
    side_area, ball_area = 4.0 * math.pi * r * h, 4.0 * math.pi * r * r
    on_side = rng.random(n) < side_area / (side_area + ball_area)
    u = _unit_vectors(rng, n)
    ang = rng.random(n) * 2.0 * math.pi
    side_n = np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1)
    nrm = np.where(on_side[:, None], side_n, u)
    centre_z = np.where(on_side, (rng.random(n) * 2.0 - 1.0) * h,
                        np.where(u[:, 2] >= 0, h, -h))
    pts = nrm * r
    pts[:, 2] += centre_z
    return pts, nrm


def _sample_ellipsoid(rng, n, size):
    e = size[:3]
    got_p, got_n, count = [], [], 0
    while count < n:
        u = _unit_vectors(rng, 2 * n + 16)
        # Accept with the area-element ratio so the mapped points are area-uniform.
        keep = rng.random(len(u)) < np.min(e) * np.linalg.norm(u / e, axis=-1)
        p = u[keep] * e
        g = p / (e * e)
        got_p.append(p)
        got_n.append(g / np.linalg.norm(g, axis=-1, keepdims=True))
        count += len(p)
    return np.concatenate(got_p)[:n], np.concatenate(got_n)[:n]


_SAMPLERS = {"sphere": _sample_sphere, "box": _sample_box, "cylinder": _sample_cylinder,
             "capsule": _sample_capsule, "ellipsoid": _sample_ellipsoid}


# ============================================================ primitive type
@dataclass(frozen=True)
class Primitive:
    """One solid primitive in its part frame (moving parts at articulation 0)."""

    type: str
    size: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    part: str = "base"

    def sdf_local(self, points: np.ndarray):
        """(sd, closest, normal) for (M, 3) points given in the part frame."""
        if _is_identity(self.rot):
            sd, c, n = _SDF[self.type](points - self.pos, self.size)
            return sd, c + self.pos, n
        q = _times3(points - self.pos, self.rot)
        sd, c, n = _SDF[self.type](q, self.size)
        return sd, _times3(c, self.rot.T) + self.pos, _times3(n, self.rot.T)

    def sd_only(self, points: np.ndarray) -> np.ndarray:
        """Signed distance alone (cheaper: no closest point, no normal, few rotations)."""
        v = points - self.pos
        s = self.size
        if self.type in ("capsule", "cylinder"):
            d = self.rot[:, 2]  # the primitive's axis
            z = v[:, 0] * d[0] + v[:, 1] * d[1] + v[:, 2] * d[2]
            rho2 = np.maximum(np.einsum("ij,ij->i", v, v) - z * z, 0.0)
            if self.type == "capsule":
                dz = z - np.clip(z, -s[1], s[1])
                return np.sqrt(rho2 + dz * dz) - s[0]
            dr, dz = np.sqrt(rho2) - s[0], np.abs(z) - s[1]
            outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
            return np.minimum(np.maximum(dr, dz), 0.0) + outside
        if self.type == "sphere":
            return np.sqrt(np.einsum("ij,ij->i", v, v)) - s[0]
        if self.type == "box":
            q = v if _is_identity(self.rot) else _times3(v, self.rot)
            d = np.abs(q) - s[:3]
            return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(-1), 0.0)
        return self.sdf_local(points)[0]

    def area(self) -> float:
        """Surface area in m^2."""
        s = self.size
        if self.type == "box":
            return 8.0 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
        if self.type == "sphere":
            return 4.0 * math.pi * s[0] ** 2
        if self.type == "cylinder":
            return 4.0 * math.pi * s[0] * s[1] + 2.0 * math.pi * s[0] ** 2
        if self.type == "capsule":
            return 4.0 * math.pi * s[0] * s[1] + 4.0 * math.pi * s[0] ** 2
        return _ellipsoid_area(s)

    def sample(self, rng: np.random.Generator, n: int):
        """``n`` area-uniform surface points and normals in the part frame."""
        p, nrm = _SAMPLERS[self.type](rng, n, self.size)
        return p @ self.rot.T + self.pos, nrm @ self.rot.T

    def half_extents(self) -> np.ndarray:
        """Half-extents of the axis-aligned box around the primitive (part frame)."""
        s, r = self.size, self.rot
        if self.type == "box":
            return np.abs(r) @ s[:3]
        if self.type == "sphere":
            return np.full(3, s[0])
        if self.type == "ellipsoid":
            return np.sqrt((r * s[:3]) ** 2 @ np.ones(3))
        d = np.abs(r[:, 2])
        if self.type == "cylinder":
            return s[0] * np.sqrt(np.clip(1.0 - d * d, 0.0, 1.0)) + s[1] * d
        return s[1] * d + s[0]

    def trimesh(self):
        """Return a watertight trimesh of the primitive in the part frame."""
        import trimesh
        s = self.size
        if self.type == "box":
            m = trimesh.creation.box(extents=2.0 * s[:3])
        elif self.type == "sphere":
            m = trimesh.creation.icosphere(subdivisions=2, radius=s[0])
        elif self.type == "cylinder":
            m = trimesh.creation.cylinder(radius=s[0], height=2.0 * s[1], sections=32)
        elif self.type == "capsule":
            m = trimesh.creation.capsule(height=2.0 * s[1], radius=s[0], count=[16, 16])
        else:
            m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
            m.apply_scale(s[:3])
        tf = np.eye(4)
        tf[:3, :3], tf[:3, 3] = self.rot, self.pos
        m.apply_transform(tf)
        return m


def _prim(kind: str, size, pos, direction=None, part: str = "base") -> Primitive:
    """Build a primitive; ``direction`` is where its local z axis points."""
    r = np.eye(3) if direction is None else _rot_z_to(direction)
    return Primitive(kind, np.asarray(size, dtype=np.float64),
                     np.asarray(pos, dtype=np.float64), r, part)


def _capsule_between(a, b, radius: float, part: str = "base") -> Primitive:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    length = float(np.linalg.norm(b - a))
    return _prim("capsule", [radius, length / 2.0], (a + b) / 2.0, b - a, part)


def _grasp(name: str, center, approach, closing, width: float, part: str = "base") -> Grasp:
    a = np.asarray(approach, dtype=np.float64)
    c = np.asarray(closing, dtype=np.float64)
    return dict(name=name, part=part, center=np.asarray(center, dtype=np.float64),
                approach=a / np.linalg.norm(a), closing_axis=c / np.linalg.norm(c),
                width=float(width))


def _validate_points(points: Any, field: str = "points") -> np.ndarray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"must be a numeric array of shape (..., 3): {exc}", field)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise InvalidInput(f"must have shape (..., 3), got {p.shape}", field)
    if not np.all(np.isfinite(p)):
        raise InvalidInput("contains non-finite values", field)
    return p


# ============================================================ object model
class ObjectModel:
    """Base class of every object: geometry queries in the canonical object frame.

    Attributes: ``id`` (registry id), ``name`` (caption noun), ``category``,
    ``articulated``, ``articulation_range`` ``(lo, hi)`` rad, ``hinge`` (``None`` or
    ``dict(axis, origin, range)`` in the base frame), ``mass`` (kg).
    """

    id: str
    name: str
    category: str
    hinge: Optional[Dict[str, Any]] = None

    @property
    def articulated(self) -> bool:
        """Whether the object has a hinged moving part."""
        return self.hinge is not None

    @property
    def articulation_range(self) -> Tuple[float, float]:
        """Hinge limits in radians (``(0, 0)`` for rigid objects)."""
        if self.hinge is None:
            return (0.0, 0.0)
        lo, hi = self.hinge["range"]
        return (float(lo), float(hi))

    def _check_articulation(self, articulation: Any) -> np.ndarray:
        """Validate and clamp to the hinge range (the physical stop of the hinge)."""
        a = np.asarray(articulation, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise InvalidInput("contains non-finite values", "articulation")
        lo, hi = self.articulation_range
        return np.clip(a, lo, hi)

    # Subclasses implement these.
    def signed_distance(self, points_local: Any, articulation: Any = 0.0):
        """(sd (...), closest (..., 3), normal (..., 3)); negative inside."""
        raise NotImplementedError

    def sample_surface(self, n: int = 1024, articulation: float = 0.0, seed: int = 0):
        """``n`` area-uniform surface points and unit outward normals (n, 3) each."""
        raise NotImplementedError

    def mesh(self, articulation: float = 0.0):
        """Return a ``trimesh.Trimesh`` of the object at ``articulation``."""
        raise NotImplementedError

    def primitives(self, articulation: float = 0.0) -> List[Dict[str, Any]]:
        """Collision/render primitives in the object frame (see module docstring)."""
        raise NotImplementedError

    def grasp_candidates(self, articulation: float = 0.0) -> List[Grasp]:
        """Where a hand can grasp, in the object frame at ``articulation``."""
        raise NotImplementedError

    def bounding_box(self, articulation: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """Axis-aligned ``(lo (3,), hi (3,))`` in the object frame."""
        raise NotImplementedError

    def spec(self) -> Dict[str, Any]:
        """Return a JSON-serializable description that :func:`object_from_spec` rebuilds."""
        raise NotImplementedError

    def part_of(self, points_local: Any, articulation: float = 0.0) -> np.ndarray:
        """Bool (...) mask: True where the nearest surface belongs to the moving part."""
        p = _validate_points(points_local)
        return np.zeros(p.shape[:-1], dtype=bool)

    def inside(self, points_local: Any, articulation: Any = 0.0) -> np.ndarray:
        """Bool (...) mask of points strictly inside the object."""
        return self.signed_distance(points_local, articulation)[0] < 0.0

    def volume(self) -> float:
        """Volume in m^3 at articulation 0 (deterministic Monte-Carlo estimate)."""
        lo, hi = self.bounding_box(0.0)
        pts = lo + np.random.default_rng(12345).random((40000, 3)) * (hi - lo)
        return float(np.mean(self.inside(pts)) * np.prod(hi - lo))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(id={self.id!r}, name={self.name!r})"


class ProceduralObject(ObjectModel):
    """An object built as a union of analytic primitives (see :func:`get_object`)."""

    def __init__(self, object_id: str, name: str, category: str, params: Dict[str, float],
                 prims: List[Primitive], grasps: List[Grasp],
                 hinge: Optional[Dict[str, Any]], density: float) -> None:
        self.id, self.name, self.category = object_id, name, category
        self.params = dict(params)
        self._prims = prims
        self._grasps = grasps
        self.hinge = hinge
        if hinge is not None:
            axis = np.asarray(hinge["axis"], dtype=np.float64)
            self.hinge = dict(axis=axis / np.linalg.norm(axis),
                              origin=np.asarray(hinge["origin"], dtype=np.float64),
                              range=tuple(float(v) for v in hinge["range"]))
        self.density = float(density)
        self._mass: Optional[float] = None
        # Closed-form primitives first so the ellipsoids' culling bound bites.
        self._pass1_order = sorted(range(len(prims)), key=lambda i: prims[i].type == "ellipsoid")

    # ----------------------------------------------------------- transforms
    def _to_part(self, p: np.ndarray, part: str, art) -> np.ndarray:
        if part == "base" or self.hinge is None:
            return p
        o = self.hinge["origin"]
        return _rotate_about(p - o, self.hinge["axis"], -art) + o

    def _from_part(self, v: np.ndarray, part: str, art, is_point: bool) -> np.ndarray:
        if part == "base" or self.hinge is None:
            return v
        o = self.hinge["origin"] if is_point else 0.0
        return _rotate_about(v - o, self.hinge["axis"], art) + o

    # ----------------------------------------------------------- SDF
    def _sdf_block(self, p: np.ndarray, art):
        local = {part: self._to_part(p, part, art) for part in PARTS}
        # Pass 1: the cheap distance of every primitive picks the nearest one;
        # pass 2: closest point and normal only for that primitive.
        best_sd = np.full(len(p), np.inf)
        best_i = np.zeros(len(p), dtype=np.int64)
        for i in self._pass1_order:
            prim = self._prims[i]
            if prim.type == "ellipsoid":  # iterative: only where it can beat the best
                pts = local[prim.part]
                reach = np.linalg.norm(pts - prim.pos, axis=-1) - prim.size[:3].max()
                cand = np.flatnonzero(reach < best_sd)
                sd = prim.sd_only(pts[cand])
                better = sd < best_sd[cand]
                best_sd[cand[better]] = sd[better]
                best_i[cand[better]] = i
                continue
            sd = prim.sd_only(local[prim.part])
            better = sd < best_sd
            best_sd = np.where(better, sd, best_sd)
            best_i[better] = i
        out_sd = np.empty(len(p))
        out_c, out_n = np.empty_like(p), np.empty_like(p)
        for i in np.unique(best_i):
            prim = self._prims[i]
            sel = np.flatnonzero(best_i == i) if len(self._prims) > 1 else slice(None)
            sd, c, n = prim.sdf_local(local[prim.part][sel])
            if prim.part == "moving":
                sub_art = art[sel] if np.ndim(art) else art
                c = self._from_part(c, "moving", sub_art, True)
                n = self._from_part(n, "moving", sub_art, False)
            out_sd[sel], out_c[sel], out_n[sel] = sd, c, n
        return out_sd, out_c, out_n, best_i

    def _query(self, points_local: Any, articulation: Any):
        p = _validate_points(points_local)
        shape = p.shape[:-1]
        flat = p.reshape(-1, 3)
        art = self._check_articulation(articulation)
        per_point = art.ndim > 0
        if per_point:
            try:
                art = np.broadcast_to(art, shape).reshape(-1)
            except ValueError:
                raise InvalidInput(f"shape {art.shape} does not broadcast to the points "
                                   f"{shape}", "articulation")
        outs = [np.empty(len(flat)), np.empty((len(flat), 3)), np.empty((len(flat), 3)),
                np.empty(len(flat), dtype=np.int64)]
        for s in range(0, len(flat), _CHUNK):
            block = slice(s, s + _CHUNK)
            res = self._sdf_block(flat[block], art[block] if per_point else float(art))
            for out, r in zip(outs, res):
                out[block] = r
        return shape, outs

    def signed_distance(self, points_local: Any, articulation: Any = 0.0):
        """Exact union SDF of (..., 3) canonical-frame points.

        ``articulation`` is a scalar or an array broadcastable to the points' leading
        shape; values beyond the hinge range are clamped to it. Returns
        ``(sd (...), closest (..., 3), normal (..., 3))`` with outward unit normals.
        """
        shape, (sd, c, n, _) = self._query(points_local, articulation)
        return sd.reshape(shape), c.reshape(shape + (3,)), n.reshape(shape + (3,))

    def part_of(self, points_local: Any, articulation: float = 0.0) -> np.ndarray:
        """Bool (...) mask: True where the nearest primitive belongs to the moving part."""
        shape, (_, _, _, idx) = self._query(points_local, articulation)
        moving = np.array([p.part == "moving" for p in self._prims])
        return moving[idx].reshape(shape)

    # ----------------------------------------------------------- sampling
    def _sample_round(self, rng: np.random.Generator, m: int, art: float):
        areas = np.array([p.area() for p in self._prims])
        counts = rng.multinomial(m, areas / areas.sum())
        pts, nrm, src = [], [], []
        for i, (prim, k) in enumerate(zip(self._prims, counts)):
            if k == 0:
                continue
            p, n = prim.sample(rng, int(k))
            pts.append(self._from_part(p, prim.part, art, True))
            nrm.append(self._from_part(n, prim.part, art, False))
            src.append(np.full(int(k), i))
        pts, nrm, src = np.concatenate(pts), np.concatenate(nrm), np.concatenate(src)
        # Keep a point only if it is strictly outside every other primitive: then it lies
        # on the union's boundary (shared faces between touching parts are dropped).
        others = np.full(len(pts), np.inf)
        local = {part: self._to_part(pts, part, art) for part in PARTS}
        for i, prim in enumerate(self._prims):
            sd = prim.sdf_local(local[prim.part])[0]
            others = np.where(src == i, others, np.minimum(others, sd))
        keep = np.flatnonzero(others > 1e-9)
        keep = keep[rng.permutation(len(keep))]
        return pts[keep], nrm[keep]

    def sample_surface(self, n: int = 1024, articulation: float = 0.0, seed: int = 0):
        """``n`` area-uniform points on the union surface and their unit normals.

        Deterministic for a given ``seed``; canonical frame at ``articulation``.
        """
        if int(n) != n or n <= 0:
            raise InvalidInput(f"must be a positive integer, got {n}", "n")
        art = float(self._check_articulation(articulation))
        rng = np.random.default_rng(seed)
        got_p, got_n, count = [], [], 0
        while count < n:
            p, nr = self._sample_round(rng, int(1.5 * n) + 64, art)
            got_p.append(p)
            got_n.append(nr)
            count += len(p)
        return np.concatenate(got_p)[:n], np.concatenate(got_n)[:n]

    # ----------------------------------------------------------- exports
    def _placed(self, art: float):
        """(primitive, rotation, position) in the object frame at ``art``."""
        out = []
        for prim in self._prims:
            if prim.part == "moving" and self.hinge is not None:
                r_h = rot.axis_angle_to_matrix(self.hinge["axis"] * art)
                o = self.hinge["origin"]
                out.append((prim, r_h @ prim.rot, r_h @ (prim.pos - o) + o))
            else:
                out.append((prim, prim.rot, prim.pos))
        return out

    def primitives(self, articulation: float = 0.0) -> List[Dict[str, Any]]:
        """Primitives in the object frame: ``{type, size, pos, quat (w,x,y,z), part}``."""
        art = float(self._check_articulation(articulation))
        return [dict(type=p.type, size=p.size.copy(), pos=pos.copy(), quat=_quat_wxyz(r),
                     part=p.part) for p, r, pos in self._placed(art)]

    def mesh(self, articulation: float = 0.0):
        """Concatenated watertight primitive meshes (overlaps are not merged)."""
        import trimesh
        art = float(self._check_articulation(articulation))
        parts = []
        for prim, r, pos in self._placed(art):
            placed = Primitive(prim.type, prim.size, pos, r, prim.part)
            parts.append(placed.trimesh())
        return trimesh.util.concatenate(parts)

    def bounding_box(self, articulation: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """Exact axis-aligned bounds of the union of primitives."""
        art = float(self._check_articulation(articulation))
        los, his = [], []
        for prim, r, pos in self._placed(art):
            ext = Primitive(prim.type, prim.size, pos, r).half_extents()
            los.append(pos - ext)
            his.append(pos + ext)
        return np.min(los, axis=0), np.max(his, axis=0)

    def grasp_candidates(self, articulation: float = 0.0) -> List[Grasp]:
        """Grasps ``{name, part, center, approach, closing_axis, width}`` (object frame).

        ``approach`` points from the hand toward the object; grasps on the moving part
        follow the hinge.
        """
        art = float(self._check_articulation(articulation))
        out = []
        for g in self._grasps:
            g2 = dict(g)
            for key, is_point in (("center", True), ("approach", False),
                                  ("closing_axis", False)):
                g2[key] = self._from_part(g[key][None], g["part"], art, is_point)[0]
            out.append(g2)
        return out

    @property
    def mass(self) -> float:
        """Mass in kg: density of the object type x volume of the union."""
        if self._mass is None:
            self._mass = self.density * self.volume()
        return self._mass

    def spec(self) -> Dict[str, Any]:
        """``{format_version, kind: 'procedural', object_id, params}``."""
        return dict(format_version=SPEC_VERSION, kind="procedural", object_id=self.id,
                    params={k: float(v) for k, v in self.params.items()})


# ============================================================ object builders
# Each builder maps resolved parameters (metres / radians / ratios) to primitives,
# grasps and an optional hinge; moving primitives are placed at articulation 0.
Built = Tuple[List[Primitive], List[Grasp], Optional[Dict[str, Any]]]


def _side_grasps(radius: float, z: float, name: str = "side") -> List[Grasp]:
    """Two side grasps of a vertical cylinder of ``radius`` at height ``z``."""
    return [_grasp(f"{name}_front", [0, 0, z], [0, 1, 0], [1, 0, 0], 2 * radius),
            _grasp(f"{name}_left", [0, 0, z], [-1, 0, 0], [0, 1, 0], 2 * radius)]


def _build_box(p) -> Built:
    h = np.array([p["size_x"], p["size_y"], p["size_z"]]) / 2.0
    prims = [_prim("box", h, [0, 0, h[2]])]
    narrow = [1, 0, 0] if h[0] <= h[1] else [0, 1, 0]
    grasps = [_grasp("top", [0, 0, 1.6 * h[2]], [0, 0, -1], narrow, 2 * min(h[0], h[1])),
              _grasp("side_front", [0, 0, h[2]], [0, 1, 0], [1, 0, 0], 2 * h[0]),
              _grasp("side_left", [0, 0, h[2]], [-1, 0, 0], [0, 1, 0], 2 * h[1])]
    return prims, grasps, None


def _build_can(p) -> Built:
    r, hh = p["radius"], p["height"] / 2.0
    prims = [_prim("cylinder", [r, hh], [0, 0, hh])]
    grasps = _side_grasps(r, hh) + [
        _grasp("top", [0, 0, 2 * hh - 0.2 * r], [0, 0, -1], [1, 0, 0], 2 * r)]
    return prims, grasps, None


def _build_bottle(p) -> Built:
    r, bh = p["radius"], p["body_height"]
    rn, nl = r * p["neck_ratio"], p["neck_length"]
    sh = 0.45 * r  # shoulder height: a flattened ellipsoid cap on the body
    cap_h = 0.35 * r
    top = bh + sh + nl
    prims = [_prim("cylinder", [r, bh / 2], [0, 0, bh / 2]),
             _prim("ellipsoid", [r, r, sh], [0, 0, bh]),
             _prim("cylinder", [rn, (sh + nl) / 2], [0, 0, bh + (sh + nl) / 2]),
             _prim("cylinder", [1.15 * rn, cap_h / 2], [0, 0, top + cap_h / 2])]
    grasps = _side_grasps(r, 0.5 * bh) + [
        _grasp("neck", [0, 0, bh + sh + 0.5 * nl], [0, 1, 0], [1, 0, 0], 2 * rn),
        _grasp("cap_top", [0, 0, top + 0.5 * cap_h], [0, 0, -1], [1, 0, 0], 2.3 * rn)]
    return prims, grasps, None


def _build_ball(p) -> Built:
    r = p["radius"]
    prims = [_prim("sphere", [r], [0, 0, r])]
    grasps = [_grasp("top", [0, 0, r], [0, 0, -1], [1, 0, 0], 2 * r),
              _grasp("side_front", [0, 0, r], [0, 1, 0], [1, 0, 0], 2 * r)]
    return prims, grasps, None


def _arc_capsules(center, radius: float, a0: float, a1: float, thickness: float,
                  segments: int, plane: str) -> List[Primitive]:
    """Capsules along a circular arc (a torus-like handle) in the x-z or x-y plane."""
    angles = np.linspace(a0, a1, segments + 1)
    c = np.asarray(center, dtype=np.float64)
    if plane == "xz":
        pts = [c + radius * np.array([math.cos(a), 0.0, math.sin(a)]) for a in angles]
    else:
        pts = [c + radius * np.array([math.cos(a), math.sin(a), 0.0]) for a in angles]
    return [_capsule_between(pts[i], pts[i + 1], thickness) for i in range(segments)]


def _build_mug(p) -> Built:
    r, h = p["radius"], p["height"]
    rh, th = p["handle_ratio"] * h, p["handle_thickness"]
    prims = [_prim("cylinder", [r, h / 2], [0, 0, h / 2])]
    prims += _arc_capsules([r, 0, h / 2], rh, -math.pi / 2, math.pi / 2, th, 6, "xz")
    grasps = [_grasp("handle", [r + rh, 0, h / 2], [-1, 0, 0], [0, 1, 0], 2 * th),
              _grasp("side_front", [0, 0, h / 2], [0, 1, 0], [1, 0, 0], 2 * r),
              _grasp("top_rim", [0, 0, h - 0.2 * r], [0, 0, -1], [0, 1, 0], 2 * r)]
    return prims, grasps, None


def _build_cup(p) -> Built:
    r, h = p["radius"], p["height"]
    foot = 0.12 * h
    prims = [_prim("cylinder", [0.75 * r, foot / 2 + 0.001], [0, 0, foot / 2 + 0.001]),
             _prim("cylinder", [r, (h - foot) / 2], [0, 0, foot + (h - foot) / 2])]
    grasps = _side_grasps(r, 0.55 * h) + [
        _grasp("top_rim", [0, 0, h - 0.2 * r], [0, 0, -1], [1, 0, 0], 2 * r)]
    return prims, grasps, None


def _build_banana(p) -> Built:
    length, r, bend = p["length"], p["radius"], p["bend"]
    arc_r = length / bend
    segments = 8
    angles = np.linspace(-bend / 2, bend / 2, segments + 1)
    mids = (angles[:-1] + angles[1:]) / 2.0
    # Thickest in the middle, tapering to 45 % at the tips.
    radii = r * (1.0 - 0.55 * (2.0 * np.abs(mids) / bend) ** 2)
    z = float(radii.max())  # the thickest segments rest on the table
    # Centre line bends in the table plane.
    centre = np.stack([arc_r * np.sin(angles), -arc_r * (1 - np.cos(angles)),
                       np.full_like(angles, z)], -1)
    y_mid = (centre[:, 1].max() + centre[:, 1].min()) / 2.0
    centre[:, 1] -= y_mid
    prims = [_capsule_between(centre[i], centre[i + 1], float(radii[i]))
             for i in range(segments)]
    mid_pt = np.array([0.0, -y_mid, z])
    grasps = [_grasp("middle_top", mid_pt, [0, 0, -1], [0, 1, 0], 2 * z),
              _grasp("end_top", centre[1], [0, 0, -1], [0, 1, 0], 2 * float(radii[0]))]
    return prims, grasps, None


def _build_hammer(p) -> Built:
    hl, hr = p["handle_length"], p["handle_radius"]
    head_len, hs = p["head_length"], p["head_size"]
    x0 = -(hl + hs) / 2.0  # centre the bounding box on the origin
    prims = [_prim("cylinder", [hr, hl / 2], [x0 + hl / 2, 0, hs], [1, 0, 0]),
             _prim("box", [hs, head_len / 2, hs], [x0 + hl, 0, hs])]
    grip = [x0 + 0.3 * hl, 0, hs]
    grasps = [_grasp("handle_top", grip, [0, 0, -1], [0, 1, 0], 2 * hr),
              _grasp("handle_side", grip, [0, 1, 0], [0, 0, 1], 2 * hr),
              _grasp("head_top", [x0 + hl, 0, 2 * hs], [0, 0, -1], [1, 0, 0], 2 * hs)]
    return prims, grasps, None


def _build_plate(p) -> Built:
    r, t = p["radius"], p["thickness"]
    prims = [_prim("cylinder", [0.6 * r, 0.2 * t], [0, 0, 0.2 * t]),
             _prim("cylinder", [r, 0.35 * t], [0, 0, 0.65 * t])]
    grasps = [_grasp("rim", [r - 0.3 * t, 0, 0.65 * t], [-1, 0, 0], [0, 0, 1], 0.7 * t),
              _grasp("rim_top", [r - 0.01, 0, t], [0, 0, -1], [1, 0, 0], 0.02)]
    return prims, grasps, None


def _build_spray_bottle(p) -> Built:
    r, bh, hh = p["radius"], p["body_height"], p["head_height"]
    rn, neck = 0.45 * r, 0.2 * r
    hz = bh + neck + hh / 2
    prims = [_prim("cylinder", [r, bh / 2], [0, 0, bh / 2]),
             _prim("cylinder", [rn, neck / 2 + 0.001], [0, 0, bh + neck / 2]),
             _prim("box", [0.7 * r, 0.4 * r, hh / 2], [0.2 * r, 0, hz]),
             _prim("cylinder", [0.12 * r, 0.25 * r], [1.15 * r, 0, hz + 0.2 * hh], [1, 0, 0]),
             _capsule_between([0.85 * r, 0, hz - 0.1 * hh], [1.05 * r, 0, hz - 0.6 * hh],
                              0.1 * r)]
    grasps = _side_grasps(r, 0.5 * bh, "body") + [
        _grasp("neck", [0, 0, bh + neck / 2], [1, 0, 0], [0, 1, 0], 2 * rn),
        _grasp("head", [0.2 * r, 0, hz], [0, 0, -1], [0, 1, 0], 0.8 * r)]
    return prims, grasps, None


def _build_pan(p) -> Built:
    r, d, hl = p["radius"], p["depth"], p["handle_length"]
    hr = 0.012
    prims = [_prim("cylinder", [r, d / 2], [0, 0, d / 2]),
             _capsule_between([0.9 * r, 0, 0.8 * d], [r + hl, 0, 0.8 * d], hr)]
    grasps = [_grasp("handle", [r + 0.6 * hl, 0, 0.8 * d], [0, 0, -1], [0, 1, 0], 2 * hr),
              _grasp("rim", [-r, 0, d], [1, 0, 0], [0, 0, 1], 0.3 * d)]
    return prims, grasps, None


def _build_phone(p) -> Built:
    h = np.array([p["width"], p["length"], p["thickness"]]) / 2.0
    prims = [_prim("box", h, [0, 0, h[2]])]
    grasps = [_grasp("pinch_sides", [0, 0, h[2]], [0, 0, -1], [1, 0, 0], 2 * h[0]),
              _grasp("edge", [0, -h[1], h[2]], [0, 1, 0], [0, 0, 1], 2 * h[2])]
    return prims, grasps, None


def _build_egg(p) -> Built:
    a, b = p["length"] / 2.0, p["width"] / 2.0
    prims = [_prim("ellipsoid", [a, b, b], [0, 0, b])]
    grasps = [_grasp("top", [0, 0, b], [0, 0, -1], [0, 1, 0], 2 * b),
              _grasp("ends", [0, 0, b], [0, 0, -1], [1, 0, 0], 2 * a)]
    return prims, grasps, None


def _lid_hinge(back_y: float, z: float, hi: float) -> Dict[str, Any]:
    # Axis -x: a positive angle lifts the front (-y) edge of a lid hinged at the back.
    return dict(axis=[-1.0, 0.0, 0.0], origin=[0.0, back_y, z], range=(0.0, hi))


def _build_box_lid(p) -> Built:
    hx, hy, hz, lt = p["size_x"] / 2, p["size_y"] / 2, p["size_z"] / 2, p["lid_thickness"]
    base_top = 2 * hz - lt
    prims = [_prim("box", [hx, hy, base_top / 2], [0, 0, base_top / 2]),
             _prim("box", [hx, hy, lt / 2], [0, 0, base_top + lt / 2], part="moving")]
    grasps = [_grasp("lid_front_edge", [0, -hy, base_top + lt / 2], [0, 1, 0], [0, 0, 1],
                     lt, "moving"),
              _grasp("lid_top", [0, -0.7 * hy, 2 * hz], [0, 0, -1], [0, 1, 0],
                     0.6 * hy, "moving"),
              _grasp("base_side", [0, 0, base_top / 2], [0, 1, 0], [1, 0, 0], 2 * hx)]
    return prims, grasps, _lid_hinge(hy, base_top, p["max_angle"])


def _build_laptop(p) -> Built:
    hx, hy = p["width"] / 2, p["depth"] / 2
    bt, st = p["base_thickness"], p["screen_thickness"]
    prims = [_prim("box", [hx, hy, bt / 2], [0, 0, bt / 2]),
             _prim("box", [hx, hy, st / 2], [0, 0, bt + st / 2], part="moving")]
    grasps = [_grasp("screen_front_edge", [0, -hy, bt + st / 2], [0, 1, 0], [0, 0, 1],
                     st, "moving"),
              _grasp("screen_corner", [hx, -hy, bt + st / 2], [-1, 0, 0], [0, 0, 1],
                     st, "moving"),
              _grasp("base_front", [0, -hy, bt / 2], [0, 1, 0], [0, 0, 1], bt)]
    return prims, grasps, _lid_hinge(hy, bt, p["max_angle"])


def _build_waffle_iron(p) -> Built:
    r, bh, lh = p["radius"], p["base_height"], p["lid_height"]
    hw, hlen, ht = 0.35 * r, 0.3 * r, 0.008
    prims = [_prim("cylinder", [r, bh / 2], [0, 0, bh / 2]),
             _prim("box", [hw, hlen / 2, ht], [0, -(r + hlen / 2) + 0.005, 0.5 * bh]),
             _prim("box", [0.5 * r, 0.06 * r, 0.5 * bh], [0, r, 0.5 * bh]),
             _prim("cylinder", [r, lh / 2], [0, 0, bh + lh / 2], part="moving"),
             _prim("box", [hw, hlen / 2, ht], [0, -(r + hlen / 2) + 0.005, bh + 0.5 * lh],
                   part="moving")]
    handle = [0, -(r + 0.6 * hlen), bh + 0.5 * lh]
    grasps = [_grasp("lid_handle", handle, [0, 1, 0], [0, 0, 1], 2 * ht, "moving"),
              _grasp("lid_handle_top", handle, [0, 0, -1], [1, 0, 0], 2 * hw, "moving"),
              _grasp("base_handle", [0, -(r + 0.6 * hlen), 0.5 * bh], [0, 1, 0], [0, 0, 1],
                     2 * ht)]
    return prims, grasps, _lid_hinge(r, bh, p["max_angle"])


@dataclass(frozen=True)
class Param:
    """An object parameter: default, the scale axis it follows, and a plausible range.

    ``axis`` is 'x', 'y', 'z', 'xy' (geometric mean of sx, sy), 'iso' (cube root of the
    product) or None (a ratio or angle, not scaled).
    """

    default: float
    axis: Optional[str]
    lo: float
    hi: float


@dataclass(frozen=True)
class ObjectType:
    """A registered procedural object type."""

    name: str
    category: str
    density: float  # kg/m^3 of the solid union (hollow objects get an effective value)
    params: Dict[str, Param]
    build: Callable[[Dict[str, float]], Built]


def _ptab(**kw: Tuple[float, Optional[str], float, float]) -> Dict[str, Param]:
    return {k: Param(*v) for k, v in kw.items()}


_REGISTRY: Dict[str, ObjectType] = {
    "box": ObjectType("box", "container", 250.0, _ptab(
        size_x=(0.16, "x", 0.08, 0.30), size_y=(0.12, "y", 0.06, 0.22),
        size_z=(0.10, "z", 0.04, 0.20)), _build_box),
    "can": ObjectType("can", "container", 900.0, _ptab(
        radius=(0.033, "xy", 0.025, 0.045), height=(0.12, "z", 0.08, 0.18)), _build_can),
    "bottle": ObjectType("bottle", "container", 800.0, _ptab(
        radius=(0.035, "xy", 0.025, 0.045), body_height=(0.16, "z", 0.12, 0.22),
        neck_ratio=(0.4, None, 0.3, 0.5), neck_length=(0.05, "z", 0.03, 0.07)),
        _build_bottle),
    "ball": ObjectType("ball", "toy", 400.0, _ptab(
        radius=(0.035, "iso", 0.02, 0.11)), _build_ball),
    "mug": ObjectType("mug", "kitchenware", 650.0, _ptab(
        radius=(0.04, "xy", 0.03, 0.05), height=(0.095, "z", 0.07, 0.12),
        handle_ratio=(0.3, None, 0.24, 0.36), handle_thickness=(0.007, "iso", 0.005, 0.01)),
        _build_mug),
    "cup": ObjectType("cup", "kitchenware", 300.0, _ptab(
        radius=(0.04, "xy", 0.03, 0.05), height=(0.09, "z", 0.06, 0.12)), _build_cup),
    "banana": ObjectType("banana", "food", 950.0, _ptab(
        length=(0.19, "iso", 0.15, 0.23), radius=(0.018, "iso", 0.014, 0.022),
        bend=(1.0, None, 0.6, 1.4)), _build_banana),
    "hammer": ObjectType("hammer", "tool", 1500.0, _ptab(
        handle_length=(0.25, "x", 0.2, 0.32), handle_radius=(0.013, "iso", 0.01, 0.016),
        head_length=(0.1, "y", 0.08, 0.13), head_size=(0.022, "iso", 0.018, 0.028)),
        _build_hammer),
    "plate": ObjectType("plate", "kitchenware", 1200.0, _ptab(
        radius=(0.12, "xy", 0.09, 0.15), thickness=(0.016, "z", 0.01, 0.022)), _build_plate),
    "spray_bottle": ObjectType("spray bottle", "container", 600.0, _ptab(
        radius=(0.035, "xy", 0.028, 0.042), body_height=(0.17, "z", 0.13, 0.2),
        head_height=(0.06, "z", 0.045, 0.07)), _build_spray_bottle),
    "pan": ObjectType("pan", "kitchenware", 500.0, _ptab(
        radius=(0.12, "xy", 0.09, 0.15), depth=(0.045, "z", 0.03, 0.06),
        handle_length=(0.18, "x", 0.14, 0.22)), _build_pan),
    "phone": ObjectType("phone", "electronics", 2100.0, _ptab(
        width=(0.072, "x", 0.065, 0.08), length=(0.15, "y", 0.13, 0.17),
        thickness=(0.008, "z", 0.007, 0.01)), _build_phone),
    "egg": ObjectType("egg", "food", 1030.0, _ptab(
        length=(0.06, "x", 0.05, 0.07), width=(0.044, "iso", 0.038, 0.05)), _build_egg),
    "box_lid": ObjectType("box", "articulated", 300.0, _ptab(
        size_x=(0.2, "x", 0.12, 0.3), size_y=(0.14, "y", 0.08, 0.2),
        size_z=(0.08, "z", 0.05, 0.14), lid_thickness=(0.012, "z", 0.008, 0.02),
        max_angle=(1.9, None, 1.6, 2.2)), _build_box_lid),
    "laptop": ObjectType("laptop", "articulated", 900.0, _ptab(
        width=(0.32, "x", 0.28, 0.38), depth=(0.22, "y", 0.19, 0.26),
        base_thickness=(0.015, "z", 0.012, 0.02), screen_thickness=(0.007, "z", 0.005, 0.01),
        max_angle=(2.3, None, 2.0, 2.5)), _build_laptop),
    "waffle_iron": ObjectType("waffle iron", "articulated", 700.0, _ptab(
        radius=(0.11, "xy", 0.09, 0.13), base_height=(0.05, "z", 0.04, 0.07),
        lid_height=(0.035, "z", 0.025, 0.045), max_angle=(1.6, None, 1.3, 1.9)),
        _build_waffle_iron),
}


# ============================================================ public constructors
def list_objects() -> List[str]:
    """Ids of the procedural objects, sorted."""
    return sorted(_REGISTRY)


def _object_type(object_id: Any) -> ObjectType:
    if not isinstance(object_id, str) or object_id not in _REGISTRY:
        raise HOIError(f"unknown object {object_id!r}; known: {', '.join(list_objects())}",
                       "object_id", UNKNOWN_OBJECT)
    return _REGISTRY[object_id]


def _scale_vector(scale: Any) -> np.ndarray:
    try:
        s = np.asarray(scale, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInput(f"must be a number or 3 numbers, got {scale!r}", "scale")
    if s.size == 1:
        s = np.repeat(s, 3)
    if s.size != 3 or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InvalidInput(f"must be a positive number or 3 positive numbers, got {scale!r}",
                           "scale")
    return s


def _axis_factor(s: np.ndarray, axis: Optional[str]) -> float:
    if axis is None:
        return 1.0
    if axis == "xy":
        return float(math.sqrt(s[0] * s[1]))
    if axis == "iso":
        return float(np.cbrt(np.prod(s)))
    return float(s["xyz".index(axis)])


def _resolve_params(kind: ObjectType, scale: np.ndarray, params: Dict[str, Any]):
    unknown = sorted(set(params) - set(kind.params))
    if unknown:
        raise InvalidInput(f"unknown parameter(s) {unknown}; known: {sorted(kind.params)}",
                           f"params.{unknown[0]}")
    out = {}
    for key, spec in kind.params.items():
        value = params.get(key, spec.default)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise InvalidInput(f"must be a number, got {value!r}", f"params.{key}")
        if not math.isfinite(value) or value <= 0:
            raise InvalidInput(f"must be a positive finite number, got {value}",
                               f"params.{key}")
        if spec.axis is None and not spec.lo <= value <= spec.hi:
            raise InvalidInput(f"must be in [{spec.lo}, {spec.hi}], got {value}",
                               f"params.{key}")
        out[key] = value * _axis_factor(scale, spec.axis)
    return out


def _check_extent(model: ObjectModel, field: str) -> None:
    lo, hi = model.bounding_box(0.0)
    extent = float(np.max(hi - lo))
    if extent > MAX_EXTENT_M or extent < MIN_EXTENT_M:
        raise InvalidInput(
            f"object size {extent:.4g} m is outside [{MIN_EXTENT_M}, {MAX_EXTENT_M}] m; "
            f"pass a --scale that brings it into range (metres expected)", field)


def get_object(object_id: str, scale: Any = 1.0, **params: Any) -> ObjectModel:
    """Build a procedural object; ``scale`` (number or per-axis (sx, sy, sz)) scales the sizes.

    ``params`` override the type's defaults (see ``_REGISTRY``); lengths in metres,
    ratios and angles unscaled. Unknown ids raise :class:`HOIError` with
    ``code = UNKNOWN_OBJECT``; bad values raise :class:`InvalidInput`.
    """
    kind = _object_type(object_id)
    resolved = _resolve_params(kind, _scale_vector(scale), params)
    prims, grasps, hinge = kind.build(resolved)
    model = ProceduralObject(object_id, kind.name, kind.category, resolved, prims, grasps,
                             hinge, kind.density)
    _check_extent(model, "scale")
    return model


def make_random_object(object_id: str, rng: Optional[np.random.Generator] = None
                       ) -> ObjectModel:
    """Build an object of type ``object_id`` with every parameter drawn in its range."""
    kind = _object_type(object_id)
    rng = np.random.default_rng() if rng is None else rng
    params = {k: float(rng.uniform(p.lo, p.hi)) for k, p in kind.params.items()}
    return get_object(object_id, **params)


def object_from_spec(spec: Any) -> ObjectModel:
    """Rebuild an object from :meth:`ObjectModel.spec` (a dict or its JSON string)."""
    if isinstance(spec, str):
        try:
            spec = json.loads(spec)
        except json.JSONDecodeError as exc:
            raise InvalidInput(f"not valid JSON: {exc}", "spec")
    if not isinstance(spec, dict):
        raise InvalidInput(f"must be a dict, got {type(spec).__name__}", "spec")
    kind = spec.get("kind", "procedural")
    if kind == "procedural":
        params = spec.get("params", {})
        if not isinstance(params, dict):
            raise InvalidInput("must be a dict", "spec.params")
        return get_object(spec.get("object_id"), **params)
    if kind == "mesh":
        if "path" not in spec:
            raise InvalidInput("mesh spec needs a 'path'", "spec.path")
        return load_mesh_object(spec["path"], spec.get("object_id"), spec.get("scale", 1.0),
                                recenter=bool(spec.get("recenter", True)))
    raise InvalidInput(f"must be 'procedural' or 'mesh', got {kind!r}", "spec.kind")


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
