"""Contrastive training of the text-HOI evaluator (``hoigpt train evaluator``).

Resumable (``train_state.pt`` every ``train.ckpt_every`` steps; every random draw of
a step comes from a generator seeded by ``(seed, step)``), single-process or DDP under
``torchrun`` (each rank embeds its slice of the batch; the loss is computed over the
gathered batch, so every rank sees every negative). Validation reports R-Precision
(top 1/3, batches of 32) on the val split with the training captions and with the
held-out caption templates, which no training step sees.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..core.config import require_positive_ints, section_from_mapping
from ..core.errors import InvalidInput
from ..core.sequence import HOISequence
from .evaluator import (EvaluatorConfig, HOIEvaluator, MotionStats, build_modules,
                        build_vocab, object_extents, pad_batch, save_evaluator)
from .metrics import r_precision
from .runlog import log_to_run

LOGGER = logging.getLogger("hoigpt.evaluator")
STATE_FILE = "train_state.pt"


@dataclass
class EvaluatorTrainConfig:
    """The ``train:`` section of an evaluator config."""

    steps: int = 3000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    temperature: float = 0.07
    val_every: int = 500
    ckpt_every: int = 250
    log_every: int = 50
    seed: int = 0
    threads: int = 0

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "EvaluatorTrainConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "train")
        require_positive_ints(cfg, ("steps", "batch_size", "ckpt_every", "log_every"), "train")
        if not cfg.lr > 0 or not cfg.temperature > 0:
            raise InvalidInput("lr and temperature must be > 0", "train.lr")
        return cfg

    def lr_at(self, step: int) -> float:
        """Linear warm-up, then cosine decay to 5% of ``lr``."""
        warm = min(1.0, (step + 1) / max(1, self.warmup_steps))
        progress = min(1.0, step / max(1, self.steps))
        return self.lr * warm * (0.05 + 0.95 * 0.5 * (1 + np.cos(np.pi * progress)))


def action_key(seq: HOISequence) -> str:
    """Return what a caption says of a sequence: its (verb, hands) chain and object name."""
    from ..data.captions import object_display_name
    segs = seq.meta.get("segments") or []
    chain = ";".join(f"{s.get('verb')}/{s.get('hands')}" for s in segs)
    return f"{object_display_name(seq.object_id)}|{chain or (seq.captions or [''])[0]}"


class PairSet:
    """The sequences of one split with their captions, as evaluator inputs."""

    def __init__(self, seqs: Sequence[HOISequence]) -> None:
        usable = [s for s in seqs if s.captions]
        if not usable:
            raise InvalidInput("no captioned sequences in this split", "data")
        self.seqs = usable
        self.frames = [np.asarray(s.features(), np.float32) for s in usable]
        self.extents = [object_extents(s) for s in usable]
        self.captions = [list(s.captions) for s in usable]
        self.heldout = [list(s.meta.get("heldout_captions") or []) for s in usable]
        keys = [action_key(s) for s in usable]
        index = {k: i for i, k in enumerate(sorted(set(keys)))}
        self.keys = np.asarray([index[k] for k in keys], np.int64)

    def __len__(self) -> int:
        return len(self.seqs)

    def motion_batch(self, stats: MotionStats, rows: Sequence[int], stride: int = 1
                     ) -> Tuple[Any, Any]:
        """Return the padded torch motion input and lengths of ``rows``."""
        import torch
        x, lengths = pad_batch([stats.motion_input(self.frames[i], self.extents[i], stride)
                                for i in rows])
        return torch.from_numpy(x), torch.from_numpy(lengths)


def retrieval(evaluator: HOIEvaluator, pairs: PairSet, heldout: bool = False,
              repeats: int = 5) -> Dict[str, float]:
    """R-Precision top-1/2/3 and MMDist of ``pairs``' captions against their motions.

    Caption ``r mod n`` of each sequence in repetition r (the held-out templates when
    ``heldout``); batches reshuffled in every repetition.
    """
    motion = evaluator.embed_motions(pairs.seqs)
    source = pairs.heldout if heldout else pairs.captions
    tops, mms = [], []
    for r in range(repeats):
        texts = [c[r % len(c)] if c else "" for c in source]
        top, mm = r_precision(evaluator.embed_texts(texts), motion,
                              rng=np.random.default_rng(r))
        tops.append(top)
        mms.append(mm)
    top = np.mean(tops, axis=0)
    return {"top1": float(top[0]), "top2": float(top[1]), "top3": float(top[2]),
            "mmdist": float(np.mean(mms))}


class EvaluatorTrainer:
    """One evaluator training run (see the module docstring)."""

    def __init__(self, doc: Mapping[str, Any], out_dir: str, train: Sequence[HOISequence],
                 val: Sequence[HOISequence], resume: bool = False,
                 data_name: str = "") -> None:
        import torch
        from .trainer import setup_distributed
        unknown = sorted(set(doc) - {"model", "train", "name", "description", "data"})
        if unknown:
            raise InvalidInput(f"unknown section(s) {unknown}", unknown[0])
        self.doc = dict(doc)
        self.cfg = EvaluatorConfig.from_dict(doc.get("model"))
        self.tcfg = EvaluatorTrainConfig.from_dict(doc.get("train"))
        self.rank, self.world = setup_distributed()
        if self.tcfg.threads:
            torch.set_num_threads(self.tcfg.threads)
        self.out_dir, self.data_name, self.torch = out_dir, data_name, torch
        self.train, self.val = PairSet(train), (PairSet(val) if val else None)
        self.stats = MotionStats.fit(self.train.frames, self.cfg.frame_stride)
        self.vocab = build_vocab([c for caps in self.train.captions for c in caps])
        torch.manual_seed(self.tcfg.seed)
        self.motion, self.text = build_modules(self.cfg, len(self.vocab))
        params = list(self.motion.parameters()) + list(self.text.parameters())
        self.params = sum(p.numel() for p in params)
        self.opt = torch.optim.AdamW(params, lr=self.tcfg.lr,
                                     weight_decay=self.tcfg.weight_decay)
        self.step = 0
        self.evaluator = HOIEvaluator(self.cfg, self.stats, self.vocab, self.motion,
                                      self.text)
        os.makedirs(out_dir, exist_ok=True)
        state = os.path.join(out_dir, STATE_FILE)
        if resume and os.path.isfile(state):
            self._load(state)

    def _load(self, path: str) -> None:
        state = self.torch.load(path, weights_only=True)
        self.motion.load_state_dict(state["motion"])
        self.text.load_state_dict(state["text"])
        self.opt.load_state_dict(state["opt"])
        self.step = int(state["step"])
        LOGGER.info("resuming at step %d", self.step)

    def _loss(self, rows: np.ndarray, gen: Any) -> Any:
        torch = self.torch
        caps = [self.train.captions[i][int(torch.randint(len(self.train.captions[i]), (1,),
                                                         generator=gen))] for i in rows]
        local = rows[self.rank::self.world]
        z_m = self.motion(*self.train.motion_batch(self.stats, local, self.cfg.frame_stride))
        z_t = self.text(*self.evaluator.text_inputs(caps[self.rank::self.world]))
        if self.world > 1:
            z_m, z_t = (_gather(z) for z in (z_m, z_t))
            order = np.concatenate([np.arange(len(rows))[r::self.world]
                                    for r in range(self.world)])
            rows = rows[order]
        keys = torch.from_numpy(self.train.keys[rows])
        positive = (keys[:, None] == keys[None]).float()
        target = positive / positive.sum(1, keepdim=True)
        logits = z_t @ z_m.T / self.tcfg.temperature
        log_t = torch.log_softmax(logits, dim=1)
        log_m = torch.log_softmax(logits.T, dim=1)
        return -0.5 * ((target * log_t).sum(1).mean() + (target * log_m).sum(1).mean())

    def train_step(self) -> float:
        """One optimisation step; returns the loss."""
        torch = self.torch
        gen = torch.Generator().manual_seed(self.tcfg.seed * 100003 + self.step)
        rows = torch.randperm(len(self.train), generator=gen)[:self.tcfg.batch_size].numpy()
        self.motion.train()
        self.text.train()
        for group in self.opt.param_groups:
            group["lr"] = self.tcfg.lr_at(self.step)
        loss = self._loss(rows, gen)
        self.opt.zero_grad()
        loss.backward()
        if self.world > 1:
            _average_gradients(self.opt)
        torch.nn.utils.clip_grad_norm_([p for g in self.opt.param_groups for p in g["params"]],
                                       1.0)
        self.opt.step()
        self.step += 1
        return float(loss.item())

    def validate(self) -> Dict[str, float]:
        """R-Precision on the val split (training and held-out caption templates)."""
        self.motion.eval()
        self.text.eval()
        if self.val is None or len(self.val) < 32:
            return {}
        out = {f"val_{k}": v for k, v in retrieval(self.evaluator, self.val).items()}
        if any(self.val.heldout):
            out.update({f"val_heldout_{k}": v for k, v in
                        retrieval(self.evaluator, self.val, heldout=True).items()})
        return out

    def save(self, status: str, metrics: Optional[Dict[str, float]] = None) -> None:
        """Write the model directory and the resume state (rank 0)."""
        if self.rank != 0:
            return
        meta = dict(step=self.step, steps=self.tcfg.steps, status=status,
                    data=self.data_name, parameters=self.params,
                    train_sequences=len(self.train), **(metrics or {}))
        save_evaluator(self.out_dir, self.cfg, self.stats, self.vocab, self.motion, self.text,
                       dict(meta, config=self.doc))
        tmp = os.path.join(self.out_dir, STATE_FILE + ".tmp")
        self.torch.save(dict(motion=self.motion.state_dict(), text=self.text.state_dict(),
                             opt=self.opt.state_dict(), step=self.step), tmp)
        os.replace(tmp, os.path.join(self.out_dir, STATE_FILE))

    def _log(self, record: Dict[str, Any]) -> None:
        if self.rank != 0:
            return
        LOGGER.info(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                             for k, v in record.items()))
        with open(os.path.join(self.out_dir, "metrics.jsonl"), "a", encoding="utf-8") as fh:
            fh.write(json.dumps(record) + "\n")

    def run(self, max_minutes: Optional[float] = None, progress: bool = True
            ) -> Dict[str, Any]:
        """Train to ``train.steps`` (or the time budget); returns a summary."""
        from ..core.progress import progress_bar
        deadline = time.time() + 60 * max_minutes if max_minutes else None
        bar = progress_bar(total=self.tcfg.steps, initial=self.step, desc="evaluator",
                           unit="step", enabled=progress and self.rank == 0)
        t0, metrics, status = time.time(), {}, "complete"
        while self.step < self.tcfg.steps:
            loss = self.train_step()
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.3f}")
            if self.step % self.tcfg.log_every == 0:
                self._log(dict(step=self.step, loss=loss, lr=self.tcfg.lr_at(self.step)))
            if self.tcfg.val_every and self.step % self.tcfg.val_every == 0:
                metrics = self.validate()
                self._log(dict(step=self.step, **metrics))
            if self.step % self.tcfg.ckpt_every == 0:
                self.save("running", metrics)
            if deadline and time.time() > deadline:
                status = "paused"
                break
        bar.close()
        metrics = self.validate()
        self._log(dict(step=self.step, **metrics))
        self.save(status, metrics)
        return dict(step=self.step, status=status, seconds=time.time() - t0, **metrics)


def _gather(z: Any) -> Any:
    """All ranks' rows of ``z`` (gradient flows to the local rows)."""
    import torch
    import torch.distributed as dist
    parts = [torch.zeros_like(z) for _ in range(dist.get_world_size())]
    dist.all_gather(parts, z.detach())
    parts[dist.get_rank()] = z
    return torch.cat(parts)


def _average_gradients(opt: Any) -> None:
    import torch.distributed as dist
    world = dist.get_world_size()
    for group in opt.param_groups:
        for p in group["params"]:
            if p.grad is not None:
                dist.all_reduce(p.grad)
                p.grad /= world


def train_evaluator(doc: Mapping[str, Any], out_dir: str, data_dir: str, resume: bool = False,
                    max_minutes: Optional[float] = None, progress: bool = True
                    ) -> Dict[str, Any]:
    """Train (or resume) an evaluator on a corpus directory's train split."""
    from .trainer import describe_corpus, load_sequences
    train = load_sequences({}, data_dir, "train")
    val = load_sequences({}, data_dir, "val")
    log_to_run(LOGGER, out_dir)
    trainer = EvaluatorTrainer(doc, out_dir, train, val, resume, describe_corpus(data_dir))
    return trainer.run(max_minutes, progress)
