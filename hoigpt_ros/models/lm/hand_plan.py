"""Which hands act: read from the prompt, then held to while the motion is drawn.

The language model at the embedded scale does not read hand wording: for a one-hand
prompt it moves both hands onto the object about as often as for a two-hand prompt
(model card), in training templates and paraphrases alike, and a hand-plan token in
its output did not change that. The plan is therefore made outside the model, in two
parts stored beside it as ``hand_plan.npz``:

* :class:`HandPlanReader` — a linear classifier (left / right / both) over the frozen
  MiniLM token states of the prompt (mean- and max-pooled, standardised), fitted on the
  training captions. Pretrained text knowledge is what lets it read wording the captions
  never use ("left-handed", "using both palms").
* the *resting codes* — the hand codes a hand that never acts takes anywhere in the
  tokenized training split (:func:`resting_codes`). With a one-hand plan the grammar
  lets the other hand's slots take only those (:class:`~.grammar.Grammar` ``resting``),
  so that hand stays where idle hands stay, away from the object.

A prompt whose plan the reader is unsure of (top probability below ``min_confidence``)
gets no plan: the model decides, as without a reader.

Before the reader, :func:`stated_plan` looks for the side words themselves ("left",
"right", "both", "two-handed" …) where they name a hand: the pooled reader mixes the
clauses of a chain ("…using your right, then grip it with the left palm" read as right)
and misreads phrasings far from the captions' ("right-handed" read as left), while the
words are a small closed class whose meaning does not depend on the verb. Only prompts
that name no side are left to the reader.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ...core.errors import MODEL_ERROR, HOIError, InvalidInput
from ...core.sequence import HAND_SIDES  # hand slot 0 / 1 of a triplet

PLAN_FILE = "hand_plan.npz"
PLANS = ("left", "right", "both")
MIN_CONFIDENCE = 0.5


_HAND_NOUNS = frozenset(("hand", "hands", "palm", "palms", "one", "ones", "fingers",
                         "finger", "thumb", "arm", "arms", "fist", "grip", "side"))
_PLURAL_HAND_NOUNS = _HAND_NOUNS - {"one", "side"}  # "both hands", not "both one"
_USING = frozenset(("with", "using", "use", "by", "in", "via"))
_FILLERS = frozenset(("the", "your", "my", "its", "their", "his", "her", "just", "only",
                      "own", "a"))
_NEGATIONS = frozenset(("not", "without", "never", "instead", "rather", "except", "no"))
# "right" that is not a side: "right away", "right now", "right there" …
_NOT_A_SIDE_AFTER = frozenset(("away", "now", "there", "here", "above", "below", "behind",
                               "under", "up", "on", "side"))
_WORD = re.compile(r"[a-z]+(?:-[a-z]+)*|[,.;:!?]")  # punctuation ends a phrase


def _lowered(text: str) -> str:
    """``text`` in lower case with typographic apostrophes made plain."""
    return str(text).lower().replace("\u2019", "'")


def _side_of_word(words: List[str], i: int) -> Optional[str]:
    """Return the side ("left", "right", "both") word ``i`` names as a hand, else None."""
    w = words[i]
    if w in ("left-handed", "right-handed"):
        return w.split("-")[0]
    if w in ("two-handed", "bimanual", "bimanually", "both-handed"):
        return "both"
    nxt = words[i + 1] if i + 1 < len(words) else ""
    if w in ("left", "right"):
        if nxt in _NOT_A_SIDE_AFTER or words[i + 1:i + 3] == ["next", "to"]:
            return None
        if nxt in _HAND_NOUNS or nxt == "handed":
            return w
        j = i - 1
        while j >= 0 and words[j] in _FILLERS:
            j -= 1
        # "with your left", "using just the right"; not "to the left" or "turn it right"
        return w if j >= 0 and words[j] in _USING else None
    if w == "pair" and words[i + 1:i + 2] == ["of"] and \
            words[i + 2:i + 3] in (["hands"], ["palms"]):
        return "both"
    if w in ("both", "two", "each"):
        after = words[i + 1:i + 3]
        if nxt in _PLURAL_HAND_NOUNS or after[:2] == ["of", "your"]:
            return "both"
        if w == "both" and i > 0 and words[i - 1] in _USING and \
                (nxt in ("", "of") or not nxt.isalpha()):
            return "both"
    return None


def stated_plan(text: str) -> Optional[str]:
    """Return the plan the side words of ``text`` state ("left" for "…using just the left").

    Every mention counts (a chain naming the left hand in one clause and the right in
    another states "both"); a mention after a negation ("not", "without", "instead of")
    within three words does not. None when the prompt names no side.
    """
    words = _WORD.findall(_lowered(text).replace("n't", " not"))
    sides = set()
    for i in range(len(words)):
        side = _side_of_word(words, i)
        if side is None or _NEGATIONS & set(words[max(0, i - 3):i]):
            continue
        sides |= set(HAND_SIDES) if side == "both" else {side}
    if not sides:
        return None
    return "both" if len(sides) == 2 else sides.pop()


def without_hand_phrases(text: str) -> str:
    """``text`` (lower case, words and punctuation spaced) without the phrases naming a hand.

    A phrase is a side word that names a hand (as :func:`stated_plan` finds them) with the
    "with" / "using" and fillers before it and the hand noun after it: "put it down with
    your left hand" -> "put it down"; "turn it to the left" keeps its direction.
    """
    words = _WORD.findall(_lowered(text))
    drop = np.zeros(len(words), bool)
    for i in range(len(words)):
        if _side_of_word(words, i) is None:
            continue
        start, end = i, i + 1
        while start > 0 and words[start - 1] in _FILLERS:
            start -= 1
        if start > 0 and words[start - 1] in _USING:
            start -= 1
        if words[i] == "pair":
            end = i + 3
        elif words[i + 1:i + 3] == ["of", "your"]:
            end = i + 3
        if end < len(words) and (words[end] in _HAND_NOUNS or words[end] == "handed"):
            end += 1
        drop[start:end] = True
    return " ".join(w for w, d in zip(words, drop) if not d)


def plan_label(hands: Iterable[str]) -> str:
    """Return the plan ("left", "right", "both") of the hands a caption's clauses name."""
    sides = set()
    for h in hands:
        if h not in PLANS:
            raise InvalidInput(f"hands must be left, right or both, got {h!r}", "hands")
        sides |= set(HAND_SIDES) if h == "both" else {h}
    if not sides:
        return "both"
    return "both" if len(sides) == 2 else sides.pop()


def resting_codes(code_rows: Iterable[Tuple[np.ndarray, Iterable[str]]], hand_codes: int
                  ) -> np.ndarray:
    """Bool (hand_codes,): codes a never-acting hand takes in ``(codes (W, 3), hands)`` rows.

    ``hands`` are the plans of the sequence's clauses; the hand in none of them never
    acts, and each of its codes counts.
    """
    seen = np.zeros(int(hand_codes), dtype=bool)
    for codes, hands in code_rows:
        plan = plan_label(list(hands))
        for slot, side in enumerate(HAND_SIDES):
            if plan != "both" and plan != side:
                seen[np.asarray(codes)[:, slot]] = True
    return seen


def _pooled(states: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(B, 2D) mean- and max-pooled token states of a padded batch."""
    m = mask[..., None]
    mean = (states * m).sum(1) / np.maximum(m.sum(1), 1)
    top = np.where(m, states, -np.inf).max(1)
    return np.concatenate([mean, np.where(np.isfinite(top), top, 0.0)], 1).astype(np.float32)


@dataclass
class HandPlanReader:
    """Linear left / right / both classifier over pooled MiniLM states (see module)."""

    weight: np.ndarray          # (3, 2D)
    bias: np.ndarray            # (3,)
    mean: np.ndarray            # (2D,) feature standardisation
    scale: np.ndarray           # (2D,)
    resting: np.ndarray         # (hand_codes,) bool, see :func:`resting_codes`
    min_confidence: float = MIN_CONFIDENCE

    @staticmethod
    def features(texts: Sequence[str], encoder: Any = None, batch: int = 128) -> np.ndarray:
        """(B, 2D) pooled MiniLM token states of ``texts``."""
        if encoder is None:
            from ..pretrained_text import shared_encoder
            encoder = shared_encoder()
        out = [np.zeros((0, 2 * encoder.dim), np.float32)]
        for i in range(0, len(texts), batch):
            states, mask = encoder.token_states(list(texts[i:i + batch]))
            out.append(_pooled(states, mask))
        return np.concatenate(out)

    @classmethod
    def fit(cls, features: np.ndarray, plans: Sequence[str], resting: np.ndarray,
            l2: float = 1e-4, seed: int = 0) -> "HandPlanReader":
        """Fit by L-BFGS on cross-entropy + ``l2`` on the weights (standardised features)."""
        import torch
        x = np.asarray(features, np.float32)
        if len(x) != len(plans) or len(x) == 0:
            raise InvalidInput(f"{len(x)} feature rows for {len(plans)} plans", "plans")
        y = torch.tensor([PLANS.index(p) for p in plans])
        mean, scale = x.mean(0), x.std(0) + 1e-6
        xt = torch.from_numpy((x - mean) / scale)
        torch.manual_seed(seed)
        lin = torch.nn.Linear(x.shape[1], len(PLANS))
        opt = torch.optim.LBFGS(lin.parameters(), max_iter=300, line_search_fn="strong_wolfe")

        def closure():
            opt.zero_grad()
            loss = torch.nn.functional.cross_entropy(lin(xt), y) \
                + l2 * (lin.weight ** 2).sum()
            loss.backward()
            return loss

        opt.step(closure)
        return cls(lin.weight.detach().numpy().copy(), lin.bias.detach().numpy().copy(),
                   mean, scale, np.asarray(resting, bool))

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """Return each row's plan probability, (B, 3) for left, right, both."""
        z = ((np.asarray(features, np.float32) - self.mean) / self.scale) @ self.weight.T
        z = z + self.bias
        z = np.exp(z - z.max(1, keepdims=True))
        return z / z.sum(1, keepdims=True)

    def read(self, text: str, encoder: Any = None) -> Tuple[Optional[str], float]:
        """(plan or None when unsure, its probability) of one prompt."""
        p = self.probabilities(self.features([text], encoder))[0]
        k = int(np.argmax(p))
        return (PLANS[k] if p[k] >= self.min_confidence else None), float(p[k])

    def resting_slots(self, plan: Optional[str]) -> List[Optional[np.ndarray]]:
        """Per hand slot (left, right): the codes it may take under ``plan`` (None: any)."""
        if plan not in ("left", "right"):
            return [None, None]
        return [None if side == plan else self.resting for side in HAND_SIDES]

    def save(self, directory: str) -> str:
        """Write ``hand_plan.npz`` into ``directory``; returns its path."""
        path = os.path.join(directory, PLAN_FILE)
        np.savez(path, weight=self.weight, bias=self.bias, mean=self.mean, scale=self.scale,
                 resting=self.resting, min_confidence=np.float64(self.min_confidence))
        return path

    @classmethod
    def load(cls, directory: str, hand_codes: int) -> Optional["HandPlanReader"]:
        """Return the reader stored in ``directory`` (None when it has none)."""
        path = os.path.join(directory, PLAN_FILE)
        if not os.path.isfile(path):
            return None
        try:
            with np.load(path) as z:
                reader = cls(z["weight"], z["bias"], z["mean"], z["scale"],
                             z["resting"].astype(bool), float(z["min_confidence"]))
        except (OSError, KeyError, ValueError) as exc:
            raise HOIError(f"{path} is not a hand-plan file: {exc}", PLAN_FILE,
                           MODEL_ERROR) from exc
        dim = reader.weight.shape[1] if reader.weight.ndim == 2 else -1
        if (reader.weight.shape != (len(PLANS), dim) or reader.bias.shape != (len(PLANS),)
                or reader.mean.shape != (dim,) or reader.scale.shape != (dim,)
                or reader.resting.shape != (int(hand_codes),) or not reader.resting.any()):
            raise HOIError(f"{path} does not fit this model ({hand_codes} hand codes)",
                           PLAN_FILE, MODEL_ERROR)
        return reader


def train_hand_plan(tokens_dir: str, lm_dir: str, progress: bool = True,
                    min_confidence: float = MIN_CONFIDENCE, captions_per_sequence: int = 0,
                    seed: int = 0) -> dict:
    """Fit the reader and the resting codes on a token corpus; write them into ``lm_dir``.

    The reader reads ``captions_per_sequence`` captions (drawn with ``seed``; 0: all) of
    each training sequence, labelled with its clauses' plan (MiniLM reads ~35 captions/s
    on 2 cores: all 25,865 of ``corpus_big`` in ~13 min); every caption of the validation
    split measures it. On the paraphrase prompts all captions read better than one per
    sequence (the model card). The token corpus must
    come from the tokenizer the model speaks (same hand codebook size).
    """
    from ...core.progress import progress_bar
    from .data import load_token_corpus
    from .vocab import HOIVocab
    if int(captions_per_sequence) < 0:
        raise InvalidInput(f"must be 0 (all) or more, got {captions_per_sequence}",
                           "captions_per_sequence")
    hand_codes = HOIVocab.load(lm_dir).layout.hand_codes
    split = {name: load_token_corpus(tokens_dir, name)[0] for name in ("train", "val")}
    if not split["train"]:
        raise InvalidInput(f"{tokens_dir} has no training sequences", "data")
    if max(int(s.codes[:, :2].max()) for s in split["train"]) >= hand_codes:
        raise InvalidInput(f"{tokens_dir} has hand codes beyond the model's {hand_codes}",
                           "data")
    resting = resting_codes(((s.codes, [g["hands"] for g in s.segments])
                             for s in split["train"]), hand_codes)

    rng = np.random.default_rng(seed)

    def texts_and_plans(seqs, per_sequence):
        rows = []
        for s in seqs:
            picked = s.captions if per_sequence is None else [
                s.captions[k] for k in rng.permutation(len(s.captions))[:per_sequence]]
            rows += [(c, plan_label([g["hands"] for g in s.segments])) for c in picked]
        return [t for t, _ in rows], [p for _, p in rows]

    feats = {}
    for name, seqs in split.items():
        texts, plans = texts_and_plans(seqs, None if name == "val"
                                       else int(captions_per_sequence) or None)
        chunks = [texts[i:i + 512] for i in range(0, len(texts), 512)]
        bar = progress_bar(chunks, desc=f"reading {name}", unit="chunk", enabled=progress)
        parts = [HandPlanReader.features(c) for c in bar]
        feats[name] = (np.concatenate(parts) if parts else np.zeros((0, 1)), plans)
    reader = HandPlanReader.fit(*feats["train"], resting)
    reader.min_confidence = float(min_confidence)

    def accuracy(name):
        x, plans = feats[name]
        if not plans:
            return None
        pred = reader.probabilities(x).argmax(1)
        return float(np.mean([PLANS[k] == p for k, p in zip(pred, plans)]))

    path = reader.save(lm_dir)
    return dict(path=path, train_captions=len(feats["train"][1]),
                val_captions=len(feats["val"][1]), train_accuracy=accuracy("train"),
                val_accuracy=accuracy("val"), resting_codes=int(resting.sum()),
                hand_codes=int(hand_codes))
