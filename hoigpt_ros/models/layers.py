"""Building blocks: Conv1D/ResNet1D temporal encoder and decoder, and a PointNet.

The temporal networks follow the T2M-GPT VQ-VAE: each down-sampling stage is a
stride-2 convolution followed by a stack of dilated residual blocks (dilation
``growth**i``); the decoder mirrors it with nearest-neighbour up-sampling and the
dilations reversed. ``down_t`` stages give a ``2**down_t`` temporal reduction.

:func:`planar_copy` gives the same network with every 1-D block run as a 2-D one of
height 1, for the ONNX export (see :class:`Planar`).
"""

from __future__ import annotations

import copy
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
        if cond is not None:  # (B, C, T), or (B, C, 1, T) in a Planar copy
            h = h + cond.reshape(cond.shape + (1,) * (h.dim() - 2))
        return self.out(self.body(self.act(h)))


class TemporalDecoder(nn.Module):
    """(B, code_dim, W) -> (B, out_dim, W * 2**down_t).

    ``context`` > 0 adds that many residual blocks (dilations ``growth**i``) at the
    token rate, before the first up-sampling; they start as the identity (zeroed
    output projections), so a trained decoder keeps its function when they are added.
    """

    def __init__(self, code_dim: int, width: int, out_dim: int, down_t: int, depth: int,
                 growth: int, context: int = 0) -> None:
        super().__init__()
        self.inp = nn.Conv1d(code_dim, width, 3, padding=1)
        self.context = ResNet1D(width, context, growth) if context else nn.Identity()
        for block in self.context.children():
            nn.init.zeros_(block.proj.weight)
            nn.init.zeros_(block.proj.bias)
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
        return self.head(self.body(self.context(self.act(self.inp(z)))))


class PointMLP(nn.Sequential):
    """The per-point layers of :class:`PointNet`: (B, 6, N) -> (B, out_dim, N)."""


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
        self.mlp = PointMLP(nn.Conv1d(6, 64, 1), nn.ReLU(), nn.Conv1d(64, 128, 1),
                            nn.ReLU(), nn.Conv1d(128, out_dim, 1))
        torch.random.set_rng_state(gen_state)
        for param in self.parameters():
            param.requires_grad_(False)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.mlp(points.transpose(1, 2)).amax(dim=-1)


# --------------------------------------------------------------- export form
class Planar(nn.Module):
    """A channels-first 1-D network run as a 2-D one of height 1: (B, C, T) in and out.

    The same arithmetic, for the ONNX export: onnxruntime's blocked-layout (NCHWc) CPU
    kernels take only 2-D convolutions, and with a whole block in 2-D the layout is
    converted once at its input and once at its output, not around every convolution.
    """

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = _conv2d_twin(net)

    def forward(self, x: torch.Tensor, *args: torch.Tensor) -> torch.Tensor:
        return self.net(x.unsqueeze(2), *args).squeeze(2)


PLANAR_BLOCKS = (TemporalEncoder, TemporalDecoder, PointMLP, nn.Conv1d)


def planar_copy(model: nn.Module) -> nn.Module:
    """Return a deep copy of ``model`` with every ``PLANAR_BLOCKS`` child in a Planar."""
    twin = copy.deepcopy(model)
    _wrap_planar_blocks(twin)
    return twin


def _wrap_planar_blocks(module: nn.Module) -> None:
    for name, child in list(module.named_children()):
        if isinstance(child, PLANAR_BLOCKS):
            setattr(module, name, Planar(child))
        else:
            _wrap_planar_blocks(child)


def _conv2d_twin(net: nn.Module) -> nn.Module:
    """``net`` with each Conv1d as a (1, k) Conv2d and each Upsample scaled (1, s)."""
    if isinstance(net, nn.Conv1d):
        return _conv2d_of(net)
    for parent in list(net.modules()):
        for name, child in list(parent.named_children()):
            if isinstance(child, nn.Conv1d):
                setattr(parent, name, _conv2d_of(child))
            elif isinstance(child, nn.Upsample):
                setattr(parent, name, nn.Upsample(scale_factor=(1.0, float(child.scale_factor)),
                                                  mode=child.mode))
    return net


def _conv2d_of(conv: nn.Conv1d) -> nn.Conv2d:
    if conv.padding_mode != "zeros" or isinstance(conv.padding, str):
        raise ValueError(f"cannot run {conv} as a 2-D convolution")
    out = nn.Conv2d(conv.in_channels, conv.out_channels, (1, conv.kernel_size[0]),
                    stride=(1, conv.stride[0]), padding=(0, conv.padding[0]),
                    dilation=(1, conv.dilation[0]), groups=conv.groups,
                    bias=conv.bias is not None)
    with torch.no_grad():
        out.weight.copy_(conv.weight[:, :, None, :])
        if conv.bias is not None:
            out.bias.copy_(conv.bias)
    return out.requires_grad_(False)
