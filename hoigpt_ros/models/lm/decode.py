"""Decoding the language model: onnxruntime with a KV cache, or torch ``generate``.

Both backends take a prompt (its text parts + ids after it) and a :class:`~.grammar.Grammar` per
request, and return the generated ids of each sample. Sampling: temperature, top-k and
top-p over the grammar's allowed ids, drawn from a generator seeded by ``seed`` (greedy
when ``temperature`` is 0). ``callback(sample, token)`` is called for every new id (for
streaming feedback); a ``should_stop()`` returning True ends the loop early (cancellation).

:class:`OnnxLM` runs ``lm_encoder.onnx`` once, then ``lm_decoder.onnx`` once per
position for all samples together; :class:`TorchLM` calls ``transformers``'
``generate`` with the grammar as a logits processor (the reference the ONNX path is
checked against, and the fallback when no graphs were exported).
"""

from __future__ import annotations

import os
from typing import Any, Callable, List, Optional, Sequence

import numpy as np

from ...core.errors import MODEL_ERROR, HOIError
from .export import DECODER_FILE, ENCODER_FILE, io_names
from .grammar import Grammar
from .model import LMConfig

Callback = Optional[Callable[[int, int], None]]
StopCheck = Optional[Callable[[], bool]]


def prompt_part(cfg: LMConfig, vocab: Any, encoder: Any, prompt: Sequence[str]
                ) -> np.ndarray:
    """Read the text part of a prompt (its parts one by one, then concatenated).

    minilm reader: (L, 384) float32 MiniLM states of each part (``encoder``, a
    :class:`~hoigpt_ros.models.pretrained_text.SentenceEncoder`, caches them); none:
    (L,) int64 text ids. At most ``cfg.max_prompt_tokens`` per part; L may be 0.
    """
    parts = [p for p in prompt if p]
    if cfg.prompt_reader == "minilm":
        if not parts:
            return np.zeros((0, 384), np.float32)
        return np.concatenate(encoder.cached_states(parts, cfg.max_prompt_tokens))
    ids = [i for p in parts for i in vocab.encode_text(p)[:cfg.max_prompt_tokens]]
    return np.asarray(ids, np.int64)


class PromptReader:
    """The prompt's text part for one backend (loads MiniLM on first use)."""

    def __init__(self, cfg: LMConfig, vocab: Any) -> None:
        self.cfg, self.vocab = cfg, vocab
        self._encoder = None

    def text_part(self, prompt: Sequence[str]) -> np.ndarray:
        """See :func:`prompt_part`."""
        if self.cfg.prompt_reader == "minilm" and self._encoder is None:
            from ..pretrained_text import shared_encoder
            self._encoder = shared_encoder()
        return prompt_part(self.cfg, self.vocab, self._encoder, prompt)


def sample_next(logits: np.ndarray, allowed: np.ndarray, rng: np.random.Generator,
                temperature: float, top_k: int = 0, top_p: float = 1.0) -> int:
    """One id from ``logits`` restricted to ``allowed`` (greedy when temperature <= 0)."""
    scores = np.where(allowed, logits.astype(np.float64), -np.inf)
    if temperature <= 0:
        return int(np.argmax(scores))
    scores = scores / temperature
    if top_k and top_k < int(allowed.sum()):
        cut = np.partition(scores, -top_k)[-top_k]
        scores = np.where(scores >= cut, scores, -np.inf)
    probs = np.exp(scores - scores.max())
    probs /= probs.sum()
    if top_p < 1.0:
        order = np.argsort(-probs)
        keep = np.cumsum(probs[order]) - probs[order] < top_p
        trimmed = np.zeros_like(probs)
        trimmed[order[keep]] = probs[order[keep]]
        probs = trimmed / trimmed.sum()
    return int(rng.choice(len(probs), p=probs))


class OnnxLM:
    """The exported graphs plus the embedding tables (numpy) of a model directory."""

    name = "onnxruntime"

    def __init__(self, directory: str, cfg: LMConfig, vocab: Any,
                 threads: Optional[int] = None) -> None:
        import onnxruntime as ort
        from safetensors.numpy import load_file
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads or 1)
        opts.inter_op_num_threads = 1
        try:
            self.encoder, self.decoder = (
                ort.InferenceSession(os.path.join(directory, f), opts,
                                     providers=["CPUExecutionProvider"])
                for f in (ENCODER_FILE, DECODER_FILE))
            weights = load_file(os.path.join(directory, "model.safetensors"))
        except Exception as exc:  # onnxruntime raises its own exception types
            raise HOIError(f"cannot load the language model graphs in {directory}: {exc}",
                           ENCODER_FILE, MODEL_ERROR) from exc
        self.table = weights["t5.shared.weight"]
        self.reader_w = weights.get("reader.weight")
        self.reader_b = weights.get("reader.bias")
        self.cfg, self.vocab, self.reader = cfg, vocab, PromptReader(cfg, vocab)
        self.layers = sum(1 for i in self.decoder.get_inputs() if i.name.startswith("past_k_"))
        past = [i for i in self.decoder.get_inputs() if i.name == "past_k_0"][0]
        self.heads, self.d_kv = int(past.shape[1]), int(past.shape[3])

    def embeds(self, text: Sequence[str], ids: Sequence[int]) -> np.ndarray:
        """(1, S, D) encoder input of a prompt."""
        part = self.reader.text_part(text)
        if self.cfg.prompt_reader == "minilm":
            text_emb = part @ self.reader_w.T + self.reader_b if len(part) else \
                np.zeros((0, self.table.shape[1]), np.float32)
        else:
            text_emb = self.table[part]
        out = np.concatenate([text_emb, self.table[np.asarray(list(ids), np.int64)]])
        if not len(out):
            out = self.table[[self.vocab.pad]]
        return out[None].astype(np.float32)

    def generate(self, text: Sequence[str], ids: Sequence[int], grammars: Sequence[Grammar],
                 seed: int = 0, temperature: float = 1.0, top_k: int = 0, top_p: float = 1.0,
                 max_new: int = 400, callback: Callback = None, should_stop: StopCheck = None
                 ) -> List[List[int]]:
        """Generate the ids (without the start id) of ``len(grammars)`` samples."""
        n = len(grammars)
        embeds = self.embeds(text, ids)
        mask = np.ones(embeds.shape[:2], np.int64)
        cross_names, past_names, _ = io_names(self.layers)
        cross = self.encoder.run(None, {"embeds": embeds, "mask": mask})
        feed = {name: np.repeat(kv, n, axis=0) for name, kv in zip(cross_names, cross)}
        feed["mask"] = np.repeat(mask, n, axis=0)
        past = [np.zeros((n, self.heads, 0, self.d_kv), np.float32) for _ in past_names]
        tokens = np.full((n, 1), self.vocab.pad, np.int64)
        rng = np.random.default_rng(seed)
        out: List[List[int]] = [[] for _ in range(n)]
        done = [False] * n
        for _ in range(max_new):
            if should_stop is not None and should_stop():
                break
            feed.update(dict(zip(past_names, past)), token=tokens)
            logits, *past = self.decoder.run(None, feed)
            for row in range(n):
                if done[row]:
                    tokens[row, 0] = self.vocab.eos
                    continue
                token = sample_next(logits[row, 0], grammars[row].mask(out[row]), rng,
                                    temperature, top_k, top_p)
                out[row].append(token)
                tokens[row, 0] = token
                done[row] = grammars[row].is_complete(out[row])
                if callback is not None:
                    callback(row, token)
            if all(done):
                break
        return out


class TorchLM:
    """``transformers`` ``generate`` over the torch model (the reference backend)."""

    name = "torch"

    def __init__(self, model: Any, cfg: LMConfig, vocab: Any) -> None:
        self.model, self.cfg, self.vocab = model.eval(), cfg, vocab
        self.reader = PromptReader(cfg, vocab)

    def inputs(self, text: Sequence[str], ids: Sequence[int]):
        """(embeds, mask) torch tensors of a prompt."""
        import torch
        part = torch.from_numpy(self.reader.text_part(text))[None]
        hoi = torch.as_tensor([list(ids)], dtype=torch.int64).reshape(1, -1)
        with torch.no_grad():
            return self.model.encoder_inputs(part, torch.ones(part.shape[:2], dtype=torch.bool),
                                             hoi, torch.ones(hoi.shape, dtype=torch.bool))

    def generate(self, text: Sequence[str], ids: Sequence[int], grammars: Sequence[Grammar],
                 seed: int = 0, temperature: float = 1.0, top_k: int = 0, top_p: float = 1.0,
                 max_new: int = 400, callback: Callback = None, should_stop: StopCheck = None
                 ) -> List[List[int]]:
        """Generate the ids (without the start id) of ``len(grammars)`` samples."""
        import torch
        from transformers import LogitsProcessorList, StoppingCriteria, StoppingCriteriaList
        from .grammar import logits_processor
        embeds, mask = self.inputs(text, ids)
        n = len(grammars)
        torch.manual_seed(int(seed))
        greedy = temperature <= 0
        seen = [0] * n

        class _Stream(StoppingCriteria):
            def __call__(self, input_ids, scores, **kwargs):
                if callback is not None:
                    for row in range(input_ids.shape[0]):
                        for tok in input_ids[row, 1 + seen[row]:].tolist():
                            callback(row, int(tok))
                        seen[row] = input_ids.shape[1] - 1
                stop = bool(should_stop()) if should_stop is not None else False
                return torch.full((input_ids.shape[0],), stop, dtype=torch.bool)

        kwargs = dict(do_sample=not greedy, max_new_tokens=int(max_new),
                      num_return_sequences=n, eos_token_id=self.vocab.eos,
                      pad_token_id=self.vocab.pad, decoder_start_token_id=self.vocab.pad,
                      logits_processor=LogitsProcessorList([logits_processor(
                          lambda row: grammars[row])]),
                      stopping_criteria=StoppingCriteriaList([_Stream()]))
        if not greedy:
            kwargs.update(temperature=float(temperature), top_k=int(top_k) or None,
                          top_p=float(top_p))
        with torch.no_grad():
            result = self.model.t5.generate(inputs_embeds=embeds, attention_mask=mask.long(),
                                            **kwargs)
        rows = []
        for row in result.tolist():
            gen = row[1:]
            if self.vocab.eos in gen:
                gen = gen[:gen.index(self.vocab.eos) + 1]
            rows.append(gen)
        return rows
