"""``hoigpt eval evaluator``: an evaluator's own retrieval accuracy on real pairs.

R-Precision (top 1/2/3, batches of 32, chance 1/32, 2/32, 3/32) and MMDist of a split's
captions against their motions, with the training caption templates and with the
held-out ones that no training step saw; one row per evaluator directory, so the text
encoders (frozen MiniLM vs trained from scratch) are compared on the same pairs.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from ..core.errors import InvalidInput
from .tokenizer import group


def _eval_evaluator(args: argparse.Namespace) -> int:
    from ..models.evaluator import default_evaluator_dir, load_evaluator
    from ..models.evaluator_train import PairSet, retrieval
    from ..models.trainer import load_sequences
    if not os.path.isdir(args.data or ""):
        raise InvalidInput(f"no such corpus directory: {args.data}", "data")
    pairs = PairSet(load_sequences({}, args.data, args.split))
    print(f"{len(pairs)} {args.split} pairs, R-Precision over batches of 32 (chance "
          f"{1 / 32:.3f} / {2 / 32:.3f} / {3 / 32:.3f}), {args.repeats} reshuffles")
    print(f"{'evaluator':<24}{'captions':<12}{'top1':>7}{'top2':>7}{'top3':>7}{'MMDist':>8}")
    for directory in args.evaluators or [default_evaluator_dir()]:
        ev = load_evaluator(directory)
        name = f"{os.path.basename(os.path.normpath(directory))} ({ev.cfg.text_encoder})"
        for heldout in (False, True):
            r = retrieval(ev, pairs, heldout=heldout, repeats=args.repeats)
            print(f"{name:<24}{'held-out' if heldout else 'training':<12}{r['top1']:>7.3f}"
                  f"{r['top2']:>7.3f}{r['top3']:>7.3f}{r['mmdist']:>8.3f}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``hoigpt eval evaluator``."""
    p = group(subparsers, "eval", "evaluate models").add_parser(
        "evaluator", help="an evaluator's retrieval accuracy on real text-motion pairs")
    p.add_argument("--evaluators", nargs="*", help="evaluator directories (default: the "
                   "embedded models/default/evaluator)")
    p.add_argument("--data", required=True, help="corpus directory")
    p.add_argument("--split", default="test")
    p.add_argument("--repeats", type=int, default=20, help="reshuffles of the batches")
    p.set_defaults(func=_eval_evaluator)
