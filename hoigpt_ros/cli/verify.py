"""``hoigpt verify``: replay a plan in MuJoCo and print the verification report.

Exit status: 0 the plan passed, 1 it failed a check, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any, Dict

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence
from . import EXIT_FAIL, EXIT_OK

SIDE_AUTO = "auto"  # the hands that touch the object (HOISequence.active_side)
SIDE_OPTIONS = (SIDE_AUTO, "left", "right", "both")


def register(subparsers: Any) -> None:
    """Add the ``verify`` subcommand."""
    p = subparsers.add_parser(
        "verify", help="replay a retargeted plan in MuJoCo and gate it",
        description="Replay SEQ.npz (retargeted first) or TRAJ.npz (a saved plan) with its "
        "object in MuJoCo; print every check. Exit 0 pass, 1 fail, 2 bad input.")
    p.add_argument("path", metavar="SEQ.npz|TRAJ.npz", help="sequence or saved plan")
    p.add_argument("--hand", default="allegro", help="robot hand name or URDF path")
    p.add_argument("--side", default=SIDE_AUTO, choices=SIDE_OPTIONS,
                   type=lambda text: text or SIDE_AUTO,  # "" was the old spelling of auto
                   help="hand(s) to verify (default auto: those in the plan, or the hands "
                   "that touch the object)")
    p.add_argument("--render", metavar="OUT.gif|OUT.mp4", default="",
                   help="also render the replay to a video file")
    p.add_argument("--verification-config", "--config", dest="config", default=None,
                   help="verification YAML (default: the shipped config/verification.yaml)")
    p.add_argument("--quiet", action="store_true", help="no progress bar while rendering")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def _sides(choice: str, seq: HOISequence) -> list:
    side = seq.active_side() if choice == SIDE_AUTO else choice
    return ["left", "right"] if side == "both" else [side]


def load_inputs(path: str, hand: str, side: str) -> tuple:
    """Return ``(results, seq)`` from a TRAJ.npz, or from a SEQ.npz after retargeting."""
    side = side or SIDE_AUTO
    from ..robot import verification as ver
    if not os.path.exists(path):
        raise InvalidInput(f"no such file: {path}", "path")
    seq = HOISequence.load(path).validate()
    plans: Dict[str, Any] = ver.load_plan(path)
    if plans:
        if side not in (SIDE_AUTO, "both"):
            if side not in plans:
                raise InvalidInput(f"{path} has no plan for the {side} hand", "side")
            plans = {side: plans[side]}
        return plans, seq
    from ..robot.retarget import retarget_sequence
    results = {}
    for s in _sides(side, seq):
        results.update(retarget_sequence(seq, hand, s))
    return results, seq


def run(args: argparse.Namespace) -> int:
    """Verify the plan; print the report; return the exit status."""
    from ..robot import verification as ver
    config = ver.load_config(args.config)
    results, seq = load_inputs(args.path, args.hand, args.side)
    report = ver.verify_plan(results, seq, args.hand, config)
    print(json.dumps(report.to_dict(), indent=2) if args.json else report.summary())
    if args.render:
        from ..viz.replay import render_replay
        out = render_replay(results, seq, args.hand, args.render, config=config,
                            progress=not args.quiet)
        print(f"rendered {out}")
    return EXIT_OK if report.passed else EXIT_FAIL


def run_verify_bench(args: argparse.Namespace) -> int:
    """Print the gate's real-time factor per simulation time step."""
    from ..robot.verify_bench import print_verify_bench

    print_verify_bench(args.hand, args.seconds, args.timesteps)
    return EXIT_OK


def run_gate_corpus_bench(args: argparse.Namespace) -> int:
    """Gate retargeted corpus plans and planted bad ones; exit 1 when a target is missed."""
    from ..robot.gate_bench import run_gate_bench

    return run_gate_bench(args.corpus, args.num, args.planted, args.seed, args.hand,
                          args.config, args.verbose)


def register_bench(bench_subparsers: Any) -> None:
    """Add ``hoigpt bench verify`` and ``hoigpt bench gate-corpus``."""
    p = bench_subparsers.add_parser(
        "verify", help="MuJoCo gate speed: real-time factor of a 10 s plan per time step")
    p.add_argument("--hand", default="allegro")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--timesteps", type=float, nargs="+", default=[0.002, 0.001])
    p.set_defaults(func=run_verify_bench)
    p = bench_subparsers.add_parser(
        "gate-corpus", help="the gate on corpus plans (>= 90%% pass) and planted bad ones")
    p.add_argument("--corpus", default=None, help="corpus directory (default: generate)")
    p.add_argument("--num", type=int, default=40, help="good plans (corpus sequences)")
    p.add_argument("--planted", type=int, default=10, help="sequences per planted type")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--hand", default="allegro")
    p.add_argument("--verification-config", "--config", dest="config", default=None,
                   help="verification YAML (default: the shipped config/verification.yaml)")
    p.add_argument("--verbose", action="store_true", help="print every refusal reason")
    p.set_defaults(func=run_gate_corpus_bench)
