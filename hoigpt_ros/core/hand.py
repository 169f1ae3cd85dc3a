"""A MANO-topology hand model built from public anthropometrics (no MANO data).

Every function accepts numpy arrays or torch tensors, batched over leading axes, and
returns the same kind; torch inputs stay differentiable (float64 for numpy).

Kinematic tree (MANO order)
    16 joints: 0 wrist, 1-3 index (MCP, PIP, DIP), 4-6 middle, 7-9 pinky, 10-12 ring,
    13-15 thumb (CMC, MCP, IP); parents ``PARENTS``. The 21 keypoints ("MANO order")
    are the 16 joints followed by the fingertips of index, middle, pinky, ring, thumb
    (16..20, hanging off joints 3, 6, 9, 12, 15). ``kp[..., MANO_TO_OPENPOSE, :]`` gives
    the OpenPose/MediaPipe order (0 wrist, thumb 1-4, index 5-8, middle 9-12, ring 13-16,
    pinky 17-20) and ``OPENPOSE_TO_MANO`` goes back.

Hand frame
    For the RIGHT hand at identity rotations the wrist is at the origin, the fingers
    extend along +x, the thumb side is +y (pinky -> thumb) and the back of the hand is
    +z (the palm faces -z). Joint frames are aligned with the wrist frame at rest (as in
    MANO), so flexion of a finger (curling toward the palm) is a positive rotation about
    local +y and abduction is about local z. The LEFT hand is the mirror image through
    the x-z plane, ``M = diag(1, -1, 1)``: its rest template is ``M @ right``; a left
    pose maps into the right-hand frame by ``t -> M t`` and ``R -> M R M``
    (:func:`mirror_hand_feature`, :func:`mirror_rotmats`, :func:`mirror_points`).

Pose
    ``wrist_translation`` (..., 3) is the wrist joint's world position (metres);
    ``rotmats`` (..., 16, 3, 3): rotation 0 is the wrist orientation (hand frame ->
    world), 1..15 are local rotations relative to the parent joint. The 99-d feature is
    ``[translation (3) | 16 x 6D]`` (core.sequence). Joint ``transforms`` (..., 16, 4, 4)
    are global: rotation = accumulated orientation, translation = joint world position.

Finger angles (:func:`joint_angles`, :data:`JOINT_LIMITS`)
    Each finger joint rotation is written ``R = A Ry(flex) Rz(abd) Rx(twist) A^T``
    (intrinsic y, z', x'' Euler angles) in an anatomical frame ``A`` whose x axis runs
    along the bone at rest. For the four fingers ``A`` is the identity (the bones lie
    along +x), so flex is about +y and abd about +z exactly as above. For the thumb
    (joints 13-15) ``A`` has x along the thumb, z toward the thumb nail and y = z x x,
    so thumb flexion curls it toward the palm. Angles are anatomical for both sides: a
    left-hand rotation is mirrored to the right-hand frame first, so positive abduction
    always moves a finger toward the thumb side, positive flexion toward the palm.

Geometry
    The hand surface is a union of capsules (three per digit plus five palm capsules),
    each rigidly attached to one joint; :func:`hand_surface` samples them in a fixed
    layout (the same index is the same anatomical place in every frame, and left/right
    samples correspond index by index); :func:`hand_signed_distance` is the exact
    signed distance to that union (negative inside).
"""

from __future__ import annotations

import functools
from typing import Any, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .errors import InvalidInput
from . import rotations as rot
from .sequence import HAND_DIM, NUM_JOINTS

from .array_backend import is_tensor as _is_torch, torch, torch_available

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

# ----------------------------------------------------------------- rest template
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


# ----------------------------------------------------------------- array helpers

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


# ----------------------------------------------------------------- mirroring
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


# ----------------------------------------------------------------- kinematics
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


# ----------------------------------------------------------------- finger angles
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


# ----------------------------------------------------------------- OpenPose order
def to_openpose(keypoints: Array) -> Array:
    """(..., 21, 3) MANO-order keypoints -> OpenPose/MediaPipe order."""
    return keypoints[..., MANO_TO_OPENPOSE, :]


def from_openpose(keypoints: Array) -> Array:
    """(..., 21, 3) OpenPose/MediaPipe-order keypoints -> MANO order."""
    return keypoints[..., OPENPOSE_TO_MANO, :]


# ----------------------------------------------------------------- capsules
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


# ----------------------------------------------------------------- surface samples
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


# ----------------------------------------------------------------- inverse kinematics
_PALM_KEYPOINTS = np.array([0, 1, 4, 7, 10, 13])
_CHILD = np.array([2, 3, 16, 5, 6, 17, 8, 9, 18, 11, 12, 19, 14, 15, 20])  # of joints 1..15


def _kabsch(source: Array, target: Array) -> Tuple[Array, Array]:
    """Rotation (..., 3, 3) and translation (..., 3) with ``R src + t ~= target``."""
    src_mean = source.mean(-2, keepdim=True)
    tgt_mean = target.mean(-2, keepdim=True)
    cov = (target - tgt_mean).transpose(-1, -2) @ (source - src_mean)
    u, _, vh = torch.linalg.svd(cov)
    det = torch.linalg.det(u @ vh)
    fix = torch.ones_like(u[..., 0])
    fix = torch.cat([fix[..., :2], det[..., None]], -1)
    rotation = u @ torch.diag_embed(fix) @ vh
    translation = tgt_mean[..., 0, :] - _apply(rotation, src_mean[..., 0, :])
    return rotation, translation


def _analytic_angles(keypoints: Array, wrist_rotation: Array) -> Array:
    """Swing-only finger angles (T, 15, 3) pointing each bone at its child keypoint."""
    frames = _const(ANATOMICAL_FRAMES, keypoints)
    limits = _const(JOINT_LIMITS, keypoints)
    angles = torch.zeros(keypoints.shape[0], 15, 3, dtype=keypoints.dtype)
    parent_rot = wrist_rotation[:, None].expand(-1, 5, 3, 3)
    for level in _LEVELS:
        k = level - 1  # index among the 15 finger joints
        bone = keypoints[:, _CHILD[k]] - keypoints[:, level]
        local = _apply(parent_rot.transpose(-1, -2), bone)
        anat = _apply(frames[k].transpose(-1, -2), local)
        anat = anat / (anat.norm(dim=-1, keepdim=True) + 1e-12)
        flex = torch.atan2(-anat[..., 2], anat[..., 0])
        abd = torch.asin(anat[..., 1].clamp(-1.0, 1.0))
        level_angles = torch.stack([flex, abd, torch.zeros_like(flex)], -1)
        level_angles = _clip(level_angles, limits[k, :, 0], limits[k, :, 1])
        angles[:, k] = level_angles
        local_rot = frames[k] @ _euler_matrix(level_angles) @ frames[k].transpose(-1, -2)
        parent_rot = parent_rot @ local_rot
    return angles


def _check_keypoints(keypoints: Any) -> np.ndarray:
    kp = keypoints.detach().cpu().numpy() if _is_torch(keypoints) else np.asarray(keypoints)
    if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3) or kp.shape[0] == 0:
        raise InvalidInput(f"must be (T, 21, 3) with T > 0, got {kp.shape}", "keypoints")
    if not np.all(np.isfinite(kp)):
        raise InvalidInput("contains non-finite values", "keypoints")
    return kp.astype(np.float64)


def _initial_pose(kp: Array, scale: Array, init: Optional[Tuple[Any, Any]]):
    if init is not None:
        trans0 = torch.as_tensor(np.asarray(init[0], dtype=np.float64), dtype=kp.dtype)
        rotmats0 = torch.as_tensor(np.asarray(init[1], dtype=np.float64), dtype=kp.dtype)
        if trans0.shape != (kp.shape[0], 3) or rotmats0.shape != (kp.shape[0], 16, 3, 3):
            raise InvalidInput("must be (wrist_translation (T, 3), rotmats (T, 16, 3, 3))",
                               "init")
        return trans0, rotmats0[:, 0], clamp_angles(joint_angles(rotmats0))
    rest_palm = _const(REST_KEYPOINTS[_PALM_KEYPOINTS], kp) * scale[:, None, None]
    wrist_rot, trans = _kabsch(rest_palm.expand(kp.shape[0], -1, -1), kp[:, _PALM_KEYPOINTS])
    return trans, wrist_rot, _analytic_angles(kp, wrist_rot)


def fit_hand_to_keypoints(keypoints: Any, side: str = "right", scale: Any = 1.0,
                          init: Optional[Tuple[Any, Any]] = None, iterations: int = 60,
                          tolerance: float = 2e-4) -> Tuple[np.ndarray, np.ndarray, float]:
    """Fit the hand to (T, 21, 3) world keypoints (MANO order).

    Starts from a closed-form fit (Kabsch on the rigid palm keypoints, then each bone
    pointed at its child keypoint) or from ``init = (wrist_translation (T, 3), rotmats
    (T, 16, 3, 3))``, then refines wrist pose and finger angles of all frames jointly
    with Adam, projecting the angles onto :data:`JOINT_LIMITS` after every step; stops
    early once the mean keypoint error is below ``tolerance`` (m). Returns
    ``(wrist_translation (T, 3), rotmats (T, 16, 3, 3), mean_error_m)``.
    """
    if not torch_available():  # pragma: no cover - torch is a project dependency
        raise InvalidInput("torch is required for fitting", "keypoints")
    _check_side(side)
    kp_np = _check_keypoints(keypoints)
    if side == "left":  # fit in the right-hand frame, mirror the answer back
        kp_np = kp_np * _MIRROR_VEC
        if init is not None:
            init = (np.asarray(init[0]) * _MIRROR_VEC,
                    np.asarray(init[1]) * _MIRROR_MAT)
    if int(iterations) < 0:
        raise InvalidInput(f"must be >= 0, got {iterations}", "iterations")
    kp = torch.as_tensor(kp_np, dtype=torch.float64)
    frames = kp.shape[0]
    scale_t = _scale_factor(torch.as_tensor(np.broadcast_to(
        np.asarray(scale, dtype=np.float64), (frames,)).copy()), kp)
    with torch.no_grad():
        trans0, wrist0, angles0 = _initial_pose(kp, scale_t, init)
    trans, rotmats, error = _refine(kp, scale_t, trans0, wrist0, angles0, int(iterations),
                                    tolerance)
    if side == "left":
        trans, rotmats = trans * _MIRROR_VEC, rotmats * _MIRROR_MAT
    return trans, rotmats, error


def _refine(kp, scale, trans0, wrist0, angles0, iterations: int, tolerance: float):
    trans = trans0.clone().requires_grad_(True)
    delta = torch.zeros(kp.shape[0], 3, dtype=kp.dtype, requires_grad=True)
    angles = angles0.clone().requires_grad_(True)
    optimiser = torch.optim.Adam([{"params": [trans], "lr": 1e-3},
                                  {"params": [delta], "lr": 5e-3},
                                  {"params": [angles], "lr": 1e-2}])
    limits = _const(JOINT_LIMITS, kp)

    def pose():
        wrist = rot.axis_angle_to_matrix(delta) @ wrist0
        return full_pose(wrist, rotmats_from_angles(angles))

    def residual() -> Any:
        return hand_fk(trans, pose(), "right", scale).keypoints - kp  # (T, 21, 3)

    for step in range(iterations):
        res = residual()
        if step % 10 == 0 and float(res.detach().norm(dim=-1).mean()) < tolerance:
            break
        optimiser.zero_grad()
        # squared error in mm^2 keeps the loss well scaled; twist is weakly observable
        loss = ((res * 1e3) ** 2).sum() + 1e-2 * (angles[..., 2] ** 2).sum()
        loss.backward()
        optimiser.step()
        with torch.no_grad():
            angles.copy_(_clip(angles, limits[:, :, 0], limits[:, :, 1]))
    with torch.no_grad():
        rotmats = pose()
        error = float(residual().norm(dim=-1).mean())
    return trans.detach().numpy().copy(), rotmats.numpy().copy(), error
