"""Exact signed distances and surface samplers of the primitive shapes (box, cylinder, ...)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .. import rotations as rot


_CHUNK = 1 << 16  # points per SDF block: keeps temporaries in cache


_TINY = 1e-12


_EZ = np.array([0.0, 0.0, 1.0])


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
