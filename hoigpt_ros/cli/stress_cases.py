"""The goals ``hoigpt bench stress`` sends: valid plans and the malformed-goal catalogue.

:func:`hovering_plan` and :func:`valid_goal` make a plan and a goal the gate passes,
:func:`plan_through_table` one it refuses; :func:`malformed_goals` lists, per class
(frames, frame rate, numbers, strings, files, JSON, objects, hands), every edit of a
valid goal that the plan node must reject.
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, List, Tuple

import numpy as np

BIG = 1 << 20  # a 1 MiB string


def hovering_plan(frames: int = 30):
    """Make a plan that touches nothing: the box rests, the right hand hovers 25 cm up."""
    from ..core.sequence import rest_sequence

    seq = rest_sequence(frames, object_id="box")
    seq.right[:, 0:3] = [0.0, -0.05, 0.25]
    seq.right[:, 0] += np.linspace(0.0, 0.03, frames)
    seq.left[:, 0:3] = [0.0, 0.4, 0.25]
    return seq


def plan_through_table(frames: int = 30):
    """Make the right hand sweep down through the table and the box (the gate refuses it)."""
    from ..core import rotations as rot

    seq = hovering_plan(frames)
    seq.right[:, 0:3] = np.stack([np.full(frames, -0.05), np.zeros(frames),
                                  np.linspace(0.15, -0.05, frames)], axis=1)
    seq.right[:, 3:9] = rot.matrix_to_rotation_6d(rot.axis_angle_to_matrix(
        np.array([0.0, np.pi / 2, 0.0])))
    return seq


def valid_goal(frames: int = 10, dry_run: bool = True):
    """Make a small goal that the gate passes (hovering hand, the allegro hand, right side)."""
    from hoigpt_msgs.action import ExecuteHOI

    from ..nodes.conversions import sequence_to_msg

    return ExecuteHOI.Goal(robot_hand="allegro", side="right", dry_run=dry_run,
                           sequence=sequence_to_msg(hovering_plan(frames)))


# ------------------------------------------------------------ malformed goals
Edit = Callable[[Any], None]


def _frame_field(attr: str, value: Any, frame: int = -1) -> Edit:
    def edit(goal: Any) -> None:
        target = goal.sequence.frames[frame]
        *path, last = attr.split(".")
        for part in path:
            target = getattr(target, part)
        setattr(target, last, value)
    return edit


def _set(path: str, value: Any) -> Edit:
    def edit(goal: Any) -> None:
        target = goal
        *parts, last = path.split(".")
        for part in parts:
            target = getattr(target, part)
        setattr(target, last, value)
    return edit


def _frames(count: int) -> Edit:
    def edit(goal: Any) -> None:
        frames = list(goal.sequence.frames)
        if count <= len(frames):
            goal.sequence.frames = frames[:count]
            return
        from ..nodes.conversions import sequence_to_msg

        goal.sequence = sequence_to_msg(hovering_plan(count))
    return edit


def _spec(text: str) -> Edit:
    return _set("sequence.object_spec_json", text)


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def _time_from_start(sec: int, frame: int = -1) -> Edit:
    from builtin_interfaces.msg import Duration

    return _frame_field("time_from_start", Duration(sec=sec, nanosec=0), frame)


def _keypoints(count: int) -> Edit:
    from geometry_msgs.msg import Point

    return _frame_field("right.keypoints", [Point() for _ in range(count)], 0)


def _scale_edit(value: float) -> Edit:
    def edit(goal: Any) -> None:
        goal.object.object_id = "box"
        goal.object.scale = value
    return edit


def _mesh_object(goal: Any) -> None:
    from geometry_msgs.msg import Point
    from shape_msgs.msg import MeshTriangle

    goal.object.mesh.vertices = [Point(x=0.0), Point(x=1.0), Point(y=1.0)]
    goal.object.mesh.triangles = [MeshTriangle(vertex_indices=[0, 1, 2])]


def _no_frames_no_text(goal: Any) -> None:
    goal.sequence.frames = []
    goal.text = ""


def _big_text_no_frames(goal: Any) -> None:
    goal.sequence.frames = []
    goal.text = "x" * BIG


def _file_cases(work_dir: str) -> List[Tuple[str, str]]:
    """Hand YAML / mesh names a hostile client might send (files made in ``work_dir``)."""
    binary = os.path.join(work_dir, "binary.yaml")
    with open(binary, "wb") as fh:
        fh.write(bytes(range(256)) * 64)
    listing = os.path.join(work_dir, "list.yaml")
    with open(listing, "w") as fh:
        fh.write("- 1\n- 2\n")
    deep = os.path.join(work_dir, "deep.yaml")
    with open(deep, "w") as fh:
        fh.write("[" * 5000 + "]" * 5000 + "\n")
    escape = os.path.join(work_dir, "escape.yaml")
    with open(escape, "w") as fh:
        fh.write("name: escape\nurdf: /etc/passwd\nbase_link: a\nfingertips: [a]\n"
                 "keypoint_links: {index_tip: a}\n")
    missing_urdf = os.path.join(work_dir, "missing_urdf.yaml")
    with open(missing_urdf, "w") as fh:
        fh.write("name: m\nurdf: {right: nothere.urdf, left: nothere.urdf}\nbase_link: a\n"
                 "fingertips: [a]\nkeypoint_links: {index_tip: a}\n")
    mesh = os.path.join(work_dir, "flat.obj")
    with open(mesh, "w") as fh:
        fh.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    link = os.path.join(work_dir, "link.yaml")
    if not os.path.lexists(link):
        os.symlink("/etc/passwd", link)
    hands = ["/etc/shadow", "/etc/passwd", "/nonexistent/hand.yaml", "/dev/zero",
             "/proc/self/environ", "../../../../../etc/hostname", "~/.bashrc",
             "/etc/hosts.yaml", binary, listing, deep, escape, missing_urdf, link, "/", "/tmp",
             "a" * 300 + ".yaml", "package://other_pkg/x.yaml",
             "package://hoigpt_ros/../../etc/passwd"]
    meshes = ["/etc/passwd", "/nonexistent.obj", "/dev/zero", mesh, binary,
              "/proc/self/cmdline", os.path.join(work_dir, "..", "x.obj")]
    return [(h, "robot_hand") for h in hands] + [
        (json.dumps({"kind": "mesh", "object_id": "m", "path": p}), "mesh") for p in meshes]


def malformed_goals(work_dir: str) -> List[Tuple[str, str, Edit]]:
    """(class, label, edit of a valid goal) for every bad input the node must refuse."""
    nan, inf = float("nan"), float("inf")
    cases: List[Tuple[str, str, Edit]] = []

    def add(cls: str, label: str, edit: Edit) -> None:
        cases.append((cls, label, edit))

    # frames
    add("frames", "no frames, no text", _no_frames_no_text)
    add("frames", "one frame", _frames(1))
    add("frames", "max_frames + 1", _frames(1801))
    add("frames", "5000 frames", _frames(5000))
    for count in (1, 5, 22, 100):
        add("frames", f"{count} keypoints", _keypoints(count))
    for sec in (-5, 10 ** 6, 2 ** 31 - 1):
        add("frames", f"last time_from_start {sec} s", _time_from_start(sec))
    add("frames", "time_from_start repeated", _time_from_start(0, 1))
    # frame rate
    for fps in (0.0, -1.0, -30.0, nan, inf, -inf, 1e-9, 1e-4, 0.001, 0.01, 0.5, 1e4, 1e6,
                3.4e38, 1e-45):
        add("fps", f"fps {fps:g}", _set("sequence.fps", fps))
    # numbers in frames
    attrs = ("right.wrist.position.x", "right.wrist.position.z", "left.wrist.position.y",
             "right.wrist.orientation.w", "left.wrist.orientation.x",
             "object.pose.position.y", "object.pose.position.z", "object.pose.orientation.x",
             "object.articulation", "right.scale", "left.scale")
    for value in (nan, inf, -inf, 1e30, -1e30, 3.4e38):
        for attr in attrs:
            add("numbers", f"{attr} = {value:g}", _frame_field(attr, value, 0))
    for attr in attrs:
        add("numbers", f"frame 5 {attr} = nan", _frame_field(attr, nan, 5))
    for value in (-1.0, 1e-30, 100.0):
        add("numbers", f"right.scale = {value:g}", _frame_field("right.scale", value, 0))
    add("numbers", "zero quaternion", _zero_quaternion)
    add("numbers", "finger axis-angle NaN", _finger_value(nan))
    add("numbers", "finger axis-angle inf", _finger_value(inf))
    add("numbers", "shape NaN", _shape_value(nan))
    add("numbers", "shape 1e30", _shape_value(1e30))
    for value in (nan, inf, -1.0, 1e30, 100.0, 0.01):
        add("numbers", f"object.scale = {value:g}", _scale_edit(value))
    # strings
    for path in ("robot_hand", "side", "object.object_id", "sequence.object_id",
                 "sequence.header.frame_id"):
        add("strings", f"1 MiB {path}", _set(path, "x" * BIG))
        add("strings", f"control characters in {path}", _set(path, "\x1b[2J\x00\n" * 40))
    add("strings", "1 MiB text without frames", _big_text_no_frames)
    add("strings", "1 MiB caption", _set("sequence.captions", ["c" * BIG]))
    add("strings", "10000 captions", _set("sequence.captions", ["c"] * 10000))
    add("strings", "1 MiB object_spec_json", _spec(" " * BIG + "{}"))
    for side in ("middle", "RIGHT", " right", "left,right", "\u202eright"):
        add("strings", f"side {side!r}", _set("side", side))
    # files
    for name, kind in _file_cases(work_dir):
        if kind == "robot_hand":
            add("files", f"robot_hand {name[:40]}", _set("robot_hand", name))
        else:
            add("files", f"mesh spec {json.loads(name)['path'][-30:]}", _spec(name))
    # JSON specs
    specs = ["{", "[1, 2", "nul", "NaN", "[]", "3", '"box"', "null", "{}", '{"kind": 5}',
             '{"kind": "procedural"}', '{"kind": "procedural", "object_id": "unicorn"}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": NaN}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": Infinity}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": 1e300}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": "big"}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": [1, [2]]}}',
             '{"kind": "procedural", "object_id": "box", "params": {"nope": 1}}',
             '{"kind": "procedural", "object_id": "box", "params": [1]}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": -1}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": 0}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": true}}',
             '{"kind": "mesh"}', '{"kind": "mesh", "path": 5}',
             '{"kind": "mesh", "path": "x.obj", "scale": NaN}', '{"kind": "other"}',
             _nested(30), _nested(1000), _nested(100000),
             '{"a":' * 5000 + "1" + "}" * 5000, '"\\ud800"',
             json.dumps({"kind": "procedural", "object_id": "box",
                         "params": {f"p{i}": 1 for i in range(1000)}})]
    for text in specs:
        add("json", f"object_spec_json {text[:30]!r}", _spec(text))
    # objects
    for object_id in ("unicorn", "", "BOX", "box ", "../box"):
        if object_id:
            add("objects", f"object.object_id {object_id!r}",
                _set("object.object_id", object_id))
        add("objects", f"sequence.object_id {object_id!r} (no spec)",
            _set("sequence.object_id", object_id or "x" * 100))
    add("objects", "mesh in ObjectSpec", _mesh_object)
    # hands
    for hand in ("nohand", "ALLEGRO", "allegro ", "allegro.yaml", "shadow_right", "-1",
                 "allegro;rm -rf /", "%s%s%s", "{hand}"):
        add("hands", f"robot_hand {hand!r}", _set("robot_hand", hand))
    return cases


def _zero_quaternion(goal: Any) -> None:
    o = goal.sequence.frames[0].right.wrist.orientation
    o.x = o.y = o.z = o.w = 0.0


def _finger_value(value: float) -> Edit:
    def edit(goal: Any) -> None:
        goal.sequence.frames[0].right.finger_axis_angle[3] = value
    return edit


def _shape_value(value: float) -> Edit:
    def edit(goal: Any) -> None:
        goal.sequence.frames[0].left.shape[0] = value
    return edit


__all__ = ["hovering_plan", "plan_through_table", "valid_goal", "malformed_goals", "Edit",
           "BIG"]
