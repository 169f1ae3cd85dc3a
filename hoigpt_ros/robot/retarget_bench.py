"""Benchmark of the retargeting methods (``hoigpt bench retarget``).

Input: a real sequence (``--seq``, e.g. a corpus sequence: its object makes the world fit
object-aware) or a smooth random finger motion of the human hand model (``core.hand``) with
a drifting wrist. Each path (``keypoint``: the solver alone; ``world``: the full
:func:`retarget_sequence` users run) x hand x method is timed on the same input in the same
run; ratios are printed against dex-retargeting's ``position`` and ``vector`` optimisers,
with joint-limit violations, the largest frame-to-frame step over the velocity bound and
how much the plan was slowed down for the velocity limits (plan / sequence duration).
:func:`pick_default` applies the default-method rule to choose each hand's ``default_method``.
"""

from __future__ import annotations

import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..core import hand as human
from ..core.rotations import axis_angle_to_matrix
from ..core.sequence import OBJECT_DIM, HOISequence, hand_feature
from .hands import RobotHand, load_hand
from .retarget import (METHODS, RetargetResult, retarget_keypoints, retarget_sequence,
                       sequence_keypoints)

BASELINES = ("dex_position", "dex_vector")
PATHS = ("keypoint", "world")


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


def _measure(result: RetargetResult, hand: RobotHand, seconds: float, path: str,
             method: str, frames_in: int) -> Dict[str, object]:
    """One table row: speed, fingertip error and the limit / velocity-bound checks.

    Speed counts the input frames: a time-scaled plan has more output frames than that.
    """
    q = result.positions
    outside = int(((q < hand.lower - 1e-9) | (q > hand.upper + 1e-9)).sum())
    steps = np.abs(np.diff(q, axis=0)) * result.meta.get("rate_hz", 30.0)
    ratio = float((steps / hand.velocity_limit).max()) if len(q) > 1 else 0.0
    return {"path": path, "hand": hand.name, "method": method, "frames": frames_in,
            "fps": frames_in / seconds, "error_mm": result.mean_fingertip_error_mm,
            "time_scale": result.time_scale,
            "max_error_mm": float(result.fingertip_error_m.max() * 1e3),
            "outside_limits": outside, "step_velocity_ratio": ratio}


def _timed(fn, repeats: int):
    """Run ``fn`` ``repeats`` times; its last result and the fastest wall time (s)."""
    best, result = np.inf, None
    for _ in range(max(repeats, 1)):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return result, best


def run_bench(seq: HOISequence, hands: Sequence[str], methods: Sequence[str] = METHODS,
              frames: Optional[int] = None, side: str = "right",
              paths: Sequence[str] = PATHS, repeats: int = 1) -> List[Dict[str, object]]:
    """Time every path x hand x method on ``side`` of ``seq``; rows of measured figures.

    ``keypoint``: the solver on the scaled wrist-frame keypoints (:func:`retarget_keypoints`,
    error against those keypoints); ``world``: what the CLI, the runtime and the gate run
    (:func:`retarget_sequence`: keypoint solve + object-aware world fit, error in the world
    against the unscaled human fingertips). Each figure is the fastest of ``repeats`` runs;
    one-time set-up (URDF parsing, collision proxy) is warmed up first.
    """
    if frames is not None:
        seq = seq.slice(0, min(frames, seq.num_frames))
    keypoints, poses = sequence_keypoints(seq, side)
    rows = []
    for name in hands:
        hand = load_hand(name, side)
        retarget_sequence(seq.slice(0, min(4, seq.num_frames)), hand, side, "dls")  # warm-up
        for path in paths:
            for method in methods:
                if path == "keypoint":
                    def run(method=method):
                        return retarget_keypoints(keypoints, hand, method, seq.fps, poses)
                else:
                    def run(method=method):
                        return retarget_sequence(seq, hand, side, method)[side]
                result, seconds = _timed(run, repeats)
                rows.append(_measure(result, hand, seconds, path, method, seq.num_frames))
    return rows


def _losses(by_key: Dict[Tuple[str, str], Dict[str, object]], path: str) -> List[str]:
    """How dls fails the rule on ``path`` (empty: it beats both baselines on both counts)."""
    dls, out = by_key.get((path, "dls")), []
    for base in BASELINES:
        ref = by_key.get((path, base))
        if dls is None or ref is None:
            return [f"dls, {' and '.join(BASELINES)} not all measured on the {path} path"]
        if dls["fps"] <= ref["fps"]:
            out.append(f"{dls['fps']:.0f} <= {ref['fps']:.0f} f/s of {base} ({path} path)")
        if dls["error_mm"] >= ref["error_mm"]:
            out.append(f"{dls['error_mm']:.2f} >= {ref['error_mm']:.2f} mm of {base} "
                       f"({path} path)")
    return out


def pick_default(rows: List[Dict[str, object]], hand: str,
                 decide_on: Sequence[str] = ("keypoint",)) -> Tuple[Optional[str], str]:
    """Apply the default-method rule to one hand's rows: ``(method, why)``.

    ``dls`` if, on every path in ``decide_on``, it is faster than *and* has a lower mean
    fingertip error than each of dex-retargeting's position and vector optimisers; otherwise
    the baseline (position or vector) with the lower error on the first of those paths. The rule
    compares retargeters, so it is decided on the ``keypoint`` path by default (the world
    fit after it is the same for every method); the other path's verdict is still reported.
    """
    by_key = {(r["path"], r["method"]): r for r in rows if r["hand"] == hand}
    measured = {path for path, _ in by_key}
    decide_on = [p for p in decide_on if p in measured]
    if not decide_on:
        return None, "no rows on the deciding path(s)"
    losses = [loss for path in decide_on for loss in _losses(by_key, path)]
    others = [p for p in PATHS if p in measured and p not in decide_on]
    verdicts = {p: ", ".join(_losses(by_key, p)) for p in others}
    note = "".join(f"; {p} path: dls " + (f"loses: {v}" if v else "wins")
                   for p, v in verdicts.items())
    if not losses:
        return "dls", (f"dls beats {' and '.join(BASELINES)} on speed and error on the "
                       f"{' and '.join(decide_on)} path{note}")
    dex = [r for (path, m), r in by_key.items() if path == decide_on[0] and m in BASELINES]
    if not dex:
        return None, "no dex-retargeting rows to fall back on"
    best = min(dex, key=lambda r: r["error_mm"])
    return str(best["method"]), (f"dls {', '.join(losses)}; lowest-error dex method "
                                 f"({best['error_mm']:.2f} mm){note}")


def format_defaults(rows: List[Dict[str, object]], hands: Sequence[str], side: str = "right",
                    decide_on: Sequence[str] = ("keypoint",)) -> str:
    """Per hand: the rule's pick, why, and whether the YAML's ``default_method`` agrees."""
    lines = []
    for name in hands:
        method, why = pick_default(rows, name, decide_on)
        configured = load_hand(name, side).default_method
        agree = "agrees" if method == configured else "DIFFERS"
        lines.append(f"{name:8} -> {str(method):13} YAML default_method {configured} "
                     f"({agree}): {why}")
    return "\n".join(lines)


def format_table(rows: List[Dict[str, object]]) -> str:
    """Text table with speed/error ratios against the dex-retargeting baselines."""
    by_key = {(r["path"], r["hand"], r["method"]): r for r in rows}
    lines = [f"{'path':8} {'hand':8} {'method':13} {'frames':>6} {'frames/s':>9} {'err mm':>7} "
             f"{'max mm':>7} {'speed/pos':>9} {'speed/vec':>9} {'err/pos':>7} {'err/vec':>7} "
             f"{'out-lim':>7} {'v/vmax':>6} {'slowed':>6}"]
    for r in rows:
        ratios = []
        for kind in ("fps", "error_mm"):
            for base in BASELINES:
                ref = by_key.get((r["path"], r["hand"], base))
                ratios.append(f"{r[kind] / ref[kind]:.2f}" if ref and ref[kind] else "-")
        lines.append(f"{r['path']:8} {r['hand']:8} {r['method']:13} {r['frames']:6d} "
                     f"{r['fps']:9.1f} {r['error_mm']:7.2f} {r['max_error_mm']:7.2f} "
                     f"{ratios[0]:>9} {ratios[1]:>9} {ratios[2]:>7} {ratios[3]:>7} "
                     f"{r['outside_limits']:7d} {r['step_velocity_ratio']:6.2f} "
                     f"{r['time_scale']:6.2f}")
    return "\n".join(lines)
