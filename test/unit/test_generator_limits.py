"""The generator's request checks and its parameter file (messages only, no middleware)."""

import json
import math

import numpy as np
import pytest
import yaml

pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from hoigpt_msgs.action import CompleteHOI, GenerateHOI  # noqa: E402
from hoigpt_msgs.srv import CaptionHOI  # noqa: E402
from hoigpt_ros.client import HOIClient  # noqa: E402
from hoigpt_ros.core.errors import INVALID_INPUT, UNKNOWN_OBJECT, HOIError  # noqa: E402
from hoigpt_ros.core.sequence import rest_sequence  # noqa: E402
from hoigpt_ros.nodes import generator_limits as gl  # noqa: E402
from hoigpt_ros.nodes import limits as lim  # noqa: E402
from hoigpt_ros.nodes.conversions import sequence_to_msg  # noqa: E402
from hoigpt_ros.nodes.file_roots import FileRoots  # noqa: E402
from hoigpt_ros.resources import share_path  # noqa: E402

pytestmark = pytest.mark.unit
LIMITS = gl.GeneratorLimits(max_complete_frames=384)
CATALOGUE = lim.Catalogue((), ("box", "mug"))


def test_the_parameter_file_matches_the_declared_defaults():
    with open(share_path("config", "generator_node.yaml")) as fh:
        params = yaml.safe_load(fh)["hoigpt_generator"]["ros__parameters"]
    expected = {name: spec.default for name, spec in gl.PARAMETERS.items()
                if not isinstance(spec.default, list)}  # string arrays stay commented out
    assert params == expected
    for name, value in params.items():
        assert type(value) is type(gl.PARAMETERS[name].default), name
    for name, spec in gl.PARAMETERS.items():
        assert spec.description.endswith((".", ")")), name
        if spec.low is not None:
            assert spec.low <= spec.default <= spec.high, name


def test_limits_defaults_are_the_parameters():
    limits = gl.GeneratorLimits.from_values({k: s.default for k, s in gl.PARAMETERS.items()})
    assert limits.max_text_length == 1000 and limits.max_duration_s == 20.0
    assert set(limits.shown()) <= set(gl.PARAMETERS) and "max_samples" in limits.shown()


def _goal(**fields):
    fields.setdefault("text", "pick up the mug")
    fields.setdefault("object_id", "mug")
    return HOIClient.make_generate_goal(**fields)


def test_a_valid_goal_becomes_a_request():
    req = gl.check_generate(_goal(duration=2.0, num_samples=0, temperature=0.0, seed=7),
                            LIMITS, CATALOGUE, 0.8)
    assert req.text == "pick up the mug" and req.obj.object_id == "mug"
    assert req.duration == pytest.approx(2.0) and req.num_samples == 1
    assert req.temperature == 0.8 and req.seed == 7
    assert gl.check_generate(_goal(), LIMITS, CATALOGUE).duration is None  # model decides
    stated = gl.check_generate(_goal(text="lift the mug for 10 seconds"), LIMITS, CATALOGUE)
    assert stated.duration is None  # the runtime reads the text's 10 s (bounded here)
    assert req.candidates == 1  # 0: the node's default_candidates
    assert gl.check_generate(_goal(), LIMITS, CATALOGUE, 1.0, 4).candidates == 4
    assert gl.check_generate(_goal(candidates=3), LIMITS, CATALOGUE, 1.0, 4).candidates == 3
    assert req.hands is None  # "": read from the text
    assert gl.check_generate(_goal(hands="left"), LIMITS, CATALOGUE).hands == "left"


@pytest.mark.parametrize("fields, code, field", [
    (dict(text=""), INVALID_INPUT, "text"),
    (dict(text=" \n\t "), INVALID_INPUT, "text"),
    (dict(text="a" * 100000), INVALID_INPUT, "text"),
    (dict(object_id="unicorn"), UNKNOWN_OBJECT, "object.object_id"),
    (dict(object_id=""), UNKNOWN_OBJECT, "object.object_id"),
    (dict(object_id="x" * 1000), INVALID_INPUT, "object.object_id"),
    (dict(duration=math.nan), INVALID_INPUT, "duration"),
    (dict(duration=math.inf), INVALID_INPUT, "duration"),
    (dict(duration=-1.0), INVALID_INPUT, "duration"),
    (dict(duration=0.01), INVALID_INPUT, "duration"),
    (dict(duration=21.0), INVALID_INPUT, "duration"),
    (dict(text="lift the mug for 30 seconds"), INVALID_INPUT, "text"),  # over max_duration_s
    (dict(temperature=math.nan), INVALID_INPUT, "temperature"),
    (dict(temperature=-0.5), INVALID_INPUT, "temperature"),
    (dict(temperature=5.0), INVALID_INPUT, "temperature"),
    (dict(num_samples=5), INVALID_INPUT, "num_samples"),
    (dict(candidates=9), INVALID_INPUT, "candidates"),
    (dict(hands="third"), INVALID_INPUT, "hands"),
    (dict(hands="x" * 100000), INVALID_INPUT, "hands"),
    (dict(scale=math.nan), INVALID_INPUT, "object.scale"),
    (dict(scale=100.0), INVALID_INPUT, "object.scale"),
])
def test_malformed_goals_name_the_field(fields, code, field):
    with pytest.raises(HOIError) as err:
        gl.check_generate(_goal(**fields), LIMITS, CATALOGUE)
    assert err.value.code == code and err.value.field == field, err.value.message
    assert len(err.value.message) < 400


def _cube():
    vertices = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.1) for z in (0, 0.1)])
    return vertices, [[0, 1, 2], [1, 3, 2], [4, 6, 5], [5, 6, 7]]


def test_an_inline_mesh_is_checked_before_conversion():
    vertices, triangles = _cube()
    req = gl.check_generate(_goal(object_id="", mesh=(vertices, triangles)), LIMITS,
                            CATALOGUE)
    assert req.obj.vertices.shape == (8, 3) and req.obj.triangles.shape == (4, 3)
    small = gl.GeneratorLimits(max_mesh_triangles=3, max_mesh_vertices=8)
    cases = {
        "both": (dict(mesh=(vertices, triangles)), LIMITS, "object"),
        "no triangles": (dict(object_id="", mesh=(vertices, [])), LIMITS, "object.mesh"),
        "too many": (dict(object_id="", mesh=(vertices, triangles)), small,
                     "object.mesh.triangles"),
        "bad index": (dict(object_id="", mesh=(vertices, [[0, 1, 99]])), LIMITS,
                      "object.mesh.triangles"),
        "NaN": (dict(object_id="", mesh=(vertices * np.nan, triangles)), LIMITS,
                "object.mesh.vertices"),
        "far": (dict(object_id="", mesh=(vertices + 1e3, triangles)), LIMITS,
                "object.mesh.vertices"),
    }
    for name, (fields, limits, field) in cases.items():
        with pytest.raises(HOIError) as err:
            gl.check_generate(_goal(**fields), limits, CATALOGUE)
        assert err.value.code == INVALID_INPUT and err.value.field == field, name


def _partial(frames=40, **spec):
    msg = sequence_to_msg(rest_sequence(frames, object_id="mug"))
    if spec:
        msg.object_spec_json = json.dumps(spec)
    return msg


def test_completion_goals(tmp_path):
    roots = FileRoots.from_dirs([str(tmp_path)])
    goal = CompleteHOI.Goal(partial=_partial(), mode=CompleteHOI.Goal.MODE_INTERPOLATE,
                            text="  fill  it ")
    req = gl.check_complete(goal, LIMITS, CATALOGUE, roots)
    assert req.mode == "interpolate" and req.text == "fill it"
    assert req.sequence.num_frames == 40
    bad = {
        "mode": CompleteHOI.Goal(partial=_partial(), mode=3),
        "frame_known": CompleteHOI.Goal(partial=_partial(), frame_known=[True] * 3),
        "duration": CompleteHOI.Goal(partial=_partial(), duration=10.0),
        "partial.frames": CompleteHOI.Goal(partial=_partial(400)),
        "partial.object_spec_json.path": CompleteHOI.Goal(
            partial=_partial(kind="mesh", path="/etc/hostname")),
    }
    for field, goal in bad.items():
        with pytest.raises(HOIError) as err:
            gl.check_complete(goal, LIMITS, CATALOGUE, roots)
        assert err.value.code == INVALID_INPUT and err.value.field == field, err.value.message
    unknown = _partial()
    unknown.object_id = "unicorn"
    with pytest.raises(HOIError) as err:
        gl.check_complete(CompleteHOI.Goal(partial=unknown), LIMITS, CATALOGUE, roots)
    assert err.value.code == UNKNOWN_OBJECT


def test_a_mesh_under_the_roots_is_made_real(tmp_path):
    import trimesh

    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(tmp_path / "cube.ply")
    roots = FileRoots.from_dirs([str(tmp_path)])
    request = CaptionHOI.Request(sequence=_partial(kind="mesh", path=str(
        tmp_path / "sub" / ".." / "cube.ply")), num_captions=0)
    seq, wanted = gl.check_caption(request, LIMITS, CATALOGUE, roots)
    assert wanted == 1 and seq.meta["object_spec"]["path"] == str(tmp_path / "cube.ply")
    with pytest.raises(HOIError, match="num_captions"):
        gl.check_caption(CaptionHOI.Request(sequence=_partial(), num_captions=1000), LIMITS,
                         CATALOGUE, roots)
    with pytest.raises(HOIError, match="has no frames"):
        gl.check_caption(CaptionHOI.Request(), LIMITS, CATALOGUE, roots)


def test_generate_goal_defaults():
    goal = GenerateHOI.Goal()
    assert goal.num_samples == 0 and goal.temperature == 0.0 and goal.duration == 0.0


def test_frame_known_other_than_what_the_model_keeps_is_refused():
    kept = [True] * 8 + [False] * 24 + [True] * 8
    gl._check_frame_known(list(kept), kept, "interpolate")  # exactly the model's: fine
    with pytest.raises(HOIError, match="keeps frames 0-7, 32-39 of 40") as err:
        gl._check_frame_known([False] * 40, kept, "interpolate")
    assert err.value.field == "frame_known"
    with pytest.raises(HOIError, match="must be empty for hands"):
        gl._check_frame_known([True] * 40, [False] * 40, "hands")


def test_caption_requests_for_several_or_sampled_captions_are_refused():
    for fields, name in (({"num_captions": 2}, "num_captions"), ({"sample": True}, "sample")):
        with pytest.raises(HOIError, match="greedy") as err:
            gl.check_caption_options(CaptionHOI.Request(**fields))
        assert err.value.field == name
    gl.check_caption_options(CaptionHOI.Request(num_captions=1))
