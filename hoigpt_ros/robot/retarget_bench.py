"""Benchmark of the retargeting methods (``hoigpt bench retarget``).

Input: a real sequence (``--seq``) or, until a corpus exists, a smooth random finger motion
of the human hand model (``core.hand``) with a drifting wrist. Each hand x method is timed
on the same keypoints in the same run, and ratios are printed against dex-retargeting's
``position`` and ``vector`` optimisers.
"""

from __future__ import annotations

import time
from typing import Dict, List, Optional, Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..core import hand as human
from ..core.rotations import axis_angle_to_matrix
from ..core.sequence import OBJECT_DIM, HOISequence, hand_feature
from .hands import load_hand
from .retarget import METHODS, retarget_keypoints, sequence_keypoints

BASELINES = ("dex_position", "dex_vector")


# Fraction of each joint's range the random motion spans: flexion from near-straight to
# 80 % curled, abduction over the middle half, no twist (human twist is a small passive
# coupling) — everyday finger motion rather than every joint at its extremes at once.
_SPAN = {"flex": (0.05, 0.8), "abd": (0.25, 0.75), "twist": (0.5, 0.5)}


def smooth_random_angles(frames: int, seed: int = 0, smoothing: float = 8.0) -> np.ndarray:
    """Anatomical finger angles (frames, 15, 3) wandering smoothly inside the joint limits."""
    rng = np.random.default_rng(seed)
    noise = gaussian_filter1d(rng.standard_normal((frames + 40, 15, 3)), smoothing, axis=0)
    noise = noise[20:20 + frames] / (noise.std() + 1e-9)
    low, high = human.JOINT_LIMITS[..., 0], human.JOINT_LIMITS[..., 1]
    span = np.array([_SPAN["flex"], _SPAN["abd"], _SPAN["twist"]])  # (3, 2)
    unit = span[:, 0] + (span[:, 1] - span[:, 0]) * (0.5 + 0.5 * np.tanh(noise))
    return low + unit * (high - low)


def synthetic_sequence(frames: int = 300, seed: int = 0, fps: float = 30.0) -> HOISequence:
    """Make a sequence whose both hands move their fingers smoothly and drift their wrists."""
    t = np.arange(frames) / fps
    feats = {}
    for k, side in enumerate(("left", "right")):
        angles = smooth_random_angles(frames, seed + k)
        fingers = human.rotmats_from_angles(angles, side)
        aa = np.stack([0.3 * np.sin(0.7 * t + k), 0.2 * np.sin(0.5 * t),
                       0.4 * np.cos(0.3 * t + k)], axis=1)
        rotmats = human.full_pose(axis_angle_to_matrix(aa), fingers)
        trans = np.stack([0.3 + 0.05 * np.sin(t), (0.2 if side == "left" else -0.2)
                          + 0.03 * np.cos(t), 0.15 + 0.02 * t / max(t[-1], 1e-9)], axis=1)
        feats[side] = hand_feature(trans, rotmats)
    obj = np.zeros((frames, OBJECT_DIM))
    obj[:, 3:9] = [1, 0, 0, 0, 1, 0]
    return HOISequence(left=feats["left"], right=feats["right"], object=obj, fps=fps,
                       object_id="synthetic")


def run_bench(seq: HOISequence, hands: Sequence[str], methods: Sequence[str] = METHODS,
              frames: Optional[int] = None, side: str = "right") -> List[Dict[str, object]]:
    """Time every hand x method on ``side`` of ``seq``; rows of measured figures."""
    if frames is not None:
        seq = seq.slice(0, min(frames, seq.num_frames))
    keypoints, poses = sequence_keypoints(seq, side)
    rows = []
    for name in hands:
        hand = load_hand(name, side)
        for method in methods:
            start = time.perf_counter()
            result = retarget_keypoints(keypoints, hand, method, seq.fps, poses)
            seconds = time.perf_counter() - start
            rows.append({"hand": name, "method": method, "frames": result.num_frames,
                         "fps": result.num_frames / seconds,
                         "error_mm": result.mean_fingertip_error_mm,
                         "max_error_mm": float(result.fingertip_error_m.max() * 1e3)})
    return rows


def format_table(rows: List[Dict[str, object]]) -> str:
    """Text table with speed/error ratios against the dex-retargeting baselines."""
    by_key = {(r["hand"], r["method"]): r for r in rows}
    lines = [f"{'hand':8} {'method':13} {'frames':>6} {'frames/s':>10} {'err mm':>8} "
             f"{'max mm':>8} {'speed/pos':>9} {'speed/vec':>9} {'err/pos':>8} {'err/vec':>8}"]
    for r in rows:
        ratios = []
        for kind in ("fps", "error_mm"):
            for base in BASELINES:
                ref = by_key.get((r["hand"], base))
                ratios.append(f"{r[kind] / ref[kind]:.2f}" if ref and ref[kind] else "-")
        lines.append(f"{r['hand']:8} {r['method']:13} {r['frames']:6d} {r['fps']:10.1f} "
                     f"{r['error_mm']:8.2f} {r['max_error_mm']:8.2f} {ratios[0]:>9} "
                     f"{ratios[1]:>9} {ratios[2]:>8} {ratios[3]:>8}")
    return "\n".join(lines)
