"""Language-model directories: safetensors weights, YAML config, the vocabulary.

A directory holds ``model.safetensors`` (the T5 and the prompt reader's projection),
``config.yaml`` (``format: hoigpt-language-model``; the ``model`` section, the training
config and what the run reached in ``meta``), ``t5_config.json`` (the T5 architecture),
``vocab.json`` + ``text.model`` (or the Flan-T5 tokenizer folder), and after
``hoigpt export lm`` the ONNX graphs ``lm_encoder.onnx`` / ``lm_decoder.onnx``. No
pickle. The tokenizer whose codes the model speaks is named in ``config.yaml``
(``tokenizer``) and found beside the directory.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Mapping, Tuple

import yaml

from ...core.config import read_model_document
from ...core.errors import MODEL_ERROR, HOIError
from .model import FORMAT, LMConfig, build_model
from .vocab import HOIVocab

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.yaml"
T5_CONFIG_FILE = "t5_config.json"  # the T5 architecture (also of a pretrained base)


def save_lm_dir(directory: str, model: Any, vocab: HOIVocab, cfg: LMConfig,
                train_doc: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
    """Write weights, config and vocabulary (atomically per file)."""
    from safetensors.torch import save_file
    os.makedirs(directory, exist_ok=True)
    state = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    tmp = os.path.join(directory, WEIGHTS_FILE + ".tmp")
    save_file(state, tmp)
    os.replace(tmp, os.path.join(directory, WEIGHTS_FILE))
    vocab.save(directory)
    model.t5.config.to_json_file(os.path.join(directory, T5_CONFIG_FILE))
    doc = dict(format=FORMAT, version=1, model=cfg.to_dict(),
               tokenizer=str(meta.get("token_corpus", {}).get("tokenizer") or "tokenizer"),
               train=dict(train_doc), meta=dict(meta))
    if train_doc.get("decoding"):
        doc["decoding"] = dict(train_doc["decoding"])  # the runtime's defaults (DecodingConfig)
    tmp = os.path.join(directory, CONFIG_FILE + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        yaml.safe_dump(doc, fh, sort_keys=False)
    os.replace(tmp, os.path.join(directory, CONFIG_FILE))


def read_lm_config(directory: str) -> Dict[str, Any]:
    """Read ``config.yaml`` of a language-model directory (HOIError when it is not one)."""
    return read_model_document(directory, FORMAT, "language_model", CONFIG_FILE)


def is_lm_dir(directory: str) -> bool:
    """Tell whether ``directory`` holds a language model's config and weights."""
    return (os.path.isfile(os.path.join(directory, CONFIG_FILE))
            and os.path.isfile(os.path.join(directory, WEIGHTS_FILE)))


def load_lm_dir(directory: str, train: bool = False) -> Tuple[Any, HOIVocab, Dict[str, Any]]:
    """(model, vocabulary, config document); the model in eval mode unless ``train``."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file
    from transformers import T5Config, T5ForConditionalGeneration
    doc = read_lm_config(directory)
    cfg = LMConfig.from_dict(doc.get("model"))
    vocab = HOIVocab.load(directory)
    try:
        t5_config = T5Config.from_json_file(os.path.join(directory, T5_CONFIG_FILE))
        state = load_file(os.path.join(directory, WEIGHTS_FILE))
    except (OSError, ValueError, SafetensorError) as exc:
        raise HOIError(f"cannot read the language model in {directory}: {exc}", WEIGHTS_FILE,
                       MODEL_ERROR) from exc
    model = build_model(cfg, vocab, T5ForConditionalGeneration(t5_config))
    missing, unexpected = model.load_state_dict(state, strict=False)
    # T5 ties its encoder/decoder embeddings to ``shared``: those keys may be absent
    missing = [k for k in missing if not k.endswith("embed_tokens.weight")]
    if missing or unexpected:
        raise HOIError(f"{directory}/{WEIGHTS_FILE} does not match its config: missing "
                       f"{missing[:3]}, unexpected {unexpected[:3]}", WEIGHTS_FILE,
                       MODEL_ERROR)
    model.train(train)
    return model, vocab, doc
