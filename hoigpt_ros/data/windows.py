"""Fixed-length feature windows over a corpus, as a torch ``Dataset``.

Each item is a dict of tensors:

* ``features`` (window, 208) float32 — frames ``[start, start + window)``; a sequence
  shorter than the window is padded by repeating its last frame,
* ``mask`` (window,) bool — True on real frames, False on padding,
* ``contact`` (window, 2) float32 — [left, right] contact labels (0 on padding),
* ``object_points`` / ``object_normals`` (num_points, 3) float32 — canonical-frame surface
  samples (zeros, with ``has_points`` False, when the sequence carries none),
* ``seq_index`` / ``start`` — where the window came from.

With ``mirror_left`` the left-hand slot holds the left hand mirrored into the right-hand
frame (the shared-codebook convention, README); the right hand is unchanged.
"""

from __future__ import annotations

import hashlib
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch.utils.data import Dataset

from ..core.errors import InvalidInput
from ..core import hand
from ..core.sequence import LEFT, HOISequence
from .corpus_io import SPLITS, CorpusReader


def mirror_hand_feature(feat: np.ndarray) -> np.ndarray:
    """Mirror (..., 99) hand features through the x-z plane (left <-> right hand frame)."""
    feat = np.asarray(feat)
    return np.asarray(hand.mirror_hand_feature(feat), dtype=feat.dtype)


def _resample_cloud(points: np.ndarray, count: int) -> np.ndarray:
    """Exactly ``count`` rows: truncate, or repeat with a fixed-seed draw."""
    if len(points) >= count:
        return points[:count]
    extra = np.random.default_rng(0).integers(0, len(points), count - len(points))
    return np.concatenate([points, points[extra]])


class WindowDataset(Dataset):
    """Sliding windows (``window`` frames every ``stride``) over a corpus split."""

    def __init__(self, source: Union[CorpusReader, str, Iterable[HOISequence]],
                 split: Optional[str] = "train", window: int = 64, stride: int = 16,
                 mirror_left: bool = False, num_points: int = 1024) -> None:
        if int(window) < 1:
            raise InvalidInput(f"must be >= 1, got {window}", "window")
        if int(stride) < 1:
            raise InvalidInput(f"must be >= 1, got {stride}", "stride")
        if split is not None and split not in SPLITS:
            raise InvalidInput(f"must be one of {SPLITS}, got {split!r}", "split")
        self.window, self.stride = int(window), int(stride)
        self.mirror_left, self.num_points = bool(mirror_left), int(num_points)
        self._features: List[np.ndarray] = []
        self._contact: List[np.ndarray] = []
        self._cloud_of: List[int] = []
        self._clouds: List[Tuple[np.ndarray, np.ndarray]] = []
        self._cloud_keys: Dict[str, int] = {}
        self.sequence_ids: List[str] = []
        for seq in self._sequences(source, split):
            self._add(seq)
        self.index: List[Tuple[int, int]] = []
        for i, feats in enumerate(self._features):
            self.index.extend((i, s) for s in window_starts(len(feats), self.window,
                                                            self.stride))

    @staticmethod
    def _sequences(source: Any, split: Optional[str]) -> Iterable[HOISequence]:
        if isinstance(source, str):
            source = CorpusReader(source)
        if isinstance(source, CorpusReader):
            return source.iter(split)
        return (s for s in source if split is None or s.meta.get("split", split) == split)

    def _add(self, seq: HOISequence) -> None:
        feats = seq.features().astype(np.float32)
        if self.mirror_left:
            feats[:, LEFT] = mirror_hand_feature(feats[:, LEFT])
        self._features.append(feats)
        self._contact.append(seq.contact.astype(np.float32))
        self.sequence_ids.append(str(seq.meta.get("id", len(self.sequence_ids))))
        self._cloud_of.append(self._cloud_index(seq))

    def _cloud_index(self, seq: HOISequence) -> int:
        if seq.object_points is None or len(seq.object_points) == 0:
            return -1
        pts = seq.object_points
        nrm = seq.object_normals if seq.object_normals is not None else np.zeros_like(pts)
        key = hashlib.sha1(pts.tobytes() + nrm.tobytes()).hexdigest()
        if key not in self._cloud_keys:  # many sequences share one object's cloud
            self._cloud_keys[key] = len(self._clouds)
            self._clouds.append((_resample_cloud(pts, self.num_points).astype(np.float32),
                                 _resample_cloud(nrm, self.num_points).astype(np.float32)))
        return self._cloud_keys[key]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, item: int) -> Dict[str, torch.Tensor]:
        if not -len(self) <= item < len(self):
            raise IndexError(item)
        seq_index, start = self.index[item]
        feats = self._features[seq_index][start:start + self.window]
        contact = self._contact[seq_index][start:start + self.window]
        real = len(feats)
        mask = np.zeros(self.window, dtype=bool)
        mask[:real] = True
        if real < self.window:
            feats = np.concatenate([feats, np.repeat(feats[-1:], self.window - real, 0)])
            contact = np.concatenate([contact, np.zeros((self.window - real, 2), np.float32)])
        k = self._cloud_of[seq_index]
        if k >= 0:
            points, normals = self._clouds[k]
        else:
            points = normals = np.zeros((self.num_points, 3), np.float32)
        return dict(features=torch.from_numpy(np.ascontiguousarray(feats)),
                    mask=torch.from_numpy(mask), contact=torch.from_numpy(contact),
                    object_points=torch.from_numpy(points),
                    object_normals=torch.from_numpy(normals),
                    has_points=torch.tensor(k >= 0), seq_index=torch.tensor(seq_index),
                    start=torch.tensor(start))

    def sequence_features(self, seq_index: int) -> np.ndarray:
        """Return the full (T, 208) features of sequence ``seq_index`` (after mirroring)."""
        return self._features[seq_index]

    @property
    def num_sequences(self) -> int:
        """How many sequences the windows come from."""
        return len(self._features)


def window_starts(num_frames: int, window: int, stride: int) -> Sequence[int]:
    """Start frames the dataset uses for a sequence of ``num_frames``."""
    last = max(0, int(num_frames) - int(window))
    starts = list(range(0, last + 1, int(stride)))
    if starts[-1] != last:
        starts.append(last)  # cover the tail of the sequence too
    return starts
