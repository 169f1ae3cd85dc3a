"""``hoigpt bench lm``: text -> HOI end to end, onnxruntime beside torch ``generate``.

For each prompt and seed the same request runs through both backends: the language
model (encoder + decoding with the grammar), the tokenizer's decoder and the decode-time
contact refinement. Prints the median seconds of each stage per backend, their ratio
measured in the same run, and the process' peak resident memory.
"""

from __future__ import annotations

import argparse
import resource
import time
from typing import Dict, List

import numpy as np

DEFAULT_PROMPTS = (
    "Pick the mug up with your right hand, then put it back down.",
    "Grab the bottle using both hands and shake it.",
    "With the left hand, slide the box across the table.",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the flags of ``hoigpt bench lm``."""
    p.add_argument("--model", help="model directory (default: the embedded models/default)")
    p.add_argument("--object", default="mug", help="library object id")
    p.add_argument("--duration", type=float, default=10.0, help="seconds per sequence")
    p.add_argument("--repeats", type=int, default=3, help="seeds per prompt")
    p.add_argument("--prompt", action="append", help="prompt (repeatable; default: three)")


def _time_backend(rt, prompts: List[str], obj, duration: float, repeats: int
                  ) -> Dict[str, List[float]]:
    from .runtime import Sampling
    lang = rt.language()
    out: Dict[str, List[float]] = {"lm": [], "decode": [], "total": []}
    for prompt in prompts:
        for seed in range(repeats):
            t0 = time.perf_counter()
            codes = lang.text_to_codes(prompt, lang.steps_for(duration), 1,
                                       Sampling(1.0, 0, 1.0, seed))[0]
            t1 = time.perf_counter()
            lang.decode(codes, obj, int(round(duration * 30)))
            t2 = time.perf_counter()
            out["lm"].append(t1 - t0)
            out["decode"].append(t2 - t1)
            out["total"].append(t2 - t0)
    return out


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print the table."""
    from ...runtime.facade import Runtime
    prompts = list(args.prompt or DEFAULT_PROMPTS)
    results = {}
    for backend in ("onnx", "torch"):
        rt = Runtime(args.model or None, language_backend=backend)
        obj = rt.object_for(args.object)
        _time_backend(rt, prompts[:1], obj, args.duration, 1)  # warm-up (load, caches)
        results[backend] = _time_backend(rt, prompts, obj, args.duration, args.repeats)
    n = len(prompts) * args.repeats
    print(f"text -> HOI, {args.duration:g} s sequences, {n} requests per backend "
          f"(median seconds; torch = transformers generate)")
    print(f"{'stage':<10}{'onnxruntime':>14}{'torch':>10}{'torch/onnx':>12}")
    for stage in ("lm", "decode", "total"):
        a, b = (float(np.median(results[k][stage])) for k in ("onnx", "torch"))
        print(f"{stage:<10}{a:>14.3f}{b:>10.3f}{b / max(a, 1e-9):>11.2f}x")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak resident memory of this process: {peak_mb:.0f} MB (both backends loaded)")
    return 0
