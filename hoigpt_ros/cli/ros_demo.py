"""``hoigpt ros-demo``: language in, a verified trajectory out, through the ROS 2 nodes.

What ``make demo`` runs. On a private ROS domain it starts the bring-up with the
simulated hand (``hoigpt serve --sim``: generator, planner, captioner, sim_hand) and an
MCAP recorder (``hoigpt record``), asks the planner for a plan in language over
``execute_hoi`` (the planner generates, retargets, verifies in MuJoCo and publishes on
``joint_trajectory`` only what the gate released, drawing up to 4 samples: ``max_samples:=4``),
prints every sample's verification report and the published trajectory's size (when
the gate refuses every generated sample, a procedural corpus sequence goes through the
same action to show the release path), waits
for the simulated hand to follow it, captions the plan through ``caption_hoi``, saves a
GIF of the MuJoCo replay of the plan and the MCAP (open it in Foxglove), and shuts
everything down with SIGINT.
Exit status: 0 when a plan was published and every node exited cleanly, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Any

from .demo import _done, _step
from .plan import Connection, add_plan_arguments, print_answer, request_plan

EXIT_OK, EXIT_FAILED = 0, 1
DEFAULT_TEXT = "Pick up the mug with your right hand and put it back down."
CORPUS_INDEX = 9  # "Move the can with right hand.": passes the gate with the default hand


def _start_recorder(path: str, domain: int, log_path: str) -> subprocess.Popen:
    cmd = [sys.executable, "-u", "-m", "hoigpt_ros", "record", path, "--domain", str(domain)]
    with open(log_path, "w") as log:
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)


def _follow(client: Any, states: list, trajectory: Any, timeout: float) -> bool:
    """Wait until the simulated hand's joint states reach the trajectory's last point."""
    final = dict(zip(trajectory.joint_names, trajectory.points[-1].positions))

    def reached() -> bool:
        if not states:
            return False
        got = dict(zip(states[-1].name, states[-1].position))
        return all(abs(got.get(n, 1e9) - v) < 0.05 for n, v in final.items())
    return client.spin_until(reached, timeout)


def _render_replay(result: Any, args: argparse.Namespace, path: str) -> None:
    from ..nodes.conversions import msg_to_sequence
    from ..runtime.facade import Runtime
    from ..viz.replay import render_replay

    seq = msg_to_sequence(result.plan, "plan")
    candidate = Runtime().retarget(seq, args.hand, args.side)  # deterministic: the same plan
    render_replay(candidate, seq, args.hand, path, fps=10.0, width=320, height=240,
                  progress=False)


def _execute(client: Any, goal: Any, args: argparse.Namespace) -> Any:
    from .plan import StagePrinter

    answer = client.execute(goal, feedback_callback=StagePrinter(), timeout=args.timeout)
    print_answer(answer)
    return answer


def _ask(connection: Connection, args: argparse.Namespace, out: str) -> bool:
    from sensor_msgs.msg import JointState

    from ..data import procedural

    client = connection.client
    states: list = []
    client.node.create_subscription(JointState, "joint_states", states.append, 10)
    t = _step(f"plan from language over execute_hoi: {args.text!r} ({args.object}, "
              f"{args.hand})")
    answer = request_plan(client, args)
    print_answer(answer)
    _done(t)
    if not answer.ok:
        seq = procedural.generate_sequence(args.corpus_index)
        t = _step(f"no generated sample passed the gate; the release path with corpus "
                  f"sequence {args.corpus_index} ({seq.captions[0]!r}) over execute_hoi")
        answer = _execute(client, client.make_goal(seq, robot_hand=args.hand, side=args.side,
                                                   dry_run=args.dry_run), args)
        _done(t)
        if not answer.ok:
            return False
    if answer.published:
        t = _step("the simulated hand follows joint_trajectory")
        followed = _follow(client, states, answer.result.trajectory, 60.0)
        _done(t, f"{'reached' if followed else 'did NOT reach'} the last point; "
              f"{len(states)} joint_states received")
    t = _step("caption_hoi of the plan")
    caption = client.caption(answer.result.plan, timeout=60.0)
    _done(t, repr(caption.captions[0]) if caption.ok and caption.captions
          else f"{caption.code_name}: {caption.error_message}")
    if not args.no_render:
        t = _step("GIF of the MuJoCo replay")
        path = os.path.join(out, "replay.gif")
        _render_replay(answer.result, args, path)
        _done(t, path)
    return answer.published or args.dry_run


def _ros_demo(args: argparse.Namespace) -> int:
    from ..nodes.bringup import parse_arguments
    from .serve import Bringup
    from .node_processes import DomainClaim

    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    claim = DomainClaim()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # a private demo
    # the planner's default of 4 samples (each ~1-2 s on 2 cores) keeps the demo within 90 s
    values = parse_arguments([f"hand:={args.hand}", f"side:={args.side}",
                              "rate_factor:=2.0", "max_samples:=4"] + args.arguments)
    started = time.perf_counter()
    t = _step(f"start the nodes (hoigpt serve --sim, ROS domain {claim.domain})")
    bringup = Bringup(values, sim=True, respawn=False, grace_s=15.0)
    recorder = _start_recorder(os.path.join(out, "demo.mcap"), claim.domain,
                               os.path.join(out, "record.log"))
    ok = False
    try:
        if not bringup.start():
            print("   not every node became ready: " + str(bringup.watch.states))
            return EXIT_FAILED
        _done(t, "generator, planner, captioner and sim_hand ready")
        connection = Connection(claim.domain, "hoigpt_ros_demo")
        try:
            if not connection.client.wait_until_ready(60.0):
                print("   the planner's execute_hoi did not answer")
                return EXIT_FAILED
            ok = _ask(connection, args, out)
        finally:
            connection.close()
    finally:
        t = _step("shut down (SIGINT)")
        codes = bringup.shutdown()
        recorder.send_signal(2)
        recorder.wait(20)
        claim.release()
        _done(t, ", ".join(f"{k} exit {v}" for k, v in codes.items()))
        with open(os.path.join(out, "record.log")) as fh:
            print("   " + fh.read().strip().splitlines()[-1])
    clean = all(code == 0 for code in codes.values())
    print(f"== ros-demo {'done' if ok and clean else 'FAILED'} in "
          f"{time.perf_counter() - started:.1f} s; outputs in {out}")
    return EXIT_OK if ok and clean else EXIT_FAILED


def register(subparsers: Any) -> None:
    """Add ``hoigpt ros-demo``."""
    p = subparsers.add_parser(
        "ros-demo", help="language -> verified trajectory through the ROS 2 nodes "
        "(what `make demo` runs)", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_plan_arguments(p, DEFAULT_TEXT)
    p.add_argument("arguments", nargs="*", metavar="name:=value",
                   help="more launch arguments (see hoigpt serve --help)")
    p.add_argument("--out", default="demo_out", help="output folder (default ./demo_out)")
    p.add_argument("--no-render", action="store_true", help="skip the replay GIF")
    p.add_argument("--corpus-index", type=int, default=CORPUS_INDEX,
                   help="procedural sequence sent when no generated sample passes "
                   f"(default {CORPUS_INDEX}: a right-hand move of a can)")
    p.set_defaults(func=_ros_demo)


__all__ = ["register", "DEFAULT_TEXT"]
