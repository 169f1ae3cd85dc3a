"""``hoigpt demo``: the main job on the embedded default models, end to end.

With a language model in the model directory: text -> HOI (``--text``, two samples,
rendered side by side) and each sample captioned back. Then a procedural corpus
sequence (or ``--seq``), with ``--object-mesh`` put on your object (its grasps
re-fitted) -> tokenizer round trip (when ``models/default/tokenizer`` exists) ->
retargeting to a robot hand -> the MuJoCo gate -> the report printed, the trajectory
saved, GIFs of the sequence and the replay.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any, Optional

from ..core.sequence import HOISequence
from . import EXIT_FAIL, EXIT_OK
from .verify import add_object_mesh_options, apply_object_mesh, object_mesh_spec

DEFAULT_TEXT = "Pick the mug up with your right hand, then put it back down."


def register(subparsers: Any) -> None:
    """Add ``hoigpt demo``."""
    p = subparsers.add_parser(
        "demo", help="run the main job on the default models (sequence -> robot -> gate)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seq", help="HOI sequence .npz (default: a procedural one)")
    p.add_argument("--index", type=int, default=0,
                   help="procedural sequence index when --seq is not given (default 0)")
    p.add_argument("--hand", default="allegro", help="robot hand (default allegro)")
    p.add_argument("--out", default="demo_out", help="output folder (default ./demo_out)")
    p.add_argument("--model", default=None, help="model directory (default: embedded)")
    p.add_argument("--no-render", action="store_true", help="skip the GIFs")
    p.add_argument("--text", default=DEFAULT_TEXT, help="prompt of the text-to-HOI step")
    p.add_argument("--object", default="mug", help="object of the text-to-HOI step")
    p.add_argument("--duration", type=float, default=6.0,
                   help="seconds of the text-to-HOI step (default 6)")
    add_object_mesh_options(p)
    p.set_defaults(func=run_demo)


def _step(text: str) -> float:
    print(f"== {text}", flush=True)
    return time.perf_counter()


def _done(start: float, detail: str = "") -> None:
    print(f"   {detail}{' ' if detail else ''}({time.perf_counter() - start:.1f} s)", flush=True)


def _sequence(args: Any) -> HOISequence:
    if args.seq:
        return HOISequence.load(args.seq).validate()
    from ..data import procedural

    return procedural.generate_sequence(args.index)


def _tokenizer_round_trip(seq: HOISequence, model_dir: str, out: str) -> Optional[str]:
    from ..models.evaluate import reconstruction_errors
    from ..models.runtime import TokenizerRuntime

    tok_dir = os.path.join(model_dir, "tokenizer")
    if not os.path.isfile(os.path.join(tok_dir, "model.safetensors")):
        print(f"   no tokenizer in {model_dir}: skipped")
        return None
    runtime = TokenizerRuntime(tok_dir)
    tokens = runtime.encode(seq)
    recon = runtime.reconstruct(seq)
    errors = reconstruction_errors(seq, recon)
    count = sum(len(v) for v in tokens.values())
    print(f"   {count} tokens ({runtime.backend}); reconstruction MPJPE "
          f"{errors['mpjpe_mm']:.1f} mm, object translation {errors['obj_trans_mm']:.1f} mm")
    return recon.save(os.path.join(out, "reconstruction.npz"))


def _text_to_hoi(runtime: Any, args: Any) -> None:
    if not runtime.has_language_model:
        print(f"   no language model in {runtime.model_dir}: skipped")
        return
    spec = object_mesh_spec(args)  # the user's mesh conditions the generation
    seqs = runtime.generate(args.text, object_id=None if spec else args.object,
                            object_spec=spec, duration=args.duration, num_samples=2, seed=0)
    for k, seq in enumerate(seqs):
        path = seq.save(os.path.join(args.out, f"generated_{k}.npz"))
        print(f"   sample {k}: {seq.num_frames} frames -> {path}; captioned back: "
              f"\"{runtime.caption(seq)}\"")
    if not args.no_render:
        from ..viz.render import render_to_file
        gif = os.path.join(args.out, "generated.gif")
        render_to_file(seqs[0], gif, other=seqs[1], fps=15, width=640, height=360,
                       progress=False)
        print(f"   both samples side by side -> {gif}")


def run_demo(args: Any) -> int:
    """Run the demo; exit 0 when the plan was released, 1 when the gate refused it."""
    from ..robot.grasp_refit import ObjectMismatch
    from ..runtime.facade import Runtime

    os.makedirs(args.out, exist_ok=True)
    runtime = Runtime(args.model)
    shown = args.object_mesh or args.object
    t = _step(f"text -> HOI: \"{args.text}\" ({shown}, {args.duration:g} s)")
    _text_to_hoi(runtime, args)
    _done(t)
    t = _step("HOI sequence")
    seq = _sequence(args)
    try:
        seq, _ = apply_object_mesh(args, seq)
    except ObjectMismatch as exc:
        _done(t, f"plan REFUSED: {exc.message}")
        return EXIT_FAIL
    path = seq.save(os.path.join(args.out, "sequence.npz"))
    _done(t, f"{seq.num_frames} frames, {seq.object_id}: \"{seq.captions[0]}\" -> {path}"
          if seq.captions else f"{seq.num_frames} frames -> {path}")
    t = _step(f"tokenizer round trip ({runtime.model_dir})")
    recon = _tokenizer_round_trip(seq, runtime.model_dir, args.out)
    _done(t)
    side = seq.active_side()
    t = _step(f"retarget to {args.hand} ({side}) and verify in MuJoCo")
    outcome = runtime.plan(seq, args.hand, side)
    print(outcome.report.summary())
    from ..robot import verification

    traj = verification.save_plan(os.path.join(args.out, "trajectory.npz"), outcome.candidate,
                                  seq)
    verdict = "RELEASED" if outcome.released else "REFUSED: " + outcome.error_message
    _done(t, f"plan {verdict}; trajectory -> {traj}")
    if not args.no_render:
        t = _step("render")
        from ..viz.replay import render_replay
        from ..viz.render import render_to_file

        gif = os.path.join(args.out, "sequence.gif")
        render_to_file(seq, gif, other=HOISequence.load(recon) if recon else None,
                       fps=15, width=640 if recon else 480, height=360, progress=False)
        replay = render_replay(outcome.candidate, seq, args.hand,
                               os.path.join(args.out, "replay.gif"), fps=15, progress=False)
        _done(t, f"{gif}, {replay}")
    return EXIT_OK if outcome.released else EXIT_FAIL
