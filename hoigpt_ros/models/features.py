"""The tokenizer's invertible feature transform and per-dimension normalisation.

Raw frame features are the 208-d layout of :mod:`hoigpt_ros.core.sequence`. Before
they reach the networks they are transformed (and the decoder output is transformed
back, exactly):

1. *Hand translation relative to the object*: each wrist translation becomes
   ``t_hand - t_object`` (world axes). Hands that hold an object then move with
   almost constant features, which a small codebook learns much more easily than
   absolute positions. The inverse adds the (decoded) object translation back, so
   the tokens alone still determine the absolute motion. The object translation
   itself stays absolute (world frame): an LM that generates tokens from text has
   no other source for where the object is.
2. *Left hand mirrored into the right-hand frame* (one hand codebook for both
   hands): ``t -> M t`` and ``R -> M R M`` with ``M = diag(1, -1, 1)``. On the 6D
   code ``[c0 | c1]`` this is a sign flip, ``c0 -> M c0`` and ``c1 -> -M c1``; the
   map is its own inverse.
3. *Per-dimension normalisation* ``(x - mean) / std`` with statistics computed on
   the training split (both hands pooled after mirroring) and stored with the
   checkpoint in ``normalization.json``.

Every function works on numpy arrays and torch tensors alike (torch stays
differentiable; the geometric losses need the raw features of the decoder output).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Tuple

import numpy as np

from ..core.errors import HOIError, InvalidInput
from ..core.sequence import FRAME_DIM, HAND_DIM, OBJECT_DIM

try:  # torch is needed for training; the onnxruntime path runs without it
    import torch
except ImportError:  # pragma: no cover
    torch = None

Array = Any
STATS_FILE = "normalization.json"
MIN_STD = 1e-2  # floor: near-constant dimensions (e.g. unused 6D entries) must not blow up

_MIRROR_TRANSLATION = np.array([1.0, -1.0, 1.0])
_MIRROR_6D = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
HAND_MIRROR_SIGNS = np.concatenate([_MIRROR_TRANSLATION, np.tile(_MIRROR_6D, 16)])


def _is_torch(x: Array) -> bool:
    return torch is not None and isinstance(x, torch.Tensor)


def _const(values: np.ndarray, like: Array) -> Array:
    """``values`` as the same kind (and dtype/device) of array as ``like``."""
    if _is_torch(like):
        return torch.as_tensor(values, dtype=like.dtype, device=like.device)
    return np.asarray(values, dtype=like.dtype)


def _cat(parts: list, like: Array) -> Array:
    if _is_torch(like):
        return torch.cat(parts, dim=-1)
    return np.concatenate(parts, axis=-1)


def mirror_hand(feat: Array) -> Array:
    """Mirror (..., 99) hand features across the x-z plane (an involution).

    Same map as ``hoigpt_ros.core.hand.mirror_hand_feature`` (``t -> M t``,
    ``R -> M R M``); written as a sign vector so that it exports to ONNX and runs on
    numpy and torch alike. The unit tests check both agree.
    """
    return feat * _const(HAND_MIRROR_SIGNS, feat)


def _with_translation(hand: Array, trans: Array) -> Array:
    return _cat([trans, hand[..., 3:]], hand)


def to_model_space(frames: Array) -> Tuple[Array, Array, Array]:
    """Raw (..., 208) features -> (left, right, object) before normalisation.

    ``left`` is mirrored into the right-hand frame; both hands carry their wrist
    translation relative to the object's translation.
    """
    obj = frames[..., 2 * HAND_DIM:FRAME_DIM]
    obj_t = obj[..., :3]
    left = frames[..., :HAND_DIM]
    right = frames[..., HAND_DIM:2 * HAND_DIM]
    left = mirror_hand(_with_translation(left, left[..., :3] - obj_t))
    right = _with_translation(right, right[..., :3] - obj_t)
    return left, right, obj


def from_model_space(left: Array, right: Array, obj: Array) -> Array:
    """Exact inverse of :func:`to_model_space`: -> raw (..., 208) features."""
    obj_t = obj[..., :3]
    left = mirror_hand(left)
    left = _with_translation(left, left[..., :3] + obj_t)
    right = _with_translation(right, right[..., :3] + obj_t)
    return _cat([left, right, obj], left)


@dataclass
class Normalizer:
    """Per-dimension mean/std of the model-space hand (99) and object (10) features."""

    hand_mean: np.ndarray
    hand_std: np.ndarray
    object_mean: np.ndarray
    object_std: np.ndarray

    @classmethod
    def identity(cls) -> "Normalizer":
        """Zero mean, unit std (used before statistics exist)."""
        return cls(np.zeros(HAND_DIM), np.ones(HAND_DIM), np.zeros(OBJECT_DIM),
                   np.ones(OBJECT_DIM))

    @classmethod
    def fit(cls, frame_arrays: Iterable[np.ndarray]) -> "Normalizer":
        """Statistics over raw (T, 208) arrays (the training split)."""
        hands, objs = [], []
        for frames in frame_arrays:
            left, right, obj = to_model_space(np.asarray(frames, dtype=np.float64))
            hands += [left, right]
            objs.append(obj)
        if not objs:
            raise InvalidInput("no training frames to compute statistics from", "data")
        hand = np.concatenate(hands, axis=0)
        obj = np.concatenate(objs, axis=0)
        return cls(hand.mean(0), np.maximum(hand.std(0), MIN_STD), obj.mean(0),
                   np.maximum(obj.std(0), MIN_STD))

    def normalize(self, frames: Array) -> Tuple[Array, Array, Array]:
        """Raw (..., 208) -> normalised model-space (left, right, object)."""
        left, right, obj = to_model_space(frames)
        hm, hs = _const(self.hand_mean, frames), _const(self.hand_std, frames)
        om, os_ = _const(self.object_mean, frames), _const(self.object_std, frames)
        return (left - hm) / hs, (right - hm) / hs, (obj - om) / os_

    def denormalize(self, left: Array, right: Array, obj: Array) -> Array:
        """Normalised model-space (left, right, object) -> raw (..., 208)."""
        hm, hs = _const(self.hand_mean, left), _const(self.hand_std, left)
        om, os_ = _const(self.object_mean, obj), _const(self.object_std, obj)
        return from_model_space(left * hs + hm, right * hs + hm, obj * os_ + om)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready dictionary (with the transform it belongs to)."""
        return dict(transform="hand_relative_to_object+left_mirrored", version=1,
                    hand_mean=self.hand_mean.tolist(), hand_std=self.hand_std.tolist(),
                    object_mean=self.object_mean.tolist(),
                    object_std=self.object_std.tolist())

    def save(self, directory: str) -> str:
        """Write ``normalization.json`` into ``directory``; returns its path."""
        path = os.path.join(directory, STATS_FILE)
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=1)
        return path

    @classmethod
    def load(cls, directory: str) -> "Normalizer":
        """Read ``normalization.json``; a missing, corrupt or mis-sized file raises HOIError."""
        path = os.path.join(directory, STATS_FILE)
        try:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError) as exc:
            raise HOIError(f"cannot read {path}: {exc}", STATS_FILE) from exc
        arrays = {}
        for key, dim in (("hand_mean", HAND_DIM), ("hand_std", HAND_DIM),
                         ("object_mean", OBJECT_DIM), ("object_std", OBJECT_DIM)):
            arr = np.asarray(data.get(key, []), dtype=np.float64)
            if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
                raise HOIError(f"{path}: '{key}' must be {dim} finite numbers, "
                               f"got shape {arr.shape}", f"{STATS_FILE}:{key}")
            arrays[key] = arr
        if np.any(arrays["hand_std"] <= 0) or np.any(arrays["object_std"] <= 0):
            raise HOIError(f"{path}: standard deviations must be > 0", STATS_FILE)
        return cls(**arrays)
