"""Hand-object distance queries used to check a generated sequence."""

from __future__ import annotations

from typing import Tuple

import numpy as np

from ...core import geometry, hand, objects
from ...core.sequence import object_feature
from .. import grasping
from .motion import _KEYPOINT_SLACK_M, _Plan, _sdf


# ============================================================ contact and penetration
def _relative_frames(plan: _Plan, side: str) -> Tuple[np.ndarray, np.ndarray]:
    """Hand pose in the object frame, per frame: rotation (T, 3, 3) and position (T, 3)."""
    r_o, p_o = np.stack(plan.obj_rot), np.stack(plan.obj_pos)
    h = plan.hands[side]
    r_h, p_h = np.stack(h.rot), np.stack(h.pos)
    r_rel = np.swapaxes(r_o, 1, 2) @ r_h
    p_rel = np.einsum("tji,tj->ti", r_o, p_h - p_o)
    return r_rel, p_rel


def hand_object_queries(plan: _Plan) -> Tuple[np.ndarray, np.ndarray]:
    """Contact labels (T, 2) and per-frame max penetration (T,) via core.geometry.

    Frames whose hand-object relative pose repeats (a steady grasp) are evaluated once,
    and hand points outside the object's bounding box (+ margin) are left out: neither
    changes the result, since such points can neither touch nor penetrate.
    """
    n = plan.t
    contact = np.zeros((n, 2), dtype=bool)
    penetration = np.zeros(n)
    sdf = _sdf(*plan.key)
    art = np.asarray(plan.obj_art)
    for col, side in enumerate(("left", "right")):
        r_rel, p_rel = _relative_frames(plan, side)
        curl = np.stack(plan.hands[side].curl)
        near = _frames_near_box(side, r_rel, p_rel, curl, sdf)
        if near.size == 0:
            continue
        keys = np.round(np.concatenate([r_rel[near].reshape(-1, 9), p_rel[near], curl[near],
                                        art[near, None]], axis=1), 6)
        uniq, first, inverse = np.unique(keys, axis=0, return_index=True,
                                         return_inverse=True)
        frames = near[first]
        local = (grasping.hand_frame_points(side, curl[frames])
                 @ np.swapaxes(r_rel[frames], 1, 2) + p_rel[frames][:, None, :])
        labels, pen = _query_frames(plan.obj, sdf, local, art[frames])
        inverse = np.asarray(inverse).reshape(-1)
        contact[near, col] = labels[inverse]
        penetration[near] = np.maximum(penetration[near], pen[inverse])
    return contact, penetration


def _frames_near_box(side: str, r_rel: np.ndarray, p_rel: np.ndarray, curl: np.ndarray,
                     sdf: grasping.CulledSDF) -> np.ndarray:
    """Frames where some hand surface sample may lie inside the object's culling box."""
    rotmats = hand.full_pose(r_rel, hand.grasp_rotmats(curl, side=side))
    kp = np.asarray(hand.hand_fk(p_rel, rotmats, side).keypoints)  # (T, 21, 3)
    gap = np.linalg.norm(np.maximum(0.0, np.maximum(sdf.lo - kp, kp - sdf.hi)), axis=2)
    return np.flatnonzero(gap.min(axis=1) < _KEYPOINT_SLACK_M)


def _query_frames(obj: objects.ObjectModel, sdf: grasping.CulledSDF, local: np.ndarray,
                  art: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Contact labels and max penetration of (F, P, 3) object-frame hand points.

    Only points inside the object's box (+ margin) can touch; frames are grouped by how
    many such points they have, so padding stays small.
    """
    inside = np.all((local >= sdf.lo) & (local <= sdf.hi), axis=2)
    counts = inside.sum(axis=1)
    labels = np.zeros(len(local), dtype=bool)
    pen = np.zeros(len(local))
    order = [i for i in np.argsort(counts) if counts[i] > 0]
    far = sdf.hi + 1.0
    for chunk in range(0, len(order), 12):
        idx = np.asarray(order[chunk:chunk + 12])
        width = int(counts[idx].max())
        packed = np.tile(far, (len(idx), width, 1))
        for row, i in enumerate(idx):
            packed[row, :counts[i]] = local[i][inside[i]]
        feats = object_feature(np.zeros((len(idx), 3)), np.tile(np.eye(3), (len(idx), 1, 1)),
                               art[idx])
        got = geometry.contact_labels(obj, packed, feats)
        labels[idx] = got
        if got.any():  # penetration implies contact
            pen[idx[got]] = geometry.penetration_stats(
                obj, packed[got], feats[got])["per_frame_max"]
    return labels, pen


def _moving_frames(plan: _Plan) -> np.ndarray:
    """(T,) bool: the object pose or articulation changed from the previous frame."""
    pos, rots, art = np.stack(plan.obj_pos), np.stack(plan.obj_rot), np.asarray(plan.obj_art)
    moved = np.zeros(plan.t, dtype=bool)
    moved[1:] = ((np.abs(np.diff(pos, axis=0)).max(axis=1) > 1e-9)
                 | (np.abs(np.diff(rots, axis=0)).reshape(-1, 9).max(axis=1) > 1e-9)
                 | (np.abs(np.diff(art)) > 1e-9))
    return moved
