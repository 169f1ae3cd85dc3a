"""Action segmentation of observed HOI streams (hoigpt_ros.runtime.segmentation)."""

import numpy as np
import pytest

from hoigpt_ros.core import hand, objects
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.sequence import rest_sequence
from hoigpt_ros.data import procedural
from hoigpt_ros.runtime import segmentation as sg

pytestmark = pytest.mark.unit
TOLERANCE_S = 0.5  # a true boundary needs a predicted segment edge this close


@pytest.fixture(scope="module")
def corpus():
    out = {}
    for index in (8, 10, 11):
        seq = procedural.generate_sequence(index)
        out[index] = (seq, objects.object_from_spec(seq.meta["object_spec"]))
    return out


def true_boundaries(seq):
    return [s["start"] for s in seq.meta["segments"][1:]]


def edges(segments):
    return sorted({e for seg, _ in segments for e in (seg.start, seg.end)})


def assert_near(boundaries, found, fps):
    for b in boundaries:
        gap = min(abs(b - e) for e in found) / fps
        assert gap <= TOLERANCE_S, f"no edge near frame {b}: {found}"


@pytest.mark.parametrize("index", [8, 11])
def test_two_actions_split_near_the_true_boundary(corpus, index):
    seq, obj = corpus[index]
    segments = sg.segment_observations(sg.observations_from_sequence(seq), obj)
    assert len(segments) == len(seq.meta["segments"]) == 2
    assert_near(true_boundaries(seq), edges(segments), seq.fps)
    for segment, part in segments:
        assert part.num_frames == segment.num_frames >= 0.5 * seq.fps
        assert part.object_points is not None and part.meta["object_spec"]
        np.testing.assert_allclose(part.left, seq.left[segment.start:segment.end], atol=1e-6)


def test_three_actions_every_boundary_found(corpus):
    seq, obj = corpus[10]
    segments = sg.segment_observations(sg.observations_from_sequence(seq), obj)
    assert 3 <= len(segments) <= 4  # "hand over" holds still midway (module docstring)
    assert_near(true_boundaries(seq), edges(segments), seq.fps)
    ends = [seg.end for seg, _ in segments]
    assert ends == sorted(ends) and all(seg.hands == "right" for seg, _ in segments)


def test_polling_every_frame_gives_the_same_segments(corpus):
    seq, obj = corpus[11]
    stream = sg.StreamSegmenter(obj=obj)
    found = []
    for obs in sg.observations_from_sequence(seq):
        stream.push(obs)
        found += stream.poll()
    found += stream.flush()
    offline = sg.segment_observations(sg.observations_from_sequence(seq), obj)
    assert [(s.start, s.end) for s, _ in found] == [(s.start, s.end) for s, _ in offline]


def test_keypoint_hands_are_fitted_and_segmented(corpus):
    seq, obj = corpus[11]
    observed = sg.observations_from_sequence(seq, keypoints=("left", "right"))
    for obs in observed:
        obs.contact[:] = False  # contact must come from the keypoints' distances
        obs.left, obs.right = np.zeros(99), np.zeros(99)  # only keypoints are given
    segments = sg.segment_observations(observed, obj)
    assert len(segments) == 2
    assert_near(true_boundaries(seq), edges(segments), seq.fps)
    segment, part = segments[1]
    truth = hand.hand_fk_from_feature(seq.left[segment.start:segment.end].astype(float),
                                      "left").keypoints
    fitted = hand.hand_fk_from_feature(part.left.astype(float), "left").keypoints
    assert np.abs(np.asarray(fitted) - np.asarray(truth)).max() < 0.005
    assert part.contact[:, 0].any() and segment.hands == "left"


def test_idle_stream_gives_no_segment():
    seq = rest_sequence(300, object_id="box")
    rng = np.random.default_rng(0)
    seq.left[:, :3] = [-0.24, 0.0, 0.05] + rng.normal(0, 1e-4, (300, 3))  # tracker jitter
    seq.right[:, :3] = [0.24, 0.0, 0.05]
    seq.object[:, :3] = [0.0, 0.3, 0.0]
    obj = objects.get_object("box")
    assert sg.segment_observations(sg.observations_from_sequence(seq), obj) == []


def test_window_is_bounded_and_time_must_increase():
    config = sg.SegmentationConfig(window_s=12.0)
    stream = sg.StreamSegmenter(config)
    obs = sg.observations_from_sequence(rest_sequence(2))[0]
    for t in range(3000):
        stream.push(sg.Observation(t / 30.0, obs.left, obs.right, obs.object))
    assert len(stream) == 12 * 30 + 1
    assert stream.poll() == []
    with pytest.raises(InvalidInput) as err:
        stream.push(sg.Observation(1.0, obs.left, obs.right, obs.object))
    assert err.value.field == "time_from_start"


def test_long_motion_is_cut_at_max_segment(corpus):
    seq, obj = corpus[10]
    config = sg.SegmentationConfig(max_segment_s=1.5, window_s=10.0)
    segments = sg.segment_observations(sg.observations_from_sequence(seq), obj, config)
    assert all(seg.num_frames < 1.5 * seq.fps for seg, _ in segments)
    assert len(segments) >= 5


def test_config_checks_name_the_parameter():
    with pytest.raises(InvalidInput) as err:
        sg.SegmentationConfig.from_values({"min_segment_s": 5.0, "max_segment_s": 2.0})
    assert err.value.field == "min_segment_s"
    with pytest.raises(InvalidInput) as err:
        sg.SegmentationConfig.from_values({"window_s": 5.0})
    assert err.value.field == "window_s"
