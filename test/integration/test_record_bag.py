"""``hoigpt record`` and ``hoigpt caption-bag``: MCAP written, decoded without ROS, captioned."""

import json
import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")
pytest.importorskip("mcap_ros2", reason="mcap-ros2-support missing: run `make setup`")

from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from hoigpt_ros.cli import main as hoigpt  # noqa: E402
from hoigpt_ros.cli.record import HOI_FRAME, McapRecorder  # noqa: E402
from hoigpt_ros.data import procedural  # noqa: E402
from hoigpt_ros.nodes import conversions as conv  # noqa: E402
from hoigpt_ros.runtime import segmentation as sg  # noqa: E402

from .ros_process import RosClient, start_process, wait_for_exit  # noqa: E402

pytestmark = pytest.mark.integration


def frames_of(index: int):
    seq = procedural.generate_sequence(index)
    return seq, [conv.observation_to_frame(o) for o in sg.observations_from_sequence(seq)]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    seq, frames = frames_of(11)  # place, then grasp: two actions
    path = tmp_path_factory.mktemp("bag") / "frames.mcap"
    recorder = McapRecorder(str(path))
    recorder.channel("observed_frames", HOI_FRAME)
    recorder.channel("caption", "std_msgs/msg/String")
    for i, frame in enumerate(frames):
        recorder.write("observed_frames", serialize_message(frame), 1_000_000_000 + i)
    recorder.write("caption", serialize_message(String(data="not a frame")))
    recorder.close()
    return path, seq


def test_definitions_are_embedded_so_mcap_ros2_decodes_without_ros(bag):
    from mcap_ros2.reader import read_ros2_messages

    path, seq = bag
    decoded = list(read_ros2_messages(str(path), topics=["observed_frames"]))
    assert len(decoded) == seq.num_frames
    first = decoded[0].ros_msg
    assert len(first.right.finger_axis_angle) == 45 and first.object.pose.orientation.w != 0


def test_caption_bag_prints_one_caption_per_segment(bag, capsys):
    path, seq = bag
    assert hoigpt(["caption-bag", str(path), "--object", seq.object_id, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["segments"]) == 2 and out["skipped_frames"] == 0
    assert all(s["caption"].strip() for s in out["segments"])
    assert out["segments"][0]["end"] <= out["segments"][1]["start"]
    assert hoigpt(["caption-bag", str(path), "--object", seq.object_id]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and all(" s  (" in line for line in lines)


def test_caption_bag_errors_name_the_file_and_the_topic(bag, tmp_path, capsys):
    path, _ = bag
    assert hoigpt(["caption-bag", str(tmp_path / "missing.mcap")]) == 2
    assert "path: no such file" in capsys.readouterr().err
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    assert hoigpt(["caption-bag", str(tmp_path / "junk.mcap")]) == 2
    assert "path:" in capsys.readouterr().err
    assert hoigpt(["caption-bag", str(path), "--topic", "nothing_here"]) == 2
    err = capsys.readouterr().err
    assert "topic:" in err and "observed_frames" in err
    assert hoigpt(["caption-bag", str(path), "--topic", "caption"]) == 2
    assert "std_msgs/msg/String" in capsys.readouterr().err
    assert hoigpt(["record", str(tmp_path / "no_dir" / "out.mcap")]) == 2
    assert "out:" in capsys.readouterr().err


def test_record_writes_what_is_published(tmp_path):
    from mcap_ros2.reader import read_ros2_messages

    from hoigpt_msgs.msg import HOIFrame

    ros = RosClient("record_test_client")
    out = tmp_path / "rec.mcap"
    log = str(tmp_path / "record.log")
    proc = start_process(["-m", "hoigpt_ros", "record", str(out), "--domain",
                          str(ros.domain), "--topics", "caption,observed_frames",
                          "--duration", "6"], ros.domain, log)
    try:
        captions = ros.node.create_publisher(String, "caption", 10)
        frames = ros.node.create_publisher(HOIFrame, "observed_frames", 10)
        _, sample = frames_of(1)
        deadline = time.monotonic() + 30.0
        while proc.poll() is None and time.monotonic() < deadline:
            captions.publish(String(data="hello"))
            frames.publish(sample[0])
            ros.executor.spin_once(timeout_sec=0.1)
        assert wait_for_exit(proc, 10.0) and proc.returncode == 0, open(log).read()
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.close()
    topics = [m.channel.topic for m in read_ros2_messages(str(out))]
    assert "caption" in topics and "observed_frames" in topics, open(log).read()
