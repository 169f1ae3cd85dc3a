"""Training of the tokenizer from a YAML config, resumable, single-process or DDP.

Run as ``hoigpt train tokenizer --config config/tokenizer/default.yaml --data CORPUS
--out RUN_DIR`` or, for several processes, ``torchrun --nproc_per_node=N -m
hoigpt_ros train tokenizer ...`` (the ``WORLD_SIZE``/``RANK`` variables torchrun
sets select DDP; gloo on CPU, NCCL on GPUs).

Determinism: every random draw of a step (batch order, MAE masks, codebook resets,
geometric-loss frame picks) comes from generators seeded by ``(seed, step, rank)``,
so a run resumed from a checkpoint continues exactly as an uninterrupted one would.
The run directory is a model directory (see :mod:`.checkpoint`) plus
``train_state.pt`` (optimizer state, step; read with ``weights_only=True``),
``train.log`` and ``metrics.jsonl``.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import shutil
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np
import torch
import torch.distributed as dist
import yaml

from ..core.config import section_from_mapping
from ..core.errors import HOIError, InvalidInput
from .checkpoint import load_model_dir, read_config, save_model_dir, write_model_card
from .features import Normalizer, placement_of
from .losses import LossConfig, TokenizerObjective
from .quantizer import EMACodebook
from .refine import RefineConfig
from .runtime import ONNX_FILES
from .tokenizer import HOITokenizer, TokenizerConfig

STATE_FILE = "train_state.pt"
LOG_FILE = "train.log"
METRICS_FILE = "metrics.jsonl"
LOGGER = logging.getLogger("hoigpt.tokenizer")


# train.trainable: what a run optimises
TRAINABLE = ("all", "decoder")


@dataclass
class TrainConfig:
    """Optimisation schedule (the ``train:`` section of a tokenizer YAML config)."""

    steps: int = 20000
    batch_size: int = 64
    lr: float = 2e-4
    weight_decay: float = 0.0
    warmup_steps: int = 500
    decay_at: List[float] = field(default_factory=lambda: [0.6, 0.85])
    decay_gamma: float = 0.1
    grad_clip: float = 1.0
    val_every: int = 500
    val_batches: int = 8
    ckpt_every: int = 1000
    log_every: int = 50
    seed: int = 0
    window: int = 64
    stride: int = 16
    threads: int = 0
    keep_steps: List[int] = field(default_factory=list)
    # windows whose latents the k-means codebook fit at loss.quantize_start_step uses
    fit_windows: int = 1200
    # "all", or "decoder": encoders and codebooks stay fixed, so every training
    # window keeps its tokens and only their decoding is trained
    trainable: str = "all"

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "TrainConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "train")
        for name in ("steps", "batch_size", "window", "stride", "fit_windows"):
            if not isinstance(getattr(cfg, name), int) or getattr(cfg, name) < 1:
                raise InvalidInput(f"must be a positive integer, got {getattr(cfg, name)!r}",
                                   f"train.{name}")
        if not cfg.lr > 0:
            raise InvalidInput(f"must be > 0, got {cfg.lr}", "train.lr")
        if cfg.trainable not in TRAINABLE:
            raise InvalidInput(f"must be one of {TRAINABLE}, got {cfg.trainable!r}",
                               "train.trainable")
        keep = cfg.keep_steps
        if not isinstance(keep, list) or not all(
                isinstance(k, int) and not isinstance(k, bool) and k > 0 for k in keep):
            raise InvalidInput(f"must be a list of positive step numbers, got {keep!r}",
                               "train.keep_steps")
        return cfg

    def lr_at(self, step: int) -> float:
        """Learning rate of ``step``: linear warm-up, then step decays."""
        warm = min(1.0, (step + 1) / max(1, self.warmup_steps))
        decays = sum(step >= frac * self.steps for frac in self.decay_at)
        return self.lr * warm * self.decay_gamma ** decays


# ------------------------------------------------------------------ configs
def _merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config(path: str) -> Dict[str, Any]:
    """Read a tokenizer YAML config; ``base: other.yaml`` (relative) is merged underneath."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "config") from exc
    if not isinstance(doc, dict):
        raise InvalidInput(f"{path} must hold a mapping", "config")
    base = doc.pop("base", None)
    if base:
        doc = _merge(load_config(os.path.join(os.path.dirname(path), base)), doc)
    return doc


def parse_config(doc: Mapping[str, Any]) -> Tuple[TokenizerConfig, LossConfig, TrainConfig]:
    """Validate the ``model``, ``loss`` and ``train`` sections."""
    allowed = {"model", "loss", "train", "data", "name", "description", "format", "version",
               "meta", "refine"}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise InvalidInput(f"unknown section(s) {unknown}", unknown[0])
    RefineConfig.from_dict(doc.get("refine"))  # used by the runtime, checked here
    model, loss, train = (TokenizerConfig.from_dict(doc.get("model")),
                          LossConfig.from_dict(doc.get("loss")),
                          TrainConfig.from_dict(doc.get("train")))
    if train.trainable == "decoder" and loss.quantize_start_step > 0:
        raise InvalidInput("decoder-only training keeps the codebooks, so "
                           f"loss.quantize_start_step must be 0, got {loss.quantize_start_step}",
                           "train.trainable")
    return model, loss, train


# -------------------------------------------------------------------- data
class WindowBatches:
    """Windows of one split as batches of tensors.

    Each batch holds frames, points, mask, hand scale and ``placement``: the placement
    of the window's *sequence* (its first frame, not the window's), as at inference.
    """

    def __init__(self, sequences: List[Any], window: int, stride: int, num_points: int
                 ) -> None:
        from ..data.windows import WindowDataset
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
    from ..data.corpus_io import CorpusReader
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
        from ..data.corpus_io import CorpusReader
        if not os.path.isdir(data_dir):
            raise InvalidInput(f"no such corpus directory: {data_dir}", "data")
        return list(CorpusReader(data_dir).iter(split))
    from .synthetic import synthetic_sequences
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


# ------------------------------------------------------------ distributed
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


# Codebook fit at ``loss.quantize_start_step``: ``train.fit_windows`` (default 1200)
# windows of 64 frames give 38k hand latents (4x down-sampling), enough for 512 codes
# (a 20-iteration k-means, ~30 s on CPU).
FIT_ITERATIONS = 20


# ----------------------------------------------------------------- trainer
class TokenizerTrainer:
    """One training run (see the module docstring)."""

    def __init__(self, doc: Mapping[str, Any], out_dir: str, data_dir: Optional[str] = None,
                 resume: bool = False, progress: bool = True,
                 init_from: Optional[str] = None) -> None:
        self.out_dir, self.progress, self.init_from = out_dir, progress, init_from
        self.rank, self.world = setup_distributed()
        state_path = os.path.join(out_dir, STATE_FILE)
        self.resuming = resume and os.path.isfile(state_path)
        if resume and not self.resuming:
            LOGGER.warning("no %s in %s: starting a new run", STATE_FILE, out_dir)
        if self.resuming:  # model/loss/data come from the run; the schedule may be extended
            self.init_from = None  # the run's own checkpoint wins
            saved = read_config(out_dir)  # the weights are loaded once, in _build
            doc = dict(saved, train=_merge(saved.get("train") or {}, doc.get("train") or {}))
        self.doc = {k: v for k, v in dict(doc).items() if k not in ("format", "version")}
        self.model_cfg, self.loss_cfg, self.train_cfg = parse_config(self.doc)
        self.data_dir = data_dir
        os.makedirs(out_dir, exist_ok=True)
        self._setup_logging()
        cfg = self.train_cfg
        if cfg.threads > 0:
            torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)  # identical initial weights on every rank
        self.train = WindowBatches(load_sequences(self.doc, data_dir, "train"), cfg.window,
                                   cfg.stride, self.model_cfg.num_points)
        self.val = self._maybe_val()
        self._build(state_path)

    def _setup_logging(self) -> None:
        if self.rank != 0:
            return
        handler = logging.FileHandler(os.path.join(self.out_dir, LOG_FILE))
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        LOGGER.addHandler(handler)
        LOGGER.setLevel(logging.INFO)
        self._handler = handler

    def _maybe_val(self) -> Optional[WindowBatches]:
        try:
            seqs = load_sequences(self.doc, self.data_dir, "val")
        except InvalidInput:
            return None
        if not seqs:
            return None
        return WindowBatches(seqs, self.train_cfg.window, self.train_cfg.window,
                             self.model_cfg.num_points)

    def _build(self, state_path: str) -> None:
        if self.resuming:
            self.model, self.normalizer, saved = load_model_dir(self.out_dir)
            state = torch.load(state_path, map_location="cpu", weights_only=True)
            self.step = int(state["step"])
            meta = saved.get("meta") or {}
            self.lineage = {k: meta[k] for k in LINEAGE_KEYS if k in meta}
        elif self.init_from:
            self.model, self.normalizer, self.lineage = initial_model(
                self.init_from, self.model_cfg, self.loss_cfg.quantize_start_step > 0)
            state, self.step = None, 0
        else:
            self.model = HOITokenizer(self.model_cfg)
            self.normalizer = Normalizer.fit(self.train.full_sequences(),
                                             self.model_cfg.placement,
                                             placement_yaw=self.model_cfg.placement_yaw)
            state, self.step, self.lineage = None, 0, {}
        self.model.train()
        if self.train_cfg.trainable == "decoder":
            self.model.freeze_encoders()
        self.objective = TokenizerObjective(self.model, self.normalizer, self.loss_cfg)
        self.wrapped = self.objective
        if self.world > 1:
            self.wrapped = torch.nn.parallel.DistributedDataParallel(self.objective)
        params = [p for p in self.model.parameters() if p.requires_grad]
        self.optimizer = torch.optim.AdamW(params, lr=self.train_cfg.lr, betas=(0.9, 0.99),
                                           weight_decay=self.train_cfg.weight_decay)
        if state is not None:
            self.optimizer.load_state_dict(state["optimizer"])
            torch.random.set_rng_state(state["torch_rng"])
        world_batch = max(self.train_cfg.batch_size, self.world)
        self.order = BatchOrder(len(self.train), world_batch, self.train_cfg.seed,
                                self.rank, self.world)

    # ------------------------------------------------------------- steps
    def train_step(self) -> Dict[str, float]:
        """One optimisation step; returns the loss parts."""
        cfg = self.train_cfg
        batch = self.train.batch(self.order.indices(self.step))
        gen = _step_generator(cfg.seed, self.step, self.rank)
        for group in self.optimizer.param_groups:
            group["lr"] = cfg.lr_at(self.step)
        use_geo = self.step >= self.loss_cfg.geo_start_step
        if self.step == self.loss_cfg.quantize_start_step > 0:
            self.fit_codebooks()
        self._freeze_codebooks(self.train_cfg.trainable == "decoder"
                               or 0 < self.loss_cfg.codebook_freeze_step <= self.step)
        loss, parts = self.wrapped(batch["frames"], batch["points"], batch["mask"],
                                   batch["hand_scale"], gen, use_geo, batch["placement"],
                                   self.quantizing)
        if not torch.isfinite(loss):
            raise HOIError(f"loss became {float(loss)} at step {self.step}", "loss")
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.grad_clip)
        self.optimizer.step()
        self.step += 1
        return {k: float(v.detach()) for k, v in parts.items()}

    def _freeze_codebooks(self, frozen: bool) -> None:
        for key in self.model.token_keys:
            self.model.codebook(key).frozen = frozen

    @property
    def quantizing(self) -> bool:
        """False during the continuous warm-up (``loss.quantize_start_step``)."""
        return self.step >= self.loss_cfg.quantize_start_step

    @torch.no_grad()
    def fit_codebooks(self) -> None:
        """Fit every codebook by k-means to the encoders' latents of training windows.

        ``train.fit_windows`` windows spread over the split (the same on every rank), encoded
        by the current weights; each EMA count starts at its code's share of a batch.
        """
        self.model.eval()
        cfg = self.train_cfg
        picks = np.linspace(0, len(self.train) - 1, min(len(self.train), cfg.fit_windows))
        latents: Dict[str, List[torch.Tensor]] = {}
        for start in range(0, len(picks), cfg.batch_size):
            b = self.train.batch(picks[start:start + cfg.batch_size].astype(int).tolist())
            for key, z in self._window_latents(b).items():
                latents.setdefault(key, []).append(z.permute(0, 2, 1).reshape(-1, z.shape[1]))
        self.model.train()
        per_window = cfg.window // self.model_cfg.downsample
        gen = torch.Generator().manual_seed(cfg.seed + self.step)
        if "hand_right" in latents:  # one codebook for both hands
            latents["hand_left"] += latents.pop("hand_right")
        for key, parts in latents.items():
            streams = 2 if key == "hand_left" else 1
            self.model.codebook(key).fit(torch.cat(parts), streams * cfg.batch_size * per_window,
                                         FIT_ITERATIONS, gen)
        LOGGER.info("step %d: codebooks fitted by k-means to the latents of %d windows",
                    self.step, len(picks))

    def _window_latents(self, batch: Mapping[str, Any]) -> Dict[str, torch.Tensor]:
        """Continuous latents per stream of a batch of raw windows (current weights)."""
        left, right, obj = self.normalizer.normalize(batch["frames"], batch["placement"])
        shape = self.model.shape_feature(
            batch["points"], self.normalizer.placement_condition(batch["placement"]))
        return self.model.encode_latents(left, right, obj, shape)

    @torch.no_grad()
    def validate(self) -> Dict[str, float]:
        """Mean losses and codebook usage over fixed validation windows (no updates)."""
        if self.val is None:
            return {}
        self.model.eval()
        count = min(len(self.val), self.train_cfg.val_batches * self.train_cfg.batch_size)
        picks = np.linspace(0, len(self.val) - 1, count).astype(int).tolist()
        sums: Dict[str, float] = {}
        used: Dict[str, set] = {}
        size = self.train_cfg.batch_size
        for start in range(0, len(picks), size):
            b = self.val.batch(picks[start:start + size])
            _, parts = self.objective(b["frames"], b["points"], b["mask"], b["hand_scale"],
                                      torch.Generator().manual_seed(start), True,
                                      b["placement"], self.quantizing)
            for key, value in parts.items():
                sums[key] = sums.get(key, 0.0) + float(value) * len(b["frames"])
            for key, idx in self.model.nearest_indices(self._window_latents(b)).items():
                used.setdefault(key, set()).update(idx.reshape(-1).tolist())
        self.model.train()
        out = {f"val_{k}": v / len(picks) for k, v in sums.items()}
        for key, codes in used.items():
            out[f"val_usage_{key}"] = len(codes) / self.model.codebook(key).num_codes
        return out

    def save(self, status: str) -> None:
        """Write the model directory and the resume state (rank 0 only)."""
        if self.rank == 0:
            for name in ONNX_FILES:  # never leave stale graphs behind
                if os.path.exists(os.path.join(self.out_dir, name)):
                    os.remove(os.path.join(self.out_dir, name))
            save_model_dir(self.out_dir, self.model, self.normalizer, self.doc,
                           self._meta(status))
            params = sum(p.numel() for p in self.model.parameters() if p.requires_grad)
            write_model_card(self.out_dir, read_config(self.out_dir), params, len(self.train))
            state = dict(step=self.step, optimizer=self.optimizer.state_dict(),
                         torch_rng=torch.random.get_rng_state())
            tmp = os.path.join(self.out_dir, STATE_FILE + ".tmp")
            torch.save(state, tmp)
            os.replace(tmp, os.path.join(self.out_dir, STATE_FILE))
        if self.world > 1:
            dist.barrier()

    def _meta(self, status: str) -> Dict[str, Any]:
        """Return the ``meta`` section saved with the model (with its lineage if fine-tuned)."""
        return dict(step=self.step, status=status, world_size=self.world,
                    data=describe_corpus(self.data_dir), **self.lineage)

    def keep_snapshot(self) -> str:
        """Keep this step's model as ``<out>/step_<N>/`` (a model directory with ONNX)."""
        directory = os.path.join(self.out_dir, f"step_{self.step}")
        if self.rank == 0:
            os.makedirs(directory, exist_ok=True)
            save_model_dir(directory, self.model, self.normalizer, self.doc,
                           self._meta("snapshot"))
            self._export(directory)
            LOGGER.info("kept the step-%d model in %s", self.step, directory)
        if self.world > 1:
            dist.barrier()
        return directory

    def _export(self, directory: Optional[str] = None) -> None:
        """ONNX graphs of the current weights, so the directory serves the runtime."""
        if self.rank != 0:
            return
        from .export import export_onnx
        try:
            export_onnx(self.model.eval(), directory or self.out_dir)
        except Exception as exc:  # the weights are saved; a failed export must not lose them
            LOGGER.warning("ONNX export failed (run `hoigpt export tokenizer`): %s", exc)
        finally:
            self.model.train()

    def _log_metrics(self, record: Dict[str, Any]) -> None:
        if self.rank != 0:
            return
        with open(os.path.join(self.out_dir, METRICS_FILE), "a", encoding="utf-8") as fh:
            fh.write(json.dumps(record) + "\n")
        LOGGER.info(" ".join(f"{k}={v:.5g}" if isinstance(v, float) else f"{k}={v}"
                             for k, v in record.items()))

    def _out_of_time(self, deadline: Optional[float]) -> bool:
        flag = torch.tensor([1.0 if deadline is not None and time.time() > deadline else 0.0])
        if self.world > 1:  # every rank must stop at the same step
            dist.all_reduce(flag, op=dist.ReduceOp.MAX)
        return bool(flag.item() > 0)

    def run(self, max_minutes: Optional[float] = None, max_steps: Optional[int] = None
            ) -> Dict[str, Any]:
        """Train until ``train.steps`` (or ``max_steps`` more steps, or the time budget)."""
        cfg = self.train_cfg
        deadline = time.time() + 60.0 * max_minutes if max_minutes else None
        stop_at = cfg.steps if max_steps is None else min(cfg.steps, self.step + max_steps)
        LOGGER.info("%s at step %d of %d (world %d, %d train windows)",
                    "resuming" if self.resuming else "starting", self.step, cfg.steps,
                    self.world, len(self.train))
        bar = _progress(self.step, cfg.steps, self.progress and self.rank == 0)
        parts: Dict[str, float] = {}
        t0, status = time.time(), "complete"
        while self.step < stop_at:
            parts = self.train_step()
            bar.update(1)
            bar.set_postfix(loss=f"{parts['total']:.4f}")
            if self.step % cfg.log_every == 0 or self.step == stop_at:
                self._log_metrics(dict(step=self.step, lr=cfg.lr_at(self.step - 1), **parts))
            if cfg.val_every and self.step % cfg.val_every == 0 and self.rank == 0:
                self._log_metrics(dict(step=self.step, **self.validate()))
            if cfg.ckpt_every and self.step % cfg.ckpt_every == 0:
                self.save("running")
            if self.step in cfg.keep_steps:
                self.keep_snapshot()
            if self._out_of_time(deadline):
                status = "paused"
                break
        bar.close()
        if self.step < cfg.steps and status == "complete":
            status = "paused"
        self.save(status)
        self._export()
        seconds = time.time() - t0
        LOGGER.info("%s at step %d after %.1f s", status, self.step, seconds)
        return dict(step=self.step, status=status, seconds=seconds, last=parts,
                    out_dir=self.out_dir)

    def close(self) -> None:
        """Detach the log file handler."""
        handler = getattr(self, "_handler", None)
        if handler is not None:
            LOGGER.removeHandler(handler)
            handler.close()


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def set_postfix(self, **kwargs: Any) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(start: int, total: int, enabled: bool):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm
    return tqdm(total=total, initial=start, desc="tokenizer", unit="step", dynamic_ncols=True)


def train_tokenizer(doc: Mapping[str, Any], out_dir: str, data_dir: Optional[str] = None,
                    resume: bool = False, max_minutes: Optional[float] = None,
                    max_steps: Optional[int] = None, progress: bool = True,
                    init_from: Optional[str] = None) -> Dict[str, Any]:
    """Train (or resume) a tokenizer run; returns a summary dict.

    ``init_from``: a model directory whose weights, codebooks and normalisation start a
    new run (fine-tuning; see :func:`initial_model`). Ignored when resuming.
    """
    trainer = TokenizerTrainer(doc, out_dir, data_dir, resume, progress, init_from)
    try:
        return trainer.run(max_minutes, max_steps)
    finally:
        trainer.close()


LINEAGE_KEYS = ("initialized_from", "initialized_at_step")


def initial_model(source: str, model_cfg: TokenizerConfig, refit_codebooks: bool = False
                  ) -> Tuple[HOITokenizer, Normalizer, Dict[str, Any]]:
    """Weights, codebooks, normalisation and lineage of model directory ``source``.

    The new run gets a fresh optimizer and schedule (step 0) and keeps the source's
    normalisation, which its weights were trained with. The config's ``model`` section
    must equal the source's but for ``CODEBOOK_UPDATE_KEYS`` (the codebooks' EMA decay
    and dead-code threshold, which the new run uses) and, when the new run refits its
    codebooks by k-means (``refit_codebooks``: ``loss.quantize_start_step`` > 0), for
    ``CODEBOOK_SIZE_KEYS``: a codebook whose size changes starts empty and is fitted at
    that step. ``model.decoder_context`` may grow: the added blocks start as the
    identity. The first other key that differs is named in the error. The lineage
    (``LINEAGE_KEYS``: the source's name and step) goes into the run's meta.
    """
    if not os.path.isdir(source):
        raise InvalidInput(f"no such model directory: {source}", "init_from")
    model, normalizer, saved = load_model_dir(source)
    theirs, ours = asdict(model.config), asdict(model_cfg)
    free = CODEBOOK_UPDATE_KEYS + (CODEBOOK_SIZE_KEYS if refit_codebooks else ())
    if ours["decoder_context"] >= theirs["decoder_context"]:
        free += ("decoder_context",)
    for key in ours:
        if theirs[key] != ours[key] and key not in free:
            hint = (" (a codebook size may change only with loss.quantize_start_step > 0)"
                    if key in CODEBOOK_SIZE_KEYS else "")
            raise InvalidInput(f"{source} has {key}={theirs[key]!r}, this config "
                               f"{ours[key]!r}: fine-tuning needs the same model{hint}",
                               f"model.{key}")
    if any(theirs[key] != ours[key] for key in CODEBOOK_SIZE_KEYS + ("decoder_context",)):
        model = _rebuilt_model(model, model_cfg)
    model.config = model_cfg  # the codebooks update as the new config says
    for key in model.token_keys:
        codebook = model.codebook(key)
        codebook.mu, codebook.reset_threshold = model_cfg.ema_mu, model_cfg.reset_threshold
    lineage = dict(zip(LINEAGE_KEYS, (describe_run(source),
                                      (saved.get("meta") or {}).get("step"))))
    return model, normalizer, lineage


def _rebuilt_model(source: HOITokenizer, model_cfg: TokenizerConfig) -> HOITokenizer:
    """Build a ``model_cfg`` model holding ``source``'s weights and same-size codebooks.

    The resized codebooks stay uninitialised (they are fitted before use); decoder
    context blocks ``source`` lacks keep their identity initialisation.
    """
    model = HOITokenizer(model_cfg)
    old = dict(source.named_modules())
    resized = tuple(f"{name}." for name, module in model.named_modules()
                    if isinstance(module, EMACodebook) and module.num_codes != old[name].num_codes)
    theirs = source.state_dict()
    model.load_state_dict({k: v if k.startswith(resized) or k not in theirs else theirs[k]
                           for k, v in model.state_dict().items()})
    return model.train(source.training)


# Model keys a fine-tune may change: how the EMA codebooks update, not what they hold.
CODEBOOK_UPDATE_KEYS = ("ema_mu", "reset_threshold")
# ... and, when it refits them by k-means, how many codes they hold.
CODEBOOK_SIZE_KEYS = ("hand_codes", "object_codes", "joint_codes")


# Loss weights that act only from ``geo_start_step`` on: runs that differ only in these
# compute exactly the same steps before it, so one may branch from the other there.
GEOMETRIC_WEIGHTS = ("penetration", "contact_approach", "contact_region")


def branch_run(source: str, out_dir: str, doc: Mapping[str, Any]) -> int:
    """Start ``out_dir`` (config ``doc``) from the checkpoint of run ``source``.

    Exact, not an approximation: allowed only when ``doc`` differs from the source's
    config in the geometric loss weights (and ``train.steps``, ``train.keep_steps``)
    alone and the source has not passed ``geo_start_step``, so the steps so far are the
    ones ``doc`` would have computed. The Table 3 geometric ablations share their
    reconstruction phase this way.
    Returns the step the branch starts at; bad combinations raise InvalidInput.
    """
    state_path = os.path.join(source, STATE_FILE)
    if not os.path.isfile(state_path):
        raise InvalidInput(f"{source} has no {STATE_FILE} to branch from", "branch_from")
    if os.path.exists(os.path.join(out_dir, STATE_FILE)):
        raise InvalidInput(f"{out_dir} already holds a run", "out")
    saved = read_config(source)
    new = {k: v for k, v in dict(doc).items() if k not in ("format", "version", "meta")}
    old_parts, new_parts = parse_config(saved), parse_config(new)
    old_loss, new_loss = (asdict(p[1]) for p in (old_parts, new_parts))
    old_train, new_train = (dict(asdict(p[2]), steps=0, keep_steps=[])  # no effect on weights
                            for p in (old_parts, new_parts))
    same = (old_parts[0] == new_parts[0] and old_train == new_train
            and all(old_loss[k] == new_loss[k] for k in old_loss if k not in GEOMETRIC_WEIGHTS)
            and (saved.get("data") or {}) == (new.get("data") or {}))
    if not same:
        raise InvalidInput(f"{source} differs from this config in more than the geometric "
                           f"loss weights {GEOMETRIC_WEIGHTS}", "branch_from")
    step = int(torch.load(state_path, map_location="cpu", weights_only=True)["step"])
    if step > new_parts[1].geo_start_step:
        raise InvalidInput(f"{source} is at step {step}, past geo_start_step "
                           f"{new_parts[1].geo_start_step}: the runs already differ",
                           "branch_from")
    model, normalizer, _ = load_model_dir(source)
    meta = dict(saved.get("meta") or {}, branched_from=describe_run(source), step=step,
                status="paused")
    os.makedirs(out_dir, exist_ok=True)
    save_model_dir(out_dir, model, normalizer, new, meta)
    for name in (STATE_FILE, METRICS_FILE):
        if os.path.isfile(os.path.join(source, name)):
            shutil.copyfile(os.path.join(source, name), os.path.join(out_dir, name))
    return step


def describe_run(run_dir: str) -> str:
    """Name a run by its config name (never by a local path)."""
    return str(read_config(run_dir).get("name") or os.path.basename(os.path.normpath(run_dir)))


def describe(doc: Mapping[str, Any]) -> Dict[str, Any]:
    """Parameter counts of the model a config builds (for docs and the bench)."""
    model_cfg, loss_cfg, train_cfg = parse_config(doc)
    model = HOITokenizer(model_cfg)
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    frozen = sum(p.numel() for p in model.parameters() if not p.requires_grad)
    return dict(trainable=trainable, frozen=frozen, model=asdict(model_cfg),
                downsample=model_cfg.downsample, steps=train_cfg.steps,
                log10_params=math.log10(max(trainable, 1)))
