"""Token streams, the language-model token layout and the tokenizer config (no torch).

See :mod:`hoigpt_ros.models.tokenizer` for the layout ``<HOI> H1L H1R O1 ... </HOI>``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..core.config import section_from_mapping
from ..core.errors import InvalidInput

DECOMPOSED_KEYS = ("hand_left", "hand_right", "object")
JOINT_KEYS = ("joint",)
ARCHITECTURES = ("decomposed", "joint")


@dataclass
class TokenizerConfig:
    """Model hyper-parameters (the ``model:`` section of a tokenizer YAML config)."""

    architecture: str = "decomposed"
    cross_condition: bool = True
    width: int = 128
    depth: int = 3
    dilation_growth: int = 3
    down_t: int = 2
    code_dim: int = 128
    hand_codes: int = 512
    object_codes: int = 512
    joint_codes: int = 512
    ema_mu: float = 0.99
    reset_threshold: float = 1.0
    pointnet_dim: int = 256
    pointnet_seed: int = 0
    num_points: int = 1024
    # Sequences canonicalised to the object's first-frame placement, which conditions
    # encoder and decoder (see features.py); False: world-frame features, no condition.
    placement: bool = False
    # With placement: also canonicalise the first-frame heading (yaw); False removes only
    # (x0, y0), so hands keep their world axes (and the left/right mirror symmetry).
    placement_yaw: bool = True
    # Residual blocks at the token rate in front of each decoder's up-sampling (see
    # layers.TemporalDecoder); they may be added to a trained model (--init-from).
    decoder_context: int = 0

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "TokenizerConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "model")
        cfg.validate()
        return cfg

    def validate(self) -> "TokenizerConfig":
        """Check every field; raise InvalidInput naming the field."""
        if self.architecture not in ARCHITECTURES:
            raise InvalidInput(f"must be one of {ARCHITECTURES}, got {self.architecture!r}",
                               "model.architecture")
        for name in ("width", "depth", "dilation_growth", "code_dim", "hand_codes",
                     "object_codes", "joint_codes", "pointnet_dim", "num_points"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise InvalidInput(f"must be a positive integer, got {value!r}",
                                   f"model.{name}")
        if (not isinstance(self.decoder_context, int) or isinstance(self.decoder_context, bool)
                or self.decoder_context < 0):
            raise InvalidInput(f"must be a non-negative integer, got {self.decoder_context!r}",
                               "model.decoder_context")
        if not isinstance(self.down_t, int) or not 0 <= self.down_t <= 5:
            raise InvalidInput(f"must be an integer in 0..5, got {self.down_t!r}",
                               "model.down_t")
        for name in ("placement", "placement_yaw", "cross_condition"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidInput(f"must be true or false, got {getattr(self, name)!r}",
                                   f"model.{name}")
        if not 0.0 < float(self.ema_mu) < 1.0:
            raise InvalidInput(f"must be in (0, 1), got {self.ema_mu}", "model.ema_mu")
        return self

    @property
    def downsample(self) -> int:
        """Frames per latent step (4 for ``down_t = 2``)."""
        return 2 ** self.down_t

    @property
    def token_keys(self) -> Tuple[str, ...]:
        """Names of the token streams this architecture produces."""
        return DECOMPOSED_KEYS if self.architecture == "decomposed" else JOINT_KEYS

    def to_dict(self) -> Dict[str, Any]:
        """Plain dictionary (YAML/JSON ready)."""
        return asdict(self)


def prepare_points(points: Optional[np.ndarray], normals: Optional[np.ndarray],
                   num_points: int) -> np.ndarray:
    """Canonical object points (+ normals) as the (num_points, 6) PointNet input.

    Same rule as :class:`hoigpt_ros.data.windows.WindowDataset` (so training and
    inference see the same cloud): the first ``num_points`` points, or all of them
    plus a fixed-seed draw when there are fewer. Missing normals become zeros.
    """
    if points is None:
        raise InvalidInput("the tokenizer needs the object's canonical point cloud",
                           "object_points")
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise InvalidInput(f"must be finite (N, 3) with N > 0, got {pts.shape}",
                           "object_points")
    nrm = np.zeros_like(pts) if normals is None else np.asarray(normals, dtype=np.float32)
    if nrm.shape != pts.shape or not np.all(np.isfinite(nrm)):
        raise InvalidInput(f"must be finite {pts.shape}, got {nrm.shape}", "object_normals")
    cloud = np.concatenate([pts, nrm], axis=-1)
    if len(cloud) >= num_points:
        return cloud[:num_points]
    extra = np.random.default_rng(0).integers(0, len(cloud), num_points - len(cloud))
    return np.concatenate([cloud, cloud[extra]])


@dataclass(frozen=True)
class TokenLayout:
    """Ids of HOI tokens in a language model's vocabulary (see the module docstring)."""

    hand_codes: int = 512
    object_codes: int = 512
    offset: int = 0
    keys: Tuple[str, ...] = DECOMPOSED_KEYS

    @classmethod
    def for_config(cls, config: TokenizerConfig, offset: int = 0) -> "TokenLayout":
        """Return the layout of a tokenizer config (joint: one range of ``joint_codes``)."""
        if config.architecture == "joint":
            return cls(config.joint_codes, 0, offset, JOINT_KEYS)
        return cls(config.hand_codes, config.object_codes, offset, DECOMPOSED_KEYS)

    @property
    def hoi_start(self) -> int:
        """Id of ``<HOI>``."""
        return self.offset + self.hand_codes + self.object_codes

    @property
    def hoi_end(self) -> int:
        """Id of ``</HOI>``."""
        return self.hoi_start + 1

    @property
    def mask(self) -> int:
        """Id of ``<HOI_MASK>`` (for masked-token training of the LM)."""
        return self.hoi_start + 2

    @property
    def size(self) -> int:
        """Number of ids the layout occupies."""
        return self.hand_codes + self.object_codes + 3

    def _range(self, key: str) -> Tuple[int, int]:
        base = self.offset + (self.hand_codes if key == "object" else 0)
        return base, base + (self.object_codes if key == "object" else self.hand_codes)

    def token_strings(self) -> List[str]:
        """Vocabulary strings for every id, in id order (for resizing an LM vocabulary)."""
        name = "joint" if self.keys == JOINT_KEYS else "hand"
        words = [f"<hoi_{name}_{k}>" for k in range(self.hand_codes)]
        words += [f"<hoi_object_{k}>" for k in range(self.object_codes)]
        return words + ["<HOI>", "</HOI>", "<HOI_MASK>"]

    def flatten(self, tokens: Mapping[str, Sequence[int]], wrap: bool = True) -> List[int]:
        """Per-stream code indices -> interleaved LM ids ``<HOI> L R O ... </HOI>``."""
        streams = []
        for key in self.keys:
            if key not in tokens:
                raise InvalidInput(f"missing token stream '{key}'", f"tokens.{key}")
            arr = np.asarray(tokens[key], dtype=np.int64).reshape(-1)
            lo, hi = self._range(key)
            if arr.size and (arr.min() < 0 or arr.max() >= hi - lo):
                raise InvalidInput(f"code index out of range [0, {hi - lo})", f"tokens.{key}")
            streams.append(arr + lo)
        if len({len(s) for s in streams}) != 1:
            raise InvalidInput("token streams differ in length", "tokens")
        ids = np.stack(streams, axis=1).reshape(-1).tolist()
        return [self.hoi_start] + ids + [self.hoi_end] if wrap else ids

    def unflatten(self, ids: Sequence[int]) -> Dict[str, np.ndarray]:
        """LM ids (with or without ``<HOI>``/``</HOI>``) -> per-stream code indices."""
        seq = [int(i) for i in ids]
        if seq and seq[0] == self.hoi_start:
            seq = seq[1:]
        if seq and seq[-1] == self.hoi_end:
            seq = seq[:-1]
        n = len(self.keys)
        if not seq or len(seq) % n:
            raise InvalidInput(f"need a positive multiple of {n} HOI ids, got {len(seq)}",
                               "tokens")
        grid = np.asarray(seq, dtype=np.int64).reshape(-1, n)
        out = {}
        for col, key in enumerate(self.keys):
            lo, hi = self._range(key)
            bad = (grid[:, col] < lo) | (grid[:, col] >= hi)
            if bad.any():
                step = int(np.argmax(bad))
                raise InvalidInput(f"id {int(grid[step, col])} at step {step} is not a "
                                   f"{key} token (expected {lo}..{hi - 1})", "tokens")
            out[key] = grid[:, col] - lo
        return out
