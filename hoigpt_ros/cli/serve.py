"""``hoigpt serve [--sim] [name:=value ...]``: the bring-up without ``ros2 launch``.

Starts the nodes of :func:`hoigpt_ros.nodes.bringup.bringup_nodes` (generator, planner,
captioner; ``--sim`` adds the simulated hand) as child processes with the same
``config/*.yaml`` and launch arguments as ``launch/hoigpt_bringup.launch.py`` /
``hoigpt_sim.launch.py``, prefixes their output with the node name, waits until every
node announces ``ready`` on its latched ``status`` topic, and keeps them running.
SIGINT / SIGTERM (Ctrl-C) are passed on; each node cancels its goals, answers its
clients and exits, and a node still running after ``--grace`` seconds is killed. A node
that exits on its own ends the bring-up (exit 1) unless ``--respawn`` restarts it.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Dict, List, Mapping, Optional

from ..core.errors import HOIError
from ..nodes.bringup import ARGUMENTS, NodeSpec, bringup_nodes, parse_arguments, ros_arguments

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
READY_TIMEOUT_S = 180.0


class Child:
    """One node process, its output copied line by line with a ``[name]`` prefix."""

    def __init__(self, spec: NodeSpec, values: Mapping[str, str], out: Any = None) -> None:
        self.spec, self.values, self.out = spec, values, out or sys.stdout
        self.proc: Optional[subprocess.Popen] = None
        self.restarts = 0

    def start(self) -> None:
        """Start (or restart) the node process."""
        from ..resources import share_path

        params = str(share_path("config", self.spec.params_file)) if self.spec.params_file \
            else ""
        cmd = [sys.executable, "-u", "-m", self.spec.module] + ros_arguments(
            self.spec, self.values, params)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, errors="replace", bufsize=1,
                                     start_new_session=True)
        threading.Thread(target=self._copy, args=(self.proc,), daemon=True).start()

    def _copy(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            self.out.write(f"[{self.spec.name}] {line}")
            self.out.flush()

    @property
    def running(self) -> bool:
        """Whether the process runs."""
        return self.proc is not None and self.proc.poll() is None

    def interrupt(self) -> None:
        """Send SIGINT (the node's clean shutdown)."""
        if self.running:
            self.proc.send_signal(signal.SIGINT)

    def wait_or_kill(self, deadline: float) -> int:
        """Wait until ``deadline`` (monotonic), then kill; return the exit code."""
        if self.proc is None:
            return 0
        try:
            return self.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


class StatusWatch:
    """Latest JSON ``status`` per node (fully qualified name), from a private rclpy node."""

    def __init__(self, namespace: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from ..nodes.spin import latched_qos

        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("hoigpt_serve", namespace=namespace or "/",
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.states: Dict[str, str] = {}
        self.node.create_subscription(String, "status", self._on_status, latched_qos(50))

    def _on_status(self, msg: Any) -> None:
        try:
            data = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(data, dict):
            self.states[str(data.get("node", "")).rsplit("/", 1)[-1]] = str(data.get("state"))

    def spin(self, seconds: float) -> None:
        """Spin for about ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))

    def close(self) -> None:
        """Shut the private context down."""
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


class Bringup:
    """The children of one ``hoigpt serve`` (see the module)."""

    def __init__(self, values: Mapping[str, str], sim: bool, respawn: bool,
                 grace_s: float) -> None:
        self.children = [Child(spec, values) for spec in bringup_nodes(sim)]
        self.respawn, self.grace_s = respawn, grace_s
        self.stop = threading.Event()
        self.watch = StatusWatch(values.get("namespace", ""))

    def start(self, timeout: float = READY_TIMEOUT_S) -> bool:
        """Start every node; wait until each says ``ready`` (or one dies, or timeout)."""
        for child in self.children:
            child.start()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.stop.is_set():
            self.watch.spin(0.1)
            if self.dead():
                return False
            if all(self.watch.states.get(c.spec.name) == "ready" for c in self.children):
                return True
        return False

    def dead(self) -> List[Child]:
        """Children that exited."""
        return [c for c in self.children if c.proc is not None and not c.running]

    def run(self) -> int:
        """Keep the nodes up until a signal (or a node ends without ``--respawn``)."""
        while not self.stop.is_set():
            self.watch.spin(0.2)
            for child in self.dead():
                code = child.proc.returncode
                if not self.respawn:
                    print(f"serve: {child.spec.name} exited ({code}); stopping the bring-up",
                          flush=True)
                    return EXIT_FAILED
                child.restarts += 1
                print(f"serve: {child.spec.name} exited ({code}); restart {child.restarts}",
                      flush=True)
                child.start()
        return EXIT_OK

    def shutdown(self) -> Dict[str, int]:
        """SIGINT every node, wait up to the grace period, kill the rest; exit codes."""
        for child in self.children:
            child.interrupt()
        deadline = time.monotonic() + self.grace_s
        codes = {c.spec.name: c.wait_or_kill(deadline) for c in self.children}
        self.watch.close()
        return codes


def _serve(args: argparse.Namespace) -> int:
    try:
        values = parse_arguments(args.arguments)
    except HOIError as exc:
        print(f"hoigpt serve: {exc.message}", file=sys.stderr)
        return EXIT_USAGE
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    bringup = Bringup(values, args.sim, args.respawn, args.grace)
    previous = {s: signal.signal(s, lambda *_: bringup.stop.set())
                for s in (signal.SIGINT, signal.SIGTERM)}
    code = EXIT_FAILED
    try:
        names = ", ".join(c.spec.name for c in bringup.children)
        print(f"serve: starting {names} ({' '.join(f'{k}:={v}' for k, v in values.items())})",
              flush=True)
        started = time.monotonic()
        if bringup.start(args.ready_timeout):
            print(f"serve: ready in {time.monotonic() - started:.1f} s; Ctrl-C stops",
                  flush=True)
            code = bringup.run()
        elif not bringup.stop.is_set():
            print("serve: not every node became ready: "
                  + json.dumps(bringup.watch.states), flush=True)
        else:
            code = EXIT_OK
    finally:
        codes = bringup.shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print("serve: stopped (" + ", ".join(f"{k} {v}" for k, v in codes.items()) + ")",
          flush=True)
    return code


def register(subparsers: Any) -> None:
    """Add ``hoigpt serve``."""
    lines = [f"  {a.name}:={a.default or repr('')}  {a.description}"
             + (f" ({'|'.join(a.choices)})" if a.choices else "") for a in ARGUMENTS]
    p = subparsers.add_parser(
        "serve", help="start the ROS 2 nodes (as `ros2 launch` would) and keep them running",
        description=__doc__ + "\nlaunch arguments:\n" + "\n".join(lines),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("arguments", nargs="*", metavar="name:=value",
                   help="launch arguments (see below)")
    p.add_argument("--sim", action="store_true", help="also start the simulated hand")
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID of the nodes (default: inherited)")
    p.add_argument("--respawn", action="store_true", help="restart a node that exits")
    p.add_argument("--grace", type=float, default=15.0,
                   help="seconds the nodes get to exit after Ctrl-C (default 15)")
    p.add_argument("--ready-timeout", type=float, default=READY_TIMEOUT_S,
                   help=f"seconds to wait for every node to be ready (default "
                   f"{READY_TIMEOUT_S:.0f})")
    p.set_defaults(func=_serve)


__all__ = ["Bringup", "Child", "StatusWatch", "register"]
