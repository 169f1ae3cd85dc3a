"""``hoigpt render``: draw a sequence (optionally beside another) to GIF / MP4 / PNG.

Also ``hoigpt bench hand-ik`` (keypoint fitting of the procedural hand) and
``hoigpt bench render`` (offscreen frames per second).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from .verify import add_object_mesh_options, apply_object_mesh

EXIT_OK = 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand."""
    p = subparsers.add_parser("render", help="render a sequence headless (MuJoCo) to a "
                              "GIF, MP4 or PNG")
    p.add_argument("sequence", help="HOI sequence (.npz)")
    p.add_argument("--out", required=True, help="output file: .gif, .mp4 or .png")
    p.add_argument("--side-by-side", metavar="OTHER", default=None,
                   help="a second sequence drawn in a panel beside the first")
    p.add_argument("--fps", type=float, default=None,
                   help="output frame rate (default: the sequence's)")
    p.add_argument("--width", type=int, default=640, help="image width in pixels")
    p.add_argument("--height", type=int, default=480, help="image height in pixels")
    p.add_argument("--strip", type=int, default=1,
                   help="PNG only: number of evenly spaced frames laid side by side")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_object_mesh_options(p)
    p.set_defaults(func=run_render)


def run_render(args: argparse.Namespace) -> int:
    """Render ``args.sequence`` to ``args.out``."""
    from ..core.sequence import HOISequence
    from ..viz.render import output_format, render_to_file
    output_format(args.out)  # fail on a bad extension before loading anything
    seq = _with_object_mesh(args, HOISequence.load(args.sequence).validate())
    other = (HOISequence.load(args.side_by_side).validate()
             if args.side_by_side else None)
    result = render_to_file(seq, args.out, other=other, fps=args.fps, width=args.width,
                            height=args.height, strip=args.strip,
                            progress=not args.no_progress)
    print(f"wrote {result.path}: {result.frames} frame(s), {result.width}x{result.height}, "
          f"OpenGL backend {result.backend}")
    return EXIT_OK


def _with_object_mesh(args: argparse.Namespace, seq):
    """Put the sequence on ``--object-mesh`` (grasps re-fitted, else as recorded)."""
    from ..robot.grasp_refit import ObjectMismatch

    try:
        return apply_object_mesh(args, seq)[0]
    except ObjectMismatch as exc:
        print(f"{exc.message}; drawn with the hands as recorded")
        args.no_refit = True
        return apply_object_mesh(args, seq)[0]


def register_bench(bench_subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench hand-ik`` and ``bench render``."""
    ik = bench_subparsers.add_parser("hand-ik", help="procedural hand keypoint fitting: "
                                     "closed-form start vs refined fit")
    ik.add_argument("--frames", type=int, default=300)
    ik.add_argument("--seed", type=int, default=0)
    ik.set_defaults(func=bench_hand_ik)
    rb = bench_subparsers.add_parser("render", help="offscreen render speed: this module "
                                     "vs the stock mujoco.Renderer on the same scene")
    rb.add_argument("--frames", type=int, default=60)
    rb.add_argument("--width", type=int, default=640)
    rb.add_argument("--height", type=int, default=480)
    rb.set_defaults(func=bench_render)


def _random_hand_keypoints(frames: int, seed: int):
    from ..core import hand
    from ..core.rotations import axis_angle_to_matrix
    rng = np.random.default_rng(seed)
    low, high = hand.JOINT_LIMITS[..., 0], hand.JOINT_LIMITS[..., 1]
    angles = rng.uniform(low, high, size=(frames, 15, 3))
    wrist = axis_angle_to_matrix(rng.normal(size=(frames, 3)))
    rotmats = hand.full_pose(wrist, hand.rotmats_from_angles(angles))
    trans = rng.normal(scale=0.2, size=(frames, 3))
    return hand.hand_fk(trans, rotmats).keypoints


def bench_hand_ik(args: argparse.Namespace) -> int:
    """Time fit_hand_to_keypoints on random in-limit poses; baseline = closed-form start."""
    import torch
    from ..core import hand
    keypoints = _random_hand_keypoints(args.frames, args.seed)
    hand.fit_hand_to_keypoints(keypoints[:4])  # warm up torch
    print(f"hand IK on {args.frames} frames, torch threads {torch.get_num_threads()}")
    print(f"{'method':<34}{'seconds':>10}{'mean error mm':>16}")
    for label, iterations in (("baseline: closed-form start only", 0),
                              ("refined fit (default)", 60)):
        start = time.perf_counter()
        _, _, error = hand.fit_hand_to_keypoints(keypoints, iterations=iterations)
        print(f"{label:<34}{time.perf_counter() - start:>10.3f}{error * 1e3:>16.3f}")
    return EXIT_OK


def _bench_sequence(frames: int):
    from ..core import hand
    from ..core.sequence import rest_sequence
    seq = rest_sequence(frames, object_id="mug")
    curl = np.linspace(0.0, 0.7, frames)[:, None] * np.ones(5)
    for side, y in (("right", -0.12), ("left", 0.12)):
        rotmats = hand.full_pose(np.eye(3), hand.rotmats_from_angles(
            hand.curl_angles(curl), side))
        trans = np.tile([-0.12, y, 0.08], (frames, 1))
        setattr(seq, side, hand.pose_to_feature(trans, rotmats).astype(np.float32))
    return seq


def _stock_renderer_fps(render, seq, args: argparse.Namespace):
    """Frames/s of ``mujoco.Renderer`` on the same scene, or why it cannot run here."""
    import mujoco
    scene = render.build_scene(seq, args.width, args.height)
    camera = render.framing_camera([scene], args.width / args.height)
    try:  # its GL backend is fixed by MUJOCO_GL at the first mujoco import
        stock = mujoco.Renderer(scene.model, args.height, args.width)
    except Exception as exc:
        return f"unavailable ({type(exc).__name__}: {exc})"
    start = time.perf_counter()
    for t in range(args.frames):
        scene.set_frame(t)
        stock.update_scene(scene.data, camera)
        stock.render()
    stock.close()
    return args.frames / (time.perf_counter() - start)


def bench_render(args: argparse.Namespace) -> int:
    """Frames per second of iter_frames vs mujoco.Renderer over the same scene."""
    from ..viz import render
    seq = _bench_sequence(args.frames)
    frames = [np.arange(args.frames)]
    start = time.perf_counter()
    for _ in render.iter_frames([seq], frames, args.width, args.height):
        pass
    ours = args.frames / (time.perf_counter() - start)
    baseline = _stock_renderer_fps(render, seq, args)
    print(f"render {args.frames} frames at {args.width}x{args.height} "
          f"(MUJOCO_GL={render.os.environ.get('MUJOCO_GL')})")
    print(f"{'renderer':<44}{'frames/s':>10}")
    shown = f"{baseline:>10.1f}" if isinstance(baseline, float) else f"  {baseline}"
    print(f"{'baseline: stock mujoco.Renderer (no build)':<44}{shown}")
    print(f"{'hoigpt viz.render (incl. scene build)':<44}{ours:>10.1f}")
    return EXIT_OK
