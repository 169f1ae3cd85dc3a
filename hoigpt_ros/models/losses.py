"""Training objective of the tokenizer: L = L_tok + L_geo (HOIGPT equations 3-8).

``L_tok`` = L1 (``recon_loss: l1``, the paper's equation 3) or smooth-L1 reconstruction
of the normalised hand and object features (each averaged over its own dimensions, so
the 10-d object is not drowned by the 198 hand dimensions) + ``velocity`` x the same on
frame differences + ``commit`` x the commitment losses of the hand and object codebooks.
Padded frames of short windows are left out. ``keypoints`` x the mean distance (cm)
between the 21 world-frame keypoints (hand FK, the sequence's hand scale) of the decoded
and of the original hands on ``keypoint_frames`` random real frames per window (0: all)
puts each rotation's weight where the metric (MPJPE) has it: a wrist rotation moves
every fingertip, a fingertip flexion only one point. It reaches the hand streams only
(the decoded object is detached there). It is not in the paper's eq. 3.

``L_geo`` = lambda L_pen + beta L_C + gamma L_R (:func:`hoigpt_ros.core.geometry.
geometric_loss`), computed on hand surface samples (``hand_surface``) and the 21
keypoints (joints + fingertips) of the differentiable hand FK of the *decoded* hands
against the object's canonical points and normals moved by the *decoded* object pose
(rigid part: the point clouds of the corpus carry no part labels, so articulation is
not applied). To keep a CPU step affordable it runs on ``geo_frames`` random real
frames per window, ``geo_hand_points`` hand samples and ``geo_object_points`` object
points, in centimetres (the squared-distance penetration term would otherwise be
vanishingly small next to the feature losses), from ``geo_start_step`` on.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Dict, Mapping, Optional, Tuple

import torch
import torch.nn.functional as F
from torch import nn

from ..core.config import section_from_mapping
from ..core.errors import InvalidInput
from ..core.sequence import ARTICULATION, HAND_DIM, HAND_SIDES
from .features import Normalizer, placement_of
from .tokenizer import HOITokenizer

CM = 100.0  # metres -> centimetres for the geometric terms
RECON_LOSSES = {
    "l1": lambda pred, target: (pred - target).abs(),
    "smooth_l1": lambda pred, target: F.smooth_l1_loss(pred, target, reduction="none"),
}


@dataclass
class LossConfig:
    """Loss weights and settings (the ``loss:`` section of a tokenizer YAML config)."""

    recon_hand: float = 1.0
    recon_object: float = 1.0
    velocity: float = 0.5
    commit: float = 0.02
    penetration: float = 0.1      # lambda (eq. 7), on squared centimetres
    contact_approach: float = 0.1  # beta
    contact_region: float = 0.1   # gamma
    approach_threshold_m: float = 0.02  # phi (eq. 5)
    contact_threshold_m: float = 0.005  # tau (eq. 6)
    geo_frames: int = 4
    geo_object_points: int = 256
    geo_hand_points: int = 256
    geo_start_step: int = 0
    # steps that train encoders and decoders with the codebooks bypassed; at this step
    # the codebooks are fitted by k-means to the encoders' latents (0: quantise from the
    # start, codebooks drawn from the first batch)
    quantize_start_step: int = 0
    # from this step on the codebooks stay fixed (no EMA update, no dead-code reset):
    # the decoders adapt to the codes they will be given (0: never)
    codebook_freeze_step: int = 0
    mask_prob: float = 0.1
    translation: float = 1.0  # weight of the 3 translation columns in the reconstruction
    # weight of each hand's 6 global (wrist) rotation columns in it: most of the hand
    # keypoint error comes from the wrist rotation, which moves every joint
    root_rotation: float = 1.0
    # weight of a squared-error term on the object's (normalised) articulation angle.
    # Under an L1 term the model decodes the median angle, a closed lid, for every frame
    # (few corpus frames are open) however the column is weighted: L1's gradient is +-1
    # per frame, and most frames say "closed". The squared error's grows with the miss.
    articulation: float = 0.0
    recon_loss: str = "smooth_l1"  # "l1" (the paper's eq. 3) or "smooth_l1" (T2M-GPT)
    keypoints: float = 0.0  # weight of the world keypoint distance (cm)
    keypoint_frames: int = 0  # random real frames per window for it; 0: all frames

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "LossConfig":
        """Build from a mapping; unknown keys and negative weights raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "loss")
        if cfg.recon_loss not in RECON_LOSSES:
            raise InvalidInput(f"must be one of {sorted(RECON_LOSSES)}, got {cfg.recon_loss!r}",
                               "loss.recon_loss")
        for f in fields(cls):
            if f.name == "recon_loss":
                continue
            value = getattr(cfg, f.name)
            if not isinstance(value, (int, float)) or value < 0:
                raise InvalidInput(f"must be a number >= 0, got {value!r}", f"loss.{f.name}")
        for name in ("geo_frames", "geo_object_points", "geo_hand_points", "geo_start_step",
                     "keypoint_frames", "quantize_start_step", "codebook_freeze_step"):
            if not isinstance(getattr(cfg, name), int) or isinstance(getattr(cfg, name), bool):
                raise InvalidInput(f"must be an integer, got {getattr(cfg, name)!r}",
                                   f"loss.{name}")
        if 0 < cfg.codebook_freeze_step <= cfg.quantize_start_step:
            raise InvalidInput(f"must be 0 or after loss.quantize_start_step "
                               f"({cfg.quantize_start_step}), got {cfg.codebook_freeze_step}",
                               "loss.codebook_freeze_step")
        if cfg.mask_prob >= 1.0:
            raise InvalidInput(f"must be < 1, got {cfg.mask_prob}", "loss.mask_prob")
        return cfg

    @property
    def uses_geometry(self) -> bool:
        """Whether any geometric term has a non-zero weight."""
        return (self.penetration + self.contact_approach + self.contact_region) > 0

    def to_dict(self) -> Dict[str, Any]:
        """Plain dictionary."""
        return asdict(self)


def geometry_available() -> bool:
    """Whether the hand FK and geometric losses of ``hoigpt_ros.core`` are importable."""
    try:
        from ..core import geometry, hand
    except ImportError:
        return False
    return hasattr(hand, "hand_surface") and hasattr(geometry, "geometric_loss")


def _column_weights(dim: int, translation: float, like: torch.Tensor,
                    root_rotation: float = 1.0) -> torch.Tensor:
    """Per-column weights of the reconstruction loss.

    ``translation`` on the 3 translation columns, ``root_rotation`` on the 6 root-rotation
    columns after them, 1 elsewhere. With uniform weights the wrist translation is 3 of
    99 hand columns and the wrist orientation 6, so the loss barely sees the errors that
    dominate MPJPE.
    """
    cols = torch.ones(dim, dtype=like.dtype, device=like.device)
    cols[:3] = translation
    cols[3:9] = root_rotation
    return cols


def articulation_error(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor
                       ) -> torch.Tensor:
    """Masked mean squared error of the object's articulation column ((B, T, 10) each)."""
    sq = (pred[..., ARTICULATION] - target[..., ARTICULATION]) ** 2
    return (sq * weight).sum() / weight.sum().clamp_min(1.0)


def _recon_pair(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor,
                translation: float = 1.0, kind: str = "smooth_l1", root_rotation: float = 1.0
                ) -> Tuple[torch.Tensor, torch.Tensor]:
    """Masked, column-weighted ``kind`` loss of values and of frame-to-frame velocities."""
    loss = RECON_LOSSES[kind]
    w = weight[..., None]
    cols = _column_weights(pred.shape[-1], translation, pred, root_rotation)
    rec = (loss(pred, target) * w * cols).sum()
    rec = rec / (w.sum() * cols.sum()).clamp_min(1.0)
    wv = w[:, 1:] * w[:, :-1]
    vel = loss(pred[:, 1:] - pred[:, :-1], target[:, 1:] - target[:, :-1])
    vel = (vel * wv * cols).sum() / (wv.sum() * cols.sum()).clamp_min(1.0)
    return rec, vel


def _pick(pred: torch.Tensor, frames: torch.Tensor, weight: torch.Tensor, count: int,
          gen: Optional[torch.Generator]) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``count`` random frames per window (real frames first): (B, F, 208) x 2, valid."""
    b, t, dim = frames.shape
    count = max(1, min(count, t))
    score = torch.rand(b, t, generator=gen) + 2.0 * weight
    idx = score.topk(count, dim=1).indices
    gather = idx[..., None].expand(-1, -1, dim)
    return (torch.gather(pred, 1, gather), torch.gather(frames, 1, gather),
            torch.gather(weight, 1, idx) > 0)


class TokenizerObjective(nn.Module):
    """The tokenizer plus its loss, as one module (what DDP wraps)."""

    def __init__(self, model: HOITokenizer, normalizer: Normalizer, loss: LossConfig) -> None:
        super().__init__()
        self.model, self.normalizer, self.loss_cfg = model, normalizer, loss
        self.geometry = loss.uses_geometry and geometry_available()

    def forward(self, frames: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
                hand_scale: torch.Tensor, gen: Optional[torch.Generator] = None,
                use_geometry: bool = True, placement: Optional[torch.Tensor] = None,
                quantize: bool = True) -> Tuple[torch.Tensor, Dict[str, torch.Tensor]]:
        """Total loss and its parts for raw (B, T, 208) frames and (B, N, 6) points.

        ``placement`` (B, 3): each window's sequence placement (default: the window's
        own first frame). ``quantize`` False bypasses the codebooks (warm-up).
        """
        cfg = self.loss_cfg
        if self.normalizer.placement and placement is None:
            placement = placement_of(frames)
        left, right, obj = self.normalizer.normalize(frames, placement)
        cond = (self.normalizer.placement_condition(placement)
                if self.normalizer.placement else None)
        out = self.model(left, right, obj, points, cfg.mask_prob, gen, cond, quantize)
        weight = mask.to(frames.dtype)
        hands_pred = torch.cat([out["left"], out["right"]], dim=0)
        rec_h, vel_h = _recon_pair(hands_pred, torch.cat([left, right], 0),
                                   weight.repeat(2, 1), cfg.translation, cfg.recon_loss,
                                   cfg.root_rotation)
        rec_o, vel_o = _recon_pair(out["object"], obj, weight, cfg.translation, cfg.recon_loss)
        commit = sum(out["commit"].values())
        parts = dict(recon_hand=rec_h, recon_object=rec_o, velocity=vel_h + vel_o,
                     commit=commit)
        total = (cfg.recon_hand * rec_h + cfg.recon_object * rec_o
                 + cfg.velocity * (vel_h + vel_o) + cfg.commit * commit)
        if cfg.articulation > 0:
            parts["articulation"] = articulation_error(out["object"], obj, weight)
            total = total + cfg.articulation * parts["articulation"]
        if cfg.keypoints > 0:
            # the decoded object is detached: hands sit on it (features relative to it),
            # and without the detach this term moves the object to hide hand errors
            on_object = self.normalizer.denormalize(out["left"], out["right"],
                                                    out["object"].detach(), placement)
            parts["keypoints"] = self._keypoints(on_object, frames, weight, hand_scale, gen)
            total = total + cfg.keypoints * parts["keypoints"]
        if self.geometry and use_geometry:
            pred = self.normalizer.denormalize(out["left"], out["right"], out["object"],
                                               placement)
            geo = self._geometric(pred, frames, points, weight, hand_scale, gen)
            parts.update(geo)
            total = (total + cfg.penetration * geo["penetration"]
                     + cfg.contact_approach * geo["contact_approach"]
                     + cfg.contact_region * geo["contact_region"])
        parts["total"] = total
        return total, parts

    # ------------------------------------------------------------ keypoints
    def _keypoints(self, pred: torch.Tensor, frames: torch.Tensor, weight: torch.Tensor,
                   hand_scale: torch.Tensor, gen: Optional[torch.Generator]) -> torch.Tensor:
        """Mean world keypoint distance (cm) of both decoded hands over real frames."""
        from ..core import hand
        count = self.loss_cfg.keypoint_frames
        if count > 0:
            pred, frames, valid = _pick(pred, frames, weight, count, gen)
            weight = valid.to(pred.dtype)
        total = pred.new_zeros(())
        for s, side in enumerate(HAND_SIDES):
            cols = slice(s * HAND_DIM, (s + 1) * HAND_DIM)
            scale = hand_scale[:, s:s + 1].expand(-1, pred.shape[1])
            with torch.no_grad():
                target = hand.hand_fk_from_feature(frames[..., cols], side, scale).keypoints
            keypoints = hand.hand_fk_from_feature(pred[..., cols], side, scale).keypoints
            dist = (keypoints - target).norm(dim=-1).mean(-1)  # (B, T) per frame
            total = total + (dist * weight).sum() / weight.sum().clamp_min(1.0)
        return CM * total / len(HAND_SIDES)

    # ------------------------------------------------------------ geometry

    def _geometric(self, pred: torch.Tensor, frames: torch.Tensor, points: torch.Tensor,
                   weight: torch.Tensor, hand_scale: torch.Tensor,
                   gen: Optional[torch.Generator]) -> Dict[str, torch.Tensor]:
        from ..core import geometry, hand
        cfg = self.loss_cfg
        pred_f, gt_f, valid = _pick(pred, frames, weight, cfg.geo_frames, gen)
        pidx = torch.randperm(points.shape[1], generator=gen)[:cfg.geo_object_points]
        obj_pts, obj_nrm = geometry.transform_object_points(
            points[:, pidx, :3], pred_f[..., 2 * HAND_DIM:], normals=points[:, pidx, 3:])
        hidx = None
        totals: Dict[str, torch.Tensor] = {}
        for s, side in enumerate(HAND_SIDES):
            cols = slice(s * HAND_DIM, (s + 1) * HAND_DIM)
            scale = hand_scale[:, s:s + 1].expand(-1, pred_f.shape[1])
            fk = hand.hand_fk_from_feature(pred_f[..., cols], side, scale)
            verts = hand.hand_surface(fk, side)[0]
            if hidx is None:  # the same surface subset for both hands and for the GT
                hidx = torch.randperm(verts.shape[-2], generator=gen)[:cfg.geo_hand_points]
            with torch.no_grad():
                gt_fk = hand.hand_fk_from_feature(gt_f[..., cols], side, scale)
                gt_verts = hand.hand_surface(gt_fk, side)[0][..., hidx, :]
            terms = geometry.geometric_loss(
                CM * verts[..., hidx, :], CM * fk.keypoints, CM * gt_verts, CM * obj_pts,
                obj_nrm, phi=CM * cfg.approach_threshold_m, tau=CM * cfg.contact_threshold_m,
                mask=valid)
            for key, value in (("penetration", terms.penetration),
                               ("contact_approach", terms.contact),
                               ("contact_region", terms.region)):
                totals[key] = totals.get(key, 0.0) + value / len(HAND_SIDES)
        return totals
