"""The paper's metrics on evaluator embeddings and on motion, plus confidence intervals.

Definitions follow the text-to-motion lineage (Guo et al. 2022; T2M-GPT, MotionGPT,
HOIGPT) so that the figures read the same way:

* **FID**: Fréchet distance between Gaussians fitted to two embedding sets;
* **Diversity**: mean distance between ``pairs`` randomly drawn pairs of embeddings;
* **R-Precision** (top 1/2/3): texts and their motions in batches of 32; for each text
  the 32 motions are ranked by distance; the share whose own motion is in the top k;
* **MMDist**: mean distance between each text and its own motion;
* **MModality**: for each text, the mean distance between pairs of motions generated
  from it (``(texts, samples, D)`` embeddings);
* **ADE / FDE**: mean / final-frame distance of the hands' 21 keypoints (both hands,
  cm) over the frames a completion predicted.

No torch here: everything is numpy.
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import InvalidInput

R_PRECISION_BATCH = 32
DIVERSITY_PAIRS = 300
CI_Z = 1.96  # 95% normal interval of a mean over repetitions, as the paper reports


def _check_set(x: np.ndarray, field: str, min_rows: int = 2) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2 or len(arr) < min_rows or not np.all(np.isfinite(arr)):
        raise InvalidInput(f"must be finite (N, D) with N >= {min_rows}, got shape "
                           f"{arr.shape}", field)
    return arr


def frechet_distance(a: np.ndarray, b: np.ndarray) -> float:
    """FID between embedding sets ``a`` (N, D) and ``b`` (M, D).

    ``tr sqrt(S1 S2)`` is computed as ``tr sqrt(S1^1/2 S2 S1^1/2)`` (the same value for
    covariance matrices) from symmetric eigendecompositions: real by construction, no
    regularisation of a singular product (N < D), and ~3x faster than ``scipy.linalg.sqrtm``.
    """
    a, b = _check_set(a, "a"), _check_set(b, "b")
    if a.shape[1] != b.shape[1]:
        raise InvalidInput(f"dimensions differ: {a.shape[1]} vs {b.shape[1]}", "b")
    mu1, mu2 = a.mean(0), b.mean(0)
    s1, s2 = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    w, v = np.linalg.eigh(s1)
    root = (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T
    inner = root @ s2 @ root
    trace_covmean = float(np.sqrt(np.clip(np.linalg.eigvalsh(0.5 * (inner + inner.T)), 0.0,
                                          None)).sum())
    value = float(np.sum((mu1 - mu2) ** 2) + np.trace(s1) + np.trace(s2) - 2 * trace_covmean)
    return max(value, 0.0)


def diversity(emb: np.ndarray, pairs: int = DIVERSITY_PAIRS,
              rng: Optional[np.random.Generator] = None) -> float:
    """Mean distance over ``pairs`` random pairs of distinct rows."""
    emb = _check_set(emb, "embeddings")
    rng = rng or np.random.default_rng(0)
    i = rng.integers(0, len(emb), pairs)
    j = (i + rng.integers(1, len(emb), pairs)) % len(emb)
    return float(np.mean(np.linalg.norm(emb[i] - emb[j], axis=-1)))


def r_precision(text_emb: np.ndarray, motion_emb: np.ndarray,
                batch: int = R_PRECISION_BATCH, top_k: int = 3,
                rng: Optional[np.random.Generator] = None) -> Tuple[np.ndarray, float]:
    """(top-1..top-k R-Precision (k,), MMDist) over shuffled batches of ``batch`` pairs.

    Row i of ``text_emb`` describes row i of ``motion_emb``. The last incomplete batch
    is dropped (as the lineage's loaders do); fewer than ``batch`` pairs is an error.
    """
    t, m = _check_set(text_emb, "text_emb"), _check_set(motion_emb, "motion_emb")
    if t.shape != m.shape:
        raise InvalidInput(f"text {t.shape} and motion {m.shape} embeddings differ", "motion")
    if len(t) < batch:
        raise InvalidInput(f"need at least {batch} pairs, got {len(t)}", "pairs")
    order = (rng or np.random.default_rng(0)).permutation(len(t))
    hits, mm = np.zeros(top_k), []
    batches = len(t) // batch
    for b in range(batches):
        idx = order[b * batch:(b + 1) * batch]
        dist = np.linalg.norm(t[idx][:, None] - m[idx][None], axis=-1)
        mm.append(np.diag(dist))
        rank = (dist < np.diag(dist)[:, None]).sum(1)  # motions closer than the own one
        hits += np.array([(rank < k + 1).sum() for k in range(top_k)])
    return hits / (batches * batch), float(np.mean(np.concatenate(mm)))


def multimodality(emb: np.ndarray, pairs: int = 10,
                  rng: Optional[np.random.Generator] = None) -> float:
    """Mean distance between pairs of samples of one text; ``emb`` is (texts, samples, D)."""
    arr = np.asarray(emb, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[1] < 2 or not np.all(np.isfinite(arr)):
        raise InvalidInput(f"must be finite (texts, samples >= 2, D), got {arr.shape}",
                           "embeddings")
    rng = rng or np.random.default_rng(0)
    n, s = arr.shape[:2]
    i = rng.integers(0, s, (n, pairs))
    j = (i + rng.integers(1, s, (n, pairs))) % s
    rows = np.arange(n)[:, None]
    return float(np.mean(np.linalg.norm(arr[rows, i] - arr[rows, j], axis=-1)))


def ade_fde(pred: np.ndarray, gt: np.ndarray) -> Tuple[float, float]:
    """Mean and final-frame point distance of (T, P, 3) arrays, in their units."""
    p, g = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    if p.shape != g.shape or p.ndim != 3 or len(p) == 0:
        raise InvalidInput(f"need equal (T, P, 3) arrays, got {p.shape} and {g.shape}", "pred")
    err = np.linalg.norm(p - g, axis=-1)
    return float(err.mean()), float(err[-1].mean())


def mean_ci(values: Sequence[float]) -> Tuple[float, float]:
    """Mean and half-width of its 95% interval (``CI_Z`` x std / sqrt(n)); 0 for n = 1."""
    arr = np.asarray(list(values), dtype=np.float64)
    if arr.size == 0:
        raise InvalidInput("no values", "values")
    if arr.size == 1:
        return float(arr[0]), 0.0
    return float(arr.mean()), float(CI_Z * arr.std(ddof=1) / np.sqrt(arr.size))


def summarize(runs: Sequence[Dict[str, float]]) -> Dict[str, Tuple[float, float]]:
    """Per-metric (mean, CI half-width) over repetitions (keys of the first run)."""
    if not runs:
        raise InvalidInput("no repetitions", "runs")
    return {k: mean_ci([r[k] for r in runs if k in r]) for k in runs[0]}
