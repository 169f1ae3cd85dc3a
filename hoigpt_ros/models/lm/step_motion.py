"""Motion at full frame rate, per token step: what the clause reader sees beside the codes.

A token step covers ``frames_per_step`` frames (4), and its codes keep little of the
timing inside it: the corpus' approach and grasp differ only by how long the hand rests
at the object (0.2-0.4 s against 0.4-0.7 s), shake and rotate by how fast the object
turns back and forth. :func:`step_motion` gives each step the frames it covers as a few
quantities computed from the sequence itself, invariant to where on the table it
happens:

* object: horizontal and vertical speed (m/s), angular velocity in the world frame
  (rad/s, 3), articulation rate (rad/s), height above its first frame (m), tilt of its
  up axis from the vertical (rad);
* per hand (left, then right): wrist speed and wrist speed relative to the object (m/s),
  wrist-to-object distance (m), wrist height (m), mean finger-joint angle (rad), and how
  long the wrist stays still around the frame (s: the run of frames slower than
  :data:`STILL_SPEED` it belongs to, 0 while it moves), the length of a hold.

They need no contact labels (a tracker's frames have none). :data:`FRAME_FEATURES` per
frame, ``frames_per_step`` frames per step, concatenated in frame order.
"""

from __future__ import annotations

import os
from typing import List, Sequence

import numpy as np

from ...core import rotations as rot
from ...core.errors import InvalidInput
from ...core.sequence import FRAME_DIM, HAND_DIM, LEFT, NUM_JOINTS, OBJECT, RIGHT

FRAME_FEATURES = 20
STILL_SPEED = 0.05  # m/s: a wrist slower than this is still (above a tracker's jitter)
MOTION_NPZ = "motion.npz"  # per-step motion of a token corpus, beside its tokens


def _velocity(x: np.ndarray, fps: float) -> np.ndarray:
    """(T, ...) central-difference rate per second; zeros for a single frame."""
    if len(x) < 2:
        return np.zeros_like(x)
    return np.gradient(x, axis=0) * fps


def _angular_velocity(rotmats: np.ndarray, fps: float) -> np.ndarray:
    """(T, 3) world-frame angular velocity (rad/s) of (T, 3, 3) rotations."""
    out = np.zeros((len(rotmats), 3))
    if len(rotmats) < 2:
        return out
    step = rot.matrix_to_axis_angle(rotmats[1:] @ np.swapaxes(rotmats[:-1], 1, 2)) * fps
    out[:-1] = step
    out[1:] += step
    out[1:-1] /= 2.0
    return out


def still_run_seconds(speed: np.ndarray, fps: float) -> np.ndarray:
    """(T,) length (s) of the run of frames below :data:`STILL_SPEED` each frame is in."""
    still = np.concatenate([[0], (np.asarray(speed) < STILL_SPEED).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(still))
    out = np.zeros(len(speed))
    for a, b in zip(edges[::2], edges[1::2]):
        out[a:b] = (b - a) / fps
    return out


def frame_motion(frames: np.ndarray, fps: float) -> np.ndarray:
    """(T, FRAME_FEATURES) per-frame quantities of (T, 208) frames (module docstring)."""
    frames = np.asarray(frames, np.float64)
    if frames.ndim != 2 or frames.shape[1] != FRAME_DIM or len(frames) == 0:
        raise InvalidInput(f"must be (T, {FRAME_DIM}) with T > 0, got {frames.shape}",
                           "features")
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidInput(f"must be positive, got {fps}", "fps")
    obj = frames[:, OBJECT]
    o_t, o_r = obj[:, :3], rot.rotation_6d_to_matrix(obj[:, 3:9])
    o_v = _velocity(o_t, fps)
    cols: List[np.ndarray] = [
        np.linalg.norm(o_v[:, :2], axis=1), o_v[:, 2], *_angular_velocity(o_r, fps).T,
        _velocity(obj[:, 9], fps), o_t[:, 2] - o_t[0, 2],
        np.arccos(np.clip(o_r[:, 2, 2], -1.0, 1.0))]
    for side in (LEFT, RIGHT):
        hand = frames[:, side]
        w_t = hand[:, :3]
        w_v = _velocity(w_t, fps)
        local = rot.rotation_6d_to_matrix(hand[:, 9:HAND_DIM].reshape(-1, NUM_JOINTS - 1, 6))
        trace = local[..., 0, 0] + local[..., 1, 1] + local[..., 2, 2]
        speed = np.linalg.norm(w_v, axis=1)
        cols += [speed, np.linalg.norm(w_v - o_v, axis=1),
                 np.linalg.norm(w_t - o_t, axis=1), w_t[:, 2],
                 np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)).mean(1),
                 still_run_seconds(speed, fps)]
    return np.stack(cols, 1)


def step_motion(frames: np.ndarray, fps: float, num_steps: int,
                frames_per_step: int = 4) -> np.ndarray:
    """(num_steps, frames_per_step * FRAME_FEATURES) motion of each token step.

    Step ``i`` covers frames ``[i * frames_per_step, (i + 1) * frames_per_step)``; frames
    past the end repeat the last one (the tokenizer pads the same way).
    """
    per_frame = frame_motion(frames, fps)
    idx = np.minimum(np.arange(int(num_steps) * frames_per_step), len(per_frame) - 1)
    return per_frame[idx].reshape(int(num_steps), -1).astype(np.float32)


def write_corpus_motion(corpus_dir: str, tokens_dir: str, progress: bool = True) -> str:
    """Write ``motion.npz`` (the step motion of every sequence) into a token corpus.

    The sequences are read from ``corpus_dir``, the corpus the token corpus was made
    from, in the token corpus' order; each must have as many steps as its codes.
    """
    from ...core.progress import progress_bar
    from ...data.corpus_io import CorpusReader
    from .data import load_token_corpus
    seqs, header = load_token_corpus(tokens_dir)
    if not seqs:
        raise InvalidInput(f"{tokens_dir} holds no sequences", "data")
    down = int(header.get("downsample", 4))
    reader = CorpusReader(corpus_dir)
    known = set(reader.ids())
    parts = []
    for s in progress_bar(seqs, desc="step motion", unit="seq", enabled=progress):
        if s.seq_id not in known:
            raise InvalidInput(f"{corpus_dir} has no sequence {s.seq_id} of {tokens_dir}",
                               "data")
        seq = reader.get(s.seq_id)
        if -(-seq.num_frames // down) != len(s.codes):
            raise InvalidInput(f"{s.seq_id}: {seq.num_frames} frames in {corpus_dir} do not "
                               f"make its {len(s.codes)} token steps", "data")
        parts.append(step_motion(seq.features(), seq.fps, len(s.codes), down))
    path = os.path.join(tokens_dir, MOTION_NPZ)
    np.savez(path, motion=np.concatenate(parts).astype(np.float16),
             ids=np.asarray([s.seq_id for s in seqs]))
    return path


def load_corpus_motion(tokens_dir: str, seqs: Sequence) -> List[np.ndarray]:
    """Step motion of every sequence of the token corpus ``tokens_dir``, in order.

    ``seqs``: all its sequences, as :func:`~.data.load_token_corpus` returns them (every
    split).
    """
    path = os.path.join(tokens_dir, MOTION_NPZ)
    try:
        with np.load(path, allow_pickle=False) as z:
            motion, ids = z["motion"].astype(np.float32), [str(i) for i in z["ids"]]
    except (OSError, KeyError, ValueError) as exc:
        raise InvalidInput(f"cannot read {path} (made from the corpus by `hoigpt train "
                           f"clause-reader --data CORPUS`): {exc}", "data") from exc
    if [s.seq_id for s in seqs] != ids:
        raise InvalidInput(f"{path} does not list the sequences of {tokens_dir}", "data")
    ends = np.cumsum([len(s.codes) for s in seqs])
    if not len(ends) or ends[-1] != len(motion):
        raise InvalidInput(f"{path} has {len(motion)} steps, the tokens "
                           f"{ends[-1] if len(ends) else 0}", "data")
    return np.split(motion, ends[:-1])
