"""Training data: corpus windows in batches, a deterministic batch order, DDP set-up."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np
import torch
import torch.distributed as dist

from ...core.errors import InvalidInput
from ..features import placement_of


class WindowBatches:
    """Windows of one split as batches of tensors.

    Each batch holds frames, points, mask, hand scale and ``placement``: the placement
    of the window's *sequence* (its first frame, not the window's), as at inference.
    """

    def __init__(self, sequences: List[Any], window: int, stride: int, num_points: int
                 ) -> None:
        from ...data.windows import WindowDataset
        if not sequences:
            raise InvalidInput("no sequences in this split", "data")
        for seq in sequences:
            if seq.object_points is None:
                raise InvalidInput(f"sequence {seq.meta.get('id', seq.object_id)!r} has no "
                                   "object point cloud", "object_points")
        self.scales = np.stack([np.asarray(s.hand_scale, np.float32) for s in sequences])
        self.placements = np.stack([placement_of(s.features()) for s in sequences]
                                   ).astype(np.float32)
        self.dataset = WindowDataset(sequences, split=None, window=window, stride=stride,
                                     num_points=num_points)

    def __len__(self) -> int:
        return len(self.dataset)

    def batch(self, indices: List[int]) -> Dict[str, torch.Tensor]:
        """Stack the windows ``indices``."""
        items = [self.dataset[int(i)] for i in indices]
        points = torch.stack([torch.cat([it["object_points"], it["object_normals"]], -1)
                              for it in items])
        seqs = [int(it["seq_index"]) for it in items]
        return dict(frames=torch.stack([it["features"] for it in items]), points=points,
                    mask=torch.stack([it["mask"] for it in items]),
                    hand_scale=torch.from_numpy(self.scales[seqs]),
                    placement=torch.from_numpy(self.placements[seqs]))

    def full_sequences(self) -> List[np.ndarray]:
        """Return the raw (T, 208) features of every sequence (for the statistics)."""
        return [self.dataset.sequence_features(i) for i in range(self.dataset.num_sequences)]


def describe_corpus(data_dir: Optional[str]) -> str:
    """Name a corpus by what made it (generator, seed, size), never by a local path."""
    if not data_dir:
        return "synthetic"
    from ...data.corpus_io import CorpusReader
    try:
        manifest = CorpusReader(data_dir).manifest
    except Exception:  # noqa: BLE001 - an unreadable manifest: fall back to the folder name
        return os.path.basename(os.path.normpath(data_dir))
    gen = manifest.get("generator", {})
    return (f"{gen.get('name', 'corpus')} {gen.get('version', '')} seed "
            f"{manifest.get('seed', '?')}, {manifest.get('counts', {}).get('sequences', '?')} "
            f"sequences ({os.path.basename(os.path.normpath(data_dir))})")


def load_sequences(doc: Mapping[str, Any], data_dir: Optional[str], split: str) -> List[Any]:
    """Sequences of ``split`` from a corpus directory, or synthetic ones without a corpus."""
    data_cfg = dict(doc.get("data") or {})
    data_dir = data_dir or data_cfg.get("corpus")
    if data_dir:
        from ...data.corpus_io import CorpusReader
        if not os.path.isdir(data_dir):
            raise InvalidInput(f"no such corpus directory: {data_dir}", "data")
        return list(CorpusReader(data_dir).iter(split))
    from ..synthetic import synthetic_sequences
    syn = dict(data_cfg.get("synthetic") or {})
    count = int(syn.get("sequences", 32))
    count = count if split == "train" else max(2, count // 8)
    offset = {"train": 0, "val": 100000, "test": 200000}.get(split, 300000)
    return synthetic_sequences(count, int(syn.get("frames", 96)), offset, split)


class BatchOrder:
    """Global batch ``step`` of a seeded per-epoch permutation; each rank takes a slice."""

    def __init__(self, size: int, batch: int, seed: int, rank: int, world: int) -> None:
        self.size, self.batch, self.seed, self.rank, self.world = size, batch, seed, rank, world
        self._perms: Dict[int, torch.Tensor] = {}

    def _perm(self, epoch: int) -> torch.Tensor:
        if epoch not in self._perms:
            gen = torch.Generator().manual_seed(self.seed * 1000003 + epoch)
            self._perms = {epoch: torch.randperm(self.size, generator=gen)}
        return self._perms[epoch]

    def indices(self, step: int) -> List[int]:
        """Window indices this rank trains on at ``step``."""
        pos = np.arange(step * self.batch, (step + 1) * self.batch)
        picked = [int(self._perm(int(p // self.size))[int(p % self.size)]) for p in pos]
        return picked[self.rank::self.world]


def setup_distributed() -> Tuple[int, int]:
    """(rank, world size); initialises the process group when torchrun started us."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend, init_method="env://")
    if world > 1:
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def _step_generator(seed: int, step: int, rank: int) -> torch.Generator:
    return torch.Generator().manual_seed((seed * 7919 + step) * 64 + rank)
