"""The one way the plan node publishes joint trajectories: a gate-released plan only (no rclpy).

:class:`TrajectoryRelease` wraps the ``joint_trajectory`` publisher's ``publish``
function; the node keeps no other reference to that publisher. Its :meth:`publish`
accepts a :class:`~hoigpt_ros.robot.verification.ReleasedPlan` (which only
``verification.gate`` can make, and only for a plan that passed) and refuses anything
else (a candidate dict, a ``RetargetResult``, a refused report) with ``TypeError``
before a message is built.
"""

from __future__ import annotations

from typing import Any, Callable

from ..robot.verification import ReleasedPlan


class TrajectoryRelease:
    """Publish trajectories built from released plans, and nothing else."""

    __slots__ = ("_publish", "_to_msg", "count")

    def __init__(self, publish: Callable[[Any], None],
                 to_msg: Callable[[ReleasedPlan, Any], Any]) -> None:
        self._publish = publish
        self._to_msg = to_msg
        self.count = 0

    @staticmethod
    def accept(released: Any) -> ReleasedPlan:
        """Return ``released`` if the gate released it; ``TypeError`` for anything else."""
        try:
            ok = type(released) is ReleasedPlan and released.report.passed
        except AttributeError:  # a ReleasedPlan made without its constructor
            ok = False
        if not ok:
            raise TypeError("only a plan released by verification.gate can be published, "
                            f"got {type(released).__name__}")
        return released

    def publish(self, released: Any, header: Any = None) -> Any:
        """Build the trajectory of ``released`` and publish it; returns the message."""
        msg = self._to_msg(self.accept(released), header)
        self._publish(msg)
        self.count += 1
        return msg


__all__ = ["TrajectoryRelease"]
