"""The training config: the YAML document's sections, merged over the defaults, validated."""

from __future__ import annotations

import copy
import logging
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple

import yaml

from ...core.config import section_from_mapping
from ...core.errors import InvalidInput
from ..losses import LossConfig
from ..refine import RefineConfig
from ..tokenizer import TokenizerConfig


STATE_FILE = "train_state.pt"


LOG_FILE = "train.log"


METRICS_FILE = "metrics.jsonl"


LOGGER = logging.getLogger("hoigpt.tokenizer")


# train.trainable: what a run optimises
TRAINABLE = ("all", "decoder")


@dataclass
class TrainConfig:
    """Optimisation schedule (the ``train:`` section of a tokenizer YAML config)."""

    steps: int = 20000
    batch_size: int = 64
    lr: float = 2e-4
    weight_decay: float = 0.0
    warmup_steps: int = 500
    decay_at: List[float] = field(default_factory=lambda: [0.6, 0.85])
    decay_gamma: float = 0.1
    grad_clip: float = 1.0
    val_every: int = 500
    val_batches: int = 8
    ckpt_every: int = 1000
    log_every: int = 50
    seed: int = 0
    window: int = 64
    stride: int = 16
    threads: int = 0
    keep_steps: List[int] = field(default_factory=list)
    # windows whose latents the k-means codebook fit at loss.quantize_start_step uses
    fit_windows: int = 1200
    # "all", or "decoder": encoders and codebooks stay fixed, so every training
    # window keeps its tokens and only their decoding is trained
    trainable: str = "all"

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "TrainConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "train")
        for name in ("steps", "batch_size", "window", "stride", "fit_windows"):
            if not isinstance(getattr(cfg, name), int) or getattr(cfg, name) < 1:
                raise InvalidInput(f"must be a positive integer, got {getattr(cfg, name)!r}",
                                   f"train.{name}")
        if not cfg.lr > 0:
            raise InvalidInput(f"must be > 0, got {cfg.lr}", "train.lr")
        if cfg.trainable not in TRAINABLE:
            raise InvalidInput(f"must be one of {TRAINABLE}, got {cfg.trainable!r}",
                               "train.trainable")
        keep = cfg.keep_steps
        if not isinstance(keep, list) or not all(
                isinstance(k, int) and not isinstance(k, bool) and k > 0 for k in keep):
            raise InvalidInput(f"must be a list of positive step numbers, got {keep!r}",
                               "train.keep_steps")
        return cfg

    def lr_at(self, step: int) -> float:
        """Learning rate of ``step``: linear warm-up, then step decays."""
        warm = min(1.0, (step + 1) / max(1, self.warmup_steps))
        decays = sum(step >= frac * self.steps for frac in self.decay_at)
        return self.lr * warm * self.decay_gamma ** decays


def _merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config(path: str, _seen: Tuple[str, ...] = ()) -> Dict[str, Any]:
    """Read a tokenizer YAML config with its ``base:`` configs merged underneath.

    ``base`` is one path or a list of paths, relative to the config's folder; a list is
    merged in order (each later one over the earlier), then the config's own keys over
    them. A config that reaches itself through its bases raises InvalidInput.
    """
    real = os.path.realpath(path)
    if real in _seen:
        raise InvalidInput(f"{path} includes itself through its bases", "base")
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "config") from exc
    if not isinstance(doc, dict):
        raise InvalidInput(f"{path} must hold a mapping", "config")
    bases = doc.pop("base", None) or []
    if isinstance(bases, str):
        bases = [bases]
    if not isinstance(bases, list) or not all(isinstance(b, str) for b in bases):
        raise InvalidInput(f"{path}: must be a path or a list of paths, got {bases!r}", "base")
    merged: Dict[str, Any] = {}
    for base in bases:
        merged = _merge(merged, load_config(os.path.join(os.path.dirname(path), base),
                                            _seen + (real,)))
    return _merge(merged, doc)


def parse_config(doc: Mapping[str, Any]) -> Tuple[TokenizerConfig, LossConfig, TrainConfig]:
    """Validate the ``model``, ``loss`` and ``train`` sections."""
    allowed = {"model", "loss", "train", "data", "name", "description", "format", "version",
               "meta", "refine"}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise InvalidInput(f"unknown section(s) {unknown}", unknown[0])
    RefineConfig.from_dict(doc.get("refine"))  # used by the runtime, checked here
    model, loss, train = (TokenizerConfig.from_dict(doc.get("model")),
                          LossConfig.from_dict(doc.get("loss")),
                          TrainConfig.from_dict(doc.get("train")))
    if train.trainable == "decoder" and loss.quantize_start_step > 0:
        raise InvalidInput("decoder-only training keeps the codebooks, so "
                           f"loss.quantize_start_step must be 0, got {loss.quantize_start_step}",
                           "train.trainable")
    return model, loss, train
