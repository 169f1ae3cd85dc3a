"""Hand-object contact geometry: frames, signed distances, plausibility metrics, losses.

All world-frame quantities follow the project conventions (z up, metres). An object
feature is the 10-vector ``[translation (3) | 6D rotation (6) | articulation (1)]``;
``R`` maps canonical object coordinates to the world: ``p_world = R p_local + t``.

The numpy functions (metrics) take an :class:`~hoigpt_ros.core.objects.ObjectModel`;
the torch functions (training losses, equations 4-7 of the HOIGPT paper) work on object
surface point clouds with normals so that they are differentiable and batched.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, NamedTuple, Optional, Tuple

import numpy as np

from .errors import InvalidInput
from .sequence import OBJECT_DIM, split_object_feature

from .array_backend import is_tensor, torch

Array = Any
_NN_BLOCK = 1 << 24  # elements of one distance block in the torch nearest-neighbour search
INSIDE_VOTE_K = 8  # nearest samples that vote on inside/outside
INSIDE_VOTE_QUORUM = 1.0  # share of them the point must be behind (all: no false insides)


# ============================================================ frames
def object_transform(obj_feat: Array) -> Tuple[Array, Array, Array]:
    """Split (..., 10) object features into ``R (..., 3, 3)``, ``t (..., 3)``, angle (...).

    Works for numpy arrays and torch tensors (differentiable).
    """
    if obj_feat.shape[-1] != OBJECT_DIM:
        raise InvalidInput(f"last axis must be {OBJECT_DIM}, got {tuple(obj_feat.shape)}",
                           "obj_feat")
    t, r, art = split_object_feature(obj_feat)
    return r, t, art


def to_object_frame(points_world: Array, obj_feat: Array) -> Array:
    """World points (..., N, 3) to the canonical frame of the object pose (..., 10)."""
    r, t, _ = object_transform(obj_feat)
    return (points_world - t[..., None, :]) @ r


def from_object_frame(points_local: Array, obj_feat: Array) -> Array:
    """Canonical points (..., N, 3) to the world frame of the object pose (..., 10)."""
    r, t, _ = object_transform(obj_feat)
    return points_local @ r.swapaxes(-1, -2) + t[..., None, :]  # both numpy and torch


def _as_frames(points_world: Any, obj_feats: Any, pname: str = "points_world"):
    p = np.asarray(points_world, dtype=np.float64)
    f = np.asarray(obj_feats, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != OBJECT_DIM:
        raise InvalidInput(f"must have shape (T, {OBJECT_DIM}), got {f.shape}", "obj_feats")
    if p.ndim != 3 or p.shape[0] != f.shape[0] or p.shape[2] != 3:
        raise InvalidInput(f"must have shape ({f.shape[0]}, N, 3), got {p.shape}", pname)
    if not np.all(np.isfinite(f)):
        raise InvalidInput("contains non-finite values", "obj_feats")
    if not np.all(np.isfinite(p)):
        raise InvalidInput("contains non-finite values", pname)
    return p, f


def signed_distance_world(obj: Any, points_world: Any, obj_feats: Any,
                          pname: str = "points_world"):
    """Signed distance of (T, N, 3) world points to the object posed by (T, 10) features.

    Each frame uses its own pose and articulation. Returns ``(sd (T, N), closest
    (T, N, 3), normal (T, N, 3))`` with closest points and normals in the world frame.
    """
    p, f = _as_frames(points_world, obj_feats, pname)
    r, _, art = object_transform(f)
    local = to_object_frame(p, f)
    sd, closest, normal = obj.signed_distance(local, art[:, None])
    return sd, from_object_frame(closest, f), normal @ r.swapaxes(-1, -2)


# ============================================================ point clouds
def point_cloud_distance(points: Array, cloud: Array, cloud_normals: Array,
                         workers: int = -1):
    """Nearest-neighbour signed distance of ``points`` (..., 3) to a cloud (M, 3) + normals.

    Returns ``(dist (...), sign (...), index (...))``: the Euclidean distance to the
    nearest cloud point, ``-1`` where ``(p - v) . n < 0`` (behind the surface) else
    ``+1``, and that point's index. Torch tensors go to
    :func:`point_cloud_distance_torch`.
    """
    if is_tensor(points):
        return point_cloud_distance_torch(points, cloud, cloud_normals)
    from scipy.spatial import cKDTree
    p = np.asarray(points, dtype=np.float64)
    c = np.asarray(cloud, dtype=np.float64)
    n = np.asarray(cloud_normals, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0:
        raise InvalidInput(f"must have shape (M, 3) with M > 0, got {c.shape}", "cloud")
    if n.shape != c.shape:
        raise InvalidInput(f"must match the cloud's shape {c.shape}, got {n.shape}",
                           "cloud_normals")
    if p.shape[-1:] != (3,) or not np.all(np.isfinite(p)):
        raise InvalidInput(f"must be finite (..., 3), got {p.shape}", "points")
    flat = p.reshape(-1, 3)
    dist, idx = cKDTree(c).query(flat, k=1, workers=workers)
    behind = np.einsum("ij,ij->i", flat - c[idx], n[idx]) < 0
    sign = np.where(behind, -1.0, 1.0)
    return dist.reshape(p.shape[:-1]), sign.reshape(p.shape[:-1]), idx.reshape(p.shape[:-1])


def _nearest_index(points: "torch.Tensor", cloud: "torch.Tensor") -> "torch.Tensor":
    """Index (B, K) of the nearest cloud point (B, N, 3) to each point (B, K, 3).

    Found without autograd in blocks (memory stays bounded); gradients then flow through
    the gathered points, which gives the same gradient as a min over all distances.
    """
    b, k, n = points.shape[0], points.shape[1], cloud.shape[1]
    step = max(1, _NN_BLOCK // max(1, b * n))
    out = []
    with torch.no_grad():
        for s in range(0, k, step):
            out.append(torch.cdist(points[:, s:s + step], cloud).argmin(dim=-1))
    if not out:
        return torch.zeros((b, 0), dtype=torch.long, device=points.device)
    return torch.cat(out, dim=1)


def _knn_index(points: "torch.Tensor", cloud: "torch.Tensor", k: int) -> "torch.Tensor":
    """Return indices (B, K, k) of the ``k`` nearest cloud points (B, N, 3), in blocks."""
    b, n = points.shape[0], cloud.shape[1]
    k = min(k, n)
    step = max(1, _NN_BLOCK // max(1, b * n))
    out = []
    with torch.no_grad():
        for s in range(0, points.shape[1], step):
            out.append(torch.cdist(points[:, s:s + step], cloud).topk(k, dim=-1,
                                                                      largest=False).indices)
    return torch.cat(out, dim=1)


def inside_by_vote(query, obj_points, obj_normals, k: int = INSIDE_VOTE_K,
                   quorum: float = INSIDE_VOTE_QUORUM):
    """Bool (B, T, K): ``query`` (B, T, K, 3) is inside the sampled surface.

    A point is inside when it lies behind the tangent plane ``(p - v) . n < 0`` of at
    least ``quorum`` of its ``k`` nearest samples. One nearest sample decides wrongly near
    edges and thin parts of a sparse cloud (a point 20 cm above a phone can be "behind"
    the nearest bottom-face sample); several neighbours agree only when it is inside.
    """
    b, t, kq, _ = query.shape
    if obj_points.dim() == 3:
        obj_points = obj_points[:, None].expand(b, t, -1, -1)
        obj_normals = obj_normals[:, None].expand(b, t, -1, -1)
    flat_q = query.reshape(b * t, kq, 3)
    cloud = obj_points.reshape(b * t, -1, 3)
    normals = obj_normals.reshape(b * t, -1, 3)
    idx = _knn_index(flat_q, cloud, k)  # (BT, K, k)
    flat_idx = idx.reshape(b * t, -1)
    v = _gather(cloud, flat_idx).reshape(*idx.shape, 3)
    n = _gather(normals, flat_idx).reshape(*idx.shape, 3)
    behind = (((flat_q[:, :, None, :] - v) * n).sum(-1) < 0).to(query.dtype).mean(-1)
    return (behind >= quorum).reshape(b, t, kq)


def _gather(cloud: "torch.Tensor", idx: "torch.Tensor") -> "torch.Tensor":
    return torch.gather(cloud, 1, idx[..., None].expand(*idx.shape, cloud.shape[-1]))


def _safe_norm(v: "torch.Tensor") -> "torch.Tensor":
    # Clamped so the gradient stays finite when a point sits exactly on a cloud point.
    return torch.sqrt(torch.clamp((v * v).sum(-1), min=1e-12))


def point_cloud_distance_torch(points, cloud, cloud_normals):
    """Torch :func:`point_cloud_distance`: (B, K, 3) or (K, 3) against (B, M, 3) / (M, 3).

    ``dist`` is differentiable with respect to both the points and the cloud.
    """
    squeeze = points.dim() == 2
    p = points[None] if squeeze else points
    c = cloud[None] if cloud.dim() == 2 else cloud
    nrm = cloud_normals[None] if cloud_normals.dim() == 2 else cloud_normals
    c = c.expand(p.shape[0], -1, -1)
    nrm = nrm.expand(p.shape[0], -1, -1)
    idx = _nearest_index(p, c)
    diff = p - _gather(c, idx)
    dist = _safe_norm(diff)
    sign = torch.where((diff * _gather(nrm, idx)).sum(-1) < 0, -1.0, 1.0).to(p.dtype)
    if squeeze:
        return dist[0], sign[0], idx[0]
    return dist, sign, idx


# ============================================================ metrics (numpy)
def penetration_stats(obj: Any, hand_points: Any, obj_feats: Any,
                      threshold: float = 0.002) -> Dict[str, Any]:
    """Penetration of hand points (T, P, 3) into the object posed by (T, 10) features.

    Returns ``max_depth_m``, ``mean_depth_m`` (over penetrating points, 0 if none),
    ``frac_frames_above`` (fraction of frames whose max depth exceeds ``threshold``),
    ``per_frame_max`` (T,) and ``num_penetrating`` (count of points inside).
    """
    sd, _, _ = signed_distance_world(obj, hand_points, obj_feats, "hand_points")
    depth = np.clip(-sd, 0.0, None)
    per_frame = depth.max(axis=1) if depth.shape[1] else np.zeros(depth.shape[0])
    inside = sd < 0
    return dict(max_depth_m=float(per_frame.max()) if len(per_frame) else 0.0,
                mean_depth_m=float(depth[inside].mean()) if inside.any() else 0.0,
                frac_frames_above=float(np.mean(per_frame > threshold))
                if len(per_frame) else 0.0,
                per_frame_max=per_frame, num_penetrating=int(inside.sum()))


def contact_labels(obj: Any, hand_points: Any, obj_feats: Any,
                   threshold: float = 0.005) -> np.ndarray:
    """(T,) bool: some hand point lies within ``threshold`` of the surface or inside."""
    sd, _, _ = signed_distance_world(obj, hand_points, obj_feats, "hand_points")
    if sd.shape[1] == 0:
        return np.zeros(sd.shape[0], dtype=bool)
    return sd.min(axis=1) < threshold


def interpenetration_volume(obj: Any, obj_feat: Any,
                            inside_fn: Callable[[np.ndarray], np.ndarray],
                            pitch: float = 0.005, max_cells: int = 20_000_000) -> float:
    """Hand-object intersection volume in m^3 (ObMan): voxels of the object inside the hand.

    The object (posed by ``obj_feat`` (10,)) is voxelized at ``pitch``; the centres of the
    voxels inside it are mapped to the world and passed to ``inside_fn`` (the hand's
    inside test, (K, 3) -> (K,) bool); the count of True times ``pitch^3`` is returned.
    """
    feat = np.asarray(obj_feat, dtype=np.float64).reshape(-1)
    if feat.shape != (OBJECT_DIM,) or not np.all(np.isfinite(feat)):
        raise InvalidInput(f"must be {OBJECT_DIM} finite numbers", "obj_feat")
    if not np.isfinite(pitch) or pitch <= 0:
        raise InvalidInput(f"must be > 0, got {pitch}", "pitch")
    art = float(feat[9])
    lo, hi = obj.bounding_box(art)
    counts = np.maximum(np.ceil((hi - lo) / pitch).astype(np.int64), 1)
    if int(np.prod(counts)) > max_cells:
        raise InvalidInput(f"{int(np.prod(counts))} voxels at pitch {pitch} m exceed "
                           f"{max_cells}; use a larger pitch", "pitch")
    axes = [lo[i] + (np.arange(counts[i]) + 0.5) * pitch for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside_obj = grid[obj.signed_distance(grid, art)[0] < 0]
    if len(inside_obj) == 0:
        return 0.0
    world = from_object_frame(inside_obj, feat)
    hit = np.asarray(inside_fn(world), dtype=bool).reshape(-1)
    if hit.shape != (len(world),):
        raise InvalidInput(f"must return {len(world)} booleans, got {hit.shape}",
                           "inside_fn")
    return float(hit.sum()) * pitch ** 3


# ============================================================ torch helpers
def _hinge_rotate(points, angle, axis, origin):
    """Rodrigues rotation of (B, T, N, 3) points about a fixed hinge by angle (B, T)."""
    ax = torch.as_tensor(axis, dtype=points.dtype, device=points.device)
    org = torch.as_tensor(origin, dtype=points.dtype, device=points.device)
    v = points - org
    c, s = torch.cos(angle)[..., None, None], torch.sin(angle)[..., None, None]
    cross = torch.linalg.cross(ax.expand_as(v), v, dim=-1)
    dot = (v * ax).sum(-1, keepdim=True)
    return v * c + cross * s + (1 - c) * dot * ax + org


def transform_object_points(points, obj_feat, normals=None, moving_mask=None,
                            hinge: Optional[Dict[str, Any]] = None):
    """Canonical object points to the world, differentiably (torch).

    ``points`` (N, 3) or (B, N, 3) at articulation 0; ``obj_feat`` (B, T, 10) (or (T, 10),
    then B = 1 is added). With ``moving_mask`` (N,) bool and the object's ``hinge``, the
    moving-part points (and normals) are first rotated by each frame's articulation.
    Returns ``(points (B, T, N, 3), normals (B, T, N, 3) or None)``.
    """
    feat = obj_feat[None] if obj_feat.dim() == 2 else obj_feat
    b, t = feat.shape[:2]
    pts = points[None] if points.dim() == 2 else points
    pts = pts[:, None].expand(b, t, -1, -1).to(feat.dtype)
    nrm = None
    if normals is not None:
        nrm = normals[None] if normals.dim() == 2 else normals
        nrm = nrm[:, None].expand(b, t, -1, -1).to(feat.dtype)
    r, trans, art = object_transform(feat)
    if moving_mask is not None and hinge is not None:
        m = torch.as_tensor(moving_mask, dtype=torch.bool, device=feat.device)[..., None]
        pts = torch.where(m, _hinge_rotate(pts, art, hinge["axis"], hinge["origin"]), pts)
        if nrm is not None:
            nrm = torch.where(m, _hinge_rotate(nrm, art, hinge["axis"], (0.0, 0.0, 0.0)), nrm)
    world = pts @ r.transpose(-1, -2) + trans[..., None, :]
    return world, (nrm @ r.transpose(-1, -2) if nrm is not None else None)


def _nearest_on_object(query, obj_points, obj_normals=None):
    """Nearest object point (and normal) to each query point (B, T, K, 3).

    ``obj_points`` is per frame (B, T, N, 3) or shared by all frames (B, N, 3).
    """
    b, t, k, _ = query.shape
    if obj_points.dim() == 3:  # one cloud per sequence: search all frames at once
        flat_q = query.reshape(b, t * k, 3)
        idx = _nearest_index(flat_q, obj_points)
        near = _gather(obj_points, idx).reshape(b, t, k, 3)
        nrm = None if obj_normals is None else _gather(obj_normals, idx).reshape(b, t, k, 3)
        return near, nrm
    flat_q = query.reshape(b * t, k, 3)
    cloud = obj_points.reshape(b * t, -1, 3)
    idx = _nearest_index(flat_q, cloud)
    near = _gather(cloud, idx).reshape(b, t, k, 3)
    nrm = None
    if obj_normals is not None:
        nrm = _gather(obj_normals.reshape(b * t, -1, 3), idx).reshape(b, t, k, 3)
    return near, nrm


def _frame_mask(mask, like):
    """Float (B, T, 1) validity weights (1 = real frame, 0 = padding)."""
    if mask is None:
        return torch.ones(like.shape[0], like.shape[1], 1, dtype=like.dtype,
                          device=like.device)
    return mask.to(like.dtype)[..., None]


def point_to_object_distance(query, obj_points):
    """D(x) = min_j ||V_j - x|| for (B, T, K, 3) points: (B, T, K), differentiable."""
    near, _ = _nearest_on_object(query, obj_points)
    return _safe_norm(query - near)


# ============================================================ losses (torch)
def penetration_loss(hand_verts, obj_points, obj_normals, mask=None):
    """Eq. 4: mean over penetrating hand vertices of the min squared distance to the object.

    A vertex ``p`` penetrates when it is behind the tangent planes ``(p - v) . n < 0`` of
    its nearest object samples (:func:`inside_by_vote`; the paper's test with one closest
    vertex misjudges many points near edges and thin parts of a 1024-point cloud).
    Shapes: hand (B, T, P, 3); object points/normals (B, T, N, 3) or (B, N, 3); ``mask``
    (B, T) bool for real (unpadded) frames. The mean runs over every penetrating vertex of
    the batch; 0 when none penetrates.
    """
    near, _ = _nearest_on_object(hand_verts, obj_points, obj_normals)
    diff = hand_verts - near
    inside = inside_by_vote(hand_verts, obj_points, obj_normals).to(hand_verts.dtype)
    inside = inside * _frame_mask(mask, hand_verts)
    sq = (diff * diff).sum(-1)
    return (sq * inside).sum() / inside.sum().clamp_min(1.0)


def contact_approach_loss(hand_joints, obj_points, phi: float = 0.02, mask=None):
    """Eq. 5: sum of D(J) over joints with D(J) <= phi, normalised per valid joint.

    The sum runs over the joints already within ``phi`` (m) of the object and is divided
    by the number of valid (unpadded) joints in the batch, so it equals the paper's sum
    up to a constant factor and does not grow with the batch size.
    """
    dist = point_to_object_distance(hand_joints, obj_points)
    valid = _frame_mask(mask, hand_joints).expand_as(dist)
    near = (dist <= phi).to(dist.dtype) * valid
    return (dist * near).sum() / valid.sum().clamp_min(1.0)


def contact_region_loss(gt_verts, pred_verts, obj_points, tau: float = 0.01, mask=None,
                        sharpness: Optional[float] = None):
    """Eq. 6: over GT vertices with D(P) < tau, ``|Phi(P) - Phi(P_hat)| + D(P_hat)``.

    ``Phi`` is the contact indicator D < tau. For the prediction it is replaced by the
    smooth surrogate ``sigmoid((tau - D) / s)`` (``s = sharpness``, default tau / 10) so
    the term has a gradient; the GT indicator stays binary. Vertices correspond by index;
    the result is the mean over the selected GT vertices of valid frames (0 if none).
    """
    s = tau / 10.0 if sharpness is None else sharpness
    with torch.no_grad():
        d_gt = point_to_object_distance(gt_verts, obj_points)
    d_pred = point_to_object_distance(pred_verts, obj_points)
    phi_gt = (d_gt < tau).to(d_pred.dtype)
    phi_pred = torch.sigmoid((tau - d_pred) / s)
    sel = phi_gt * _frame_mask(mask, pred_verts)
    term = (phi_gt - phi_pred).abs() + d_pred
    return (term * sel).sum() / sel.sum().clamp_min(1.0)


class GeometricLoss(NamedTuple):
    """Eq. 7 total and its three terms (all scalar tensors)."""

    total: Any
    penetration: Any
    contact: Any
    region: Any


def geometric_loss(pred_verts, pred_joints, gt_verts, obj_points, obj_normals,
                   lam: float = 1.0, beta: float = 1.0, gamma: float = 1.0,
                   phi: float = 0.02, tau: float = 0.01, mask=None) -> GeometricLoss:
    """Eq. 7: ``lam * L_pen + beta * L_C + gamma * L_R`` (see the three term functions)."""
    pen = penetration_loss(pred_verts, obj_points, obj_normals, mask)
    con = contact_approach_loss(pred_joints, obj_points, phi, mask)
    reg = contact_region_loss(gt_verts, pred_verts, obj_points, tau, mask)
    return GeometricLoss(lam * pen + beta * con + gamma * reg, pen, con, reg)
