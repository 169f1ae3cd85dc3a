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

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2


def register(subparsers: Any) -> None:
    """Add the ``verify`` subcommand."""
    p = subparsers.add_parser(
        "verify", help="replay a retargeted plan in MuJoCo and gate it",
        description="Replay SEQ.npz (retargeted first) or TRAJ.npz (a saved plan) with its "
        "object in MuJoCo; print every check. Exit 0 pass, 1 fail, 2 bad input.")
    p.add_argument("path", metavar="SEQ.npz|TRAJ.npz", help="sequence or saved plan")
    p.add_argument("--hand", default="allegro", help="robot hand name or URDF path")
    p.add_argument("--side", default="", choices=["", "left", "right", "both"],
                   help="hand(s) to verify (default: those in the plan / the active ones)")
    p.add_argument("--render", metavar="OUT.gif|OUT.mp4", default="",
                   help="also render the replay to a video file")
    p.add_argument("--config", default=None, help="verification YAML (default: shipped)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def _sides(choice: str, seq: HOISequence) -> list:
    if choice == "both":
        return ["left", "right"]
    if choice:
        return [choice]
    active = [s for i, s in enumerate(("left", "right")) if seq.contact[:, i].any()]
    return active or ["right"]


def load_inputs(path: str, hand: str, side: str) -> tuple:
    """Return ``(results, seq)`` from a TRAJ.npz, or from a SEQ.npz after retargeting."""
    from ..robot import verification as ver
    if not os.path.exists(path):
        raise InvalidInput(f"no such file: {path}", "path")
    seq = HOISequence.load(path).validate()
    plans: Dict[str, Any] = ver.load_plan(path)
    if plans:
        if side and side != "both":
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
        from ..robot.replay_video import render_replay
        out = render_replay(results, seq, args.hand, args.render, config=config)
        print(f"rendered {out}")
    return EXIT_OK if report.passed else EXIT_FAIL
