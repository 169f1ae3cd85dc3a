"""Decoding the language model: onnxruntime with a KV cache, or torch ``generate``.

Both backends take a prompt (its text parts + ids after it) and a :class:`~.grammar.Grammar` per
request, and return the generated ids of each sample. Sampling: temperature, top-k and
top-p over the grammar's allowed ids, drawn from a generator seeded by ``seed`` (greedy
when ``temperature`` is 0). ``callback(sample, token)`` is called for every new id (for
streaming feedback); a ``should_stop()`` returning True ends the loop early (cancellation).
Classifier-free guidance (``guidance`` != 1 with an ``unconditional`` prompt): each
position's logits are ``u + guidance * (c - u)``, ``c`` of the prompt and ``u`` of the
unconditional prompt read with the same generated ids, before the grammar and sampling.

:class:`OnnxLM` runs ``lm_encoder.onnx`` once, then ``lm_decoder.onnx`` once per
position for all samples together; :class:`TorchLM` calls ``transformers``'
``generate`` with the grammar as a logits processor (the reference the ONNX path is
checked against, and the fallback when no graphs were exported).
"""

from __future__ import annotations

import inspect
import os
from typing import Any, Callable, List, Optional, Sequence, Tuple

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


def guided_logits(logits: np.ndarray, n: int, guidance: float) -> np.ndarray:
    """(n, V) guided logits of (2n, V) rows: the prompt's n, then the unconditional n."""
    cond, uncond = logits[:n].astype(np.float64), logits[n:].astype(np.float64)
    return uncond + guidance * (cond - uncond)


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

    def batch_embeds(self, prompts: Sequence[Sequence[str]], ids: Sequence[int]
                     ) -> Tuple[np.ndarray, np.ndarray]:
        """(P, S, D) encoder inputs and (P, S) mask of prompts sharing ``ids``, padded."""
        parts = [self.embeds(text, ids)[0] for text in prompts]
        width = max(len(p) for p in parts)
        embeds = np.zeros((len(parts), width, parts[0].shape[1]), np.float32)
        mask = np.zeros((len(parts), width), np.int64)
        for row, part in enumerate(parts):
            embeds[row, :len(part)], mask[row, :len(part)] = part, 1
        return embeds, mask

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
                 max_new: int = 400, callback: Callback = None, should_stop: StopCheck = None,
                 guidance: float = 1.0, unconditional: Optional[Sequence[str]] = None
                 ) -> List[List[int]]:
        """Generate the ids (without the start id) of ``len(grammars)`` samples."""
        n = len(grammars)
        guided = unconditional is not None and guidance != 1.0
        # rows 0..n-1 read the prompt; with guidance rows n..2n-1 the unconditional one
        embeds, mask = self.batch_embeds([text, unconditional] if guided else [text], ids)
        rows = np.repeat(np.arange(len(embeds)), n)
        cross_names, past_names, _ = io_names(self.layers)
        cross = self.encoder.run(None, {"embeds": embeds, "mask": mask})
        feed = {name: kv[rows] for name, kv in zip(cross_names, cross)}
        feed["mask"] = mask[rows]
        past = [np.zeros((len(rows), self.heads, 0, self.d_kv), np.float32)
                for _ in past_names]
        tokens = np.full((len(rows), 1), self.vocab.pad, np.int64)
        rng = np.random.default_rng(seed)
        out: List[List[int]] = [[] for _ in range(n)]
        done = [False] * n
        for _ in range(max_new):
            if should_stop is not None and should_stop():
                break
            feed.update(dict(zip(past_names, past)), token=tokens)
            logits, *past = self.decoder.run(None, feed)
            scores = guided_logits(logits[:, 0], n, guidance) if guided else logits[:, 0]
            for row in range(n):
                if done[row]:
                    tokens[row::n, 0] = self.vocab.eos
                    continue
                token = sample_next(scores[row], grammars[row].mask(out[row]), rng,
                                    temperature, top_k, top_p)
                out[row].append(token)
                tokens[row::n, 0] = token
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

    def guidance_processor(self, unconditional: Sequence[str], ids: Sequence[int], n: int,
                           guidance: float) -> Any:
        """Return a LogitsProcessor guiding ``n`` rows away from the unconditional prompt.

        It runs the decoder over the unconditional prompt's encoding itself (its own KV
        cache, fed each row's newest id), so it must come before every other processor.
        """
        import torch
        from transformers import LogitsProcessor
        embeds, mask = self.inputs(unconditional, ids)
        t5 = self.model.t5
        with torch.no_grad():
            hidden = t5.encoder(inputs_embeds=embeds, attention_mask=mask.long())[0]
        hidden, mask = hidden.repeat(n, 1, 1), mask.long().repeat(n, 1)
        # transformers renamed past_key_values to cache (5.x)
        cache_name = "cache" if "cache" in inspect.signature(t5.forward).parameters \
            else "past_key_values"

        class _Guidance(LogitsProcessor):
            past: Any = None

            def __call__(self, input_ids: torch.Tensor, scores: torch.Tensor) -> torch.Tensor:
                fresh = input_ids if self.past is None else input_ids[:, -1:]
                with torch.no_grad():
                    out = t5(encoder_outputs=(hidden,), attention_mask=mask,
                             decoder_input_ids=fresh, use_cache=True,
                             **{cache_name: self.past})
                self.past = getattr(out, cache_name)
                uncond = out.logits[:, -1].to(scores.dtype)
                return uncond + guidance * (scores - uncond)

        return _Guidance()

    def generate(self, text: Sequence[str], ids: Sequence[int], grammars: Sequence[Grammar],
                 seed: int = 0, temperature: float = 1.0, top_k: int = 0, top_p: float = 1.0,
                 max_new: int = 400, callback: Callback = None, should_stop: StopCheck = None,
                 guidance: float = 1.0, unconditional: Optional[Sequence[str]] = None
                 ) -> List[List[int]]:
        """Generate the ids (without the start id) of ``len(grammars)`` samples."""
        import torch
        from transformers import (LogitsProcessorList, StoppingCriteria, StoppingCriteriaList,
                                  TemperatureLogitsWarper, TopKLogitsWarper, TopPLogitsWarper)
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

        processors = LogitsProcessorList([logits_processor(lambda row: grammars[row])])
        kwargs = dict(do_sample=not greedy, max_new_tokens=int(max_new),
                      num_return_sequences=n, eos_token_id=self.vocab.eos,
                      pad_token_id=self.vocab.pad, decoder_start_token_id=self.vocab.pad,
                      logits_processor=processors,
                      stopping_criteria=StoppingCriteriaList([_Stream()]))
        if unconditional is not None and guidance != 1.0:
            # generate's own warpers would run before the guidance: they come after it here
            processors.insert(0, self.guidance_processor(unconditional, ids, n, guidance))
            if not greedy:
                processors.append(TemperatureLogitsWarper(float(temperature)))
                if top_k:
                    processors.append(TopKLogitsWarper(int(top_k)))
                if top_p < 1.0:
                    processors.append(TopPLogitsWarper(float(top_p)))
                kwargs.update(temperature=1.0, top_k=0, top_p=1.0)
        elif not greedy:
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
