"""The hand surface: capsules per bone, their signed distance and surface samples."""

from __future__ import annotations

import functools
from typing import Any, List, NamedTuple, Optional, Tuple

import numpy as np

from ..errors import InvalidInput
from ..array_backend import is_tensor as _is_torch
from .fk import (Array, FINGERS, FINGER_JOINTS, HandFK, REST_JOINTS, REST_KEYPOINTS,
                 rest_template, _MIRROR_VEC, _PALM_BASES, _PALM_RADIUS, _SEGMENT_NAMES,
                 _SEGMENT_RADII, _THENAR, _apply, _check_side, _const, _expand_scale, _float,
                 _norm, _scale_factor)


class _CapsuleSpec(NamedTuple):
    name: str
    joint: int
    p0: np.ndarray  # rest right-hand position, scale 1
    p1: np.ndarray
    radius: float
    proximal_cap: bool  # False where the parent capsule's end sphere covers it


def _capsule_specs() -> List[_CapsuleSpec]:
    specs = []
    for f, name in enumerate(FINGERS):
        segments = _SEGMENT_NAMES.get(name, ("proximal", "middle", "distal"))
        chain = list(FINGER_JOINTS[f]) + [16 + f]
        for k in range(3):
            p0, p1 = REST_KEYPOINTS[chain[k]], REST_KEYPOINTS[chain[k + 1]]
            radius = _SEGMENT_RADII[name][k]
            if k == 2:  # the fingertip keypoint lies on the capsule surface
                p1 = p1 - radius * (p1 - p0) / np.linalg.norm(p1 - p0)
            covered = not (name == "thumb" and k == 0)
            specs.append(_CapsuleSpec(f"{name}_{segments[k]}", int(chain[k]), p0, p1,
                                      radius, not covered))
    for f, name in enumerate(FINGERS[:4]):
        specs.append(_CapsuleSpec(f"palm_{name}", 0, np.array(_PALM_BASES[name]),
                                  REST_JOINTS[FINGER_JOINTS[f, 0]].copy(), _PALM_RADIUS,
                                  True))
    specs.append(_CapsuleSpec("palm_thenar", 0, np.array(_THENAR[0]), np.array(_THENAR[1]),
                              _THENAR[2], True))
    return specs


CAPSULES = _capsule_specs()


CAPSULE_NAMES = tuple(c.name for c in CAPSULES)


_CAP_JOINTS = np.array([c.joint for c in CAPSULES])


_CAP_RADII = np.array([c.radius for c in CAPSULES])


_CAP_P0 = np.stack([c.p0 for c in CAPSULES])


_CAP_P1 = np.stack([c.p1 for c in CAPSULES])


def _side_of(fk: HandFK, side: Optional[str]) -> str:
    side = fk.side if side is None else _check_side(side)
    if side != fk.side:
        raise InvalidInput(f"{side!r} does not match the FK result's side {fk.side!r}",
                           "side")
    return side


def _attached(fk: HandFK, side: str, joint_idx: np.ndarray, rest_points: np.ndarray,
              ) -> Array:
    """World positions of template points rigidly attached to joints ``joint_idx``."""
    joints = fk.joints
    rest = rest_points * _MIRROR_VEC if side == "left" else rest_points
    rest_joints = rest_template(side)[joint_idx]
    s = _expand_scale(_scale_factor(fk.scale, joints), 2)
    offsets = _const(rest - rest_joints, joints) * s
    rotation = fk.transforms[..., joint_idx, :3, :3]
    return joints[..., joint_idx, :] + _apply(rotation, offsets)


def capsule_endpoints(fk: HandFK, side: Optional[str] = None) -> Tuple[Array, Array, Array]:
    """Capsule axes and radii: p0 (..., C, 3), p1 (..., C, 3), radius (C,) or (..., C)."""
    side = _side_of(fk, side)
    p0 = _attached(fk, side, _CAP_JOINTS, _CAP_P0)
    p1 = _attached(fk, side, _CAP_JOINTS, _CAP_P1)
    s = _expand_scale(_scale_factor(fk.scale, p0), 1)
    return p0, p1, _const(_CAP_RADII, p0) * s


CapsuleList = List[Tuple[str, Array, Array, Any]]


def hand_capsules(fk: HandFK, side: Optional[str] = None) -> CapsuleList:
    """Return the hand as capsules: a list of ``(name, p0 (..., 3), p1 (..., 3), radius)``.

    ``radius`` is a float for a scalar hand scale, else a (...) array.
    """
    p0, p1, radii = capsule_endpoints(fk, side)
    out = []
    for c, name in enumerate(CAPSULE_NAMES):
        r = radii[..., c]
        out.append((name, p0[..., c, :], p1[..., c, :], float(r) if r.ndim == 0 else r))
    return out


def _segment_distance(points: Array, p0: Array, p1: Array) -> Array:
    """Distances (..., N, C) from points (..., N, 3) to segments (..., C, 3)."""
    seg = (p1 - p0)[..., None, :, :]
    rel = points[..., :, None, :] - p0[..., None, :, :]
    denom = (seg * seg).sum(-1)
    t = (rel * seg).sum(-1) / (denom + 1e-12)
    t = t.clamp(0.0, 1.0) if _is_torch(t) else np.clip(t, 0.0, 1.0)
    return _norm(rel - t[..., None] * seg)


def hand_signed_distance(points: Array, fk: HandFK, side: Optional[str] = None) -> Array:
    """Signed distance (..., N) from points (..., N, 3) to the capsule hand (< 0 inside)."""
    points = _float(points)
    if _is_torch(fk.joints) and not _is_torch(points):
        points = _const(points, fk.joints)
    if points.ndim < 2 or points.shape[-1] != 3:
        raise InvalidInput(f"must be (..., N, 3), got {tuple(points.shape)}", "points")
    p0, p1, radii = capsule_endpoints(fk, side)
    if _is_torch(points) and not _is_torch(p0):
        p0, p1, radii = (_const(a, points) for a in (p0, p1, radii))
    dist = _segment_distance(points, p0, p1) - radii[..., None, :]
    return dist.min(-1).values if _is_torch(dist) else dist.min(axis=-1)


_SAMPLE_SPACING = 0.006  # m along the capsule axis


_RING = 10  # samples around the axis


_CAP_SAMPLES = 12  # per hemispherical cap


def _orthonormal_basis(axis: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _hemisphere(count: int) -> np.ndarray:
    """``count`` unit vectors on the hemisphere around +w (Fibonacci layout), (count, 3)."""
    i = np.arange(count) + 0.5
    w = 1.0 - i / count  # cos of the polar angle, uniform in area
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - w * w)
    return np.stack([r * np.cos(phi), r * np.sin(phi), w], axis=-1)


def _capsule_samples(spec: _CapsuleSpec) -> Tuple[np.ndarray, np.ndarray]:
    axis = spec.p1 - spec.p0
    length = np.linalg.norm(axis)
    axis = axis / length
    u, v = _orthonormal_basis(axis)
    n_along = max(2, int(round(length / _SAMPLE_SPACING)))
    along = (np.arange(n_along) + 0.5) / n_along * length
    angle = np.arange(_RING) * 2 * np.pi / _RING
    ring = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v  # (R, 3)
    normals = [np.tile(ring, (n_along, 1))]
    points = [spec.p0 + np.repeat(along, _RING)[:, None] * axis + spec.radius * normals[0]]
    frame = np.stack([u, v, axis], axis=-1)
    ends = [(spec.p1, frame)]
    if spec.proximal_cap:
        ends.append((spec.p0, frame * np.array([1.0, -1.0, -1.0])))
    for centre, basis in ends:
        dirs = _hemisphere(_CAP_SAMPLES) @ basis.T
        normals.append(dirs)
        points.append(centre + spec.radius * dirs)
    return np.concatenate(points), np.concatenate(normals)


def _rest_palm_sdf(points: np.ndarray) -> np.ndarray:
    palm = _CAP_JOINTS == 0
    dist = _segment_distance(points, _CAP_P0[palm], _CAP_P1[palm]) - _CAP_RADII[palm]
    return dist.min(axis=-1)


@functools.lru_cache(maxsize=1)
def surface_layout() -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the fixed right-hand sample layout at rest, scale 1.

    Returns ``(points (P, 3), normals (P, 3), joint (P,), capsule (P,))``. Palm samples
    buried inside another palm capsule are dropped (the palm is one rigid part, so that
    never changes with pose).
    """
    pts, nrm, joint, capsule = [], [], [], []
    for c, spec in enumerate(CAPSULES):
        p, n = _capsule_samples(spec)
        if spec.joint == 0:
            keep = _rest_palm_sdf(p) > -1e-4
            p, n = p[keep], n[keep]
        pts.append(p)
        nrm.append(n)
        joint.append(np.full(len(p), spec.joint))
        capsule.append(np.full(len(p), c))
    return (np.concatenate(pts), np.concatenate(nrm), np.concatenate(joint),
            np.concatenate(capsule))


NUM_SURFACE_POINTS = len(surface_layout()[0])


def hand_surface(fk: HandFK, side: Optional[str] = None) -> Tuple[Array, Array]:
    """Surface samples and outward unit normals (..., P, 3) of the posed hand.

    The layout is fixed (:func:`surface_layout`): sample ``i`` is the same anatomical
    place in every frame and for both sides.
    """
    side = _side_of(fk, side)
    rest_points, rest_normals, joint_idx, _ = surface_layout()
    points = _attached(fk, side, joint_idx, rest_points)
    if side == "left":
        rest_normals = rest_normals * _MIRROR_VEC
    rotation = fk.transforms[..., joint_idx, :3, :3]
    normals = _apply(rotation, _const(rest_normals, points))
    return points, normals
