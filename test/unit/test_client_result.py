"""HOIClient's typed results and goal building (no middleware: nothing is sent)."""

import pytest

pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402
from hoigpt_ros.cli.stress import hovering_plan  # noqa: E402
from hoigpt_ros.client import NO_CODE, HOIClient, HOIResult  # noqa: E402

pytestmark = pytest.mark.unit


def test_results_say_what_happened():
    ok = HOIResult("SUCCEEDED", 0, "", ExecuteHOI.Result(published=True))
    assert ok.ok and ok.accepted and ok.published and ok.code_name == "SUCCESS"
    assert ok.report is not None
    rejected = HOIResult("REJECTED", 1, "sequence.fps: must be in [1, 240] Hz")
    assert not rejected.ok and not rejected.accepted and rejected.code_name == "INVALID_INPUT"
    assert not rejected.published and rejected.report is None
    canceled = HOIResult("CANCELED", 6, "canceled by the client")
    assert canceled.accepted and not canceled.ok and canceled.code_name == "CANCELED"
    assert HOIResult("TIMEOUT", NO_CODE, "").code_name == "NONE"
    assert HOIResult("REJECTED", 8, "").code_name == "QUEUE_FULL"
    assert not HOIResult("SUCCEEDED", 5, "").ok  # the code decides, not only the status


def test_make_goal_takes_core_sequences_and_fields():
    goal = HOIClient.make_goal(hovering_plan(12), robot_hand="leap", side="left",
                               dry_run=True, object_id="box")
    assert len(goal.sequence.frames) == 12 and goal.robot_hand == "leap"
    assert goal.side == "left" and goal.dry_run and goal.object.object_id == "box"
    message = goal.sequence
    assert HOIClient.make_goal(message).sequence is message
    assert not HOIClient.make_goal(text="lift the box").sequence.frames


def test_a_screened_attempt_is_printed_as_screened():
    import io
    from types import SimpleNamespace as NS
    from hoigpt_ros.cli.plan import print_report
    check = NS(name="unsupported_object", side="", value=7.1, unit="s", threshold=1.0,
               passed=False)
    out = io.StringIO()
    print_report(NS(passed=False, hand="allegro", sim_time=0.0, wall_time=0.001,
                    checks=[check]), "sample 1 of 4", out)
    assert out.getvalue().startswith("sample 1 of 4: REFUSED (allegro, screened before "
                                     "retargeting, no replay)")
    out = io.StringIO()
    print_report(NS(passed=True, hand="allegro", sim_time=26.1, wall_time=2.3, checks=[]),
                 "sample 2 of 4", out)
    assert "26.1 s simulated in 2.3 s" in out.getvalue()
