"""Release only through the gate: ReleasedPlan, TrajectoryRelease, cancel inside the work."""

from __future__ import annotations

import numpy as np
import pytest

from hoigpt_ros.core.errors import Canceled
from hoigpt_ros.cli.stress import hovering_plan, plan_through_table
from hoigpt_ros.nodes.release import TrajectoryRelease
from hoigpt_ros.robot import retarget
from hoigpt_ros.robot import verification as ver
from hoigpt_ros.runtime.facade import Runtime

pytestmark = pytest.mark.unit
HAND = "allegro"


@pytest.fixture(scope="module")
def plans():
    good, bad = hovering_plan(20), plan_through_table(20)
    return {"good": (retarget.retarget_sequence(good, HAND, "right"), good),
            "bad": (retarget.retarget_sequence(bad, HAND, "right"), bad)}


class Recorder:
    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


def test_a_passing_plan_is_released_as_a_frozen_copy(plans):
    results, seq = plans["good"]
    report, released = ver.gate(results, seq, HAND)
    assert report.passed and type(released) is ver.ReleasedPlan
    assert released.report is report and list(released) == ["right"] and len(released) == 1
    np.testing.assert_array_equal(released["right"].positions, results["right"].positions)
    assert released["right"] is not results["right"]
    with pytest.raises(ValueError):
        released["right"].positions[0, 0] = 9.0  # read-only: what passed is what goes out
    with pytest.raises(AttributeError):
        released.extra = 1
    before = released["right"].positions.copy()
    results["right"].positions[0, 0] += 1.0  # the caller's copy may change; the release not
    np.testing.assert_array_equal(released["right"].positions, before)
    results["right"].positions[0, 0] -= 1.0
    assert dict(released)["right"] is released["right"]


def test_nothing_else_can_make_a_released_plan(plans):
    results, seq = plans["good"]
    report = ver.verify_plan(results, seq, HAND)
    assert report.passed
    for key in (None, object(), "key"):
        with pytest.raises(TypeError, match="only by verification.gate"):
            ver.ReleasedPlan(key, results, report)


def test_a_planted_refused_plan_cannot_be_published(plans):
    results, seq = plans["bad"]
    report, released = ver.gate(results, seq, HAND)
    assert not report.passed and released is None
    recorder = Recorder()
    release = TrajectoryRelease(recorder.publish, lambda plan, header: ("msg", plan))
    outcome = Runtime().plan(seq, HAND, "right")
    assert not outcome.released and outcome.results is None
    planted = [results, dict(results), results["right"], report, outcome.candidate, None,
               outcome]
    for thing in planted:
        with pytest.raises(TypeError, match="released by verification.gate"):
            release.publish(thing)
    assert recorder.messages == []  # nothing was built or published
    # Only what the gate released goes out.
    good_results, good_seq = plans["good"]
    _, real = ver.gate(good_results, good_seq, HAND)
    assert release.publish(real) == ("msg", real)
    assert recorder.messages == [("msg", real)] and release.count == 1


def test_plan_outcome_carries_the_released_plan():
    stages = []
    outcome = Runtime().plan(hovering_plan(20), HAND, "right", on_stage=stages.append)
    assert outcome.released and type(outcome.results) is ver.ReleasedPlan
    assert stages == ["retargeting", "verifying"]


class CancelAfter:
    """A cancel check that raises on its ``n``-th call."""

    def __init__(self, n):
        self.n, self.calls = n, 0

    def __call__(self):
        self.calls += 1
        if self.calls >= self.n:
            raise Canceled("canceled in the test")


def test_cancel_is_checked_inside_retargeting_and_the_replay(plans):
    results, seq = plans["good"]
    for n in (1, 2, 3):
        check = CancelAfter(n)
        with pytest.raises(Canceled):
            retarget.retarget_sequence(seq, HAND, "right", cancel=check)
        assert check.calls == n
    count = CancelAfter(10 ** 9)
    report = ver.verify_plan(results, seq, HAND, cancel=count)
    assert report.passed
    steps = int(np.ceil((0.3 + results["right"].time_from_start[-1]) / 0.002)) + 1
    assert count.calls >= steps // ver.CANCEL_CHECK_STEPS  # called along the replay
    check = CancelAfter(3)
    with pytest.raises(Canceled):
        ver.gate(results, seq, HAND, cancel=check)
    without = ver.verify_plan(results, seq, HAND)  # no cancel: the same verdict
    assert [c.value for c in without.checks] == [c.value for c in report.checks]


def test_a_released_plan_made_around_its_constructor_is_refused():
    forged = object.__new__(ver.ReleasedPlan)
    recorder = Recorder()
    with pytest.raises(TypeError):
        TrajectoryRelease(recorder.publish, lambda plan, header: plan).publish(forged)
    assert recorder.messages == []
