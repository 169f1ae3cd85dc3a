"""``hoigpt retarget`` and ``hoigpt bench retarget``."""

from __future__ import annotations

import argparse
import os

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence
from . import EXIT_OK
from .verify import SIDE_AUTO, add_object_mesh_options, apply_object_mesh


def run_retarget(args: argparse.Namespace) -> int:
    """Retarget a sequence file and write one TRAJ.npz with every side's plan."""
    from ..robot.retarget import retarget_sequence
    from ..robot.trajectory_file import save_plan

    if not os.path.isfile(args.seq):
        raise InvalidInput(f"no such file: {args.seq}", "seq")
    if os.path.splitext(args.out)[1].lower() != ".npz":
        raise InvalidInput(f"must end in .npz, got {args.out!r}", "out")
    seq, _ = apply_object_mesh(args, HOISequence.load(args.seq).validate())
    side = seq.active_side() if args.side == SIDE_AUTO else args.side
    results = retarget_sequence(seq, args.hand, side, args.method, args.rate)
    path = save_plan(args.out, results, seq)
    for result in results.values():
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
    print(f"default method per hand (the default-method rule on this run, decided on the "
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
    p.add_argument("--side", default=SIDE_AUTO, choices=(SIDE_AUTO,) + tuple(SIDE_CHOICES),
                   help="hand(s) to retarget (default auto: the hands that touch the object)")
    p.add_argument("--method", default=None, choices=METHODS,
                   help="default: the hand YAML's default_method")
    p.add_argument("--rate-hz", "--rate", dest="rate", type=float, default=None,
                   help="output rate in Hz, like retarget_sequence's rate_hz (default: fps)")
    p.add_argument("--out", required=True,
                   help="TRAJ.npz: the sequence and every side's plan, read by hoigpt verify")
    add_object_mesh_options(p)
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
