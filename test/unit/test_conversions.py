"""Message <-> core conversions (needs the built hoigpt_msgs, no middleware)."""

import numpy as np
import pytest

from conftest import random_sequence
from hoigpt_ros.core.errors import InvalidInput

conv = pytest.importorskip("hoigpt_ros.nodes.conversions",
                           reason="hoigpt_msgs not built: run `make setup`")
pytestmark = pytest.mark.unit


def test_sequence_message_roundtrip_exact_to_float32(rng):
    seq = random_sequence(rng, num_frames=20)
    msg = conv.sequence_to_msg(seq)
    assert len(msg.frames) == 20 and msg.header.frame_id == "world"
    back = conv.msg_to_sequence(msg)
    for name in ("left", "right", "object"):
        a, b = getattr(seq, name), getattr(back, name)
        assert a.dtype == b.dtype == np.float32
        assert np.abs(a - b).max() <= 3e-7, name  # ~2 float32 ulps at |x| ~ 1
    np.testing.assert_array_equal(back.contact, seq.contact)
    np.testing.assert_allclose(back.time, seq.time, atol=1e-9)
    assert back.captions == seq.captions and back.meta["object_spec"] == seq.meta["object_spec"]


def test_bad_message_errors_name_the_field(rng):
    seq = random_sequence(rng, num_frames=4)
    msg = conv.sequence_to_msg(seq)
    msg.frames[2].left.wrist.orientation.w = 5.0
    with pytest.raises(InvalidInput, match=r"sequence.frames\[2\].left.wrist"):
        conv.msg_to_sequence(msg)
    msg = conv.sequence_to_msg(seq)
    msg.frames[1].right.finger_axis_angle[7] = float("nan")
    with pytest.raises(InvalidInput, match=r"frames\[1\].right.finger_axis_angle"):
        conv.msg_to_sequence(msg)
    msg = conv.sequence_to_msg(seq)
    msg.frames = []
    with pytest.raises(InvalidInput, match="sequence.frames"):
        conv.msg_to_sequence(msg)
    msg = conv.sequence_to_msg(seq)
    msg.frames[3].time_from_start = msg.frames[2].time_from_start
    with pytest.raises(InvalidInput, match="time"):
        conv.msg_to_sequence(msg)


def test_duration_conversion():
    d = conv.seconds_to_duration(2.25)
    assert (d.sec, d.nanosec) == (2, 250_000_000)
    assert conv.duration_to_seconds(d) == 2.25
