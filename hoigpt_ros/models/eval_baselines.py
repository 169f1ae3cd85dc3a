"""Baselines of the evaluation tables and the inputs a completion task gets.

* :class:`TrainPool`: the training split as the nearest-neighbour baselines see it —
  canonical captions (text retrieval, Table 1), motion features resampled to
  ``RESAMPLED`` frames and normalised per column (motion retrieval, Table 4), and the
  object trajectory relative to its first frame (hands from object, Table 5);
* completion windows (first ``PREDICT_GIVEN`` of the frames given; frames
  ``INTERPOLATE_MASK`` masked), the constant-velocity and linear-interpolation
  baselines, and :func:`task_input`, the copy of a test sequence the language model
  receives, with everything the task does not give hidden;
* :func:`caption_content`: does a caption name the sequence's verbs, object and hands.
"""

from __future__ import annotations

import functools
import re
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import InvalidInput
from ..core.sequence import HAND_DIM, HOISequence, rest_sequence
from .runtime import orthonormalize_rotations

RESAMPLED = 32
PREDICT_GIVEN = 0.2
INTERPOLATE_MASK = (0.25, 0.75)
COMPLETION_MODES = ("predict", "interpolate", "hands")
_TIE = 1e-6  # cosine similarities this close to the best count as equally near


def resample(frames: np.ndarray, count: int) -> np.ndarray:
    """(T, D) -> (count, D) by linear interpolation over normalised time."""
    f = np.asarray(frames, dtype=np.float64)
    pos = np.linspace(0.0, len(f) - 1, count)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, len(f) - 1)
    w = (pos - lo)[:, None]
    return (1.0 - w) * f[lo] + w * f[hi]


def object_trajectory(frames: np.ndarray) -> np.ndarray:
    """(T, 208) -> (RESAMPLED, 10): object translation relative to frame 0, rotation, angle."""
    obj = np.asarray(frames, dtype=np.float64)[:, 2 * HAND_DIM:].copy()
    obj[:, :3] -= obj[0, :3]
    return resample(obj, RESAMPLED)


def like(ref: HOISequence, frames: np.ndarray, **fields) -> HOISequence:
    """Make a sequence of ``frames`` with ``ref``'s object, hand scale, captions and meta."""
    import copy
    kwargs = dict(fps=ref.fps, object_id=ref.object_id, captions=list(ref.captions),
                  contact=ref.contact if len(frames) == ref.num_frames else None,
                  hand_scale=ref.hand_scale.copy(), hand_shape=ref.hand_shape.copy(),
                  object_points=ref.object_points, object_normals=ref.object_normals,
                  meta=copy.deepcopy(ref.meta))
    kwargs.update(fields)
    return HOISequence.from_features(np.asarray(frames, np.float32), **kwargs)


class TrainPool:
    """Compact view of the training sequences the NN baselines search."""

    def __init__(self, reader, ids: Sequence[str], progress: bool = False,
                 sentences: Optional[Callable[[List[str]], np.ndarray]] = None) -> None:
        from ..core.progress import progress_bar
        from ..data.captions import object_display_name
        self.reader, self.ids = reader, list(ids)
        self._sentences = sentences
        self.captions = [list(reader.entry(i).get("captions") or []) for i in self.ids]
        motion, traj, names, first = [], [], [], []
        for seq in progress_bar((reader.get(i) for i in self.ids), total=len(self.ids),
                                desc="train pool", enabled=progress, leave=False):
            f = seq.features()
            motion.append(resample(f, RESAMPLED).ravel())
            traj.append(object_trajectory(f).ravel())
            first.append(f[0, 2 * HAND_DIM:2 * HAND_DIM + 3])
            names.append(object_display_name(seq.object_id))
        self.motion, self.motion_norm = _normalised(np.asarray(motion, np.float32))
        self.traj, self.traj_norm = _normalised(np.asarray(traj, np.float32))
        self.first_object = np.asarray(first, np.float64)
        self.names = np.asarray(names)
        self._text = None
        self._loaded: Dict[str, HOISequence] = {}

    def __len__(self) -> int:
        return len(self.ids)

    def sequences(self, rows: Sequence[int]) -> List[HOISequence]:
        """Full training sequences of pool ``rows`` (loaded in storage order, kept)."""
        need = sorted({self.ids[r] for r in rows} - set(self._loaded),
                      key=lambda i: (self.reader.entry(i)["shard"],
                                     self.reader.entry(i)["index"]))
        for seq_id in need:
            self._loaded[seq_id] = self.reader.get(seq_id)
        return [self._loaded[self.ids[r]] for r in rows]

    def _candidates(self, name: str) -> np.ndarray:
        same = np.flatnonzero(self.names == name)
        return same if len(same) else np.arange(len(self))

    def nearest_motion(self, seq: HOISequence) -> int:
        """Pool row whose resampled, normalised features are nearest (L2), same object."""
        from ..data.captions import object_display_name
        q = (resample(seq.features(), RESAMPLED).ravel() - self.motion_norm[0]) \
            / self.motion_norm[1]
        rows = self._candidates(object_display_name(seq.object_id))
        return int(rows[np.argmin(np.linalg.norm(self.motion[rows] - q, axis=1))])

    def nearest_object_trajectory(self, seq: HOISequence) -> int:
        """Pool row whose object trajectory (relative to frame 0) is nearest, same object."""
        from ..data.captions import object_display_name
        q = (object_trajectory(seq.features()).ravel() - self.traj_norm[0]) / self.traj_norm[1]
        rows = self._candidates(object_display_name(seq.object_id))
        return int(rows[np.argmin(np.linalg.norm(self.traj[rows] - q, axis=1))])

    def sentences(self, texts: Sequence[str]) -> np.ndarray:
        """Return unit sentence vectors of ``texts`` (the frozen MiniLM unless one was given)."""
        if self._sentences is None:
            from .pretrained_text import shared_encoder
            self._sentences = shared_encoder().sentences
        return np.asarray(self._sentences(list(texts)), np.float32)

    def text_index(self) -> Tuple[np.ndarray, List[np.ndarray]]:
        """Return (unique canonical captions' sentence vectors, pool rows of each caption)."""
        if self._text is None:
            first = [c[0] if c else "" for c in self.captions]
            unique = sorted(set(first) - {""})
            where: Dict[str, List[int]] = {}
            for row, text in enumerate(first):
                where.setdefault(text, []).append(row)
            vectors = self.sentences(unique)
            self._text = (vectors, [np.asarray(where[t]) for t in unique])
        return self._text

    def nearest_text(self, texts: Sequence[str], draws: int,
                     rng: np.random.Generator) -> np.ndarray:
        """(len(texts), draws) pool rows: a uniform pick among the nearest captions' rows."""
        vectors, rows = self.text_index()
        sims = self.sentences(texts) @ vectors.T
        out = np.zeros((len(texts), draws), np.int64)
        for i, s in enumerate(sims):
            best = np.flatnonzero(s >= s.max() - _TIE)
            choice = np.concatenate([rows[b] for b in best])
            out[i] = rng.choice(choice, draws, replace=True)
        return out


def _normalised(x: np.ndarray) -> Tuple[np.ndarray, Tuple[np.ndarray, np.ndarray]]:
    cols = x.reshape(len(x), RESAMPLED, -1)
    mean = np.tile(cols.mean((0, 1)), RESAMPLED)
    std = np.tile(np.maximum(cols.std((0, 1)), 1e-4), RESAMPLED)
    return ((x - mean) / std).astype(np.float32), (mean, std)


def hands_from_neighbour(seq: HOISequence, neighbour: HOISequence) -> HOISequence:
    """``neighbour``'s hands, resampled to ``seq``'s length and moved by the objects' offset.

    The object (trajectory, cloud) is ``seq``'s own; both wrists are translated by the
    difference of the two objects' first-frame positions.
    """
    frames = resample(neighbour.features(), seq.num_frames)
    offset = seq.object[0, :3].astype(np.float64) - frames[0, 2 * HAND_DIM:2 * HAND_DIM + 3]
    frames[:, :3] += offset
    frames[:, HAND_DIM:HAND_DIM + 3] += offset
    frames[:, 2 * HAND_DIM:] = seq.object
    return like(seq, orthonormalize_rotations(frames), contact=None)


# ------------------------------------------------------------------ completion
def completion_window(num_frames: int, mode: str) -> Tuple[int, int]:
    """Frames ``[start, stop)`` a completion predicts (and is scored on).

    ``predict``: all after the first ``round(PREDICT_GIVEN * T)`` (at least 2 given);
    ``interpolate``: ``[round(0.25 T), round(0.75 T))``; ``hands``: every frame.
    """
    t = int(num_frames)
    if t < 8:
        raise InvalidInput(f"a completion needs at least 8 frames, got {t}", "num_frames")
    if mode == "predict":
        return max(2, int(round(PREDICT_GIVEN * t))), t
    if mode == "interpolate":
        return int(round(INTERPOLATE_MASK[0] * t)), int(round(INTERPOLATE_MASK[1] * t))
    if mode == "hands":
        return 0, t
    raise InvalidInput(f"must be one of {COMPLETION_MODES}, got {mode!r}", "mode")


def constant_velocity(seq: HOISequence) -> HOISequence:
    """Prediction baseline: every feature moves on at its last given frame-to-frame velocity."""
    start, stop = completion_window(seq.num_frames, "predict")
    f = seq.features().astype(np.float64)
    steps = np.arange(1, stop - start + 1)[:, None]
    f[start:] = f[start - 1] + steps * (f[start - 1] - f[start - 2])
    return like(seq, orthonormalize_rotations(f))


def linear_interpolation(seq: HOISequence) -> HOISequence:
    """Interpolation baseline: the masked frames blend linearly between the two known ends."""
    start, stop = completion_window(seq.num_frames, "interpolate")
    f = seq.features().astype(np.float64)
    a, b = start - 1, stop
    w = ((np.arange(start, stop) - a) / (b - a))[:, None]
    f[start:stop] = (1.0 - w) * f[a] + w * f[b]
    return like(seq, orthonormalize_rotations(f))


def task_input(seq: HOISequence, mode: str) -> HOISequence:
    """Return what the language model is given for a completion ``mode`` (the rest hidden).

    Hidden frames repeat the last given frame (``predict``) or the frame before the gap
    (``interpolate``); in ``hands`` both hands are the rest pose at the origin. Contact
    labels of hidden frames are cleared, and captions, segments and held-out captions
    are dropped in every mode (they describe the hidden motion).
    """
    start, stop = completion_window(seq.num_frames, mode)
    f = seq.features().astype(np.float64)
    contact = seq.contact.copy()
    if mode == "hands":
        rest = rest_sequence(seq.num_frames).features()
        f[:, :2 * HAND_DIM] = rest[:, :2 * HAND_DIM]
    else:
        f[start:stop] = f[start - 1]
    contact[start:stop] = False
    return without_text(like(seq, f, contact=contact))


def without_text(seq: HOISequence) -> HOISequence:
    """``seq`` without its captions and the meta that describe the motion (in place)."""
    keep = ("id", "split", "object_spec", "object_type", "variant")
    seq.captions = []
    seq.meta = {k: v for k, v in seq.meta.items() if k in keep}
    return seq


# --------------------------------------------------------------------- content
def _form_pattern(form: str) -> str:
    head, *rest = form.split()
    if not rest:
        return rf"\b{re.escape(head)}\b"
    # a phrasal verb may take its object inside: "hands it over", "picks the cup up"
    return rf"\b{re.escape(head)}\b(?:\s+\S+){{0,3}}?\s+{re.escape(' '.join(rest))}\b"


def verb_named(verb: str, caption: str) -> bool:
    """Tell whether ``caption`` names ``verb`` in one of its forms (lifts, lifting, lifted)."""
    from ..data.captions import verb_forms
    text = caption.lower()
    forms = set(verb_forms(verb)) | {verb.lower()}
    return any(re.search(_form_pattern(f), text) for f in forms)


@functools.lru_cache(maxsize=None)
def object_names(object_id: str) -> Tuple[str, ...]:
    """Nouns a caption may use for an object id: its display name and the library's noun."""
    from ..core import objects
    from ..data.captions import object_display_name
    names = {object_display_name(object_id)}
    if object_id in objects.list_objects():
        names.add(str(objects.get_object(object_id).name).lower())
    return tuple(sorted(names))


def clauses_named(caption: str, clauses: Sequence[Tuple[str, str]], object_id: str) -> bool:
    """Tell whether ``caption`` names the object and every (verb, hands) clause's words."""
    from ..data.captions import hand_phrase
    text = str(caption).lower()
    if not any(re.search(rf"\b{re.escape(n)}\b", text) for n in object_names(object_id)):
        return False
    for verb, hands in clauses:
        if verb and not verb_named(verb, text):
            return False
        if hands and hand_phrase(hands) not in text:
            return False
    return True


def caption_content(caption: str, seq: HOISequence) -> Optional[bool]:
    """Tell whether ``caption`` names every verb, the object and every hand of ``seq``.

    None when ``seq`` has no ``meta['segments']`` to check against.
    """
    segments = seq.meta.get("segments") or []
    if not segments:
        return None
    return clauses_named(caption, [(str(g.get("verb", "")), str(g.get("hands", "")))
                                   for g in segments], seq.object_id)
