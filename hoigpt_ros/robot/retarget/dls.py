"""The batched damped-least-squares keypoint solver (``dls``): every frame at once."""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..hands import RobotHand
from .options import DLSOptions
from .targets import robot_targets
from .jacobians import link_jacobians


def _dls_iterations(hand: RobotHand, targets: np.ndarray, q: np.ndarray, iterations: int,
                    opts: DLSOptions, smooth: bool) -> np.ndarray:
    links = list(hand.keypoint_links.values())
    weights = np.sqrt(np.array([hand.keypoint_weights[k] for k in hand.keypoint_links]))
    w = np.repeat(weights, 3)  # (3K,)
    free = np.array([n not in hand.hold_joints for n in hand.joint_names], dtype=float)
    eye = np.eye(hand.num_joints)
    last_cost = np.inf
    for _ in range(iterations):
        pos, jac = link_jacobians(hand, q, links)
        res = (targets - pos).reshape(q.shape[0], -1) * w
        jw = jac.reshape(q.shape[0], -1, hand.num_joints) * w[None, :, None] * free
        jw_t = jw.transpose(0, 2, 1)
        hess = jw_t @ jw + opts.damping * eye  # batched BLAS (einsum is slower here)
        grad = (jw_t @ res[..., None])[..., 0]
        if smooth and q.shape[0] > 2:
            neighbours = q.copy()
            neighbours[1:-1] = 0.5 * (q[:-2] + q[2:])
            hess = hess + opts.smoothness * eye
            grad = grad + opts.smoothness * (neighbours - q)
        step = np.linalg.solve(hess, grad[..., None])[..., 0] * free
        q = hand.clip(q + np.clip(step, -opts.max_step, opts.max_step))
        cost = float((res ** 2).sum())
        if abs(last_cost - cost) < opts.tolerance * q.shape[0]:
            break
        last_cost = cost
    return q


def solve_dls(hand: RobotHand, keypoints: np.ndarray, init: Optional[np.ndarray] = None,
              options: Optional[DLSOptions] = None) -> np.ndarray:
    """Joint values (T, J) for wrist-frame human keypoints (T, 21, 3), all frames at once.

    A coarse pass solves every ``coarse_stride``-th frame from ``init`` (default: the
    neutral pose) and its result, interpolated in time, warm-starts the full pass.
    """
    opts = options or DLSOptions()
    targets = robot_targets(keypoints, hand)
    count = targets.shape[0]
    start = hand.clip(np.asarray(init, dtype=np.float64) if init is not None
                      else hand.neutral())
    for joint, value in hand.hold_joints.items():
        start[..., hand.joint_names.index(joint)] = value
    coarse_idx = np.unique(np.r_[np.arange(0, count, max(opts.coarse_stride, 1)), count - 1])
    coarse = _dls_iterations(hand, targets[coarse_idx],
                             np.tile(start, (len(coarse_idx), 1)), opts.coarse_iterations,
                             opts, smooth=False)
    frames = np.arange(count)
    q0 = np.stack([np.interp(frames, coarse_idx, coarse[:, j])
                   for j in range(hand.num_joints)], axis=1)
    return _dls_iterations(hand, targets, q0, opts.iterations, opts, smooth=True)
