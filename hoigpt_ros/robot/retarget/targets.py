"""Retargeting inputs: human keypoints in the wrist frame, mapped onto robot links."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.errors import InvalidInput
from ...core.hand import NUM_KEYPOINTS, hand_fk_from_feature
from ...core.sequence import HOISequence
from ..hands import RobotHand


def wrist_frame_keypoints(keypoints: np.ndarray, wrist_transforms: np.ndarray) -> np.ndarray:
    """Express world keypoints (T, 21, 3) in the wrist frames (T, 4, 4)."""
    rot, trans = wrist_transforms[:, :3, :3], wrist_transforms[:, :3, 3]
    return np.einsum("tji,tkj->tki", rot, keypoints - trans[:, None, :])


def wrist_poses_from_transforms(wrist_transforms: np.ndarray) -> np.ndarray:
    """(T, 7) ``[x, y, z, qx, qy, qz, qw]`` from (T, 4, 4)."""
    quat = Rotation.from_matrix(wrist_transforms[:, :3, :3]).as_quat()
    return np.concatenate([wrist_transforms[:, :3, 3], quat], axis=1)


def _sequence_fk(seq: HOISequence, side: str) -> Any:
    index = 0 if side == "left" else 1
    return hand_fk_from_feature(np.asarray(seq.hand(side), dtype=np.float64), side,
                                float(seq.hand_scale[index]))


def sequence_keypoints(seq: HOISequence, side: str):
    """Wrist-frame keypoints (T, 21, 3) and world wrist poses (T, 7) of one side of ``seq``."""
    fk = _sequence_fk(seq, side)
    transforms = np.asarray(fk.transforms)[:, 0]
    return (wrist_frame_keypoints(np.asarray(fk.keypoints), transforms),
            wrist_poses_from_transforms(transforms))


def _check_keypoints(keypoints: Any) -> np.ndarray:
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3) or kp.shape[0] < 1:
        raise InvalidInput(f"expected (T, {NUM_KEYPOINTS}, 3), got {kp.shape}", "keypoints")
    if not np.isfinite(kp).all():
        raise InvalidInput("contains NaN or infinite values", "keypoints")
    return kp


def robot_targets(keypoints: np.ndarray, hand: RobotHand) -> np.ndarray:
    """Targets (T, K, 3) of the hand's ``keypoint_links`` (dict order), robot base frame."""
    return hand.targets(keypoints)[:, hand.keypoint_indices]
