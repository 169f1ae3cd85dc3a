"""Building blocks: Conv1D/ResNet1D temporal encoder and decoder, and a PointNet.

The temporal networks follow the T2M-GPT VQ-VAE: each down-sampling stage is a
stride-2 convolution followed by a stack of dilated residual blocks (dilation
``growth**i``); the decoder mirrors it with nearest-neighbour up-sampling and the
dilations reversed. ``down_t`` stages give a ``2**down_t`` temporal reduction.
"""

from __future__ import annotations

from typing import Optional

import torch
from torch import nn


class ResBlock1D(nn.Module):
    """``x + conv1x1(relu(conv_dilated(relu(x))))``."""

    def __init__(self, width: int, dilation: int) -> None:
        super().__init__()
        self.conv = nn.Conv1d(width, width, 3, padding=dilation, dilation=dilation)
        self.proj = nn.Conv1d(width, width, 1)
        self.act = nn.ReLU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.proj(self.act(self.conv(self.act(x))))


class ResNet1D(nn.Sequential):
    """``depth`` residual blocks with dilations ``growth**i`` (reversed for decoders)."""

    def __init__(self, width: int, depth: int, growth: int, reverse: bool = False) -> None:
        dilations = [growth ** i for i in range(depth)]
        if reverse:
            dilations = dilations[::-1]
        super().__init__(*[ResBlock1D(width, d) for d in dilations])


class TemporalEncoder(nn.Module):
    """(B, in_dim, T) -> (B, code_dim, T / 2**down_t), with an optional additive condition."""

    def __init__(self, in_dim: int, width: int, code_dim: int, down_t: int, depth: int,
                 growth: int) -> None:
        super().__init__()
        self.inp = nn.Conv1d(in_dim, width, 3, padding=1)
        stages = []
        for _ in range(down_t):
            stages += [nn.Conv1d(width, width, 4, stride=2, padding=1),
                       ResNet1D(width, depth, growth)]
        self.body = nn.Sequential(*stages)
        self.out = nn.Conv1d(width, code_dim, 3, padding=1)
        self.act = nn.ReLU()

    def forward(self, x: torch.Tensor, cond: Optional[torch.Tensor] = None) -> torch.Tensor:
        """``cond`` (B, width) is added to every frame after the input convolution."""
        h = self.inp(x)
        if cond is not None:
            h = h + cond[:, :, None]
        return self.out(self.body(self.act(h)))


class TemporalDecoder(nn.Module):
    """(B, code_dim, W) -> (B, out_dim, W * 2**down_t)."""

    def __init__(self, code_dim: int, width: int, out_dim: int, down_t: int, depth: int,
                 growth: int) -> None:
        super().__init__()
        self.inp = nn.Conv1d(code_dim, width, 3, padding=1)
        stages = []
        for _ in range(down_t):
            stages += [ResNet1D(width, depth, growth, reverse=True),
                       nn.Upsample(scale_factor=2, mode="nearest"),
                       nn.Conv1d(width, width, 3, padding=1)]
        self.body = nn.Sequential(*stages)
        self.head = nn.Sequential(nn.Conv1d(width, width, 3, padding=1), nn.ReLU(),
                                  nn.Conv1d(width, out_dim, 3, padding=1))
        self.act = nn.ReLU()

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(self.act(self.inp(z))))


class PointNet(nn.Module):
    """Shared per-point MLP over (x, y, z, nx, ny, nz) followed by a max pool.

    (B, N, 6) -> (B, out_dim). In the tokenizer it is *frozen*: no pretrained
    PointNet ships with the project, so its weights are a fixed random projection
    drawn from ``seed`` (random max-pooled features of a point MLP are a usable
    shape descriptor; the trainable projection after it picks what matters). The
    weights are saved with the checkpoint like every other tensor.
    """

    def __init__(self, out_dim: int, seed: int = 0) -> None:
        super().__init__()
        gen_state = torch.random.get_rng_state()
        torch.manual_seed(seed)  # fixed, reproducible "pretrained" weights
        self.mlp = nn.Sequential(nn.Conv1d(6, 64, 1), nn.ReLU(), nn.Conv1d(64, 128, 1),
                                 nn.ReLU(), nn.Conv1d(128, out_dim, 1))
        torch.random.set_rng_state(gen_state)
        for param in self.parameters():
            param.requires_grad_(False)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.mlp(points.transpose(1, 2)).amax(dim=-1)
