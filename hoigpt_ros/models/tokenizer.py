"""The HOI tokenizer: a hand-object-decomposed VQ-VAE (HOIGPT sections 3.3-3.4).

Architecture (``architecture: decomposed``, the paper's model):

* a frozen PointNet encodes the object's canonical point cloud (1024 points with
  normals) into a global shape feature ``c_o``;
* one temporal encoder and one EMA codebook are shared by both hands (the left hand
  is mirrored into the right-hand frame, see :mod:`.features`); learnable handedness
  embeddings are added to the encoder's hidden features and to the quantised latent
  before decoding; a separate object encoder and object codebook;
* decoding follows equation 2: the object motion is decoded first from
  ``z_o + c_o``; it is re-encoded, and each hand is decoded from its own latent
  (plus handedness), the sum ``z = z_o + z_l + z_r`` and the re-encoded object
  latent (concatenated, as in the public HOIGPT code, and fused by a 1x1
  convolution), plus ``c_o``.

Ablations (Table 3) use the same class: ``architecture: joint`` quantises the whole
208-d frame with one codebook ("w/o HOI-decomposed VQ"); ``cross_condition: false``
gives two separate naive VQ-VAEs (hand decoder sees neither the object motion nor
its shape).

Language-model token layout (section 3.3). Each latent step t (every ``2**down_t``
frames) yields a left-hand, a right-hand and an object token; the sequence handed
to the LM is::

    <HOI> H1L H1R O1 H2L H2R O2 ... HTL HTR OT </HOI>

With :class:`TokenLayout` ``offset`` ``b``, hand code ``k`` has id ``b + k`` (the
left and right hands share the hand codebook, so share ids), object code ``k`` has
id ``b + K_hand + k``, then ``<HOI>``, ``</HOI>`` and ``<HOI_MASK>`` follow. The
joint ablation has one token per step (``J1 ... JT``) from a single range.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import torch
from torch import nn

from ..core.errors import InvalidInput
from ..core.sequence import HAND_DIM, OBJECT_DIM
from .layers import PointNet, TemporalDecoder, TemporalEncoder
from .quantizer import EMACodebook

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

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "TokenizerConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        data = dict(data or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidInput(f"unknown key(s) {unknown}", f"model.{unknown[0]}")
        cfg = cls(**data)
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
        if not isinstance(self.down_t, int) or not 0 <= self.down_t <= 5:
            raise InvalidInput(f"must be an integer in 0..5, got {self.down_t!r}",
                               "model.down_t")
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


class HOITokenizer(nn.Module):
    """The VQ-VAE over normalised model-space features (see :mod:`.features`).

    All tensors are batch-first: hands (B, T, 99), object (B, T, 10), points
    (B, N, 6); T must be a multiple of ``config.downsample``.
    """

    def __init__(self, config: TokenizerConfig) -> None:
        super().__init__()
        self.config = config.validate()
        c = config
        arch = dict(down_t=c.down_t, depth=c.depth, growth=c.dilation_growth)
        self.pointnet = PointNet(c.pointnet_dim, c.pointnet_seed)
        if c.architecture == "joint":
            dim = 2 * HAND_DIM + OBJECT_DIM
            self.joint_enc = TemporalEncoder(dim, c.width, c.code_dim, **arch)
            self.joint_dec = TemporalDecoder(c.code_dim, c.width, dim, **arch)
            self.joint_vq = EMACodebook(c.joint_codes, c.code_dim, c.ema_mu, c.reset_threshold)
            self.shape_enc = nn.Linear(c.pointnet_dim, c.width)
            self.shape_dec = nn.Linear(c.pointnet_dim, c.code_dim)
            return
        self.hand_enc = TemporalEncoder(HAND_DIM, c.width, c.code_dim, **arch)
        self.hand_dec = TemporalDecoder(c.code_dim, c.width, HAND_DIM, **arch)
        self.obj_enc = TemporalEncoder(OBJECT_DIM, c.width, c.code_dim, **arch)
        self.obj_dec = TemporalDecoder(c.code_dim, c.width, OBJECT_DIM, **arch)
        self.hand_vq = EMACodebook(c.hand_codes, c.code_dim, c.ema_mu, c.reset_threshold)
        self.obj_vq = EMACodebook(c.object_codes, c.code_dim, c.ema_mu, c.reset_threshold)
        self.side_enc = nn.Parameter(0.02 * torch.randn(2, c.width))
        self.side_dec = nn.Parameter(0.02 * torch.randn(2, c.code_dim))
        self.shape_obj_enc = nn.Linear(c.pointnet_dim, c.width)
        self.shape_obj_dec = nn.Linear(c.pointnet_dim, c.code_dim)
        if c.cross_condition:
            self.shape_hand_enc = nn.Linear(c.pointnet_dim, c.width)
            self.shape_hand_dec = nn.Linear(c.pointnet_dim, c.code_dim)
            self.obj_reenc = TemporalEncoder(OBJECT_DIM, c.width, c.code_dim, **arch)
            self.hand_fuse = nn.Conv1d(3 * c.code_dim, c.code_dim, 1)

    # --------------------------------------------------------------- helpers
    @property
    def token_keys(self) -> Tuple[str, ...]:
        """Names of the token streams (``hand_left, hand_right, object`` or ``joint``)."""
        return self.config.token_keys

    def codebook(self, key: str) -> EMACodebook:
        """The codebook behind token stream ``key``."""
        if key == "joint":
            return self.joint_vq
        return self.obj_vq if key == "object" else self.hand_vq

    def shape_feature(self, points: torch.Tensor) -> torch.Tensor:
        """Frozen PointNet feature (B, pointnet_dim) of (B, N, 6) points."""
        with torch.no_grad():
            return self.pointnet(points)

    def _check_length(self, frames: int) -> None:
        if frames % self.config.downsample:
            raise InvalidInput(f"length {frames} is not a multiple of "
                               f"{self.config.downsample}", "frames")

    # -------------------------------------------------------------- encoding
    def encode_latents(self, left: torch.Tensor, right: torch.Tensor, obj: torch.Tensor,
                       points: torch.Tensor) -> Dict[str, torch.Tensor]:
        """Continuous latents (B, code_dim, W) per token stream."""
        self._check_length(left.shape[1])
        shape = self.shape_feature(points)
        if self.config.architecture == "joint":
            x = torch.cat([left, right, obj], dim=-1).transpose(1, 2)
            return {"joint": self.joint_enc(x, self.shape_enc(shape))}
        b = left.shape[0]
        hands = torch.cat([left, right], dim=0).transpose(1, 2)
        cond = self.side_enc.repeat_interleave(b, dim=0)
        if self.config.cross_condition:
            cond = cond + self.shape_hand_enc(shape).repeat(2, 1)
        z_hands = self.hand_enc(hands, cond)
        z_obj = self.obj_enc(obj.transpose(1, 2), self.shape_obj_enc(shape))
        return {"hand_left": z_hands[:b], "hand_right": z_hands[b:], "object": z_obj}

    def quantize(self, latents: Mapping[str, torch.Tensor],
                 gen: Optional[torch.Generator] = None):
        """Quantise each stream; returns (quantised, commitment losses, indices) dicts."""
        quant, commit, indices = {}, {}, {}
        if "hand_left" in latents:  # both hands in one call: one EMA update per step
            b = latents["hand_left"].shape[0]
            z = torch.cat([latents["hand_left"], latents["hand_right"]], dim=0)
            q, loss, idx = self.hand_vq(z, gen)
            quant.update(hand_left=q[:b], hand_right=q[b:])
            indices.update(hand_left=idx[:b], hand_right=idx[b:])
            commit["hand"] = loss
        for key in ("object", "joint"):
            if key in latents:
                quant[key], commit[key], indices[key] = self.codebook(key)(latents[key], gen)
        return quant, commit, indices

    # -------------------------------------------------------------- decoding
    def decode_latents(self, quant: Mapping[str, torch.Tensor], points: torch.Tensor
                       ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Quantised latents -> normalised (left, right, object), batch-first."""
        shape = self.shape_feature(points)
        if self.config.architecture == "joint":
            z = quant["joint"] + self.shape_dec(shape)[:, :, None]
            out = self.joint_dec(z).transpose(1, 2)
            return (out[..., :HAND_DIM], out[..., HAND_DIM:2 * HAND_DIM],
                    out[..., 2 * HAND_DIM:])
        z_l, z_r, z_o = quant["hand_left"], quant["hand_right"], quant["object"]
        obj = self.obj_dec(z_o + self.shape_obj_dec(shape)[:, :, None])
        b = z_l.shape[0]
        own = torch.cat([z_l, z_r], dim=0) + self.side_dec.repeat_interleave(b, 0)[:, :, None]
        if self.config.cross_condition:
            total = (z_l + z_r + z_o).repeat(2, 1, 1)
            reenc = self.obj_reenc(obj).repeat(2, 1, 1)
            own = self.hand_fuse(torch.cat([own, total, reenc], dim=1))
            own = own + self.shape_hand_dec(shape).repeat(2, 1)[:, :, None]
        hands = self.hand_dec(own).transpose(1, 2)
        return hands[:b], hands[b:], obj.transpose(1, 2)

    def forward(self, left: torch.Tensor, right: torch.Tensor, obj: torch.Tensor,
                points: torch.Tensor, mask_prob: float = 0.0,
                gen: Optional[torch.Generator] = None) -> Dict[str, Any]:
        """Reconstruct; in training, latent steps are zeroed with ``mask_prob`` (MAE)."""
        quant, commit, indices = self.quantize(self.encode_latents(left, right, obj, points),
                                               gen)
        if self.training and mask_prob > 0:
            quant = {k: v * self._keep_mask(v, mask_prob, gen) for k, v in quant.items()}
        rec_l, rec_r, rec_o = self.decode_latents(quant, points)
        return dict(left=rec_l, right=rec_r, object=rec_o, commit=commit, indices=indices)

    @staticmethod
    def _keep_mask(latent: torch.Tensor, prob: float, gen: Optional[torch.Generator]
                   ) -> torch.Tensor:
        b, _, w = latent.shape
        draw = torch.rand(b, 1, w, generator=gen, device=latent.device)
        return (draw >= prob).to(latent.dtype)

    # ---------------------------------------------------------------- tokens
    @torch.no_grad()
    def encode_indices(self, left: torch.Tensor, right: torch.Tensor, obj: torch.Tensor,
                       points: torch.Tensor) -> Dict[str, torch.Tensor]:
        """Token ids (B, W) per stream (nearest-code look-up, no codebook update)."""
        latents = self.encode_latents(left, right, obj, points)
        return {k: self.codebook(k).quantize(
            v.permute(0, 2, 1).reshape(-1, v.shape[1])).reshape(v.shape[0], -1)
            for k, v in latents.items()}

    @torch.no_grad()
    def decode_indices(self, indices: Mapping[str, torch.Tensor], points: torch.Tensor
                       ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, W) token ids per stream -> normalised (left, right, object)."""
        quant = {k: self.codebook(k).decode(indices[k]) for k in self.token_keys}
        return self.decode_latents(quant, points)


def prepare_points(points: Optional[np.ndarray], normals: Optional[np.ndarray],
                   num_points: int, seed: int = 0) -> np.ndarray:
    """Deterministically resample canonical object points (+ normals) to (num_points, 6).

    Missing normals become zeros; fewer points than ``num_points`` are drawn with
    replacement.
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
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(pts), size=num_points, replace=len(pts) < num_points)
    return np.concatenate([pts[idx], nrm[idx]], axis=-1)


@dataclass(frozen=True)
class TokenLayout:
    """Ids of HOI tokens in a language model's vocabulary (see the module docstring)."""

    hand_codes: int = 512
    object_codes: int = 512
    offset: int = 0
    keys: Tuple[str, ...] = DECOMPOSED_KEYS

    @classmethod
    def for_config(cls, config: TokenizerConfig, offset: int = 0) -> "TokenLayout":
        """The layout of a tokenizer config (joint: one range of ``joint_codes``)."""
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
