"""The tokenizer's invertible feature transform and per-dimension normalisation.

Raw frame features are the 208-d layout of :mod:`hoigpt_ros.core.sequence`. Before
they reach the networks they are transformed (and the decoder output is transformed
back, exactly):

0. *Placement canonicalisation* (``placement: true`` models, HumanML3D-style first-frame
   canonicalisation): the whole sequence is moved so that the object's first-frame
   position lies over the origin and its first-frame heading (yaw about the world z
   axis) is zero; z (the height above the table) is kept. The removed *placement*
   ``(x0, y0, yaw0)`` (m, m, rad) is returned separately: the networks receive it as a
   condition (:meth:`Normalizer.placement_condition`) and decoding needs it back, as it
   needs the object's point cloud. It frees the tokens from encoding where on the table
   the object stands; on the procedural corpus, whose move targets are world-anchored,
   it did not pay off in a short trial (NOTES.md), so the default models are world-frame.
1. *Hand translation relative to the object*: each wrist translation becomes
   ``t_hand - t_object`` (world axes). Hands that hold an object then move with
   almost constant features, which a small codebook learns much more easily than
   absolute positions. The inverse adds the (decoded) object translation back, so
   the tokens alone still determine the absolute motion. The object translation
   itself stays absolute (world frame): an LM that generates tokens from text has
   no other source for where the object is.
2. *Left hand mirrored into the right-hand frame* (one hand codebook for both
   hands). The hand model's left hand is its right hand reflected by
   ``M = diag(1, -1, 1)`` in the hand frame; the world is reflected by ``W``:
   ``t -> W t``, wrist ``R -> W R M``, finger joints ``r -> M r M``. On the 6D code
   ``[c0 | c1]`` every part is a sign flip (``c0 -> W c0``, ``c1 -> -W c1`` for the
   wrist), so the map is its own inverse. ``W = diag(-1, 1, 1)`` (``sagittal``, the
   default) reflects across the body's plane of symmetry (world x is the left-right
   axis, REP 103 y points from the body to the table): a left hand at rest or
   grasping from the left maps onto a right hand at rest or grasping from the right,
   so both hands share one distribution. ``W = M`` (``xz``) is the transform of
   checkpoints written before normalisation version 3; there, resting left hands
   landed ~0.7 m from resting right hands in the shared space, and the decoder's
   left hands were pulled towards the right's (NOTES.md).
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
from typing import Any, Dict, Iterable, Optional, Tuple

import numpy as np

from ..core.errors import HOIError, InvalidInput
from ..core.sequence import FRAME_DIM, HAND_DIM, OBJECT_DIM

from ..core.array_backend import is_tensor as _is_torch, torch

Array = Any
STATS_FILE = "normalization.json"
STATS_VERSION = 3    # 3: the mirror is recorded (``sagittal`` by default); 1-2 were ``xz``
MIN_STD = 1e-2  # floor: near-constant dimensions (e.g. unused 6D entries) must not blow up

_HAND_FRAME = np.array([1.0, -1.0, 1.0])  # M: the hand model's left/right reflection
_WORLD = {"sagittal": np.array([-1.0, 1.0, 1.0]), "xz": _HAND_FRAME}  # W per transform
MIRRORS = tuple(_WORLD)
LEGACY_MIRROR = "xz"


def _mirror_signs(w: np.ndarray) -> np.ndarray:
    fingers = np.tile(np.concatenate([_HAND_FRAME, -_HAND_FRAME]), 15)
    wrist = np.concatenate([w * _HAND_FRAME[0], w * _HAND_FRAME[1]])  # W R M, column-wise
    return np.concatenate([w, wrist, fingers])


_SIGNS = {name: _mirror_signs(w) for name, w in _WORLD.items()}  # built once: hot path


def hand_mirror_signs(mirror: str = "sagittal") -> np.ndarray:
    """Sign vector (99,) of the left <-> right hand map with world reflection ``mirror``."""
    if mirror not in _SIGNS:
        raise InvalidInput(f"unknown mirror '{mirror}' (one of {', '.join(MIRRORS)})",
                           "mirror")
    return _SIGNS[mirror]


def _const(values: np.ndarray, like: Array) -> Array:
    """``values`` as the same kind (and dtype/device) of array as ``like``."""
    if _is_torch(like):
        return torch.as_tensor(values, dtype=like.dtype, device=like.device)
    return np.asarray(values, dtype=like.dtype)


def _cat(parts: list, like: Array) -> Array:
    if _is_torch(like):
        return torch.cat(parts, dim=-1)
    return np.concatenate(parts, axis=-1)


def mirror_hand(feat: Array, mirror: str = "sagittal") -> Array:
    """Map (..., 99) left-hand features into the right-hand frame (an involution).

    ``mirror`` names the world reflection (module docstring). With ``xz`` it is the
    map of ``hoigpt_ros.core.hand.mirror_hand_feature``; written as a sign vector so
    that it runs on numpy and torch alike. The unit tests check it against the hand FK.
    """
    return feat * _const(hand_mirror_signs(mirror), feat)


def _with_translation(hand: Array, trans: Array) -> Array:
    return _cat([trans, hand[..., 3:]], hand)


def _stack(parts: list, like: Array) -> Array:
    if _is_torch(like):
        return torch.stack(parts, dim=-1)
    return np.stack(parts, axis=-1)


def placement_of(frames: Array) -> Array:
    """Object placement ``(x0, y0, yaw0)`` (m, m, rad) of raw (..., T, 208) frames.

    From the first frame's object translation and the heading of its rotation's first
    column (``atan2`` of its x-y part).
    """
    obj0 = frames[..., 0, 2 * HAND_DIM:FRAME_DIM]
    atan2 = torch.atan2 if _is_torch(frames) else np.arctan2
    return _stack([obj0[..., 0], obj0[..., 1], atan2(obj0[..., 4], obj0[..., 3])], frames)


def heading_free(placement: Array, keep_yaw: bool = False) -> Array:
    """``placement`` with its heading zeroed (translation-only canonicalisation).

    ``keep_yaw`` True returns it unchanged (models that also canonicalise the heading).
    """
    if keep_yaw:
        return placement
    return _cat([placement[..., :2], 0.0 * placement[..., 2:3]], placement)


def _cos_sin(angle: Array) -> Tuple[Array, Array]:
    if _is_torch(angle):
        return torch.cos(angle), torch.sin(angle)
    return np.cos(angle), np.sin(angle)


def _turn(vec: Array, cos: Array, sin: Array) -> Array:
    """Rotate (..., 3) vectors about z by the angle whose cos/sin are given (..., 1)."""
    x, y = vec[..., 0:1], vec[..., 1:2]
    return _cat([cos * x - sin * y, sin * x + cos * y, vec[..., 2:3]], vec)


def _move(frames: Array, placement: Array, inverse: bool) -> Array:
    """World <-> placement frame for raw (..., T, 208) frames and (..., 3) placements."""
    p = placement[..., None, :]  # broadcast over the time axis
    cos, sin = _cos_sin(p[..., 2:3])
    shift = _cat([p[..., :2], 0.0 * p[..., 2:3]], p)
    sin = sin if inverse else -sin
    parts = []
    for start in (0, HAND_DIM, 2 * HAND_DIM):  # each block: translation, then a 6D root
        t = frames[..., start:start + 3]
        t = _turn(t, cos, sin) + shift if inverse else _turn(t - shift, cos, sin)
        c0 = _turn(frames[..., start + 3:start + 6], cos, sin)
        c1 = _turn(frames[..., start + 6:start + 9], cos, sin)
        end = start + (HAND_DIM if start < 2 * HAND_DIM else OBJECT_DIM)
        parts += [t, c0, c1, frames[..., start + 9:end]]
    return _cat(parts, frames)


def to_model_space(frames: Array, placement: Array = None, mirror: str = "sagittal"
                   ) -> Tuple[Array, Array, Array]:
    """Raw (..., 208) features -> (left, right, object) before normalisation.

    With ``placement`` (..., 3) the (..., T, 208) frames are first moved into that
    placement's frame (see the module docstring). ``left`` is mirrored into the
    right-hand frame (world reflection ``mirror``); both hands carry their wrist
    translation relative to the object's translation.
    """
    if placement is not None:
        frames = _move(frames, placement, inverse=False)
    obj = frames[..., 2 * HAND_DIM:FRAME_DIM]
    obj_t = obj[..., :3]
    left = frames[..., :HAND_DIM]
    right = frames[..., HAND_DIM:2 * HAND_DIM]
    left = mirror_hand(_with_translation(left, left[..., :3] - obj_t), mirror)
    right = _with_translation(right, right[..., :3] - obj_t)
    return left, right, obj


def from_model_space(left: Array, right: Array, obj: Array, placement: Array = None,
                     mirror: str = "sagittal") -> Array:
    """Exact inverse of :func:`to_model_space`: -> raw (..., 208) features."""
    obj_t = obj[..., :3]
    left = mirror_hand(left, mirror)
    left = _with_translation(left, left[..., :3] + obj_t)
    right = _with_translation(right, right[..., :3] + obj_t)
    frames = _cat([left, right, obj], left)
    return frames if placement is None else _move(frames, placement, inverse=True)


PLACEMENT_DIM = 3   # (x0, y0, yaw0)
CONDITION_DIM = 4   # (x0, y0) normalised, cos yaw0, sin yaw0


@dataclass
class Normalizer:
    """Per-dimension mean/std of the model-space hand (99) and object (10) features.

    ``placement_mean``/``placement_std`` (x0, y0) are set for placement-canonical models
    (``placement`` true); for the others they stay None and placements are ignored.
    """

    hand_mean: np.ndarray
    hand_std: np.ndarray
    object_mean: np.ndarray
    object_std: np.ndarray
    placement_mean: Optional[np.ndarray] = None
    placement_std: Optional[np.ndarray] = None
    mirror: str = "sagittal"
    placement_yaw: bool = True  # False: only (x0, y0) is removed, the heading stays

    @property
    def placement(self) -> bool:
        """Whether sequences are placement-canonicalised (and the model conditioned)."""
        return self.placement_mean is not None

    @classmethod
    def identity(cls, placement: bool = False, placement_yaw: bool = True) -> "Normalizer":
        """Zero mean, unit std (used before statistics exist)."""
        extra = (np.zeros(2), np.ones(2)) if placement else (None, None)
        return cls(np.zeros(HAND_DIM), np.ones(HAND_DIM), np.zeros(OBJECT_DIM),
                   np.ones(OBJECT_DIM), *extra, placement_yaw=placement_yaw)

    @classmethod
    def fit(cls, frame_arrays: Iterable[np.ndarray], placement: bool = False,
            mirror: str = "sagittal", placement_yaw: bool = True) -> "Normalizer":
        """Statistics over raw (T, 208) arrays (the training split)."""
        hands, objs, places = [], [], []
        for frames in frame_arrays:
            frames = np.asarray(frames, dtype=np.float64)
            place = (heading_free(placement_of(frames), placement_yaw)
                     if placement else None)
            left, right, obj = to_model_space(frames, place, mirror)
            hands += [left, right]
            objs.append(obj)
            if placement:
                places.append(place[:2])
        if not objs:
            raise InvalidInput("no training frames to compute statistics from", "data")
        hand = np.concatenate(hands, axis=0)
        obj = np.concatenate(objs, axis=0)
        extra = ((np.mean(places, axis=0), np.maximum(np.std(places, axis=0), MIN_STD))
                 if placement else (None, None))
        return cls(hand.mean(0), np.maximum(hand.std(0), MIN_STD), obj.mean(0),
                   np.maximum(obj.std(0), MIN_STD), *extra, mirror=mirror,
                   placement_yaw=placement_yaw)

    def default_placement(self) -> np.ndarray:
        """Return the training mean position with heading 0 (where generated objects stand)."""
        if not self.placement:
            return np.zeros(PLACEMENT_DIM)
        return np.array([self.placement_mean[0], self.placement_mean[1], 0.0])

    def _placement(self, frames: Array, placement: Optional[Array]) -> Optional[Array]:
        if not self.placement:
            return None
        place = placement_of(frames) if placement is None else placement
        return heading_free(place, self.placement_yaw)

    def placement_condition(self, placement: Array) -> Array:
        """(..., 3) placements -> (..., 4) network condition (zeros for other models)."""
        if not self.placement:
            return 0.0 * _cat([placement, placement[..., :1]], placement)
        placement = heading_free(placement, self.placement_yaw)
        pm, ps = _const(self.placement_mean, placement), _const(self.placement_std, placement)
        cos, sin = _cos_sin(placement[..., 2:3])
        return _cat([(placement[..., :2] - pm) / ps, cos, sin], placement)

    def normalize(self, frames: Array, placement: Optional[Array] = None
                  ) -> Tuple[Array, Array, Array]:
        """Raw (..., T, 208) -> normalised model-space (left, right, object).

        ``placement`` (..., 3) defaults to the frames' own (:func:`placement_of`); a
        window cut from a longer sequence must pass its sequence's placement.
        """
        left, right, obj = to_model_space(frames, self._placement(frames, placement),
                                          self.mirror)
        hm, hs = _const(self.hand_mean, frames), _const(self.hand_std, frames)
        om, os_ = _const(self.object_mean, frames), _const(self.object_std, frames)
        return (left - hm) / hs, (right - hm) / hs, (obj - om) / os_

    def denormalize(self, left: Array, right: Array, obj: Array,
                    placement: Optional[Array] = None) -> Array:
        """Normalised model-space (left, right, object) -> raw (..., T, 208).

        ``placement`` None uses :meth:`default_placement`.
        """
        hm, hs = _const(self.hand_mean, left), _const(self.hand_std, left)
        om, os_ = _const(self.object_mean, obj), _const(self.object_std, obj)
        if self.placement and placement is None:
            placement = _const(self.default_placement(), obj)
        if self.placement:
            placement = heading_free(placement, self.placement_yaw)
        return from_model_space(left * hs + hm, right * hs + hm, obj * os_ + om,
                                placement if self.placement else None, self.mirror)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready dictionary (with the transform it belongs to)."""
        transform = "hand_relative_to_object+left_mirrored"
        if self.mirror != LEGACY_MIRROR:
            transform += "_" + self.mirror
        doc = dict(transform=transform, version=STATS_VERSION, mirror=self.mirror,
                   hand_mean=self.hand_mean.tolist(), hand_std=self.hand_std.tolist(),
                   object_mean=self.object_mean.tolist(),
                   object_std=self.object_std.tolist())
        if self.placement:
            doc.update(transform="placement+" + doc["transform"],
                       placement_mean=self.placement_mean.tolist(),
                       placement_std=self.placement_std.tolist(),
                       placement_yaw=bool(self.placement_yaw))
        return doc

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
        if not isinstance(data, dict):
            raise HOIError(f"{path} must hold a JSON object", STATS_FILE)
        arrays = {}
        keys = [("hand_mean", HAND_DIM), ("hand_std", HAND_DIM),
                ("object_mean", OBJECT_DIM), ("object_std", OBJECT_DIM)]
        if str(data.get("transform", "")).startswith("placement+"):
            keys += [("placement_mean", 2), ("placement_std", 2)]
        for key, dim in keys:
            arr = np.asarray(data.get(key, []), dtype=np.float64)
            if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
                raise HOIError(f"{path}: '{key}' must be {dim} finite numbers, "
                               f"got shape {arr.shape}", f"{STATS_FILE}:{key}")
            arrays[key] = arr
        if any(np.any(v <= 0) for k, v in arrays.items() if k.endswith("_std")):
            raise HOIError(f"{path}: standard deviations must be > 0", STATS_FILE)
        mirror = data.get("mirror", LEGACY_MIRROR)  # files before version 3 have none
        if mirror not in MIRRORS:
            raise HOIError(f"{path}: unknown 'mirror' {mirror!r} (one of "
                           f"{', '.join(MIRRORS)})", f"{STATS_FILE}:mirror")
        placement_yaw = data.get("placement_yaw", True)  # files before it: heading too
        if not isinstance(placement_yaw, bool):
            raise HOIError(f"{path}: 'placement_yaw' must be true or false, got "
                           f"{placement_yaw!r}", f"{STATS_FILE}:placement_yaw")
        return cls(**arrays, mirror=mirror, placement_yaw=placement_yaw)
