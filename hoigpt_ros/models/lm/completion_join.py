"""Join a completion to the frames it was given.

The language model completes HOI *codes*; the tokenizer then decodes the whole sequence,
given frames included, and its decoder reads the generated codes around them, so the
decoded given frames are not the given ones (at the boundary of a generated span they
were 1-30 cm off on corpus sequences) and the motion jumps where the given frames
resume. A completion keeps what it was given:

* the given frames are the input's own (:func:`join_to_given`);
* each generated span is moved, per feature, by the decoded-minus-given error at the
  given frames beside it: blended linearly between the errors at both ends when it has
  given frames on both sides (interpolation); with given frames on one side only
  (prediction) the error fades out over :data:`FADE_S` from the join, after which the
  model's own path goes on. The model's motion meets the given frames without a jump.

Rotations are moved in their 6D form and re-orthonormalised, as the linear-interpolation
baseline does.
"""

from __future__ import annotations

import numpy as np

from ...core.sequence import FRAME_DIM
from ..runtime import orthonormalize_rotations

FADE_S = 0.5  # s over which a one-sided join's error fades out


def _runs(mask: np.ndarray):
    """``(start, stop)`` of each run of True in a 1-D bool array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return zip(edges[::2], edges[1::2])


def join_to_given(given: np.ndarray, completed: np.ndarray, known: np.ndarray,
                  fps: float = 30.0) -> np.ndarray:
    """(T, 208) ``completed`` with the ``known`` frames of ``given`` and its spans joined.

    See the module docstring; ``fps`` times :data:`FADE_S` is the fade in frames. A
    completion with no given frame is returned unchanged.
    """
    fade = max(1.0, FADE_S * float(fps))
    given = np.asarray(given, np.float64)
    out = np.array(completed, np.float64)
    known = np.asarray(known, bool)
    if given.shape != out.shape or out.ndim != 2 or out.shape[1] != FRAME_DIM \
            or known.shape != (len(out),):
        raise ValueError(f"shapes differ: given {given.shape}, completed {out.shape}, "
                         f"known {known.shape}")
    if not known.any():
        return out
    error = out - given  # meaningful at the known frames only
    for a, b in _runs(~known):
        left = error[a - 1] if a > 0 else None
        right = error[b] if b < len(out) else None
        if left is not None and right is not None:
            w = ((np.arange(a, b) - (a - 1)) / (b - (a - 1)))[:, None]
            out[a:b] -= (1.0 - w) * left + w * right
        elif left is not None:  # a continuation: the error fades out after the join
            out[a:b] -= np.clip(1.0 - (np.arange(a, b) - (a - 1)) / fade, 0.0, 1.0)[:, None] \
                * left
        else:
            out[a:b] -= np.clip(1.0 - (b - np.arange(a, b)) / fade, 0.0, 1.0)[:, None] * right
    out[known] = given[known]
    return orthonormalize_rotations(out)
