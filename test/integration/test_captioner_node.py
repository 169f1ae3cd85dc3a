"""The captioner node as a process over real Fast DDS with the shipped default models.

Observed frames in -> segments and captions out; caption_hoi on the buffer and on a
given sequence; malformed requests and frames rejected with a code, the node stays up.
"""

import json
import math

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from geometry_msgs.msg import Point  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from hoigpt_msgs.msg import HOIFrame, HOISequence  # noqa: E402
from hoigpt_msgs.srv import CaptionHOI  # noqa: E402
from hoigpt_ros.data import procedural  # noqa: E402
from hoigpt_ros.nodes import conversions as conv  # noqa: E402
from hoigpt_ros.nodes.spin import latched_qos  # noqa: E402
from hoigpt_ros.runtime import segmentation as sg  # noqa: E402

from .ros_process import (REPO, RosClient, spin_until, start_process,  # noqa: E402
                          stop_process)

pytestmark = pytest.mark.integration
R = CaptionHOI.Response
MAX_FRAMES = 200  # the node's max_frames here, so an over-long request stays small


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    ros = RosClient("captioner_test_client")
    got = {"caption": [], "segment": [], "status": []}
    node = ros.node
    node.create_subscription(String, "caption", got["caption"].append, 100)
    node.create_subscription(HOISequence, "caption_segment", got["segment"].append,
                             latched_qos(10))
    node.create_subscription(String, "status", lambda m: got["status"].append(
        json.loads(m.data)), latched_qos())
    frames = node.create_publisher(HOIFrame, "observed_frames", 1000)
    service = node.create_client(CaptionHOI, "caption_hoi")
    log = str(tmp_path_factory.mktemp("captioner") / "captioner.log")
    proc = start_process(["-m", "hoigpt_ros.nodes.captioner_node", "--ros-args",
                          "--params-file", f"{REPO}/config/captioner_node.yaml",
                          "-p", "object_id:=cup", "-p", "flush_after_s:=0.5",
                          "-p", f"max_frames:={MAX_FRAMES}"], ros.domain, log)
    state = {"ros": ros, "got": got, "frames": frames, "service": service, "proc": proc,
             "log": log}
    assert until(state, lambda: status(state).get("state") == "ready", 90.0), open(log).read()
    assert service.wait_for_service(timeout_sec=30.0)
    yield state
    assert proc.poll() is None, "captioner died: " + open(log).read()
    assert stop_process(proc) == 0, open(log).read()[-3000:]
    assert "Traceback" not in open(log).read()
    ros.close()


def until(state, predicate, timeout):
    ros = state["ros"]
    assert state["proc"].poll() is None, open(state["log"]).read()
    return spin_until(ros.node, ros.executor, predicate, timeout)


def status(state):
    return state["got"]["status"][-1] if state["got"]["status"] else {}


def call(state, request):
    future = state["service"].call_async(request)
    assert until(state, future.done, 60.0), open(state["log"]).read()[-3000:]
    return future.result()


def test_stream_of_two_actions_gives_captions_and_segments(ros):
    seq = procedural.generate_sequence(11)  # a cup: place, then grasp
    subscribed = until(ros, lambda: ros["frames"].get_subscription_count() > 0, 30.0)
    assert subscribed
    for i, obs in enumerate(sg.observations_from_sequence(seq)):
        ros["frames"].publish(conv.observation_to_frame(obs))
        if i % 20 == 0:
            ros["ros"].executor.spin_once(timeout_sec=0.01)
    got = ros["got"]
    assert until(ros, lambda: len(got["caption"]) >= 2 and len(got["segment"]) >= 2, 60.0), \
        open(ros["log"]).read()[-3000:]
    segment = got["segment"][0]
    assert len(segment.frames) >= 15 and segment.object_id == "cup"
    assert segment.captions == [got["caption"][0].data] and segment.captions[0].strip()
    assert until(ros, lambda: status(ros).get("segments", 0) >= 2, 10.0)


def test_caption_hoi_on_the_buffer_and_on_a_given_sequence(ros):
    assert until(ros, lambda: status(ros).get("buffered_frames", 0) > 0, 30.0)
    answer = call(ros, CaptionHOI.Request())
    assert answer.error_code == R.SUCCESS, answer.error_message
    assert len(answer.captions) == 1 and answer.captions[0].strip()
    seq = procedural.generate_sequence(4)
    request = CaptionHOI.Request(sequence=conv.sequence_to_msg(seq.slice(0, 90)))
    answer = call(ros, request)
    assert answer.error_code == R.SUCCESS and answer.captions[0].strip(), answer.error_message
    keypoints = [conv.observation_to_frame(o, keypoints=True)
                 for o in sg.observations_from_sequence(seq.slice(0, 60))]
    request.sequence.frames = keypoints
    answer = call(ros, request)
    assert answer.error_code == R.SUCCESS, answer.error_message


def malformed_requests():
    seq = procedural.generate_sequence(4).slice(0, 40)

    def request(**change):
        msg = conv.sequence_to_msg(seq)
        for key, value in change.items():
            setattr(msg, key, value)
        return CaptionHOI.Request(sequence=msg)

    nan = request()
    nan.sequence.frames[3].left.wrist.position.x = math.nan
    points = request()
    points.sequence.frames[2].right.keypoints = [Point()] * 5
    long = request()
    long.sequence.frames = list(long.sequence.frames) * (MAX_FRAMES // 40 + 1)
    return [
        (nan, R.INVALID_INPUT, "sequence.frames[3].left.wrist"),
        (points, R.INVALID_INPUT, "keypoints"),
        (long, R.INVALID_INPUT, "max_frames"),
        (request(fps=math.inf), R.INVALID_INPUT, "sequence.fps"),
        (request(object_id="no_such_object", object_spec_json=""), R.UNKNOWN_OBJECT,
         "sequence.object_id"),
        (request(object_spec_json="{not json"), R.INVALID_INPUT, "object_spec_json"),
        (CaptionHOI.Request(sequence=request().sequence, num_captions=3), R.INVALID_INPUT,
         "num_captions"),
    ]


def test_malformed_input_is_rejected_with_a_code_and_the_node_stays_up(ros):
    for request, code, field in malformed_requests():
        answer = call(ros, request)
        assert answer.error_code == code, (field, answer.error_message)
        assert field in answer.error_message and not answer.captions
    bad = conv.observation_to_frame(sg.observations_from_sequence(
        procedural.generate_sequence(4))[0])
    bad.object.pose.orientation.w = math.nan
    before = status(ros).get("rejected_frames", 0)
    ros["frames"].publish(bad)
    assert until(ros, lambda: status(ros).get("rejected_frames", 0) > before, 20.0)
    assert "observed_frames.object.pose" in status(ros)["last_rejection"]
    answer = call(ros, CaptionHOI.Request())
    assert answer.error_code == R.SUCCESS, answer.error_message
    assert ros["proc"].poll() is None and status(ros)["state"] == "ready"
