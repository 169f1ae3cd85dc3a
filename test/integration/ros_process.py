"""Helpers for integration tests that talk to node processes over real Fast DDS.

Each test module claims its own ROS domain id (a lock file held while it runs, so two
test runs on one machine never share one) and starts the node executables as processes
(``start_process``, the same helper ``hoigpt bench stress`` uses).
"""

from __future__ import annotations

import os
import time
from typing import Callable

from hoigpt_ros.cli.stress import (REPO, DomainClaim, ros_env, start_process,  # noqa: F401
                                   stop_process)

_claims = []


def unique_domain_id() -> int:
    """Claim a ROS_DOMAIN_ID no other process on this machine holds (for this run)."""
    claim = DomainClaim()
    _claims.append(claim)
    return claim.domain


def spin_until(node, executor, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def wait_for_exit(proc, timeout: float) -> bool:
    """Wait until a process has exited (True) or ``timeout`` seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc.poll() is not None


def copy_hand(dest):
    """Copy the shipped allegro YAML and its URDFs into ``dest`` (a user's hand, URDFs beside)."""
    import shutil

    from hoigpt_ros.resources import share_path

    shutil.copy(share_path("sim", "hands", "allegro_right.urdf"), dest / "right.urdf")
    shutil.copy(share_path("sim", "hands", "allegro_left.urdf"), dest / "left.urdf")
    text = share_path("config", "hands", "allegro.yaml").read_text()
    lines = [line for line in text.splitlines() if not line.lstrip().startswith(
        ("right:", "left:"))]
    at = next(i for i, line in enumerate(lines) if line.startswith("urdf:"))
    lines[at] = "urdf: {right: right.urdf, left: left.urdf}"
    (dest / "my_hand.yaml").write_text("\n".join(lines) + "\n")
    return dest / "my_hand.yaml"


class RosClient:
    """rclpy in the test process on a private domain: one node and its executor."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.claim = DomainClaim()
        self.domain = self.claim.domain
        os.environ["ROS_DOMAIN_ID"] = str(self.domain)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def hoi_client(self):
        """A :class:`hoigpt_ros.client.HOIClient` on this node and executor."""
        from hoigpt_ros.client import HOIClient

        return HOIClient(self.node, self.executor)

    def close(self) -> None:
        """Destroy the node, shut this context down, give the domain id back."""
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.claim.release()
