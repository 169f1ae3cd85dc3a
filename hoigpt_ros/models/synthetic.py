"""Small synthetic HOI sequences for tests and smoke runs of the tokenizer trainer.

Smooth random motion (sums of a few low-frequency sinusoids) of two hands around a
library object near the table; no physics, no captions worth reading. The real
training data is the procedural corpus of :mod:`hoigpt_ros.data`.
"""

from __future__ import annotations

from typing import List

import numpy as np

from ..core import rotations as rot
from ..core.objects import get_object
from ..core.sequence import HOISequence, hand_feature, object_feature


def _smooth(rng: np.random.Generator, frames: int, dims: int, amplitude: float,
            fps: float = 30.0) -> np.ndarray:
    """(frames, dims) smooth random curves (three sinusoids of 0.1-1 Hz per dimension)."""
    t = np.arange(frames)[:, None, None] / fps
    freq = rng.uniform(0.1, 1.0, size=(1, dims, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(1, dims, 3))
    amp = rng.uniform(0.3, 1.0, size=(1, dims, 3)) * amplitude / 3.0
    return (amp * np.sin(2 * np.pi * freq * t + phase)).sum(-1)


SYNTHETIC_OBJECTS = ("ball", "can", "box", "cup", "bottle")


def synthetic_sequence(seed: int, frames: int = 96, split: str = "train",
                       num_points: int = 256) -> HOISequence:
    """One smooth random two-hand + library-object sequence (world z-up, metres).

    The object (one of :data:`SYNTHETIC_OBJECTS`, canonical origin at its base) slides
    and tilts near the table; each hand hovers beside it. ``meta['object_spec']``
    carries the object so evaluation can compute penetration against its exact SDF.
    """
    rng = np.random.default_rng(seed)
    obj = get_object(SYNTHETIC_OBJECTS[seed % len(SYNTHETIC_OBJECTS)])
    lo, hi = obj.bounding_box()
    half = 0.5 * (hi - lo)
    obj_t = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0])
    obj_t = obj_t + _smooth(rng, frames, 3, 0.05) * np.array([1.0, 1.0, 0.0])
    obj_t[:, 2] = np.abs(_smooth(rng, frames, 1, 0.08)[:, 0])
    obj_r = rot.axis_angle_to_matrix(_smooth(rng, frames, 3, 0.5))
    centre = obj_t + np.array([0.0, 0.0, half[2]])
    hands = []
    for side_sign in (1.0, -1.0):  # left hand on +y, right hand on -y
        offset = np.array([0.0, side_sign * (half[1] + 0.05), 0.04])
        wrist = centre + offset + _smooth(rng, frames, 3, 0.03)
        glob = rot.axis_angle_to_matrix(_smooth(rng, frames, 3, 0.6))
        fingers = rot.axis_angle_to_matrix(_smooth(rng, frames, 45, 0.4).reshape(frames, 15, 3))
        joints = np.concatenate([glob[:, None], fingers], axis=1)
        hands.append(hand_feature(wrist, joints))
    points, normals = obj.sample_surface(num_points, seed=seed)[:2]
    reach = float(np.linalg.norm(half)) + 0.06
    distance = np.linalg.norm(np.stack([h[:, :3] for h in hands], 1) - centre[:, None], axis=-1)
    return HOISequence(left=hands[0], right=hands[1],
                       object=object_feature(obj_t, obj_r, np.zeros(frames)),
                       object_id=obj.id, captions=["Move the object with both hands."],
                       contact=distance < reach, object_points=points, object_normals=normals,
                       meta={"split": split, "id": f"syn{seed:05d}", "object_spec": obj.spec()})


def synthetic_sequences(count: int, frames: int = 96, seed: int = 0,
                        split: str = "train") -> List[HOISequence]:
    """``count`` sequences with seeds ``seed, seed + 1, ...``."""
    return [synthetic_sequence(seed + i, frames, split) for i in range(count)]
