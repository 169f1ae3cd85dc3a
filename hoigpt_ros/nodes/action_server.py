"""What the goal-serving nodes share: the action server, its timings, the process's memory.

:class:`GoalIdActionServer` lets a goal callback learn the goal's UUID (:func:`goal_id`),
so a rejection reason can name the goal it is for; :data:`CANCEL_WAIT_S` and
:data:`RESULT_TIMEOUT_S` are the waits both the plan node and the generator node use.
:func:`rss_mb` and :func:`trim_memory` watch and return the memory a goal took;
:func:`share_dirs` are the package's own file roots.
"""

from __future__ import annotations

import ctypes
import os
import threading

from rclpy.action import ActionServer

_request = threading.local()  # the goal UUID of the goal request being checked, per thread
CANCEL_WAIT_S = 1.0  # a canceled waiting goal waits this long for the CANCELING state
RESULT_TIMEOUT_S = 60  # a finished goal's result is kept this long for late clients


class GoalIdActionServer(ActionServer):
    """An ``ActionServer`` whose goal callback can learn the goal's UUID (:func:`goal_id`).

    rclpy hands the goal callback the goal alone; the UUID is what a client can match a
    rejection reason with. ``_execute_goal_request`` (rclpy Dashing to Kilted) calls the
    goal callback synchronously, so a thread-local set just before is the request's.
    """

    async def _execute_goal_request(self, request_header_and_message):
        _request.goal_id = bytes(request_header_and_message[1].goal_id.uuid).hex()
        try:
            await super()._execute_goal_request(request_header_and_message)
        finally:
            _request.goal_id = ""


def goal_id() -> str:
    """Return the UUID (hex) of the goal request this thread is checking ('' if unknown)."""
    return getattr(_request, "goal_id", "")


def _libc():
    try:
        return ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc
        return None


_LIBC = _libc()


def trim_memory() -> None:
    """Give the heap's free memory back to the system (glibc ``malloc_trim``).

    A goal allocates and frees a few hundred MB in many threads; glibc keeps the freed
    pages in its arenas, so without this the resident size wanders by tens of MB.
    """
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


def rss_mb() -> float:
    """Resident memory of this process (MB); 0 where /proc is missing."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return 0.0


def share_dirs() -> list:
    """Return the package's file roots: config/ and sim/ of each share root, the hands dirs."""
    from ..resources import share_roots
    from ..robot.hands import hands_config_dirs

    dirs = []
    for root in share_roots():
        dirs += [str(root / "config"), str(root / "sim")]
    return dirs + hands_config_dirs()


__all__ = ["GoalIdActionServer", "goal_id", "trim_memory", "rss_mb", "share_dirs",
           "CANCEL_WAIT_S", "RESULT_TIMEOUT_S"]
