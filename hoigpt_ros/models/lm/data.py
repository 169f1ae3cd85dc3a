"""The token corpus and the language model's training examples.

:func:`build_token_corpus` encodes every sequence of a corpus with the tokenizer once
(``tokens.npz`` + ``tokens.json``: code indices per 4-frame step, captions, segments
in steps). :class:`ExampleMaker` turns a tokenized sequence into one example of a task:

* ``t2hoi`` — a caption (of the whole sequence, or of a contiguous run of its actions,
  described with a random training template) -> the HOI span of those frames; half of
  the prompts name the duration;
* ``hoi2t`` — the HOI span -> its caption;
* ``predict`` — the first 20% of a span's steps -> the rest (HOIGPT's prediction);
* ``interpolate`` — the first and last 25% with ``<HOI_MASK>`` between -> the middle;
* ``hands`` — the span with every hand token masked -> the full span (Table 5);
* ``span`` — T5 span corruption over HOI spans (with their caption as plain prompt
  text half of the time) and over caption text, for the pre-training stage.

Spans are at most ``max_steps`` steps: the short-to-long curriculum raises it by stage.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...core.errors import InvalidInput
from ...data.captions import TRAIN_TEMPLATES, describe, object_display_name
from .prompts import instruction, unconditional
from .vocab import HOIVocab

TOKENS_NPZ, TOKENS_JSON = "tokens.npz", "tokens.json"
PREDICT_GIVEN = 0.2
INTERP_KEEP = 0.25
SPAN_DENSITY, SPAN_MEAN = 0.15, 3.0


def kept_steps(num_steps: int, mode: str) -> Tuple[int, int]:
    """Token steps a ``mode`` completion is given at the start and at the end.

    ``predict``: the first ``PREDICT_GIVEN`` of them (at least one); ``interpolate``:
    ``INTERP_KEEP`` at each end (at least one); otherwise none.
    """
    w = int(num_steps)
    if mode == "predict":
        return max(1, int(round(PREDICT_GIVEN * w))), 0
    if mode == "interpolate":
        keep = max(1, int(round(INTERP_KEEP * w)))
        return keep, keep
    return 0, 0


@dataclass
class TokenizedSequence:
    """One sequence as code indices: ``codes`` (W, 3) [left hand, right hand, object]."""

    seq_id: str
    split: str
    codes: np.ndarray
    captions: List[str]
    heldout: List[str]
    segments: List[Dict[str, Any]]  # verb, hands, start/end in steps (end exclusive)
    object_id: str
    num_frames: int
    fps: float

    @property
    def object_name(self) -> str:
        """Readable object noun ('mug')."""
        return object_display_name(self.object_id)


def build_token_corpus(corpus_dir: str, tokenizer_dir: str, out_dir: str,
                       progress: bool = True) -> Dict[str, Any]:
    """Encode every sequence of ``corpus_dir`` with the tokenizer; write the token corpus."""
    from ...core.progress import progress_bar
    from ...data.corpus_io import CorpusReader
    from ..runtime import TokenizerRuntime
    reader, rt = CorpusReader(corpus_dir), TokenizerRuntime(tokenizer_dir)
    down = rt.config.downsample
    ids = reader.ids()
    codes, entries = [], []
    for seq_id in progress_bar(ids, desc="tokenize", unit="seq", enabled=progress):
        seq = reader.get(seq_id)
        tok = rt.encode(seq)
        codes.append(np.stack([tok[k] for k in rt.token_keys], axis=1).astype(np.int16))
        segs = [dict(verb=s["verb"], hands=s["hands"], start=int(s["start"]) // down,
                     end=-(-int(s["end"]) // down)) for s in seq.meta.get("segments") or []]
        entries.append(dict(id=seq_id, split=seq.meta.get("split", "train"),
                            captions=list(seq.captions),
                            heldout=list(seq.meta.get("heldout_captions") or []),
                            segments=segs, object_id=seq.object_id,
                            num_frames=seq.num_frames, fps=float(seq.fps)))
    os.makedirs(out_dir, exist_ok=True)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in codes])]).astype(np.int64)
    np.savez_compressed(os.path.join(out_dir, TOKENS_NPZ), codes=np.concatenate(codes),
                        offsets=offsets)
    doc = dict(format="hoigpt-token-corpus", corpus=reader.manifest.get("generator"),
               seed=reader.manifest.get("seed"), tokenizer=os.path.basename(
                   os.path.normpath(tokenizer_dir)), downsample=down,
               hand_codes=rt.config.hand_codes, object_codes=rt.config.object_codes,
               sequences=entries)
    with open(os.path.join(out_dir, TOKENS_JSON), "w", encoding="utf-8") as fh:
        json.dump(doc, fh)
    return dict(sequences=len(entries), steps=int(offsets[-1]))


def load_token_corpus(directory: str, split: Optional[str] = None
                      ) -> Tuple[List[TokenizedSequence], Dict[str, Any]]:
    """Sequences of a token corpus (one split, or all) and its header."""
    try:
        with open(os.path.join(directory, TOKENS_JSON), encoding="utf-8") as fh:
            doc = json.load(fh)
        with np.load(os.path.join(directory, TOKENS_NPZ), allow_pickle=False) as z:
            codes, offsets = z["codes"].astype(np.int64), z["offsets"]
    except (OSError, ValueError, KeyError) as exc:
        raise InvalidInput(f"cannot read the token corpus in {directory}: {exc}",
                           "tokens") from exc
    out = []
    for i, e in enumerate(doc.pop("sequences")):
        if split is not None and e["split"] != split:
            continue
        out.append(TokenizedSequence(e["id"], e["split"], codes[offsets[i]:offsets[i + 1]],
                                     e["captions"], e["heldout"], e["segments"],
                                     e["object_id"], int(e["num_frames"]), float(e["fps"])))
    return out, doc


@dataclass
class Example:
    """Prompt text, ids after it (HOI, or corrupted text), the target ids (ending ``</s>``).

    The ids after the text are embedded by T5's own table whatever the prompt reader.
    """

    task: str
    text: Tuple[str, ...]  # prompt parts (see prompts.instruction)
    hoi: List[int]
    target: List[int]
    clauses: Tuple[Tuple[str, str], ...] = ()  # (verb, hands) of a hoi2t span's caption
    object_id: str = ""


class ExampleMaker:
    """Training examples of a vocabulary (see the module docstring)."""

    def __init__(self, vocab: HOIVocab, frames_per_step: int = 4, fps: float = 30.0,
                 prompt_dropout: float = 0.0) -> None:
        self.vocab, self.frames_per_step, self.fps = vocab, frames_per_step, fps
        self.prompt_dropout = float(prompt_dropout)

    # --------------------------------------------------------- spans
    def hoi_ids(self, codes: np.ndarray, wrap: bool = True) -> List[int]:
        """(W, 3) code indices -> LM ids (``<HOI> ... </HOI>`` when ``wrap``)."""
        keys = self.vocab.layout.keys
        return self.vocab.layout.flatten({k: codes[:, i] for i, k in enumerate(keys)}, wrap)

    def crop(self, seq: TokenizedSequence, max_steps: int, rng: np.random.Generator
             ) -> Tuple[np.ndarray, str, Tuple[Tuple[str, str], ...]]:
        """Pick a span of at most ``max_steps`` steps, its caption and the caption's clauses.

        The caption uses the training templates; the clauses are its (verb, hands) pairs.
        """
        w = len(seq.codes)
        whole = tuple((str(s["verb"]), str(s["hands"])) for s in seq.segments)
        if w <= max_steps and (rng.random() < 0.5 or not seq.segments):
            return seq.codes, str(rng.choice(seq.captions)), whole
        segs = seq.segments
        if not segs:
            start = int(rng.integers(0, w - max_steps + 1))
            return seq.codes[start:start + max_steps], str(rng.choice(seq.captions)), ()
        spans = {(i, j): self._bounds(segs, i, j, w) for i in range(len(segs))
                 for j in range(i, len(segs))}
        runs = [ij for ij, (lo, hi) in spans.items() if hi - lo <= max_steps]
        if not runs:  # one action longer than the window: its first max_steps steps
            i = j = int(rng.integers(len(segs)))
            lo = spans[(i, j)][0]
            bounds = (lo, lo + max_steps)
        else:
            i, j = runs[int(rng.integers(len(runs)))]
            bounds = spans[(i, j)]
        clauses = [(s["verb"], s["hands"]) for s in segs[i:j + 1]]
        template = TRAIN_TEMPLATES[int(rng.integers(len(TRAIN_TEMPLATES)))]
        caption = describe(clauses, seq.object_name, (template,))[0]
        return seq.codes[bounds[0]:bounds[1]], caption, tuple(clauses)

    @staticmethod
    def _bounds(segs: Sequence[Dict[str, Any]], i: int, j: int, w: int) -> Tuple[int, int]:
        lo = 0 if i == 0 else int(segs[i]["start"])
        hi = w if j == len(segs) - 1 else int(segs[j]["end"])
        return lo, max(lo + 1, min(hi, w))

    def seconds(self, steps: int) -> float:
        """Duration of ``steps`` token steps."""
        return steps * self.frames_per_step / self.fps

    def target_text(self, caption: str) -> List[int]:
        """Caption -> target ids."""
        return self.vocab.encode_text(caption) + [self.vocab.eos]

    # --------------------------------------------------------- tasks
    def make(self, task: str, seq: TokenizedSequence, max_steps: int,
             rng: np.random.Generator) -> Example:
        """One example of ``task`` from ``seq``."""
        codes, caption, clauses = self.crop(seq, max_steps, rng)
        eos = self.vocab.eos
        if task == "t2hoi":
            secs = self.seconds(len(codes)) if rng.random() < 0.5 else None
            # drawn only when enabled, so that runs without it keep their example stream
            if self.prompt_dropout > 0 and rng.random() < self.prompt_dropout:
                prompt = unconditional(secs, rng)
            else:
                prompt = instruction("t2hoi", caption, secs, rng)
            return Example(task, prompt, [], self.plan(clauses) + self.hoi_ids(codes) + [eos])
        if task == "hoi2t":
            return Example(task, instruction("hoi2t", rng=rng), self.hoi_ids(codes),
                           self.target_text(caption), clauses, seq.object_id)
        described = caption if rng.random() < 0.5 else ""
        if task == "predict":
            if len(codes) < 2:
                return self.make("t2hoi", seq, max_steps, rng)
            given = kept_steps(len(codes), task)[0]
            return Example(task, instruction("predict", described, rng=rng),
                           self.hoi_ids(codes[:given]), self.hoi_ids(codes[given:]) + [eos])
        if task == "interpolate":
            if len(codes) < 3:
                return self.make("t2hoi", seq, max_steps, rng)
            keep = kept_steps(len(codes), task)[0]
            middle = codes[keep:len(codes) - keep]
            lay = self.vocab.layout
            source = ([lay.hoi_start] + self.hoi_ids(codes[:keep], False)
                      + [lay.mask] * (3 * len(middle)) + self.hoi_ids(codes[-keep:], False)
                      + [lay.hoi_end])
            return Example(task, instruction("interpolate", described, rng=rng), source,
                           self.hoi_ids(middle) + [eos])
        if task == "hands":
            return Example(task, instruction("hands", described, rng=rng),
                           self.hands_masked(codes), self.hoi_ids(codes) + [eos])
        if task == "span":
            return self.span(codes, caption, rng)
        raise InvalidInput(f"unknown task {task!r}", "task")

    def plan(self, clauses: Sequence[Tuple[str, str]]) -> List[int]:
        """Return the hand-plan token of a caption's clauses ([] without plan tokens).

        A caption that names no hands (no clauses) plans both.
        """
        if not self.vocab.hand_plan:
            return []
        return [self.vocab.plan_id([hands for _, hands in clauses] or ["both"])]

    def hands_masked(self, codes: np.ndarray) -> List[int]:
        """Return the HOI span with every hand slot replaced by ``<HOI_MASK>``."""
        ids = self.hoi_ids(codes)
        lay = self.vocab.layout
        return [ids[0]] + [lay.mask if k % 3 != 2 else t for k, t in enumerate(ids[1:-1])] + [
            ids[-1]]

    def span(self, codes: np.ndarray, caption: str, rng: np.random.Generator) -> Example:
        """T5 span corruption over an HOI span, or over caption text."""
        if rng.random() < 0.25:
            text_ids = self.vocab.encode_text(caption)
            source, target = self.corrupt(text_ids, rng)
            return Example("span", (), source, target)
        source, target = self.corrupt(self.hoi_ids(codes), rng)
        return Example("span", (caption,) if rng.random() < 0.5 else (), source, target)

    def corrupt(self, ids: Sequence[int], rng: np.random.Generator
                ) -> Tuple[List[int], List[int]]:
        """(input with sentinels, target of sentinels + spans + ``</s>``)."""
        n = len(ids)
        n_mask = max(1, int(round(n * SPAN_DENSITY)))
        n_spans = max(1, min(16, int(round(n_mask / SPAN_MEAN))))
        starts = np.sort(rng.choice(max(1, n - 1), size=min(n_spans, max(1, n - 1)),
                                    replace=False))
        source, target, pos, k = [], [], 0, 0
        for s in starts:
            s = int(s)
            if s < pos:
                continue
            length = max(1, int(rng.poisson(SPAN_MEAN - 1)) + 1)
            e = min(n, s + length)
            source += list(ids[pos:s]) + [self.vocab.sentinel(k)]
            target += [self.vocab.sentinel(k)] + list(ids[s:e])
            pos, k = e, k + 1
        source += list(ids[pos:])
        return source, target + [self.vocab.eos]


def vocabulary_texts(seqs: Sequence[TokenizedSequence]) -> List[str]:
    """Text the SentencePiece model is trained on: captions, chained clauses, templates."""
    from .prompts import all_template_text
    texts = [c for s in seqs for c in s.captions]
    for s in seqs[:2000]:
        clauses = [(g["verb"], g["hands"]) for g in s.segments]
        for i in range(len(clauses)):
            texts += describe(clauses[i:i + 1], s.object_name)
    return texts + all_template_text()
