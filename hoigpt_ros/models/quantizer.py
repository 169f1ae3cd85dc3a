"""EMA codebook with dead-code reset (the VQ-VAE quantiser of T2M-GPT / HOIGPT).

The codebook is not trained by gradients: each training step moves every code to the
exponential moving average (decay ``mu``) of the encoder outputs assigned to it, and
codes whose running usage count falls below ``reset_threshold`` are replaced by
randomly chosen encoder outputs of the current batch. Under DDP the per-code sums and
counts are all-reduced and the reset candidates come from rank 0, so every rank keeps
an identical codebook.
"""

from __future__ import annotations

from typing import Optional, Tuple

import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import nn


def _distributed() -> bool:
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


class EMACodebook(nn.Module):
    """A ``num_codes x dim`` codebook updated by EMA, with straight-through gradients."""

    def __init__(self, num_codes: int, dim: int, mu: float = 0.99,
                 reset_threshold: float = 1.0) -> None:
        super().__init__()
        self.num_codes, self.dim, self.mu = int(num_codes), int(dim), float(mu)
        self.reset_threshold = float(reset_threshold)
        self.frozen = False  # True: training no longer moves or resets the codes
        self.register_buffer("codebook", torch.zeros(num_codes, dim))
        self.register_buffer("code_sum", torch.zeros(num_codes, dim))
        self.register_buffer("code_count", torch.zeros(num_codes))
        self.register_buffer("initialized", torch.zeros((), dtype=torch.bool))

    # ------------------------------------------------------------- look-ups
    def quantize(self, flat: torch.Tensor) -> torch.Tensor:
        """Nearest code index for each row of ``flat`` (N, dim) -> (N,) int64."""
        dist2 = (flat.pow(2).sum(-1, keepdim=True) - 2.0 * flat @ self.codebook.t()
                 + self.codebook.pow(2).sum(-1)[None, :])
        return torch.argmin(dist2, dim=-1)

    def lookup(self, indices: torch.Tensor) -> torch.Tensor:
        """Code vectors of ``indices`` (...,) -> (..., dim)."""
        return F.embedding(indices, self.codebook)

    # -------------------------------------------------------------- training
    def _candidates(self, flat: torch.Tensor, gen: Optional[torch.Generator]) -> torch.Tensor:
        """``num_codes`` random encoder outputs (repeated if the batch is small)."""
        reps = -(-self.num_codes // flat.shape[0])
        pool = flat.repeat(reps, 1) if reps > 1 else flat
        order = torch.randperm(pool.shape[0], generator=gen, device=flat.device)
        cand = pool[order[:self.num_codes]].contiguous()
        if _distributed():
            dist.broadcast(cand, src=0)
        return cand

    @torch.no_grad()
    def _init_codebook(self, flat: torch.Tensor, gen: Optional[torch.Generator]) -> None:
        cand = self._candidates(flat, gen)
        self.codebook.copy_(cand)
        self.code_sum.copy_(cand)
        self.code_count.fill_(1.0)
        self.initialized.fill_(True)

    @torch.no_grad()
    def _ema_update(self, flat: torch.Tensor, indices: torch.Tensor,
                    gen: Optional[torch.Generator]) -> None:
        onehot = F.one_hot(indices, self.num_codes).to(flat.dtype)  # (N, K)
        batch_sum = onehot.t() @ flat
        batch_count = onehot.sum(0)
        if _distributed():
            dist.all_reduce(batch_sum)
            dist.all_reduce(batch_count)
        cand = self._candidates(flat, gen)
        self.code_sum.mul_(self.mu).add_(batch_sum, alpha=1.0 - self.mu)
        self.code_count.mul_(self.mu).add_(batch_count, alpha=1.0 - self.mu)
        used = (self.code_count >= self.reset_threshold).to(flat.dtype)[:, None]
        mean = self.code_sum / self.code_count.clamp_min(1e-6)[:, None]
        self.codebook.copy_(used * mean + (1.0 - used) * cand)

    def forward(self, latent: torch.Tensor, gen: Optional[torch.Generator] = None
                ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Quantise ``latent`` (B, dim, T).

        Returns the straight-through quantised latent (B, dim, T), the commitment loss
        ``|z - sg[z_q]|^2`` (scalar) and the code indices (B, T). In training mode the
        codebook is initialised from the first batch and updated by EMA (unless
        :attr:`frozen`).
        """
        b, d, t = latent.shape
        flat = latent.permute(0, 2, 1).reshape(-1, d)
        if self.training and not bool(self.initialized):
            self._init_codebook(flat.detach(), gen)
        indices = self.quantize(flat.detach())
        if self.training and not self.frozen:
            self._ema_update(flat.detach(), indices, gen)
        quant = self.lookup(indices)
        commit = F.mse_loss(flat, quant.detach())
        quant = flat + (quant - flat).detach()
        return (quant.reshape(b, t, d).permute(0, 2, 1), commit, indices.reshape(b, t))

    @torch.no_grad()
    def fit(self, vectors: torch.Tensor, per_batch: float, iterations: int = 20,
            gen: Optional[torch.Generator] = None) -> None:
        """Set the codebook to k-means centroids of ``vectors`` (N, dim).

        ``per_batch``: latent vectors one training step quantises; the EMA counts start
        at each code's share of them, so a fitted code is not reset as dead at the next
        step. Empty clusters are reseeded with random vectors. Under DDP rank 0's fit
        is broadcast.
        """
        flat = vectors.reshape(-1, self.dim).to(self.codebook.dtype)
        codes = self._candidates(flat, gen)
        for _ in range(iterations):
            nearest = torch.cdist(flat, codes).argmin(dim=1)
            count = torch.bincount(nearest, minlength=self.num_codes).to(flat.dtype)
            total = torch.zeros_like(codes).index_add_(0, nearest, flat)
            empty = count == 0
            codes = torch.where(empty[:, None], self._candidates(flat, gen),
                                total / count.clamp_min(1.0)[:, None])
        count = torch.bincount(torch.cdist(flat, codes).argmin(dim=1),
                               minlength=self.num_codes).to(flat.dtype)
        if _distributed():
            dist.broadcast(codes, src=0)
            dist.broadcast(count, src=0)
        share = count * (float(per_batch) / flat.shape[0])
        self.codebook.copy_(codes)
        self.code_count.copy_(share)
        self.code_sum.copy_(codes * share[:, None])
        self.initialized.fill_(True)

    def decode(self, indices: torch.Tensor) -> torch.Tensor:
        """Code vectors of (B, T) indices as a (B, dim, T) latent."""
        return self.lookup(indices).permute(0, 2, 1)
