"""The HOI language model: a ``transformers`` T5 plus an optional pretrained prompt reader.

``model.prompt_reader: minilm`` reads the prompt's text through the frozen
all-MiniLM-L6-v2 (:mod:`..pretrained_text`): its last-layer token states, projected to
the T5 width, take the place of the text embeddings in the encoder input, so words the
corpus never used ("grab", "tip over") arrive with their pretrained meaning.
``none`` embeds the text ids with T5's own table. Either way the HOI block follows the
text in the encoder input, embedded by T5's table; outputs (HOI tokens or caption
pieces) always use the model's own vocabulary.

``model.pretrained``: a local Flan-T5 directory (Hugging Face layout); its weights and
tokenizer are used and the embeddings resized for the HOI tokens.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping, Optional, Tuple

import numpy as np

from ...core.config import require_positive_ints, section_from_mapping
from ...core.errors import InvalidInput
from .vocab import HOIVocab

PROMPT_READERS = ("minilm", "none")
FORMAT = "hoigpt-language-model"


@dataclass
class LMConfig:
    """The ``model:`` section of a language-model config."""

    d_model: int = 256
    d_ff: int = 1024
    d_kv: int = 64
    num_heads: int = 4
    num_layers: int = 4
    num_decoder_layers: int = 4
    dropout: float = 0.1
    feed_forward_proj: str = "gated-gelu"
    relative_attention_num_buckets: int = 32
    relative_attention_max_distance: int = 128
    prompt_reader: str = "minilm"
    pretrained: str = ""
    text_vocab_size: int = 1000
    max_prompt_tokens: int = 64
    max_steps: int = 96  # HOI triplets of one generated window (4 frames each: 12.8 s)

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "LMConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "model")
        require_positive_ints(cfg, ("d_model", "d_ff", "d_kv", "num_heads", "num_layers",
                                    "num_decoder_layers", "text_vocab_size",
                                    "max_prompt_tokens", "max_steps"), "model")
        if cfg.prompt_reader not in PROMPT_READERS:
            raise InvalidInput(f"must be one of {PROMPT_READERS}, got {cfg.prompt_reader!r}",
                               "model.prompt_reader")
        if cfg.feed_forward_proj not in ("relu", "gated-gelu"):
            raise InvalidInput(f"must be relu or gated-gelu, got {cfg.feed_forward_proj!r}",
                               "model.feed_forward_proj")
        if not 0.0 <= float(cfg.dropout) < 1.0:
            raise InvalidInput(f"must be in [0, 1), got {cfg.dropout}", "model.dropout")
        return cfg

    def to_dict(self) -> dict:
        """Plain mapping (YAML ready)."""
        return asdict(self)


def _module():
    import torch
    from torch import nn

    class HOILanguageModel(nn.Module):
        """T5 + prompt reader; :meth:`encoder_inputs` packs text and HOI rows."""

        def __init__(self, t5: Any, cfg: LMConfig, reader_dim: int) -> None:
            super().__init__()
            self.t5, self.cfg = t5, cfg
            width = t5.config.d_model
            self.reader = (nn.Linear(reader_dim, width) if cfg.prompt_reader == "minilm"
                           else None)

        def text_part(self, text: torch.Tensor) -> torch.Tensor:
            """(B, L, D): projected reader states (float input) or embedded text ids."""
            if self.reader is not None:
                return self.reader(text)
            return self.t5.shared(text)

        def encoder_inputs(self, text: torch.Tensor, text_mask: torch.Tensor,
                           hoi: torch.Tensor, hoi_mask: torch.Tensor
                           ) -> Tuple[torch.Tensor, torch.Tensor]:
            """Each row's valid text then its valid HOI ids, left-packed; (embeds, mask)."""
            parts = torch.cat([self.text_part(text), self.t5.shared(hoi)], dim=1)
            valid = torch.cat([text_mask, hoi_mask], dim=1)
            # stable order: valid positions first, in their original order
            order = torch.argsort((~valid).to(torch.int64), dim=1, stable=True)
            length = int(valid.sum(1).max().item())
            order = order[:, :max(length, 1)]
            embeds = torch.gather(parts, 1, order[..., None].expand(-1, -1, parts.shape[-1]))
            return embeds, torch.gather(valid, 1, order)

        def forward(self, text, text_mask, hoi, hoi_mask, labels, decoder_input_ids=None):
            embeds, mask = self.encoder_inputs(text, text_mask, hoi, hoi_mask)
            return self.t5(inputs_embeds=embeds, attention_mask=mask.long(), labels=labels,
                           decoder_input_ids=decoder_input_ids)

    return HOILanguageModel


def build_t5(cfg: LMConfig, vocab: HOIVocab):
    """Build a new T5 of ``cfg`` for ``vocab`` (or load a local pretrained one, resized)."""
    from transformers import T5Config, T5ForConditionalGeneration
    if cfg.pretrained:
        t5 = T5ForConditionalGeneration.from_pretrained(cfg.pretrained, local_files_only=True)
        t5.resize_token_embeddings(vocab.size)
        try:
            start = t5.config.decoder_start_token_id
        except AttributeError:  # a config that never set it (T5 starts from padding)
            start = None
        if start is None:
            t5.config.decoder_start_token_id = vocab.pad
        return t5
    config = T5Config(
        vocab_size=vocab.size, d_model=cfg.d_model, d_ff=cfg.d_ff, d_kv=cfg.d_kv,
        num_heads=cfg.num_heads, num_layers=cfg.num_layers,
        num_decoder_layers=cfg.num_decoder_layers, dropout_rate=cfg.dropout,
        feed_forward_proj=cfg.feed_forward_proj,
        relative_attention_num_buckets=cfg.relative_attention_num_buckets,
        relative_attention_max_distance=cfg.relative_attention_max_distance,
        pad_token_id=vocab.pad, eos_token_id=vocab.eos, decoder_start_token_id=vocab.pad)
    return T5ForConditionalGeneration(config)


def build_model(cfg: LMConfig, vocab: HOIVocab, t5: Any = None):
    """Build the full model (T5 + reader) of ``cfg``."""
    from ..pretrained_text import HIDDEN_DIM
    return _module()(t5 if t5 is not None else build_t5(cfg, vocab), cfg, HIDDEN_DIM)


def pad_rows(rows, pad: int, dtype=np.int64) -> Tuple[np.ndarray, np.ndarray]:
    """Right-pad integer rows to (B, L) with their validity mask (L >= 1)."""
    width = max([len(r) for r in rows] + [1])
    out = np.full((len(rows), width), pad, dtype=dtype)
    mask = np.zeros((len(rows), width), dtype=bool)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
        mask[i, :len(r)] = True
    return out, mask


MAX_GUIDANCE = 10.0


def check_in_range(value: Any, field: str, high: float, unit: str = "") -> float:
    """Return a number in [0, ``high``] as a float; InvalidInput naming ``field`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value) or not 0 <= value <= high:
        raise InvalidInput(f"must be a number in [0, {high:g}]{unit}, got {value!r}", field)
    return float(value)


def check_guidance(value: Any, field: str) -> float:
    """Return a guidance scale in [0, MAX_GUIDANCE] as a float; InvalidInput naming ``field``."""
    return check_in_range(value, field, MAX_GUIDANCE)


MAX_MIN_SECONDS = 12.0  # a floor no longer than one window of the default model


@dataclass
class DecodingConfig:
    """Decoding defaults of a model directory (``decoding`` in its config.yaml).

    ``guidance_scale``: classifier-free guidance of text to HOI (1: off). The logits of
    the prompt are pushed away from those of the prompt without its caption
    (:func:`.prompts.unconditional`) by this factor, which strengthens what the caption
    says over the motion prior; only meaningful for a model trained with
    ``train.prompt_dropout`` > 0 (it has seen that prompt). It costs a second decoder
    row per sample.

    ``min_seconds``: the shortest text-to-HOI sequence drawn when the request states no
    duration (0: the model may end after one step). Left to itself the shipped model also
    draws 0.3-1 s sequences, shorter than any it was trained on (2 s), which mostly show
    an approach; a 2 s floor made more of its samples do what the prompt says but fewer
    pass the robot gate (README), so the shipped model sets none.
    """

    guidance_scale: float = 1.0
    min_seconds: float = 0.0

    @classmethod
    def from_dict(cls, data: Optional[Any]) -> "DecodingConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "decoding")
        cfg.guidance_scale = check_guidance(cfg.guidance_scale, "decoding.guidance_scale")
        cfg.min_seconds = check_in_range(cfg.min_seconds, "decoding.min_seconds",
                                         MAX_MIN_SECONDS, " s")
        return cfg
