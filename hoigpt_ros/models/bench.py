"""Speed figures of the tokenizer: inference (onnxruntime vs torch) and training steps."""

from __future__ import annotations

import os
import tempfile
import time
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np
import torch

from .checkpoint import save_model_dir
from .export import export_onnx
from .features import Normalizer
from .refine import refine_penetration
from .runtime import ONNX_FILES, TokenizerRuntime
from .synthetic import synthetic_sequence, synthetic_sequences
from .trainer import TokenizerTrainer, parse_config

TARGET_MS = 20.0


def untrained_model_dir(doc: Mapping[str, Any], directory: str) -> str:
    """Write a model directory (weights at initialisation + ONNX) for timing only."""
    from .tokenizer import HOITokenizer
    model_cfg = parse_config(doc)[0]
    torch.manual_seed(0)
    model = HOITokenizer(model_cfg).eval()
    normalizer = Normalizer.fit([s.features() for s in synthetic_sequences(4, 64)])
    save_model_dir(directory, model, normalizer, dict(doc), dict(status="untrained"))
    export_onnx(model, directory)
    return directory


def _time_roundtrip(rt: TokenizerRuntime, seq: Any, repeats: int) -> Tuple[float, float]:
    """Median and fastest milliseconds of encode + decode of ``seq``."""
    rt.decode(rt.encode(seq), seq.object_points, seq.object_normals, refine=False)  # warm-up
    times = []
    for _ in range(repeats):
        rt.forget_object()  # each round trip computes the object condition once
        t0 = time.perf_counter()
        tokens = rt.encode(seq)
        rt.decode(tokens, seq.object_points, seq.object_normals, seq.num_frames, refine=False)
        times.append(1000.0 * (time.perf_counter() - t0))
    return float(np.median(times)), float(np.min(times))


def _time_refine(rt: TokenizerRuntime, seq: Any, repeats: int) -> float:
    """Median milliseconds of the contact refinement of ``seq``'s reconstruction."""
    rec = rt.reconstruct(seq, refine=False)
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        refine_penetration(rec, rt.refine_config)
        times.append(1000.0 * (time.perf_counter() - t0))
    return float(np.median(times))


def bench_inference(model_dir: Optional[str], doc: Optional[Mapping[str, Any]] = None,
                    frames: int = 300, threads: int = 2, repeats: int = 20) -> Dict[str, Any]:
    """Encode + decode time of a ``frames``-frame sequence: onnxruntime vs torch."""
    with tempfile.TemporaryDirectory() as tmp:
        if model_dir is None:
            model_dir = untrained_model_dir(doc or {}, os.path.join(tmp, "model"))
        elif not all(os.path.isfile(os.path.join(model_dir, f)) for f in ONNX_FILES):
            model_dir = _exported_copy(model_dir, os.path.join(tmp, "model"))
        seq = synthetic_sequence(1, frames, num_points=2048)
        torch.set_num_threads(threads)
        onnx_rt = TokenizerRuntime(model_dir, "onnx", threads)
        onnx_ms, onnx_min = _time_roundtrip(onnx_rt, seq, repeats)
        torch_ms, torch_min = _time_roundtrip(TokenizerRuntime(model_dir, "torch", threads),
                                              seq, repeats)
        refine_ms = _time_refine(onnx_rt, seq, max(1, repeats // 4))
    return dict(frames=frames, threads=threads, onnxruntime_ms=onnx_ms, torch_ms=torch_ms,
                onnxruntime_min_ms=onnx_min, torch_min_ms=torch_min,
                speedup=torch_ms / onnx_ms, target_ms=TARGET_MS, refine_ms=refine_ms,
                refine_enabled=onnx_rt.refine_config.enabled)


def _exported_copy(model_dir: str, directory: str) -> str:
    """Copy of a model directory with ONNX graphs (the original stays untouched)."""
    from .checkpoint import load_model_dir
    model, normalizer, doc = load_model_dir(model_dir)
    meta = doc.get("meta") or {}
    doc = {k: v for k, v in doc.items() if k not in ("format", "version", "meta")}
    save_model_dir(directory, model, normalizer, doc, meta)
    export_onnx(model, directory)
    return directory


def bench_train_step(doc: Mapping[str, Any], steps: int = 5, batch_size: int = 64,
                     threads: int = 2) -> Dict[str, Any]:
    """Seconds per training step of a config on synthetic windows (after one warm-up).

    Timed twice: reconstruction only (the steps before ``geo_start_step``) and with
    the geometric losses.
    """
    doc = dict(doc)
    doc["train"] = dict(doc.get("train") or {}, batch_size=batch_size, val_every=0,
                        ckpt_every=0, threads=threads)
    doc["loss"] = dict(doc.get("loss") or {}, geo_start_step=0)
    doc["data"] = dict(synthetic=dict(sequences=max(8, batch_size // 2), frames=128))
    out: Dict[str, Any] = dict(batch_size=batch_size)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = TokenizerTrainer(doc, tmp, progress=False)
        try:
            out["geometry"] = bool(trainer.objective.geometry)
            for label, geo in (("recon_only", False), ("with_geometry", True)):
                trainer.objective.geometry = geo and out["geometry"]
                trainer.train_step()
                t0 = time.perf_counter()
                for _ in range(steps):
                    trainer.train_step()
                out[f"{label}_s"] = (time.perf_counter() - t0) / steps
            out["trainable_params"] = sum(p.numel() for p in trainer.model.parameters()
                                          if p.requires_grad)
        finally:
            trainer.close()
    return out


def format_inference(result: Mapping[str, Any]) -> str:
    """Human-readable lines for :func:`bench_inference`."""
    return "\n".join([
        f"tokenizer encode+decode, {result['frames']} frames, {result['threads']} threads",
        "  (medians of the repeats; the fastest in brackets: this machine's timings vary)",
        f"  torch (baseline)   {result['torch_ms']:8.2f} ms   ({result['torch_min_ms']:.2f})",
        f"  onnxruntime        {result['onnxruntime_ms']:8.2f} ms   "
        f"({result['onnxruntime_min_ms']:.2f}) "
        f"(torch / onnxruntime = {result['speedup']:.2f}x; target < {result['target_ms']:.0f} ms:"
        f" {'met' if result['onnxruntime_ms'] < result['target_ms'] else 'NOT met'})",
        f"  contact refinement {result['refine_ms']:8.2f} ms   (numpy, after decoding; "
        f"{'on' if result['refine_enabled'] else 'off'} by default for this model, not in "
        "the encode+decode figure)"])
