"""The tokenizer training loop: resumable, deterministic, single-process or DDP."""

from __future__ import annotations

import json
import logging
import os
import time
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
import torch
import torch.distributed as dist

from ...core.errors import HOIError, InvalidInput
from ...core.progress import progress_bar
from ..checkpoint import load_model_dir, read_config, save_model_dir, write_model_card
from ..export import export_onnx
from ..features import Normalizer
from ..losses import TokenizerObjective
from ..runtime import ONNX_FILES
from ..tokenizer import HOITokenizer
from .config import LOGGER, LOG_FILE, METRICS_FILE, STATE_FILE, parse_config, _merge
from .data import (BatchOrder, WindowBatches, describe_corpus, load_sequences, setup_distributed,
                   _step_generator)
from .lineage import LINEAGE_KEYS, initial_model


# Codebook fit at ``loss.quantize_start_step``: ``train.fit_windows`` (default 1200)
# windows of 64 frames give 38k hand latents (4x down-sampling), enough for 512 codes
# (a 20-iteration k-means, ~30 s on CPU).
FIT_ITERATIONS = 20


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
        bar = progress_bar(total=cfg.steps, initial=self.step, desc="tokenizer", unit="step",
                           enabled=self.progress and self.rank == 0)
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
