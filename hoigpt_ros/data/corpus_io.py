"""The on-disk corpus: a directory of sharded ``.npz`` files plus JSON indexes.

Layout (see docs/DATA.md)::

    manifest.json      generator, seed, counts, splits, created, feature layout, fps, shards
    captions.json      per sequence id: split, captions, held-out captions, segments,
                       object spec, object id, shard + index, remaining meta
    shard-00000.npz    many sequences: frame arrays concatenated along time + offsets

Shards hold plain numeric/string arrays only, so they load with ``allow_pickle=False``.
Object point clouds are stored once per distinct cloud within a shard.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from collections import OrderedDict
from typing import Any, Dict, Iterable, Iterator, List, Optional, Tuple

import numpy as np

from .. import __version__
from ..core.errors import InvalidInput
from ..core.sequence import FRAME_DIM, HAND_DIM, HOISequence

SPLITS = ("train", "val", "test", "unseen_object")
CORPUS_FORMAT = "hoigpt-corpus"
CORPUS_VERSION = 1
MANIFEST = "manifest.json"
CAPTIONS = "captions.json"
# meta keys stored as their own fields in captions.json (the rest goes under "meta")
_LIFTED_META = ("split", "heldout_captions", "segments", "object_spec")

FEATURE_LAYOUT = {
    "frame_dim": FRAME_DIM,
    "left": [0, HAND_DIM], "right": [HAND_DIM, 2 * HAND_DIM],
    "object": [2 * HAND_DIM, FRAME_DIM],
    "hand": "wrist joint translation (3, m) + 16 joint rotations as 6D (first two columns);"
            " joint 0 global, 1-15 local, MANO order",
    "object_feature": "translation (3, m) + 6D rotation (6) + articulation (1, rad)",
    "frame": "world, z-up, metres, table plane z = 0",
}


def shard_name(index: int) -> str:
    """File name of shard ``index``."""
    return f"shard-{index:05d}.npz"


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _cloud_key(points: np.ndarray, normals: Optional[np.ndarray]) -> str:
    h = hashlib.sha1(np.ascontiguousarray(points).tobytes())
    if normals is not None:
        h.update(np.ascontiguousarray(normals).tobytes())
    return h.hexdigest()


def _pack_clouds(seqs: List[HOISequence]) -> Dict[str, np.ndarray]:
    keys: "OrderedDict[str, int]" = OrderedDict()
    pts, nrm, has_n, index = [], [], [], []
    for s in seqs:
        if s.object_points is None:
            index.append(-1)
            continue
        key = _cloud_key(s.object_points, s.object_normals)
        if key not in keys:
            keys[key] = len(keys)
            pts.append(s.object_points)
            has_n.append(s.object_normals is not None)
            nrm.append(s.object_normals if s.object_normals is not None
                       else np.zeros_like(s.object_points))
        index.append(keys[key])
    sizes = [len(p) for p in pts]
    return dict(
        cloud_index=np.asarray(index, dtype=np.int64),
        cloud_offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
        cloud_points=(np.concatenate(pts).astype(np.float32) if pts
                      else np.zeros((0, 3), np.float32)),
        cloud_normals=(np.concatenate(nrm).astype(np.float32) if nrm
                       else np.zeros((0, 3), np.float32)),
        cloud_has_normals=np.asarray(has_n, dtype=bool))


def _pack_shard(seqs: List[HOISequence], ids: List[str]) -> Dict[str, np.ndarray]:
    lengths = [s.num_frames for s in seqs]
    arrays = dict(
        ids=np.asarray(ids, dtype=str),
        object_ids=np.asarray([s.object_id for s in seqs], dtype=str),
        offsets=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        left=np.concatenate([s.left for s in seqs]).astype(np.float32),
        right=np.concatenate([s.right for s in seqs]).astype(np.float32),
        object=np.concatenate([s.object for s in seqs]).astype(np.float32),
        contact=np.concatenate([s.contact for s in seqs]).astype(bool),
        time=np.concatenate([s.time for s in seqs]).astype(np.float64),
        fps=np.asarray([s.fps for s in seqs], dtype=np.float64),
        hand_scale=np.stack([s.hand_scale for s in seqs]).astype(np.float32),
        hand_shape=np.stack([s.hand_shape for s in seqs]).astype(np.float32))
    arrays.update(_pack_clouds(seqs))
    return arrays


def _caption_entry(seq: HOISequence, shard: int, index: int) -> Dict[str, Any]:
    meta = dict(seq.meta)
    entry: Dict[str, Any] = dict(split=meta.pop("split", "train"), captions=list(seq.captions))
    for key in _LIFTED_META[1:]:
        if key in meta:
            entry[key] = meta.pop(key)
    entry.update(object_id=seq.object_id, num_frames=seq.num_frames, shard=shard,
                 index=index, meta=meta, has_split="split" in seq.meta)
    return entry


class _ShardWriter:
    """Buffers sequences and flushes them as numbered shards."""

    def __init__(self, out_dir: str, shard_size: int, compress: bool) -> None:
        self.out_dir, self.shard_size, self.compress = out_dir, shard_size, compress
        self.buffer: List[Tuple[str, HOISequence]] = []
        self.shards: List[Dict[str, Any]] = []
        self.entries: Dict[str, Dict[str, Any]] = {}
        self.frames = 0

    def add(self, seq_id: str, seq: HOISequence) -> None:
        if seq_id in self.entries or any(seq_id == i for i, _ in self.buffer):
            raise InvalidInput(f"duplicate sequence id {seq_id!r}", "id")
        split = seq.meta.get("split", "train")
        if split not in SPLITS:
            raise InvalidInput(f"sequence {seq_id!r}: split must be one of {SPLITS}, got "
                               f"{split!r}", "split")
        seq.validate()
        self.buffer.append((seq_id, seq))
        if len(self.buffer) >= self.shard_size:
            self.flush()

    def flush(self) -> None:
        if not self.buffer:
            return
        shard = len(self.shards)
        ids = [i for i, _ in self.buffer]
        seqs = [s for _, s in self.buffer]
        path = os.path.join(self.out_dir, shard_name(shard))
        (np.savez_compressed if self.compress else np.savez)(path, **_pack_shard(seqs, ids))
        for index, (seq_id, seq) in enumerate(self.buffer):
            self.entries[seq_id] = _caption_entry(seq, shard, index)
        frames = int(sum(s.num_frames for s in seqs))
        self.frames += frames
        self.shards.append(dict(file=shard_name(shard), count=len(seqs), frames=frames))
        self.buffer = []


def _sequence_id(seq: HOISequence, position: int) -> str:
    seq_id = str(seq.meta.get("id", "") or f"seq-{position:06d}")
    if not seq_id or "/" in seq_id or seq_id.startswith("."):
        raise InvalidInput(f"bad sequence id {seq_id!r}", "id")
    return seq_id


def write_corpus(sequences: Iterable[HOISequence], out_dir: str, shard_size: int = 500,
                 manifest_extra: Optional[Dict[str, Any]] = None, compress: bool = True,
                 overwrite: bool = False) -> Dict[str, Any]:
    """Write ``sequences`` (consumed lazily) as a corpus in ``out_dir``; returns the manifest.

    A sequence's id is ``meta['id']`` (else ``seq-NNNNNN``) and its split ``meta['split']``
    (else ``train``). ``manifest_extra`` is merged into the manifest (e.g. ``generator``,
    ``seed``, ``generation_seconds``).
    """
    if int(shard_size) < 1:
        raise InvalidInput(f"must be >= 1, got {shard_size}", "shard_size")
    if os.path.exists(os.path.join(out_dir, MANIFEST)) and not overwrite:
        raise InvalidInput(f"{out_dir} already holds a corpus (pass overwrite)", "out_dir")
    os.makedirs(out_dir, exist_ok=True)
    writer = _ShardWriter(out_dir, int(shard_size), compress)
    fps_values = set()
    for position, seq in enumerate(sequences):
        if not isinstance(seq, HOISequence):
            raise InvalidInput(f"item {position} is not an HOISequence", "sequences")
        writer.add(_sequence_id(seq, position), seq)
        fps_values.add(float(seq.fps))
    writer.flush()
    splits = {name: 0 for name in SPLITS}
    for entry in writer.entries.values():
        splits[entry["split"]] += 1
    manifest: Dict[str, Any] = dict(
        format=CORPUS_FORMAT, format_version=CORPUS_VERSION,
        generator=dict(name="write_corpus", version=__version__), seed=None,
        counts=dict(sequences=len(writer.entries), frames=writer.frames,
                    shards=len(writer.shards)),
        splits=splits, created=_dt.datetime.now(_dt.timezone.utc).isoformat(),
        feature_layout=FEATURE_LAYOUT,
        fps=(fps_values.pop() if len(fps_values) == 1 else sorted(fps_values)),
        shards=writer.shards)
    manifest.update(manifest_extra or {})
    with open(os.path.join(out_dir, CAPTIONS), "w", encoding="utf-8") as fh:
        json.dump(writer.entries, fh, default=_json_default)
    with open(os.path.join(out_dir, MANIFEST), "w", encoding="utf-8") as fh:
        json.dump(manifest, fh, indent=2, default=_json_default)
    return manifest


def _read_json(path: str, field: str) -> Any:
    if not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", field)
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", field) from exc


class CorpusReader:
    """Random and sequential access to a corpus written by :func:`write_corpus`."""

    def __init__(self, corpus_dir: str, cache_shards: int = 2) -> None:
        self.dir = corpus_dir
        self.manifest: Dict[str, Any] = _read_json(os.path.join(corpus_dir, MANIFEST),
                                                   "manifest")
        if self.manifest.get("format") != CORPUS_FORMAT:
            raise InvalidInput(f"{corpus_dir}/{MANIFEST} is not a {CORPUS_FORMAT} manifest",
                               "manifest")
        self.entries: Dict[str, Dict[str, Any]] = _read_json(
            os.path.join(corpus_dir, CAPTIONS), "captions")
        self._cache: "OrderedDict[int, Dict[str, np.ndarray]]" = OrderedDict()
        self._cache_size = max(1, int(cache_shards))

    def __len__(self) -> int:
        return len(self.entries)

    def ids(self, split: Optional[str] = None) -> List[str]:
        """Sequence ids of ``split`` (all when ``None``) in storage order."""
        if split is not None and split not in SPLITS:
            raise InvalidInput(f"must be one of {SPLITS}, got {split!r}", "split")
        rows = [(e["shard"], e["index"], i) for i, e in self.entries.items()
                if split is None or e["split"] == split]
        return [i for _, _, i in sorted(rows)]

    def entry(self, seq_id: str) -> Dict[str, Any]:
        """Return the captions.json entry of ``seq_id``."""
        if seq_id not in self.entries:
            raise InvalidInput(f"unknown sequence id {seq_id!r}", "seq_id")
        return self.entries[seq_id]

    def _shard(self, index: int) -> Dict[str, np.ndarray]:
        if index in self._cache:
            self._cache.move_to_end(index)
            return self._cache[index]
        path = os.path.join(self.dir, shard_name(index))
        if not os.path.isfile(path):
            raise InvalidInput(f"no such file: {path}", "shard")
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        self._cache[index] = data
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return data

    def get(self, seq_id: str) -> HOISequence:
        """Return the sequence ``seq_id`` with its captions and meta restored."""
        entry = self.entry(seq_id)
        data = self._shard(int(entry["shard"]))
        i = int(entry["index"])
        if str(data["ids"][i]) != seq_id:
            raise InvalidInput(f"shard {entry['shard']} index {i} is not {seq_id!r}",
                               "captions")
        a, b = int(data["offsets"][i]), int(data["offsets"][i + 1])
        points = normals = None
        k = int(data["cloud_index"][i])
        if k >= 0:
            p0, p1 = int(data["cloud_offsets"][k]), int(data["cloud_offsets"][k + 1])
            points = data["cloud_points"][p0:p1].copy()
            if bool(data["cloud_has_normals"][k]):
                normals = data["cloud_normals"][p0:p1].copy()
        meta = dict(entry.get("meta", {}))
        for key in _LIFTED_META[1:]:
            if key in entry:
                meta[key] = entry[key]
        if entry.get("has_split", True):
            meta["split"] = entry["split"]
        return HOISequence(
            left=data["left"][a:b].copy(), right=data["right"][a:b].copy(),
            object=data["object"][a:b].copy(), fps=float(data["fps"][i]),
            object_id=str(data["object_ids"][i]), captions=list(entry["captions"]),
            contact=data["contact"][a:b].copy(), time=data["time"][a:b].copy(),
            hand_scale=data["hand_scale"][i].copy(), hand_shape=data["hand_shape"][i].copy(),
            object_points=points, object_normals=normals, meta=meta)

    def iter(self, split: Optional[str] = None) -> Iterator[HOISequence]:
        """Sequences of ``split`` in storage order (one shard decoded at a time)."""
        for seq_id in self.ids(split):
            yield self.get(seq_id)
