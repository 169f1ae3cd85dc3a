"""Corpus assembly: settings, one sequence per index, the sharded corpus on disk."""

from __future__ import annotations

import multiprocessing
import os
import time
from dataclasses import dataclass
from typing import Any, Dict, Iterator, List, Optional, Tuple

import numpy as np

from ...core import hand, objects
from ...core.errors import InvalidInput
from ...core.progress import progress_bar
from ...core.sequence import HOISequence, hand_feature, object_feature
from ..corpus_io import write_corpus
from ..captions import HELDOUT_TEMPLATES, TRAIN_TEMPLATES, describe, hands_from_contact
from .motion import (DEFAULT_UNSEEN, FPS, GENERATOR_NAME, GENERATOR_VERSION,
                     MAX_FRAME_PENETRATION_M, MAX_SECONDS, MIN_SECONDS, PENETRATION_LIMIT_M,
                     TABLE_SLACK_M, VARIANTS_PER_TYPE, VERBS, _Plan, _frames, _hold, _object_cloud)
from .verbs import _new_plan, _try_action
from .queries import hand_object_queries, _moving_frames


# ============================================================ public API
@dataclass(frozen=True)
class CorpusConfig:
    """What the generator draws from: object types per split, split fractions."""

    seed: int = 0
    unseen_objects: Tuple[str, ...] = DEFAULT_UNSEEN
    unseen_fraction: float = 0.05
    val_fraction: float = 0.05
    test_fraction: float = 0.05
    max_attempts: int = 8

    def seen_objects(self) -> List[str]:
        """Object types that may appear in train/val/test."""
        return [o for o in objects.list_objects() if o not in self.unseen_objects]


def _draw_setting(rng: np.random.Generator, config: CorpusConfig) -> Tuple[str, str, int]:
    u = rng.random()
    if u < config.unseen_fraction and config.unseen_objects:
        split, pool = "unseen_object", list(config.unseen_objects)
    else:
        v = rng.random()
        split = ("val" if v < config.val_fraction else "test"
                 if v < config.val_fraction + config.test_fraction else "train")
        pool = config.seen_objects()
    return split, str(pool[rng.integers(len(pool))]), int(rng.integers(VARIANTS_PER_TYPE))


def _build(plan: _Plan, n_actions: int) -> None:
    for _ in range(n_actions):
        if not _try_action(plan):
            break
    if plan.t < _frames(MIN_SECONDS):
        _hold(plan, _frames(MIN_SECONDS) - plan.t)


def _features(plan: _Plan) -> Dict[str, np.ndarray]:
    out = {}
    for side, h in plan.hands.items():
        fingers = hand.grasp_rotmats(np.stack(h.curl), side=side)
        rotmats = hand.full_pose(np.stack(h.rot), fingers)
        out[side] = hand_feature(np.stack(h.pos), np.asarray(rotmats))
    out["object"] = object_feature(np.stack(plan.obj_pos), np.stack(plan.obj_rot),
                                   np.asarray(plan.obj_art))
    return out


def _lowest_keypoint(feats: Dict[str, np.ndarray]) -> float:
    """Lowest z (m) of any hand keypoint in :func:`_features` output (table at z = 0)."""
    return min(float(np.asarray(hand.hand_fk_from_feature(feats[side], side).keypoints)
                     [..., 2].min()) for side in ("left", "right"))


def _segments_with_hands(plan: _Plan, contact: np.ndarray) -> Optional[List[Dict[str, Any]]]:
    segments = []
    for seg in plan.segments:
        hands = hands_from_contact(contact[seg["start"]:seg["end"]])
        if hands is None:
            return None
        segments.append(dict(seg, hands=hands))
    return segments


def _attempt(index: int, attempt: int, config: CorpusConfig) -> Optional[HOISequence]:
    rng = np.random.default_rng([config.seed, index, attempt])
    split, otype, variant = _draw_setting(rng, config)
    plan = _new_plan(rng, otype, variant, config.seed)
    _build(plan, int(rng.choice([1, 2, 3, 4], p=[0.25, 0.35, 0.25, 0.15])))
    if not plan.segments or plan.t / FPS > MAX_SECONDS:
        return None
    contact, penetration = hand_object_queries(plan)
    moving = _moving_frames(plan)
    if np.any(moving & ~contact.any(axis=1)):
        return None
    over = float(np.mean(penetration > PENETRATION_LIMIT_M))
    if over > 0.02 or penetration.max() > MAX_FRAME_PENETRATION_M:
        return None
    feats = _features(plan)
    if _lowest_keypoint(feats) < -TABLE_SLACK_M:
        return None
    segments = _segments_with_hands(plan, contact)
    if segments is None:
        return None
    clauses = [(s["verb"], s["hands"]) for s in segments]
    points, normals = _object_cloud(otype, variant, config.seed)
    meta = dict(id=f"proc-{config.seed}-{index:06d}", split=split,
                object_spec=plan.obj.spec(), object_type=otype, variant=variant,
                segments=segments, heldout_captions=describe(clauses, plan.obj.name,
                                                             HELDOUT_TEMPLATES),
                max_penetration_m=float(penetration.max()), frac_frames_over_2mm=over,
                generator=dict(name=GENERATOR_NAME, version=GENERATOR_VERSION),
                attempt=attempt)
    captions = describe(clauses, plan.obj.name, TRAIN_TEMPLATES)
    return HOISequence(left=feats["left"], right=feats["right"], object=feats["object"],
                       fps=FPS, object_id=otype, captions=captions, contact=contact,
                       object_points=points, object_normals=normals, meta=meta)


def generate_sequence(index: int, config: Optional[CorpusConfig] = None) -> HOISequence:
    """Sequence ``index`` of the corpus for ``config.seed`` (deterministic)."""
    config = config or CorpusConfig()
    if int(index) < 0:
        raise InvalidInput(f"must be >= 0, got {index}", "index")
    for attempt in range(config.max_attempts):
        seq = _attempt(int(index), attempt, config)
        if seq is not None:
            return seq
    raise RuntimeError(f"sequence {index}: no valid draw in {config.max_attempts} attempts")


def _generate_one(args: Tuple[int, CorpusConfig]) -> HOISequence:
    return generate_sequence(*args)


def iter_sequences(num: int, config: CorpusConfig, workers: int = 1,
                   progress: bool = False) -> Iterator[HOISequence]:
    """Sequences ``0..num-1`` in order, from ``workers`` processes (same output for any)."""
    if int(num) < 1:
        raise InvalidInput(f"must be >= 1, got {num}", "num")
    if int(workers) < 1:
        raise InvalidInput(f"must be >= 1, got {workers}", "workers")
    jobs = ((i, config) for i in range(int(num)))
    bar = progress_bar(total=int(num), unit="seq", enabled=progress, desc="synth")
    try:
        if int(workers) == 1:
            for job in jobs:
                yield _generate_one(job)
                bar.update()
        else:
            ctx = multiprocessing.get_context("fork" if hasattr(os, "fork") else "spawn")
            with ctx.Pool(int(workers)) as pool:
                for seq in pool.imap(_generate_one, jobs, chunksize=4):
                    yield seq
                    bar.update()
    finally:
        bar.close()


def synthesize_corpus(out_dir: str, num: int, seed: int = 0, workers: int = 2,
                      shard_size: int = 500, progress: bool = True,
                      config: Optional[CorpusConfig] = None) -> Dict[str, Any]:
    """Generate ``num`` sequences into a corpus directory; returns the manifest."""
    config = config or CorpusConfig(seed=int(seed))
    extra: Dict[str, Any] = dict(
        generator=dict(name=GENERATOR_NAME, version=GENERATOR_VERSION), seed=config.seed,
        workers=int(workers), unseen_objects=list(config.unseen_objects), verbs=list(VERBS))
    started = time.perf_counter()

    def timed() -> Iterator[HOISequence]:
        yield from iter_sequences(num, config, workers, progress)
        extra["generation_seconds"] = round(time.perf_counter() - started, 3)

    return write_corpus(timed(), out_dir, shard_size=shard_size, manifest_extra=extra)
