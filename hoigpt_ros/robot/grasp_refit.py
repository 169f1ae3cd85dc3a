"""Re-fit a sequence's human grasps to another object's surface, before retargeting.

A sequence made for one object (a procedural mug, say) replayed against another (a
user's mesh) keeps its hands where the first object was: a thinner object leaves the
fingers closing on air, a bigger one swallows them. :func:`refit_to_object` moves each
held grasp onto the new surface with the corpus' own closing search
(:func:`hoigpt_ros.data.grasping.synthesize_grasp`: the flat hand slides along its
approach until it clears the surface, then each finger curls until it touches):

1. the contact segments of each hand come from the sequence's contact labels; one
   shorter than :data:`MIN_HOLD_S` is a touch, not a grasp (a fingertip grazing the
   object as the other hand lets go): it holds nothing, so it is left as recorded;
2. per segment, the held grasp is the wrist pose in the object frame at the segment's
   most typical frame (nearest the median relative position); when the recorded hand
   there already holds the new object (the corpus' acceptance rule, up to
   :data:`FIT_PENETRATION_M` deep) the segment is kept as recorded;
3. rays along the palm's approach direction (the wrist's -z), through the palm centre
   and at lateral offsets of up to :data:`LATERAL_M` in :data:`LATERAL_STEP_M` steps,
   that pass through the new object are tried in order of offset; from each ray's
   deepest point the closing search runs, and the first grasp it accepts (penetration
   under 1.5 mm, at least two parts touching, one of them the thumb or the palm) within
   :data:`MAX_SHIFT_M` of the held one is kept, so the hand moves as little as it can
   sideways (along the approach it moves as far as the surface is: a top grasp of a
   taller object rises with its top);
4. the segment's wrist moves by that offset in the object frame (so it follows the
   object), its fingers take the grasp's curls, both blended in and out over
   :data:`RAMP_S` around the segment; the wrist keeps its orientation;
5. the contact labels are recomputed against the new object.

A segment for which no ray gives an accepted grasp raises :class:`ObjectMismatch`
(``VERIFICATION_FAILED``, a message starting "object mismatch"): the plan is refused
rather than replayed with a hand closing on air. A mesh's exact signed distance is
slow (~10^4 queries/s), so the searches read a trilinear grid of it (:data:`GRID_PITCH_M`)
built once per object; the gate afterwards uses the exact shape.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, List, Optional, Tuple

import numpy as np

from ..core import geometry, hand
from ..core import rotations as rot
from ..core.errors import VERIFICATION_FAILED, HOIError
from ..core.sequence import HAND_SIDES, hand_feature, split_hand_feature
from ..data import grasping

LATERAL_M = 0.04
LATERAL_STEP_M = 0.01
RAY_RANGE_M = (-0.06, 0.16)  # along the approach from the palm centre (m)
RAY_STEP_M = 0.004
MAX_TRIES = 24  # closing searches per segment
RAMP_S = 1.0  # the shift blends in over the reach before a grasp and out after it
MIN_HOLD_S = 0.2  # a contact segment shorter than this is a touch: nothing to re-fit
MAX_SHIFT_M = 0.15  # a grasp moved further is a different plan: not accepted
GRID_PITCH_M = 0.003
GRID_MAX_NODES = 120000
EXACT_BAND_M = 0.004  # closer to the surface than this (grid value): the exact distance
CONTACT_THRESHOLD_M = 0.005  # as core.geometry.contact_labels
# A recorded grasp at most this deep in the new object already holds it: the corpus'
# acceptance of a synthesised grasp (1.5 mm). Deeper recorded grasps (5-8 mm) replay
# 20-40 mm deep on a robot hand, so they are re-fitted.
FIT_PENETRATION_M = grasping.MAX_GRASP_PENETRATION_M
UPRIGHT_COS = 0.999  # the object stands upright: the table is a plane in its frame


class ObjectMismatch(HOIError):
    """A grasp made for another object finds no contact on this one: the plan is refused."""

    def __init__(self, message: str) -> None:
        super().__init__(f"object mismatch: {message}", "object", VERIFICATION_FAILED)


@dataclass(frozen=True)
class SegmentFit:
    """One contact segment: frames [start, stop), the wrist shift, the curls (empty: kept)."""

    side: str
    start: int
    stop: int
    shift_m: float
    curl: Tuple[float, ...]
    touch: bool = False  # shorter than MIN_HOLD_S: left as recorded


@dataclass
class RefitReport:
    """What :func:`refit_to_object` did: each segment's fit, or that nothing was needed."""

    object_id: str
    segments: List[SegmentFit] = field(default_factory=list)
    contact_before: Tuple[float, float] = (0.0, 0.0)
    contact_after: Tuple[float, float] = (0.0, 0.0)

    def summary(self) -> str:
        """One line per segment and the contact shares before and after."""
        if not self.segments:
            return f"grasp refit onto {self.object_id}: no contact segment to re-fit"
        lines = [f"grasp refit onto {self.object_id}: {len(self.segments)} segment(s)"]
        for s in self.segments:
            head = f"  {s.side} frames {s.start}-{s.stop - 1}: "
            if s.touch:
                lines.append(head + "a touch, not a grasp: left as recorded")
                continue
            lines.append(head + ("the recorded grasp already holds it" if not s.curl else
                                 f"wrist moved {s.shift_m * 1e3:.1f} mm, curls "
                                 + " ".join(f"{c:.2f}" for c in s.curl)))
        lines.append("  contact share left/right %.2f/%.2f -> %.2f/%.2f"
                     % (self.contact_before + self.contact_after))
        return "\n".join(lines)


# ----------------------------------------------------------------- the grid SDF
class GridSDF:
    """An object's signed distance read from a grid, exact near the surface.

    Trilinear samples on a grid over the object's box + margin stand in where the
    distance is large; within :data:`EXACT_BAND_M` of the surface (a thin wall is
    thinner than the grid) the object's exact distance is taken. Quacks like the part of
    ``ObjectModel`` the closing search reads (``signed_distance(points)[0]``,
    ``bounding_box()``); outside the grid the value is at least the distance to it.
    """

    def __init__(self, obj: Any, margin: float = 0.012) -> None:
        self.obj = obj
        lo, hi = (np.asarray(v, dtype=np.float64) for v in obj.bounding_box(0.0))
        self.box = (lo, hi)
        self.lo, hi = lo - margin, hi + margin
        pitch = max(GRID_PITCH_M, float(np.cbrt(np.prod(hi - self.lo) / GRID_MAX_NODES)))
        self.shape = np.ceil((hi - self.lo) / pitch).astype(int) + 1
        self.pitch = pitch
        axes = [self.lo[i] + pitch * np.arange(self.shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        self.values = np.asarray(obj.signed_distance(nodes)[0]).reshape(tuple(self.shape))

    def bounding_box(self, articulation: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """Return the object's own box (not the grid's)."""
        return self.box[0].copy(), self.box[1].copy()

    def signed_distance(self, points: Any, articulation: Any = 0.0):
        """Signed distance (...) as the first of a 1-tuple (see the class docstring)."""
        from scipy.ndimage import map_coordinates

        p = np.asarray(points, dtype=np.float64)
        flat = p.reshape(-1, 3)
        idx = (flat - self.lo) / self.pitch
        inside = np.clip(idx, 0, self.shape - 1)
        value = map_coordinates(self.values, inside.T, order=1, mode="nearest")
        value = np.maximum(value, np.linalg.norm((idx - inside) * self.pitch, axis=1))
        near = np.flatnonzero(value < EXACT_BAND_M)
        if near.size:
            value[near] = self.obj.signed_distance(flat[near])[0]
        return (value.reshape(p.shape[:-1]),)


@functools.lru_cache(maxsize=4)
def _fast_sdf(obj: Any) -> Any:
    """Return the object when its distance is analytic, else its grid (mesh objects)."""
    return GridSDF(obj) if getattr(obj, "category", "") == "mesh" else obj


# ------------------------------------------------------------------- geometry
def _segments(flags: np.ndarray) -> List[Tuple[int, int]]:
    """[start, stop) of each run of True."""
    edges = np.diff(np.r_[0, flags.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _object_poses(seq: Any) -> Tuple[np.ndarray, np.ndarray]:
    r, t, _ = geometry.object_transform(np.asarray(seq.object, dtype=np.float64))
    return r, t


def _rays(rotation: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Ray origins (K, 3) at lateral offsets in the palm plane, nearest first."""
    steps = np.arange(-LATERAL_M, LATERAL_M + 1e-9, LATERAL_STEP_M)
    du, dv = np.meshgrid(steps, steps, indexing="ij")
    offsets = np.stack([du.ravel(), dv.ravel()], -1)
    offsets = offsets[np.argsort(np.linalg.norm(offsets, axis=1), kind="stable")]
    return centre + offsets[:, :1] * rotation[:, 0] + offsets[:, 1:] * rotation[:, 1]


def _fit_grasp(sdf: grasping.CulledSDF, side: str, rotation: np.ndarray, wrist: np.ndarray,
               table_z: Optional[float]) -> Optional[grasping.Grasp]:
    """Return the accepted grasp nearest the held one, the wrist orientation kept."""
    approach = -rotation[:, 2]
    palm = wrist + rotation @ grasping.palm_center(side)
    s = np.arange(RAY_RANGE_M[0], RAY_RANGE_M[1] + 1e-9, RAY_STEP_M)
    origins = _rays(rotation, palm)
    points = origins[:, None] + s[None, :, None] * approach
    sd = sdf(points)
    hit = np.flatnonzero(sd.min(axis=1) < -0.001)
    for k in hit[:MAX_TRIES]:
        centre = points[k, int(np.argmin(sd[k]))]
        candidate = dict(center=centre, approach=approach, name="refit", part="base")
        got = grasping.synthesize_grasp(sdf.obj, sdf, candidate, side, rotation, 0.0,
                                        table_z)
        if got is not None and np.linalg.norm(got.position - wrist) <= MAX_SHIFT_M:
            return got
    return None


def _recorded_fits(sdf: grasping.CulledSDF, seq: Any, side: str, ref: int) -> bool:
    """Whether the recorded hand at frame ``ref`` already holds the new object.

    The corpus' acceptance rule on the recorded pose (fingers as recorded): at most
    :data:`FIT_PENETRATION_M` deep, two parts touching, one of them the thumb or palm.
    """
    feats = np.asarray(seq.hand(side)[ref:ref + 1], dtype=np.float64)
    fk = hand.hand_fk_from_feature(feats, side)
    world = np.asarray(hand.hand_surface(fk, side)[0])
    local = geometry.to_object_frame(world, np.asarray(seq.object[ref:ref + 1],
                                                       dtype=np.float64))[0]
    sd = sdf(local)
    touching = grasping.finger_min(sd) < grasping.CONTACT_DISTANCE_M
    return bool(-sd.min() <= FIT_PENETRATION_M and touching.sum() >= 2
                and (touching[0] or touching[5]))


def _table_z(r_o: np.ndarray, p_o: np.ndarray) -> Optional[float]:
    return -float(p_o[2]) if r_o[2, 2] > UPRIGHT_COS else None


def _ramp(count: int, start: int, stop: int, ramp: int) -> np.ndarray:
    """Weight (count,): 1 on [start, stop), linear to 0 over ``ramp`` frames each side."""
    t = np.arange(count)
    before = (t - (start - ramp)) / max(ramp, 1)
    after = ((stop - 1 + ramp) - t) / max(ramp, 1)
    return np.clip(np.minimum(before, after), 0.0, 1.0)


def _blend_rotations(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per-frame, per-joint rotations a share ``w`` (T,) of the way from r0 to r1."""
    delta = rot.matrix_to_axis_angle(np.swapaxes(r0, -1, -2) @ r1)
    return r0 @ rot.axis_angle_to_matrix(delta * w[:, None, None])


# ------------------------------------------------------------------ the refit
def _refit_side(seq: Any, side: str, sdf: grasping.CulledSDF, name: str,
                fits: List[SegmentFit]) -> Optional[np.ndarray]:
    """Return one hand's new (T, 99) features, None when it never touches the object."""
    col = HAND_SIDES.index(side)
    segments = _segments(np.asarray(seq.contact[:, col]))
    if not segments:
        return None
    r_o, p_o = _object_poses(seq)
    trans, rotmats = split_hand_feature(np.asarray(seq.hand(side), dtype=np.float64))
    rel_r = np.swapaxes(r_o, 1, 2) @ rotmats[:, 0]
    rel_p = np.einsum("tji,tj->ti", r_o, trans - p_o)
    n, ramp = seq.num_frames, int(round(RAMP_S * seq.fps))
    weight, shift = np.zeros(n), np.zeros((n, 3))
    kept = np.zeros(n, dtype=bool)
    fingers = rotmats[:, 1:].copy()
    for start, stop in segments:
        if stop - start < MIN_HOLD_S * seq.fps:
            fits.append(SegmentFit(side, int(start), int(stop), 0.0, (), touch=True))
            continue
        ref = start + int(np.argmin(np.linalg.norm(
            rel_p[start:stop] - np.median(rel_p[start:stop], axis=0), axis=1)))
        if _recorded_fits(sdf, seq, side, ref):  # nothing to re-fit: keep the recording
            fits.append(SegmentFit(side, int(start), int(stop), 0.0, ()))
            kept[start:stop] = True
            continue
        got = _fit_grasp(sdf, side, rel_r[ref], rel_p[ref], _table_z(r_o[ref], p_o[ref]))
        if got is None:
            raise ObjectMismatch(
                f"the {side} hand's grasp at frames {start}-{stop - 1} "
                f"({start / seq.fps:.1f}-{(stop - 1) / seq.fps:.1f} s) makes no contact on "
                f"{name}: no palm position within {LATERAL_M * 100:.0f} cm of the "
                "held one closes onto its surface")
        w = _ramp(n, start, stop, ramp)
        mine = w > weight  # the nearer segment wins where two ramps overlap
        weight[mine], shift[mine] = w[mine], got.position - rel_p[ref]
        target = hand.grasp_rotmats(got.curl, side=side)
        fingers[mine] = _blend_rotations(rotmats[mine, 1:], np.broadcast_to(
            target, (int(mine.sum()),) + target.shape), w[mine])
        fits.append(SegmentFit(side, int(start), int(stop),
                               float(np.linalg.norm(got.position - rel_p[ref])),
                               tuple(float(c) for c in got.curl)))
    weight[kept] = 0.0  # a neighbour's ramp does not move a grasp that already holds
    fingers[kept] = rotmats[kept, 1:]
    new_trans = trans + np.einsum("tij,tj->ti", r_o, shift * weight[:, None])
    return hand_feature(new_trans, hand.full_pose(rotmats[:, 0], fingers))


def _contact_labels(seq: Any, sdf_obj: Any) -> np.ndarray:
    """(T, 2) hand-object contact of the sequence's hands against ``sdf_obj``."""
    out = np.zeros((seq.num_frames, 2), dtype=bool)
    feats = np.asarray(seq.object, dtype=np.float64)
    art = feats[:, -1:]
    for col, side in enumerate(HAND_SIDES):
        fk = hand.hand_fk_from_feature(np.asarray(seq.hand(side), dtype=np.float64), side)
        local = geometry.to_object_frame(np.asarray(hand.hand_surface(fk, side)[0]), feats)
        sd = np.asarray(sdf_obj.signed_distance(local, art)[0])
        out[:, col] = sd.min(axis=1) < CONTACT_THRESHOLD_M
    return out


def refit_to_object(seq: Any, obj: Any) -> Tuple[Any, RefitReport]:
    """Return a copy of ``seq`` with its grasps re-fitted onto ``obj``, and the report.

    ``obj`` is a ``core.objects`` model (the user's mesh); the copy's
    ``meta['object_spec']`` and ``object_id`` name it. Raises :class:`ObjectMismatch`
    when a held grasp cannot make contact on ``obj``.
    """
    fast = _fast_sdf(obj)
    sdf = grasping.CulledSDF(fast)
    out = seq.copy()
    report = RefitReport(obj.id, contact_before=tuple(float(v) for v in seq.contact.mean(0)))
    for side in HAND_SIDES:
        feats = _refit_side(seq, side, sdf, obj.id, report.segments)
        if feats is not None:
            setattr(out, side, feats.astype(np.float32))
    out.contact = _contact_labels(out, fast)
    report.contact_after = tuple(float(v) for v in out.contact.mean(0))
    return with_object(out, obj), report


def with_object(seq: Any, obj: Any) -> Any:
    """Return a copy of ``seq`` whose object is ``obj`` (spec, id, surface samples).

    The hands are left as they are: use :func:`refit_to_object` for a sequence made for
    another object.
    """
    out = seq.copy()
    out.object_id = obj.id
    out.meta["object_spec"] = obj.spec()
    if out.object_points is not None:
        points, normals = obj.sample_surface(len(out.object_points), seed=0)[:2]
        out.object_points, out.object_normals = points, normals
    return out


__all__ = ["GridSDF", "ObjectMismatch", "RefitReport", "SegmentFit", "refit_to_object",
           "with_object"]
