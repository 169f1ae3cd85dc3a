"""A released plan waits a bounded time for the volatile topic's first subscriber."""

import threading
import time

import pytest

from hoigpt_ros.nodes.release import wait_for_subscribers

pytestmark = pytest.mark.unit


def test_the_wait_ends_when_a_subscriber_matches():
    matched = {"n": 0}
    threading.Timer(0.1, lambda: matched.update(n=2)).start()
    t0 = time.monotonic()
    assert wait_for_subscribers(lambda: matched["n"], 5.0) == 2
    assert time.monotonic() - t0 < 2.0


def test_nobody_matching_ends_the_wait_at_its_bound_and_a_stop_ends_it_early():
    t0 = time.monotonic()
    assert wait_for_subscribers(lambda: 0, 0.2) == 0
    assert 0.15 <= time.monotonic() - t0 < 1.0
    t0 = time.monotonic()
    assert wait_for_subscribers(lambda: 0, 30.0, should_stop=lambda: True) == 0
    assert time.monotonic() - t0 < 0.5
    assert wait_for_subscribers(lambda: 1, 0.0) == 1  # no wait when one is there
