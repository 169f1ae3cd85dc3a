"""MANO parameters (global orient, 45-d pose, translation, shape) -> 99-d hand features.

Our hand feature stores the world position of the wrist *joint*, whereas MANO's
``trans`` is the model translation: the posed wrist joint is ``J0(shape) + trans``
(MANO rotates about J0). With a MANO model (``hoigpt_ros.core.mano``, loaded from the
user's own licensed files) the exact J0 of the subject's shape is used. Without one,
the mean-shape J0 of the MANO template is used; the error is the shape-dependent
part of J0, a few millimetres for adult hands.

MANO's template frame differs from our hand frame (core/hand.py: right hand x wrist ->
tips, y pinky -> thumb, z back of the hand). In MANO's right template the fingers
extend along -x, the thumb side is +z and the back of the hand +y, so a MANO pose maps
to ours by the constant rotation ``C`` (``p_ours = C p_mano``): global orientation
``R C^T`` and local joint rotations ``C R C^T``. MANO's left model is its right one
mirrored through the y-z plane; ours is mirrored through the x-z plane, which gives
the left-hand ``C`` below. Finger rotations are taken relative to the flat hand: a
dataset stored with MANO's ``flat_hand_mean=False`` (pose relative to the mean pose)
needs the model's ``hands_mean``, applied when ``mano_model`` provides it.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import NUM_JOINTS, hand_feature

# Mean-shape wrist joint of the MANO template, metres, in MANO's model frame.
# The left model is the right one mirrored through its y-z plane.
MANO_MEAN_WRIST = {"right": np.array([0.0957, 0.0064, 0.0062]),
                   "left": np.array([-0.0957, 0.0064, 0.0062])}


MANO_TO_HAND = {"right": np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
                "left": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])}


def mano_rotations_to_hand_frame(rotmats: np.ndarray, side: str) -> np.ndarray:
    """(..., 16, 3, 3) MANO global + local rotations -> the same pose in our hand frame."""
    c = MANO_TO_HAND[side]
    out = np.einsum("ij,...njk,lk->...nil", c, rotmats, c)
    out[..., 0, :, :] = rotmats[..., 0, :, :] @ c.T
    return out


def template_wrist_offset(side: str) -> np.ndarray:
    """The mean-shape MANO wrist joint J0 for ``side`` (3,), metres.

    Prefers a template offset exported by :mod:`hoigpt_ros.core.hand`, when it has one.
    """
    try:
        from ..core import hand as hand_model
        exported = getattr(hand_model, "MANO_WRIST_OFFSET", None)
    except ImportError:
        exported = None
    if isinstance(exported, dict) and side in exported:
        return np.asarray(exported[side], dtype=np.float64)
    return MANO_MEAN_WRIST[side].copy()


def wrist_offset(side: str, shape: Optional[np.ndarray] = None,
                 mano_model: Optional[Any] = None) -> np.ndarray:
    """J0 for ``side``: exact from ``mano_model`` if given, else the template (3,)."""
    if mano_model is not None:
        betas = np.zeros(10) if shape is None else np.asarray(shape, dtype=np.float64)
        joints_fn = getattr(mano_model, "rest_joints", None)
        if joints_fn is None:
            raise InvalidInput("MANO model has no rest_joints(betas)", "mano_model")
        joints = np.asarray(joints_fn(betas.reshape(-1)[:10]), dtype=np.float64)
        return joints.reshape(-1, 3)[0]
    return template_wrist_offset(side)


def _check(name: str, arr: Any, cols: int, source: str) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != cols:
        raise InvalidInput(f"{source}: '{name}' must be (F, {cols}), got {a.shape}", name)
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"{source}: '{name}' has non-finite values", name)
    return a


def mano_hand_feature(global_orient: Any, pose: Any, trans: Any, side: str,
                      shape: Optional[Any] = None, mano_model: Optional[Any] = None,
                      source: str = "MANO") -> np.ndarray:
    """(F, 99) features from MANO axis-angle global orient (F, 3), pose (F, 45), trans (F, 3).

    ``shape`` (F, 10) or (10,) selects J0 when ``mano_model`` is given (its mean is used).
    ``source`` names the file in error messages.
    """
    go = _check("global_orient", global_orient, 3, source)
    ps = _check("pose", pose, 3 * (NUM_JOINTS - 1), source)
    tr = _check("trans", trans, 3, source)
    if not (go.shape[0] == ps.shape[0] == tr.shape[0]):
        raise InvalidInput(f"{source}: frame counts differ (orient {go.shape[0]}, pose "
                           f"{ps.shape[0]}, trans {tr.shape[0]})", "pose")
    betas = None
    if shape is not None:
        betas = np.asarray(shape, dtype=np.float64).reshape(-1, 10).mean(axis=0)
    hands_mean = getattr(mano_model, "hands_mean", None) if mano_model is not None else None
    if hands_mean is not None:
        ps = ps + np.asarray(hands_mean, dtype=np.float64).reshape(1, -1)
    aa = np.concatenate([go[:, None, :], ps.reshape(-1, NUM_JOINTS - 1, 3)], axis=1)
    rotmats = mano_rotations_to_hand_frame(rot.axis_angle_to_matrix(aa), side)
    wrist = tr + wrist_offset(side, betas, mano_model)[None, :]
    return hand_feature(wrist, rotmats)
