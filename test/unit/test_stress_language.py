"""The language stage's malformed catalogue (cli/stress_language.py), without nodes."""

import math

import pytest

pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")

from hoigpt_ros.cli.stress_language import (_base_sequence, bad_frames,  # noqa: E402
                                            sequence_edits)
from hoigpt_ros.core.errors import HOIError  # noqa: E402
from hoigpt_ros.nodes.conversions import frame_to_observation  # noqa: E402
from hoigpt_ros.nodes.limits import check_observation  # noqa: E402

pytestmark = pytest.mark.unit


def test_sequence_edits_cover_the_planner_catalogue_and_each_changes_the_message(tmp_path):
    edits = sequence_edits(str(tmp_path))
    labels = [label for label, _ in edits]
    assert len(edits) >= 120
    assert {label.split(":")[0] for label in labels} == {"frames", "fps", "numbers", "json",
                                                         "strings", "objects"}
    base = _base_sequence()
    for label, edit in edits:
        msg = _base_sequence()
        edit(msg)
        assert msg != base, label


def test_an_edit_that_replaces_the_sequence_lands_in_the_message(tmp_path):
    edits = dict(sequence_edits(str(tmp_path)))
    msg = _base_sequence()
    edits["frames: 5000 frames"](msg)
    assert len(msg.frames) == 5000


def test_bad_frames_are_each_refused_by_the_frame_check():
    frames = bad_frames(20)
    assert len(frames) == 20 and len({label for label, _ in frames}) == 10
    for label, frame in frames:
        with pytest.raises(HOIError):  # the captioner's two checks of an arriving frame
            check_observation(frame_to_observation(frame))
    assert not math.isnan(frames[0][1].left.wrist.position.x)
