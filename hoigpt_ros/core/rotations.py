"""Rotation conversions for numpy arrays and torch tensors, batched over leading axes.

Conventions:
  * rotation matrices act on column vectors, shape (..., 3, 3);
  * 6D is the first two *columns* of the matrix (Zhou et al. 2019), laid out as
    ``[r00, r10, r20, r01, r11, r21]``, shape (..., 6);
  * axis-angle is a 3-vector whose norm is the angle in radians, shape (..., 3);
  * quaternions are ``(x, y, z, w)`` as in ``geometry_msgs/Quaternion``, shape (..., 4).

Every function accepts either a numpy array or a torch tensor and returns the same
kind; torch inputs stay differentiable.
"""

from __future__ import annotations

from typing import Any, Tuple

import numpy as np

from .array_backend import is_tensor as _is_torch, torch

Array = Any  # numpy.ndarray or torch.Tensor

_EPS = 1e-8


def _xp(x: Array):
    """Return the array namespace (numpy or torch) for ``x``."""
    return torch if _is_torch(x) else np


def _stack(parts: list, axis: int, like: Array) -> Array:
    if _is_torch(like):
        return torch.stack(parts, dim=axis)
    return np.stack(parts, axis=axis)


def _norm(x: Array, keepdims: bool = True) -> Array:
    if _is_torch(x):
        return torch.linalg.norm(x, dim=-1, keepdim=keepdims)
    return np.sqrt(_sum_last(x * x, keepdims))


def _cross(a: Array, b: Array) -> Array:
    if _is_torch(a):
        return torch.linalg.cross(a, b, dim=-1)
    return np.cross(a, b)


def _sum_last(x: Array, keepdims: bool = True) -> Array:
    if _is_torch(x):
        return x.sum(dim=-1, keepdim=keepdims)
    total = np.einsum("...i->...", x)  # twice as fast as sum() over a short last axis
    return total[..., None] if keepdims else total


def _where(cond: Array, a: Array, b: Array) -> Array:
    return torch.where(cond, a, b) if _is_torch(cond) else np.where(cond, a, b)


def _as_float(x: Array) -> Array:
    if _is_torch(x):
        return x if x.is_floating_point() else x.double()
    x = np.asarray(x)
    return x if np.issubdtype(x.dtype, np.floating) else x.astype(np.float64)


def _clamp_min(x: Array, lo: float) -> Array:
    return x.clamp_min(lo) if _is_torch(x) else np.maximum(x, lo)


def _transpose(m: Array) -> Array:
    return m.transpose(-1, -2) if _is_torch(m) else np.swapaxes(m, -1, -2)


def skew(v: Array) -> Array:
    """Return the skew-symmetric cross-product matrix of ``v`` (..., 3) -> (..., 3, 3)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = x * 0
    rows = [
        _stack([zero, -z, y], -1, v),
        _stack([z, zero, -x], -1, v),
        _stack([-y, x, zero], -1, v),
    ]
    return _stack(rows, -2, v)


def axis_angle_to_matrix(aa: Array) -> Array:
    """Rodrigues' formula, stable at small angles (Taylor expansion below 1e-4 rad)."""
    aa = _as_float(aa)
    xp = _xp(aa)
    theta2 = _sum_last(aa * aa)  # (..., 1)
    small = theta2 < 1e-8
    safe_theta2 = _where(small, xp.ones_like(theta2), theta2)
    theta = xp.sqrt(safe_theta2)
    a = _where(small, 1.0 - theta2 / 6.0, xp.sin(theta) / theta)
    b = _where(small, 0.5 - theta2 / 24.0, (1.0 - xp.cos(theta)) / safe_theta2)
    k = skew(aa)
    eye = xp.eye(3, dtype=aa.dtype) if not _is_torch(aa) else torch.eye(
        3, dtype=aa.dtype, device=aa.device)
    return eye + a[..., None] * k + b[..., None] * (k @ k)


def matrix_to_quaternion(m: Array) -> Array:
    """Rotation matrix to unit quaternion ``(x, y, z, w)`` with ``w >= 0``.

    Uses the branch with the largest diagonal term for numerical stability.
    """
    m = _as_float(m)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = [
        # w largest
        _stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                m[..., 1, 0] - m[..., 0, 1], 1.0 + trace], -1, m),
        # x largest
        _stack([1.0 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1, m),
        # y largest
        _stack([m[..., 0, 1] + m[..., 1, 0], 1.0 - m00 + m11 - m22,
                m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1, m),
        # z largest
        _stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                1.0 - m00 - m11 + m22, m[..., 1, 0] - m[..., 0, 1]], -1, m),
    ]
    stacked = _stack(candidates, -2, m)  # (..., 4, 4)
    diag = _stack([trace, m00, m11, m22], -1, m)
    if _is_torch(m):
        best = diag.argmax(dim=-1)
        idx = best[..., None, None].expand(*best.shape, 1, 4)
        q = torch.gather(stacked, -2, idx).squeeze(-2)
    else:
        best = diag.argmax(axis=-1)
        q = np.take_along_axis(stacked, best[..., None, None], axis=-2)[..., 0, :]
    q = q / _norm(q)
    return _where(q[..., 3:4] < 0, -q, q)


def quaternion_to_matrix(q: Array) -> Array:
    """Quaternion ``(x, y, z, w)`` (normalised here) to rotation matrix."""
    q = _as_float(q)
    q = q / _norm(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        _stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1, q),
        _stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1, q),
        _stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1, q),
    ]
    return _stack(rows, -2, q)


def quaternion_to_axis_angle(q: Array) -> Array:
    """Quaternion ``(x, y, z, w)`` to axis-angle (angle in [0, pi])."""
    q = _as_float(q)
    xp = _xp(q)
    q = q / _norm(q)
    q = _where(q[..., 3:4] < 0, -q, q)
    vec = q[..., :3]
    sin_half = _norm(vec)
    half = xp.arctan2(sin_half, q[..., 3:4]) if not _is_torch(q) else torch.atan2(
        sin_half, q[..., 3:4])
    small = sin_half < 1e-8
    safe = _where(small, xp.ones_like(sin_half), sin_half)
    # 2*half/sin(half) -> 2 as the angle goes to 0
    scale = _where(small, 2.0 / xp.clip(q[..., 3:4], 1e-8, None)
                   if not _is_torch(q) else 2.0 / q[..., 3:4].clamp_min(1e-8),
                   2.0 * half / safe)
    return vec * scale


def axis_angle_to_quaternion(aa: Array) -> Array:
    """Axis-angle to quaternion ``(x, y, z, w)``."""
    aa = _as_float(aa)
    xp = _xp(aa)
    theta2 = _sum_last(aa * aa)
    small = theta2 < 1e-8
    theta = xp.sqrt(_where(small, xp.ones_like(theta2), theta2))
    k = _where(small, 0.5 - theta2 / 48.0, xp.sin(theta / 2) / theta)
    w = _where(small, 1.0 - theta2 / 8.0, xp.cos(theta / 2))
    if _is_torch(aa):
        return torch.cat([aa * k, w], dim=-1)
    return np.concatenate([aa * k, w], axis=-1)


def matrix_to_axis_angle(m: Array) -> Array:
    """Rotation matrix to axis-angle, via the quaternion (stable near 0 and pi)."""
    return quaternion_to_axis_angle(matrix_to_quaternion(m))


def matrix_to_rotation_6d(m: Array) -> Array:
    """First two columns of ``m`` as ``[c0, c1]`` -> (..., 6)."""
    m = _as_float(m)
    c0 = m[..., :, 0]
    c1 = m[..., :, 1]
    if _is_torch(m):
        return torch.cat([c0, c1], dim=-1)
    return np.concatenate([c0, c1], axis=-1)


def _gram_schmidt(d6: Array) -> Tuple[Array, Array]:
    a1, a2 = d6[..., 0:3], d6[..., 3:6]
    b1 = a1 / _clamp_min(_norm(a1), _EPS)
    b2 = a2 - _sum_last(b1 * a2) * b1
    return b1, b2 / _clamp_min(_norm(b2), _EPS)


def rotation_6d_to_matrix(d6: Array) -> Array:
    """Gram-Schmidt the two 6D columns into a rotation matrix (columns b1, b2, b3)."""
    b1, b2 = _gram_schmidt(_as_float(d6))
    return _stack([b1, b2, _cross(b1, b2)], -1, d6)


def orthonormalize_6d(d6: Array) -> Array:
    """Return the 6D code of ``rotation_6d_to_matrix(d6)`` without building the matrix."""
    d6 = _as_float(d6)
    if not _is_torch(d6):
        return _orthonormalize_6d_rows(d6)
    return torch.cat(_gram_schmidt(d6), dim=-1)


def _orthonormalize_6d_rows(d6: np.ndarray) -> np.ndarray:
    """Gram-Schmidt in numpy over (6, N) rows.

    Contiguous (N,) operands instead of a 3-long last axis: 4x faster on the 10k
    rotations of a 300-frame decode.
    """
    x = np.ascontiguousarray(d6.reshape(-1, 6).T)
    a1, a2 = x[:3], x[3:]
    b1 = a1 / np.maximum(np.sqrt(a1[0] * a1[0] + a1[1] * a1[1] + a1[2] * a1[2]), _EPS)
    b2 = a2 - (b1[0] * a2[0] + b1[1] * a2[1] + b1[2] * a2[2]) * b1
    b2 /= np.maximum(np.sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2]), _EPS)
    return np.concatenate([b1, b2]).T.reshape(d6.shape)


def axis_angle_to_rotation_6d(aa: Array) -> Array:
    """Axis-angle to 6D."""
    return matrix_to_rotation_6d(axis_angle_to_matrix(aa))


def rotation_6d_to_axis_angle(d6: Array) -> Array:
    """6D to axis-angle."""
    return matrix_to_axis_angle(rotation_6d_to_matrix(d6))


def quaternion_to_rotation_6d(q: Array) -> Array:
    """Quaternion ``(x, y, z, w)`` to 6D."""
    return matrix_to_rotation_6d(quaternion_to_matrix(q))


def rotation_6d_to_quaternion(d6: Array) -> Array:
    """6D to quaternion ``(x, y, z, w)``."""
    return matrix_to_quaternion(rotation_6d_to_matrix(d6))


def identity_6d(shape: tuple = (), like: Array | None = None) -> Array:
    """Return the 6D code of the identity rotation, broadcast to ``shape + (6,)``."""
    base = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    if like is not None and _is_torch(like):
        return torch.as_tensor(base, dtype=like.dtype, device=like.device).expand(*shape, 6)
    return np.broadcast_to(base, tuple(shape) + (6,)).copy()


def geodesic_angle(m1: Array, m2: Array) -> Array:
    """Angle in radians of the relative rotation ``m1^T m2``."""
    rel = _transpose(m1) @ m2
    tr = rel[..., 0, 0] + rel[..., 1, 1] + rel[..., 2, 2]
    c = (tr - 1.0) / 2.0
    if _is_torch(c):
        return torch.acos(c.clamp(-1.0, 1.0))
    return np.arccos(np.clip(c, -1.0, 1.0))


# Quaternion order: this project uses (x, y, z, w); MuJoCo wants (w, x, y, z).
def xyzw_to_wxyz(q: Array) -> Array:
    """Reorder (..., 4) quaternions from ``(x, y, z, w)`` to MuJoCo's ``(w, x, y, z)``."""
    return q[..., [3, 0, 1, 2]]


def wxyz_to_xyzw(q: Array) -> Array:
    """Reorder (..., 4) quaternions from MuJoCo's ``(w, x, y, z)`` to ``(x, y, z, w)``."""
    return q[..., [1, 2, 3, 0]]


def matrix_to_quaternion_wxyz(m: Array) -> Array:
    """Rotation matrices (..., 3, 3) to unit quaternions ``(w, x, y, z)`` with ``w >= 0``."""
    return xyzw_to_wxyz(matrix_to_quaternion(m))


def quaternion_wxyz_to_matrix(q: Array) -> Array:
    """Quaternions ``(w, x, y, z)`` (normalised here) to rotation matrices (..., 3, 3)."""
    return quaternion_to_matrix(wxyz_to_xyzw(_as_float(q)))


def slerp_matrices(r0: np.ndarray, r1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rotations (S, 3, 3) a fraction ``s`` (S,) of the way from ``r0`` to ``r1`` (3, 3)."""
    delta = matrix_to_axis_angle(r0.T @ r1)
    return r0[None] @ axis_angle_to_matrix(s[:, None] * delta[None])


def slerp_quaternions(t_new: np.ndarray, t: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Spherical interpolation of (T, 4) ``(x, y, z, w)`` keyframes at times ``t_new``.

    Held at the first and last keyframe outside ``[t[0], t[-1]]``; returns (N, 4) x,y,z,w.
    """
    from scipy.spatial.transform import Rotation, Slerp

    rots = Rotation.from_quat(quat_xyzw)
    if len(t) == 1:
        return np.repeat(rots.as_quat()[None, 0], len(t_new), axis=0)
    return Slerp(t, rots)(np.clip(t_new, t[0], t[-1])).as_quat()
