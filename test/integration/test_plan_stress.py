"""The plan node under >= 200 malformed goals, a burst of 20 and 100 goals in a row.

The short form of ``hoigpt bench stress`` (the same goal classes and runs), with the
issue's bounds: 0 INTERNAL_ERROR, every goal answered, the node up, a valid goal
afterwards succeeds; the burst answered in order with 0 lost, a cancel and a
``list_objects`` call meanwhile within 100 ms; < 50 MB memory growth over 100 goals.
"""

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from hoigpt_ros.cli import stress  # noqa: E402

pytestmark = pytest.mark.integration
ANSWER_BOUND_S = 30.0  # a malformed goal is answered within this (rejections take ms)


@pytest.fixture(scope="module")
def nut(tmp_path_factory):
    work = tmp_path_factory.mktemp("stress")
    node = stress.NodeUnderTest(str(work), parameters={"allowed_dirs": f"[{work}]"})
    yield node
    assert node.alive, node.log_tail()
    assert node.close() == 0, node.log_tail()


def test_malformed_goals_are_input_errors_never_internal(nut):
    slow = []

    def on_answer(cls, label, answer):
        if answer.answer_s > 2.0:
            slow.append((label, answer.answer_s))

    classes = stress.run_malformed(nut, ANSWER_BOUND_S, on_answer=on_answer)
    total = sum(entry["count"] for entry in classes.values())
    assert total >= 200
    problems = [line for entry in classes.values() for line in entry["internal"]]
    assert not problems, problems  # no INTERNAL_ERROR, no goal without an answer
    assert nut.restarts == 0 and nut.alive, nut.log_tail()
    for cls, entry in classes.items():
        assert entry["slowest_s"] < ANSWER_BOUND_S, (cls, entry["slowest"])
        assert not any(label.startswith("SUCCEEDED") for label in entry["codes"]), (
            cls, entry["codes"])
    rejected = sum(n for entry in classes.values() for label, n in entry["codes"].items()
                   if label.startswith("REJECTED/"))
    assert rejected >= 0.9 * total, classes  # refused in the goal callback, before work
    log = nut.log_tail(10 ** 7)
    assert "[INTERNAL_ERROR]" not in log and "Traceback" not in log, log[-3000:]
    assert nut.client.execute(stress.valid_goal(), timeout=60.0).ok


def test_a_burst_is_answered_in_order_while_services_and_cancels_stay_fast(nut):
    figures = stress.run_burst(nut, 20, timeout=240.0)
    assert figures["answered"] == figures["sent"] == 21 and figures["lost"] == 0, figures
    assert figures["in_order"], figures
    assert figures["canceled_goal"] == "CANCELED/CANCELED", figures
    assert figures["list_objects_s"] < 0.1, figures
    assert figures["cancel_s"] < 0.1, figures
    assert figures["new_goal_response_s"] < 0.5, figures


def test_memory_stays_flat_over_100_goals(nut):
    figures = stress.run_sequential(nut, 100, timeout=60.0)
    assert figures["codes"] == {"SUCCEEDED/SUCCESS": 100}, figures
    assert figures["growth_mb"] < 50.0, figures
