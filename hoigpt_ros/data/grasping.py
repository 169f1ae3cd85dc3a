"""Grasp synthesis against an object's signed distance, for the procedural corpus.

A grasp candidate of :mod:`hoigpt_ros.core.objects` (centre, approach, closing axis) gives
the palm orientation (palm normal along the approach, fingers along one of four axes
perpendicular to it). The hand then slides along the approach until the flat hand just
clears the surface, and each finger curls until it touches (a direct closing search:
a coarse curl grid, then bisection). The result is kept only if the hand penetrates the
object by less than :data:`MAX_GRASP_PENETRATION_M`, stays above the table, and touches
with at least two parts (palm or digits), one of them the thumb or the palm.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, List, Optional, Tuple

import numpy as np

from ..core import hand

MAX_GRASP_PENETRATION_M = 0.0015
CONTACT_DISTANCE_M = 0.004
_CLEARANCE_M = 0.0008
_STANDOFF_GRID = np.arange(-0.04, 0.16, 0.003)
_CURL_GRID = np.linspace(0.0, 1.0, 26)
_BISECTIONS = 5
_FREE_FINGER_CURL = 0.55  # a finger that finds no surface stays loosely curled
_MARGIN_M = 0.006  # AABB margin for culling (>= every distance threshold used)


@dataclass(frozen=True)
class Grasp:
    """A hand pose held fixed in the frame of the object part it grasps.

    ``rotation``/``position`` are the wrist pose in the *part* frame (for the moving
    part: its frame at articulation 0), ``curl`` (5,) the finger curls, ``approach`` the
    approach direction in the part frame.
    """

    side: str
    part: str
    name: str
    rotation: np.ndarray
    position: np.ndarray
    curl: np.ndarray
    approach: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def orientation_options(approach: np.ndarray, closing: np.ndarray) -> List[np.ndarray]:
    """Return four wrist rotations (object frame) with the palm facing ``approach``.

    The fingers point along the closing axis or across it, either way round.
    """
    z = -_unit(approach)
    k = closing - (closing @ z) * z
    if np.linalg.norm(k) < 1e-6:  # closing axis parallel to the approach
        k = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    k = _unit(k)
    across = _unit(np.cross(z, k))
    return [np.stack([x, np.cross(z, x), z], axis=1) for x in (k, -k, across, -across)]


@functools.lru_cache(maxsize=4)
def _layout_groups() -> Tuple[np.ndarray, ...]:
    joint = hand.surface_layout()[2]
    groups = [joint == 0] + [np.isin(joint, hand.FINGER_JOINTS[f]) for f in range(5)]
    return tuple(groups)  # palm, index, middle, pinky, ring, thumb


def hand_frame_points(side: str, curl: np.ndarray) -> np.ndarray:
    """Hand surface samples (N, P, 3) in the wrist frame for curls (N, 5)."""
    curl = np.atleast_2d(np.asarray(curl, dtype=np.float64))
    n = curl.shape[0]
    rotmats = hand.full_pose(np.broadcast_to(np.eye(3), (n, 3, 3)),
                             hand.grasp_rotmats(curl, side=side))
    fk = hand.hand_fk(np.zeros((n, 3)), rotmats, side)
    return np.asarray(hand.hand_surface(fk)[0])


@functools.lru_cache(maxsize=4)
def _curl_grid_points(side: str) -> np.ndarray:
    curls = np.repeat(_CURL_GRID[:, None], 5, axis=1)
    return hand_frame_points(side, curls)


@functools.lru_cache(maxsize=4)
def palm_center(side: str) -> np.ndarray:
    """Return the palm centre of a ``side`` hand at rest in its wrist frame (m).

    The palm points' mean in x and y, their lowest z.
    """
    pts = hand_frame_points(side, np.zeros(5))[0][_layout_groups()[0]]
    return np.array([pts[:, 0].mean(), pts[:, 1].mean(), pts[:, 2].min()])


class CulledSDF:
    """Signed distance with an AABB cull: points beyond the box + margin are 'far'."""

    def __init__(self, obj: Any, articulations: Tuple[float, ...] = (0.0,)) -> None:
        self.obj = obj
        los, his = zip(*(obj.bounding_box(float(a)) for a in articulations))
        self.lo = np.min(los, axis=0) - _MARGIN_M
        self.hi = np.max(his, axis=0) + _MARGIN_M

    def __call__(self, points: np.ndarray, articulation: float = 0.0) -> np.ndarray:
        """Signed distance (...) of object-frame points; ``_MARGIN_M`` stands in for far."""
        flat = points.reshape(-1, 3)
        out = np.full(len(flat), _MARGIN_M)
        near = np.all((flat >= self.lo) & (flat <= self.hi), axis=1)
        if near.any():
            out[near] = self.obj.signed_distance(flat[near], articulation)[0]
        return out.reshape(points.shape[:-1])

    def with_table(self, points: np.ndarray, articulation: float,
                   table_z: Optional[float]) -> np.ndarray:
        """Distance to the union of the object and the table half-space below ``table_z``."""
        sd = self(points, articulation)
        return sd if table_z is None else np.minimum(sd, points[..., 2] - table_z)


def _standoff(sdf: CulledSDF, rotation: np.ndarray, center: np.ndarray, approach: np.ndarray,
              flat_points: np.ndarray, palm: np.ndarray, art: float,
              table_z: Optional[float]) -> Optional[np.ndarray]:
    """Wrist position where the flat hand, moved along the approach, just clears."""
    local = flat_points @ rotation.T  # (P, 3) relative to the wrist
    wrists = center[None] - approach[None] * _STANDOFF_GRID[:, None] - rotation @ palm
    sd = sdf.with_table(wrists[:, None, :] + local[None], art, table_z).min(axis=1)
    blocked = np.flatnonzero(sd < _CLEARANCE_M)
    first = 0 if blocked.size == 0 else int(blocked[-1]) + 1
    if first >= len(_STANDOFF_GRID):
        return None
    return wrists[first]


def finger_min(sd: np.ndarray) -> np.ndarray:
    """Per-group minima (..., 6) [palm, index, middle, pinky, ring, thumb] of (..., P)."""
    return np.stack([sd[..., g].min(axis=-1) for g in _layout_groups()], axis=-1)


def _close_fingers(sdf: CulledSDF, side: str, rotation: np.ndarray, wrist: np.ndarray,
                   art: float, table_z: Optional[float]) -> np.ndarray:
    """Per-finger curl where each finger first touches the surface (5,)."""
    grid = _curl_grid_points(side) @ rotation.T + wrist  # (G, P, 3)
    mins = finger_min(sdf.with_table(grid, art, table_z))[:, 1:]  # (G, 5)
    hits = mins < -_CLEARANCE_M
    lo = np.full(5, _FREE_FINGER_CURL)
    hi = np.full(5, _FREE_FINGER_CURL)
    touching = hits.any(axis=0)
    first = np.argmax(hits, axis=0)
    lo[touching] = _CURL_GRID[np.maximum(first[touching] - 1, 0)]
    hi[touching] = _CURL_GRID[first[touching]]
    for _ in range(_BISECTIONS):
        mid = np.where(touching, 0.5 * (lo + hi), lo)
        pts = hand_frame_points(side, mid)[0] @ rotation.T + wrist
        deep = finger_min(sdf.with_table(pts, art, table_z))[1:] < -_CLEARANCE_M * 0.5
        hi = np.where(touching & deep, mid, hi)
        lo = np.where(touching & ~deep, mid, lo)
    return np.where(touching & (first == 0), 0.0, lo)


def _accept(sdf: CulledSDF, side: str, rotation: np.ndarray, wrist: np.ndarray,
            curl: np.ndarray, art: float, table_z: Optional[float]) -> bool:
    pts = hand_frame_points(side, curl)[0] @ rotation.T + wrist
    sd = sdf(pts, art)
    if -sd.min() > MAX_GRASP_PENETRATION_M:
        return False
    if table_z is not None and pts[:, 2].min() < table_z - 0.001:
        return False
    touching = finger_min(sd) < CONTACT_DISTANCE_M
    return bool(touching.sum() >= 2 and (touching[0] or touching[5]))


def _to_part_frame(obj: Any, part: str, art: float, rotation: np.ndarray,
                   position: np.ndarray, approach: np.ndarray):
    if part != "moving" or obj.hinge is None:
        return rotation, position, approach
    axis = np.asarray(obj.hinge["axis"], dtype=np.float64)
    origin = np.asarray(obj.hinge["origin"], dtype=np.float64)
    back = hinge_rotation(axis, -art)
    return back @ rotation, back @ (position - origin) + origin, back @ approach


def hinge_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about unit ``axis`` (Rodrigues)."""
    a = _unit(np.asarray(axis, dtype=np.float64))
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def synthesize_grasp(obj: Any, sdf: CulledSDF, candidate: dict, side: str,
                     rotation: np.ndarray, articulation: float = 0.0,
                     table_z: Optional[float] = 0.0) -> Optional[Grasp]:
    """Fit the hand to ``candidate`` with wrist ``rotation`` (object frame); None if bad.

    ``table_z`` is the table height in the object frame (the object stands upright on
    it), or None to skip the table check.
    """
    center = np.asarray(candidate["center"], dtype=np.float64)
    approach = _unit(np.asarray(candidate["approach"], dtype=np.float64))
    flat = hand_frame_points(side, np.zeros(5))[0]
    wrist = _standoff(sdf, rotation, center, approach, flat, palm_center(side),
                      articulation, table_z)
    if wrist is None:
        return None
    curl = _close_fingers(sdf, side, rotation, wrist, articulation, table_z)
    if not _accept(sdf, side, rotation, wrist, curl, articulation, table_z):
        return None
    part = candidate.get("part", "base")
    r, p, a = _to_part_frame(obj, part, articulation, rotation, wrist, approach)
    return Grasp(side, part, str(candidate.get("name", "")), r, p, curl, a)


def mirror_candidate(candidate: dict) -> dict:
    """Reflect the candidate through the vertical plane across its approach.

    For objects symmetric about that plane this is the grasp on the opposite side (the
    second hand of a two-handed grasp).
    """
    a = np.asarray(candidate["approach"], dtype=np.float64)
    n = np.array([a[0], a[1], 0.0])
    if np.linalg.norm(n) < 1e-6:  # a top grasp: reflect across the closing axis instead
        k = np.asarray(candidate["closing_axis"], dtype=np.float64)
        n = np.array([k[0], k[1], 0.0])
    n = _unit(n)
    out = dict(candidate)
    for key in ("center", "approach", "closing_axis"):
        v = np.asarray(candidate[key], dtype=np.float64)
        out[key] = v - 2.0 * (v @ n) * n
    out["name"] = f"{candidate.get('name', '')}_mirrored"
    return out


def grasp_pose(grasp: Grasp, obj: Any, articulation: float) -> Tuple[np.ndarray, np.ndarray]:
    """Wrist (rotation, position) of ``grasp`` in the object frame at ``articulation``."""
    if grasp.part != "moving" or obj.hinge is None:
        return grasp.rotation, grasp.position
    origin = np.asarray(obj.hinge["origin"], dtype=np.float64)
    h = hinge_rotation(np.asarray(obj.hinge["axis"], dtype=np.float64), articulation)
    return h @ grasp.rotation, h @ (grasp.position - origin) + origin
