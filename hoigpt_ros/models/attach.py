"""Decode-time contact attachment: a hand holds the object wherever the object moves.

A decoded (generated or reconstructed) sequence is a few millimetres to centimetres off
the motion it stands for, so in the frames where the object is carried, tilted or
opened the hand that does it often hovers next to it: no hand touches a moving object,
which no physics allows (the gate's ``unsupported_object``) and which the robot path
cannot follow (its world fit attracts robot fingertips only to human contacts). A
decoded sequence also has no contact labels of its own (the tokenizer does not decode
them), so the robot path would read "no contact" everywhere.

:func:`attach_hands` fixes both on the exact object model, without a network and
without touching the tokens: in every frame where the object needs support (it stands
higher than its lowest pose or moves or turns faster than the thresholds), the hands
within ``attach_radius_m`` of its surface (else the nearest one, within
``max_reach_m``) are translated towards the surface so that their nearest surface
sample touches it (``squeeze_m`` inside). The per-frame moves are eased in and out over
``ramp_frames`` and smoothed over time, so a grasp is approached and left, not jumped
to; only wrist translations change. :func:`label_contacts` then labels contact as the
corpus does (some hand surface sample within ``contact_distance_m`` of the surface).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..core import geometry, hand
from ..core import rotations as rot
from ..core.config import section_from_mapping
from ..core.errors import InvalidInput
from ..core.sequence import (ARTICULATION, HAND_SIDES, HOISequence, labelled_contact,
                             longest_run, split_object_feature)
from .refine import REACH_MARGIN, hand_reach


PASSES = 3
# the nearest-sample search for moves reads every GAP_STRIDE-th surface sample (~200 of
# 1241; the passes and the squeeze cover the spacing); contact labels read them all
GAP_STRIDE = 6


@dataclass
class AttachConfig:
    """Settings of :func:`attach_hands` (the ``attach:`` section of a tokenizer config).

    Distances in m, speeds in m/s and rad/s. ``enabled``: whether decoding on an exact
    object model attaches by default.
    """

    enabled: bool = True
    lift_m: float = 0.004           # object this far above its lowest pose needs a hand
    speed_mps: float = 0.025        # ... or moving faster than this
    angular_speed_rps: float = 0.4  # ... or turning (or its hinge turning) faster
    attach_radius_m: float = 0.03   # hands this close to the surface take part
    # no hand closer than attach_radius_m: the nearest one, if this close; no hand this
    # close: the object is held still
    max_reach_m: float = 0.06
    squeeze_m: float = 0.002        # the touching sample ends this far inside
    ramp_frames: int = 8            # approach / leave eased over this many frames
    smooth_frames: float = 2.0      # Gaussian sigma of the moves over time (frames)
    contact_distance_m: float = 0.005  # the corpus' contact label threshold
    smooth_object_frames: float = 1.5  # Gaussian sigma of the object's pose (frames)

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "AttachConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        return section_from_mapping(cls, data, "attach").validate()

    def to_dict(self) -> Dict[str, Any]:
        """Plain dictionary."""
        return asdict(self)

    def validate(self) -> "AttachConfig":
        """Raise InvalidInput naming the field for values out of range."""
        if not isinstance(self.enabled, bool):
            raise InvalidInput(f"must be true or false, got {self.enabled!r}", "attach.enabled")
        for name, value in asdict(self).items():
            if name == "enabled":
                continue
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not np.isfinite(value) or value < 0):
                raise InvalidInput(f"must be a number >= 0, got {value!r}", f"attach.{name}")
        if not isinstance(self.ramp_frames, int):
            raise InvalidInput(f"must be an integer, got {self.ramp_frames!r}",
                               "attach.ramp_frames")
        if self.max_reach_m < self.attach_radius_m:
            raise InvalidInput("must be >= attach.attach_radius_m", "attach.max_reach_m")
        return self


def _speeds(seq: HOISequence) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame object speed (m/s), turn rate and hinge rate (rad/s), lightly smoothed."""
    trans, mats, art = split_object_feature(np.asarray(seq.object, np.float64))
    n = len(trans)
    if n < 2:
        return np.zeros(n), np.zeros(n), np.zeros(n)
    dt = np.diff(np.asarray(seq.time, np.float64))
    dt = np.where(dt > 0, dt, 1.0 / max(float(seq.fps), 1e-6))
    speed = np.linalg.norm(np.diff(trans, axis=0), axis=1) / dt
    rel = np.einsum("tji,tjk->tik", mats[:-1], mats[1:])
    turn = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1, 1)) / dt
    hinge = np.abs(np.diff(art)) / dt

    def per_frame(values: np.ndarray) -> np.ndarray:
        # a frame moves when the step into it or out of it does
        both = np.maximum(np.concatenate([[0.0], values]), np.concatenate([values, [0.0]]))
        return gaussian_filter1d(both, 1.0, mode="nearest")
    return per_frame(speed), per_frame(turn), per_frame(hinge)


def support_frames(seq: HOISequence, config: AttachConfig = AttachConfig()) -> np.ndarray:
    """(T,) bool: frames where the object is lifted, moved or turned (needs a hand)."""
    height = np.asarray(seq.object, np.float64)[:, 2]
    speed, turn, hinge = _speeds(seq)
    return ((height - height.min() > config.lift_m) | (speed > config.speed_mps)
            | (np.maximum(turn, hinge) > config.angular_speed_rps))


class _HandSurfaces:
    """The hands' surface samples of a sequence whose wrists only translate.

    Forward kinematics runs once per hand and frame, for the frames asked for; after
    that the samples of a frame follow its wrist translation (the only thing attachment
    changes).
    """

    def __init__(self, seq: HOISequence) -> None:
        self.seq = seq
        count, n = len(hand.surface_layout()[0]), seq.num_frames
        self._base = {side: (np.zeros((n, 3)), np.zeros((n, count, 3)), np.zeros(n, bool))
                      for side in HAND_SIDES}

    def points(self, side: str, rows: np.ndarray, stride: int = 1) -> np.ndarray:
        """World surface samples (R, P, 3) of ``side`` at frames ``rows`` (every ``stride``th)."""
        rows = np.asarray(rows, dtype=np.int64)
        wrist, samples, done = self._base[side]
        todo = rows[~done[rows]]
        if len(todo):
            k = HAND_SIDES.index(side)
            feats = np.asarray(self.seq.hand(side), np.float64)[todo]
            fk = hand.hand_fk_from_feature(feats, side, float(self.seq.hand_scale[k]))
            samples[todo] = hand.hand_surface(fk, side)[0]
            wrist[todo], done[todo] = feats[:, :3], True
        shift = np.asarray(self.seq.hand(side), np.float64)[rows, :3] - wrist[rows]
        return samples[rows, ::stride] + shift[:, None, :]


def _nearest_gap(obj: Any, hands: _HandSurfaces, side: str, rows: np.ndarray, reach: float
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """Per row: the hand's smallest signed distance (m) and the world step that closes it.

    Rows where the hand cannot come within ``max_reach_m`` get an infinite gap, no step.
    """
    seq = hands.seq
    gap, step = np.full(len(rows), np.inf), np.zeros((len(rows), 3))
    near = np.flatnonzero(_reachable(seq, obj, side, reach)[rows])
    if not len(near):
        return gap, step
    points = hands.points(side, rows[near], GAP_STRIDE)
    sd, closest = _culled_distance(obj, points, np.asarray(seq.object, np.float64)[rows[near]],
                                   _object_box(seq, obj), reach)
    best = sd.argmin(axis=1)
    pick = np.arange(len(near))
    gap[near] = sd[pick, best]
    towards = np.where(np.isfinite(gap[near])[:, None],
                       closest[pick, best] - points[pick, best], 0.0)
    length = np.linalg.norm(towards, axis=1, keepdims=True)
    direction = np.where(length > 1e-9, towards / np.maximum(length, 1e-9), 0.0)
    # outside: towards the surface by the gap; a sample already inside is left for the
    # penetration refinement (no move)
    step[near] = direction * np.clip(gap[near], 0.0, reach)[:, None]
    return gap, step


def _eased(weights: np.ndarray, ramp: int) -> np.ndarray:
    """Spread a 0/1 per-frame weight into linear ramps of ``ramp`` frames on each side."""
    if ramp <= 0 or not weights.any():
        return weights
    kernel = np.concatenate([np.arange(1, ramp + 1), np.arange(ramp, 0, -1)[1:]]) / ramp
    # the kernel is symmetric; "full" then cropped is "same" for any length of weights
    spread = np.convolve(weights, kernel, mode="full")[ramp - 1:ramp - 1 + len(weights)]
    return np.clip(np.maximum(weights, np.minimum(spread, 1.0)), 0.0, 1.0)


def _moves(hands: _HandSurfaces, obj: Any, needs: np.ndarray, config: AttachConfig,
           sides: Sequence[str] = HAND_SIDES) -> Tuple[Dict[str, np.ndarray], int]:
    """World translation (T, 3) of each hand's wrist, and the frames that needed one.

    Only the hands in ``sides`` are moved (the others keep a zero move).
    """
    seq = hands.seq
    rows = np.flatnonzero(needs)
    n = seq.num_frames
    moves = {side: np.zeros((n, 3)) for side in HAND_SIDES}
    if not len(rows):
        return moves, 0
    gaps, steps = zip(*(_nearest_gap(obj, hands, side, rows, config.max_reach_m)
                        if side in sides else (np.full(len(rows), np.inf),
                                               np.zeros((len(rows), 3)))
                        for side in HAND_SIDES))
    gap = np.stack(gaps, axis=1)                      # (R, 2)
    near = gap < config.attach_radius_m
    nearest = gap.argmin(axis=1)
    lone = ~near.any(axis=1) & (gap[np.arange(len(rows)), nearest] < config.max_reach_m)
    near[np.flatnonzero(lone), nearest[lone]] = True
    squeeze = config.squeeze_m
    for k, side in enumerate(HAND_SIDES):
        chosen = near[:, k] & (gap[:, k] > -squeeze)
        step = steps[k] * (1.0 + squeeze / np.maximum(gap[:, k], 1e-6))[:, None]
        target = np.zeros((n, 3))
        weight = np.zeros(n)
        target[rows[chosen]] = step[chosen]
        weight[rows[near[:, k]]] = 1.0  # frames held: the move is these frames' own
        eased = _eased(weight, int(config.ramp_frames))
        target = _hold_nearest(target, weight) * eased[:, None]
        if config.smooth_frames > 0:
            target = gaussian_filter1d(target, config.smooth_frames, axis=0, mode="nearest")
        moves[side] = target
    return moves, int(near.any(axis=1).sum())


def _hold_nearest(target: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Fill frames outside the held ones with the nearest held frame's move (for ramps)."""
    held = np.flatnonzero(weight > 0)
    if not len(held):
        return target
    idx = np.arange(len(weight))
    pos = np.clip(np.searchsorted(held, idx), 0, len(held) - 1)
    prev = held[np.clip(pos - 1, 0, len(held) - 1)]
    nxt = held[pos]
    pick = np.where(np.abs(idx - prev) <= np.abs(nxt - idx), prev, nxt)
    out = target.copy()
    out[weight <= 0] = target[pick[weight <= 0]]
    return out


def smooth_object(seq: HOISequence, sigma: float) -> None:
    """Smooth the object's pose over time in place (decoded poses jitter by ~1 mm/frame).

    Translation, 6D rotation and angle are filtered with a Gaussian of ``sigma`` frames;
    the rotations are orthonormalised again.
    """
    if sigma <= 0 or seq.num_frames < 3:
        return
    obj = np.asarray(seq.object, np.float64)
    smooth = gaussian_filter1d(obj, sigma, axis=0, mode="nearest")
    smooth[:, 3:ARTICULATION] = rot.orthonormalize_6d(smooth[:, 3:ARTICULATION])
    seq.object[:] = smooth.astype(seq.object.dtype)


def _blend_back(track: np.ndarray, stop: int, frames: int) -> None:
    """Ease the object from the held pose at ``stop`` back into its own track (in place).

    A run held at the pose before it ends where a hand comes near; without easing the
    object would jump there to the pose it drifted to.
    """
    end = min(len(track), stop + 1 + frames)
    if end <= stop + 1:
        return
    weight = (np.arange(stop + 1, end) - stop)[:, None] / float(frames + 1)
    mixed = (1.0 - weight) * track[stop].astype(np.float64) + weight * track[stop + 1:end]
    mixed[:, 3:ARTICULATION] = rot.orthonormalize_6d(mixed[:, 3:ARTICULATION])
    track[stop + 1:end] = mixed.astype(track.dtype)


def hold_unreachable(seq: HOISequence, obj: Any, reach: float, blend: int = 8,
                     hands: Optional[_HandSurfaces] = None,
                     needs: Optional[np.ndarray] = None,
                     sides: Sequence[str] = HAND_SIDES) -> int:
    """Keep the object still (in place) in the frames where no hand is within ``reach``.

    ``needs`` (T,) bool limits this to the frames where the object moves (default all);
    only the hands in ``sides`` count.

    Each run of such frames takes the pose of the frame before it (after it, for a run
    at the start): a decoded object that drifts, slides or spins on its own stands
    still, and one that a hand has let go of stays where it was left; after a run the
    object is eased back into its own track over ``blend`` frames. Returns the number of
    frames whose pose changed.
    """
    hands = hands or _HandSurfaces(seq)
    rows = np.arange(seq.num_frames) if needs is None else np.flatnonzero(needs)
    if not len(rows):
        return 0
    gap = np.min([_nearest_gap(obj, hands, side, rows, reach)[0] for side in sides], axis=0)
    if gap.min() > reach or len(rows) == seq.num_frames and (gap > reach).all():
        return 0  # the object moves and no hand is ever near: a plan to refuse, not fix
    rows = rows[gap > reach]
    if not len(rows):
        return 0
    before = seq.object.copy()
    breaks = np.flatnonzero(np.diff(rows) > 1)
    for start, stop in zip(np.r_[rows[0], rows[breaks + 1]], np.r_[rows[breaks], rows[-1]]):
        source = start - 1 if start > 0 else stop + 1
        seq.object[start:stop + 1] = seq.object[source]
        if source < start:
            _blend_back(seq.object, stop, blend)
    return int(np.any(seq.object != before, axis=1).sum())


def _object_box(seq: HOISequence, obj: Any) -> Tuple[np.ndarray, np.ndarray]:
    """Return the object's canonical bounding box over the sequence's articulation range."""
    art = np.asarray(seq.object, np.float64)[:, ARTICULATION]
    boxes = [obj.bounding_box(float(a)) for a in (art.min(), art.max())]
    return np.minimum(boxes[0][0], boxes[1][0]), np.maximum(boxes[0][1], boxes[1][1])


def _culled_distance(obj: Any, points: np.ndarray, feats: np.ndarray,
                     box: Tuple[np.ndarray, np.ndarray], margin: float
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """Signed distance (R, P) and world closest points of world points (R, P, 3).

    Only points within ``margin`` of the object's box are queried (the exact SDF is the
    cost); the others get +inf.
    """
    local = geometry.to_object_frame(points, feats)
    keep = np.all((local > box[0] - margin) & (local < box[1] + margin), axis=-1)
    sd = np.full(keep.shape, np.inf)
    closest = np.zeros(points.shape)
    rows, cols = np.nonzero(keep)
    if len(rows):
        art = feats[rows, ARTICULATION]
        dist, near, _ = obj.signed_distance(local[rows, cols], art)
        rotation, shift, _ = geometry.object_transform(feats[rows])
        sd[rows, cols] = dist
        closest[rows, cols] = np.einsum("nij,nj->ni", rotation, near) + shift
    return sd, closest


def _reachable(seq: HOISequence, obj: Any, side: str, margin: float) -> np.ndarray:
    """Frames where the hand's surface may come within ``margin`` of the object."""
    k = HAND_SIDES.index(side)
    feats = np.asarray(seq.object, np.float64)
    lo, hi = _object_box(seq, obj)
    centre, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
    wrist = geometry.to_object_frame(
        np.asarray(seq.hand(side), np.float64)[:, None, :3], feats)[:, 0]
    reach = REACH_MARGIN * hand_reach(side) * float(seq.hand_scale[k])
    return np.linalg.norm(wrist - centre, axis=1) < radius + reach + margin


def unreachable_seconds(seq: HOISequence, obj: Any, config: AttachConfig = AttachConfig(),
                        sides: Sequence[str] = HAND_SIDES) -> float:
    """Longest stretch (s) in which the object needs a hand and no hand can reach it.

    A hand can reach the object in a frame when its wrist is within the hand's length
    plus ``max_reach_m`` of the object's box (:func:`_reachable`: no forward kinematics,
    so it costs milliseconds). Attachment cannot give such a stretch a grasp; a decoded
    sample with a long one is a floating object, which the gate refuses. Only the hands
    in ``sides`` count.
    """
    reach = np.zeros(seq.num_frames, bool)
    for side in sides:
        reach |= _reachable(seq, obj, side, config.max_reach_m)
    return longest_run(support_frames(seq, config) & ~reach) / max(float(seq.fps), 1e-6)


def unheld_seconds(seq: HOISequence, config: AttachConfig = AttachConfig(),
                   sides: Sequence[str] = HAND_SIDES) -> float:
    """Longest stretch (s) in which the object needs a hand and none is labelled in contact.

    Read on an attached sequence (its labels are :func:`label_contacts`'): what the
    robot gate's ``unsupported_object`` check will find if the robot hands of ``sides``
    follow the labels (a hand the robot will not have holds nothing).
    """
    touched = labelled_contact(seq, sides)
    return longest_run(support_frames(seq, config) & ~touched) / max(float(seq.fps), 1e-6)


def label_contacts(seq: HOISequence, obj: Any, threshold: float = 0.005,
                   hands: Optional[_HandSurfaces] = None, stride: int = 1) -> np.ndarray:
    """(T, 2) bool contact (left, right): some hand surface sample within ``threshold``.

    ``stride`` > 1 reads every stride-th sample only (a cheaper, coarser answer).
    """
    hands = hands or _HandSurfaces(seq)
    out = np.zeros((seq.num_frames, 2), dtype=bool)
    for k, side in enumerate(HAND_SIDES):
        rows = np.flatnonzero(_reachable(seq, obj, side, threshold))
        if len(rows):
            sd, _ = _culled_distance(obj, hands.points(side, rows, stride),
                                     np.asarray(seq.object, np.float64)[rows],
                                     _object_box(seq, obj), threshold)
            out[rows, k] = sd.min(axis=1) < threshold
    return out


def attach_hands(seq: HOISequence, obj: Any, config: AttachConfig = AttachConfig(),
                 sides: Sequence[str] = HAND_SIDES) -> Tuple[HOISequence, Dict[str, float]]:
    """Return a copy of ``seq`` whose hands touch the object wherever it moves, labelled.

    ``obj`` is the exact object model (``core.objects``) the sequence was decoded on.
    Only the hands in ``sides`` are attached (a one-hand plan leaves the other alone).
    The object's pose is smoothed first (:func:`smooth_object`) and held still where no
    hand can reach it (:func:`hold_unreachable`). The report: ``support_frames`` (frames
    where the object needs a hand), ``held_frames``, ``unsupported_before`` /
    ``unsupported_after`` (frames where the object needs a hand and none is within
    ``contact_distance_m``, before anything changed (on every GAP_STRIDE-th sample) /
    after), ``mean_move_mm`` /
    ``max_move_mm`` (wrist moves over the moved hand-frames) and ``contact_frames``
    (frames labelled in contact).
    """
    config.validate()
    acting = [s for s in HAND_SIDES if s in sides]
    if not acting:
        raise InvalidInput(f"must name left and/or right, got {list(sides)}", "sides")
    out = seq.copy()
    hands = _HandSurfaces(out)
    before = label_contacts(out, obj, config.contact_distance_m, hands, GAP_STRIDE)  # report
    unsupported = support_frames(out, config) & ~before.any(axis=1)
    smooth_object(out, config.smooth_object_frames)
    held = hold_unreachable(out, obj, config.max_reach_m, int(config.ramp_frames), hands,
                            support_frames(out, config), acting)
    needs = support_frames(out, config)
    total = {side: np.zeros((out.num_frames, 3)) for side in HAND_SIDES}
    for _ in range(PASSES):  # smoothing leaves short bursts short of the surface: again
        moves, _ = _moves(hands, obj, needs, config, acting)
        for side in HAND_SIDES:
            feats = getattr(out, side)
            feats[:, :3] = (feats[:, :3].astype(np.float64) + moves[side]).astype(feats.dtype)
            total[side] += moves[side]
    out.contact = label_contacts(out, obj, config.contact_distance_m, hands)
    lengths = [np.linalg.norm(total[side], axis=1) for side in HAND_SIDES]
    moved = np.concatenate([n[n > 1e-6] for n in lengths])
    report = dict(support_frames=float(needs.sum()), held_frames=float(held),
                  unsupported_before=float(unsupported.sum()),
                  unsupported_after=float((needs & ~out.contact.any(axis=1)).sum()),
                  mean_move_mm=1000.0 * float(moved.mean()) if len(moved) else 0.0,
                  max_move_mm=1000.0 * float(moved.max()) if len(moved) else 0.0,
                  contact_frames=float(out.contact.any(axis=1).sum()))
    return out, report
