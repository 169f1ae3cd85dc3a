"""The text-HOI evaluator: contrastive text and motion encoders (Guo et al. 2022 in spirit).

Every metric of the evaluation suite (FID, Diversity, R-Precision, MMDist, MModality)
is computed on this model's 512-d embeddings, as the text-to-motion lineage does with
its own evaluator:

* **motion**: the sequence's (T, 208) frames at 15 fps (``model.frame_stride``),
  normalised per column, beside their frame-to-frame differences and the object's
  bounding-box extents (3, sorted; the interaction includes what is held); two strided
  temporal convolutions (4x down),
  then a bidirectional GRU over the *valid* steps only (``pack_padded_sequence``, so
  padding never reaches the state), then a projection;
* **text**: either the frozen pretrained all-MiniLM-L6-v2 sentence vector with a
  trained projection (``model.text_encoder: minilm``), or word embeddings + a
  bidirectional GRU trained from scratch on the corpus' words (``scratch``);
* both end on the unit sphere; the loss is a symmetric InfoNCE in which captions that
  name the same canonical action chain count as positives of each other (a corpus has
  many motions per caption), so equal captions in a batch are not pushed apart.

A model directory holds ``model.safetensors``, ``config.yaml`` (``format:
hoigpt-evaluator``), ``normalization.json``, ``vocab.json`` (scratch text encoder) and
``MODEL_CARD.md``. Train with ``hoigpt train evaluator``.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..core.config import read_model_document, require_positive_ints, section_from_mapping
from ..core.errors import MODEL_ERROR, HOIError, InvalidInput
from ..core.sequence import FRAME_DIM, HOISequence

FORMAT = "hoigpt-evaluator"
TEXT_ENCODERS = ("minilm", "scratch")
EXTENT_DIM = 3
INPUT_DIM = 2 * FRAME_DIM + EXTENT_DIM
MAX_FRAMES = 400  # frames of a sequence the motion encoder reads (13.3 s at 30 fps)
_WORD = re.compile(r"[a-z]+|[0-9]+")
PAD, UNK = 0, 1


@dataclass
class EvaluatorConfig:
    """The ``model:`` section of an evaluator config."""

    text_encoder: str = "minilm"
    width: int = 256
    hidden: int = 256
    embed_dim: int = 512
    word_dim: int = 128
    max_words: int = 48
    dropout: float = 0.1
    frame_stride: int = 2  # the motion encoder reads every n-th frame (2: 15 fps)

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "EvaluatorConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "model")
        if cfg.text_encoder not in TEXT_ENCODERS:
            raise InvalidInput(f"must be one of {TEXT_ENCODERS}, got {cfg.text_encoder!r}",
                               "model.text_encoder")
        require_positive_ints(cfg, ("width", "hidden", "embed_dim", "word_dim", "max_words",
                                    "frame_stride"), "model")
        if not 0.0 <= float(cfg.dropout) < 1.0:
            raise InvalidInput(f"must be in [0, 1), got {cfg.dropout}", "model.dropout")
        return cfg


# ------------------------------------------------------------------ inputs
def object_extents(seq: HOISequence) -> np.ndarray:
    """Sorted bounding-box extents (3,) of the object's canonical cloud, metres (0: none)."""
    if seq.object_points is None or len(seq.object_points) == 0:
        return np.zeros(EXTENT_DIM, np.float32)
    pts = np.asarray(seq.object_points, dtype=np.float64)
    return np.sort(np.ptp(pts, axis=0))[::-1].astype(np.float32)


def words(text: str) -> List[str]:
    """Lower-case word tokens of a caption (the scratch text encoder's units)."""
    return _WORD.findall(str(text).lower())


def build_vocab(captions: Sequence[str], min_count: int = 1) -> List[str]:
    """Word list of the training captions: ``<pad>``, ``<unk>``, then by frequency."""
    counts: Dict[str, int] = {}
    for caption in captions:
        for w in words(caption):
            counts[w] = counts.get(w, 0) + 1
    ranked = sorted((w for w, c in counts.items() if c >= min_count),
                    key=lambda w: (-counts[w], w))
    return ["<pad>", "<unk>"] + ranked


@dataclass
class MotionStats:
    """Per-column mean and std of frames and frame differences (normalization.json)."""

    mean: np.ndarray
    std: np.ndarray
    dmean: np.ndarray
    dstd: np.ndarray

    @classmethod
    def fit(cls, frames: Sequence[np.ndarray], stride: int = 1) -> "MotionStats":
        """Fit on raw (T, 208) arrays read every ``stride``-th frame."""
        frames = [np.asarray(f)[::max(1, int(stride))] for f in frames]
        allf = np.concatenate(frames).astype(np.float64)
        diffs = np.concatenate([np.diff(f, axis=0) for f in frames if len(f) > 1])
        return cls(allf.mean(0), np.maximum(allf.std(0), 1e-3), diffs.mean(0),
                   np.maximum(diffs.std(0), 1e-4))

    def to_dict(self) -> Dict[str, List[float]]:
        """JSON-ready lists."""
        return {k: np.asarray(v, np.float64).tolist() for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> "MotionStats":
        """Inverse of :meth:`to_dict`; bad content raises HOIError(MODEL_ERROR)."""
        try:
            arrays = {k: np.asarray(doc[k], np.float64) for k in ("mean", "std", "dmean",
                                                                  "dstd")}
        except (KeyError, TypeError, ValueError) as exc:
            raise HOIError(f"bad evaluator normalization: {exc}", "normalization.json",
                           MODEL_ERROR) from exc
        if any(a.shape != (FRAME_DIM,) for a in arrays.values()):
            raise HOIError(f"normalization arrays must have {FRAME_DIM} values",
                           "normalization.json", MODEL_ERROR)
        return cls(**arrays)

    def motion_input(self, frames: np.ndarray, extents: np.ndarray, stride: int = 1
                     ) -> np.ndarray:
        """(T, 208) raw frames -> (T', INPUT_DIM) float32 model input.

        The first MAX_FRAMES frames, every ``stride``-th; differences between the kept
        frames (per kept step, so statistics fitted at one stride fit only it).
        """
        f = np.asarray(frames, dtype=np.float64)[:MAX_FRAMES:max(1, int(stride))]
        d = np.diff(f, axis=0, prepend=f[:1])
        ext = np.broadcast_to(np.asarray(extents, np.float64) * 10.0, (len(f), EXTENT_DIM))
        return np.concatenate([(f - self.mean) / self.std, (d - self.dmean) / self.dstd, ext],
                              axis=-1).astype(np.float32)


def pad_batch(items: Sequence[np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
    """Stack (T_i, D) arrays into (B, T_max, D), padding by repeating each last row."""
    lengths = np.asarray([len(a) for a in items], np.int64)
    out = np.zeros((len(items), int(lengths.max()), items[0].shape[1]), np.float32)
    for i, a in enumerate(items):
        out[i, :len(a)] = a
        out[i, len(a):] = a[-1]
    return out, lengths


# ------------------------------------------------------------------- model
def _torch_modules():
    import torch
    from torch import nn
    from torch.nn.utils.rnn import pack_padded_sequence

    def gru_summary(gru: nn.GRU, x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        packed = pack_padded_sequence(x, lengths.cpu(), batch_first=True, enforce_sorted=False)
        _, h = gru(packed)
        return torch.cat([h[-2], h[-1]], dim=-1)

    class MotionEncoder(nn.Module):
        def __init__(self, cfg: EvaluatorConfig) -> None:
            super().__init__()
            w = cfg.width
            self.conv = nn.Sequential(
                nn.Conv1d(INPUT_DIM, w, 4, 2, 1), nn.LeakyReLU(0.2), nn.Dropout(cfg.dropout),
                nn.Conv1d(w, w, 4, 2, 1), nn.LeakyReLU(0.2))
            self.gru = nn.GRU(w, cfg.hidden, batch_first=True, bidirectional=True)
            self.head = nn.Sequential(nn.Linear(2 * cfg.hidden, cfg.embed_dim),
                                      nn.LeakyReLU(0.2), nn.Linear(cfg.embed_dim,
                                                                   cfg.embed_dim))

        def forward(self, x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
            h = self.conv(x.transpose(1, 2)).transpose(1, 2)
            steps = torch.clamp(torch.div(lengths, 4, rounding_mode="floor"), 1, h.shape[1])
            return nn.functional.normalize(self.head(gru_summary(self.gru, h, steps)), dim=-1)

    class WordTextEncoder(nn.Module):
        def __init__(self, cfg: EvaluatorConfig, vocab_size: int) -> None:
            super().__init__()
            self.embed = nn.Embedding(vocab_size, cfg.word_dim, padding_idx=PAD)
            self.gru = nn.GRU(cfg.word_dim, cfg.hidden, batch_first=True, bidirectional=True)
            self.head = nn.Sequential(nn.Linear(2 * cfg.hidden, cfg.embed_dim),
                                      nn.LeakyReLU(0.2), nn.Linear(cfg.embed_dim,
                                                                   cfg.embed_dim))

        def forward(self, ids: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
            summary = gru_summary(self.gru, self.embed(ids), torch.clamp(lengths, min=1))
            return nn.functional.normalize(self.head(summary), dim=-1)

    class SentenceProjection(nn.Module):
        def __init__(self, cfg: EvaluatorConfig, in_dim: int) -> None:
            super().__init__()
            self.head = nn.Sequential(nn.Linear(in_dim, cfg.embed_dim), nn.LeakyReLU(0.2),
                                      nn.Dropout(cfg.dropout),
                                      nn.Linear(cfg.embed_dim, cfg.embed_dim))

        def forward(self, vectors: torch.Tensor) -> torch.Tensor:
            return nn.functional.normalize(self.head(vectors), dim=-1)

    return MotionEncoder, WordTextEncoder, SentenceProjection


def build_modules(cfg: EvaluatorConfig, vocab_size: int):
    """(motion encoder, text encoder) torch modules of ``cfg``."""
    from .pretrained_text import HIDDEN_DIM
    motion_cls, word_cls, proj_cls = _torch_modules()
    text = (proj_cls(cfg, HIDDEN_DIM) if cfg.text_encoder == "minilm"
            else word_cls(cfg, vocab_size))
    return motion_cls(cfg), text


class HOIEvaluator:
    """A loaded evaluator: ``embed_motions`` and ``embed_texts`` give unit 512-d vectors."""

    def __init__(self, cfg: EvaluatorConfig, stats: MotionStats, vocab: List[str],
                 motion: Any, text: Any, directory: str = "") -> None:
        self.cfg, self.stats, self.vocab, self.directory = cfg, stats, vocab, directory
        self.motion, self.text = motion.eval(), text.eval()
        self._index = {w: i for i, w in enumerate(vocab)}
        self._sentences = None

    def word_ids(self, texts: Sequence[str]) -> Tuple[np.ndarray, np.ndarray]:
        """(B, L) word ids and (B,) lengths of ``texts`` (unknown words: ``<unk>``)."""
        rows = [[self._index.get(w, UNK) for w in words(t)][:self.cfg.max_words] or [UNK]
                for t in texts]
        lengths = np.asarray([len(r) for r in rows], np.int64)
        ids = np.zeros((len(rows), int(lengths.max())), np.int64)
        for i, r in enumerate(rows):
            ids[i, :len(r)] = r
        return ids, lengths

    def text_inputs(self, texts: Sequence[str]) -> Tuple[Any, ...]:
        """Torch inputs of the text encoder for ``texts``."""
        import torch
        if self.cfg.text_encoder == "minilm":
            if self._sentences is None:
                from .pretrained_text import shared_encoder
                self._sentences = shared_encoder()
            return (torch.from_numpy(self._sentences.sentences(list(texts))),)
        ids, lengths = self.word_ids(texts)
        return torch.from_numpy(ids), torch.from_numpy(lengths)

    def motion_inputs(self, seqs: Sequence[HOISequence]) -> Tuple[Any, Any]:
        """Torch (B, T, D) input and (B,) lengths of ``seqs``."""
        import torch
        x, lengths = pad_batch([self.stats.motion_input(s.features(), object_extents(s),
                                                        self.cfg.frame_stride) for s in seqs])
        return torch.from_numpy(x), torch.from_numpy(lengths)

    def embed_texts(self, texts: Sequence[str], batch_size: int = 256) -> np.ndarray:
        """(B, 512) unit embeddings of captions."""
        import torch
        out = []
        with torch.no_grad():
            for i in range(0, len(texts), batch_size):
                out.append(self.text(*self.text_inputs(texts[i:i + batch_size])).numpy())
        return np.concatenate(out) if out else np.zeros((0, self.cfg.embed_dim), np.float32)

    def embed_motions(self, seqs: Sequence[HOISequence], batch_size: int = 64) -> np.ndarray:
        """(B, 512) unit embeddings of HOI sequences."""
        import torch
        out = []
        with torch.no_grad():
            for i in range(0, len(seqs), batch_size):
                out.append(self.motion(*self.motion_inputs(seqs[i:i + batch_size])).numpy())
        return np.concatenate(out) if out else np.zeros((0, self.cfg.embed_dim), np.float32)


# -------------------------------------------------------------- directory
def save_evaluator(directory: str, cfg: EvaluatorConfig, stats: MotionStats,
                   vocab: List[str], motion: Any, text: Any, meta: Mapping[str, Any]) -> None:
    """Write a model directory (see the module docstring)."""
    import yaml
    from safetensors.torch import save_file
    os.makedirs(directory, exist_ok=True)
    tensors = {f"motion.{k}": v.detach().contiguous() for k, v in motion.state_dict().items()}
    tensors.update({f"text.{k}": v.detach().contiguous() for k, v in text.state_dict().items()})
    save_file(tensors, os.path.join(directory, "model.safetensors"))
    with open(os.path.join(directory, "config.yaml"), "w", encoding="utf-8") as fh:
        yaml.safe_dump(dict(format=FORMAT, version=1, model=asdict(cfg), meta=dict(meta)), fh,
                       sort_keys=False)
    with open(os.path.join(directory, "normalization.json"), "w", encoding="utf-8") as fh:
        json.dump(stats.to_dict(), fh)
    with open(os.path.join(directory, "vocab.json"), "w", encoding="utf-8") as fh:
        json.dump(vocab, fh)


def read_evaluator_config(directory: str) -> Dict[str, Any]:
    """Read the ``config.yaml`` of an evaluator directory (HOIError when it is not one)."""
    return read_model_document(directory, FORMAT, "evaluator")


def load_evaluator(directory: str) -> HOIEvaluator:
    """Load an evaluator directory written by :func:`save_evaluator`."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file
    doc = read_evaluator_config(directory)
    cfg = EvaluatorConfig.from_dict(doc.get("model"))
    try:
        with open(os.path.join(directory, "normalization.json"), encoding="utf-8") as fh:
            stats = MotionStats.from_dict(json.load(fh))
        with open(os.path.join(directory, "vocab.json"), encoding="utf-8") as fh:
            vocab = [str(w) for w in json.load(fh)]
        tensors = load_file(os.path.join(directory, "model.safetensors"))
    except (OSError, ValueError, SafetensorError) as exc:
        raise HOIError(f"cannot load the evaluator in {directory}: {exc}", "evaluator",
                       MODEL_ERROR) from exc
    motion, text = build_modules(cfg, len(vocab))
    for prefix, module in (("motion.", motion), ("text.", text)):
        part = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
        try:
            module.load_state_dict(part)
        except RuntimeError as exc:
            raise HOIError(f"evaluator weights do not match its config: {exc}",
                           "model.safetensors", MODEL_ERROR) from exc
    return HOIEvaluator(cfg, stats, vocab, motion, text, directory)


def default_evaluator_dir() -> str:
    """``models/default/evaluator`` of the source tree or the installed share."""
    from ..resources import share_path
    return str(share_path("models", "default", "evaluator", must_exist=False))
