"""``hoigpt bench stress``: the plan node under malformed goals, bursts, cancels and load.

Starts a plan node as its own process on a private ROS domain (localhost discovery) and
drives it with :class:`hoigpt_ros.client.HOIClient`:

* every class of :func:`malformed_goals` (>= 200 goals: frames, frame rate, numbers,
  strings, files, JSON, objects, hands): per class the count, the answers (status and
  error code) and the slowest answer; a goal without an answer within ``--timeout``
  restarts the node (counted);
* a valid goal afterwards;
* a burst of ``--burst`` goals sent at once: answered, in order, lost; while they queue a
  ``list_objects`` call, a cancel and a new goal, each timed;
* the node's resident memory over ``--sequential`` goals in a row;
* a simulated hand following a published plan, killed mid-trajectory and restarted
  ``--restarts`` times: the planner's answers meanwhile and the seconds until the new
  hand process publishes its first joint state.

``--source DIR`` starts the node from another source tree (e.g. ``git archive`` of an
older commit) to compare; the client falls back to a node without a status topic.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional

# The processes and the goals live in their own modules; their names are re-exported
# here (``from hoigpt_ros.cli.stress import hovering_plan, DomainClaim``...).
from .node_processes import REPO, DomainClaim, ros_env, rss_of, start_process, stop_process
from .stress_cases import hovering_plan, malformed_goals, plan_through_table, valid_goal

EXIT_OK, EXIT_FAIL = 0, 1
SIM_HAND_ARGS = ["-m", "hoigpt_ros.nodes.sim_hand_node", "--ros-args", "-p", "hand:=allegro",
                 "-p", "side:=right", "-p", "rate_factor:=2.0"]
SIM_HAND_BACK_S = 5.0  # the reliability target: the hand back within this after a restart


# --------------------------------------------------------------------- runs
class NodeUnderTest:
    """A plan node process (restartable) and a client on the same private domain."""

    def __init__(self, work_dir: str, source: str = REPO, memory_limit_mb: float = 0.0,
                 parameters: Optional[Dict[str, str]] = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from ..client import HOIClient

        self.claim = DomainClaim()
        self.domain, self.work_dir, self.source = self.claim.domain, work_dir, source
        self.memory_limit_mb = memory_limit_mb
        self.parameters = dict(parameters or {})
        self.log = os.path.join(work_dir, "plan_node.log")
        self.restarts = 0
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node("hoigpt_stress", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = HOIClient(self.node, self.executor)
        self.proc: Optional[subprocess.Popen] = None
        self.start()

    def start(self, timeout: float = 120.0) -> float:
        """Start the node; returns the seconds until it was ready."""
        args = ["-m", "hoigpt_ros.nodes.plan_node"]
        if self.parameters:
            args.append("--ros-args")
            for key, value in self.parameters.items():
                args += ["-p", f"{key}:={value}"]
        os.environ["ROS_DOMAIN_ID"] = str(self.domain)
        start = time.monotonic()
        logged = self._ready_lines()
        self.proc = start_process(args, self.domain, self.log, self.source,
                                  self.memory_limit_mb)
        self.client.status = {}
        # A killed node's DDS participant outlives it for a while, so "the server is
        # there" can mean the dead one: wait for this process's own "ready" line too
        # (a node without a status topic announces nothing else).
        ready = self.client.spin_until(
            lambda: self._ready_lines() > logged or not self.alive, timeout) and self.alive
        ready = ready and self.client.wait_until_ready(timeout, require_status=False)
        self.client.spin_until(lambda: self.client.state in ("ready", ""), 2.0)
        if not ready:
            raise RuntimeError("the plan node did not start:\n" + self.log_tail())
        return time.monotonic() - start

    def _ready_lines(self) -> int:
        return self.log_tail(10 ** 8).count("]: ready (")

    def restart(self) -> None:
        """Kill the node (it is stuck) and start a fresh one."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(10)
        self.restarts += 1
        self.start()

    @property
    def alive(self) -> bool:
        """Whether the node process runs."""
        return self.proc is not None and self.proc.poll() is None

    @property
    def rss_mb(self) -> float:
        """The node's resident memory (MB)."""
        return rss_of(self.proc.pid) if self.alive else 0.0

    def log_tail(self, chars: int = 3000) -> str:
        """Return the end of the node's log."""
        try:
            with open(self.log, errors="replace") as fh:
                return fh.read()[-chars:]
        except OSError:
            return ""

    def close(self) -> int:
        """SIGINT the node, shut the client down; returns the node's exit code."""
        import rclpy

        code = stop_process(self.proc) if self.proc is not None else 0
        self.client.close()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.claim.release()
        return code


def answer_label(answer: Any) -> str:
    """``STATUS/CODE`` of an answer (``REJECTED/INVALID_INPUT``, ``TIMEOUT/NONE``...)."""
    return f"{answer.status}/{answer.code_name}"


def run_malformed(nut: NodeUnderTest, timeout: float, classes: Optional[List[str]] = None,
                  on_answer: Optional[Callable[[str, str, Any], None]] = None
                  ) -> Dict[str, Dict[str, Any]]:
    """Send every malformed goal (one at a time); per class: count, answers, slowest."""
    out: Dict[str, Dict[str, Any]] = {}
    for cls, label, edit in malformed_goals(nut.work_dir):
        if classes and cls not in classes:
            continue
        goal = valid_goal()
        edit(goal)
        answer = nut.client.execute(goal, timeout=timeout)
        entry = out.setdefault(cls, {"count": 0, "codes": collections.Counter(),
                                     "slowest_s": 0.0, "slowest": "", "internal": []})
        entry["count"] += 1
        entry["codes"][answer_label(answer)] += 1
        if answer.answer_s > entry["slowest_s"]:
            entry["slowest_s"], entry["slowest"] = answer.answer_s, label
        if answer.error_code == 99 or answer.status == "TIMEOUT":
            entry["internal"].append(f"{label}: {answer_label(answer)} "
                                     f"{answer.error_message[:120]}")
        if on_answer is not None:
            on_answer(cls, label, answer)
        if answer.status == "TIMEOUT" or not nut.alive:
            nut.restart()
    return out


def run_burst(nut: NodeUnderTest, count: int, timeout: float) -> Dict[str, Any]:
    """``count`` goals at once; meanwhile list_objects, a cancel and a new goal, timed."""
    client = nut.client
    flights = [client.send(valid_goal()) for _ in range(count)]
    start = time.monotonic()
    try:
        client.list_objects(timeout=30.0)
        list_s: Optional[float] = time.monotonic() - start
    except TimeoutError:
        list_s = None
    victim = flights[count // 2]
    cancel_s = client.cancel(victim, timeout=30.0)
    extra = client.send(valid_goal())
    client.spin_until(lambda: (client._advance(extra), extra.handle is not None
                               or extra.done)[1], 30.0)
    new_goal_s = extra.response_s
    answers = client.wait(flights + [extra], timeout)
    finished = [(f.sent_at + a.answer_s, i) for i, (f, a) in
                enumerate(zip(flights + [extra], answers)) if a.status == "SUCCEEDED"]
    order = [i for _, i in sorted(finished)]
    return dict(sent=count + 1, answered=sum(a.status != "TIMEOUT" for a in answers),
                lost=sum(a.status == "TIMEOUT" for a in answers),
                in_order=order == sorted(order),
                codes=collections.Counter(answer_label(a) for a in answers),
                canceled_goal=answer_label(answers[count // 2]),
                list_objects_s=list_s, cancel_s=cancel_s, new_goal_response_s=new_goal_s,
                slowest_s=max(a.answer_s for a in answers))


def run_sequential(nut: NodeUnderTest, count: int, timeout: float, warmup: int = 5
                   ) -> Dict[str, Any]:
    """``warmup`` then ``count`` valid goals in a row: the node's memory and time per goal."""
    client = nut.client
    for _ in range(warmup):
        client.execute(valid_goal(), timeout=timeout)
    before = nut.rss_mb
    start = time.monotonic()
    codes: collections.Counter = collections.Counter()
    for _ in range(count):
        codes[answer_label(client.execute(valid_goal(), timeout=timeout))] += 1
    elapsed = time.monotonic() - start
    after = nut.rss_mb
    return dict(goals=count, rss_before_mb=before, rss_after_mb=after,
                growth_mb=after - before, seconds_per_goal=elapsed / max(count, 1),
                codes=codes)


def run_sim_hand_restart(nut: NodeUnderTest, repeats: int, timeout: float
                         ) -> Dict[str, Any]:
    """Kill a simulated hand mid-trajectory ``repeats`` times; time each restart.

    Each round publishes an 8 s plan (4 s at ``rate_factor`` 2), kills the hand once it
    follows, checks that the planner still answers ``list_objects`` and a dry run, then
    starts a new hand process and times it until its first ``joint_states`` message.
    """
    from sensor_msgs.msg import JointState

    client, states = nut.client, []
    sub = nut.node.create_subscription(JointState, "joint_states", states.append, 10)
    log = os.path.join(nut.work_dir, "sim_hand.log")
    proc = start_process(SIM_HAND_ARGS, nut.domain, log, nut.source)
    back: List[Optional[float]] = []
    planner: collections.Counter = collections.Counter()
    try:
        if not client.spin_until(lambda: bool(states), timeout):
            raise RuntimeError("the simulated hand did not start: see " + log)
        for _ in range(repeats):
            goal = client.make_goal(hovering_plan(240), robot_hand="allegro", side="right")
            planner[answer_label(client.execute(goal, timeout=timeout))] += 1
            count = len(states)
            client.spin_until(lambda: len(states) > count + 5, 10.0)
            proc.kill()
            proc.wait(10)
            planner["list_objects ok" if client.list_objects(timeout=5.0) else
                    "list_objects empty"] += 1
            planner["dry " + answer_label(client.execute(valid_goal(), timeout=timeout))] += 1
            count = len(states)
            start = time.monotonic()
            proc = start_process(SIM_HAND_ARGS, nut.domain, log, nut.source)
            ok = client.spin_until(lambda: len(states) > count, timeout)
            back.append(time.monotonic() - start if ok else None)
    finally:
        stop_process(proc)
        nut.node.destroy_subscription(sub)
    timed = sorted(b for b in back if b is not None)
    return dict(restarts=len(back), back_s=back, lost=len(back) - len(timed),
                median_s=timed[len(timed) // 2] if timed else None,
                slowest_s=timed[-1] if timed else None, planner=planner,
                within_target=bool(timed) and len(timed) == len(back)
                and timed[-1] <= SIM_HAND_BACK_S)


# -------------------------------------------------------------------- report
def _codes(counter: Dict[str, int]) -> str:
    return ", ".join(f"{k} x{v}" for k, v in sorted(counter.items(), key=lambda kv: -kv[1]))


def _seconds(value: Optional[float]) -> str:
    return "no answer" if value is None else f"{value:.3f} s"


def print_report(figures: Dict[str, Any], out=sys.stdout) -> None:
    """Print the figures as the tables of the closing note."""
    w = out.write
    w(f"hoigpt bench stress: node from {figures['source']}, domain {figures['domain']}\n")
    if "classes" in figures:
        w(f"{'class':<9} {'count':>5}  {'slowest':>8}  answers (status/code)\n")
        total = internal = 0
        for cls, entry in figures["classes"].items():
            total += entry["count"]
            internal += len(entry["internal"])
            w(f"{cls:<9} {entry['count']:>5}  {entry['slowest_s']:>7.2f}s  "
              f"{_codes(entry['codes'])}\n")
            w(f"{'':<9} {'':>5}  slowest: {entry['slowest']}\n")
        w(f"malformed: {total} goals, {internal} INTERNAL_ERROR or unanswered, "
          f"{figures['restarts']} node restarts\n")
        for cls, entry in figures["classes"].items():
            for line in entry["internal"][:20]:
                w(f"  {cls}: {line}\n")
    if "after" in figures:
        w(f"valid goal afterwards: {figures['after']}\n")
    if "burst" in figures:
        b = figures["burst"]
        w(f"burst: {b['sent']} goals at once: {b['answered']} answered, lost {b['lost']}, "
          f"in order {'yes' if b['in_order'] else 'NO'}, slowest {b['slowest_s']:.1f} s; "
          f"{_codes(b['codes'])}\n")
        w(f"while queued: list_objects {_seconds(b['list_objects_s'])}, cancel "
          f"{_seconds(b['cancel_s'])} (goal ended {b['canceled_goal']}), new goal response "
          f"{_seconds(b['new_goal_response_s'])}\n")
    if "sequential" in figures:
        s = figures["sequential"]
        w(f"memory over {s['goals']} sequential goals: {s['rss_before_mb']:.0f} -> "
          f"{s['rss_after_mb']:.0f} MB ({s['growth_mb']:+.1f} MB), "
          f"{s['seconds_per_goal']:.2f} s per goal; {_codes(s['codes'])}\n")
    if "sim_hand" in figures:
        h = figures["sim_hand"]
        w(f"simulated hand killed mid-trajectory x{h['restarts']}: back after "
          + ", ".join(_seconds(b) for b in h["back_s"])
          + f" (median {_seconds(h['median_s'])}, slowest {_seconds(h['slowest_s'])}, "
          f"target {SIM_HAND_BACK_S:.0f} s: {'met' if h['within_target'] else 'MISSED'}); "
          f"planner meanwhile: {_codes(h['planner'])}\n")
    if "generator" in figures:
        from .stress_generator import print_generator_report

        print_generator_report(figures["generator"], out)
    if "language" in figures:
        from .stress_language import print_language_report

        print_language_report(figures["language"], out)
    w(f"node alive at the end: {figures.get('alive_at_end')}, exit code after SIGINT: "
      f"{figures.get('exit_code')}\n")


def run_stress(args: argparse.Namespace) -> int:
    """``hoigpt bench stress``."""
    work_dir = tempfile.mkdtemp(prefix="hoigpt_stress_")
    params = {"allowed_dirs": f"[{work_dir}]"}
    nut = NodeUnderTest(work_dir, os.path.abspath(args.source), args.memory_limit_mb, params)
    figures: Dict[str, Any] = {"source": nut.source, "domain": nut.domain}
    ok = True
    try:
        stages = args.stages.split(",")
        if "malformed" in stages:
            classes = args.classes.split(",") if args.classes else None
            figures["classes"] = run_malformed(nut, args.timeout, classes)
            answer = nut.client.execute(valid_goal(), timeout=args.timeout)
            if answer.status == "TIMEOUT" or not nut.alive:
                nut.restart()
            figures["after"] = f"{answer_label(answer)} in {answer.answer_s:.2f} s"
            ok &= all(not e["internal"] for e in figures["classes"].values()) and answer.ok
        if "burst" in stages:
            figures["burst"] = run_burst(nut, args.burst, 30.0 + 6.0 * args.burst)
            ok &= figures["burst"]["lost"] == 0 and figures["burst"]["in_order"]
        if "sequential" in stages:
            figures["sequential"] = run_sequential(nut, args.sequential, args.timeout)
        if "simhand" in stages:
            figures["sim_hand"] = run_sim_hand_restart(nut, args.restarts, args.timeout)
            ok &= figures["sim_hand"]["lost"] == 0
        if "generator" in stages:  # its own module: stress_generator.py
            from .stress_generator import run_generator_stage

            figures["generator"] = run_generator_stage(work_dir, args)
            ok &= figures["generator"]["ok"]
        if "language" in stages:  # complete / caption / captioner: stress_language.py
            from .stress_language import run_language_stage

            figures["language"] = run_language_stage(work_dir, args)
            ok &= figures["language"]["ok"]
        figures["restarts"] = nut.restarts
        figures["alive_at_end"] = nut.alive
    finally:
        figures["exit_code"] = nut.close()
        figures.setdefault("restarts", nut.restarts)
    print_report(figures)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2, default=lambda o: dict(o) if isinstance(
                o, collections.Counter) else str(o))
    return EXIT_OK if ok else EXIT_FAIL


def register_bench(bench_subparsers) -> None:
    """Add ``hoigpt bench stress``."""
    p = bench_subparsers.add_parser(
        "stress", help="the plan node under malformed goals, a burst, cancels and load")
    p.add_argument("--stages", default="malformed,burst,sequential,simhand,generator,language",
                   help="comma list of malformed, burst, sequential, simhand, generator, "
                   "language")
    p.add_argument("--classes", default="", help="malformed classes to run (default: all)")
    p.add_argument("--burst", type=int, default=20, help="goals sent at once")
    p.add_argument("--sequential", type=int, default=100,
                   help="goals in a row for the memory figure")
    p.add_argument("--restarts", type=int, default=3,
                   help="simulated-hand kills and restarts (stage simhand)")
    p.add_argument("--timeout", type=float, default=60.0,
                   help="seconds a goal may take before the node counts as stuck")
    p.add_argument("--source", default=REPO,
                   help="source tree to start the node from (default: this one)")
    p.add_argument("--memory-limit-mb", type=float, default=8000.0,
                   help="address-space limit of the node process (0 = none)")
    p.add_argument("--json", default="", help="also write the figures to this JSON file")
    from . import stress_generator, stress_language

    stress_generator.add_arguments(p)
    stress_language.add_arguments(p)
    p.set_defaults(func=run_stress)


__all__ = ["register_bench", "malformed_goals", "hovering_plan", "plan_through_table",
           "valid_goal", "DomainClaim", "NodeUnderTest", "run_malformed", "run_burst",
           "run_sequential", "run_sim_hand_restart", "start_process", "stop_process",
           "ros_env", "rss_of", "REPO", "answer_label"]
