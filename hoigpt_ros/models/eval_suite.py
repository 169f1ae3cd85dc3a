"""The evaluation harness behind ``hoigpt eval t2hoi|hoi2t|predict|interpolate|...``.

:class:`EvalContext` holds what every table of :mod:`.eval_tables` shares: the test
items (a seeded subsample of the split), the training pool of the nearest-neighbour
baselines (:class:`~.eval_baselines.TrainPool`), the evaluator, the language model
when the model directory has one, caches of motion embeddings and plausibility, and
the sha256 hashes of every file a result depends on.

The protocol (HOIGPT and its lineage, with the subsampling the 2-core budget needs):

* every metric is computed ``repeats`` times (default 20) and reported as the mean and
  its 95% interval (:func:`.metrics.summarize`); repetition ``r`` reshuffles the
  R-Precision batches and the Diversity / MModality pairs with seeds ``(seed, r, k)``,
  the same for every row, so two rows of identical motions get identical figures;
* a stochastic method (the language model, the nearest-neighbour retrieval among
  equally near training captions) is sampled ``samples`` times per item; repetition
  ``r`` scores draw ``r mod samples`` and MModality uses all draws of an item (same
  text, different samples, as the lineage's ``texts x samples`` protocol);
* item ``i`` is prompted with its caption ``i mod (its caption count)`` in every draw;
* interpenetration volume and penetration depth: the first ``plausibility_items``
  items of each draw, penetration on every ``frame_stride``-th frame and the volume on
  every second of those.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import asdict, dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence

MIN_ITEMS = 32  # one R-Precision batch
_SKIP_FILES = ("train_state.pt", "train_state.pt.tmp", "metrics.jsonl", "train.log")
EVALUATOR_FILES = ("config.yaml", "model.safetensors", "normalization.json", "vocab.json")
_LOAD = object()  # "load the language model from the model directory"


@dataclass
class EvalSettings:
    """How much of the paper's protocol a run does (see the module docstring)."""

    repeats: int = 20
    # test items per table (a seeded subsample of the split) and draws per item of a
    # stochastic method: with the language model's rows the whole default run took ~20 min
    # on 2 cores at 128 x 2 (256 x 3 is three times that); the tables say so
    max_sequences: int = 128
    samples: int = 2
    plausibility_items: int = 32  # items per draw whose IV / penetration is computed
    frame_stride: int = 5  # penetration on every 5th frame, IV on every 10th
    train_pool: int = 0  # first training sequences the NN baselines search (0: all)
    seed: int = 0
    quick: bool = False

    @classmethod
    def quick_settings(cls, seed: int = 0, repeats: Optional[int] = None) -> "EvalSettings":
        """Return the reduced ``--quick`` protocol (a table in well under a minute)."""
        return cls(repeats=repeats or 3, max_sequences=64, samples=2, plausibility_items=6,
                   frame_stride=10, train_pool=400, seed=seed, quick=True)

    def validate(self) -> "EvalSettings":
        """Raise InvalidInput naming the first bad field."""
        for name in ("repeats", "max_sequences", "samples", "plausibility_items",
                     "frame_stride"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise InvalidInput(f"must be a positive integer, got {value!r}", name)
        if self.max_sequences < MIN_ITEMS:
            raise InvalidInput(f"must be >= {MIN_ITEMS} (one R-Precision batch), got "
                               f"{self.max_sequences}", "max_sequences")
        if self.train_pool < 0:
            raise InvalidInput(f"must be >= 0, got {self.train_pool}", "train_pool")
        return self

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready settings."""
        return asdict(self)


def sha256_file(path: str) -> str:
    """Hex sha256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def directory_hashes(directory: str, names: Optional[Iterable[str]] = None,
                     exclude_dirs: Sequence[str] = ()) -> Dict[str, str]:
    """sha256 of ``names`` in ``directory`` (default: every file below it, recursively).

    Resume states, logs and kept ``step_*`` checkpoints are left out (no model loads them).
    """
    if names is not None:
        return {n: sha256_file(os.path.join(directory, n)) for n in names
                if os.path.isfile(os.path.join(directory, n))}
    out = {}
    for root, dirs, files in os.walk(directory):
        rel_root = os.path.relpath(root, directory)
        dirs[:] = sorted(d for d in dirs if not d.startswith(("step_", ".", "__"))
                         and os.path.normpath(os.path.join(rel_root, d)) not in exclude_dirs)
        for name in sorted(files):
            if name not in _SKIP_FILES and not name.startswith("."):
                rel = os.path.normpath(os.path.join(rel_root, name))
                out[rel] = sha256_file(os.path.join(root, name))
    return out


def text_encoder_hashes() -> Dict[str, str]:
    """Hashes of the pretrained sentence encoder's files (NN retrieval, MiniLM evaluator)."""
    from .pretrained_text import minilm_path
    return directory_hashes(minilm_path(), ("config.json", "model.safetensors",
                                            "tokenizer.json", "vocab.txt"))


def load_evaluator_dir(directory: Optional[str]) -> Any:
    """Load the evaluator in ``directory`` (default: models/default/evaluator)."""
    from .evaluator import default_evaluator_dir, load_evaluator
    directory = directory or default_evaluator_dir()
    if not os.path.isfile(os.path.join(directory, "model.safetensors")):
        raise InvalidInput(f"no trained evaluator in {directory} (train one with `hoigpt "
                           "train evaluator`, or pass --evaluator DIR)", "evaluator")
    return load_evaluator(directory)


def language_model(model_dir: Optional[str]) -> Optional[Any]:
    """Return the runtime of ``model_dir`` when it has a language model, else None."""
    from ..runtime.facade import Runtime
    rt = Runtime(model_dir)
    return rt if bool(getattr(rt, "has_language_model", False)) else None


def seq_key(seq: HOISequence) -> str:
    """Return a corpus sequence's id (its cache key)."""
    return str(seq.meta.get("id", ""))


def caption_of(seq: HOISequence, index: int) -> str:
    """Caption ``index mod count`` of ``seq`` (the prompt of item ``index``)."""
    return seq.captions[index % len(seq.captions)] if seq.captions else ""


def strided(seq: HOISequence, stride: int) -> HOISequence:
    """Every ``stride``-th frame of ``seq`` (what the plausibility metrics sample)."""
    if stride <= 1:
        return seq
    idx = np.arange(0, seq.num_frames, stride)
    return HOISequence(left=seq.left[idx], right=seq.right[idx], object=seq.object[idx],
                       fps=seq.fps / stride, object_id=seq.object_id,
                       hand_scale=seq.hand_scale, hand_shape=seq.hand_shape,
                       object_points=seq.object_points, object_normals=seq.object_normals,
                       meta=seq.meta)


class EvalContext:
    """Shared state of one evaluation run (see the module docstring).

    ``lm``: a language model object (default: the model directory's, when it has one);
    ``evaluator``: a loaded evaluator instead of ``evaluator_dir``; ``sentences``: the
    sentence-vector function of the NN text retrieval (default: the frozen MiniLM).
    """

    def __init__(self, data_dir: str, split: str = "test", evaluator_dir: Optional[str] = None,
                 model_dir: Optional[str] = None, settings: Optional[EvalSettings] = None,
                 lm: Any = _LOAD, evaluator: Any = None, progress: bool = True,
                 sentences: Any = None) -> None:
        from ..data.corpus_io import CorpusReader
        if not data_dir or not os.path.isdir(data_dir):
            raise InvalidInput(f"no such corpus directory: {data_dir}", "data")
        self.settings = (settings or EvalSettings()).validate()
        self.data_dir, self.split, self.progress = data_dir, split, progress
        self.reader = CorpusReader(data_dir, cache_shards=3)
        if split not in self.reader.manifest.get("splits", {}):
            self.reader.ids(split)  # raises InvalidInput naming the split
        self.evaluator = evaluator if evaluator is not None else load_evaluator_dir(
            evaluator_dir)
        from ..resources import default_model_dir
        self.model_dir = model_dir or default_model_dir()
        self._lm, self._sentences = lm, sentences
        self._items: Optional[List[HOISequence]] = None
        self._pool = None
        self._emb: Dict[str, np.ndarray] = {}
        self._plaus: Dict[str, Dict[str, float]] = {}
        self.used_text_encoder = getattr(self.evaluator.cfg, "text_encoder", "") == "minilm"
        self.split_size = len(self.reader.ids(split))

    # ----------------------------------------------------------------- inputs
    @property
    def lm(self) -> Optional[Any]:
        """The language model runtime, or None (``has_language_model`` false or absent)."""
        if self._lm is _LOAD:
            self._lm = language_model(self.model_dir)
        return self._lm

    @property
    def items(self) -> List[HOISequence]:
        """The test items: a seeded subsample of ``max_sequences`` captioned sequences."""
        if self._items is None:
            ids = [i for i in self.reader.ids(self.split)
                   if self.reader.entry(i).get("captions")]
            if len(ids) < MIN_ITEMS:
                raise InvalidInput(f"split {self.split!r} has {len(ids)} captioned sequences; "
                                   f"the tables need at least {MIN_ITEMS}", "split")
            n = min(self.settings.max_sequences, len(ids))
            n -= n % MIN_ITEMS if n >= MIN_ITEMS else 0  # whole R-Precision batches only
            pick = np.sort(np.random.default_rng(self.settings.seed).choice(
                len(ids), n, replace=False))
            self._items = [self.reader.get(ids[i]) for i in pick]
        return self._items

    @property
    def pool(self) -> Any:
        """The training pool of the nearest-neighbour baselines (built on first use)."""
        if self._pool is None:
            from .eval_baselines import TrainPool
            ids = self.reader.ids("train")
            if not ids:
                raise InvalidInput("the corpus has no train split for the NN baselines",
                                   "data")
            if self.settings.train_pool:  # the first ones in storage order: fewest shards
                ids = ids[:self.settings.train_pool]
            self._pool = TrainPool(self.reader, ids, self.progress, self._sentences)
        return self._pool

    def rng(self, *key: int) -> np.random.Generator:
        """Return a generator seeded by ``(seed, *key)``."""
        return np.random.default_rng([self.settings.seed, *[int(k) for k in key]])

    def bar(self, iterable: Iterable[Any], desc: str, total: Optional[int] = None) -> Any:
        """Wrap the iterable in a progress bar, silent when progress is off."""
        from ..core.progress import progress_bar
        return progress_bar(iterable, desc=desc, total=total, enabled=self.progress,
                            leave=False)

    # ----------------------------------------------------------------- caches
    def embed(self, seqs: Sequence[HOISequence], keys: Optional[Sequence[str]] = None,
              desc: str = "embed") -> np.ndarray:
        """Return evaluator motion embeddings (N, D); rows with a key are cached under it."""
        keys = list(keys) if keys is not None else [""] * len(seqs)
        todo = [i for i, k in enumerate(keys) if not k or k not in self._emb]
        batch = 64
        for start in self.bar(range(0, len(todo), batch), desc,
                              total=(len(todo) + batch - 1) // batch):
            rows = todo[start:start + batch]
            out = self.evaluator.embed_motions([seqs[i] for i in rows])
            for i, e in zip(rows, out):
                self._emb[keys[i] or f"_tmp{i}"] = e
        result = np.stack([self._emb[k or f"_tmp{i}"] for i, k in enumerate(keys)])
        for k in [k for k in self._emb if k.startswith("_tmp")]:
            del self._emb[k]
        return result

    def plausibility(self, seqs: Sequence[HOISequence], keys: Optional[Sequence[str]] = None,
                     references: Optional[Sequence[HOISequence]] = None,
                     desc: str = "IV") -> Dict[str, float]:
        """Mean IV (cm3) and penetration (mm) of the first ``plausibility_items`` of ``seqs``.

        The object model comes from the sequence (``meta['object_spec']`` or its library
        id), else from its reference (the test item it was made for).
        """
        from .evaluate import object_model, plausibility
        m = self.settings.plausibility_items
        keys = list(keys)[:m] if keys is not None else [""] * min(m, len(seqs))
        vals = []
        for i in self.bar(range(len(keys)), desc):
            if keys[i] and keys[i] in self._plaus:
                vals.append(self._plaus[keys[i]])
                continue
            obj = object_model(seqs[i])
            if obj is None and references is not None:
                obj = object_model(references[i])
            if obj is None:
                continue
            value = plausibility(strided(seqs[i], self.settings.frame_stride), obj, 2)
            if keys[i]:
                self._plaus[keys[i]] = value
            vals.append(value)
        if not vals:
            return {}
        return {k: float(np.mean([v[k] for v in vals])) for k in ("iv_cm3", "pen_mm")}

    # ----------------------------------------------------------------- record
    def hashes(self, used_model: bool, used_text_encoder: bool = False) -> Dict[str, Any]:
        """sha256 of the corpus manifest and of every model file the result used."""
        out: Dict[str, Any] = dict(
            corpus_manifest=sha256_file(os.path.join(self.data_dir, "manifest.json")),
            evaluator=directory_hashes(self.evaluator.directory, EVALUATOR_FILES)
            if getattr(self.evaluator, "directory", "") else "in-memory evaluator")
        if self.used_text_encoder or (used_text_encoder and self._sentences is None):
            out["text_encoder"] = text_encoder_hashes()
        elif used_text_encoder:
            out["text_encoder"] = "in-memory sentence function"
        if used_model and os.path.isdir(self.model_dir):
            out["model"] = directory_hashes(self.model_dir, exclude_dirs=("evaluator",))
        elif used_model:
            out["model"] = "in-memory language model"
        else:
            out["model"] = "not used (no language model row)"
        return out

    def describe(self) -> Dict[str, Any]:
        """Corpus, split and counts of this run (no local paths)."""
        from .trainer import describe_corpus
        return dict(corpus=describe_corpus(self.data_dir), split=self.split,
                    split_sequences=self.split_size, items=len(self.items),
                    settings=self.settings.to_dict())

    def sampling_notes(self, stochastic: bool = True, plausibility: bool = True
                       ) -> List[str]:
        """Say what this run subsamples (printed under every table)."""
        s = self.settings
        notes = [f"{len(self.items)} of the {self.split_size} {self.split} sequences "
                 f"(seeded subsample, whole batches of {MIN_ITEMS}); {s.repeats} repetitions, "
                 "mean ±95% CI"]
        if stochastic:
            notes.append(f"stochastic methods: {s.samples} draws per item, repetition r "
                         f"scores draw r mod {s.samples}; MModality over items x {s.samples} "
                         "draws (the paper: 100 texts x 30 samples)")
        if plausibility:
            notes.append(f"IV / Pen.: first {s.plausibility_items} items of each draw, "
                         f"penetration on every {s.frame_stride}th frame, IV on every "
                         f"{2 * s.frame_stride}th")
        if s.quick:
            notes.append("--quick: reduced protocol, figures are indicative only")
        return notes


def tiled(values: Sequence[Any], count: int) -> List[Any]:
    """``values`` repeated to ``count`` entries (draws of a deterministic method)."""
    return [values[i % len(values)] for i in range(count)]


def keyed(prefix: str, seqs: Sequence[HOISequence]) -> List[str]:
    """Cache keys ``prefix:id`` of corpus sequences."""
    return [f"{prefix}:{seq_key(s)}" for s in seqs]


def draw_seed(seed: int, item: int, draw: int = 0) -> int:
    """Return the seed a stochastic method gets for item ``item``, draw ``draw``."""
    return int((seed * 1000003 + item * 101 + draw) % (2 ** 31 - 1))


def check_same_length(out: HOISequence, ref: HOISequence, what: str) -> HOISequence:
    """Check that a completion kept the sequence's length (else HOIError(MODEL_ERROR))."""
    from ..core.errors import MODEL_ERROR, HOIError
    if not isinstance(out, HOISequence) or out.num_frames != ref.num_frames:
        got = out.num_frames if isinstance(out, HOISequence) else type(out).__name__
        raise HOIError(f"must return a sequence of {ref.num_frames} frames, got {got}", what,
                       MODEL_ERROR)
    return out


def shape_of(result: Dict[str, Any]) -> Tuple[int, int]:
    """(rows, columns) of a result (for tests and logs)."""
    return len(result["rows"]), len(result["columns"])
