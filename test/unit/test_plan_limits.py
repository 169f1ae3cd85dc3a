"""The plan node's goal limits and checks (hoigpt_ros.nodes.limits), without middleware."""

from __future__ import annotations

import json
import math
import tracemalloc
from types import SimpleNamespace as NS

import numpy as np
import pytest

from hoigpt_ros.core.errors import INVALID_INPUT, UNKNOWN_HAND, UNKNOWN_OBJECT, HOIError
from hoigpt_ros.cli.stress import hovering_plan
from hoigpt_ros.nodes import limits as lim
from hoigpt_ros.nodes.file_roots import FileRoots

pytestmark = pytest.mark.unit
CATALOGUE = lim.Catalogue(("allegro", "leap"), ("box", "mug"))
SIM = lim.Simulation(0.002, 0.3)


def frame(t: float = 0.0, keypoints: int = 0) -> NS:
    hand = NS(keypoints=[0] * keypoints)
    sec = math.floor(t)
    return NS(left=hand, right=NS(keypoints=[]),
              time_from_start=NS(sec=sec, nanosec=int(round((t - sec) * 1e9))))


def goal(frames: int = 10, fps: float = 30.0, **over) -> NS:
    seq = NS(frames=[frame(i / fps) for i in range(frames)], fps=fps, object_id="box",
             object_spec_json="", captions=[], header=NS(frame_id="world"))
    g = NS(robot_hand="allegro", side="right", text="", sequence=seq,
           object=NS(object_id="", scale=0.0, mesh=NS(vertices=[], triangles=[])))
    for key, value in over.items():
        target = g
        *path, last = key.split("__")
        for part in path:
            target = getattr(target, part)
        setattr(target, last, value)
    return g


def check(g, limits=lim.Limits(), roots=FileRoots(())):
    return lim.check_goal(g, limits, CATALOGUE, roots, SIM)


def refused(g, field, *words, code=INVALID_INPUT, **kwargs):
    with pytest.raises(HOIError) as info:
        check(g, **kwargs)
    assert info.value.code == code, info.value.message
    assert info.value.message.startswith(field + ":"), info.value.message
    for word in words:
        assert word in info.value.message, info.value.message
    assert len(info.value.message) <= lim.MAX_MESSAGE_CHARS + 40
    return info.value.message


def test_parameters_have_descriptions_ranges_and_valid_defaults():
    names = set(lim.parameter_names())
    assert names <= set(lim.PARAMETERS)
    for name, spec in lim.PARAMETERS.items():
        assert spec.description.endswith((".", ")")), name
        if isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool):
            assert spec.low is not None and spec.low <= spec.default <= spec.high, name
    for name in names:  # the limits cannot be raised at run time by any peer
        assert lim.PARAMETERS[name].read_only, name
    assert not lim.PARAMETERS["default_hand"].read_only
    defaults = lim.Limits.from_values({n: s.default for n, s in lim.PARAMETERS.items()})
    assert defaults == lim.Limits()
    with pytest.raises(HOIError, match="min_fps"):
        lim.Limits.from_values({"min_fps": 50.0, "max_fps": 10.0})


def test_a_valid_goal_is_summarised():
    summary = check(goal(31, 30.0))
    assert (summary.frames, summary.hand, summary.side) == (31, "allegro", "right")
    assert summary.duration_s == pytest.approx(1.0)
    assert summary.sim_steps == lim.estimate_sim_steps(31, 30.0, SIM) == 651
    assert summary.memory_mb == pytest.approx(lim.estimate_memory_mb(31, 651))
    defaulted = check(goal(robot_hand="", side=""))
    assert (defaulted.hand, defaulted.side) == ("allegro", "right")


@pytest.mark.parametrize("over, field, words", [
    ({"sequence__fps": 0.001}, "sequence.fps", ("min_fps", "0.001")),
    ({"sequence__fps": float("nan")}, "sequence.fps", ("finite",)),
    ({"sequence__fps": 1e6}, "sequence.fps", ("max_fps",)),
    ({"side": "middle"}, "side", ("right, left, both",)),
    ({"robot_hand": "x" * 300}, "robot_hand", ("max_string_length (256)", "300")),
    ({"text": "x" * 5000}, "text", ("max_text_length",)),
    ({"sequence__header__frame_id": "f" * (1 << 20)}, "sequence.header.frame_id",
     ("max_string_length",)),
    ({"sequence__captions": ["c"] * 17}, "sequence.captions", ("max_captions (16)",)),
    ({"object__scale": float("inf")}, "object.scale", ("finite",)),
    ({"object__scale": 10.0, "object__object_id": "box"}, "object.scale", ("[0.25, 4.0]",)),
    ({"object__mesh": NS(vertices=[1], triangles=[])}, "object.mesh",
     ("a mesh needs at least 3 and 1",)),
    ({"sequence__object_spec_json": "[" * 40 + "]" * 40}, "sequence.object_spec_json",
     ("max_json_depth (16)", "40")),
    ({"sequence__object_spec_json": "{"}, "sequence.object_spec_json", ("valid JSON",)),
    ({"sequence__object_spec_json": '{"kind": "procedural", "object_id": "box", '
      '"params": {"size_x": NaN}}'}, "sequence.object_spec_json", ("NaN",)),
    ({"sequence__object_spec_json": '{"kind": "procedural", "object_id": "box", '
      '"params": {"size_x": 1e300}}'}, "sequence.object_spec_json.params.size_x",
     ("1e+300",)),
    ({"sequence__object_spec_json": '{"kind": "mesh", "path": "/etc/passwd"}'},
     "sequence.object_spec_json.path", ("not an allowed file",)),
])
def test_bad_goals_name_the_field_and_the_limit(over, field, words):
    refused(goal(**over), field, *words)


def test_frame_counts_duration_and_steps_are_limited_before_work():
    refused(goal(1), "sequence.frames", "at least 2")
    refused(goal(1801), "sequence.frames", "max_frames (1800)", "1801")
    refused(goal(0), "sequence.frames", "text")
    assert check(goal(0, text="lift the box")).generate
    refused(goal(300, fps=2.0), "sequence", "max_duration_s (60)")
    tight = lim.Limits(max_sim_steps=1000)
    refused(goal(60), "sequence", "max_sim_steps (1000)", limits=tight)
    refused(goal(600), "sequence", "max_goal_memory_mb (100)",
            limits=lim.Limits(max_goal_memory_mb=100.0))
    refused(goal(100), "sequence", "max_message_mb", limits=lim.Limits(max_message_mb=0.05))
    late = goal(10)
    late.sequence.frames[-1] = frame(1e6)
    refused(late, "sequence.frames.time_from_start", "max_duration_s")
    bad_points = goal(5)
    bad_points.sequence.frames[2] = frame(2 / 30, keypoints=5)
    refused(bad_points, "sequence.frames.keypoints", "0 or 21")


def test_a_time_scaled_plan_is_checked_again_for_its_replay_length():
    from hoigpt_ros.robot.retarget.result import RetargetResult
    source = np.arange(61) / 30.0  # 2 s of sequence, slowed x20 for the velocity limits
    slowed = RetargetResult("allegro", "right", "dls", ["j0"], np.zeros((61, 1)),
                            np.zeros((61, 1)), 20 * source, np.zeros((61, 7)), np.zeros(61),
                            source_time=source)
    tight = lim.Limits(max_sim_steps=20000)
    assert check(goal(61), limits=tight).sim_steps == 1151  # the goal alone fits
    with pytest.raises(HOIError) as err:
        lim.check_plan_steps({"right": slowed}, tight, SIM)
    assert err.value.code == INVALID_INPUT and err.value.field == "sequence"
    assert "slowed x20.0" in err.value.message and "max_sim_steps (20000)" in err.value.message
    assert lim.check_plan_steps({"right": slowed}, lim.Limits(), SIM) == 20151


def test_unknown_names_have_their_codes():
    refused(goal(robot_hand="nohand"), "robot_hand", "allegro, leap", code=UNKNOWN_HAND)
    refused(goal(object__object_id="unicorn"), "object.object_id", code=UNKNOWN_OBJECT)
    refused(goal(sequence__object_id="unicorn"), "sequence.object_id", code=UNKNOWN_OBJECT)
    spec = json.dumps({"kind": "procedural", "object_id": "unicorn"})
    refused(goal(sequence__object_spec_json=spec), "sequence.object_spec_json.object_id",
            code=UNKNOWN_OBJECT)
    refused(goal(robot_hand="/etc/shadow"), "robot_hand", "not an allowed file")


def test_messages_quote_at_most_a_few_hundred_characters():
    huge = "\x1b" + "y" * (1 << 20)
    for g in (goal(side=huge), goal(robot_hand=huge[:200]), goal(object__object_id=huge[:200])):
        with pytest.raises(HOIError) as info:
            check(g)
        assert len(info.value.message) < 300
    assert len(lim.clip("z" * 10000)) < lim.MAX_MESSAGE_CHARS + 40
    assert lim.shown("q" * 1000).endswith("(1002 chars)")


def test_json_depth_ignores_brackets_in_strings():
    assert lim.json_depth('{"a": [1, {"b": "[[[["}]}') == 3
    assert lim.json_depth('"\\"[["') == 0
    assert lim.parse_json('{"x": [1]}', "f", lim.Limits()) == {"x": [1]}


def test_object_specs_are_checked_without_loading(tmp_path):
    roots = FileRoots.from_dirs([str(tmp_path)])
    mesh = tmp_path / "cup.obj"
    mesh.write_text("v 0 0 0\n")
    spec = lim.check_object_spec({"kind": "mesh", "path": str(mesh), "scale": 0.001}, "s",
                                 lim.Limits(), CATALOGUE, roots)
    assert spec["path"] == str(mesh.resolve())
    ok = {"kind": "procedural", "object_id": "box", "params": {"size": [0.1, 0.1, 0.1]}}
    assert lim.check_object_spec(ok, "s", lim.Limits(), CATALOGUE, roots) == ok
    for bad in ({"kind": "mesh", "path": str(mesh), "scale": float("nan")},
                {"kind": "procedural", "object_id": "box", "params": {"a": [1, [2]]}},
                {"kind": "procedural", "object_id": "box", "params": {"a": True}},
                {"kind": "mesh", "path": str(mesh), "recenter": "yes"}, [1], "box"):
        with pytest.raises(HOIError):
            lim.check_object_spec(bad, "s", lim.Limits(), CATALOGUE, roots)


@pytest.mark.parametrize("edit, field", [
    (lambda s: s.right.__setitem__((3, 0), 1e6), "sequence.frames.right.wrist"),
    (lambda s: s.object.__setitem__((2, 9), 100.0), "sequence.frames.object.articulation"),
    (lambda s: s.object.__setitem__((0, 2), -20.0), "sequence.frames.object.pose"),
    (lambda s: s.hand_scale.__setitem__(1, 1e30), "sequence.frames[0].right.scale"),
    (lambda s: s.hand_scale.__setitem__(0, 0.1), "sequence.frames[0].left.scale"),
    (lambda s: s.hand_shape.__setitem__((0, 3), np.nan), "sequence.frames[0].left.shape"),
])
def test_sequence_numbers_are_bounded(edit, field):
    seq = hovering_plan()
    lim.check_sequence(seq)
    edit(seq)
    with pytest.raises(HOIError) as info:
        lim.check_sequence(seq)
    assert info.value.message.startswith(field), info.value.message


def test_memory_estimate_covers_a_real_goal():
    from hoigpt_ros.runtime.facade import Runtime

    runtime, frames = Runtime(), 150
    seq = hovering_plan(frames)
    runtime.plan(hovering_plan(8), "allegro", "right")  # imports and caches outside the figure
    tracemalloc.start()
    try:
        runtime.plan(seq, "allegro", "right")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    steps = lim.estimate_sim_steps(frames, seq.fps, SIM)
    assert peak / 1e6 < lim.estimate_memory_mb(frames, steps) - lim.MB_FIXED / 2


def test_frame_ids_are_names():
    check(goal(sequence__header__frame_id="base_link/tool0"))
    for bad in ("\x1b[2J", "a b", "world\n", "é"):
        refused(goal(sequence__header__frame_id=bad), "sequence.header.frame_id", "frame name")
