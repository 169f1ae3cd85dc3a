"""The object-aware world fit: joints and a base offset that put the fingertips on the object."""

from __future__ import annotations

import functools
from typing import Any, List, Optional, Tuple

import numpy as np

from ...core.errors import HOIError
from ...core.geometry import signed_distance_world
from ...core.hand import KEYPOINT_NAMES
from ...core.sequence import HOISequence
from ..hands import RobotHand
from .options import WorldFitOptions
from .result import WorldFit
from .filters import zero_phase_lowpass
from .collisions import finger_radius, _contact_pull, _penetration_push
from .jacobians import frame_normal_equations, link_jacobians


def sequence_object(seq: HOISequence) -> Optional[Any]:
    """Return the ``core.objects`` model of ``seq`` (``meta['object_spec']``/``object_id``)."""
    from ...core import objects
    spec = (seq.meta or {}).get("object_spec")
    if spec:
        return objects.object_from_spec(spec)
    if seq.object_id:
        try:
            return objects.get_object(seq.object_id)
        except (HOIError, KeyError):  # not a library object: fit without object awareness
            return None
    return None


def contact_aware_tips(tips_world: np.ndarray, radius: float, obj: Any,
                       obj_feats: Optional[np.ndarray],
                       opts: WorldFitOptions) -> np.ndarray:
    """Robot fingertip targets (T, F, 3) in the world from human fingertips.

    Both fingertip points are the ends of the fingers, so a target is the human tip,
    moved out of the object when the human tip is inside it and, near the object, a
    further ``opts.tip_surface_offset_m`` along the normal; tips closer together than two
    robot finger radii (``radius``) are spread apart; none goes below the table.
    """
    offset = opts.tip_surface_offset_m
    out = tips_world.copy()
    has_object = obj is not None and obj_feats is not None
    if has_object:
        sd, _, normal = signed_distance_world(obj, tips_world, obj_feats)
        sd = np.asarray(sd)
        fade = np.clip((opts.contact_band_m + opts.fade_band_m - sd) / opts.fade_band_m,
                       0.0, 1.0)
        out = out + np.asarray(normal) * (offset * fade + np.clip(-sd, 0.0, None))[..., None]
    # Human fingertips sit closer together than robot fingertip spheres can: spread them
    # to one robot tip diameter apart (else the robot fingers collide), then back out of
    # the object where spreading pushed a tip in.
    for _ in range(opts.separation_passes):
        out = separate_points(out, 2.0 * radius + opts.tip_gap_m)
        if has_object:
            sd, _, normal = signed_distance_world(obj, out, obj_feats)
            out = out + np.asarray(normal) * np.clip(-np.asarray(sd), 0.0, None)[..., None]
    out[..., 2] = np.maximum(out[..., 2], offset)
    return out


def pad_contact_targets(tips_world: np.ndarray, radius: float, obj: Any,
                        obj_feats: Optional[np.ndarray], opts: WorldFitOptions
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """Fingertip-sphere centre targets (T, F, 3, world) and their weights (T, F) in [0, 1].

    Where a human fingertip touches the object (within ``contact_band_m``, fading out over
    ``fade_band_m``) the robot fingertip sphere should touch it too: its centre goes to the
    surface point nearest the human tip, ``radius - contact_squeeze_m`` out along the normal.
    """
    if obj is None or obj_feats is None or radius <= 0:
        return tips_world.copy(), np.zeros(tips_world.shape[:2])
    sd, _, normal = signed_distance_world(obj, tips_world, obj_feats)
    sd, normal = np.asarray(sd), np.asarray(normal)
    weight = np.clip((opts.contact_band_m + opts.fade_band_m - sd) / opts.fade_band_m, 0, 1)
    centers = tips_world + normal * (radius - opts.contact_squeeze_m - sd)[..., None]
    return centers, weight


def separate_points(points: np.ndarray, min_distance: float) -> np.ndarray:
    """Push every pair of (T, F, 3) points closer than ``min_distance`` apart, half each."""
    diff = points[:, :, None] - points[:, None, :]  # (T, F, F, 3)
    dist = np.linalg.norm(diff, axis=-1)
    deficit = np.where(dist > 1e-9, np.clip(min_distance - dist, 0.0, None), 0.0)
    direction = diff / np.maximum(dist, 1e-9)[..., None]
    return points + 0.5 * np.einsum("tfg,tfgi->tfi", deficit, direction)


def finger_chains(hand: RobotHand, depth: int = 3) -> List[List[str]]:
    """Per fingertip: the tip link and its ``depth`` parent links (tip first)."""
    parent = {j.child: j.parent for j in hand.kinematics.model.joints}
    chains = []
    for tip in hand.fingertip_links:
        chain = [tip]
        while len(chain) <= depth and chain[-1] in parent \
                and parent[chain[-1]] != hand.kinematics.model.root:
            chain.append(parent[chain[-1]])
        chains.append(chain)
    return chains


@functools.lru_cache(maxsize=32)
def _finger_samples(chain_lengths: Tuple[int, ...]
                    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bone sample weights (S, L) and the pairs (P,), (P,) of samples on different fingers.

    Each finger's chain (tip first, ``chain_lengths`` links) is sampled at its links and a
    third and two thirds along each bone; row ``s`` of the weights maps the chains' link
    positions (L, 3), concatenated, to sample ``s``. Built once per chain layout.
    """
    total = int(sum(chain_lengths))
    rows, finger = [], []
    start = 0
    for f, length in enumerate(chain_lengths):
        for i in range(length):
            for w in ((0.0, 1 / 3, 2 / 3) if i + 1 < length else (0.0,)):
                row = np.zeros(total)
                row[start + i] += 1 - w
                row[start + min(i + 1, length - 1)] += w
                rows.append(row)
                finger.append(f)
        start += length
    finger = np.array(finger)
    ia, ib = np.triu_indices(len(finger), 1)
    keep = finger[ia] != finger[ib]
    return np.stack(rows), ia[keep], ib[keep]


def _finger_clearance_terms(pos: np.ndarray, jac: np.ndarray, chains: List[List[str]],
                            min_distance: float, weight: float
                            ) -> Tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton (hessian (T, J, J), gradient (T, J)) pushing fingers apart.

    Residual per pair of bone points on different fingers: ``min_distance - |pa - pb|``
    where positive (robot fingers are thicker than human ones and would collide).
    ``pos``/``jac`` are the positions/Jacobians of the chains' links, concatenated.
    """
    samples, ia, ib = _finger_samples(tuple(len(c) for c in chains))
    count, links, joints = pos.shape[0], pos.shape[1], jac.shape[-1]
    points = samples @ pos  # (T, S, 3)
    points -= points.mean(axis=1, keepdims=True)  # smaller numbers for the Gram form
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b from one batched product: far cheaper than the
    # (T, P, 3) differences of every pair when only the violated ones are needed.
    sq_norm = np.einsum("tsi,tsi->ts", points, points)
    gram = (points @ points.transpose(0, 2, 1)).reshape(count, -1)
    sq = sq_norm[:, ia] + sq_norm[:, ib] - 2.0 * gram[:, ia * len(samples) + ib]
    t, p = np.nonzero(sq < min_distance ** 2)  # only the violated pairs cost anything
    if t.size == 0:
        return np.zeros((count, joints, joints)), np.zeros((count, joints))
    flat_a, flat_b = t * len(samples) + ia[p], t * len(samples) + ib[p]
    diff = points.reshape(-1, 3)[flat_a] - points.reshape(-1, 3)[flat_b]
    dist = np.sqrt(np.einsum("ki,ki->k", diff, diff))
    res = (min_distance - dist) * weight
    unit = diff / np.maximum(dist, 1e-9)[:, None]
    # The samples' Jacobians once per frame, then d(pa - pb)/dq of each violated pair
    # (thick fingers violate thousands of pairs per sequence).
    sample_jac = (samples @ jac.reshape(count, links, -1)).reshape(-1, 3, joints)
    row = (unit[:, None, :] @ (sample_jac[flat_a] - sample_jac[flat_b]))[:, 0] * weight
    return frame_normal_equations(t, row, res, count)  # np.nonzero returns t sorted


def solve_world_fit(hand: RobotHand, q_shape: np.ndarray, tip_targets: np.ndarray,
                    options: Optional[WorldFitOptions] = None,
                    pad_targets: Optional[np.ndarray] = None,
                    pad_weight: Optional[np.ndarray] = None
                    ) -> Tuple[np.ndarray, np.ndarray]:
    """Joints (T, J) and base offsets (T, 3) putting the fingertips on ``tip_targets``.

    ``tip_targets`` (T, F, 3) are in the (unshifted) base frame; ``q_shape`` is the
    shape-preserving solution, used as start and as a weak posture prior. Damped
    Gauss-Newton on ``[q, d]`` with the offset smoothed over neighbouring frames.
    ``pad_targets`` (T, F, 3, same frame) are targets of the fingertip sphere centres,
    blended in with ``pad_weight`` (T, F) (the fingertip point keeps ``1 - pad_weight``).
    """
    opts = options or WorldFitOptions()
    count, joints = q_shape.shape
    tips = len(hand.fingertip_links)
    free = np.array([n not in hand.hold_joints for n in hand.joint_names], dtype=float)
    q = q_shape.copy()
    chains = finger_chains(hand)
    links = [n for chain in chains for n in chain]
    tip_rows = np.cumsum([0] + [len(c) for c in chains[:-1]])  # each chain starts at its tip
    radius = finger_radius(hand)
    rest = hand.kinematics.link_positions(hand.neutral()[None], links)[0]
    pad_frac = radius / np.linalg.norm(rest[tip_rows] - rest[tip_rows + 1], axis=1).clip(1e-6)
    w_pad = np.zeros((count, tips)) if pad_weight is None else np.asarray(pad_weight)
    pad_targets = tip_targets if pad_targets is None else pad_targets
    w_rows = np.sqrt(np.concatenate([1.0 - w_pad, w_pad], axis=1))[..., None]  # (T, 2F, 1)
    targets2 = np.concatenate([tip_targets, pad_targets], axis=1)
    clearance = 2.0 * finger_radius(hand) + opts.tip_gap_m
    d = (tip_targets - hand.fingertip_positions(q)).mean(axis=1)
    jac_d = np.tile(np.eye(3), (2 * tips, 1))[None] * np.repeat(w_rows, 3, axis=1)
    reg = np.diag(np.r_[np.full(joints, 1e-6 + opts.posture_weight),
                        np.full(3, opts.offset_damping + opts.offset_smoothness)])
    for _ in range(opts.iterations):
        pos_all, jac_all = link_jacobians(hand, q, links)
        frac = pad_frac[None, :, None]
        pos = np.concatenate([pos_all[:, tip_rows], pos_all[:, tip_rows] + frac * (
            pos_all[:, tip_rows + 1] - pos_all[:, tip_rows])], axis=1)
        jac = np.concatenate([jac_all[:, tip_rows], jac_all[:, tip_rows] + frac[..., None] * (
            jac_all[:, tip_rows + 1] - jac_all[:, tip_rows])], axis=1) * w_rows[..., None]
        res = ((targets2 - pos - d[:, None]) * w_rows).reshape(count, -1)
        full = np.concatenate([jac.reshape(count, -1, joints) * free, jac_d], axis=2)
        full_t = full.transpose(0, 2, 1)
        hess = full_t @ full + reg  # batched BLAS, much faster than einsum here
        grad = (full_t @ res[..., None])[..., 0]
        neighbours = d.copy()
        if count > 2:
            neighbours[1:-1] = 0.5 * (d[:-2] + d[2:])
        grad[:, :joints] += opts.posture_weight * (q_shape - q)
        c_hess, c_grad = _finger_clearance_terms(pos_all, jac_all, chains, clearance,
                                                 opts.clearance_weight)
        hess[:, :joints, :joints] += c_hess * np.outer(free, free)
        grad[:, :joints] += c_grad * free
        grad[:, joints:] += opts.offset_smoothness * (neighbours - d)
        step = np.linalg.solve(hess, grad[..., None])[..., 0]
        q = hand.clip(q + np.clip(step[:, :joints] * free, -opts.max_step, opts.max_step))
        d = d + np.clip(step[:, joints:], -opts.max_offset_step, opts.max_offset_step)
    return q, d


def fit_in_world(hand: RobotHand, q_shape: np.ndarray, keypoints_world: np.ndarray,
                 wrist_transforms: np.ndarray, obj: Any = None,
                 obj_feats: Optional[np.ndarray] = None,
                 options: Optional[WorldFitOptions] = None,
                 contact: Optional[np.ndarray] = None) -> WorldFit:
    """Object-aware joints and robot base poses for one hand (see the section comment)."""
    opts = options or WorldFitOptions()
    rot_w, pos_w = wrist_transforms[:, :3, :3], wrist_transforms[:, :3, 3]
    tip_idx = [KEYPOINT_NAMES.index(k) for k in hand.fingertip_keypoints]
    targets = contact_aware_tips(keypoints_world[:, tip_idx], finger_radius(hand), obj,
                                 obj_feats, opts)
    local = np.einsum("tji,tkj->tki", rot_w, targets - pos_w[:, None])
    pads, pad_weight = pad_contact_targets(keypoints_world[:, tip_idx], finger_radius(hand),
                                           obj, obj_feats, opts)
    pads_local = np.einsum("tji,tkj->tki", rot_w, pads - pos_w[:, None])
    q, d = solve_world_fit(hand, q_shape, local, opts, pads_local, pad_weight)
    d = zero_phase_lowpass(d, hand.low_pass_alpha)
    if contact is not None:
        pull = _contact_pull(hand, q, rot_w, pos_w + np.einsum("tij,tj->ti", rot_w, d), obj,
                             obj_feats, np.asarray(contact, dtype=bool), opts)
        d = d + zero_phase_lowpass(np.einsum("tji,tj->ti", rot_w, pull), hand.low_pass_alpha)
    push_total = np.zeros_like(d)
    for _ in range(opts.push_iterations):
        push = _penetration_push(hand, q, rot_w, pos_w + np.einsum("tij,tj->ti", rot_w, d),
                                 obj, obj_feats, opts)
        if not np.any(push):
            break
        push_total += push
        d = d + np.einsum("tji,tj->ti", rot_w, push)
    base = wrist_transforms.copy()
    base[:, :3, 3] = pos_w + np.einsum("tij,tj->ti", rot_w, d)
    return WorldFit(q=q, base_offset=d, tip_targets=targets, base_transforms=base,
                    push=push_total)


def world_fingertip_errors(hand: RobotHand, q: np.ndarray, base_transforms: np.ndarray,
                           tip_targets: np.ndarray) -> np.ndarray:
    """(T,) mean distance (m) between the robot fingertips and their world targets."""
    tips = hand.fingertip_positions(q)
    world = (np.einsum("tij,tkj->tki", base_transforms[:, :3, :3], tips)
             + base_transforms[:, None, :3, 3])
    return np.linalg.norm(world - tip_targets, axis=-1).mean(axis=1)
