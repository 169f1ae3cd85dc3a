"""Anatomical finger angles: Euler decomposition, joint limits, curls and grasps."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidInput
from ..array_backend import is_tensor as _is_torch, torch
from .fk import (ANATOMICAL_FRAMES, Array, FIST_FLEXION, JOINT_LIMITS, MANO_TO_OPENPOSE,
                 OPENPOSE_TO_MANO, mirror_rotmats, _cat, _check_side, _clip, _const,
                 _expand_scale, _float, _stack, _swap)


def _euler_matrix(angles: Array) -> Array:
    """``Ry(flex) Rz(abd) Rx(twist)`` from (..., 3) ``[flex, abd, twist]``."""
    if _is_torch(angles):
        cos, sin = torch.cos(angles), torch.sin(angles)
    else:
        cos, sin = np.cos(angles), np.sin(angles)
    cf, ca, ct = cos[..., 0], cos[..., 1], cos[..., 2]
    sf, sa, st = sin[..., 0], sin[..., 1], sin[..., 2]
    rows = [
        [cf * ca, -cf * sa * ct + sf * st, cf * sa * st + sf * ct],
        [sa, ca * ct, -ca * st],
        [-sf * ca, sf * sa * ct + cf * st, -sf * sa * st + cf * ct],
    ]
    return _stack([_stack(r, -1) for r in rows], -2)


def _euler_angles(m: Array) -> Array:
    """Inverse of :func:`_euler_matrix` (valid for ``|abd| < pi/2``)."""
    if _is_torch(m):
        atan2, asin = torch.atan2, torch.asin
        sa = m[..., 1, 0].clamp(-1.0, 1.0)
    else:
        atan2, asin = np.arctan2, np.arcsin
        sa = np.clip(m[..., 1, 0], -1.0, 1.0)
    flex = atan2(-m[..., 2, 0], m[..., 0, 0])
    twist = atan2(-m[..., 1, 2], m[..., 1, 1])
    return _stack([flex, asin(sa), twist], -1)


def _finger_rotmats(rotmats: Array) -> Array:
    """Return the 15 finger rotations of (..., 16|15, 3, 3)."""
    if tuple(rotmats.shape[-2:]) != (3, 3) or rotmats.shape[-3] not in (15, 16):
        raise InvalidInput(f"must be (..., 15 or 16, 3, 3), got {tuple(rotmats.shape)}",
                           "rotmats")
    return rotmats[..., 1:, :, :] if rotmats.shape[-3] == 16 else rotmats


def joint_angles(rotmats: Array, side: str = "right") -> Array:
    """Anatomical ``[flex, abd, twist]`` (..., 15, 3) of the finger rotations.

    ``rotmats`` is (..., 16, 3, 3) (the wrist is ignored) or (..., 15, 3, 3).
    """
    fingers = _finger_rotmats(_float(rotmats))
    if _check_side(side) == "left":
        fingers = mirror_rotmats(fingers)
    frames = _const(ANATOMICAL_FRAMES, fingers)
    return _euler_angles(_swap(frames) @ fingers @ frames)


def rotmats_from_angles(angles: Array, side: str = "right") -> Array:
    """Finger rotations (..., 15, 3, 3) from anatomical angles (..., 15, 3)."""
    angles = _float(angles)
    if tuple(angles.shape[-2:]) != (15, 3):
        raise InvalidInput(f"must be (..., 15, 3), got {tuple(angles.shape)}", "angles")
    frames = _const(ANATOMICAL_FRAMES, angles)
    fingers = frames @ _euler_matrix(angles) @ _swap(frames)
    return mirror_rotmats(fingers) if _check_side(side) == "left" else fingers


def clamp_angles(angles: Array) -> Array:
    """Clip (..., 15, 3) anatomical angles to :data:`JOINT_LIMITS`."""
    angles = _float(angles)
    limits = _const(JOINT_LIMITS, angles)
    return _clip(angles, limits[..., 0], limits[..., 1])


def clamp_finger_rotations(rotmats: Array, side: str = "right") -> Array:
    """Clamp the finger rotations of (..., 16|15, 3, 3) to the joint limits.

    The wrist rotation (if present) is passed through unchanged.
    """
    rotmats = _float(rotmats)
    clamped = rotmats_from_angles(clamp_angles(joint_angles(rotmats, side)), side)
    if rotmats.shape[-3] == 16:
        return _cat([rotmats[..., 0:1, :, :], clamped], -3)
    return clamped


def within_limits(rotmats: Array, side: str = "right", tolerance: float = 1e-6) -> Array:
    """Boolean (..., 15): whether each finger joint is inside its limits."""
    angles = joint_angles(rotmats, side)
    limits = _const(JOINT_LIMITS, angles)
    ok = (angles >= limits[..., 0] - tolerance) & (angles <= limits[..., 1] + tolerance)
    return ok.all(-1) if _is_torch(ok) else ok.all(axis=-1)


def curl_angles(curl: Array, spread: Any = 0.0) -> Array:
    """Anatomical angles (..., 15, 3) for per-finger curl values.

    ``curl`` (..., 5) in [0, 1] per finger in MANO finger order (index, middle, pinky,
    ring, thumb): 0 = flat, 1 = a closed fist (:data:`FIST_FLEXION`); ``spread`` (scalar or
    (...)) in [-1, 1] fans the fingers apart (+) or together (-) at the MCPs.
    """
    curl = _float(curl)
    if curl.shape[-1] != 5:
        raise InvalidInput(f"must be (..., 5), got {tuple(curl.shape)}", "curl")
    per_joint = curl[..., np.repeat(np.arange(5), 3)]  # (..., 15)
    zero = per_joint * 0.0
    flex = per_joint * _const(FIST_FLEXION, curl)
    # fan direction: index and thumb toward the thumb, pinky and ring away
    fan = _const(np.repeat([0.8, 0.0, -1.0, -0.5, 0.5], 3) * np.tile([1, 0, 0], 5), curl)
    s = _const(np.asarray(spread, dtype=np.float64), curl) if not _is_torch(spread) else spread
    abd = _expand_scale(s, 1) * fan * 0.3 + zero
    return clamp_angles(_stack([flex, abd, zero], -1))


def grasp_rotmats(curl: Array, spread: Any = 0.0, side: str = "right") -> Array:
    """Finger rotations (..., 15, 3, 3) of a curl pose (see :func:`curl_angles`)."""
    return rotmats_from_angles(curl_angles(curl, spread), side)


def full_pose(wrist_rotation: Array, finger_rotmats: Array) -> Array:
    """Concatenate (..., 3, 3) wrist and (..., 15, 3, 3) finger rotations -> (..., 16, 3, 3)."""
    wrist_rotation = _float(wrist_rotation)
    finger_rotmats = _float(finger_rotmats)
    shape = tuple(finger_rotmats.shape[:-3]) + (1, 3, 3)
    wrist = wrist_rotation[..., None, :, :]
    if _is_torch(wrist):
        wrist = wrist.expand(*shape)
    else:
        wrist = np.broadcast_to(wrist, shape)
    return _cat([wrist, finger_rotmats], -3)


def to_openpose(keypoints: Array) -> Array:
    """(..., 21, 3) MANO-order keypoints -> OpenPose/MediaPipe order."""
    return keypoints[..., MANO_TO_OPENPOSE, :]


def from_openpose(keypoints: Array) -> Array:
    """(..., 21, 3) OpenPose/MediaPipe-order keypoints -> MANO order."""
    return keypoints[..., OPENPOSE_TO_MANO, :]
