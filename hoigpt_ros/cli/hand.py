"""``hoigpt hand check``: what the project makes of a robot hand YAML and its URDF.

Prints the wrist-frame check (and the ``base_frame`` fix when the hand does not match),
the joint and velocity limits, mimic joints, fingertip positions at zero pose, the
scaling (from the YAML or derived), the self-collision pairs excluded in MuJoCo, mesh
problems, and writes a PNG of the hand at zero pose and at a retargeted grasp.
Exit status: 0 every side checked passes, 1 a side fails the frame check, 2 bad input.
"""

from __future__ import annotations

import argparse
import os
from typing import Any, List

import numpy as np

from . import EXIT_FAIL, EXIT_OK


def register(subparsers: Any) -> None:
    """Add the ``hand`` command group (``hand check``)."""
    p = subparsers.add_parser("hand", help="inspect a robot hand YAML (hand check)",
                              description="Robot hand tools.")
    sub = p.add_subparsers(dest="hand_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    c = sub.add_parser(
        "check", help="check a hand YAML against the wrist-frame convention, print its "
        "limits and scaling, and draw it",
        description="Load HAND (a shipped name or a hand YAML) the way retargeting does, "
        "print the frame check, joint/velocity limits, mimic joints, fingertips, scaling and "
        "excluded self-collision pairs, and write OUT/<name>_<side>_hand_check.png (zero pose "
        "and a retargeted grasp, visual meshes included). Exit 0 ok, 1 frame check failed, 2 "
        "bad input.")
    c.add_argument("hand", metavar="HAND.yaml", help="hand YAML path or shipped hand name")
    c.add_argument("--side", choices=("right", "left", "both"), default="both")
    c.add_argument("--out", metavar="DIR", default=".", help="folder for the PNGs")
    c.add_argument("--no-picture", action="store_true", help="print only, write no PNG")
    c.set_defaults(func=run_check)


def _table(rows: List[List[str]], indent: str = "  ") -> List[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [indent + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def _joint_lines(hand: Any) -> List[str]:
    rows = [["joint", "lower", "upper", "velocity rad/s (URDF, at most max_velocity)"]]
    for name, lo, hi, vel in zip(hand.joint_names, hand.lower, hand.upper,
                                 hand.velocity_limit):
        held = f" (held at {hand.hold_joints[name]:g})" if name in hand.hold_joints else ""
        rows.append([name, f"{lo:.3f}", f"{hi:.3f}", f"{vel:g}{held}"])
    out = [f"joints: {hand.num_joints} actuated, {len(hand.mimic)} mimic"] + _table(rows)
    if hand.mimic:
        out.append("mimic joints (follower = multiplier * leader + offset):")
        out += _table([[f, "=", f"{m:g} * {leader} {'-' if off < 0 else '+'} {abs(off):g}"]
                       for f, (leader, m, off) in hand.mimic.items()])
    slow = float(np.min(hand.velocity_limit))
    if slow < 1.0:
        out.append(f"note: the slowest joint allows {slow:g} rad/s; fast human motion is "
                   "slowed down to follow it")
    return out


def _tip_lines(hand: Any) -> List[str]:
    from ..robot.hand_check import human_rest_tips

    zero = hand.clip(np.zeros(hand.num_joints))[None]
    robot = hand.fingertip_positions(zero)[0] * 1000
    human = human_rest_tips(hand) * hand.scaling * 1000
    rows = [["fingertip", "keypoint", "robot x y z (mm)", "scaled human rest x y z (mm)"]]
    for link, kp, r, h in zip(hand.fingertip_links, hand.fingertip_keypoints, robot, human):
        rows.append([link, kp, " ".join(f"{v:7.1f}" for v in r),
                     " ".join(f"{v:7.1f}" for v in h)])
    return ["fingertips at zero pose, wrist frame:"] + _table(rows)


def _scaling_line(hand: Any) -> str:
    from ..robot.hand_check import derived_scaling

    derived = derived_scaling(hand)
    if hand.scaling_source == "derived":
        return (f"scaling: {hand.scaling:g} (derived: robot/human wrist-to-fingertip distance "
                "at zero pose, thumb aside; set `scaling:` in the YAML to override)")
    return f"scaling: {hand.scaling:g} (from the YAML; derived from the URDF: {derived:g})"


def _scene_lines(hand: Any, side: str) -> List[str]:
    from ..robot import mujoco_scene as ms

    scene = ms.build_scene([ms.describe_hand(hand, side)], None,
                           ms.SceneOptions(object_mode="none"))
    pairs = scene.excluded_pairs.get(side, [])
    prefix = f"{side}/"
    names = ", ".join(f"{a[len(prefix):]}-{b[len(prefix):]}" for a, b in pairs) or "none"
    return [f"MuJoCo: {scene.model.ngeom - 1} collision geoms; self-collision pairs excluded "
            f"(touching at zero pose; parent/child links never collide): {names}"]


def _check_side(args: argparse.Namespace, side: str) -> bool:
    from ..robot.hand_check import grasp_pose
    from ..robot.hands import load_hand

    hand = load_hand(args.hand, side, check_frame=False)
    check = hand.frame_check
    print(f"== {hand.name} ({side}) from {hand.yaml_path}")
    served = "" if hand.urdf_path == hand.source_urdf_path else \
        f" (served with its base_frame as {hand.urdf_path})"
    print(f"URDF: {hand.source_urdf_path}{served}")
    print(f"frame check: {'ok' if check.ok else 'FAILED'}")
    for line in check.lines():
        print(f"  {line}")
    for line in _joint_lines(hand) + _tip_lines(hand) + [_scaling_line(hand)]:
        print(line)
    for problem in hand.visual_problems:
        print(f"visual mesh problem (renders fall back to collision geometry): {problem}")
    for line in _scene_lines(hand, side):
        print(line)
    q_grasp, error = grasp_pose(hand)
    print(f"grasp pose: a human power grasp retargeted, mean fingertip error "
          f"{error * 1000:.1f} mm")
    if not args.no_picture:
        from ..viz.hand_view import render_hand_poses

        path = os.path.join(args.out, f"{hand.name}_{side}_hand_check.png")
        zero = hand.clip(np.zeros(hand.num_joints))
        render_hand_poses(hand, side, [("zero pose", zero), ("grasp pose", q_grasp)], path)
        print(f"picture: {path}")
    return check.ok


def run_check(args: argparse.Namespace) -> int:
    """Run ``hoigpt hand check``."""
    from ..core.errors import InvalidInput

    if not args.no_picture and not os.path.isdir(args.out):
        os.makedirs(args.out, exist_ok=True)
    sides = ("right", "left") if args.side == "both" else (args.side,)
    ok = True
    for side in sides:
        try:
            ok &= _check_side(args, side)
        except InvalidInput as exc:
            if args.side == "both" and exc.field == "urdf" and "no URDF for side" in str(exc):
                print(f"== {side}: no URDF in the YAML, skipped")
                continue
            raise
    return EXIT_OK if ok else EXIT_FAIL
