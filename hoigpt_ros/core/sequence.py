"""The HOI sequence type and its 208-d per-frame feature layout.

Frame feature (README, "The HOI representation"): ``[left 0:99 | right 99:198 | object 198:208]``.
Per hand 99 = wrist translation (3, metres, world frame) + 16 joint rotations as 6D
(joint 0: global wrist orientation; 1-15: local finger rotations in MANO order).
Object 10 = translation (3, metres) + 6D rotation (6) + articulation angle (1, rad).
World frame is z-up with the table plane at z = 0 (REP 103).
"""

from __future__ import annotations

import copy
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import InvalidInput
from . import rotations as rot

HAND_DIM = 99
OBJECT_DIM = 10
FRAME_DIM = 2 * HAND_DIM + OBJECT_DIM  # 208
NUM_JOINTS = 16
LEFT = slice(0, HAND_DIM)
RIGHT = slice(HAND_DIM, 2 * HAND_DIM)
OBJECT = slice(2 * HAND_DIM, FRAME_DIM)
ARTICULATION = OBJECT_DIM - 1  # column of the angle in an object block (t 3, 6D 6, angle 1)
HAND_SIDES = ("left", "right")
FORMAT_VERSION = 1


def acting_sides(hands: Optional[str]) -> Tuple[str, ...]:
    """Return the hand sides a plan acts with: "left" or "right" alone; None, "both": both."""
    return (hands,) if hands in HAND_SIDES else HAND_SIDES


def labelled_contact(seq: "HOISequence", sides: Sequence[str] = HAND_SIDES) -> np.ndarray:
    """(T,) bool: some hand of ``sides`` ("left"/"right") is labelled in contact."""
    columns = [HAND_SIDES.index(side) for side in sides]
    contact = np.asarray(seq.contact, bool).reshape(seq.num_frames, len(HAND_SIDES))
    return contact[:, columns].any(axis=1)


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D bool array (e.g. a per-frame mask)."""
    values = np.asarray(mask, bool).ravel()
    if not values.any():
        return 0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], values.astype(np.int8), [0]])))
    return int((edges[1::2] - edges[::2]).max())


def hand_feature(wrist_translation: np.ndarray, joint_rotmats: np.ndarray) -> np.ndarray:
    """Pack (T, 3) translations and (T, 16, 3, 3) rotations into (T, 99) features."""
    t = np.asarray(wrist_translation, dtype=np.float64)
    d6 = rot.matrix_to_rotation_6d(np.asarray(joint_rotmats, dtype=np.float64))
    return np.concatenate([t, d6.reshape(t.shape[0], NUM_JOINTS * 6)], axis=-1)


def split_hand_feature(feat: np.ndarray):
    """Unpack (..., 99) into translation (..., 3) and rotation matrices (..., 16, 3, 3)."""
    trans = feat[..., :3]
    d6 = feat[..., 3:].reshape(*feat.shape[:-1], NUM_JOINTS, 6)
    return trans, rot.rotation_6d_to_matrix(d6)


def object_feature(translation: np.ndarray, rotmat: np.ndarray,
                   articulation: np.ndarray) -> np.ndarray:
    """Pack (T, 3), (T, 3, 3), (T,) into (T, 10)."""
    t = np.asarray(translation, dtype=np.float64)
    d6 = rot.matrix_to_rotation_6d(np.asarray(rotmat, dtype=np.float64))
    art = np.asarray(articulation, dtype=np.float64).reshape(-1, 1)
    return np.concatenate([t, d6, art], axis=-1)


def split_object_feature(feat: np.ndarray):
    """Unpack (..., 10) into translation, rotation matrix and articulation."""
    return feat[..., :3], rot.rotation_6d_to_matrix(feat[..., 3:9]), feat[..., ARTICULATION]


@dataclass
class HOISequence:
    """A two-hand + one-object interaction sequence.

    ``left``/``right`` are (T, 99), ``object`` is (T, 10); ``contact`` is (T, 2) bool
    (left, right) hand-object contact; ``time`` is (T,) seconds from the first frame.
    ``object_points``/``object_normals`` are optional (N, 3) canonical-frame surface
    samples of the object (the tokenizer's PointNet input).
    """

    left: np.ndarray
    right: np.ndarray
    object: np.ndarray
    fps: float = 30.0
    object_id: str = ""
    captions: List[str] = field(default_factory=list)
    contact: Optional[np.ndarray] = None
    time: Optional[np.ndarray] = None
    hand_scale: np.ndarray = field(default_factory=lambda: np.ones(2))
    hand_shape: np.ndarray = field(default_factory=lambda: np.zeros((2, 10)))
    object_points: Optional[np.ndarray] = None
    object_normals: Optional[np.ndarray] = None
    meta: Dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.left = np.asarray(self.left, dtype=np.float32)
        self.right = np.asarray(self.right, dtype=np.float32)
        self.object = np.asarray(self.object, dtype=np.float32)
        n = self.left.shape[0] if self.left.ndim else 0
        if self.contact is None:
            self.contact = np.zeros((n, 2), dtype=bool)
        self.contact = np.asarray(self.contact, dtype=bool)
        if self.time is None:
            self.time = np.arange(n, dtype=np.float64) / float(self.fps or 1.0)
        self.time = np.asarray(self.time, dtype=np.float64)
        self.hand_scale = np.asarray(self.hand_scale, dtype=np.float32)
        self.hand_shape = np.asarray(self.hand_shape, dtype=np.float32)
        if self.object_points is not None:
            self.object_points = np.asarray(self.object_points, dtype=np.float32)
        if self.object_normals is not None:
            self.object_normals = np.asarray(self.object_normals, dtype=np.float32)
        self.captions = list(self.captions)

    # ------------------------------------------------------------------ layout
    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.left.shape[0])

    @property
    def duration(self) -> float:
        """Duration in seconds (T / fps)."""
        return self.num_frames / float(self.fps)

    def features(self) -> np.ndarray:
        """Return the (T, 208) frame features."""
        return np.concatenate([self.left, self.right, self.object], axis=-1)

    @classmethod
    def from_features(cls, feats: np.ndarray, **kwargs: Any) -> "HOISequence":
        """Build a sequence from (T, 208) features and the remaining fields."""
        feats = np.asarray(feats)
        if feats.ndim != 2 or feats.shape[1] != FRAME_DIM:
            raise InvalidInput(f"expected shape (T, {FRAME_DIM}), got {feats.shape}",
                               "features")
        return cls(left=feats[:, LEFT], right=feats[:, RIGHT], object=feats[:, OBJECT],
                   **kwargs)

    def hand(self, side: str) -> np.ndarray:
        """Return the (T, 99) features of ``side`` ('left' or 'right')."""
        if side not in HAND_SIDES:
            raise InvalidInput(f"must be 'left' or 'right', got {side!r}", "side")
        return self.left if side == "left" else self.right

    def active_side(self) -> str:
        """Return the hand(s) that touch the object: ``left``, ``right`` or ``both``.

        ``right`` when no hand touches it (a sequence of approaches, say).
        """
        touched = self.contact.any(axis=0)
        if touched.all():
            return "both"
        return "left" if touched[0] else "right"

    def slice(self, start: int, stop: int) -> "HOISequence":
        """Frames ``[start, stop)`` as a new sequence (time re-based to 0).

        Its arrays are copies: writing into the slice leaves this sequence alone.
        """
        t = self.time[start:stop]
        return HOISequence(
            left=self.left[start:stop].copy(), right=self.right[start:stop].copy(),
            object=self.object[start:stop].copy(), fps=self.fps, object_id=self.object_id,
            captions=list(self.captions), contact=self.contact[start:stop].copy(),
            time=t - (t[0] if len(t) else 0.0), hand_scale=self.hand_scale.copy(),
            hand_shape=self.hand_shape.copy(), object_points=_copy(self.object_points),
            object_normals=_copy(self.object_normals), meta=copy.deepcopy(self.meta))

    # -------------------------------------------------------------- validation
    def validate(self) -> "HOISequence":
        """Check shapes, finiteness and timing; raise :class:`InvalidInput` naming the field."""
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InvalidInput(f"must be > 0, got {self.fps}", "fps")
        n = self.num_frames
        if self.left.ndim != 2 or n == 0:
            raise InvalidInput(f"must be (T, {HAND_DIM}) with T > 0, got {self.left.shape}",
                               "left")
        for name, arr, dim in (("left", self.left, HAND_DIM), ("right", self.right, HAND_DIM),
                               ("object", self.object, OBJECT_DIM)):
            if arr.shape != (n, dim):
                raise InvalidInput(f"must have shape ({n}, {dim}), got {arr.shape}", name)
            bad = ~np.isfinite(arr)
            if bad.any():
                frame, col = np.argwhere(bad)[0]
                raise InvalidInput(f"non-finite value at frame {frame}, column {col}", name)
        if self.contact.shape != (n, 2):
            raise InvalidInput(f"must have shape ({n}, 2), got {self.contact.shape}",
                               "contact")
        if self.time.shape != (n,):
            raise InvalidInput(f"must have shape ({n},), got {self.time.shape}", "time")
        if not np.all(np.isfinite(self.time)):
            raise InvalidInput("non-finite timestamp", "time")
        if n > 1 and np.any(np.diff(self.time) <= 0):
            i = int(np.argmax(np.diff(self.time) <= 0))
            raise InvalidInput(f"must increase strictly; frame {i + 1} is not after {i}",
                               "time")
        if self.hand_scale.shape != (2,) or np.any(self.hand_scale <= 0):
            raise InvalidInput(f"must be 2 positive numbers, got {self.hand_scale}",
                               "hand_scale")
        if self.object_points is not None:
            p = self.object_points
            if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
                raise InvalidInput(f"must be finite (N, 3), got {p.shape}", "object_points")
        return self

    # ---------------------------------------------------------------- save/load
    def save(self, path: str) -> str:
        """Write the sequence to ``path`` (``.npz``); returns the path written."""
        arrays = dict(left=self.left, right=self.right, object=self.object,
                      contact=self.contact, time=self.time, hand_scale=self.hand_scale,
                      hand_shape=self.hand_shape, fps=np.float64(self.fps))
        if self.object_points is not None:
            arrays["object_points"] = self.object_points
        if self.object_normals is not None:
            arrays["object_normals"] = self.object_normals
        header = dict(format_version=FORMAT_VERSION, object_id=self.object_id,
                      captions=self.captions, meta=self.meta)
        arrays["header_json"] = np.array(json.dumps(header))
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        np.savez_compressed(path, **arrays)
        return path if path.endswith(".npz") else path + ".npz"

    @classmethod
    def load(cls, path: str) -> "HOISequence":
        """Read a sequence written by :meth:`save`; errors name the file and the key."""
        if not os.path.exists(path):
            raise InvalidInput(f"no such file: {path}", "path")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except Exception as exc:  # zipfile/np errors on a corrupt file
            raise InvalidInput(f"cannot read {path}: {exc}", "path") from exc
        for key in ("left", "right", "object", "header_json"):
            if key not in data:
                raise InvalidInput(f"{path} has no array '{key}'", key)
        header = json.loads(str(data["header_json"]))
        return cls(left=data["left"], right=data["right"], object=data["object"],
                   fps=float(data.get("fps", 30.0)), object_id=header.get("object_id", ""),
                   captions=header.get("captions", []), contact=data.get("contact"),
                   time=data.get("time"), hand_scale=data.get("hand_scale", np.ones(2)),
                   hand_shape=data.get("hand_shape", np.zeros((2, 10))),
                   object_points=data.get("object_points"),
                   object_normals=data.get("object_normals"),
                   meta=header.get("meta", {}))

    def copy(self) -> "HOISequence":
        """Return a deep copy."""
        return self.slice(0, self.num_frames)


def _copy(arr: Optional[np.ndarray]) -> Optional[np.ndarray]:
    return None if arr is None else arr.copy()


def rest_sequence(num_frames: int, fps: float = 30.0, object_id: str = "") -> HOISequence:
    """Make a sequence of identity rotations and zero translations (a template)."""
    hand = np.zeros((num_frames, HAND_DIM))
    hand[:, 3:] = np.tile(rot.identity_6d(), NUM_JOINTS)
    obj = np.zeros((num_frames, OBJECT_DIM))
    obj[:, 3:9] = rot.identity_6d()
    return HOISequence(left=hand.copy(), right=hand.copy(), object=obj, fps=fps,
                       object_id=object_id)
