"""Helpers for integration tests that talk to node processes over real Fast DDS."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from typing import Callable, List

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def unique_domain_id() -> int:
    """A ROS_DOMAIN_ID for this test run, so parallel runs do not hear each other."""
    return random.Random(os.getpid() ^ time.time_ns()).randint(1, 101)


def ros_env(domain_id: int) -> dict:
    """The environment for a child process on ``domain_id`` (loopback only)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_process(args: List[str], domain_id: int, log_path: str) -> subprocess.Popen:
    """Start ``python args...`` as a separate process, output to ``log_path``."""
    log = open(log_path, "w")
    return subprocess.Popen([sys.executable] + args, env=ros_env(domain_id), stdout=log,
                            stderr=subprocess.STDOUT, cwd=REPO)


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, then SIGKILL after ``timeout``; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def spin_until(node, executor, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


class RosClient:
    """rclpy in the test process on a private domain: one node and its executor."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.domain = unique_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(self.domain)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def close(self) -> None:
        """Destroy the node and shut this context down."""
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
