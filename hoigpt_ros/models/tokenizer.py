"""The HOI tokenizer: a hand-object-decomposed VQ-VAE (HOIGPT sections 3.3-3.4).

Architecture (``architecture: decomposed``, the paper's model):

* a frozen PointNet encodes the object's canonical point cloud (1024 points with
  normals) into a global shape feature ``c_o``; models with ``placement: true`` append
  the object's first-frame placement condition (4 numbers, :mod:`.features`) to it, and
  every use of ``c_o`` below sees both;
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

from typing import Any, Dict, Mapping, Optional, Tuple

import torch
from torch import nn

from ..core.errors import InvalidInput
from ..core.sequence import HAND_DIM, OBJECT_DIM
from .features import CONDITION_DIM
from .layers import PointNet, TemporalDecoder, TemporalEncoder
from .quantizer import EMACodebook
from .tokens import (DECOMPOSED_KEYS, JOINT_KEYS, TokenizerConfig, TokenLayout,  # noqa: F401
                     prepare_points)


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
        dec = dict(arch, context=c.decoder_context)
        self.pointnet = PointNet(c.pointnet_dim, c.pointnet_seed)
        cond = c.pointnet_dim + (CONDITION_DIM if c.placement else 0)
        if c.architecture == "joint":
            dim = 2 * HAND_DIM + OBJECT_DIM
            self.joint_enc = TemporalEncoder(dim, c.width, c.code_dim, **arch)
            self.joint_dec = TemporalDecoder(c.code_dim, c.width, dim, **dec)
            self.joint_vq = EMACodebook(c.joint_codes, c.code_dim, c.ema_mu, c.reset_threshold)
            self.shape_enc = nn.Linear(cond, c.width)
            self.shape_dec = nn.Linear(cond, c.code_dim)
            return
        self.hand_enc = TemporalEncoder(HAND_DIM, c.width, c.code_dim, **arch)
        self.hand_dec = TemporalDecoder(c.code_dim, c.width, HAND_DIM, **dec)
        self.obj_enc = TemporalEncoder(OBJECT_DIM, c.width, c.code_dim, **arch)
        self.obj_dec = TemporalDecoder(c.code_dim, c.width, OBJECT_DIM, **dec)
        self.hand_vq = EMACodebook(c.hand_codes, c.code_dim, c.ema_mu, c.reset_threshold)
        self.obj_vq = EMACodebook(c.object_codes, c.code_dim, c.ema_mu, c.reset_threshold)
        self.side_enc = nn.Parameter(0.02 * torch.randn(2, c.width))
        self.side_dec = nn.Parameter(0.02 * torch.randn(2, c.code_dim))
        self.shape_obj_enc = nn.Linear(cond, c.width)
        self.shape_obj_dec = nn.Linear(cond, c.code_dim)
        if c.cross_condition:
            self.shape_hand_enc = nn.Linear(cond, c.width)
            self.shape_hand_dec = nn.Linear(cond, c.code_dim)
            self.obj_reenc = TemporalEncoder(OBJECT_DIM, c.width, c.code_dim, **arch)
            self.hand_fuse = nn.Conv1d(3 * c.code_dim, c.code_dim, 1)

    # --------------------------------------------------------------- helpers
    # What turns a sequence into tokens (the PointNet is frozen anyway); the rest of
    # the model, but for the codebooks, decodes.
    ENCODER_PARTS = ("hand_enc", "obj_enc", "side_enc", "shape_hand_enc", "shape_obj_enc",
                     "joint_enc", "shape_enc")

    def freeze_encoders(self) -> None:
        """Stop training the encoder side, so the tokens of a sequence stay fixed."""
        for name, param in self.named_parameters():
            if name.split(".")[0] in self.ENCODER_PARTS:
                param.requires_grad_(False)

    @property
    def token_keys(self) -> Tuple[str, ...]:
        """Names of the token streams (``hand_left, hand_right, object`` or ``joint``)."""
        return self.config.token_keys

    def codebook(self, key: str) -> EMACodebook:
        """Return the codebook behind token stream ``key``."""
        if key == "joint":
            return self.joint_vq
        return self.obj_vq if key == "object" else self.hand_vq

    def shape_feature(self, points: torch.Tensor,
                      placement: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Frozen PointNet feature of (B, N, 6) points [+ (B, 4) placement condition].

        ``placement`` is the normalised condition of :meth:`.features.Normalizer.
        placement_condition`; None means the training mean position with heading 0.
        Models without ``placement`` ignore it.
        """
        with torch.no_grad():
            shape = self.pointnet(points)
        if not self.config.placement:
            return shape
        if placement is None:
            placement = shape.new_zeros(shape.shape[0], CONDITION_DIM)
            placement[:, 2] = 1.0  # cos 0
        return torch.cat([shape, placement.to(shape.dtype)], dim=-1)

    def _check_length(self, frames: int) -> None:
        if frames % self.config.downsample:
            raise InvalidInput(f"length {frames} is not a multiple of "
                               f"{self.config.downsample}", "frames")

    # -------------------------------------------------------------- encoding
    def encode_latents(self, left: torch.Tensor, right: torch.Tensor, obj: torch.Tensor,
                       shape: torch.Tensor) -> Dict[str, torch.Tensor]:
        """Continuous latents (B, code_dim, W) per token stream, given the condition (B, D)."""
        self._check_length(left.shape[1])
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
    def decode_latents(self, quant: Mapping[str, torch.Tensor], shape: torch.Tensor
                       ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Quantised latents + ``c_o`` (B, D) -> normalised (left, right, object)."""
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
                gen: Optional[torch.Generator] = None,
                placement: Optional[torch.Tensor] = None,
                quantize: bool = True) -> Dict[str, Any]:
        """Reconstruct; in training, latent steps are zeroed with ``mask_prob`` (MAE).

        ``quantize`` False bypasses the codebooks (the continuous warm-up of
        ``loss.quantize_start_step``): no commitment, no codebook update, no indices.
        """
        shape = self.shape_feature(points, placement)  # once for encoder and decoder
        latents = self.encode_latents(left, right, obj, shape)
        if quantize:
            quant, commit, indices = self.quantize(latents, gen)
        else:
            quant, indices = latents, {}
            commit = {"none": latents[next(iter(latents))].new_zeros(())}
        if self.training and mask_prob > 0:
            quant = {k: v * self._keep_mask(v, mask_prob, gen) for k, v in quant.items()}
        rec_l, rec_r, rec_o = self.decode_latents(quant, shape)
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
                       points: torch.Tensor, placement: Optional[torch.Tensor] = None
                       ) -> Dict[str, torch.Tensor]:
        """Token ids (B, W) per stream (nearest-code look-up, no codebook update)."""
        return self.nearest_indices(
            self.encode_latents(left, right, obj, self.shape_feature(points, placement)))

    def nearest_indices(self, latents: Mapping[str, torch.Tensor]) -> Dict[str, torch.Tensor]:
        """(B, code_dim, W) latents per stream -> (B, W) nearest-code ids."""
        return {k: self.codebook(k).quantize(
            v.permute(0, 2, 1).reshape(-1, v.shape[1])).reshape(v.shape[0], -1)
            for k, v in latents.items()}

    @torch.no_grad()
    def decode_indices(self, indices: Mapping[str, torch.Tensor], points: torch.Tensor,
                       placement: Optional[torch.Tensor] = None
                       ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, W) token ids per stream -> normalised (left, right, object)."""
        return self.decode_codes(indices, self.shape_feature(points, placement))

    def decode_codes(self, indices: Mapping[str, torch.Tensor], shape: torch.Tensor
                     ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, W) token ids per stream + condition (B, D) -> normalised features."""
        quant = {k: self.codebook(k).decode(indices[k]) for k in self.token_keys}
        return self.decode_latents(quant, shape)
