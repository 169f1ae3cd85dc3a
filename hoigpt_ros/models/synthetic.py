"""Small synthetic HOI sequences for tests and smoke runs of the tokenizer trainer.

Smooth random motion (sums of a few low-frequency sinusoids) of two hands around a
sphere-shaped object on the table; no physics, no captions worth reading. The real
training data is the procedural corpus of :mod:`hoigpt_ros.data`.
"""

from __future__ import annotations

from typing import List

import numpy as np

from ..core import rotations as rot
from ..core.sequence import HOISequence, hand_feature, object_feature


def _smooth(rng: np.random.Generator, frames: int, dims: int, amplitude: float,
            fps: float = 30.0) -> np.ndarray:
    """(frames, dims) smooth random curves (three sinusoids of 0.1-1 Hz per dimension)."""
    t = np.arange(frames)[:, None, None] / fps
    freq = rng.uniform(0.1, 1.0, size=(1, dims, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(1, dims, 3))
    amp = rng.uniform(0.3, 1.0, size=(1, dims, 3)) * amplitude / 3.0
    return (amp * np.sin(2 * np.pi * freq * t + phase)).sum(-1)


def sphere_cloud(radius: float, count: int, seed: int = 0):
    """(count, 3) points and outward normals on a sphere of ``radius`` metres."""
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(count, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return (radius * normals).astype(np.float32), normals.astype(np.float32)


def synthetic_sequence(seed: int, frames: int = 96, split: str = "train",
                       num_points: int = 256) -> HOISequence:
    """One smooth random two-hand + sphere-object sequence (world z-up, metres)."""
    rng = np.random.default_rng(seed)
    radius = float(rng.uniform(0.03, 0.06))
    obj_t = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), radius])
    obj_t = obj_t + _smooth(rng, frames, 3, 0.05) * np.array([1.0, 1.0, 0.5])
    obj_t[:, 2] = np.maximum(obj_t[:, 2], radius)
    obj_r = rot.axis_angle_to_matrix(_smooth(rng, frames, 3, 0.8))
    art = np.zeros(frames)
    hands = []
    for side_sign in (1.0, -1.0):  # left hand on +y, right hand on -y
        offset = np.array([0.0, side_sign * (radius + 0.04), 0.05])
        wrist = obj_t + offset + _smooth(rng, frames, 3, 0.03)
        glob = rot.axis_angle_to_matrix(_smooth(rng, frames, 3, 0.6))
        fingers = rot.axis_angle_to_matrix(_smooth(rng, frames, 45, 0.4).reshape(frames, 15, 3))
        joints = np.concatenate([glob[:, None], fingers], axis=1)
        hands.append(hand_feature(wrist, joints))
    points, normals = sphere_cloud(radius, num_points, seed)
    distance = np.linalg.norm(np.stack([h[:, :3] for h in hands], 1) - obj_t[:, None], axis=-1)
    return HOISequence(left=hands[0], right=hands[1], object=object_feature(obj_t, obj_r, art),
                       object_id=f"sphere_{seed}", captions=["Move the ball with both hands."],
                       contact=distance < radius + 0.06, object_points=points,
                       object_normals=normals, meta={"split": split, "id": f"syn{seed:05d}"})


def synthetic_sequences(count: int, frames: int = 96, seed: int = 0,
                        split: str = "train") -> List[HOISequence]:
    """``count`` sequences with seeds ``seed, seed + 1, ...``."""
    return [synthetic_sequence(seed + i, frames, split) for i in range(count)]
