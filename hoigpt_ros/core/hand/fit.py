"""Fitting hand poses to 21 keypoints: a closed-form start and a refined fit."""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from ..errors import InvalidInput
from .. import rotations as rot
from ..array_backend import is_tensor as _is_torch, torch, torch_available
from .fk import (ANATOMICAL_FRAMES, Array, JOINT_LIMITS, NUM_KEYPOINTS, REST_KEYPOINTS, hand_fk,
                 _LEVELS, _MIRROR_MAT, _MIRROR_VEC, _apply, _check_side, _clip, _const,
                 _scale_factor)
from .angles import clamp_angles, full_pose, joint_angles, rotmats_from_angles, _euler_matrix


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
