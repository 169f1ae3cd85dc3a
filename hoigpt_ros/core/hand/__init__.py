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

from ..array_backend import is_tensor as _is_torch  # noqa: F401
from .fk import (ANATOMICAL_FRAMES, Array, FINGERS, FINGER_JOINTS, FIST_FLEXION, HAND_LENGTH,
                 HandFK, JOINT_LIMITS, JOINT_NAMES, KEYPOINT_NAMES, MANO_TO_OPENPOSE, MIRROR,
                 NUM_KEYPOINTS, OPENPOSE_TO_MANO, PARENTS, REST_JOINTS, REST_KEYPOINTS, REST_TIPS,
                 SIDES, TIP_PARENTS, feature_to_pose, hand_fk, hand_fk_from_feature,
                 mirror_hand_feature, mirror_points, mirror_rotmats, pose_to_feature,
                 rest_template)
from .fk import _PALM_RADIUS, _const, _float  # noqa: F401
from .angles import (clamp_angles, clamp_finger_rotations, curl_angles, from_openpose, full_pose,
                     grasp_rotmats, joint_angles, rotmats_from_angles, to_openpose, within_limits)
from .surface import (CAPSULES, CAPSULE_NAMES, CapsuleList, NUM_SURFACE_POINTS, capsule_endpoints,
                      hand_capsules, hand_signed_distance, hand_surface, surface_layout)
from .fit import fit_hand_to_keypoints

__all__ = [
    "ANATOMICAL_FRAMES", "Array", "FINGERS", "FINGER_JOINTS", "FIST_FLEXION", "HAND_LENGTH",
    "HandFK", "JOINT_LIMITS", "JOINT_NAMES", "KEYPOINT_NAMES", "MANO_TO_OPENPOSE", "MIRROR",
    "NUM_KEYPOINTS", "OPENPOSE_TO_MANO", "PARENTS", "REST_JOINTS", "REST_KEYPOINTS", "REST_TIPS",
    "SIDES", "TIP_PARENTS", "feature_to_pose", "hand_fk", "hand_fk_from_feature",
    "mirror_hand_feature", "mirror_points", "mirror_rotmats", "pose_to_feature", "rest_template",
    "clamp_angles", "clamp_finger_rotations", "curl_angles", "from_openpose", "full_pose",
    "grasp_rotmats", "joint_angles", "rotmats_from_angles", "to_openpose", "within_limits",
    "CAPSULES", "CAPSULE_NAMES", "CapsuleList", "NUM_SURFACE_POINTS", "capsule_endpoints",
    "hand_capsules", "hand_signed_distance", "hand_surface", "surface_layout",
    "fit_hand_to_keypoints",
]
