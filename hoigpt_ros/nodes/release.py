"""The one way the plan node publishes joint trajectories: a gate-released plan only (no rclpy).

:class:`TrajectoryRelease` wraps the ``joint_trajectory`` publisher's ``publish``
function (and its subscription count); the node keeps no other reference to that
publisher. Its :meth:`publish` accepts a :class:`~hoigpt_ros.robot.verification.ReleasedPlan`
(which only ``verification.gate`` can make, and only for a plan that passed) and refuses
anything else (a candidate dict, a ``RetargetResult``, a refused report) with
``TypeError`` before a message is built. :func:`wait_for_subscribers` lets a plan wait a
bounded time for a controller to match the volatile topic.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from ..robot.verification import ReleasedPlan


class TrajectoryRelease:
    """Publish trajectories built from released plans, and nothing else."""

    __slots__ = ("_publish", "_to_msg", "_subscribers", "count")

    def __init__(self, publish: Callable[[Any], None],
                 to_msg: Callable[[ReleasedPlan, Any], Any],
                 subscribers: Callable[[], int] = lambda: 0) -> None:
        self._publish = publish
        self._to_msg = to_msg
        self._subscribers = subscribers
        self.count = 0

    def subscribers(self) -> int:
        """Subscriptions matched on the topic now (the publisher's count)."""
        return int(self._subscribers())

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


def wait_for_subscribers(count: Callable[[], int], wait_s: float,
                         should_stop: Callable[[], bool] = lambda: False,
                         poll_s: float = 0.05) -> int:
    """Poll ``count()`` until it is positive, ``wait_s`` seconds pass or ``should_stop()``.

    Returns the last count (0 when nobody matched in time).
    """
    deadline = time.monotonic() + max(0.0, float(wait_s))
    matched = int(count())
    while matched == 0 and time.monotonic() < deadline and not should_stop():
        time.sleep(min(poll_s, max(0.0, deadline - time.monotonic())))
        matched = int(count())
    return matched


__all__ = ["TrajectoryRelease", "wait_for_subscribers"]
