"""Markers of an HOI sequence for RViz / Foxglove (pure numpy, then the messages)."""

import numpy as np
import pytest

from hoigpt_ros.core import objects
from hoigpt_ros.core.hand import NUM_KEYPOINTS
from hoigpt_ros.core.sequence import rest_sequence
from hoigpt_ros.nodes import markers as mk

pytestmark = pytest.mark.unit


def test_bones_join_every_keypoint_to_the_wrist_tree():
    assert mk.BONES.shape == (NUM_KEYPOINTS - 1, 2)
    children = set(mk.BONES[:, 1].tolist())
    assert children == set(range(1, NUM_KEYPOINTS))  # every point but the wrist has a parent
    assert all(p < c for p, c in mk.BONES)


@pytest.mark.parametrize("frames, count, expected", [
    (30, 5, [0, 7, 14, 22, 29]), (30, 1, [29]), (3, 10, [0, 1, 2]), (0, 5, []),
    (1, 3, [0])])
def test_frame_indices_spread_first_to_last(frames, count, expected):
    assert mk.frame_indices(frames, count) == expected


def _moved_sequence(object_id="mug"):
    seq = rest_sequence(30, object_id=object_id)
    seq.object[:, :3] = [0.3, -0.1, 0.0]
    seq.contact[-1, 1] = True
    return seq


def test_a_sequence_draws_hands_bones_and_the_object_mesh():
    seq = _moved_sequence()
    specs = mk.sequence_markers(seq, objects.get_object("mug"), frames=3)
    assert len(specs) == 3 * 5  # per frame: 2 x (keypoints, bones) + the object
    kinds = [s.kind for s in specs[:5]]
    assert kinds == ["SPHERE_LIST", "LINE_LIST", "SPHERE_LIST", "LINE_LIST", "TRIANGLE_LIST"]
    spheres, bones = specs[0], specs[1]
    assert spheres.points.shape == (NUM_KEYPOINTS, 3) and bones.points.shape == (40, 3)
    assert spheres.ns == "hoi/left_keypoints" and bones.ns == "hoi/left_bones"
    obj = specs[4]
    assert obj.points.shape[0] % 3 == 0 and obj.position == pytest.approx((0.3, -0.1, 0.0))
    assert obj.orientation == pytest.approx((0.0, 0.0, 0.0, 1.0))
    alphas = [s.color[3] for s in specs if s.ns == "hoi/object"]
    assert alphas[0] == pytest.approx(mk.MIN_ALPHA) and alphas[-1] == 1.0
    assert sorted(alphas) == alphas
    right_last = [s for s in specs if s.ns == "hoi/right_keypoints"][-1]
    right_first = [s for s in specs if s.ns == "hoi/right_keypoints"][0]
    assert right_last.color[0] >= right_first.color[0] and right_last.color[1] > \
        right_first.color[1]  # brighter in contact


def test_a_big_mesh_is_a_box_and_no_model_draws_the_points():
    seq = _moved_sequence("box")
    model = objects.get_object("box")
    box = mk.object_marker(model, seq.object[0], 1.0, "hoi", 0, max_triangles=0)
    lo, hi = model.bounding_box()
    assert box.kind == "CUBE" and box.scale == pytest.approx(tuple(hi - lo))
    assert box.position[2] == pytest.approx((lo[2] + hi[2]) / 2)
    assert mk.object_marker(None, seq.object[0], 1.0, "hoi", 0, 100) is None
    points = np.zeros((8, 3))
    cloud = mk.object_marker(None, seq.object[0], 1.0, "hoi", 0, 100, points)
    assert cloud.kind == "POINTS" and cloud.points.shape == (8, 3)


def test_marker_array_deletes_the_previous_result_first():
    pytest.importorskip("visualization_msgs", reason="ROS 2 messages missing")
    from visualization_msgs.msg import Marker

    specs = mk.sequence_markers(_moved_sequence(), objects.get_object("mug"), frames=2)
    array = mk.to_marker_array(specs, "world")
    first, rest = array.markers[0], array.markers[1:]
    assert first.action == Marker.DELETEALL and len(rest) == len(specs)
    assert {m.type for m in rest} == {Marker.SPHERE_LIST, Marker.LINE_LIST,
                                      Marker.TRIANGLE_LIST}
    assert all(m.header.frame_id == "world" for m in rest)
    assert len({(m.ns, m.id) for m in rest}) == len(rest)  # no marker replaces another
    assert len(rest[0].points) == NUM_KEYPOINTS and rest[0].scale.x > 0
