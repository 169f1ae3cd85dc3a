"""The language model's vocabulary: text pieces, then HOI tokens, then span sentinels.

Ids ``[0, text_size)`` are text. With the embedded model they come from a SentencePiece
unigram model trained on the corpus' captions and the instruction templates
(``text.model``; ``<pad>`` 0, ``</s>`` 1, ``<unk>`` 2 as in T5; case-folded, so
"LIFT the Mug" reads as "lift the mug"). With a user's Flan-T5 directory they are that
tokenizer's own ids. The HOI tokens follow (:class:`~hoigpt_ros.models.tokens.TokenLayout`:
hand codes shared by both hands, object codes, ``<HOI>``, ``</HOI>``, ``<HOI_MASK>``),
then ``NUM_SENTINELS`` span-corruption sentinels for the pre-training stage. A
vocabulary with ``hand_plan`` ends with one plan token per hand set (:data:`PLAN_HANDS`):
text-to-HOI targets start with the plan of the hands the caption names, so the model
states which hands act before the motion it then conditions on.
"""

from __future__ import annotations

import io
import json
import os
from typing import Iterable, List, Optional, Sequence

from ...core.errors import MODEL_ERROR, HOIError, InvalidInput
from ..tokens import TokenLayout

PAD, EOS, UNK = 0, 1, 2
NUM_SENTINELS = 16
VOCAB_FILE = "vocab.json"
SPM_FILE = "text.model"
HF_TOKENIZER_DIR = "text_tokenizer"
KINDS = ("sentencepiece", "hf")
PLAN_HANDS = ("left", "right", "both")  # the hand-plan tokens, in id order


class HOIVocab:
    """Text ids + HOI layout + sentinels; ``encode_text`` / ``decode_text`` for the text part."""

    def __init__(self, kind: str, text_size: int, hand_codes: int, object_codes: int,
                 processor: object, hand_plan: bool = False) -> None:
        if kind not in KINDS:
            raise InvalidInput(f"must be one of {KINDS}, got {kind!r}", "vocab.kind")
        self.kind, self.text_size, self._proc = kind, int(text_size), processor
        self.layout = TokenLayout(int(hand_codes), int(object_codes), self.text_size)
        self.hand_plan = bool(hand_plan)

    # ------------------------------------------------------------ ids
    @property
    def sentinel_start(self) -> int:
        """Id of the first span sentinel."""
        return self.layout.offset + self.layout.size

    @property
    def size(self) -> int:
        """Number of ids (the model's vocabulary size)."""
        return self.plan_start + (len(PLAN_HANDS) if self.hand_plan else 0)

    @property
    def plan_start(self) -> int:
        """Id of the first hand-plan token (when ``hand_plan``)."""
        return self.sentinel_start + NUM_SENTINELS

    def plan_id(self, hands: Iterable[str]) -> int:
        """Id of the plan token of a set of acting hands ("left", "right" or "both" each)."""
        if not self.hand_plan:
            raise InvalidInput("this vocabulary has no hand-plan tokens", "hand_plan")
        sides = set()
        for h in hands:
            sides |= {"left", "right"} if h == "both" else {str(h)}
        if not sides or not sides <= {"left", "right"}:
            raise InvalidInput(f"hands must be left, right or both, got {sorted(sides)}",
                               "hands")
        name = "both" if len(sides) == 2 else sides.pop()
        return self.plan_start + PLAN_HANDS.index(name)

    def plan_of(self, token: int) -> Optional[str]:
        """Return the hand set of a plan token ("left", "right", "both"), None for other ids."""
        k = int(token) - self.plan_start
        return PLAN_HANDS[k] if self.hand_plan and 0 <= k < len(PLAN_HANDS) else None

    @property
    def pad(self) -> int:
        """Padding id (T5: 0; a HF tokenizer's own)."""
        if self.kind == "hf":
            return int(self._proc.pad_token_id)
        return PAD

    @property
    def eos(self) -> int:
        """End-of-sequence id."""
        if self.kind == "hf":
            return int(self._proc.eos_token_id)
        return EOS

    def sentinel(self, k: int) -> int:
        """Id of sentinel ``k`` (0-based)."""
        if not 0 <= k < NUM_SENTINELS:
            raise InvalidInput(f"must be in 0..{NUM_SENTINELS - 1}, got {k}", "sentinel")
        return self.sentinel_start + k

    def is_text(self, token: int) -> bool:
        """Tell whether ``token`` is an id of the text vocabulary."""
        return 0 <= int(token) < self.text_size

    # ----------------------------------------------------------- text
    def encode_text(self, text: str) -> List[int]:
        """Text -> ids (no end-of-sequence id)."""
        if self.kind == "hf":
            return list(self._proc(str(text), add_special_tokens=False)["input_ids"])
        return list(self._proc.encode(str(text)))

    def decode_text(self, ids: Iterable[int]) -> str:
        """Text ids -> text; HOI ids, sentinels, padding and ``</s>`` are left out."""
        keep = [int(i) for i in ids if self.is_text(i) and int(i) not in (self.pad, self.eos)]
        if self.kind == "hf":
            return str(self._proc.decode(keep, skip_special_tokens=True)).strip()
        return str(self._proc.decode(keep)).strip()

    # ------------------------------------------------------ directory
    def save(self, directory: str) -> None:
        """Write ``vocab.json`` and the text model into ``directory``."""
        os.makedirs(directory, exist_ok=True)
        if self.kind == "sentencepiece":
            with open(os.path.join(directory, SPM_FILE), "wb") as fh:
                fh.write(self._proc.serialized_model_proto())
        else:
            self._proc.save_pretrained(os.path.join(directory, HF_TOKENIZER_DIR))
        doc = dict(kind=self.kind, text_size=self.text_size,
                   hand_codes=self.layout.hand_codes, object_codes=self.layout.object_codes,
                   num_sentinels=NUM_SENTINELS, hand_plan=self.hand_plan, size=self.size)
        with open(os.path.join(directory, VOCAB_FILE), "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=2)

    @classmethod
    def load(cls, directory: str) -> "HOIVocab":
        """Read a vocabulary written by :meth:`save`."""
        path = os.path.join(directory, VOCAB_FILE)
        try:
            with open(path, encoding="utf-8") as fh:
                doc = json.load(fh)
            kind = doc["kind"]
            if kind == "sentencepiece":
                proc = _load_spm(os.path.join(directory, SPM_FILE))
            else:
                proc = _load_hf(os.path.join(directory, HF_TOKENIZER_DIR))
            vocab = cls(kind, doc["text_size"], doc["hand_codes"], doc["object_codes"], proc,
                        bool(doc.get("hand_plan", False)))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise HOIError(f"cannot read the language model's vocabulary in {directory}: "
                           f"{exc}", VOCAB_FILE, MODEL_ERROR) from exc
        if int(doc.get("size", vocab.size)) != vocab.size:
            raise HOIError(f"{path}: size {doc.get('size')} != {vocab.size}", VOCAB_FILE,
                           MODEL_ERROR)
        return vocab


def _load_spm(path: str):
    import sentencepiece as spm
    proc = spm.SentencePieceProcessor()
    with open(path, "rb") as fh:
        proc.LoadFromSerializedProto(fh.read())
    return proc


def _load_hf(path: str):
    from transformers import AutoTokenizer
    return AutoTokenizer.from_pretrained(path, local_files_only=True)


def train_sentencepiece(texts: Sequence[str], vocab_size: int = 1000):
    """Train a case-folding SentencePiece unigram model on ``texts`` (T5's pad/eos/unk)."""
    import sentencepiece as spm
    rows = [t for t in dict.fromkeys(str(t).strip() for t in texts) if t]
    if not rows:
        raise InvalidInput("no text to train the vocabulary on", "texts")
    buf = io.BytesIO()
    spm.SentencePieceTrainer.train(
        sentence_iterator=iter(rows), model_writer=buf, vocab_size=int(vocab_size),
        model_type="unigram", pad_id=PAD, eos_id=EOS, unk_id=UNK, bos_id=-1,
        hard_vocab_limit=False, character_coverage=1.0, normalization_rule_name="nmt_nfkc_cf",
        num_threads=1, minloglevel=2)
    proc = spm.SentencePieceProcessor()
    proc.LoadFromSerializedProto(buf.getvalue())
    return proc


def build_vocab(texts: Sequence[str], layout: TokenLayout, vocab_size: int = 1000,
                pretrained_dir: Optional[str] = None) -> HOIVocab:
    """Build the embedded vocabulary (SentencePiece on ``texts``) or a Flan-T5's one."""
    if pretrained_dir:
        # the HOI ids follow the tokenizer's own (their strings are never tokenized:
        # the model's HOI input and output are ids)
        proc = _load_hf(pretrained_dir)
        return HOIVocab("hf", len(proc), layout.hand_codes, layout.object_codes, proc)
    proc = train_sentencepiece(texts, vocab_size)
    return HOIVocab("sentencepiece", proc.get_piece_size(), layout.hand_codes,
                    layout.object_codes, proc)
