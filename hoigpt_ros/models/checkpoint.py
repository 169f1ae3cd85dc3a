"""Tokenizer model directories: safetensors weights + YAML config + JSON statistics.

A model directory holds ``model.safetensors`` (every parameter and buffer, the EMA
codebooks included), ``config.yaml`` (the ``model``/``loss``/``train`` sections it
was trained with) and ``normalization.json``; ``shape.onnx``/``encoder.onnx``/
``decoder.onnx`` are added by :mod:`.export`. Nothing in it is loaded through pickle.
A truncated or corrupt file, a missing or extra tensor or a tensor of the wrong shape
raises :class:`HOIError` naming the file and the tensor.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Mapping, Tuple

import torch
import yaml
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from ..core.config import read_model_document
from ..core.errors import MODEL_ERROR, HOIError
from .features import Normalizer
from .tokenizer import HOITokenizer, TokenizerConfig

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.yaml"
FORMAT = "hoigpt-tokenizer"
FORMAT_VERSION = 1


def _atomic_write(path: str, writer) -> None:
    tmp = path + ".tmp"
    writer(tmp)
    os.replace(tmp, path)


def save_model_dir(directory: str, model: HOITokenizer, normalizer: Normalizer,
                   config: Mapping[str, Any], meta: Mapping[str, Any] = ()) -> str:
    """Write weights, config and statistics into ``directory``; returns it."""
    os.makedirs(directory, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    _atomic_write(os.path.join(directory, WEIGHTS_FILE),
                  lambda p: save_file(state, p, metadata={"format": FORMAT}))
    doc: Dict[str, Any] = dict(format=FORMAT, version=FORMAT_VERSION)
    doc.update({k: v for k, v in dict(config).items() if k not in ("format", "version")})
    doc["model"] = model.config.to_dict()
    doc["meta"] = dict(meta)

    def write_yaml(path: str) -> None:
        with open(path, "w", encoding="utf-8") as fh:
            yaml.safe_dump(doc, fh, sort_keys=False)
    _atomic_write(os.path.join(directory, CONFIG_FILE), write_yaml)
    normalizer.save(directory)
    return directory


def read_config(directory: str) -> Dict[str, Any]:
    """Read the ``config.yaml`` of a model directory."""
    path = os.path.join(directory, CONFIG_FILE)
    if not os.path.isfile(path):
        raise HOIError(f"not a tokenizer model directory: {path} is missing", CONFIG_FILE,
                       MODEL_ERROR)
    return read_model_document(directory, FORMAT, CONFIG_FILE, CONFIG_FILE)


def load_weights(path: str) -> Dict[str, torch.Tensor]:
    """Read a safetensors file; a missing or corrupt file raises HOIError naming it."""
    if not os.path.isfile(path):
        raise HOIError(f"missing weights file {path}", os.path.basename(path), MODEL_ERROR)
    try:
        return load_file(path)
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise HOIError(f"cannot read {path} (truncated or corrupt?): {exc}",
                       os.path.basename(path), MODEL_ERROR) from exc


def check_state(path: str, expected: Mapping[str, torch.Tensor],
                found: Mapping[str, torch.Tensor]) -> None:
    """Raise HOIError naming the file and the first missing, extra or mis-shaped tensor."""
    name = os.path.basename(path)
    for key, ref in expected.items():
        if key not in found:
            raise HOIError(f"{path} lacks tensor '{key}'", f"{name}:{key}", MODEL_ERROR)
        if tuple(found[key].shape) != tuple(ref.shape):
            raise HOIError(f"{path}: tensor '{key}' has shape {tuple(found[key].shape)}, "
                           f"the config expects {tuple(ref.shape)}", f"{name}:{key}",
                           MODEL_ERROR)
    extra = sorted(set(found) - set(expected))
    if extra:
        raise HOIError(f"{path} has unexpected tensor '{extra[0]}'", f"{name}:{extra[0]}",
                       MODEL_ERROR)


def load_model_dir(directory: str) -> Tuple[HOITokenizer, Normalizer, Dict[str, Any]]:
    """Load (model in eval mode, normalizer, config document) from a model directory."""
    doc = read_config(directory)
    model = HOITokenizer(TokenizerConfig.from_dict(doc.get("model")))
    path = os.path.join(directory, WEIGHTS_FILE)
    state = load_weights(path)
    expected = model.state_dict()
    check_state(path, expected, state)
    model.load_state_dict({k: state[k].to(expected[k].dtype) for k in expected})
    model.eval()
    normalizer = Normalizer.load(directory)
    if normalizer.placement != model.config.placement:
        raise HOIError(f"{directory}: config.yaml says placement {model.config.placement} "
                       f"but normalization.json was written for placement "
                       f"{normalizer.placement}", "normalization.json")
    if normalizer.placement and normalizer.placement_yaw != model.config.placement_yaw:
        raise HOIError(f"{directory}: config.yaml says placement_yaw "
                       f"{model.config.placement_yaw} but normalization.json was written "
                       f"for placement_yaw {normalizer.placement_yaw}",
                       "normalization.json:placement_yaw")
    return model, normalizer, doc


CARD_FILE = "MODEL_CARD.md"


def write_model_card(directory: str, doc: Mapping[str, Any], params: int,
                     windows: int) -> str:
    """Write ``MODEL_CARD.md``: architecture, data, schedule and distance to the paper's."""
    model, train, meta = doc.get("model", {}), doc.get("train", {}), doc.get("meta", {})
    step, batch = int(meta.get("step", 0)), int(train.get("batch_size", 0))
    epochs = step * batch / max(1, windows)
    lines = [
        "# HOI tokenizer (hand-object-decomposed VQ-VAE)", "",
        f"- Config: `{doc.get('name', '?')}` — {doc.get('description', '')}",
        f"- Architecture: {model.get('architecture')}, cross-conditioning "
        f"{model.get('cross_condition')}, width {model.get('width')}, depth "
        f"{model.get('depth')}, {2 ** int(model.get('down_t', 2))}x temporal down-sampling",
        f"- Codebooks: hand {model.get('hand_codes')} x {model.get('code_dim')}, object "
        f"{model.get('object_codes')} x {model.get('code_dim')} (EMA mu {model.get('ema_mu')},"
        " dead-code reset); joint ablation: one codebook of "
        f"{model.get('joint_codes')}",
        f"- Trainable parameters: {params / 1e6:.2f} M; frozen PointNet with fixed random "
        f"weights (seed {model.get('pointnet_seed')}): no pretrained PointNet is shipped",
        f"- Data: {meta.get('data', '?')} ({windows} training windows of "
        f"{train.get('window')} frames)",
        f"- Trained: {step} of {train.get('steps')} steps, batch {batch} "
        f"(about {epochs:.1f} epochs over the windows); status {meta.get('status', '?')}",
        *([f"- Initialised from: `{meta['initialized_from']}` at its step "
           f"{meta.get('initialized_at_step', '?')} (`--init-from`; the steps above are "
           "this run's own)"] if meta.get("initialized_from") else []),
        "- Paper schedule: 2000 epochs on ARCTIC + GRAB, width 512, 32 A100s; this model "
        "is a small CPU-trained stand-in and is far from that schedule.",
        "- Files: model.safetensors, config.yaml, normalization.json "
        "(+ shape.onnx/encoder.onnx/decoder.onnx after `hoigpt export tokenizer`); "
        "no pickle.",
        "- Evaluate: `hoigpt eval tokenizer --runs DIR --data CORPUS --split test`.", ""]
    path = os.path.join(directory, CARD_FILE)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
    return path
