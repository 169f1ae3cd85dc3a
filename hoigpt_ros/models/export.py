"""ONNX export of the tokenizer: object shape, encoder (features -> token ids), decoder.

``shape.onnx``: ``points`` (1, N, 6) and, for placement-canonical models, ``placement``
(1, 4, the normalised placement condition) in, ``shape`` (1, D) out — the object
condition c_o (the frozen PointNet feature [+ placement]), computed once per object and
shared by the other two. ``encoder.onnx``: ``feat_hand_left`` (1, T, 99),
``feat_hand_right`` (1, T, 99), ``feat_object`` (1, T, 10) — normalised model-space
features, T a multiple of the down-sampling factor — and ``shape`` in, one int64
(1, T / f) id stream per token key out. ``decoder.onnx``: the id streams and ``shape``
in, the three normalised feature streams out. The time axis (and N) are dynamic;
opset 17. The normalisation and the invertible feature transform stay in numpy
(:mod:`.runtime`), so the runtime needs no torch when onnxruntime is present.

The graphs are traced from :func:`.layers.planar_copy` of the model: every 1-D block as a
2-D one of height 1, which onnxruntime's blocked-layout CPU kernels run faster (the same
outputs within 1e-5).
"""

from __future__ import annotations

import os
import warnings
from typing import Dict, List, Tuple

import torch
from torch import nn

from ..core.sequence import HAND_DIM, OBJECT_DIM
from .checkpoint import load_model_dir
from .features import CONDITION_DIM
from .layers import planar_copy
from .runtime import FEATURE_INPUTS, ONNX_FILES, PLACEMENT_INPUT, SHAPE_INPUT
from .tokenizer import HOITokenizer

OPSET = 17
FEATURE_OUTPUTS = ("out_hand_left", "out_hand_right", "out_object")


class ShapeGraph(nn.Module):
    """Object points [+ placement condition] -> the object condition c_o (1, D)."""

    def __init__(self, model: HOITokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, points: torch.Tensor, *placement: torch.Tensor) -> torch.Tensor:
        return self.model.shape_feature(points, *placement)


class EncoderGraph(nn.Module):
    """Normalised features + c_o -> token ids per stream (tuple in key order)."""

    def __init__(self, model: HOITokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, left: torch.Tensor, right: torch.Tensor, obj: torch.Tensor,
                shape: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        ids = self.model.nearest_indices(self.model.encode_latents(left, right, obj, shape))
        return tuple(ids[k] for k in self.model.token_keys)


class DecoderGraph(nn.Module):
    """Token ids per stream + c_o -> normalised (left, right, object) features."""

    def __init__(self, model: HOITokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, *inputs: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        keys = self.model.token_keys
        return self.model.decode_codes(dict(zip(keys, inputs[:len(keys)])), inputs[len(keys)])


def _example(model: HOITokenizer, steps: int = 8, points: int = 64):
    frames = steps * model.config.downsample
    feats = (torch.zeros(1, frames, HAND_DIM), torch.zeros(1, frames, HAND_DIM),
             torch.zeros(1, frames, OBJECT_DIM))
    ids = tuple(torch.zeros(1, steps, dtype=torch.long) for _ in model.token_keys)
    extra = (torch.zeros(1, CONDITION_DIM),) if model.config.placement else ()
    return feats, ids, torch.zeros(1, points, 6), extra


def export_onnx(model: HOITokenizer, directory: str) -> List[str]:
    """Write ``shape.onnx``, ``encoder.onnx`` and ``decoder.onnx`` of ``model``."""
    feats, ids, points, extra = _example(model)
    model = planar_copy(model).eval()
    keys = list(model.token_keys)
    step_axis = {1: "steps"}
    paths = [os.path.join(directory, name) for name in ONNX_FILES]
    shape_graph = ShapeGraph(model)
    with torch.no_grad(), warnings.catch_warnings():
        # the length check is a Python-level guard; the runtime pads T to a multiple of f
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        shape = shape_graph(points, *extra)
        torch.onnx.export(shape_graph, (points, *extra), paths[0], dynamo=False,
                          input_names=["points", *([PLACEMENT_INPUT] if extra else [])],
                          output_names=[SHAPE_INPUT], dynamic_axes={"points": {1: "points"}},
                          opset_version=OPSET)
        enc_axes: Dict[str, Dict[int, str]] = {name: {1: "frames"} for name in FEATURE_INPUTS}
        enc_axes.update({k: step_axis for k in keys})
        torch.onnx.export(EncoderGraph(model), (*feats, shape), paths[1], dynamo=False,
                          input_names=[*FEATURE_INPUTS, SHAPE_INPUT], output_names=keys,
                          dynamic_axes=enc_axes, opset_version=OPSET)
        dec_axes: Dict[str, Dict[int, str]] = {k: step_axis for k in keys}
        dec_axes.update({name: {1: "frames"} for name in FEATURE_OUTPUTS})
        torch.onnx.export(DecoderGraph(model), (*ids, shape), paths[2], dynamo=False,
                          input_names=[*keys, SHAPE_INPUT], output_names=list(FEATURE_OUTPUTS),
                          dynamic_axes=dec_axes, opset_version=OPSET)
    return paths


def export_model_dir(directory: str) -> List[str]:
    """Export the model of a model directory next to its weights."""
    model = load_model_dir(directory)[0]
    return export_onnx(model, directory)
