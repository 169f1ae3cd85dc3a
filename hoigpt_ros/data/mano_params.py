"""MANO parameters (global orient, 45-d pose, translation, shape) -> 99-d hand features.

Our hand feature stores the world position of the wrist *joint*, whereas MANO's
``trans`` is the model translation: the posed wrist joint is ``J0(shape) + trans``
(MANO rotates about J0). With a MANO model (``hoigpt_ros.core.mano``, loaded from the
user's own licensed files) the MANO hand is skinned and our hand model is fitted to its
21 keypoints, which gives the exact wrist joint and the subject's hand scale. Without one,
the mean-shape J0 of the MANO template is used (the shape-dependent part of J0, a
few millimetres for adult hands, is ignored) and hand scale is 1.

MANO's template frame differs from our hand frame (core/hand/: right hand x wrist ->
tips, y pinky -> thumb, z back of the hand). In MANO's right template the fingers
extend along -x, the thumb side is +z and the back of the hand +y, so a MANO pose maps
to ours by the constant rotation ``C`` (``p_ours = C p_mano``): global orientation
``R C^T`` and local joint rotations ``C R C^T``. MANO's left model is its right one
mirrored through the y-z plane; ours is mirrored through the x-z plane, which gives
the left-hand ``C`` below. Without a model, finger rotations are taken as
given, relative to MANO's flat hand: data stored with ``flat_hand_mean=False`` (relative
to MANO's mean pose) is then off by that mean pose, which only the licensed model file
holds — pass the model to get it right.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import NUM_JOINTS, hand_feature

# Mean-shape wrist joint of the MANO template, metres, in MANO's model frame.
# The left model is the right one mirrored through its y-z plane.
MANO_MEAN_WRIST = {"right": np.array([0.0957, 0.0064, 0.0062]),
                   "left": np.array([-0.0957, 0.0064, 0.0062])}
# p_ours = C p_mano per side (see the module docstring).
MANO_TO_HAND = {"right": np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
                "left": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])}


def mano_rotations_to_hand_frame(rotmats: np.ndarray, side: str) -> np.ndarray:
    """(..., 16, 3, 3) MANO global + local rotations -> the same pose in our hand frame."""
    c = MANO_TO_HAND[side]
    out = np.einsum("ij,...njk,lk->...nil", c, rotmats, c)
    out[..., 0, :, :] = rotmats[..., 0, :, :] @ c.T
    return out


def template_wrist_offset(side: str) -> np.ndarray:
    """Return the mean-shape MANO wrist joint J0 for ``side`` (3,), metres."""
    return MANO_MEAN_WRIST[side].copy()


def _check(name: str, arr: Any, cols: int, source: str) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != cols:
        raise InvalidInput(f"{source}: '{name}' must be (F, {cols}), got {a.shape}", name)
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"{source}: '{name}' has non-finite values", name)
    return a


def _model_for(mano_model: Any, side: str) -> Any:
    model = mano_model.get(side) if isinstance(mano_model, dict) else mano_model
    if model is None:
        return None
    if getattr(model, "side", side) != side:
        raise InvalidInput(f"the {side} hand needs a {side} MANO model, got "
                           f"{model.side}", "mano_model")
    return model


def _fit_with_mano(model: Any, go: np.ndarray, ps: np.ndarray, tr: np.ndarray,
                   betas: Optional[np.ndarray], side: str) -> Tuple[np.ndarray, float, float]:
    """Skin MANO and fit our hand to its 21 keypoints (exact wrist joint, true lengths)."""
    from ..core import hand
    b = np.zeros(10) if betas is None else betas
    kp = np.asarray(model.keypoints(model.forward(b, go, ps, tr)), dtype=np.float64)
    # hand size: wrist -> middle MCP relative to our template
    template = hand.rest_template(side)
    scale = float(np.median(np.linalg.norm(kp[:, 4] - kp[:, 0], axis=-1))
                  / np.linalg.norm(template[4] - template[0]))
    trans, rotmats, error = hand.fit_hand_to_keypoints(kp, side, scale=scale)
    return hand_feature(np.asarray(trans), np.asarray(rotmats)), scale, float(error)


def mano_hand_feature(global_orient: Any, pose: Any, trans: Any, side: str,
                      shape: Optional[Any] = None, mano_model: Optional[Any] = None,
                      source: str = "MANO") -> Tuple[np.ndarray, float, Dict[str, Any]]:
    """(F, 99) features from MANO axis-angle global orient (F, 3), pose (F, 45), trans (F, 3).

    Without ``mano_model`` the pose is converted analytically (template J0, frame change
    ``C``). With a :class:`hoigpt_ros.core.mano.ManoModel` (or a dict by side) the MANO
    hand is skinned with ``shape`` (F, 10) or (10,) (its mean over frames) and our hand
    fitted to its keypoints. Returns ``(features, hand_scale, info)``; ``source`` names
    the file in error messages.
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
    model = _model_for(mano_model, side) if mano_model is not None else None
    if model is not None:
        feat, scale, error = _fit_with_mano(model, go, ps, tr, betas, side)
        return feat, scale, dict(wrist_joint="mano_fit", fit_error_m=error)
    aa = np.concatenate([go[:, None, :], ps.reshape(-1, NUM_JOINTS - 1, 3)], axis=1)
    rotmats = mano_rotations_to_hand_frame(rot.axis_angle_to_matrix(aa), side)
    wrist = tr + template_wrist_offset(side)[None, :]
    return hand_feature(wrist, rotmats), 1.0, dict(wrist_joint="template_J0")
