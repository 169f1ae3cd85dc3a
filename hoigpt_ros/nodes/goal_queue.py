"""A node's goal queue: one goal runs, the others wait in arrival order (no rclpy).

The ros2/examples pattern (``server_queue_goals``): the goal callback reserves a place
(:meth:`GoalQueue.reserve`, refused when full or closed), the accepted-goal callback
hands the goal to :meth:`GoalQueue.accepted`, which says whether it starts now or waits,
and a finished goal's :meth:`GoalQueue.finished` names the next one. No executor thread
ever waits here: the lock is held only to update the deque. A queued goal that is
canceled leaves the queue at once (:meth:`GoalQueue.remove`). One queue may serve
several actions of a node (the generator's ``generate_hoi`` and ``complete_hoi``).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any, Deque, List, Optional, Tuple

from ..core.errors import QUEUE_FULL, UNAVAILABLE, HOIError

RESERVATION_TTL_S = 10.0  # a place reserved by an accepted goal that never arrived expires


class GoalQueue:
    """FIFO of accepted goals with at most ``capacity`` running + queued + reserved."""

    def __init__(self, capacity: int, action: str = "execute_hoi",
                 node: str = "the plan node") -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = int(capacity)
        self.action, self.node = action, node  # named in the refusals
        self._lock = threading.Lock()
        self._queue: Deque[Any] = deque()
        self._current: Optional[Any] = None
        self._reserved: Deque[float] = deque()  # monotonic times of reservations
        self._closed = False

    def reserve(self) -> None:
        """Reserve a place for a goal about to be accepted; raises HOIError when there is none."""
        now = time.monotonic()
        with self._lock:
            if self._closed:
                raise HOIError(f"{self.node} is shutting down", self.action, UNAVAILABLE)
            while self._reserved and now - self._reserved[0] > RESERVATION_TTL_S:
                self._reserved.popleft()
            taken = len(self._queue) + (self._current is not None) + len(self._reserved)
            if taken >= self.capacity:
                raise HOIError(f"the queue is full: {taken} goals running or queued, "
                               f"queue_length is {self.capacity}", self.action, QUEUE_FULL)
            self._reserved.append(now)

    def accepted(self, handle: Any) -> Optional[Any]:
        """Take an accepted goal; return it when it should start now, else None (queued)."""
        with self._lock:
            if self._reserved:
                self._reserved.popleft()
            if self._current is None:
                self._current = handle
                return handle
            self._queue.append(handle)
            return None

    def finished(self, handle: Any) -> Optional[Any]:
        """Mark the running goal ended; return the next goal to start (or None)."""
        with self._lock:
            if self._current is handle:
                self._current = self._queue.popleft() if self._queue else None
                return self._current
            return None

    def remove(self, handle: Any) -> bool:
        """Take a waiting (not running) goal out of the queue; True if it was waiting."""
        with self._lock:
            try:
                self._queue.remove(handle)
            except ValueError:
                return False
            return True

    def is_running(self, handle: Any) -> bool:
        """Whether ``handle`` is the goal that runs now."""
        with self._lock:
            return self._current is handle

    def close(self) -> None:
        """Refuse every further reservation (shutdown); waiting goals still drain in order."""
        with self._lock:
            self._closed = True

    def counts(self) -> Tuple[int, int]:
        """Return (running, queued)."""
        with self._lock:
            return int(self._current is not None), len(self._queue)

    def idle(self) -> bool:
        """Nothing runs, nothing waits."""
        with self._lock:
            return self._current is None and not self._queue

    def waiting(self) -> List[Any]:
        """Return the waiting goals, in order (a copy)."""
        with self._lock:
            return list(self._queue)


__all__ = ["GoalQueue", "RESERVATION_TTL_S"]
