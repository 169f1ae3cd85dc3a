"""Training aids that make the captioner read its HOI input (``hoi2t``).

Captions are templated, so a decoder trained by teacher forcing predicts most caption ids
from the text it has already seen, and the few words that need the motion (verb, object,
hand) are guessed from the most frequent caption: the trained captioner collapsed onto
one sentence. Two remedies, both training-only (nothing is stored with the model):

* :class:`ContentHead` — an auxiliary classification of the actions (multi-label over
  the corpus' verbs), the object and the hands used (left, right) from the encoder's
  mean-pooled states of ``hoi2t`` examples, so the HOI embeddings and the encoder get a
  direct gradient towards what a caption must name;
* :func:`word_dropout` — text ids of the decoder's input replaced by ``<unk>`` at a
  rate, so words repeated in a caption (the object named twice) cannot be copied and
  have to be read through cross-attention.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...core.objects import list_objects
from ...data.captions import object_display_name
from ...data.procedural.motion import VERBS
from .vocab import UNK

HAND_SIDES = ("left", "right")


def content_targets(examples: Sequence[Any], objects: Sequence[str]
                    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rows, verbs multi-hot, object index, hands multi-hot) of the labelled examples.

    ``rows`` indexes the examples that carry clauses (``hoi2t``); ``objects`` are
    display names ('box lid'); an object not among them gets index -100 (ignored by the
    loss).
    """
    rows = [i for i, e in enumerate(examples) if getattr(e, "clauses", ())]
    verbs = np.zeros((len(rows), len(VERBS)), np.float32)
    hands = np.zeros((len(rows), len(HAND_SIDES)), np.float32)
    obj = np.full(len(rows), -100, np.int64)
    index = {o: k for k, o in enumerate(objects)}
    for r, i in enumerate(rows):
        for verb, used in examples[i].clauses:
            if verb in VERBS:
                verbs[r, VERBS.index(verb)] = 1.0
            for k, side in enumerate(HAND_SIDES):
                if used in (side, "both"):
                    hands[r, k] = 1.0
        obj[r] = index.get(object_display_name(examples[i].object_id), -100)
    return np.asarray(rows, np.int64), verbs, obj, hands


def word_dropout(labels: Any, vocab: Any, rate: float, rng: np.random.Generator) -> Any:
    """Shift ``labels`` right into decoder input ids, text ids dropped to ``<unk>``.

    ``labels`` is a (B, L) torch tensor with -100 on padding; the first input id is the
    decoder start (``<pad>``). Only text ids are dropped (HOI codes, ``</s>`` and the
    sentinels are kept).
    """
    import torch
    ids = labels.clone()
    ids[ids < 0] = vocab.pad
    inputs = torch.full_like(ids, vocab.pad)
    inputs[:, 1:] = ids[:, :-1]
    is_text = (inputs > UNK) & (inputs < vocab.text_size)
    drop = torch.from_numpy(rng.random(tuple(inputs.shape)) < rate) & is_text
    inputs[drop] = UNK
    return inputs


def _module():
    import torch
    from torch import nn

    class ContentHead(nn.Module):
        """Verbs / object / hands from the encoder's mean-pooled states (training only)."""

        def __init__(self, width: int, objects: Sequence[str]) -> None:
            super().__init__()
            self.objects: List[str] = list(objects)
            self.verbs = nn.Linear(width, len(VERBS))
            self.object = nn.Linear(width, len(self.objects))
            self.hands = nn.Linear(width, len(HAND_SIDES))

        def loss(self, states: torch.Tensor, mask: torch.Tensor, examples: Sequence[Any]
                 ) -> Tuple[Optional[torch.Tensor], Dict[str, float]]:
            """Return the summed BCE + CE + BCE of the labelled rows (None without any)."""
            rows, verbs, obj, hands = content_targets(examples, self.objects)
            if not len(rows):
                return None, {}
            rows_t = torch.from_numpy(rows)
            m = mask[rows_t].to(states.dtype)[..., None]
            pooled = (states[rows_t] * m).sum(1) / m.sum(1).clamp_min(1.0)
            fn = nn.functional
            v_logit, o_logit, h_logit = self.verbs(pooled), self.object(pooled), \
                self.hands(pooled)
            target_v, target_h = torch.from_numpy(verbs), torch.from_numpy(hands)
            target_o = torch.from_numpy(obj)
            loss = (fn.binary_cross_entropy_with_logits(v_logit, target_v)
                    + fn.cross_entropy(o_logit, target_o, ignore_index=-100)
                    + fn.binary_cross_entropy_with_logits(h_logit, target_h))
            with torch.no_grad():
                stats = dict(
                    content_verb_acc=float(((v_logit > 0) == (target_v > 0.5)).all(1)
                                           .float().mean()),
                    content_object_acc=float((o_logit.argmax(1) == target_o).float().mean()),
                    content_hands_acc=float(((h_logit > 0) == (target_h > 0.5)).all(1)
                                            .float().mean()))
            return loss, stats

    return ContentHead


def build_content_head(width: int, objects: Optional[Sequence[str]] = None):
    """Build a :class:`ContentHead` over ``objects`` (default: the object library's names)."""
    if objects is None:
        objects = sorted({object_display_name(o) for o in list_objects()})
    return _module()(width, objects)
