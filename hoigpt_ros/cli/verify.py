"""``hoigpt verify``: replay a plan in MuJoCo and print the verification report.

Exit status: 0 the plan passed, 1 it failed a check (or its grasps do not fit
``--object-mesh``), 2 bad input. The ``--object-mesh`` options of ``retarget``, ``demo``,
``render`` and ``generate`` are defined here too (:func:`add_object_mesh_options`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any, Callable, Dict, Optional, Tuple

from ..core.errors import HOIError, InvalidInput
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
    add_object_mesh_options(p)
    p.set_defaults(func=run)


def add_object_mesh_options(p: Any, refit: bool = True) -> None:
    """Add ``--object-mesh PATH`` and ``--object-scale S`` (and ``--no-refit``) to ``p``."""
    p.add_argument("--object-mesh", metavar="PATH", default=None,
                   help="your object's mesh (OBJ, STL or PLY; metres after --object-scale) "
                   "in place of the sequence's object" + (
                       "; grasps made for another object are re-fitted to it, or the plan "
                       "is refused (docs/bring_your_own_object.md)" if refit else ""))
    p.add_argument("--object-scale", metavar="S", type=float, default=1.0,
                   help="scale of --object-mesh, > 0 (e.g. 0.001 for millimetres)")
    if refit:
        p.add_argument("--no-refit", action="store_true",
                       help="replay the hands as recorded on --object-mesh (no grasp refit)")


def _flag_error(exc: HOIError, flag: str) -> InvalidInput:
    prefix = f"{exc.field}: " if exc.field else ""
    text = exc.message[len(prefix):] if exc.message.startswith(prefix) else exc.message
    return InvalidInput(text, flag)


def object_mesh_spec(args: argparse.Namespace) -> Optional[dict]:
    """Return the object spec of ``--object-mesh`` (loaded and checked), or None.

    Errors name the flag: a missing or unreadable file, no triangles, too many, non-finite
    vertices (``--object-mesh``), a scale that is not positive or makes the object too
    small or too big (``--object-scale``).
    """
    from ..core.objects.mesh import mesh_spec

    mesh, scale = getattr(args, "object_mesh", None), getattr(args, "object_scale", 1.0)
    if not math.isfinite(scale) or scale <= 0:
        raise InvalidInput(f"must be a positive number, got {scale:g}", "--object-scale")
    if not mesh:
        if scale != 1.0:
            raise InvalidInput("scales --object-mesh: give the mesh too", "--object-scale")
        return None
    try:
        return mesh_spec(mesh, scale)
    except HOIError as exc:
        raise _flag_error(exc, "--object-scale" if exc.field == "scale"
                          else "--object-mesh") from None


def apply_object_mesh(args: argparse.Namespace, seq: HOISequence) -> Tuple[HOISequence, Any]:
    """Put ``--object-mesh`` in place of ``seq``'s object; return ``(seq, refit report)``.

    The report is None when no mesh is given, the sequence was made for this mesh or
    ``--no-refit`` is set; a grasp that cannot be re-fitted raises ``ObjectMismatch``.
    """
    from ..runtime.facade import Runtime

    spec = object_mesh_spec(args)
    if spec is None:
        return seq, None
    seq, report = Runtime.use_object(seq, spec, refit=not getattr(args, "no_refit", False))
    if report is not None:  # beside a --json report, on stderr
        print(report.summary(), file=sys.stderr if getattr(args, "json", False) else sys.stdout)
    return seq, report


def _sides(choice: str, seq: HOISequence) -> list:
    side = seq.active_side() if choice == SIDE_AUTO else choice
    return ["left", "right"] if side == "both" else [side]


def load_inputs(path: str, hand: str, side: str,
                prepare: Optional[Callable[[HOISequence], tuple]] = None) -> tuple:
    """Return ``(results, seq)`` from a TRAJ.npz, or from a SEQ.npz after retargeting.

    ``prepare(seq) -> (seq, refit report)`` (the object mesh) runs first; a saved plan
    whose grasps it re-fitted is retargeted again.
    """
    side = side or SIDE_AUTO
    from ..robot import verification as ver
    if not os.path.exists(path):
        raise InvalidInput(f"no such file: {path}", "path")
    seq = HOISequence.load(path).validate()
    plans: Dict[str, Any] = ver.load_plan(path)
    if prepare is not None:
        seq, report = prepare(seq)
        if plans and report is not None and report.segments:
            print("the saved plan was made for other grasps: retargeting the re-fitted ones")
            plans = {}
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
    from ..robot.grasp_refit import ObjectMismatch
    config = ver.load_config(args.config)
    try:
        results, seq = load_inputs(args.path, args.hand, args.side,
                                   lambda s: apply_object_mesh(args, s))
    except ObjectMismatch as exc:
        print(f"REFUSED: {exc.message}")
        return EXIT_FAIL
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


def run_hands_bench(args: argparse.Namespace) -> int:
    """Compare hands with the built-in hand of their family; exit 1 when a target is missed."""
    from ..robot.hands_bench import run_hands_bench as bench

    return bench(args.hand, args.sequences, args.family, args.corpus, args.seed, args.config,
                 object_meshes=args.object_mesh, object_sequences=args.object_sequences)


def register_bench(bench_subparsers: Any) -> None:
    """Add ``hoigpt bench verify``, ``hoigpt bench gate-corpus`` and ``hoigpt bench hands``."""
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
    p = bench_subparsers.add_parser(
        "hands", help="any URDF + hand YAML beside the built-in hand of its family: fingertip "
        "error, gate pass rate, frames/s")
    p.add_argument("--hand", action="append", required=True,
                   help="hand YAML (or name); repeat for several hands")
    p.add_argument("--sequences", type=int, default=10,
                   help="grasping corpus sequences (the issue's target: 40)")
    p.add_argument("--family", default=None,
                   help="built-in hand to compare with (default: the one in the hand's name)")
    p.add_argument("--corpus", default=None, help="corpus directory (default: generate)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--verification-config", "--config", dest="config", default=None,
                   help="verification YAML (default: the shipped config/verification.yaml)")
    p.add_argument("--object-mesh", action="append", default=[], metavar="PATH",
                   help="also run with this object in place of the corpus' one (a mesh "
                   "file, or mug / bottle / banana for the real-shaped fixtures); repeat")
    p.add_argument("--object-sequences", type=int, default=10,
                   help="sequences run with each --object-mesh (the first ones)")
    p.set_defaults(func=run_hands_bench)
