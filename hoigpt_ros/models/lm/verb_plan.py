"""What the prompt asks the object to do: read from the words, checked on the motion.

The language model at the embedded scale often draws the right hands on the object but
leaves out a verb of an unfamiliar prompt ("hoist the ball" that never rises: model
card). Of the candidates it draws for one prompt, some do show the verb, so the
runtime's candidate ranking (``LanguageRuntime._ranked_candidates``) prefers those whose
motion shows every verb read from the prompt:

* :func:`prompt_clauses` splits a prompt at its sequence words ("then", "after that",
  "next" …) and writes each clause without its hand phrases (``with your left palm``:
  :mod:`.hand_plan` reads those) and with the object named "it", so that what is left is
  mostly the verb phrase.
* :class:`VerbReader` reads each clause's verb by nearest neighbours among the training
  captions' clauses, written the same way, in the pretrained all-MiniLM-L6-v2 sentence
  space (cosine similarity; the ``k`` nearest vote, weighted by similarity). Stored beside
  the model as ``verb_plan.npz`` (:func:`train_verb_plan`).
* :data:`VERB_CHECKS` — whether a motion shows a verb, computed from the object's motion
  alone (it rises for lift; tilts or turns for rotate / pour; its lid angle changes for
  open / close; it travels for move / hand over / place; its path is long for its
  displacement for shake). The paraphrase judge (:func:`.probe.motion_content`) uses the
  same checks, so with the reader in the ranking that judge also measures how well the
  reader reads: the model card gives both, and the judge on single samples.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ...core.errors import MODEL_ERROR, HOIError, InvalidInput
from ...core.sequence import ARTICULATION, HOISequence
from .durations import without_durations
from .hand_plan import without_hand_phrases

VERB_FILE = "verb_plan.npz"
NEAREST = 5
# below this cosine similarity to every training clause a clause reads as no verb
MIN_SIMILARITY = 0.3
MAX_CLAUSES = 16

# Sequence words that start a new action; sentence ends too. Order does not matter for
# the checks, so "before" splits like "then".
_SEQUENCE = re.compile(
    r",?\s*\b(?:and\s+then|and\s+after\s+that|after\s+that|afterwards|afterward|then|"
    r"next|later|followed\s+by|after\s+which|subsequently|before|finally|and\s+finally)"
    r"\b[,\s]*|[.;!?]+\s*", re.IGNORECASE)
_AND = re.compile(r",?\s*\band\b[,\s]*", re.IGNORECASE)


def _tilt_deg(seq: HOISequence) -> float:
    from ...core import rotations as rot
    r = rot.rotation_6d_to_matrix(seq.object[:, 3:9].astype(np.float64))
    up = r[:, :, 2]
    return float(np.degrees(np.arccos(np.clip(up @ up[0], -1, 1))).max())


def _travel(seq: HOISequence) -> float:
    xyz = seq.object[:, :3]
    return float(np.linalg.norm(xyz - xyz[0], axis=-1).max())


def _path_length(seq: HOISequence) -> float:
    return float(np.linalg.norm(np.diff(seq.object[:, :3], axis=0), axis=-1).sum())


def _yaw_change(seq: HOISequence) -> float:
    from ...core import rotations as rot
    r = rot.rotation_6d_to_matrix(seq.object[:, 3:9].astype(np.float64))
    yaw = np.unwrap(np.arctan2(r[:, 1, 0], r[:, 0, 0]))
    return float(np.degrees(np.ptp(yaw)))


VERB_CHECKS: Dict[str, Callable[[HOISequence], bool]] = {
    "lift": lambda s: np.ptp(s.object[:, 2]) > 0.03,
    "place": lambda s: np.ptp(s.object[:, 2]) > 0.02 or _travel(s) > 0.05,
    "move": lambda s: _travel(s) > 0.05,
    "hand over": lambda s: _travel(s) > 0.05,
    "pour": lambda s: _tilt_deg(s) > 30,
    "rotate": lambda s: _tilt_deg(s) > 20 or _yaw_change(s) > 20,
    "open": lambda s: np.ptp(s.object[:, ARTICULATION]) > 0.2,
    "close": lambda s: np.ptp(s.object[:, ARTICULATION]) > 0.2,
    "shake": lambda s: _path_length(s) > 3 * max(_travel(s), 0.02),
    "inspect": lambda s: np.ptp(s.object[:, 2]) > 0.03,
}


def verbs_missed(seq: HOISequence, verbs: Iterable[Optional[str]]) -> int:
    """How many of ``verbs`` (those with a check) the motion of ``seq`` does not show."""
    return sum(not VERB_CHECKS[v](seq) for v in verbs if v in VERB_CHECKS)


def _object_as_it(text: str, names: Sequence[str]) -> str:
    for name in sorted({n.strip() for n in names if n and n.strip()}, key=len, reverse=True):
        text = re.sub(r"\b(?:the|a|an|this|that|your)\s+" + re.escape(name) + r"\b", "it",
                      text, flags=re.IGNORECASE)
    return text


def prompt_clauses(text: str, object_names: Sequence[str] = ()) -> List[str]:
    """Split ``text`` into clauses (lower case), without hand phrases, the object as "it".

    Sequence words and "and" split; a piece of one word after "and" ("up and down",
    "salt and pepper") stays with the clause before it. Duration phrases go first
    (:func:`.durations.without_durations`).
    """
    text = _object_as_it(without_durations(str(text)), object_names)
    out: List[str] = []
    for part in _SEQUENCE.split(text):
        for k, piece in enumerate(_AND.split(part or "")):
            words = [w for w in without_hand_phrases(piece).split() if w[0].isalpha()]
            if k > 0 and len(words) < 2 and out:
                out[-1] = " ".join([out[-1]] + words)
            elif words:
                out.append(" ".join(words))
    return out[:MAX_CLAUSES]


@dataclass
class VerbReader:
    """Nearest-neighbour verb reader over training clauses (see the module docstring)."""

    clauses: List[str]          # training clauses, written as :func:`prompt_clauses` does
    verbs: List[str]            # the verb of each
    embeddings: np.ndarray      # (N, D) unit MiniLM sentence embeddings of ``clauses``
    nearest: int = NEAREST
    min_similarity: float = MIN_SIMILARITY

    def read(self, text: str, object_names: Sequence[str] = (), encoder: Any = None
             ) -> List[Tuple[Optional[str], float]]:
        """``(verb or None, similarity)`` per clause of ``text``."""
        clauses = prompt_clauses(text, object_names)
        if not clauses:
            return []
        if encoder is None:
            from ..pretrained_text import shared_encoder
            encoder = shared_encoder()
        sims = encoder.sentences(clauses) @ self.embeddings.T
        out: List[Tuple[Optional[str], float]] = []
        for row in sims:
            top = np.argsort(-row)[:self.nearest]
            votes: Dict[str, float] = {}
            for j in top:
                votes[self.verbs[j]] = votes.get(self.verbs[j], 0.0) + float(row[j])
            verb = max(votes, key=votes.get)
            best = float(row[top[0]])
            out.append((verb if best >= self.min_similarity else None, best))
        return out

    def save(self, directory: str) -> str:
        """Write ``verb_plan.npz`` into ``directory``; returns its path."""
        path = os.path.join(directory, VERB_FILE)
        np.savez(path, clauses=np.array(self.clauses), verbs=np.array(self.verbs),
                 embeddings=self.embeddings.astype(np.float32),
                 nearest=np.int64(self.nearest), min_similarity=np.float64(self.min_similarity))
        return path

    @classmethod
    def load(cls, directory: str) -> Optional["VerbReader"]:
        """Return the reader stored in ``directory`` (None when it has none)."""
        path = os.path.join(directory, VERB_FILE)
        if not os.path.isfile(path):
            return None
        try:
            with np.load(path) as z:
                reader = cls([str(c) for c in z["clauses"]], [str(v) for v in z["verbs"]],
                             z["embeddings"].astype(np.float32), int(z["nearest"]),
                             float(z["min_similarity"]))
        except (OSError, KeyError, ValueError) as exc:
            raise HOIError(f"{path} is not a verb-plan file: {exc}", VERB_FILE,
                           MODEL_ERROR) from exc
        n = len(reader.clauses)
        if n == 0 or len(reader.verbs) != n or reader.embeddings.ndim != 2 \
                or len(reader.embeddings) != n or reader.nearest < 1:
            raise HOIError(f"{path} holds {n} clauses, {len(reader.verbs)} verbs and "
                           f"{reader.embeddings.shape} embeddings", VERB_FILE, MODEL_ERROR)
        return reader


def training_clauses(captions_and_verbs: Iterable[Tuple[str, Sequence[str], Sequence[str]]]
                     ) -> Dict[str, Dict[str, int]]:
    """``{clause: {verb: count}}`` of captions whose clauses line up with their verbs.

    Each item is ``(caption, verbs of its segments in order, object names)``; a caption
    that splits into another number of clauses than it has segments is left out.
    """
    seen: Dict[str, Dict[str, int]] = {}
    for caption, verbs, names in captions_and_verbs:
        clauses = prompt_clauses(caption, names)
        if len(clauses) != len(verbs):
            continue
        for clause, verb in zip(clauses, verbs):
            counts = seen.setdefault(clause, {})
            counts[verb] = counts.get(verb, 0) + 1
    return seen


def object_names(object_id: str) -> List[str]:
    """List the names a prompt may call the object ``object_id`` by."""
    from ...data.captions import object_display_name
    return [object_id, object_id.replace("_", " "), object_display_name(object_id)]


def train_verb_plan(tokens_dir: str, lm_dir: str, progress: bool = True) -> dict:
    """Fit the verb reader on a token corpus' training captions; write it into ``lm_dir``.

    Every validation caption measures it: the share whose clauses read as their
    segments' verbs, in order (``val_accuracy``).
    """
    from ...core.progress import progress_bar
    from ..pretrained_text import shared_encoder
    from .data import load_token_corpus
    train = load_token_corpus(tokens_dir, "train")[0]
    if not train:
        raise InvalidInput(f"{tokens_dir} has no training sequences", "data")
    rows = ((c, [g["verb"] for g in s.segments], object_names(s.object_id))
            for s in progress_bar(train, desc="clauses", unit="seq", enabled=progress)
            for c in s.captions)
    seen = training_clauses(rows)
    if not seen:
        raise InvalidInput(f"no caption of {tokens_dir} splits into its segments", "data")
    clauses = sorted(seen)
    verbs = [max(seen[c], key=seen[c].get) for c in clauses]
    reader = VerbReader(clauses, verbs, shared_encoder().sentences(clauses))
    val = load_token_corpus(tokens_dir, "val")[0]
    right = total = 0
    for s in progress_bar(val, desc="reading val", unit="seq", enabled=progress):
        wanted = [g["verb"] for g in s.segments]
        for caption in s.captions:
            total += 1
            right += [v for v, _ in reader.read(caption, object_names(s.object_id))] == wanted
    return dict(path=reader.save(lm_dir), clauses=len(clauses),
                ambiguous=sum(len(v) > 1 for v in seen.values()),
                val_captions=total, val_accuracy=right / max(1, total))


def read_verbs(reader: Optional[VerbReader], text: str, object_id: str
               ) -> List[Optional[str]]:
    """Read the verbs of the clauses of ``text`` with ``reader`` (none without one)."""
    if reader is None:
        return []
    return [v for v, _ in reader.read(text, object_names(object_id))]
