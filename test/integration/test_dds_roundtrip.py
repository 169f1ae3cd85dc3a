"""Two processes over real Fast DDS: topic, service, action with feedback and cancel."""

import os
import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from action_msgs.msg import GoalStatus  # noqa: E402

from hoigpt_msgs.action import GenerateHOI  # noqa: E402
from hoigpt_msgs.msg import HOISequence as HOISequenceMsg  # noqa: E402
from hoigpt_msgs.srv import CaptionHOI  # noqa: E402
from hoigpt_ros.core.sequence import rest_sequence  # noqa: E402
from hoigpt_ros.nodes import conversions as conv  # noqa: E402

from .ros_process import RosClient, spin_until, start_process, stop_process  # noqa: E402

pytestmark = pytest.mark.integration
PEER = os.path.join(os.path.dirname(__file__), "dds_peer.py")


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """rclpy in this process and, optionally, the peer in another, on a private domain."""
    client = RosClient("dds_test_client")
    state = {"domain": client.domain, "node": client.node, "executor": client.executor,
             "log": str(tmp_path_factory.mktemp("peer") / "peer.log"), "proc": None}
    yield state
    if state["proc"] is not None:
        stop_process(state["proc"])
    client.close()


@pytest.fixture(scope="module")
def peer(ros):
    proc = start_process([PEER], ros["domain"], ros["log"])
    ros["proc"] = proc
    yield proc
    assert proc.poll() is None, "the peer died during the test: " + open(ros["log"]).read()


def _call(ros, client, request, timeout=10.0):
    future = client.call_async(request)
    assert spin_until(ros["node"], ros["executor"], future.done, timeout), "no reply"
    return future.result()


def test_no_peer_no_answer(ros):
    """Runs first: without the other process the service is not there and this fails."""
    client = ros["node"].create_client(CaptionHOI, "caption_hoi")
    assert not client.wait_for_service(timeout_sec=1.5)
    ros["node"].destroy_client(client)


def test_topic_from_other_process(ros, peer):
    received = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros["node"].create_subscription(HOISequenceMsg, "hoi_sequence", received.append, qos)
    assert spin_until(ros["node"], ros["executor"], lambda: bool(received), 30.0), \
        "no HOISequence from the peer: " + open(ros["log"]).read()
    seq = conv.msg_to_sequence(received[0])
    assert seq.num_frames == 15 and seq.captions == ["peer sequence"]
    assert abs(float(seq.left[-1, 0]) - 0.3) < 1e-6


def test_service_call(ros, peer):
    client = ros["node"].create_client(CaptionHOI, "caption_hoi")
    assert client.wait_for_service(timeout_sec=30.0), open(ros["log"]).read()
    request = CaptionHOI.Request(sequence=conv.sequence_to_msg(rest_sequence(7, object_id="mug")))
    response = _call(ros, client, request)
    assert response.error_code == CaptionHOI.Response.SUCCESS
    assert response.captions == ["7 frames with the mug"]
    bad = CaptionHOI.Request()
    response = _call(ros, client, bad)
    assert response.error_code == CaptionHOI.Response.INVALID_INPUT
    assert "sequence.frames" in response.error_message


def _send_goal(ros, client, goal, feedback):
    future = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    assert spin_until(ros["node"], ros["executor"], future.done, 10.0)
    handle = future.result()
    assert handle.accepted
    return handle


def test_action_feedback_and_result(ros, peer):
    client = ActionClient(ros["node"], GenerateHOI, "generate_hoi")
    assert client.wait_for_server(timeout_sec=30.0)
    feedback = []
    goal = GenerateHOI.Goal(text="Lift the box.", duration=0.5)
    goal.object.object_id = "box"
    handle = _send_goal(ros, client, goal, feedback)
    result_future = handle.get_result_async()
    assert spin_until(ros["node"], ros["executor"], result_future.done, 20.0)
    wrapped = result_future.result()
    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
    result = wrapped.result
    assert result.error_code == GenerateHOI.Result.SUCCESS
    seq = conv.msg_to_sequence(result.sequences[0])
    assert seq.num_frames == 15 and seq.object_id == "box" and seq.captions == ["Lift the box."]
    assert feedback and feedback[-1].tokens_generated == 15
    counts = [f.tokens_generated for f in feedback]
    assert counts == sorted(counts)


def test_action_cancel(ros, peer):
    client = ActionClient(ros["node"], GenerateHOI, "generate_hoi")
    assert client.wait_for_server(timeout_sec=30.0)
    feedback = []
    handle = _send_goal(ros, client, GenerateHOI.Goal(text="long", duration=30.0), feedback)
    assert spin_until(ros["node"], ros["executor"], lambda: len(feedback) >= 3, 10.0)
    cancel_future = handle.cancel_goal_async()
    assert spin_until(ros["node"], ros["executor"], cancel_future.done, 10.0)
    result_future = handle.get_result_async()
    assert spin_until(ros["node"], ros["executor"], result_future.done, 10.0)
    wrapped = result_future.result()
    assert wrapped.status == GoalStatus.STATUS_CANCELED
    assert wrapped.result.error_code == GenerateHOI.Result.CANCELED
    assert feedback[-1].tokens_generated < 900


def test_action_bad_goal_gets_error_code(ros, peer):
    client = ActionClient(ros["node"], GenerateHOI, "generate_hoi")
    assert client.wait_for_server(timeout_sec=30.0)
    handle = _send_goal(ros, client, GenerateHOI.Goal(text="x", duration=-1.0), [])
    result_future = handle.get_result_async()
    assert spin_until(ros["node"], ros["executor"], result_future.done, 10.0)
    result = result_future.result().result
    assert result.error_code == GenerateHOI.Result.INVALID_INPUT
    assert "duration" in result.error_message
    time.sleep(0.1)
    assert peer.poll() is None
