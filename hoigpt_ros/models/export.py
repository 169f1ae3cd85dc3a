"""ONNX export of the tokenizer's encoder (features -> token ids) and decoder.

``encoder.onnx``: inputs ``feat_hand_left`` (1, T, 99), ``feat_hand_right`` (1, T, 99),
``feat_object`` (1, T, 10) — normalised model-space features, T a multiple of the
down-sampling factor — ``points`` (1, N, 6) and, for placement-canonical models,
``placement`` (1, 4, the normalised placement condition); outputs one int64 (1, T / f)
id stream per token key. ``decoder.onnx``: the id streams, ``points`` [and
``placement``] in, the three normalised feature streams out. The time axis (and N)
are dynamic; opset 17. The normalisation and the invertible feature transform stay in
numpy (:mod:`.runtime`), so the runtime needs no torch when onnxruntime is present.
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
from .runtime import DECODER_FILE, ENCODER_FILE, FEATURE_INPUTS, PLACEMENT_INPUT
from .tokenizer import HOITokenizer

OPSET = 17
FEATURE_OUTPUTS = ("out_hand_left", "out_hand_right", "out_object")


class EncoderGraph(nn.Module):
    """Normalised features + points -> token ids per stream (tuple in key order)."""

    def __init__(self, model: HOITokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, left: torch.Tensor, right: torch.Tensor, obj: torch.Tensor,
                points: torch.Tensor, *placement: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        ids = self.model.encode_indices(left, right, obj, points, *placement)
        return tuple(ids[k] for k in self.model.token_keys)


class DecoderGraph(nn.Module):
    """Token ids per stream + points -> normalised (left, right, object) features."""

    def __init__(self, model: HOITokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, *inputs: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        keys = self.model.token_keys
        ids, points, placement = inputs[:len(keys)], inputs[len(keys)], inputs[len(keys) + 1:]
        return self.model.decode_indices(dict(zip(keys, ids)), points, *placement)


def _example(model: HOITokenizer, steps: int = 8, points: int = 64):
    frames = steps * model.config.downsample
    feats = (torch.zeros(1, frames, HAND_DIM), torch.zeros(1, frames, HAND_DIM),
             torch.zeros(1, frames, OBJECT_DIM))
    ids = tuple(torch.zeros(1, steps, dtype=torch.long) for _ in model.token_keys)
    extra = (torch.zeros(1, CONDITION_DIM),) if model.config.placement else ()
    return feats, ids, torch.zeros(1, points, 6), extra


def export_onnx(model: HOITokenizer, directory: str) -> List[str]:
    """Write ``encoder.onnx`` and ``decoder.onnx`` of ``model`` into ``directory``."""
    model = model.eval()
    feats, ids, points, extra = _example(model)
    keys = list(model.token_keys)
    cond_names = [PLACEMENT_INPUT] if extra else []
    time_axis = {1: "frames"}
    step_axis = {1: "steps"}
    enc_path = os.path.join(directory, ENCODER_FILE)
    dec_path = os.path.join(directory, DECODER_FILE)
    enc_axes: Dict[str, Dict[int, str]] = {name: time_axis for name in FEATURE_INPUTS}
    enc_axes.update({k: step_axis for k in keys}, points={1: "points"})
    with torch.no_grad(), warnings.catch_warnings():
        # the length check is a Python-level guard; the runtime pads T to a multiple of f
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(EncoderGraph(model), (*feats, points, *extra), enc_path,
                          dynamo=False, input_names=[*FEATURE_INPUTS, "points", *cond_names],
                          output_names=keys,
                          dynamic_axes=enc_axes, opset_version=OPSET)
        dec_axes: Dict[str, Dict[int, str]] = {k: step_axis for k in keys}
        dec_axes.update({name: time_axis for name in FEATURE_OUTPUTS}, points={1: "points"})
        torch.onnx.export(DecoderGraph(model), (*ids, points, *extra), dec_path, dynamo=False,
                          input_names=[*keys, "points", *cond_names],
                          output_names=list(FEATURE_OUTPUTS),
                          dynamic_axes=dec_axes, opset_version=OPSET)
    return [enc_path, dec_path]


def export_model_dir(directory: str) -> List[str]:
    """Export the model of a model directory next to its weights."""
    model = load_model_dir(directory)[0]
    return export_onnx(model, directory)
