"""Object models: primitives, the object interface, procedural (primitive-union) objects."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .. import rotations as rot
from ..errors import InvalidInput
from .sdf import (_CHUNK, _SAMPLERS, _SDF, _ellipsoid_area, _is_identity, _rot_z_to,
                  _rotate_about, _times3)


SPEC_VERSION = 1


PRIMITIVE_TYPES = ("box", "cylinder", "sphere", "capsule", "ellipsoid")


PARTS = ("base", "moving")


MIN_EXTENT_M = 0.01


MAX_EXTENT_M = 2.0


Grasp = Dict[str, Any]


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
        return [dict(type=p.type, size=p.size.copy(), pos=pos.copy(),
                     quat=rot.matrix_to_quaternion_wxyz(r), part=p.part)
                for p, r, pos in self._placed(art)]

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
