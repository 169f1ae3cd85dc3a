"""The paper's tables on an :class:`~.eval_suite.EvalContext` (methods as rows).

* ``t2hoi`` (Table 1, text to HOI): Real, NN retrieval, the language model;
* ``hoi2t`` (Table 4, HOI to text): Real, NN (caption of the nearest training motion),
  the language model; plus ``Content %``;
* ``predict`` / ``interpolate`` (Table 2): constant velocity / linear interpolation and
  the language model; ADE / FDE in cm on both hands' 21 keypoints over the frames the
  method produced;
* ``hands-from-object`` (Table 5): Real, NN (hands of the training sequence with the
  nearest object trajectory), the language model.

The language model is used only through :class:`hoigpt_ros.runtime.facade.Runtime`:
``generate(text, object_id=, object_spec=, duration=, num_samples=, seed=,
temperature=)``, ``caption(seq)`` and ``complete(seq, mode, seed=)``; it receives
the inputs of :func:`.eval_baselines.task_input` (the hidden part removed).
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import MODEL_ERROR, HOIError
from ..core.sequence import HOISequence
from .eval_baselines import (caption_content, completion_window, constant_velocity,
                             hands_from_neighbour, linear_interpolation, task_input,
                             without_text)
from .eval_suite import (EvalContext, caption_of, check_same_length, draw_seed, keyed,
                         seq_key)
from .metrics import ade_fde, diversity, frechet_distance, multimodality, r_precision, summarize

Columns = Tuple[Tuple[str, str], ...]
FID = ("fid", "FID ↓")
DIV = ("diversity", "Diversity →")
TOPS = (("top1", "Top-1 ↑"), ("top2", "Top-2 ↑"), ("top3", "Top-3 ↑"))
MMDIST = ("mmdist", "MMDist ↓")
IV = ("iv_cm3", "IV cm3 ↓")
T2HOI_COLUMNS: Columns = (FID, DIV, *TOPS, MMDIST, ("mmodality", "MModality ↑"), IV,
                          ("pen_mm", "Pen. mm ↓"))
HOI2T_COLUMNS: Columns = (*TOPS, MMDIST, ("content_%", "Content % ↑"))
PREDICT_COLUMNS: Columns = (FID, ("ade_cm", "ADE cm ↓"), ("fde_cm", "FDE cm ↓"))
INTERPOLATE_COLUMNS: Columns = (FID, ("ade_cm", "ADE cm ↓"))
HANDS_COLUMNS: Columns = (FID, DIV, *TOPS, IV)
Draws = List[List[HOISequence]]


def _row(method: str, runs: Sequence[Dict[str, float]], t0: float, note: str = ""
         ) -> Dict[str, Any]:
    summary = summarize(runs)
    row = dict(method=method, metrics={k: dict(mean=m, ci=c) for k, (m, c) in summary.items()},
               seconds=round(time.time() - t0, 2))
    if note:
        row["note"] = note
    return row


def _lm_note(ctx: EvalContext) -> str:
    rel = os.path.relpath(ctx.model_dir)
    name = rel if not rel.startswith("..") else os.path.basename(ctx.model_dir)
    return f"no language model in the model directory ({name}): its row is left out"


def _with_object(out: HOISequence, ref: HOISequence) -> HOISequence:
    """Give a generated sequence the item's object cloud when it came without one."""
    if out.object_points is None:
        out.object_points, out.object_normals = ref.object_points, ref.object_normals
    if not out.meta.get("object_spec") and ref.meta.get("object_spec"):
        out.meta["object_spec"] = ref.meta["object_spec"]
    return out


def _lm_draws(ctx: EvalContext, call: Callable[[int, HOISequence, int], HOISequence],
              desc: str) -> Draws:
    """Draw ``samples`` outputs per item from the language model (``call(item, seq, draw)``)."""
    items, s = ctx.items, ctx.settings.samples
    draws: Draws = [[] for _ in range(s)]
    for i, seq in ctx.bar(list(enumerate(items)), desc):
        for d in range(s):
            draws[d].append(_with_object(call(i, seq, d), seq))
    return draws


def _generation_runs(ctx: EvalContext, draws: Draws, keys: Optional[List[List[str]]],
                     text_emb: np.ndarray, gt_emb: np.ndarray, mmodality: bool,
                     desc: str) -> List[Dict[str, float]]:
    """Per-repetition FID, Diversity, R-Precision, MMDist (+ MModality), IV, Pen."""
    keys = keys or [None] * len(draws)
    embs = [ctx.embed(seqs, k, f"embed {desc}") for seqs, k in zip(draws, keys)]
    plaus = [ctx.plausibility(seqs, k, ctx.items, f"IV {desc}") for seqs, k in zip(draws, keys)]
    stack = np.stack(embs, axis=1) if mmodality and len(embs) > 1 else None
    fids = [frechet_distance(gt_emb, e) for e in embs]  # a draw's FID has no randomness
    runs = []
    for r in range(ctx.settings.repeats):
        d = r % len(draws)
        top, mm = r_precision(text_emb, embs[d], rng=ctx.rng(r, 0))
        run = dict(fid=fids[d],
                   diversity=diversity(embs[d], rng=ctx.rng(r, 1)),
                   top1=float(top[0]), top2=float(top[1]), top3=float(top[2]), mmdist=mm)
        if stack is not None:
            run["mmodality"] = multimodality(stack, rng=ctx.rng(r, 2))
        run.update(plaus[d])
        runs.append(run)
    return runs


def _gt_emb(ctx: EvalContext) -> np.ndarray:
    """Motion embeddings of the test items (cached)."""
    return ctx.embed(ctx.items, keyed("test", ctx.items), "embed test")


def _ground_truth(ctx: EvalContext) -> Tuple[np.ndarray, np.ndarray]:
    """(motion embeddings of the items, text embeddings of their prompts)."""
    items = ctx.items
    gt_emb = _gt_emb(ctx)
    texts = [caption_of(s, i) for i, s in enumerate(items)]
    return gt_emb, ctx.evaluator.embed_texts(texts)


def _real_row(ctx: EvalContext, gt_emb: np.ndarray, text_emb: np.ndarray) -> Dict[str, Any]:
    t0 = time.time()
    return _row("Real", _generation_runs(ctx, [ctx.items], [keyed("test", ctx.items)],
                                         text_emb, gt_emb, False, "real"), t0)


def _lm_row(ctx: EvalContext, rows: List[Dict[str, Any]], notes: List[str],
            runs_of: Callable[[Any], List[Dict[str, float]]]) -> None:
    """Append the language model's row (``runs_of(lm)``), or the note that there is none."""
    if ctx.lm is None:
        notes.append(_lm_note(ctx))
        return
    t0 = time.time()
    rows.append(_row("HOIGPT (LM)", runs_of(ctx.lm), t0))


def _generate_call(ctx: EvalContext, lm: Any, texts: Sequence[str]
                   ) -> Callable[[int, HOISequence, int], HOISequence]:
    """``call(item, seq, draw)``: one ``generate`` of ``samples`` per item, then its draws."""
    s, cache = ctx.settings.samples, {}

    def call(i: int, seq: HOISequence, d: int) -> HOISequence:
        if i not in cache:
            cache.clear()
            outs = list(lm.generate(texts[i], object_id=seq.object_id,
                                    object_spec=seq.meta.get("object_spec"),
                                    duration=seq.duration, num_samples=s,
                                    seed=draw_seed(ctx.settings.seed, i), temperature=1.0))
            if len(outs) != s:
                raise HOIError(f"must return {s} samples, got {len(outs)}", "generate",
                               MODEL_ERROR)
            cache[i] = outs
        return cache[i][d]

    return call


def _complete_call(ctx: EvalContext, lm: Any, mode: str
                   ) -> Callable[[int, HOISequence, int], HOISequence]:
    """``call(item, seq, draw)``: ``complete`` on the task input of ``mode``."""
    def call(i: int, seq: HOISequence, d: int) -> HOISequence:
        out = lm.complete(task_input(seq, mode), mode, seed=draw_seed(ctx.settings.seed, i, d))
        return check_same_length(out, seq, "complete")

    return call


# ------------------------------------------------------------------- Table 1
def t2hoi(ctx: EvalContext) -> Dict[str, Any]:
    """Text to HOI: Real, nearest-neighbour text retrieval, the language model."""
    items, s = ctx.items, ctx.settings.samples
    gt_emb, text_emb = _ground_truth(ctx)
    rows = [_real_row(ctx, gt_emb, text_emb)]
    t0 = time.time()
    pool = ctx.pool
    texts = [caption_of(q, i) for i, q in enumerate(items)]
    picks = pool.nearest_text(texts, s, ctx.rng(7))
    pool.sequences(picks.ravel())  # one pass over the shards
    draws = [pool.sequences(picks[:, d]) for d in range(s)]
    keys = [[f"train:{pool.ids[j]}" for j in picks[:, d]] for d in range(s)]
    rows.append(_row("NN retrieval", _generation_runs(ctx, draws, keys, text_emb, gt_emb, True,
                                                      "nn"), t0,
                     f"nearest of the {len(pool)} training sequences' canonical captions "
                     "(MiniLM sentence vector); ties drawn uniformly"))
    notes: List[str] = []
    _lm_row(ctx, rows, notes, lambda lm: _generation_runs(
        ctx, _lm_draws(ctx, _generate_call(ctx, lm, texts), "LM generate"), None, text_emb,
        gt_emb, True, "lm"))
    notes.append("Real: the test motions against their own captions (FID 0 by construction); "
                 "MModality needs several motions per text (Real: -)")
    notes.append("Pen.: the mean over frames of the deepest hand point inside the object")
    return dict(columns=T2HOI_COLUMNS, rows=rows, notes=notes, stochastic=True,
                used_model=ctx.lm is not None, used_text_encoder=True)


# ------------------------------------------------------------------- Table 4
def _caption_runs(ctx: EvalContext, captions: Sequence[str], gt_emb: np.ndarray
                  ) -> List[Dict[str, float]]:
    text_emb = ctx.evaluator.embed_texts(list(captions))
    checks = [caption_content(c, s) for c, s in zip(captions, ctx.items)]
    checks = [c for c in checks if c is not None]
    runs = []
    for r in range(ctx.settings.repeats):
        top, mm = r_precision(text_emb, gt_emb, rng=ctx.rng(r, 0))
        run = dict(top1=float(top[0]), top2=float(top[1]), top3=float(top[2]), mmdist=mm)
        if checks:
            run["content_%"] = 100.0 * float(np.mean(checks))
        runs.append(run)
    return runs


def hoi2t(ctx: EvalContext) -> Dict[str, Any]:
    """HOI to text: R-Precision / MMDist of the produced caption against the motion."""
    items = ctx.items
    gt_emb = _gt_emb(ctx)
    t0 = time.time()
    rows = [_row("Real", _caption_runs(ctx, [caption_of(s, i) for i, s in enumerate(items)],
                                       gt_emb), t0)]
    t0 = time.time()
    pool = ctx.pool
    nearest = [pool.nearest_motion(s) for s in ctx.bar(items, "NN motion")]
    captions = [pool.captions[j][i % len(pool.captions[j])] if pool.captions[j] else ""
                for i, j in enumerate(nearest)]
    rows.append(_row("NN", _caption_runs(ctx, captions, gt_emb), t0,
                     f"caption of the nearest of {len(pool)} training motions (features "
                     "resampled to 32 frames, normalised, L2; same object name)"))
    notes: List[str] = []
    _lm_row(ctx, rows, notes, lambda lm: _caption_runs(
        ctx, [str(lm.caption(without_text(s.copy()))) for s in ctx.bar(items, "LM caption")],
        gt_emb))
    notes.append("Content %: captions naming every segment's verb (any inflection), the "
                 "object and every hand wording (left hand / right hand / both hands)")
    return dict(columns=HOI2T_COLUMNS, rows=rows, notes=notes, stochastic=False,
                used_model=ctx.lm is not None, used_text_encoder=False)


# ------------------------------------------------------------------- Table 2
def _completion_runs(ctx: EvalContext, draws: Draws, gt_emb: np.ndarray, mode: str,
                     desc: str) -> List[Dict[str, float]]:
    from .evaluate import hand_keypoints
    fids = [frechet_distance(gt_emb, ctx.embed(seqs, None, f"embed {desc}")) for seqs in draws]
    errors = []
    for seqs in draws:
        per = []
        for pred, gt in zip(seqs, ctx.items):
            a, b = completion_window(gt.num_frames, mode)
            per.append(ade_fde(100.0 * hand_keypoints(pred)[a:b],
                               100.0 * hand_keypoints(gt)[a:b]))
        errors.append(np.mean(per, axis=0))
    runs = []
    for r in range(ctx.settings.repeats):
        d = r % len(draws)
        run = dict(fid=fids[d], ade_cm=float(errors[d][0]))
        if mode == "predict":
            run["fde_cm"] = float(errors[d][1])
        runs.append(run)
    return runs


def completion(ctx: EvalContext, mode: str) -> Dict[str, Any]:
    """Prediction (first 20% given) or interpolation (frames 25%..75% masked)."""
    items = ctx.items
    gt_emb = _gt_emb(ctx)
    baseline, name = ((constant_velocity, "Constant velocity") if mode == "predict"
                      else (linear_interpolation, "Linear interpolation"))
    t0 = time.time()
    draws = [[baseline(s) for s in ctx.bar(items, name)]]
    rows = [_row(name, _completion_runs(ctx, draws, gt_emb, mode, "baseline"), t0,
                 "deterministic: one draw")]
    notes: List[str] = []
    _lm_row(ctx, rows, notes, lambda lm: _completion_runs(
        ctx, _lm_draws(ctx, _complete_call(ctx, lm, mode), f"LM {mode}"), gt_emb, mode, "lm"))
    given = ("the first 20% of the frames given (round(0.2 T), at least 2); scored on the "
             "rest" if mode == "predict" else
             "frames round(0.25 T) .. round(0.75 T) - 1 masked and scored")
    errors = "ADE / FDE" if mode == "predict" else "ADE"
    notes.append(f"{given}; {errors} over both hands' 21 keypoints (hand FK), cm; FID of the "
                 "whole completed sequences against the test motions")
    columns = PREDICT_COLUMNS if mode == "predict" else INTERPOLATE_COLUMNS
    return dict(columns=columns, rows=rows, notes=notes, stochastic=ctx.lm is not None,
                used_model=ctx.lm is not None, used_text_encoder=False)


# ------------------------------------------------------------------- Table 5
def hands_from_object(ctx: EvalContext) -> Dict[str, Any]:
    """Hands generated for the test items' object trajectories."""
    items = ctx.items
    gt_emb, text_emb = _ground_truth(ctx)
    rows = [_real_row(ctx, gt_emb, text_emb)]
    t0 = time.time()
    pool = ctx.pool
    nearest = [pool.nearest_object_trajectory(q) for q in ctx.bar(items, "NN object")]
    neighbours = pool.sequences(nearest)
    draws = [[hands_from_neighbour(q, n) for q, n in zip(items, neighbours)]]
    keys = [[f"hands-nn:{seq_key(q)}" for q in items]]
    rows.append(_row("NN", _generation_runs(ctx, draws, keys, text_emb, gt_emb, False, "nn"),
                     t0, f"hands of the training sequence (of {len(pool)}) with the nearest "
                     "object trajectory, moved by the objects' first-frame offset"))
    notes: List[str] = []
    _lm_row(ctx, rows, notes, lambda lm: _generation_runs(
        ctx, _lm_draws(ctx, _complete_call(ctx, lm, "hands"), "LM hands"), None, text_emb,
        gt_emb, False, "lm"))
    notes.append("R-Precision: the test caption against the motion with the produced hands")
    return dict(columns=HANDS_COLUMNS, rows=rows, notes=notes, stochastic=ctx.lm is not None,
                used_model=ctx.lm is not None, used_text_encoder=False)


TABLES: Dict[str, Tuple[Callable[[EvalContext], Dict[str, Any]], str]] = {
    "t2hoi": (t2hoi, "Table 1: text to HOI"),
    "hoi2t": (hoi2t, "Table 4: HOI to text"),
    "predict": (lambda ctx: completion(ctx, "predict"), "Table 2: motion prediction"),
    "interpolate": (lambda ctx: completion(ctx, "interpolate"),
                    "Table 2: motion interpolation"),
    "hands-from-object": (hands_from_object, "Table 5: hands from object motion"),
}


def run_table(name: str, ctx: EvalContext) -> Dict[str, Any]:
    """Compute table ``name`` and record how (settings, hashes, timing)."""
    if name not in TABLES:
        from ..core.errors import InvalidInput
        raise InvalidInput(f"must be one of {tuple(TABLES)}, got {name!r}", "table")
    fn, title = TABLES[name]
    t0 = time.time()
    body = fn(ctx)
    result: Dict[str, Any] = dict(table=name, title=title, **ctx.describe())
    result.update(columns=[list(c) for c in body["columns"]], rows=body["rows"],
                  notes=ctx.sampling_notes(body["stochastic"],
                                           any(k == "iv_cm3" for k, _ in body["columns"]))
                  + body["notes"],
                  hashes=ctx.hashes(body["used_model"], body["used_text_encoder"]),
                  seconds=round(time.time() - t0, 1))
    return result
