"""The plan node's goal queue (hoigpt_ros.nodes.goal_queue): order, capacity, cancel, close."""

from __future__ import annotations

import pytest

from hoigpt_ros.core.errors import QUEUE_FULL, UNAVAILABLE, HOIError
from hoigpt_ros.nodes import goal_queue
from hoigpt_ros.nodes.goal_queue import GoalQueue

pytestmark = pytest.mark.unit


class Handle:
    """A stand-in goal handle (the queue compares handles by identity)."""

    def __init__(self, name):
        self.name = name

    def __repr__(self):
        return self.name


a, b, c = Handle("a"), Handle("b"), Handle("c")


def admit(queue, handle):
    queue.reserve()
    return queue.accepted(handle)


def test_one_runs_the_others_wait_in_arrival_order():
    queue = GoalQueue(5)
    assert admit(queue, a) == a  # nothing ran: start at once
    assert admit(queue, b) is None and admit(queue, c) is None
    assert queue.counts() == (1, 2) and queue.waiting() == [b, c]
    assert queue.is_running(a) and not queue.is_running(b)
    assert queue.finished(b) is None  # only the running goal can finish
    assert queue.finished(a) == b and queue.finished(b) == c
    assert queue.finished(c) is None and queue.idle()


def test_a_full_queue_rejects_with_a_reason_and_never_drops():
    queue = GoalQueue(2)
    admit(queue, a)
    queue.reserve()  # reserved by a goal callback, not yet handed over
    with pytest.raises(HOIError) as info:
        queue.reserve()
    assert info.value.code == QUEUE_FULL and "queue_length is 2" in info.value.message
    assert queue.accepted(b) is None
    assert queue.finished(a) == b
    admit(queue, c)
    assert queue.waiting() == [c]


def test_reservations_of_goals_that_never_arrive_expire(monkeypatch):
    queue = GoalQueue(1)
    queue.reserve()
    with pytest.raises(HOIError):
        queue.reserve()
    monkeypatch.setattr(goal_queue, "RESERVATION_TTL_S", -1.0)
    queue.reserve()


def test_a_waiting_goal_can_leave_the_running_one_cannot():
    queue = GoalQueue(4)
    for handle in (a, b, c):
        admit(queue, handle)
    assert queue.remove(b) and not queue.remove(b) and not queue.remove(a)
    assert queue.finished(a) == c


def test_close_refuses_new_goals_and_drains_the_waiting_ones():
    queue = GoalQueue(4)
    admit(queue, a)
    admit(queue, b)
    queue.close()
    with pytest.raises(HOIError) as info:
        queue.reserve()
    assert info.value.code == UNAVAILABLE
    assert queue.finished(a) == b and queue.finished(b) is None and queue.idle()
    with pytest.raises(ValueError):
        GoalQueue(0)
