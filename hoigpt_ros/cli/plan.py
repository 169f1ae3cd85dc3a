"""``hoigpt plan "TEXT" --object mug --hand allegro``: ask a running planner for a plan.

A client of the ``execute_hoi`` action (``hoigpt serve`` or ``ros2 launch hoigpt_ros
hoigpt_bringup.launch.py`` starts the planner): prints each stage as the planner
reports it, then every sample's verification report (the planner draws up to its
``max_samples`` until the MuJoCo gate passes one) and the trajectory's size. With
``--dry-run`` the plan is verified but never published. ``--out`` saves the plan (HOI
sequence, .npz).
Exit status: 0 a plan passed (and was published unless --dry-run), 1 the gate refused
every sample or the planner reported another error, 2 bad arguments or no planner.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Optional

EXIT_OK, EXIT_REFUSED, EXIT_USAGE = 0, 1, 2


def print_report(report: Any, title: str, out: Any = sys.stdout) -> None:
    """Print one ``VerificationReport`` message: verdict, then every check."""
    verdict = "PASSED" if report.passed else "REFUSED"
    # a replay always simulates the settle time: 0 s is the planner's screen, no replay
    where = (f"{report.sim_time:.1f} s simulated in {report.wall_time:.1f} s"
             if report.sim_time > 0 else "screened before retargeting, no replay")
    out.write(f"{title}: {verdict} ({report.hand}, {where})\n")
    for check in report.checks:
        side = f" [{check.side}]" if check.side else ""
        mark = "ok  " if check.passed else "FAIL"
        out.write(f"  {mark} {check.name}{side}: {check.value:.4g} {check.unit} "
                  f"(threshold {check.threshold:.4g})\n")


def describe_trajectory(trajectory: Any) -> str:
    """Say how big a ``JointTrajectory`` is: points, joints, duration."""
    points = trajectory.points
    if not points:
        return "empty trajectory"
    end = points[-1].time_from_start
    return (f"{len(points)} points x {len(trajectory.joint_names)} joints, "
            f"{end.sec + end.nanosec * 1e-9:.2f} s")


class StagePrinter:
    """Feedback callback: one line per new stage (and sample), with the time since the start."""

    def __init__(self, out: Any = sys.stdout) -> None:
        self.out, self.start, self.last = out, time.monotonic(), None

    def __call__(self, feedback: Any) -> None:
        """Print ``feedback`` if it names a new stage or sample."""
        key = (feedback.stage, getattr(feedback, "attempt", 0))
        if key != self.last:
            self.last = key
            sample = f" (sample {key[1] + 1})" if key[1] or feedback.stage == "generating" \
                else ""
            self.out.write(f"  {time.monotonic() - self.start:6.2f} s  {feedback.stage}"
                           f"{sample}\n")
            self.out.flush()


def request_plan(client: Any, args: argparse.Namespace, out: Any = sys.stdout) -> Any:
    """Send the text goal of ``args`` and return the answer (printing stages meanwhile)."""
    goal = client.make_goal(text=args.text, object_id=args.object, robot_hand=args.hand,
                            side=args.side, dry_run=args.dry_run, seed=args.seed)
    return client.execute(goal, feedback_callback=StagePrinter(out), timeout=args.timeout)


def print_answer(answer: Any, out: Any = sys.stdout) -> None:
    """Print the reports of every sample and the outcome of one ``execute_hoi`` answer."""
    result = answer.result
    attempts = list(result.attempts) if result is not None else []
    for index, report in enumerate(attempts):
        print_report(report, f"sample {index + 1} of {len(attempts)}", out)
    if answer.ok:
        where = (f"published on joint_trajectory to "
                 f"{getattr(result, 'subscribers', 0)} subscriber(s)" if answer.published
                 else "dry run, not published")
        out.write(f"plan: {describe_trajectory(result.trajectory)}, {where} "
                  f"({answer.answer_s:.2f} s)\n")
    else:
        out.write(f"no plan: {answer.status} {answer.code_name}: {answer.error_message}\n")


def _save_plan(result: Any, path: str) -> None:
    from ..nodes.conversions import msg_to_sequence

    msg_to_sequence(result.plan, "plan").save(path)
    print(f"plan saved to {path}")


class Connection:
    """An :class:`~hoigpt_ros.client.HOIClient` on its own rclpy context and domain."""

    def __init__(self, domain: Optional[int] = None, name: str = "hoigpt_plan_cli") -> None:
        import rclpy

        from ..client import HOIClient

        self.domain = domain if domain is not None else int(os.environ.get("ROS_DOMAIN_ID",
                                                                           "0"))
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.client = HOIClient(context=self.context, name=name)

    def close(self) -> None:
        """Destroy the client and shut its context down."""
        import rclpy

        self.client.close()
        rclpy.shutdown(context=self.context)


def _plan(args: argparse.Namespace) -> int:
    if not args.text.strip():
        print("hoigpt plan: text: empty; say what the hand should do", file=sys.stderr)
        return EXIT_USAGE
    connection = Connection(args.domain)
    client = connection.client
    try:
        if not client.wait_until_ready(args.wait):
            print(f"hoigpt plan: no planner answered within {args.wait:g} s (ROS domain "
                  f"{connection.domain}); start one with `hoigpt serve --sim` or `ros2 "
                  f"launch hoigpt_ros hoigpt_bringup.launch.py`", file=sys.stderr)
            return EXIT_USAGE
        print(f"planning {args.text!r} with {args.object} for {args.hand} ({args.side})")
        answer = request_plan(client, args)
        print_answer(answer)
        if args.out and answer.result is not None and answer.result.plan.frames:
            _save_plan(answer.result, args.out)
        return EXIT_OK if answer.ok else EXIT_REFUSED
    finally:
        connection.close()


def add_plan_arguments(p: argparse.ArgumentParser, text_default: Optional[str] = None) -> None:
    """Add the request's flags (shared by ``hoigpt plan`` and ``hoigpt ros-demo``)."""
    if text_default is None:
        p.add_argument("text", help="what the hand should do, in words")
    else:
        p.add_argument("--text", default=text_default, help="what the hand should do")
    p.add_argument("--object", default="mug", help="library object id (default mug)")
    p.add_argument("--hand", default="allegro", help="robot hand (default allegro)")
    p.add_argument("--side", default="right", choices=("right", "left", "both"),
                   help="hand side (default right)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first sample (default 0)")
    p.add_argument("--dry-run", action="store_true", help="verify only, never publish")
    p.add_argument("--timeout", type=float, default=300.0,
                   help="seconds to wait for the answer (default 300)")


def register(subparsers: Any) -> None:
    """Add ``hoigpt plan``."""
    p = subparsers.add_parser(
        "plan", help="ask a running planner for a verified plan from text (execute_hoi)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_plan_arguments(p)
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: the environment's)")
    p.add_argument("--wait", type=float, default=30.0,
                   help="seconds to wait for a planner (default 30)")
    p.add_argument("--out", help="save the plan (HOI sequence .npz)")
    p.set_defaults(func=_plan)


__all__ = ["Connection", "add_plan_arguments", "describe_trajectory", "print_answer",
           "print_report", "request_plan", "StagePrinter", "register"]
