"""Split a stream of observed HOI frames into action segments (numpy / torch, no rclpy).

An observed frame (:class:`Observation`) is what a tracker gives: per hand either a
MANO-style pose (the 99-d feature of :mod:`hoigpt_ros.core.sequence`) or 21 world
keypoints (MANO order), which are fitted with the hand IK of
:func:`hoigpt_ros.core.hand.fit_hand_to_keypoints` (all pending frames of a hand in one
batch); the object pose (10-d feature) and the tracker's contact flags.

The rule (thresholds in :class:`SegmentationConfig`, node parameters of the same names):

1. *Cues* per frame (:func:`.motion_cues.motion_cues`): wrist speed of each hand,
   object speed, rotation speed and articulation speed (smoothed over
   :data:`SMOOTH_FRAMES`), the object's rise above its lowest height in the window,
   each hand's distance to the object (the nearest of its 21 keypoints, signed
   distance to the surface, :func:`hoigpt_ros.core.geometry.signed_distance_world`)
   and contact (the tracker's flag, or that distance below ``contact_distance_m``).
2. A frame is *active* when a hand moves faster than ``hand_idle_speed`` or the object
   faster than ``object_idle_speed`` / ``object_idle_rotation`` (rad/s, rotation or
   articulation); it is *engaged* when a hand touches the object or the object is
   lifted (rise above ``lift_height_m``).
3. *Cuts*: (a) an idle gap, ``min_idle_s`` or more of inactive frames, ends a segment
   (the gap belongs to none, so an idle stream gives no segment); (b) between two
   engagement episodes (engaged runs; drop-outs shorter than ``min_idle_s`` closed) with
   no idle gap between them, the cut is where one action's retreat meets the next
   one's reach: the last frame at which the next episode's hands rested, else (a hand
   lets go and comes back) where they were farthest from the object.
4. *Length*: a piece shorter than ``min_segment_s`` is dropped when an idle gap ends it
   (a twitch) and joins the next piece otherwise; a piece reaching ``max_segment_s`` is
   cut at its least active frame in its second half.
5. *Streaming* (:class:`StreamSegmenter`): a cut is final once ``min_idle_s`` of
   inactive frames were seen (a) or the next episode has begun (b); only final pieces
   are emitted, so feeding a recording frame by frame and flushing at its end gives the
   pieces of the whole recording. The buffer keeps at most ``window_s`` of frames.

Known limit: an action that pauses still in the middle (the procedural "hand over"
holds the object up for about half a second) is split in two at the pause.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Deque, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..core import hand
from ..core.errors import InvalidInput
from ..core.sequence import FRAME_DIM, HAND_DIM, HAND_SIDES, OBJECT, HOISequence, hand_feature
# The cues and the thresholds, re-exported: ``segmentation.SegmentationConfig``...
from .motion_cues import SMOOTH_FRAMES, Cues, SegmentationConfig, motion_cues

NUM_POINTS = 1024  # object surface samples attached for the tokenizer (its num_points)
MAX_STREAM_FPS = 240.0  # the window holds window_s of frames at this rate at most


@dataclass
class Observation:
    """One observed frame; a hand with ``keypoints`` (21, 3) is fitted, its feature unused."""

    time: float
    left: np.ndarray  # (99,) hand feature
    right: np.ndarray
    object: np.ndarray  # (10,) object feature
    contact: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=bool))
    keypoints: Tuple[Optional[np.ndarray], Optional[np.ndarray]] = (None, None)
    scale: np.ndarray = field(default_factory=lambda: np.ones(2))
    shape: np.ndarray = field(default_factory=lambda: np.zeros((2, 10)))

    def needs_fit(self, k: int) -> bool:
        """Whether hand ``k`` (0 left, 1 right) is given as keypoints not fitted yet."""
        return self.keypoints[k] is not None


@dataclass(frozen=True)
class Segment:
    """One action segment: frames ``[start, end)`` counted from the stream's first frame."""

    start: int
    end: int
    start_time: float
    end_time: float
    hands: str  # which hands touched the object: left, right, both or none
    peak_object_speed: float  # m/s
    max_rise_m: float
    rotation_rad: float  # the object's total rotation over the segment

    @property
    def num_frames(self) -> int:
        """Frames in the segment."""
        return self.end - self.start

    def to_dict(self) -> Dict[str, Any]:
        """Plain dictionary (JSON ready)."""
        return asdict(self)


def _close_gaps(mask: np.ndarray, gap: int) -> np.ndarray:
    """``mask`` with False runs shorter than ``gap`` between True frames set True."""
    out = mask.copy()
    for start, end in _runs(~mask):
        if end - start < gap and start > 0 and end < len(mask):
            out[start:end] = True
    return out


def _runs(mask: np.ndarray) -> List[Tuple[int, int]]:
    """``[start, end)`` of every run of True frames."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


# ---------------------------------------------------------------------- pieces
@dataclass(frozen=True)
class Piece:
    """Frames ``[start, end)`` of a window; ``final``: no later frame can move its end."""

    start: int
    end: int
    final: bool
    idle_after: bool  # an idle gap (or the stream's end) ends it


def _episode_cuts(cues: Cues, start: int, end: int, idle: int,
                  config: SegmentationConfig) -> List[int]:
    """Cuts (b) in the active span ``[start, end)``, one between each two episodes.

    The cut is where the next episode's hands last rested (their reach begins); when
    they never rest (one hand lets go and comes back), where they were farthest from
    the object; without distances, the least active frame between the episodes.
    """
    episodes = _runs(_close_gaps(cues.engaged[start:end], idle))
    cuts = []
    for (_, a_end), (b_start, _) in zip(episodes, episodes[1:]):
        lo, hi = start + a_end, start + b_start
        hands = cues.contact[hi:hi + idle].any(axis=0)
        hands = hands if hands.any() else np.ones(2, dtype=bool)
        rested = np.flatnonzero(cues.hand_speed[lo:hi][:, hands].max(axis=1)
                                < config.hand_idle_speed)
        distance = cues.distance[lo:hi][:, hands].min(axis=1)
        if len(rested):
            cuts.append(lo + int(rested[-1]) + 1)
        elif np.all(np.isfinite(distance)):
            cuts.append(lo + int(np.argmax(distance)))
        else:
            cuts.append(lo + int(np.argmin(cues.activity[lo:hi])))
    return cuts


def find_pieces(cues: Cues, fps: float, config: SegmentationConfig,
                closed: bool) -> List[Piece]:
    """Pieces of a window by cuts (a) and (b); ``closed``: no frame will follow."""
    n = len(cues.active)
    idle = max(1, int(round(config.min_idle_s * fps)))
    active = _close_gaps(cues.active, idle)
    pieces = []
    for start, end in _runs(active):
        span_final = closed or n - end >= idle
        bounds = [start] + _episode_cuts(cues, start, end, idle, config) + [end]
        for k, (a, b) in enumerate(zip(bounds, bounds[1:])):
            last = k == len(bounds) - 2
            pieces.append(Piece(a, b, span_final or not last, last))
    return pieces


def _split_long(piece: Piece, cues: Cues, longest: int) -> List[Piece]:
    """Cut a piece of ``longest`` frames or more at its least active frame in the second half."""
    out = []
    while piece.end - piece.start >= longest:
        lo = piece.start + longest // 2
        cut = lo + int(np.argmin(cues.activity[lo:piece.start + longest]))
        out.append(Piece(piece.start, cut, True, False))
        piece = Piece(cut, piece.end, piece.final, piece.idle_after)
    return out + [piece]


def _summary(cues: Cues, start: int, end: int, offset: int, time: np.ndarray) -> Segment:
    touched = cues.contact[start:end].any(axis=0)
    hands = {(True, True): "both", (True, False): "left", (False, True): "right"}.get(
        (bool(touched[0]), bool(touched[1])), "none")
    dt = np.diff(time[start:end])
    rotation = float(np.sum(cues.rotation_speed[start + 1:end] * dt)) if len(dt) else 0.0
    return Segment(offset + start, offset + end, float(time[start]), float(time[end - 1]),
                   hands, float(cues.object_speed[start:end].max()),
                   float(cues.rise[start:end].max()), rotation)


# ---------------------------------------------------------------------- stream
class StreamSegmenter:
    """A bounded buffer of observations that emits the final segments as they close.

    ``push`` is cheap (a frame is stored); ``poll`` fits pending keypoint hands,
    computes the cues of the frames not yet segmented and returns the segments that
    became final, each with its frames as an :class:`HOISequence`; ``flush`` ends the
    stream (the open piece is emitted when long enough; later frames start the next
    segment); ``reset`` forgets the frames (a new stream). At most ``window_s`` seconds
    of frames are kept (:meth:`window`). Not thread-safe: callers serialise.
    """

    def __init__(self, config: SegmentationConfig = SegmentationConfig(), obj: Any = None,
                 object_id: str = "", fps: float = 30.0,
                 max_frames: Optional[int] = None) -> None:
        self.config = config
        self.obj = obj
        self.object_id = object_id or (obj.id if obj is not None else "")
        self.nominal_fps = float(fps)
        # frames kept at most: window_s at MAX_STREAM_FPS, however fast frames come
        self.max_frames = max(2, max_frames or int(math.ceil(config.window_s * MAX_STREAM_FPS)))
        self._frames: Deque[Observation] = deque()
        self._dropped = 0  # frames that left the window (absolute index of _frames[0])
        self._cursor = 0  # absolute index of the first frame not yet segmented
        self._carry: Optional[int] = None  # start of a short piece joining the next one
        self._points = surface_samples(obj)

    # ----------------------------------------------------------------- input
    def __len__(self) -> int:
        """Frames in the window."""
        return len(self._frames)

    @property
    def last_time(self) -> Optional[float]:
        """Time of the newest frame (None when empty)."""
        return self._frames[-1].time if self._frames else None

    def push(self, obs: Observation) -> None:
        """Add a frame; its time must be after the newest one (``InvalidInput`` otherwise)."""
        if self._frames and not obs.time > self._frames[-1].time:
            raise InvalidInput(f"time {obs.time:g} s is not after the previous frame's "
                               f"{self._frames[-1].time:g} s", "time_from_start")
        self._frames.append(obs)
        horizon = obs.time - self.config.window_s
        while len(self._frames) > 1 and (self._frames[0].time < horizon
                                         or len(self._frames) > self.max_frames):
            self._frames.popleft()
            self._dropped += 1
        if self._cursor < self._dropped:  # never happens with the config's checks
            self._cursor, self._carry = self._dropped, None

    def reset(self) -> None:
        """Forget every frame (a new stream starts, e.g. the tracker restarted)."""
        self._dropped += len(self._frames)
        self._frames.clear()
        self._cursor, self._carry = self._dropped, None

    # ---------------------------------------------------------------- output
    def fps(self) -> float:
        """Frame rate of the window from its timestamps (the nominal one for < 2 frames)."""
        if len(self._frames) < 2:
            return self.nominal_fps
        times = np.fromiter((f.time for f in self._frames), float, len(self._frames))
        return float(1.0 / np.median(np.diff(times)))

    def window(self) -> Optional[HOISequence]:
        """Return the buffered window as a sequence (None when empty)."""
        if not self._frames:
            return None
        self._fit_pending()
        return self._sequence(0, len(self._frames))

    def poll(self) -> List[Tuple[Segment, HOISequence]]:
        """Return the segments that became final since the last call."""
        return self._segment(closed=False)

    def flush(self) -> List[Tuple[Segment, HOISequence]]:
        """End the stream: return the remaining segments; the window keeps its frames."""
        out = self._segment(closed=True)
        self._cursor, self._carry = self._dropped + len(self._frames), None
        return out

    # -------------------------------------------------------------- internals
    def _fit_pending(self) -> None:
        """Fit every hand given as keypoints (one batch per side), keep the features."""
        for k, side in enumerate(HAND_SIDES):
            todo = [f for f in self._frames if f.needs_fit(k)]
            if not todo:
                continue
            kps = np.stack([f.keypoints[k] for f in todo])
            scale = np.array([float(f.scale[k]) for f in todo])
            trans, rotmats, _ = hand.fit_hand_to_keypoints(
                kps, side, scale, iterations=self.config.fit_iterations)
            feats = hand_feature(trans, rotmats)
            for f, feat in zip(todo, feats):
                setattr(f, side, feat)
                f.keypoints = tuple(None if j == k else f.keypoints[j] for j in range(2))

    def _sequence(self, start: int, end: int) -> HOISequence:
        frames = list(self._frames)[start:end]
        feats = np.zeros((len(frames), FRAME_DIM))
        for i, f in enumerate(frames):
            feats[i, :HAND_DIM], feats[i, HAND_DIM:2 * HAND_DIM] = f.left, f.right
            feats[i, OBJECT] = f.object
        time = np.array([f.time for f in frames])
        first = frames[0]
        seq = HOISequence.from_features(
            feats, fps=self.fps(), object_id=self.object_id,
            contact=np.stack([f.contact for f in frames]), time=time - time[0],
            hand_scale=first.scale, hand_shape=first.shape,
            object_points=self._points[0], object_normals=self._points[1])
        seq.meta["stream_time"] = float(time[0])
        if self.obj is not None:
            seq.meta["object_spec"] = self.obj.spec()
        return seq

    def _segment(self, closed: bool) -> List[Tuple[Segment, HOISequence]]:
        if self._carry is not None and self._carry < self._dropped:
            self._carry = None  # the short piece left the window: it joins nothing
        base = self._cursor if self._carry is None else self._carry  # cues' frame 0
        skip = self._cursor - base
        if len(self._frames) - (self._cursor - self._dropped) < 2:
            return []
        self._fit_pending()
        seq = self._sequence(base - self._dropped, len(self._frames))
        cues = motion_cues(seq, self.obj, self.config)
        fps = self.fps()
        longest = max(2, int(round(self.config.max_segment_s * fps)))
        out: List[Tuple[Segment, HOISequence]] = []
        consumed = None
        for part in self._final_parts(cues.tail(skip), fps, closed, longest):
            part = Piece(part.start + skip, part.end + skip, part.final, part.idle_after)
            consumed = base + part.end
            emitted = self._emit(part, cues, seq.time, base, fps)
            if emitted is not None:
                out.append(emitted)
        self._advance(cues.tail(skip), consumed, fps)
        return out

    def _final_parts(self, cues: Cues, fps: float, closed: bool, longest: int):
        """Yield the final pieces, long ones split, in order, up to the first open one."""
        for piece in find_pieces(cues, fps, self.config, closed):
            for part in _split_long(piece, cues, longest):
                if not part.final:
                    return
                yield part

    def _emit(self, part: Piece, cues: Cues, time: np.ndarray, base: int,
              fps: float) -> Optional[Tuple[Segment, HOISequence]]:
        """Segment and frames of a final piece (with a carried short one before it)."""
        start = part.start if self._carry is None else self._carry - base
        if part.end - start < int(round(self.config.min_segment_s * fps)):
            self._carry = None if part.idle_after else base + start
            return None
        self._carry = None
        segment = _summary(cues, start, part.end, base, time)
        seq = self._sequence(base + start - self._dropped, base + part.end - self._dropped)
        seq.contact = cues.contact[start:part.end].copy()  # the flags or the distances
        seq.meta["segment"] = segment.to_dict()
        return segment, seq

    def _advance(self, cues: Cues, consumed: Optional[int], fps: float) -> None:
        """Move the cursor past the final pieces (``consumed``), or past a long idle lead-in.

        ``cues`` start at the cursor; a lead-in of ``min_idle_s`` is kept, so a motion
        that starts now still has its first frames.
        """
        if consumed is not None:
            self._cursor = consumed
            return
        idle = max(1, int(round(self.config.min_idle_s * fps)))
        active = np.flatnonzero(cues.active)
        lead = int(active[0]) if len(active) else len(cues.active)
        if self._carry is None and lead > idle + SMOOTH_FRAMES:
            self._cursor += lead - idle


def surface_samples(obj: Any) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """Return the object's canonical surface samples (the tokenizer needs them)."""
    if obj is None:
        return None, None
    points, normals = obj.sample_surface(NUM_POINTS, seed=0)[:2]
    return np.asarray(points, dtype=np.float32), np.asarray(normals, dtype=np.float32)


# --------------------------------------------------------------------- offline
def observations_from_sequence(seq: HOISequence, keypoints: Sequence[str] = ()
                               ) -> List[Observation]:
    """Observed frames of a core sequence; hands named in ``keypoints`` as 21 keypoints."""
    kps = {side: np.asarray(hand.hand_fk_from_feature(
        seq.hand(side).astype(np.float64), side, float(seq.hand_scale[k])).keypoints)
        for k, side in enumerate(HAND_SIDES) if side in keypoints}
    out = []
    for t in range(seq.num_frames):
        given = tuple(kps[s][t] if s in kps else None for s in HAND_SIDES)
        out.append(Observation(float(seq.time[t]), seq.left[t].astype(np.float64),
                               seq.right[t].astype(np.float64),
                               seq.object[t].astype(np.float64), seq.contact[t].copy(),
                               given, seq.hand_scale.astype(np.float64),
                               seq.hand_shape.astype(np.float64)))
    return out


def sequence_from_observations(observations: Sequence[Observation], obj: Any = None,
                               config: SegmentationConfig = SegmentationConfig(),
                               field: str = "sequence") -> HOISequence:
    """Join ``observations`` into one sequence (keypoint hands fitted), on ``obj``'s cloud."""
    if not observations:
        raise InvalidInput("has no frames", f"{field}.frames")
    span = observations[-1].time - observations[0].time
    window = max(config.window_s, span + 1.0)
    stream = StreamSegmenter(replace(config, window_s=window), obj,
                             max_frames=len(observations))
    for i, obs in enumerate(observations):
        try:
            stream.push(obs)
        except InvalidInput as exc:
            raise InvalidInput(exc.message, f"{field}.frames[{i}].time_from_start") from None
    return stream.window()


def segment_observations(observations: Sequence[Observation], obj: Any = None,
                         config: SegmentationConfig = SegmentationConfig(),
                         object_id: str = "") -> List[Tuple[Segment, HOISequence]]:
    """Segment a whole recording the way the stream does: frame by frame, then flush.

    The segmenter is polled every ``min_idle_s`` of frames, so the window never
    overflows however long the recording.
    """
    stream = StreamSegmenter(config, obj, object_id)
    out: List[Tuple[Segment, HOISequence]] = []
    every = max(1, int(config.min_idle_s * stream.nominal_fps))
    for i, obs in enumerate(observations):
        stream.push(obs)
        if (i + 1) % every == 0:
            out += stream.poll()
    return out + stream.flush()


__all__ = ["SegmentationConfig", "Observation", "Segment", "Cues", "Piece", "motion_cues",
           "find_pieces", "StreamSegmenter", "observations_from_sequence",
           "segment_observations", "sequence_from_observations", "surface_samples"]
