"""What a caption must name, read from the HOI tokens: the clause reader.

The language model at the embedded scale does not read its HOI input when it captions:
its greedy caption is one frequent sentence for every sequence, and teacher-forced
caption NLL is the same given the sequence's own caption or another's (model card).
The content of a caption, its chain of (verb, hands) clauses, is therefore read by a
small temporal network over the same HOI codes, stored beside the model as
``clause_reader.npz``:

* per token step, a verb (one of the corpus' :data:`VERBS`, or none) and the acting
  hands (left, right, both) from the codes of the step and its neighbours: embeddings of
  the hand codes (one table for both hands) and of the object code, with the step's
  motion at full frame rate (:mod:`.step_motion`, standardised; a reader fitted without
  it reads the codes alone), then a stack of dilated 1-D convolutions with residual
  connections (:class:`ClauseReader`);
* the steps' most probable labelling with a cost for every change of (verb, hands)
  (Viterbi) gives the runs, each run a clause (:func:`clauses_from_steps`).

The caption is the clause chain in the sentence form of the language model's own greedy
caption (:func:`template_of`: which training template it follows) with the sequence's
object noun (:meth:`~.runtime.LanguageRuntime.caption`). Inference is numpy only; torch
is needed to fit the reader (:func:`train_clause_reader`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ...core.errors import MODEL_ERROR, HOIError, InvalidInput
from ...core.progress import progress_bar
from ...data.captions import HANDS, TRAIN_TEMPLATES, Clause, Template
from ...data.procedural.motion import VERBS

READER_FILE = "clause_reader.npz"
NO_VERB = len(VERBS)  # the per-step class of a step outside every action
SWITCH_COST = 4.0
SWITCH_COSTS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)  # tried on the val split
KERNEL = 5
MOTION_CLIP = 8.0  # standardised motion beyond this many deviations reads as this many


def _conv(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, dilation: int) -> np.ndarray:
    """Convolve (W, Cin) by (Cout, Cin, K) in 1-D, output as long as the input.

    Zeros stand beyond both ends (torch's ``padding`` of a ``Conv1d``).
    """
    k = weight.shape[2]
    pad = dilation * (k - 1) // 2
    xp = np.pad(x, ((pad, pad), (0, 0)))
    n = x.shape[0]
    out = np.zeros((n, weight.shape[0]), np.float32) + bias
    for j in range(k):
        out += xp[j * dilation:j * dilation + n] @ weight[:, :, j].T
    return out


@dataclass
class ClauseReader:
    """Per-step verb and hands tagger over (W, 3) HOI codes (see the module docstring)."""

    hand_embed: np.ndarray              # (hand_codes, E), both hands
    object_embed: np.ndarray            # (object_codes, E)
    convs: List[Tuple[np.ndarray, np.ndarray]]  # (Cout, Cin, K), (Cout,) per layer
    dilations: List[int]
    verb_head: Tuple[np.ndarray, np.ndarray]    # (len(VERBS) + 1, C), bias
    hand_head: Tuple[np.ndarray, np.ndarray]    # (3, C), bias
    switch_cost: float = SWITCH_COST
    motion_mean: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    motion_std: np.ndarray = field(default_factory=lambda: np.ones(0, np.float32))

    @property
    def motion_width(self) -> int:
        """Step-motion values read per step (0: the codes alone)."""
        return int(self.motion_mean.shape[0])

    def _motion_input(self, motion: Optional[np.ndarray], steps: int) -> np.ndarray:
        if motion is None:
            raise InvalidInput("is needed by this clause reader (it reads the step motion "
                               "of the sequence, not only its codes)", "motion")
        motion = np.asarray(motion, np.float32)
        if motion.shape != (steps, self.motion_width):
            raise InvalidInput(f"must have shape ({steps}, {self.motion_width}), got "
                               f"{motion.shape}", "motion")
        if not np.all(np.isfinite(motion)):
            raise InvalidInput("has non-finite values", "motion")
        return standardised(motion, (self.motion_mean, self.motion_std))

    def step_probabilities(self, codes: np.ndarray, motion: Optional[np.ndarray] = None
                           ) -> Tuple[np.ndarray, np.ndarray]:
        """Return (W, len(VERBS) + 1) verb and (W, 3) hands probabilities of (W, 3) codes.

        ``motion``: the (W, :attr:`motion_width`) step motion of the same sequence
        (:func:`.step_motion.step_motion`), needed when :attr:`motion_width` > 0.
        """
        codes = np.asarray(codes)
        if codes.ndim != 2 or codes.shape[1] != 3 or len(codes) == 0:
            raise InvalidInput(f"must have shape (W, 3) with W > 0, got {codes.shape}",
                               "codes")
        if (codes.min() < 0 or codes[:, :2].max() >= len(self.hand_embed)
                or codes[:, 2].max() >= len(self.object_embed)):
            raise InvalidInput("has codes outside the reader's codebooks", "codes")
        parts = [self.hand_embed[codes[:, 0]], self.hand_embed[codes[:, 1]],
                 self.object_embed[codes[:, 2]]]
        if self.motion_width:
            parts.append(self._motion_input(motion, len(codes)))
        h = np.concatenate(parts, 1).astype(np.float32)
        for i, ((w, b), d) in enumerate(zip(self.convs, self.dilations)):
            y = np.maximum(_conv(h, w, b, d), 0.0)
            h = y if i == 0 else h + y
        return _softmax(h @ self.verb_head[0].T + self.verb_head[1]), \
            _softmax(h @ self.hand_head[0].T + self.hand_head[1])

    def shapes_fit(self) -> bool:
        """Tell whether the layers chain: embeddings -> convolutions (residual) -> heads."""
        if self.hand_embed.ndim != 2 or self.object_embed.ndim != 2 or not self.convs \
                or self.hand_embed.shape[1] != self.object_embed.shape[1]:
            return False
        if self.motion_mean.ndim != 1 or self.motion_std.shape != self.motion_mean.shape \
                or not np.all(self.motion_std > 0):
            return False
        width = 3 * self.hand_embed.shape[1] + self.motion_width
        for i, (w, b) in enumerate(self.convs):
            if w.ndim != 3 or w.shape[1] != width or b.shape != (w.shape[0],) \
                    or (i > 0 and w.shape[0] != width):
                return False
            width = w.shape[0]
        return (len(self.dilations) == len(self.convs) and min(self.dilations) >= 1
                and self.verb_head[0].shape == (len(VERBS) + 1, width)
                and self.verb_head[1].shape == (len(VERBS) + 1,)
                and self.hand_head[0].shape == (len(HANDS), width)
                and self.hand_head[1].shape == (len(HANDS),))

    def read(self, codes: np.ndarray, motion: Optional[np.ndarray] = None) -> List[Clause]:
        """Return the (verb, hands) clauses of (W, 3) codes, in order (may be empty).

        ``motion`` as in :meth:`step_probabilities`.
        """
        return clauses_from_steps(*self.step_probabilities(codes, motion), self.switch_cost)

    def save(self, directory: str) -> str:
        """Write ``clause_reader.npz`` into ``directory``; returns its path."""
        arrays = dict(hand_embed=self.hand_embed, object_embed=self.object_embed,
                      dilations=np.asarray(self.dilations, np.int64),
                      verb_w=self.verb_head[0], verb_b=self.verb_head[1],
                      hand_w=self.hand_head[0], hand_b=self.hand_head[1],
                      switch_cost=np.float64(self.switch_cost), verbs=np.asarray(VERBS),
                      motion_mean=self.motion_mean, motion_std=self.motion_std)
        for i, (w, b) in enumerate(self.convs):
            arrays[f"conv{i}_w"], arrays[f"conv{i}_b"] = w, b
        path = os.path.join(directory, READER_FILE)
        np.savez(path, **arrays)
        return path

    @classmethod
    def load(cls, directory: str, hand_codes: int, object_codes: int
             ) -> Optional["ClauseReader"]:
        """Return the reader stored in ``directory`` (None when it has none)."""
        path = os.path.join(directory, READER_FILE)
        if not os.path.isfile(path):
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                dilations = [int(d) for d in z["dilations"]]
                convs = [(z[f"conv{i}_w"].astype(np.float32), z[f"conv{i}_b"].astype(np.float32))
                         for i in range(len(dilations))]
                reader = cls(z["hand_embed"].astype(np.float32),
                             z["object_embed"].astype(np.float32), convs, dilations,
                             (z["verb_w"].astype(np.float32), z["verb_b"].astype(np.float32)),
                             (z["hand_w"].astype(np.float32), z["hand_b"].astype(np.float32)),
                             float(z["switch_cost"]))
                if "motion_mean" in z:  # readers fitted before the step motion have none
                    reader.motion_mean = z["motion_mean"].astype(np.float32)
                    reader.motion_std = z["motion_std"].astype(np.float32)
                verbs = tuple(str(v) for v in z["verbs"])
        except (OSError, KeyError, ValueError) as exc:
            raise HOIError(f"{path} is not a clause-reader file: {exc}", READER_FILE,
                           MODEL_ERROR) from exc
        if verbs != VERBS:
            raise HOIError(f"{path} reads the verbs {verbs}, not this package's {VERBS}",
                           READER_FILE, MODEL_ERROR)
        if not reader.shapes_fit():
            raise HOIError(f"{path} has layers whose shapes do not chain", READER_FILE,
                           MODEL_ERROR)
        if reader.hand_embed.shape[0] != int(hand_codes) \
                or reader.object_embed.shape[0] != int(object_codes):
            raise HOIError(f"{path} does not fit this model ({hand_codes} hand and "
                           f"{object_codes} object codes)", READER_FILE, MODEL_ERROR)
        return reader


def standardised(motion: np.ndarray, scale: Tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Return step motion as the reader reads it: standardised, clipped at MOTION_CLIP.

    ``scale``: the training steps' (mean, std).
    """
    return np.clip((motion - scale[0]) / scale[1], -MOTION_CLIP, MOTION_CLIP)


def _softmax(z: np.ndarray) -> np.ndarray:
    z = np.exp(z - z.max(-1, keepdims=True))
    return z / z.sum(-1, keepdims=True)


def clauses_from_steps(verb_p: np.ndarray, hand_p: np.ndarray,
                       switch_cost: float = SWITCH_COST) -> List[Clause]:
    """Collapse per-step probabilities into (verb, hands) clauses (module docstring).

    The labelling of the steps is the most probable one (Viterbi) over the states "no
    action" and (verb, hands), each step scored by ``log p(verb) + log p(hands)``, with
    ``switch_cost`` nats for every change of state: short flickers cost more than they
    explain. Runs of a state become clauses, in order; "no action" names nothing.
    """
    verb_p = np.log(np.clip(np.asarray(verb_p, np.float64), 1e-12, None))
    hand_p = np.log(np.clip(np.asarray(hand_p, np.float64), 1e-12, None))
    n = len(verb_p)
    if n == 0:
        return []
    # state k < 3 * NO_VERB: verb k // 3 with hands k % 3; the last state: no action
    score = np.concatenate([(verb_p[:, :NO_VERB, None] + hand_p[:, None, :]).reshape(n, -1),
                            verb_p[:, NO_VERB:]], 1)
    back = np.zeros(score.shape, np.int64)
    best = score[0].copy()
    for t in range(1, n):
        jump = int(best.argmax())
        stay = best >= best[jump] - switch_cost
        back[t] = np.where(stay, np.arange(score.shape[1]), jump)
        best = np.where(stay, best, best[jump] - switch_cost) + score[t]
    path = [int(best.argmax())]
    for t in range(n - 1, 0, -1):
        path.append(int(back[t, path[-1]]))
    clauses: List[Clause] = []
    for state in reversed(path):
        if state == 3 * NO_VERB:
            continue
        clause = (VERBS[state // 3], HANDS[state % 3])
        if not clauses or clauses[-1] != clause:
            clauses.append(clause)
    return clauses


def template_of(caption: str) -> Template:
    """Return the training caption template whose sentence form ``caption`` follows.

    Third person when none is recognisable.
    """
    from ...data.captions import verb_forms
    text = str(caption).strip().lower()
    by_name = {t.__name__: t for t in TRAIN_TEMPLATES}
    if text.startswith("a person uses "):
        return by_name["_uses_hand"]
    if text.startswith("the person ") or not text:
        return by_name["_third_person"]
    if text.startswith("the ") and " is " in text:
        return by_name["_passive"]
    first = text.split()[0]
    if any(first == verb_forms(v)[2].split()[0] for v in VERBS):
        return by_name["_participle"]
    if any(first == verb_forms(v)[0].split()[0] for v in VERBS):
        return by_name["_imperative"]
    return by_name["_third_person"]


# ------------------------------------------------------------------ training
def step_labels(num_steps: int, segments: Sequence[Dict[str, Any]]
                ) -> Tuple[np.ndarray, np.ndarray]:
    """(W,) verb class and (W,) hands class (-100 outside actions) of a token sequence."""
    verbs = np.full(num_steps, NO_VERB, np.int64)
    hands = np.full(num_steps, -100, np.int64)
    for seg in segments:
        a, b = max(0, int(seg["start"])), min(num_steps, int(seg["end"]))
        if seg["verb"] in VERBS and seg["hands"] in HANDS and b > a:
            verbs[a:b] = VERBS.index(seg["verb"])
            hands[a:b] = HANDS.index(seg["hands"])
    return verbs, hands


def seq_clauses(segments: Sequence[Dict[str, Any]]) -> List[Clause]:
    """Return the (verb, hands) clauses of a sequence's segments (as its captions name them)."""
    out: List[Clause] = []
    for seg in segments:
        clause = (str(seg["verb"]), str(seg["hands"]))
        if not out or out[-1] != clause:
            out.append(clause)
    return out


@dataclass
class ReaderTrainConfig:
    """Hyper-parameters of :func:`train_clause_reader` (defaults: the shipped reader)."""

    embed: int = 32
    width: int = 128
    dilations: Tuple[int, ...] = (1, 2, 4, 8, 1)
    epochs: int = 24
    batch: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-4
    dropout: float = 0.1
    crop: float = 0.5   # share of training windows cut from a sequence (else it whole)
    motion: bool = True  # read the step motion beside the codes (token corpora need it)
    seed: int = 0

    def check(self) -> "ReaderTrainConfig":
        """Return self, or raise InvalidInput naming the first bad field."""
        for name in ("embed", "width", "epochs", "batch"):
            if int(getattr(self, name)) < 1:
                raise InvalidInput(f"must be at least 1, got {getattr(self, name)}", name)
        if not self.dilations or min(self.dilations) < 1:
            raise InvalidInput(f"must be positive, got {self.dilations}", "dilations")
        for name, ok in (("lr", self.lr > 0), ("dropout", 0 <= self.dropout < 1),
                         ("crop", 0 <= self.crop <= 1)):
            if not ok:
                raise InvalidInput(f"is out of range: {getattr(self, name)}", name)
        return self


def _window(seq: Any, motion: Optional[np.ndarray], rng: np.random.Generator, crop: float
            ) -> Tuple[np.ndarray, Optional[np.ndarray], np.ndarray, np.ndarray]:
    """Codes, motion and step labels of a sequence or of a crop (half at action bounds)."""
    verbs, hands = step_labels(len(seq.codes), seq.segments)
    a, b = 0, len(seq.codes)
    if rng.random() < crop and b > 8:
        bounds = sorted({0, b} | {min(b, max(0, int(s["start"]))) for s in seq.segments}
                        | {min(b, int(s["end"])) for s in seq.segments})
        if rng.random() < 0.5 and len(bounds) > 2:
            i, j = sorted(rng.choice(len(bounds), 2, replace=False))
            a, b = bounds[i], bounds[j]
        else:
            a = int(rng.integers(0, b - 8))
            b = int(rng.integers(a + 8, b + 1))
    return (seq.codes[a:b], None if motion is None else motion[a:b], verbs[a:b],
            hands[a:b])


def _torch_reader(hand_codes: int, object_codes: int, cfg: ReaderTrainConfig,
                  motion_width: int):
    import torch
    from torch import nn

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.hand = nn.Embedding(hand_codes, cfg.embed)
            self.obj = nn.Embedding(object_codes, cfg.embed)
            chans = [3 * cfg.embed + motion_width] + [cfg.width] * len(cfg.dilations)
            self.convs = nn.ModuleList(
                nn.Conv1d(chans[i], chans[i + 1], KERNEL, dilation=d,
                          padding=d * (KERNEL - 1) // 2) for i, d in enumerate(cfg.dilations))
            self.drop = nn.Dropout(cfg.dropout)
            self.verb = nn.Linear(cfg.width, len(VERBS) + 1)
            self.hands = nn.Linear(cfg.width, len(HANDS))

        def forward(self, codes, motion, mask):
            m = mask[:, None, :].float()
            parts = [self.hand(codes[..., 0]), self.hand(codes[..., 1]), self.obj(codes[..., 2])]
            if motion is not None:
                parts.append(motion)
            h = torch.cat(parts, -1).transpose(1, 2) * m
            for i, conv in enumerate(self.convs):
                y = torch.relu(conv(self.drop(h))) * m
                h = y if i == 0 else h + y
            h = h.transpose(1, 2)
            return self.verb(h), self.hands(h)

    return Net()


def _to_numpy(net: Any, cfg: ReaderTrainConfig, switch_cost: float,
              motion_scale: Tuple[np.ndarray, np.ndarray]) -> ClauseReader:
    def arr(t):
        return t.detach().cpu().numpy().astype(np.float32).copy()
    return ClauseReader(arr(net.hand.weight), arr(net.obj.weight),
                        [(arr(c.weight), arr(c.bias)) for c in net.convs],
                        list(cfg.dilations), (arr(net.verb.weight), arr(net.verb.bias)),
                        (arr(net.hands.weight), arr(net.hands.bias)), switch_cost,
                        *motion_scale)


def chain_accuracy(reader: ClauseReader, seqs: Sequence[Any],
                   motions: Optional[Sequence[np.ndarray]] = None) -> float:
    """Share of ``seqs`` whose whole clause chain the reader reads exactly.

    ``motions``: each sequence's step motion, for a reader that reads it.
    """
    if not seqs:
        return float("nan")
    motions = motions if motions is not None else [None] * len(seqs)
    return float(np.mean([reader.read(s.codes, m) == seq_clauses(s.segments)
                          for s, m in zip(seqs, motions)]))


def _motion_scale(motions: Sequence[np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
    """Per-value mean and deviation (floored) of the training steps' motion."""
    total = sum(float(len(m)) for m in motions)
    mean = sum(m.sum(0, dtype=np.float64) for m in motions) / total
    var = sum(((m - mean) ** 2).sum(0, dtype=np.float64) for m in motions) / total
    return mean.astype(np.float32), np.maximum(np.sqrt(var), 1e-4).astype(np.float32)


def train_clause_reader(tokens_dirs: Union[str, Sequence[str]], lm_dir: str,
                        cfg: Optional[ReaderTrainConfig] = None, progress: bool = True
                        ) -> Dict[str, Any]:
    """Fit the reader on token corpora's training splits; write it into ``lm_dir``.

    ``tokens_dirs``: one token corpus or several (their training splits are joined; the
    first one's validation split measures). Each epoch measures the exact clause-chain
    accuracy on the validation split; the weights of the best epoch are kept, and
    ``switch_cost`` (:data:`SWITCH_COSTS`) is chosen there too. The token corpora must
    come from the tokenizer the model speaks and, with ``cfg.motion``, hold their step
    motion (:func:`.step_motion.write_corpus_motion`).
    """
    import torch
    from .data import load_token_corpus
    from .step_motion import load_corpus_motion
    from .vocab import HOIVocab
    cfg = (cfg or ReaderTrainConfig()).check()
    lay = HOIVocab.load(lm_dir).layout
    dirs = [tokens_dirs] if isinstance(tokens_dirs, str) else list(tokens_dirs)
    if not dirs:
        raise InvalidInput("needs at least one token corpus", "data")
    train: List[Tuple[Any, Optional[np.ndarray]]] = []
    val: List[Tuple[Any, Optional[np.ndarray]]] = []
    for directory in dirs:
        seqs, header = load_token_corpus(directory)  # every split, read once
        codebooks = (header.get("hand_codes"), header.get("object_codes"))
        if codebooks != (lay.hand_codes, lay.object_codes):
            raise InvalidInput(f"{directory} has {header.get('hand_codes')} / "
                               f"{header.get('object_codes')} hand / object codes, the "
                               f"model {lay.hand_codes} / {lay.object_codes}", "data")
        motions = load_corpus_motion(directory, seqs) if cfg.motion else [None] * len(seqs)
        train += [(s, m) for s, m in zip(seqs, motions) if s.segments and s.split == "train"]
        if directory == dirs[0]:
            val = [(s, m) for s, m in zip(seqs, motions) if s.segments and s.split == "val"]
    if not train:
        raise InvalidInput(f"{', '.join(dirs)}: no training sequences with segments", "data")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    scale = (_motion_scale([m for _, m in train]) if cfg.motion
             else (np.zeros(0, np.float32), np.ones(0, np.float32)))
    if cfg.motion:  # once, not per batch (the numpy reader standardises val itself)
        train = [(s, standardised(m, scale).astype(np.float32)) for s, m in train]
    net = _torch_reader(lay.hand_codes, lay.object_codes, cfg, len(scale[0]))
    val_seqs, val_motion = [s for s, _ in val], [m for _, m in val]
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    batches = -(-len(train) // cfg.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr, total_steps=cfg.epochs * batches,
                                                pct_start=0.1)
    best: Tuple[float, int, Optional[ClauseReader]] = (-1.0, -1, None)
    history = []
    for epoch in range(cfg.epochs):
        net.train()
        order = rng.permutation(len(train))
        bar = progress_bar(range(batches), desc=f"clause reader {epoch + 1}/{cfg.epochs}",
                           unit="batch", enabled=progress, leave=False)
        total = 0.0
        for i in bar:
            picked = order[i * cfg.batch:(i + 1) * cfg.batch]
            rows = [_window(*train[j], rng, cfg.crop) for j in picked]
            n = max(len(r[0]) for r in rows)
            codes = torch.zeros((len(rows), n, 3), dtype=torch.long)
            motion = torch.zeros((len(rows), n, len(scale[0])))
            verbs = torch.full((len(rows), n), -100, dtype=torch.long)
            hands = torch.full((len(rows), n), -100, dtype=torch.long)
            mask = torch.zeros((len(rows), n), dtype=torch.bool)
            for r, (c, mo, v, h) in enumerate(rows):
                codes[r, :len(c)] = torch.from_numpy(np.asarray(c, np.int64))
                if mo is not None:
                    motion[r, :len(c)] = torch.from_numpy(mo)
                verbs[r, :len(c)] = torch.from_numpy(v)
                hands[r, :len(c)] = torch.from_numpy(h)
                mask[r, :len(c)] = True
            vl, hl = net(codes, motion if cfg.motion else None, mask)
            loss = torch.nn.functional.cross_entropy(vl.reshape(-1, vl.shape[-1]),
                                                     verbs.reshape(-1), ignore_index=-100) \
                + torch.nn.functional.cross_entropy(hl.reshape(-1, hl.shape[-1]),
                                                    hands.reshape(-1), ignore_index=-100)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.item())
            bar.set_postfix(loss=f"{total / (i + 1):.3f}")
        net.eval()
        reader = _to_numpy(net, cfg, SWITCH_COST, scale)
        acc = chain_accuracy(reader, val_seqs, val_motion) if val else float("nan")
        history.append(dict(epoch=epoch + 1, loss=total / batches, val_chain=acc))
        print(f"clause reader epoch {epoch + 1}: loss {total / batches:.4f}, "
              f"val chain accuracy {acc:.3f}", flush=True)  # a line per epoch, bar or not
        if not val or acc > best[0]:
            best = (acc, epoch + 1, reader)
    reader = best[2]
    assert reader is not None
    val_chain = None
    if val:
        runs = {}
        for cost in SWITCH_COSTS:
            reader.switch_cost = cost
            runs[cost] = chain_accuracy(reader, val_seqs, val_motion)
        reader.switch_cost = max(runs, key=lambda c: (runs[c], -abs(c - SWITCH_COST)))
        val_chain = runs[reader.switch_cost]
    path = reader.save(lm_dir)
    return dict(path=path, epoch=best[1], switch_cost=reader.switch_cost,
                val_chain_accuracy=val_chain, train=len(train), val=len(val), history=history)
