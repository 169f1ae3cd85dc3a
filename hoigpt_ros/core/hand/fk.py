"""The hand skeleton (MANO topology, public anthropometrics) and its forward kinematics."""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence, Tuple

import numpy as np

from ..errors import InvalidInput
from .. import rotations as rot
from ..sequence import HAND_DIM, NUM_JOINTS
from ..array_backend import is_tensor as _is_torch, torch


Array = Any  # numpy.ndarray or torch.Tensor


NUM_KEYPOINTS = 21


PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14])


FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # MANO finger order


FINGER_JOINTS = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12], [13, 14, 15]])


TIP_PARENTS = np.array([3, 6, 9, 12, 15])


JOINT_NAMES = (
    "wrist",
    "index_mcp", "index_pip", "index_dip",
    "middle_mcp", "middle_pip", "middle_dip",
    "pinky_mcp", "pinky_pip", "pinky_dip",
    "ring_mcp", "ring_pip", "ring_dip",
    "thumb_cmc", "thumb_mcp", "thumb_ip",
)


KEYPOINT_NAMES = JOINT_NAMES + tuple(f"{f}_tip" for f in FINGERS)


MANO_TO_OPENPOSE = np.array([0, 13, 14, 15, 20, 1, 2, 3, 16, 4, 5, 6, 17,
                             10, 11, 12, 19, 7, 8, 9, 18])


OPENPOSE_TO_MANO = np.argsort(MANO_TO_OPENPOSE)


SIDES = ("left", "right")


MIRROR = np.diag([1.0, -1.0, 1.0])


_MIRROR_VEC = np.array([1.0, -1.0, 1.0])


_MIRROR_MAT = np.outer(_MIRROR_VEC, _MIRROR_VEC)  # elementwise form of M R M


_MIRROR_FEATURE = np.concatenate([_MIRROR_VEC, np.tile(
    np.concatenate([_MIRROR_VEC, -_MIRROR_VEC]), NUM_JOINTS)])  # 6D = [c0 | c1]


# Segment lengths are fractions of hand length HL (wrist crease to middle fingertip)
# from Buchholz, Armstrong & Goldstein (1992), "Anthropometric data for describing the
# kinematics of the human hand", Ergonomics 35(3): proximal / middle / distal
# (distal to the tip); thumb metacarpal / proximal / distal. HL = 0.185 m is an adult
# average (ANSUR-type surveys: ~19 cm men, ~17.5 cm women). The metacarpal heads
# (MCP centres) span ~5.7 cm, which with the palm capsules' radius gives a palm
# breadth of ~8.3 cm (survey mean ~8.5 cm including soft tissue).
HAND_LENGTH = 0.185


_SEGMENT_RATIOS = {  # (proximal, middle, distal) x HL
    "index": (0.245, 0.143, 0.097),
    "middle": (0.266, 0.170, 0.108),
    "pinky": (0.204, 0.117, 0.093),
    "ring": (0.244, 0.165, 0.107),
    "thumb": (0.251, 0.196, 0.158),
}


_MCP_POSITIONS = {  # metres, right hand frame; middle MCP sits at HL - middle finger
    "index": (0.0810, 0.0290, 0.0),
    "middle": (HAND_LENGTH * (1.0 - 0.544), 0.0090, 0.0),
    "pinky": (0.0720, -0.0280, 0.0),
    "ring": (0.0790, -0.0100, 0.0),
    "thumb": (0.0250, 0.0200, -0.0100),  # CMC, near the scaphoid-trapezium
}


# The flat-hand thumb points ~40 deg away from the index and slightly palmar (as in
# MANO's mean pose); its nail faces ~60 deg from the palm plane toward +y, so that
# thumb flexion sweeps the tip across the palm.
_THUMB_DIRECTION = np.array([1.0, 0.85, -0.2]) / np.linalg.norm([1.0, 0.85, -0.2])


_THUMB_DORSAL_HINT = np.array([0.0, 0.85, 0.5])


# Capsule radii (m) per segment: finger breadths ~2 cm at the proximal phalanx
# narrowing to ~1.5 cm at the distal one; the thumb is thicker.
_SEGMENT_RADII = {
    "index": (0.0095, 0.0085, 0.0075),
    "middle": (0.0098, 0.0088, 0.0078),
    "pinky": (0.0083, 0.0074, 0.0066),
    "ring": (0.0092, 0.0082, 0.0073),
    "thumb": (0.0120, 0.0105, 0.0092),
}


_SEGMENT_NAMES = {"thumb": ("metacarpal", "proximal", "distal")}


_PALM_RADIUS = 0.013  # half the ~2.6 cm palm thickness at the metacarpals


_PALM_BASES = {  # wrist-side ends of the palm capsules (carpal region, ~6 cm wrist)
    "index": (0.012, 0.017, 0.0), "middle": (0.012, 0.005, 0.0),
    "pinky": (0.012, -0.018, 0.0), "ring": (0.012, -0.007, 0.0),
}


_THENAR = ((0.012, 0.010, -0.004), (0.050, 0.030, -0.010), 0.013)


def _build_template() -> Tuple[np.ndarray, np.ndarray]:
    joints = np.zeros((NUM_JOINTS, 3))
    tips = np.zeros((5, 3))
    for f, name in enumerate(FINGERS):
        direction = _THUMB_DIRECTION if name == "thumb" else np.array([1.0, 0.0, 0.0])
        pos = np.array(_MCP_POSITIONS[name], dtype=np.float64)
        lengths = np.array(_SEGMENT_RATIOS[name]) * HAND_LENGTH
        for k, joint in enumerate(FINGER_JOINTS[f]):
            joints[joint] = pos
            pos = pos + lengths[k] * direction
        tips[f] = pos
    return joints, tips


REST_JOINTS, REST_TIPS = _build_template()  # right hand, scale 1 (m)


REST_KEYPOINTS = np.concatenate([REST_JOINTS, REST_TIPS])


def _anatomical_frames() -> np.ndarray:
    frames = np.tile(np.eye(3), (15, 1, 1))
    x = _THUMB_DIRECTION
    z = _THUMB_DORSAL_HINT - (_THUMB_DORSAL_HINT @ x) * x
    z = z / np.linalg.norm(z)
    frames[12:15] = np.stack([x, np.cross(z, x), z], axis=-1)
    return frames


ANATOMICAL_FRAMES = _anatomical_frames()  # (15, 3, 3), columns = anatomical x, y, z


# (15, 3, 2): [flex, abd, twist] x [low, high] rad for joints 1..15 (MANO order).
# Ranges follow clinical goniometry norms (e.g. AAOS): MCP flexion ~90 deg with ~20 deg
# hyperextension, PIP ~110 deg, DIP ~80 deg, small abduction away from the MCPs and
# almost no twist; positive abduction is toward the thumb side.
_MCP = {"index": (-0.30, 0.40), "middle": (-0.25, 0.25), "pinky": (-0.50, 0.30),
        "ring": (-0.30, 0.25)}


_FINGER_LIMITS = []


for _name in FINGERS[:4]:
    _FINGER_LIMITS += [
        [(-0.35, 1.60), _MCP[_name], (-0.15, 0.15)],  # MCP
        [(-0.05, 1.90), (-0.05, 0.05), (-0.05, 0.05)],  # PIP
        [(-0.15, 1.50), (-0.05, 0.05), (-0.05, 0.05)],  # DIP
    ]


_FINGER_LIMITS += [
    [(-0.50, 1.00), (-0.60, 0.60), (-0.50, 0.80)],  # thumb CMC (moves the metacarpal)
    [(-0.20, 1.00), (-0.20, 0.20), (-0.20, 0.20)],  # thumb MCP
    [(-0.30, 1.40), (-0.10, 0.10), (-0.10, 0.10)],  # thumb IP
]


JOINT_LIMITS = np.array(_FINGER_LIMITS, dtype=np.float64)


del _name


# Flexion of a closed fist (curl = 1): fingertips on the palm, thumb over the index and
# middle phalanges.
FIST_FLEXION = np.array([1.5, 1.7, 1.0] * 4 + [0.6, 0.7, 0.9])


class HandFK(NamedTuple):
    """Forward kinematics result (all in world coordinates, metres)."""

    joints: Array  # (..., 16, 3)
    keypoints: Array  # (..., 21, 3) MANO order
    transforms: Array  # (..., 16, 4, 4) global joint transforms
    scale: Any = 1.0  # float or (...) array, the hand_scale used
    side: str = "right"


def _float(x: Array) -> Array:
    if _is_torch(x):
        return x if x.is_floating_point() else x.double()
    return np.asarray(x, dtype=np.float64)


def _const(values: np.ndarray, like: Array) -> Array:
    """``values`` as the same array kind, dtype and device as ``like``."""
    if _is_torch(like):
        return torch.as_tensor(values, dtype=like.dtype, device=like.device)
    return np.asarray(values, dtype=np.float64)


def _cat(parts: Sequence[Array], axis: int) -> Array:
    if _is_torch(parts[0]):
        return torch.cat(list(parts), dim=axis)
    return np.concatenate(parts, axis=axis)


def _stack(parts: Sequence[Array], axis: int) -> Array:
    if _is_torch(parts[0]):
        return torch.stack(list(parts), dim=axis)
    return np.stack(parts, axis=axis)


def _swap(m: Array) -> Array:
    return m.transpose(-1, -2) if _is_torch(m) else np.swapaxes(m, -1, -2)


def _norm(x: Array) -> Array:
    if _is_torch(x):
        return torch.linalg.norm(x, dim=-1)
    return np.linalg.norm(x, axis=-1)


def _clip(x: Array, low: Array, high: Array) -> Array:
    if _is_torch(x):
        return torch.minimum(torch.maximum(x, low), high)
    return np.clip(x, low, high)


def _apply(rotation: Array, vectors: Array) -> Array:
    """``rotation @ v`` for (..., 3, 3) and (..., 3) -> (..., 3)."""
    return (rotation @ vectors[..., None])[..., 0]


def _check_side(side: str) -> str:
    if side not in SIDES:
        raise InvalidInput(f"must be 'left' or 'right', got {side!r}", "side")
    return side


def _scale_factor(scale: Any, like: Array) -> Array:
    """Validate the hand scale; return it as a broadcastable array (scalar or (...))."""
    if _is_torch(scale) and _is_torch(like):
        s = scale.to(dtype=like.dtype, device=like.device)
        bad = bool((~torch.isfinite(s) | (s <= 0)).any())
    else:
        if _is_torch(scale):
            scale = scale.detach().cpu().numpy()
        s = np.asarray(scale, dtype=np.float64)
        bad = bool(np.any(~np.isfinite(s) | (s <= 0)))
        if _is_torch(like):
            s = _const(s, like)
    if bad:
        raise InvalidInput(f"must be finite and > 0, got {scale}", "scale")
    return s


def _expand_scale(s: Array, extra: int) -> Array:
    """Append ``extra`` unit axes to a non-scalar scale so it broadcasts over them."""
    if s.ndim == 0:
        return s
    return s.reshape(tuple(s.shape) + (1,) * extra)


def rest_template(side: str = "right", scale: float = 1.0) -> np.ndarray:
    """Return the (21, 3) rest keypoints (MANO order) of ``side`` at ``scale``, metres."""
    _check_side(side)
    kp = REST_KEYPOINTS * float(scale)
    return kp * _MIRROR_VEC if side == "left" else kp


def mirror_points(points: Array) -> Array:
    """Mirror (..., 3) points through the x-z plane (``M p``)."""
    return points * _const(_MIRROR_VEC, _float(points))


def mirror_rotmats(rotmats: Array) -> Array:
    """Mirror (..., 3, 3) rotations: ``M R M`` (an involution)."""
    return rotmats * _const(_MIRROR_MAT, _float(rotmats))


def mirror_hand_feature(feat: Array) -> Array:
    """Mirror a (..., 99) hand feature between the left and right hand frames."""
    feat = _float(feat)
    if feat.shape[-1] != HAND_DIM:
        raise InvalidInput(f"last axis must be {HAND_DIM}, got {tuple(feat.shape)}", "feat")
    return feat * _const(_MIRROR_FEATURE, feat)


def pose_to_feature(wrist_translation: Array, rotmats: Array) -> Array:
    """Pack (..., 3) translation and (..., 16, 3, 3) rotations into (..., 99)."""
    d6 = rot.matrix_to_rotation_6d(_float(rotmats))
    d6 = d6.reshape(tuple(d6.shape[:-2]) + (NUM_JOINTS * 6,))
    return _cat([_float(wrist_translation), d6], -1)


def feature_to_pose(feat: Array) -> Tuple[Array, Array]:
    """Unpack (..., 99) into translation (..., 3) and rotations (..., 16, 3, 3)."""
    feat = _float(feat)
    if feat.shape[-1] != HAND_DIM:
        raise InvalidInput(f"last axis must be {HAND_DIM}, got {tuple(feat.shape)}", "feat")
    d6 = feat[..., 3:].reshape(tuple(feat.shape[:-1]) + (NUM_JOINTS, 6))
    return feat[..., :3], rot.rotation_6d_to_matrix(d6)


_LEVELS = (np.array([1, 4, 7, 10, 13]), np.array([2, 5, 8, 11, 14]),
           np.array([3, 6, 9, 12, 15]))


_LEVEL_ORDER = np.concatenate([[0], *_LEVELS])


_FROM_LEVEL_ORDER = np.argsort(_LEVEL_ORDER)


def _check_pose(wrist_translation: Array, rotmats: Array) -> None:
    if tuple(wrist_translation.shape[-1:]) != (3,):
        raise InvalidInput(f"must be (..., 3), got {tuple(wrist_translation.shape)}",
                           "wrist_translation")
    if tuple(rotmats.shape[-3:]) != (NUM_JOINTS, 3, 3):
        raise InvalidInput(f"must be (..., 16, 3, 3), got {tuple(rotmats.shape)}",
                           "rotmats")


def hand_fk(wrist_translation: Array, rotmats: Array, side: str = "right",
            scale: Any = 1.0) -> HandFK:
    """Forward kinematics of the hand.

    ``wrist_translation`` (..., 3) world position of the wrist joint, ``rotmats``
    (..., 16, 3, 3) (0: wrist orientation, 1..15 local), ``scale`` float or (...) array
    multiplying every template length. Returns :class:`HandFK`.
    """
    _check_side(side)
    rotmats = _float(rotmats)
    wrist_translation = _float(wrist_translation)
    if _is_torch(rotmats) and not _is_torch(wrist_translation):
        wrist_translation = _const(wrist_translation, rotmats)
    _check_pose(wrist_translation, rotmats)
    s = _expand_scale(_scale_factor(scale, rotmats), 2)
    rest = _const(rest_template(side), rotmats)
    glob = [rotmats[..., 0:1, :, :]]
    pos = [wrist_translation[..., None, :]]
    parent_rot, parent_pos = rotmats[..., [0] * 5, :, :], wrist_translation[..., None, :]
    for level, parents in zip(_LEVELS, ([0] * 5, *_LEVELS[:2])):
        offsets = (rest[level] - rest[parents]) * s
        parent_pos = parent_pos + _apply(parent_rot, offsets)
        parent_rot = parent_rot @ rotmats[..., level, :, :]
        glob.append(parent_rot)
        pos.append(parent_pos)
    glob_rot = _cat(glob, -3)[..., _FROM_LEVEL_ORDER, :, :]
    joints = _cat(pos, -2)[..., _FROM_LEVEL_ORDER, :]
    tip_offsets = (rest[16:] - rest[TIP_PARENTS]) * s
    tips = joints[..., TIP_PARENTS, :] + _apply(glob_rot[..., TIP_PARENTS, :, :], tip_offsets)
    keypoints = _cat([joints, tips], -2)
    transforms = _homogeneous(glob_rot, joints)
    return HandFK(joints, keypoints, transforms, scale, side)


def _homogeneous(rotation: Array, translation: Array) -> Array:
    top = _cat([rotation, translation[..., None]], -1)  # (..., 3, 4)
    bottom = _const(np.array([[0.0, 0.0, 0.0, 1.0]]), rotation)
    shape = tuple(top.shape[:-2]) + (1, 4)
    if _is_torch(top):
        bottom = bottom.expand(*shape)
    else:
        bottom = np.broadcast_to(bottom, shape)
    return _cat([top, bottom], -2)


def hand_fk_from_feature(feat: Array, side: str = "right", scale: Any = 1.0) -> HandFK:
    """Forward kinematics from a (..., 99) hand feature."""
    trans, rotmats = feature_to_pose(feat)
    return hand_fk(trans, rotmats, side, scale)
