"""``hoigpt retarget`` and ``hoigpt bench retarget``."""

from __future__ import annotations

import argparse
import os

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence

EXIT_OK = 0


def _output_path(out: str, side: str, both: bool) -> str:
    if not both:
        return out
    stem, ext = os.path.splitext(out)
    return f"{stem}_{side}{ext}"


def run_retarget(args: argparse.Namespace) -> int:
    """Retarget a sequence file and write the trajectory (one file per side)."""
    from ..robot.retarget import retarget_sequence

    if not os.path.isfile(args.seq):
        raise InvalidInput(f"no such file: {args.seq}", "seq")
    if os.path.splitext(args.out)[1].lower() not in (".npz", ".yaml", ".yml"):
        raise InvalidInput(f"must end in .npz or .yaml, got {args.out!r}", "out")
    seq = HOISequence.load(args.seq)
    results = retarget_sequence(seq, args.hand, args.side, args.method, args.rate)
    for side, result in results.items():
        path = result.save(_output_path(args.out, side, len(results) > 1))
        print(f"{result.summary()} -> {path}")
    return EXIT_OK


def run_bench(args: argparse.Namespace) -> int:
    """Print frames/s and fingertip error per hand x method beside dex-retargeting."""
    from ..robot.retarget import METHODS
    from ..robot.retarget_bench import (PATHS, format_defaults, format_table,
                                        run_bench as bench, synthetic_sequence)

    if args.frames < 2:
        raise InvalidInput(f"must be >= 2, got {args.frames}", "frames")
    if args.seq:
        if not os.path.isfile(args.seq):
            raise InvalidInput(f"no such file: {args.seq}", "seq")
        seq, source = HOISequence.load(args.seq), args.seq
    else:
        seq, source = synthetic_sequence(args.frames, args.seed), "synthetic finger motion"
    methods = args.methods.split(",") if args.methods else list(METHODS)
    for method in methods:
        if method not in METHODS:
            raise InvalidInput(f"unknown method {method!r}; one of {', '.join(METHODS)}",
                               "methods")
    paths = PATHS if args.path == "both" else (args.path,)
    hands = args.hands.split(",")
    rows = bench(seq, hands, methods, args.frames, args.side, paths, args.repeats)
    print(f"retargeting bench: {source}, side {args.side}, {rows[0]['frames']} frames; "
          "ratios vs dex-retargeting position (pos) and vector (vec), same run; out-lim: "
          "values outside the joint limits; v/vmax: largest step / velocity bound")
    print(format_table(rows))
    decide_on = PATHS if args.decide_on == "both" else (args.decide_on,)
    print(f"default method per hand (the issue's rule on this run, decided on the "
          f"{' and '.join(decide_on)} path):")
    print(format_defaults(rows, hands, args.side, decide_on))
    return EXIT_OK


def register(subparsers) -> None:
    """Add ``hoigpt retarget``."""
    from ..robot.retarget import METHODS, SIDE_CHOICES

    p = subparsers.add_parser("retarget", help="retarget an HOI sequence onto a robot hand")
    p.add_argument("seq", help="HOI sequence .npz")
    p.add_argument("--hand", default="allegro",
                   help="allegro | leap | shadow | inspire | PATH.yaml (default allegro)")
    p.add_argument("--side", default="right", choices=SIDE_CHOICES)
    p.add_argument("--method", default=None, choices=METHODS,
                   help="default: the hand YAML's default_method")
    p.add_argument("--rate", type=float, default=None, help="output rate in Hz (default: fps)")
    p.add_argument("--out", required=True,
                   help="traj.npz or traj.yaml (with --side both: _left/_right appended)")
    p.set_defaults(func=run_retarget)


def register_bench(bench_subparsers) -> None:
    """Add ``hoigpt bench retarget``."""
    p = bench_subparsers.add_parser("retarget", help="retargeting speed and fingertip error")
    p.add_argument("--seq", default=None, help="a real HOI sequence .npz (default: synthetic)")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--hands", default="allegro,leap,shadow,inspire")
    p.add_argument("--methods", default=None, help="comma list (default: all)")
    p.add_argument("--side", default="right", choices=("right", "left"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--path", default="both", choices=("both", "keypoint", "world"),
                   help="keypoint solve only, full retarget_sequence (world fit), or both")
    p.add_argument("--decide-on", default="keypoint", choices=("keypoint", "world", "both"),
                   help="path(s) on which the default-method rule is applied")
    p.add_argument("--repeats", type=int, default=1, help="fastest of N runs per figure")
    p.set_defaults(func=run_bench)
