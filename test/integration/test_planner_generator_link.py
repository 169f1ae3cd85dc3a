"""The planner generating over the generator's action (two processes, real DDS): a text goal
succeeds or is refused by the gate; killing the generator fails the goals in flight with
MODEL_ERROR within generator_timeout_s; the planner recovers when the generator is back."""

import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402

from .ros_process import RosClient, start_process, stop_process  # noqa: E402

pytestmark = pytest.mark.integration
R = ExecuteHOI.Result
TIMEOUT_S = 20.0
GENERATOR = ["-m", "hoigpt_ros.nodes.generator_node"]


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    ros = RosClient("link_test_client")
    client = ros.hoi_client()
    logs = tmp_path_factory.mktemp("link")
    plan = start_process(["-m", "hoigpt_ros.nodes.plan_node", "--ros-args", "-p",
                          "generator:=action", "-p", f"generator_timeout_s:={TIMEOUT_S}",
                          "-p", "max_samples:=1"], ros.domain, str(logs / "plan.log"))
    state = {"ros": ros, "client": client, "plan": plan, "logs": logs,
             "generator": start_process(GENERATOR, ros.domain, str(logs / "gen.log"))}
    assert client.wait_until_ready(120.0), (logs / "plan.log").read_text()
    assert client.wait_for_generator(180.0), (logs / "gen.log").read_text()
    yield state
    for proc in (plan, state["generator"]):
        stop_process(proc)
    client.close()
    ros.close()


def text_goal(client):
    goal = client.make_goal(text="lift the box with the right hand", object_id="box",
                            robot_hand="allegro", dry_run=True)
    goal.sequence = type(goal.sequence)()
    return goal


def test_text_goal_over_the_generator_action(link):
    answer = link["client"].execute(text_goal(link["client"]), timeout=240.0)
    assert answer.error_code in (R.SUCCESS, R.VERIFICATION_FAILED), answer.error_message
    assert len(answer.result.attempts) == 1 and "generating" in answer.stages


def test_a_dead_generator_fails_the_goal_in_flight_and_the_planner_recovers(link):
    client = link["client"]
    link["generator"].kill()
    link["generator"].wait(10)
    sent = time.monotonic()
    answer = client.execute(text_goal(client), timeout=TIMEOUT_S + 60.0)
    took = time.monotonic() - sent
    assert answer.error_code == R.MODEL_ERROR, answer
    assert "generator" in answer.error_message
    assert took < TIMEOUT_S + 30.0, f"answered after {took:.1f} s"
    assert link["plan"].poll() is None and client.list_objects()
    link["generator"] = start_process(GENERATOR, link["ros"].domain,
                                      str(link["logs"] / "gen2.log"))
    assert client.wait_for_generator(180.0), (link["logs"] / "gen2.log").read_text()
    again = client.execute(text_goal(client), timeout=240.0)
    assert again.error_code in (R.SUCCESS, R.VERIFICATION_FAILED), again.error_message
