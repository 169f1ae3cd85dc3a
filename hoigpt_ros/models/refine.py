"""Decode-time contact refinement: move decoded hands out of the object they enter.

A tokenizer reconstruction that is a few millimetres off puts fingers a few millimetres
into the object in contact frames, although the original did not. The geometric training
losses (eq. 4-7) trade that against reconstruction error (NOTES.md); this step leaves the
tokens and the decoder alone and corrects the decoded motion instead, in the spirit of
Text2HOI's refiner but without a network: per frame, each hand whose surface samples lie
inside the object's point cloud (posed by the *decoded* object) is translated along the
depth-weighted mean outward normal of the cloud at those samples, by the deepest
sample's depth. A move that does not make the frame shallower is undone. Where the
inside samples face opposite ways (fingers on both sides of a thin part, or a hand sunk
into the object, samples behind several faces) or the push did not help, ``escape``
tries the object's six axis directions, the way from the cloud's centre through the
inside samples and world up, each by the same amount, and keeps the one that leaves the
frame shallowest, if any is shallower. Only wrist translations change; rotations, the
object and the tokens do not.

The inside test is :func:`hoigpt_ros.core.geometry.inside_by_vote`'s unanimous vote of
the ``k`` nearest cloud samples, on the same canonical cloud the decoder was given (the
corpus clouds carry no part labels, so articulation is not applied, as in the losses).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np
from scipy.spatial import cKDTree

from ..core import geometry, hand
from ..core.config import section_from_mapping
from ..core.errors import InvalidInput
from ..core.sequence import HAND_SIDES, HOISequence

MIN_AGREEMENT = 0.3  # |mean normal| below this: inside samples face opposite ways
# a point this far outside the cloud's bounding box cannot be voted inside (the nearest
# samples' normals face it); elongated objects fill a small part of their bounding sphere
BOX_MARGIN_M = 0.005


@dataclass
class RefineConfig:
    """Settings of :func:`refine_penetration` (the ``refine:`` section of a tokenizer config).

    ``enabled``: whether :class:`~.runtime.TokenizerRuntime` refines every decode by default.
    """

    enabled: bool = False
    iterations: int = 3
    max_push_m: float = 0.03  # largest move of one hand in one iteration
    vote_k: int = geometry.INSIDE_VOTE_K
    escape: bool = True  # search directions where the mean normal fails (module doc)

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "RefineConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        return section_from_mapping(cls, data, "refine").validate()

    def to_dict(self) -> Dict[str, Any]:
        """Plain dictionary."""
        return asdict(self)

    def validate(self) -> "RefineConfig":
        """Raise InvalidInput naming the field for values out of range."""
        if not isinstance(self.enabled, bool):
            raise InvalidInput(f"must be true or false, got {self.enabled!r}", "refine.enabled")
        if (not isinstance(self.iterations, int) or isinstance(self.iterations, bool)
                or self.iterations < 0):
            raise InvalidInput(f"must be an integer >= 0, got {self.iterations!r}",
                               "refine.iterations")
        if not isinstance(self.escape, bool):
            raise InvalidInput(f"must be true or false, got {self.escape!r}", "refine.escape")
        if not isinstance(self.vote_k, int) or isinstance(self.vote_k, bool) or self.vote_k < 1:
            raise InvalidInput(f"must be a positive integer, got {self.vote_k!r}",
                               "refine.vote_k")
        if (not isinstance(self.max_push_m, (int, float)) or isinstance(self.max_push_m, bool)
                or not np.isfinite(self.max_push_m) or self.max_push_m <= 0):
            raise InvalidInput(f"must be > 0, got {self.max_push_m!r}", "refine.max_push_m")
        return self


class _Cloud:
    """The object's canonical cloud with a k-d tree, for depth queries of world points."""

    def __init__(self, points: np.ndarray, normals: np.ndarray, k: int) -> None:
        self.points, self.normals = points, normals
        self.tree = cKDTree(points)
        self.k = min(k, len(points))
        self.centre = points.mean(0)
        self.radius = float(np.linalg.norm(points - self.centre, axis=1).max())
        self.lo, self.hi = points.min(0) - BOX_MARGIN_M, points.max(0) + BOX_MARGIN_M

    def depth(self, world: np.ndarray, obj: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Depth (T, P) of world points (T, P, 3) behind the cloud (0 outside).

        Also returns the outward normals (T, P, 3, canonical frame) of their nearest samples.
        """
        local = geometry.to_object_frame(world, obj)
        t, p, _ = local.shape
        flat = local.reshape(-1, 3)
        depth = np.zeros(t * p)
        normals = np.zeros((t * p, 3))
        # outside the cloud's bounding sphere and box nothing is inside; of the rest, only
        # points behind their nearest sample's plane can be: the vote of the k nearest
        # (unanimous, as geometry.inside_by_vote) runs on those alone
        cand = np.flatnonzero(np.all((flat > self.lo) & (flat < self.hi), axis=1))
        offset = flat[cand] - self.centre
        cand = cand[np.einsum("ij,ij->i", offset, offset) < self.radius ** 2]
        behind = np.zeros(0)
        if len(cand):
            _, sign, near = geometry.point_cloud_distance(flat[cand], self.points,
                                                          self.normals, workers=1)
            behind = ((self.points[near] - flat[cand]) * self.normals[near]).sum(-1)
            normals[cand] = self.normals[near]
            keep = sign < 0
            cand, behind = cand[keep], behind[keep]
        if len(cand) and self.k > 1:
            _, idx = self.tree.query(flat[cand], k=self.k)
            votes = ((self.points[idx] - flat[cand, None]) * self.normals[idx]).sum(-1)
            keep = np.all(votes > 0, axis=-1)
            cand, behind = cand[keep], behind[keep]
        depth[cand] = behind
        return depth.reshape(t, p), normals.reshape(t, p, 3)


def _checked_cloud(values: Optional[np.ndarray], name: str) -> np.ndarray:
    if values is None:
        raise InvalidInput("the sequence has none", name)
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
        raise InvalidInput(f"must have shape (N, 3) with N > 0, got {arr.shape}", name)
    if not np.all(np.isfinite(arr)):
        raise InvalidInput("contains non-finite values", name)
    return arr


def _surface(feats: np.ndarray, side: str, scale: float) -> np.ndarray:
    return hand.hand_surface(hand.hand_fk_from_feature(feats, side, scale), side)[0]


@lru_cache(maxsize=None)
def hand_reach(side: str = "right") -> float:
    """Largest wrist-to-surface-sample distance (m, unit scale) of the flat rest hand.

    The fingers are longest straight; callers add a margin for joint-limit overextension.
    """
    rest = np.zeros((1, 99))
    rest[:, 3:] = np.tile([1.0, 0.0, 0.0, 0.0, 1.0, 0.0], 16)
    return float(np.linalg.norm(_surface(rest, side, 1.0)[0], axis=-1).max())


REACH_MARGIN = 1.2
_REACH = {side: REACH_MARGIN * hand_reach(side) for side in HAND_SIDES}


def _initial_depth(cloud: "_Cloud", feats: np.ndarray, side: str, scale: float,
                   obj: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """:meth:`_Cloud.depth` of every frame, with FK only where the hand can reach the cloud."""
    t = len(feats)
    count = hand.surface_layout()[0].shape[0]
    depth, normals = np.zeros((t, count)), np.zeros((t, count, 3))
    wrist = geometry.to_object_frame(feats[:, None, :3], obj)[:, 0]
    near = np.linalg.norm(wrist - cloud.centre, axis=-1) < cloud.radius + scale * _REACH[side]
    rows = np.flatnonzero(near)
    if len(rows):
        depth[rows], normals[rows] = cloud.depth(_surface(feats[rows], side, scale), obj[rows])
    return depth, normals


def _push(depth: np.ndarray, normals: np.ndarray, obj: np.ndarray, cap: float) -> np.ndarray:
    """World translations (T, 3) that move each frame's hand out along its mean normal."""
    weight = depth[..., None]
    mean = (weight * normals).sum(1) / np.maximum(weight.sum(1), 1e-12)
    length = np.linalg.norm(mean, axis=-1, keepdims=True)
    ok = (depth.max(1, keepdims=True) > 0) & (length > MIN_AGREEMENT)
    direction = np.where(ok, mean / np.maximum(length, 1e-12), 0.0)
    amount = np.minimum(depth.max(1, keepdims=True), cap)
    rotation, _, _ = geometry.object_transform(obj)
    return np.einsum("tij,tj->ti", rotation, direction * amount)


_AXES = np.concatenate([np.eye(3), -np.eye(3)])


def _escape(cloud: "_Cloud", surface: np.ndarray, depth: np.ndarray, obj: np.ndarray,
            cap: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best of the escape directions (module doc) for frames ``surface`` (R, P, 3, world).

    Returns the world steps (R, 3; zero where no direction makes the frame shallower)
    and the depths and normals after them (the input's where the step is zero).
    """
    rotation, _, _ = geometry.object_transform(obj)
    local = geometry.to_object_frame(surface, obj)
    inside = depth > 0
    centroid = (local * inside[..., None]).sum(1) / np.maximum(inside.sum(1), 1)[:, None]
    radial = centroid - cloud.centre
    radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-12)
    up = np.einsum("tji,j->ti", rotation, np.array([0.0, 0.0, 1.0]))  # world up, local
    amount = np.minimum(depth.max(1), cap)[:, None]
    best_depth, best_normals = depth.copy(), np.zeros(depth.shape + (3,))
    best_step, best_max = np.zeros((len(surface), 3)), depth.max(1)
    candidates = [np.broadcast_to(a, radial.shape) for a in _AXES] + [radial, up]
    for direction in candidates:
        step = np.einsum("tij,tj->ti", rotation, direction * amount)
        new_depth, new_normals = cloud.depth(surface + step[:, None], obj)
        better = new_depth.max(1) < best_max - 1e-6
        best_step[better], best_max[better] = step[better], new_depth[better].max(1)
        best_depth[better], best_normals[better] = new_depth[better], new_normals[better]
    return best_step, best_depth, best_normals


def refine_penetration(sequence: HOISequence, config: RefineConfig = RefineConfig()
                       ) -> Tuple[HOISequence, Dict[str, float]]:
    """Return a copy of ``sequence`` with its hands moved out of the object, and a report.

    Needs the sequence's canonical ``object_points``/``object_normals``. The report has
    ``frames_moved`` (hand-frames changed), ``mean_push_mm`` (over them) and
    ``max_push_mm``, and the per-frame maximum depth before and after
    (``depth_before_mm``, ``depth_after_mm``, means over frames, as the cloud sees it).
    """
    config.validate()
    points = _checked_cloud(sequence.object_points, "object_points")
    normals = _checked_cloud(sequence.object_normals, "object_normals")
    if len(normals) != len(points):
        raise InvalidInput(f"needs one normal per object point ({len(points)}), got "
                           f"{len(normals)}", "object_normals")
    cloud = _Cloud(points, normals, config.vote_k)
    out = sequence.copy()
    obj = np.asarray(out.object, np.float64)
    moved, pushes, before, after = 0, [], [], []
    for s, side in enumerate(HAND_SIDES):
        feats = np.array(out.hand(side), np.float64)
        scale = float(out.hand_scale[s])
        depth, normals = _initial_depth(cloud, feats, side, scale, obj)
        before.append(depth.max(1))
        total = np.zeros((len(feats), 3))
        for _ in range(config.iterations):
            rows = np.flatnonzero(depth.max(1) > 0)  # frames still inside
            if not len(rows):
                break
            step = _push(depth[rows], normals[rows], obj[rows], config.max_push_m)
            surface = _surface(feats[rows], side, scale)
            new_depth, new_normals = cloud.depth(surface + step[:, None], obj[rows])
            better = np.any(step != 0, axis=1) & (new_depth.max(1) < depth[rows].max(1))
            if config.escape and not better.all():
                stuck = np.flatnonzero(~better)
                step[stuck], new_depth[stuck], new_normals[stuck] = _escape(
                    cloud, surface[stuck], depth[rows[stuck]], obj[rows[stuck]],
                    config.max_push_m)
                better[stuck] = np.any(step[stuck] != 0, axis=1)
            if not better.any():
                break
            done = rows[better]
            feats[done, :3] += step[better]
            total[done] += step[better]
            depth[done], normals[done] = new_depth[better], new_normals[better]
        after.append(depth.max(1))
        norms = np.linalg.norm(total, axis=-1)
        moved += int(np.count_nonzero(norms))
        pushes.append(norms[norms > 0])
        getattr(out, side)[:] = feats.astype(getattr(out, side).dtype)
    pushed = np.concatenate(pushes)
    report = dict(frames_moved=float(moved),
                  mean_push_mm=1000.0 * float(pushed.mean()) if len(pushed) else 0.0,
                  max_push_mm=1000.0 * float(pushed.max()) if len(pushed) else 0.0,
                  depth_before_mm=1000.0 * float(np.max(before, axis=0).mean()),
                  depth_after_mm=1000.0 * float(np.max(after, axis=0).mean()))
    return out, report
