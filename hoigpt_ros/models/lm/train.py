"""Training of the language model in stages (``hoigpt train lm``), resumable, DDP-ready.

A config has ``model``, ``train`` (shared optimisation settings) and ``stages``: a list
run in order, each with its ``steps``, the longest span ``max_steps`` (the short-to-long
curriculum) and task weights, e.g. motion-language pre-training (span corruption +
paired data) followed by instruction tuning (HOIGPT section 3.5). A stage may override
``batch_size`` and ``lr``; every stage warms up and decays (cosine to 10%) on its own.

The run directory is a language-model directory (:mod:`.checkpoint`) plus
``train_state.pt`` (optimizer state and the global step; ``weights_only`` loading),
``train.log`` and ``metrics.jsonl``. Every random draw of a step comes from a generator
seeded by ``(seed, step, rank)``: a resumed run continues as an uninterrupted one would.
Under ``torchrun`` each rank builds its slice of every batch and gradients are averaged
(DistributedDataParallel; gloo on CPU).
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ...core.config import require_positive_ints, section_from_mapping
from ...core.errors import InvalidInput
from .data import Example, ExampleMaker, TokenizedSequence, load_token_corpus, vocabulary_texts
from .model import DecodingConfig, LMConfig, pad_rows
from ..runlog import log_to_run
from .prompts import TASKS

LOGGER = logging.getLogger("hoigpt.lm")
STATE_FILE = "train_state.pt"
STAGE_TASKS = TASKS + ("span",)


@dataclass
class LMTrainConfig:
    """The ``train:`` section (shared by every stage)."""

    batch_size: int = 32
    lr: float = 5e-4
    weight_decay: float = 0.01
    warmup_steps: int = 50
    grad_clip: float = 1.0
    ckpt_every: int = 100
    log_every: int = 20
    val_every: int = 250
    val_examples: int = 64
    seed: int = 0
    threads: int = 0
    # captioning aids (models/lm/content.py): text ids of the decoder input dropped to
    # <unk> at this rate, and the weight of the verbs / object / hands classification
    # from the encoder's states of hoi2t examples (0: off)
    decoder_word_dropout: float = 0.0
    content_loss_weight: float = 0.0
    # share of text-to-HOI examples whose caption is left out (prompts.unconditional), so
    # that decoding can use classifier-free guidance (runtime guidance_scale); 0: off
    prompt_dropout: float = 0.0
    # text-to-HOI targets start with a hand-plan token (models/lm/vocab.py); a model
    # fine-tuned from one without them gets the three ids added (embeddings resized)
    hand_plan: bool = False

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]]) -> "LMTrainConfig":
        """Build from a mapping; unknown keys and bad values raise InvalidInput."""
        cfg = section_from_mapping(cls, data, "train")
        require_positive_ints(cfg, ("batch_size", "ckpt_every", "log_every", "val_examples"),
                              "train")
        if not cfg.lr > 0:
            raise InvalidInput(f"must be > 0, got {cfg.lr}", "train.lr")
        if not 0.0 <= float(cfg.decoder_word_dropout) < 1.0:
            raise InvalidInput(f"must be in [0, 1), got {cfg.decoder_word_dropout}",
                               "train.decoder_word_dropout")
        check_share(cfg.prompt_dropout, "train.prompt_dropout")
        if not float(cfg.content_loss_weight) >= 0.0:
            raise InvalidInput(f"must be >= 0, got {cfg.content_loss_weight}",
                               "train.content_loss_weight")
        if not isinstance(cfg.hand_plan, bool):
            raise InvalidInput(f"must be true or false, got {cfg.hand_plan!r}",
                               "train.hand_plan")
        return cfg


def check_share(value: Any, field: str) -> float:
    """Return a share in [0, 1) as a float; InvalidInput naming ``field`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not 0.0 <= value < 1.0:
        raise InvalidInput(f"must be in [0, 1), got {value!r}", field)
    return float(value)


@dataclass
class Stage:
    """One entry of ``stages``."""

    name: str
    steps: int
    max_steps: int = 32
    tasks: Dict[str, float] = field(default_factory=lambda: {"t2hoi": 1.0})
    batch_size: Optional[int] = None
    lr: Optional[float] = None
    prompt_dropout: Optional[float] = None  # None: train.prompt_dropout

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], index: int) -> "Stage":
        """Build stage ``index``; unknown keys, tasks and bad values raise InvalidInput."""
        where = f"stages[{index}]"
        stage = section_from_mapping(cls, data, where)
        if not isinstance(stage.steps, int) or stage.steps < 1:
            raise InvalidInput(f"must be a positive integer, got {stage.steps!r}",
                               f"{where}.steps")
        if stage.prompt_dropout is not None:
            check_share(stage.prompt_dropout, f"{where}.prompt_dropout")
        if not isinstance(stage.max_steps, int) or not 1 <= stage.max_steps <= 400:
            raise InvalidInput(f"must be an integer in 1..400, got {stage.max_steps!r}",
                               f"{where}.max_steps")
        bad = sorted(set(stage.tasks) - set(STAGE_TASKS))
        if bad or not stage.tasks or any(not float(w) > 0 for w in stage.tasks.values()):
            raise InvalidInput(f"tasks must map some of {STAGE_TASKS} to weights > 0, got "
                               f"{stage.tasks!r}", f"{where}.tasks")
        return stage


def parse_config(doc: Mapping[str, Any]) -> Tuple[LMConfig, LMTrainConfig, List[Stage]]:
    """Validate a language-model config."""
    unknown = sorted(set(doc) - {"model", "train", "stages", "name", "description", "data",
                                 "format", "version", "meta", "decoding"})
    if unknown:
        raise InvalidInput(f"unknown section(s) {unknown}", unknown[0])
    DecodingConfig.from_dict(doc.get("decoding"))  # copied into the model's config.yaml
    stages = doc.get("stages") or []
    if not isinstance(stages, list) or not stages:
        raise InvalidInput("need a non-empty list of stages", "stages")
    return (LMConfig.from_dict(doc.get("model")), LMTrainConfig.from_dict(doc.get("train")),
            [Stage.from_dict(s, i) for i, s in enumerate(stages)])


def stage_at(stages: Sequence[Stage], step: int) -> Tuple[int, int]:
    """(stage index, step within it) of global ``step`` (past the end: the last stage)."""
    start = 0
    for i, stage in enumerate(stages):
        if step < start + stage.steps:
            return i, step - start
        start += stage.steps
    return len(stages) - 1, stages[-1].steps


def stage_lr(base: float, warmup: int, step: int, steps: int) -> float:
    """Warm-up then cosine decay to 10% within a stage."""
    warm = min(1.0, (step + 1) / max(1, warmup))
    return base * warm * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, step / steps))))


class Batcher:
    """Examples -> padded torch tensors (prompt text read by the model's reader)."""

    def __init__(self, vocab: Any, cfg: LMConfig, reader: Any = None) -> None:
        self.vocab, self.cfg, self.reader = vocab, cfg, reader

    def text_inputs(self, prompts: Sequence[Tuple[str, ...]]) -> Tuple[Any, Any]:
        """(text, mask) torch tensors of prompts (tuples of parts)."""
        import torch
        from .decode import prompt_part
        rows = [prompt_part(self.cfg, self.vocab, self.reader, p) for p in prompts]
        if self.cfg.prompt_reader == "minilm":
            width = max([len(r) for r in rows] + [1])
            states = np.zeros((len(rows), width, rows[0].shape[1] if rows else 384),
                              np.float32)
            mask = np.zeros((len(rows), width), bool)
            for i, r in enumerate(rows):
                states[i, :len(r)], mask[i, :len(r)] = r, True
            return torch.from_numpy(states), torch.from_numpy(mask)
        ids, mask = pad_rows(rows, self.vocab.pad)
        return torch.from_numpy(ids), torch.from_numpy(mask)

    def batch(self, examples: Sequence[Example], word_dropout: float = 0.0,
              rng: Optional[np.random.Generator] = None) -> Dict[str, Any]:
        """Return model inputs and labels (-100 on padding).

        ``word_dropout`` > 0 adds decoder input ids with text ids dropped
        (:func:`.content.word_dropout`).
        """
        import torch
        text, text_mask = self.text_inputs([e.text for e in examples])
        hoi, hoi_mask = pad_rows([e.hoi for e in examples], self.vocab.pad)
        labels, label_mask = pad_rows([e.target for e in examples], -100)
        out = dict(text=text, text_mask=text_mask, hoi=torch.from_numpy(hoi),
                   hoi_mask=torch.from_numpy(hoi_mask), labels=torch.from_numpy(labels))
        if word_dropout > 0:
            from .content import word_dropout as drop_words
            out["decoder_input_ids"] = drop_words(out["labels"], self.vocab, word_dropout,
                                                  rng or np.random.default_rng())
        return out


def add_rows(t5: Any, size: int, seed: int = 0) -> None:
    """Grow ``t5``'s (tied) embedding to ``size`` rows, the new ones at the old rows' scale.

    ``resize_token_embeddings`` starts new rows at (almost exactly) the old rows' mean,
    whose norm is a few percent of a trained row's: their logits then stay near 0 for
    hundreds of steps (a hand-plan run: 950 steps left the plan tokens at chance). Rows
    drawn from the per-dimension mean and spread of the old ones start as any other.
    """
    import torch
    old = t5.get_input_embeddings().weight.detach().clone()
    t5.resize_token_embeddings(size, mean_resizing=False)
    new = t5.get_input_embeddings().weight
    count = size - len(old)
    if count > 0:
        gen = torch.Generator().manual_seed(int(seed))
        noise = torch.randn((count, old.shape[1]), generator=gen, dtype=old.dtype)
        with torch.no_grad():
            new[len(old):] = old.mean(0) + noise * old.std(0)


class LMTrainer:
    """One training run (see the module docstring)."""

    def __init__(self, doc: Mapping[str, Any], out_dir: str, tokens_dir: str,
                 resume: bool = False, init_from: Optional[str] = None) -> None:
        import torch
        from ..trainer import setup_distributed
        from .checkpoint import load_lm_dir, read_lm_config
        self.torch, self.out_dir = torch, out_dir
        self.rank, self.world = setup_distributed()
        state = os.path.join(out_dir, STATE_FILE)
        self.resuming = resume and os.path.isfile(state)
        self.init_from = None if self.resuming else init_from
        if self.resuming:  # the run's model and vocabulary; the schedule may be changed
            saved = read_lm_config(out_dir)
            doc = dict(doc, model=saved["model"])
            self.init_from = (saved.get("meta") or {}).get("init_from")
        elif self.init_from:  # fine-tuning: the source's model and vocabulary
            doc = dict(doc, model=read_lm_config(self.init_from)["model"])
        self.doc = {k: v for k, v in dict(doc).items() if k not in ("format", "version")}
        self.cfg, self.tcfg, self.stages = parse_config(self.doc)
        if self.tcfg.threads:
            torch.set_num_threads(self.tcfg.threads)
        self.train, header = load_token_corpus(tokens_dir, "train")
        self.val = load_token_corpus(tokens_dir, "val")[0]
        self.tokens_header = header
        if not self.train:
            raise InvalidInput(f"no training sequences in {tokens_dir}", "tokens")
        torch.manual_seed(self.tcfg.seed)
        if self.resuming or self.init_from:
            self.model, self.vocab, _ = load_lm_dir(out_dir if self.resuming
                                                    else self.init_from, train=True)
            self._check_layout(header)
        else:
            self.vocab, self.model = self._new_model(header)
        if self.tcfg.hand_plan and not self.vocab.hand_plan:
            self.vocab.hand_plan = True  # fine-tuning a model that has no plan tokens
            add_rows(self.model.t5, self.vocab.size, self.tcfg.seed)
        self.maker = ExampleMaker(self.vocab, int(header.get("downsample", 4)),
                                  prompt_dropout=self.tcfg.prompt_dropout)
        reader = None
        if self.cfg.prompt_reader == "minilm":
            from ..pretrained_text import shared_encoder
            reader = shared_encoder()
        self.batcher = Batcher(self.vocab, self.cfg, reader)
        self.net = self.model
        if self.world > 1:
            self.net = torch.nn.parallel.DistributedDataParallel(self.model)
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=self.tcfg.lr,
                                     weight_decay=self.tcfg.weight_decay)
        self.content, self.content_opt = None, None
        if self.tcfg.content_loss_weight > 0:
            from .content import build_content_head
            self.content = build_content_head(self.model.t5.config.d_model)
            self.content_opt = torch.optim.AdamW(self.content.parameters(), lr=self.tcfg.lr,
                                                 weight_decay=self.tcfg.weight_decay)
        self.step = 0
        if self.resuming:
            saved = torch.load(state, weights_only=True)
            self.opt.load_state_dict(saved["opt"])
            self.step = int(saved["step"])
            if self.content is not None and "content" in saved:
                self.content.load_state_dict(saved["content"])
                self.content_opt.load_state_dict(saved["content_opt"])
        os.makedirs(out_dir, exist_ok=True)
        self._setup_logging()

    def _check_layout(self, header: Mapping[str, Any]) -> None:
        """Refuse a token corpus made with other codebook sizes than the model's."""
        lay = self.vocab.layout
        got = (int(header["hand_codes"]), int(header["object_codes"]))
        if got != (lay.hand_codes, lay.object_codes):
            raise InvalidInput(f"the token corpus has {got[0]} hand / {got[1]} object codes, "
                               f"the model {lay.hand_codes} / {lay.object_codes}", "tokens")

    def _new_model(self, header: Mapping[str, Any]):
        from ..tokens import TokenLayout
        from .model import build_model
        from .vocab import build_vocab
        layout = TokenLayout(int(header["hand_codes"]), int(header["object_codes"]))
        vocab = build_vocab(vocabulary_texts(self.train), layout, self.cfg.text_vocab_size,
                            self.cfg.pretrained or None)
        vocab.hand_plan = self.tcfg.hand_plan
        return vocab, build_model(self.cfg, vocab)

    def _setup_logging(self) -> None:
        if self.rank == 0:
            log_to_run(LOGGER, self.out_dir)

    @property
    def total_steps(self) -> int:
        """Steps of every stage together."""
        return sum(s.steps for s in self.stages)

    def examples(self, stage: Stage, count: int, rng: np.random.Generator,
                 seqs: Sequence[TokenizedSequence]) -> List[Example]:
        """``count`` examples of ``stage``'s task mix."""
        tasks = sorted(stage.tasks)
        weights = np.asarray([float(stage.tasks[t]) for t in tasks])
        picks = rng.choice(len(tasks), size=count, p=weights / weights.sum())
        rows = rng.integers(0, len(seqs), size=count)
        self.maker.prompt_dropout = float(self.tcfg.prompt_dropout if stage.prompt_dropout
                                          is None else stage.prompt_dropout)
        return [self.maker.make(tasks[k], seqs[int(r)], stage.max_steps, rng)
                for k, r in zip(picks, rows)]

    def train_step(self) -> Dict[str, float]:
        """One optimisation step of the current stage."""
        index, local = stage_at(self.stages, self.step)
        stage = self.stages[index]
        batch_size = stage.batch_size or self.tcfg.batch_size
        rng = np.random.default_rng([self.tcfg.seed, self.step, self.rank])
        per_rank = max(1, batch_size // self.world)
        examples = self.examples(stage, per_rank, rng, self.train)
        batch = self.batcher.batch(examples, self.tcfg.decoder_word_dropout, rng)
        lr = stage_lr(stage.lr or self.tcfg.lr, self.tcfg.warmup_steps, local, stage.steps)
        opts = [o for o in (self.opt, self.content_opt) if o is not None]
        for group in (g for o in opts for g in o.param_groups):
            group["lr"] = lr
        self.net.train()
        res = self.net(**batch)
        loss, extra = res.loss, {}
        if self.content is not None:
            aux, extra = self.content.loss(res.encoder_last_hidden_state,
                                           encoder_mask(batch), examples)
            if aux is not None:
                extra["content_loss"] = float(aux.item())
                loss = loss + self.tcfg.content_loss_weight * aux
        for o in opts:
            o.zero_grad()
        loss.backward()
        self.torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.tcfg.grad_clip)
        for o in opts:
            o.step()
        self.step += 1
        tokens = int((batch["labels"] >= 0).sum())
        return dict(loss=float(loss.item()), lr=lr, stage=index, target_tokens=tokens,
                    **extra)

    def validate(self) -> Dict[str, float]:
        """Loss and next-token accuracy per task on fixed val examples (teacher forcing)."""
        torch = self.torch
        seqs = self.val or self.train
        stage = self.stages[stage_at(self.stages, self.step)[0]]
        out: Dict[str, float] = {}
        self.model.eval()
        for task in sorted(set(stage.tasks) | {"t2hoi", "hoi2t"}):
            rng = np.random.default_rng([self.tcfg.seed, 7, STAGE_TASKS.index(task)])
            one = Stage("val", 1, stage.max_steps, {task: 1.0})
            batch = self.batcher.batch(self.examples(one, self.tcfg.val_examples, rng, seqs))
            with torch.no_grad():
                res = self.model(**batch)
            labels = batch["labels"]
            valid = labels >= 0
            acc = (res.logits.argmax(-1) == labels)[valid].float().mean()
            out[f"val_{task}_loss"] = float(res.loss.item())
            out[f"val_{task}_acc"] = float(acc.item())
        return out

    def save(self, status: str, metrics: Optional[Dict[str, float]] = None) -> None:
        """Model directory + resume state (rank 0)."""
        if self.rank != 0:
            return
        from .checkpoint import save_lm_dir
        index, local = stage_at(self.stages, self.step)
        meta = dict(step=self.step, total_steps=self.total_steps, status=status,
                    init_from=self.init_from,
                    stage=self.stages[index].name, stage_step=local,
                    token_corpus=dict(corpus=self.tokens_header.get("corpus"),
                                      seed=self.tokens_header.get("seed"),
                                      tokenizer=self.tokens_header.get("tokenizer"),
                                      train_sequences=len(self.train)), **(metrics or {}))
        save_lm_dir(self.out_dir, self.model, self.vocab, self.cfg, dict(self.doc), meta)
        tmp = os.path.join(self.out_dir, STATE_FILE + ".tmp")
        state = dict(opt=self.opt.state_dict(), step=self.step)
        if self.content is not None:
            state.update(content=self.content.state_dict(),
                         content_opt=self.content_opt.state_dict())
        self.torch.save(state, tmp)
        os.replace(tmp, os.path.join(self.out_dir, STATE_FILE))

    def _log(self, record: Dict[str, Any]) -> None:
        if self.rank != 0:
            return
        LOGGER.info(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                             for k, v in record.items()))
        with open(os.path.join(self.out_dir, "metrics.jsonl"), "a", encoding="utf-8") as fh:
            fh.write(json.dumps(record) + "\n")

    def run(self, max_minutes: Optional[float] = None, progress: bool = True,
            stop_at: Optional[int] = None) -> Dict[str, Any]:
        """Train every stage to its end (or the time budget, or global step ``stop_at``)."""
        from ...core.progress import progress_bar
        deadline = time.time() + 60 * max_minutes if max_minutes else None
        total = min(self.total_steps, stop_at or self.total_steps)
        LOGGER.info("%s at step %d of %d", "resuming" if self.resuming else "starting",
                    self.step, total)
        bar = progress_bar(total=total, initial=self.step, desc="lm", unit="step",
                           enabled=progress and self.rank == 0)
        t0, status, metrics, tokens = time.time(), "complete", {}, 0
        while self.step < total:
            rec = self.train_step()
            tokens += rec["target_tokens"]
            bar.update(1)
            bar.set_postfix(loss=f"{rec['loss']:.3f}", stage=rec["stage"])
            if self.step % self.tcfg.log_every == 0:
                self._log(dict(step=self.step, **rec,
                               tokens_per_s=tokens / max(1e-6, time.time() - t0)))
            if self.tcfg.val_every and self.step % self.tcfg.val_every == 0:
                metrics = self.validate()
                self._log(dict(step=self.step, **metrics))
            if self.step % self.tcfg.ckpt_every == 0:
                self.save("running", metrics)
            if deadline and time.time() > deadline:
                status = "paused"
                break
        bar.close()
        status = "complete" if self.step >= self.total_steps else "paused"
        self.save(status, metrics)
        return dict(step=self.step, status=status, seconds=time.time() - t0, **metrics)


def load_lm_config(path: str) -> Dict[str, Any]:
    """Read a language-model YAML config (``base:`` merged underneath, like the tokenizer's)."""
    from ..trainer import load_config
    return copy.deepcopy(load_config(path))


def encoder_mask(batch: Mapping[str, Any]) -> Any:
    """(B, L) validity of the encoder's packed input (each row's text then HOI, left-packed).

    L is the widest row, as in ``HOILanguageModel.encoder_inputs``.
    """
    import torch
    lengths = batch["text_mask"].sum(1) + batch["hoi_mask"].sum(1)
    width = max(int(lengths.max().item()), 1)
    return torch.arange(width)[None, :] < lengths[:, None]


def train_lm(doc: Mapping[str, Any], out_dir: str, tokens_dir: str, resume: bool = False,
             max_minutes: Optional[float] = None, progress: bool = True,
             stop_at: Optional[int] = None, init_from: Optional[str] = None
             ) -> Dict[str, Any]:
    """Train (or resume) a language-model run on a token corpus.

    ``init_from``: a language-model directory whose weights and vocabulary start a new
    run (step 0, this config's schedule; its ``model`` section replaces the config's).
    """
    return LMTrainer(doc, out_dir, tokens_dir, resume, init_from).run(max_minutes, progress,
                                                                      stop_at)
