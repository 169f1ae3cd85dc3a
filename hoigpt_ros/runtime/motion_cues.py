"""Per-frame motion cues of an HOI sequence, and the thresholds of the segmenting rule.

:func:`motion_cues` gives, per frame, the wrist speed of each hand, the object's speed,
rotation speed and articulation speed (smoothed over :data:`SMOOTH_FRAMES`), the
object's rise above its lowest height, each hand's distance to the object (the nearest
of its 21 keypoints, signed distance to the surface,
:func:`hoigpt_ros.core.geometry.signed_distance_world`) and contact (the tracker's flag,
or that distance below ``contact_distance_m``), and whether the frame is *active* or
*engaged*. :class:`SegmentationConfig` holds the thresholds these and the rule of
:mod:`.segmentation` use (numpy, no rclpy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from ..core import geometry, hand
from ..core.errors import InvalidInput
from ..core.sequence import HAND_SIDES, HOISequence, split_object_feature

SMOOTH_FRAMES = 5  # moving average of the speeds: a tracker's jitter is not motion
ROTATION_RADIUS_M = 0.05  # object rotation (rad/s) times this counts as a speed (m/s)


@dataclass(frozen=True)
class SegmentationConfig:
    """Thresholds of the segmentation rule (see :mod:`.segmentation`)."""

    min_segment_s: float = 0.5
    max_segment_s: float = 10.0
    min_idle_s: float = 0.4
    hand_idle_speed: float = 0.04  # m/s
    object_idle_speed: float = 0.02  # m/s
    object_idle_rotation: float = 0.3  # rad/s (rotation and articulation)
    lift_height_m: float = 0.02
    contact_distance_m: float = 0.01
    window_s: float = 30.0
    fit_iterations: int = 60

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "SegmentationConfig":
        """Build from parameter values (extra keys ignored); checks the lengths' order."""
        cfg = cls(**{f.name: type(f.default)(values[f.name]) for f in fields(cls)
                     if f.name in values})
        for name in ("min_segment_s", "max_segment_s", "min_idle_s", "window_s"):
            if not math.isfinite(getattr(cfg, name)) or getattr(cfg, name) <= 0:
                raise InvalidInput(f"must be > 0, got {getattr(cfg, name)}", name)
        if cfg.min_segment_s >= cfg.max_segment_s:
            raise InvalidInput(f"min_segment_s ({cfg.min_segment_s:g}) must be below "
                               f"max_segment_s ({cfg.max_segment_s:g})", "min_segment_s")
        if cfg.max_segment_s + cfg.min_idle_s > cfg.window_s:
            raise InvalidInput(f"window_s ({cfg.window_s:g}) must hold max_segment_s + "
                               f"min_idle_s ({cfg.max_segment_s + cfg.min_idle_s:g})",
                               "window_s")
        return cfg


@dataclass
class Cues:
    """Per-frame motion cues of :func:`motion_cues` (T frames)."""

    hand_speed: np.ndarray  # (T, 2) m/s, left and right wrist
    object_speed: np.ndarray  # (T,) m/s
    rotation_speed: np.ndarray  # (T,) rad/s
    articulation_speed: np.ndarray  # (T,) rad/s
    rise: np.ndarray  # (T,) m above the lowest object height
    distance: np.ndarray  # (T, 2) m, hand to object surface (inf without an object model)
    contact: np.ndarray  # (T, 2) bool
    active: np.ndarray  # (T,) bool
    engaged: np.ndarray  # (T,) bool
    activity: np.ndarray  # (T,) m/s, the largest speed (cut placement)

    def tail(self, skip: int) -> "Cues":
        """Return the cues from frame ``skip`` on."""
        return Cues(*(getattr(self, f.name)[skip:] for f in fields(self)))


# ------------------------------------------------------------------------ cues
def _smooth(x: np.ndarray) -> np.ndarray:
    if len(x) < 2:
        return x
    half = SMOOTH_FRAMES // 2
    padded = np.pad(x, (half, half), mode="edge")
    return np.convolve(padded, np.ones(SMOOTH_FRAMES) / SMOOTH_FRAMES, "valid")


def _rate(values: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Per-frame magnitude of change per second (first frame 0), smoothed."""
    if len(values) < 2:
        return np.zeros(len(values))
    step = np.linalg.norm(np.diff(values, axis=0).reshape(len(values) - 1, -1), axis=1)
    return _smooth(np.concatenate([[0.0], step / np.diff(time)]))


def _rotation_speed(rotmats: np.ndarray, time: np.ndarray) -> np.ndarray:
    if len(rotmats) < 2:
        return np.zeros(len(rotmats))
    rel = np.einsum("tji,tjk->tik", rotmats[:-1], rotmats[1:])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return _smooth(np.concatenate([[0.0], np.arccos(cos) / np.diff(time)]))


def _hand_distance(seq: HOISequence, obj: Any) -> np.ndarray:
    if obj is None:
        return np.full((seq.num_frames, 2), np.inf)
    out = []
    for k, side in enumerate(HAND_SIDES):
        kp = np.asarray(hand.hand_fk_from_feature(seq.hand(side).astype(np.float64), side,
                                                  float(seq.hand_scale[k])).keypoints)
        sd, _, _ = geometry.signed_distance_world(obj, kp, seq.object.astype(np.float64))
        out.append(sd.min(axis=1))
    return np.stack(out, axis=1)


def motion_cues(seq: HOISequence, obj: Any = None,
                config: SegmentationConfig = SegmentationConfig()) -> Cues:
    """Compute the per-frame cues of ``seq``; ``obj`` (an ObjectModel) gives distances."""
    time = seq.time.astype(np.float64)
    hand_speed = np.stack([_rate(seq.hand(s)[:, :3].astype(np.float64), time)
                           for s in HAND_SIDES], axis=1)
    o_trans, o_rot, o_art = split_object_feature(seq.object.astype(np.float64))
    object_speed = _rate(o_trans, time)
    rotation_speed = _rotation_speed(o_rot, time)
    articulation_speed = _rate(o_art[:, None], time)
    rise = o_trans[:, 2] - o_trans[:, 2].min()
    distance = _hand_distance(seq, obj)
    contact = seq.contact.astype(bool) | (distance < config.contact_distance_m)
    turning = np.maximum(rotation_speed, articulation_speed)
    active = ((hand_speed.max(axis=1) > config.hand_idle_speed)
              | (object_speed > config.object_idle_speed)
              | (turning > config.object_idle_rotation))
    engaged = contact.any(axis=1) | (rise > config.lift_height_m)
    activity = np.maximum.reduce([hand_speed.max(axis=1), object_speed,
                                  turning * ROTATION_RADIUS_M])
    return Cues(hand_speed, object_speed, rotation_speed, articulation_speed, rise,
                distance, contact, active, engaged, activity)


__all__ = ["SegmentationConfig", "Cues", "motion_cues", "SMOOTH_FRAMES", "ROTATION_RADIUS_M"]
