"""What the decoder may emit next, so that every generated output decodes.

HOI outputs follow ``<HOI> (hand hand object)* </HOI> </s>`` (after one hand-plan token
when the grammar has ``plan``, see :mod:`.vocab`; ``plan_hands`` pins it): hand slots
take only hand codes, object slots only object codes, ``</HOI>`` only after a whole
triplet and within ``[min_steps, max_steps]`` triplets, then only ``</s>``. Object slots
can be pinned to given codes (hands from object motion), and one hand's slots limited to
a subset of the hand codes (``resting``: a hand held out of a one-hand plan, see
:mod:`.hand_plan`). Text outputs take text ids only and
end within ``max_text`` ids. :meth:`Grammar.mask` is the one rule; the torch
``generate`` path wraps it as a logits processor, the onnxruntime loop calls it directly.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from ...core.errors import InvalidInput
from .vocab import HOIVocab

MODES = ("hoi", "text")


class Grammar:
    """The constraint of one request (see the module docstring)."""

    def __init__(self, vocab: HOIVocab, mode: str = "hoi", min_steps: int = 1,
                 max_steps: int = 96, object_codes: Optional[Sequence[int]] = None,
                 max_text: int = 64, plan: bool = False,
                 plan_hands: Optional[str] = None,
                 resting: Optional[Sequence[Optional[np.ndarray]]] = None) -> None:
        if mode not in MODES:
            raise InvalidInput(f"must be one of {MODES}, got {mode!r}", "mode")
        if not 1 <= int(min_steps) <= int(max_steps):
            raise InvalidInput(f"need 1 <= min_steps <= max_steps, got {min_steps}, "
                               f"{max_steps}", "steps")
        if plan and not (mode == "hoi" and vocab.hand_plan):
            raise InvalidInput("a hand plan needs HOI mode and a vocabulary with plan tokens",
                               "plan")
        self.vocab, self.mode, self.plan = vocab, mode, bool(plan)
        self.min_steps, self.max_steps, self.max_text = int(min_steps), int(max_steps), max_text
        self.object_codes = None if object_codes is None else [int(c) for c in object_codes]
        if self.object_codes is not None and len(self.object_codes) < self.max_steps:
            raise InvalidInput(f"{len(self.object_codes)} object codes for up to "
                               f"{self.max_steps} steps", "object_codes")
        lay, n = vocab.layout, vocab.size
        self._only = {}
        self.hand = self._range(lay.offset, lay.offset + lay.hand_codes)
        self.object = self._range(lay.offset + lay.hand_codes, lay.hoi_start)
        self.text = self._range(0, vocab.text_size)
        self.text[vocab.pad] = False
        self.text_or_eos = self.text.copy()
        self.text[vocab.eos] = False
        self.text_or_eos[vocab.eos] = True
        self.plans = self._range(vocab.plan_start, vocab.size) if plan else None
        if plan_hands is not None:
            if not plan:
                raise InvalidInput("a stated hand plan needs plan=True", "plan_hands")
            self.plans = self.only(vocab.plan_id([plan_hands]))
        self._n = n
        self.slot_hands = [self.hand, self.hand]  # what hand slot 0 (left) / 1 (right) takes
        for slot, codes in enumerate(resting or ()):
            if codes is not None:
                self.slot_hands[slot] = self._hand_subset(codes)
        self.left_or_end = self.slot_hands[0].copy()
        self.left_or_end[lay.hoi_end] = True

    def _hand_subset(self, codes: np.ndarray) -> np.ndarray:
        codes = np.asarray(codes, dtype=bool)
        lay = self.vocab.layout
        if codes.shape != (lay.hand_codes,) or not codes.any():
            raise InvalidInput(f"must be {lay.hand_codes} booleans, some true", "resting")
        m = np.zeros(self.vocab.size, dtype=bool)
        m[lay.offset:lay.offset + lay.hand_codes] = codes
        return m

    def _range(self, lo: int, hi: int) -> np.ndarray:
        m = np.zeros(self.vocab.size, dtype=bool)
        m[lo:hi] = True
        return m

    def only(self, token: int) -> np.ndarray:
        """Return a mask allowing one id."""
        if token not in self._only:
            m = np.zeros(self.vocab.size, dtype=bool)
            m[token] = True
            self._only[token] = m
        return self._only[token]

    def mask(self, generated: Sequence[int]) -> np.ndarray:
        """Return the allowed next ids (bool, vocabulary size) after ``generated``."""
        ids = [int(i) for i in generated]
        eos = self.vocab.eos
        if eos in ids:
            return self.only(eos)
        if self.mode == "text":
            if len(ids) >= self.max_text:
                return self.only(eos)
            return self.text_or_eos if ids else self.text
        lay = self.vocab.layout
        if self.plan:
            if not ids:
                return self.plans
            ids = ids[1:]  # the plan token, then the span as without one
        if not ids:
            return self.only(lay.hoi_start)
        if ids[-1] == lay.hoi_end:
            return self.only(eos)
        k = len(ids) - 1
        slot, steps = k % 3, k // 3
        if slot == 0:
            if steps >= self.max_steps:
                return self.only(lay.hoi_end)
            return self.left_or_end if steps >= self.min_steps else self.slot_hands[0]
        if slot == 1:
            return self.slot_hands[1]
        if self.object_codes is not None:
            return self.only(lay.offset + lay.hand_codes + self.object_codes[steps])
        return self.object

    def is_complete(self, generated: Sequence[int]) -> bool:
        """Tell whether ``</s>`` was emitted."""
        return self.vocab.eos in [int(i) for i in generated]


def hoi_span(vocab: HOIVocab, ids: Sequence[int]) -> Sequence[int]:
    """Return the ids strictly between ``<HOI>`` and ``</HOI>`` of an output."""
    lay = vocab.layout
    seq = [int(i) for i in ids]
    if lay.hoi_start not in seq:
        raise InvalidInput("the output holds no <HOI> span", "tokens")
    start = seq.index(lay.hoi_start) + 1
    end = seq.index(lay.hoi_end, start) if lay.hoi_end in seq[start:] else len(seq)
    return seq[start:end]


def logits_processor(grammar_for_row: Any, prompt_length: int = 1):
    """Wrap ``grammar_for_row(row)`` as a ``transformers`` LogitsProcessor.

    ``prompt_length``: decoder ids in front of the generated ones (T5's start id).
    """
    import torch
    from transformers import LogitsProcessor

    class _GrammarProcessor(LogitsProcessor):
        def __call__(self, input_ids: torch.Tensor, scores: torch.Tensor) -> torch.Tensor:
            rows = []
            for row in range(input_ids.shape[0]):
                generated = input_ids[row, prompt_length:].tolist()
                allowed = grammar_for_row(row).mask(generated)
                rows.append(torch.from_numpy(allowed[:scores.shape[1]]))
            allowed = torch.stack(rows).to(scores.device)
            return scores.masked_fill(~allowed, float("-inf"))

    return _GrammarProcessor()
