"""Hand frames, strict hand YAMLs, mesh errors, derived scaling and ``hoigpt hand check``."""

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
import trimesh
import yaml

from hoigpt_ros.cli import main
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.robot import mujoco_scene as ms
from hoigpt_ros.robot.hand_check import (WRIST_LINK, check_frame, derived_scaling,
                                         human_rest_tips)
from hoigpt_ros.robot.hand_fixtures import KINDS, write_third_party_hand
from hoigpt_ros.robot.hands import load_hand
from hoigpt_ros.robot.retarget_kinematics import resolve_mesh_path

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("private_cache")]
SHIPPED = ("allegro", "inspire", "leap", "shadow")


def _with(yaml_path, out_path, **keys):
    """A copy of a hand YAML with ``keys`` set (its URDF paths made absolute)."""
    data = yaml.safe_load(yaml_path.read_text())
    data["urdf"] = {side: str(yaml_path.parent / rel) for side, rel in data["urdf"].items()}
    data.update(keys)
    out_path.write_text(yaml.safe_dump(data))
    return str(out_path)


def _zero_tips(hand):
    return hand.fingertip_positions(hand.clip(np.zeros(hand.num_joints))[None])[0]


# ------------------------------------------------------------------------ frame check
@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("side", ("right", "left"))
def test_shipped_hands_match_the_convention(name, side):
    hand = load_hand(name, side)
    assert hand.frame_check.ok, hand.frame_check.lines()
    assert hand.scaling_source == "yaml" and hand.urdf_path == hand.source_urdf_path


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_refusal_names_a_fix_that_works(third_party_hands, tmp_path, kind):
    with pytest.raises(InvalidInput) as err:
        load_hand(str(third_party_hands[kind]), "right")
    assert err.value.field == "base_frame"
    assert "fingers point along +z" in str(err.value) and "add `base_frame: {rpy: [" in str(
        err.value)
    fix = load_hand(str(third_party_hands[kind]), "right", check_frame=False).frame_check.fix
    fixed = _with(third_party_hands[kind], tmp_path / "fixed.yaml", base_frame=fix)
    for side in ("right", "left"):
        hand = load_hand(fixed, side)
        shipped = load_hand(KINDS[kind].source, side)
        # the fixed hand's zero pose is the shipped hand's, fingertip for fingertip
        assert np.allclose(_zero_tips(hand), _zero_tips(shipped), atol=1e-6)
        assert hand.base_link == WRIST_LINK and hand.urdf_path != hand.source_urdf_path


def test_allegro_like_fix_is_the_quarter_turn(third_party_hands):
    check = load_hand(str(third_party_hands["allegro_like"]), "right",
                      check_frame=False).frame_check
    assert check.fix == {"rpy": [0.0, -1.5708, 0.0]}
    assert "fix: base_frame: {rpy: [0, -1.5708, 0]}" in check.lines()


def test_base_frame_as_a_link_and_per_side(third_party_hands, tmp_path):
    src = third_party_hands["allegro_like"]
    urdf = ET.parse(src.parent / "allegro_like_right.urdf").getroot()
    ET.SubElement(urdf, "link", name="wrist_mount")
    joint = ET.SubElement(urdf, "joint", name="mount", type="fixed")
    ET.SubElement(joint, "parent", link="palm")
    ET.SubElement(joint, "child", link="wrist_mount")
    ET.SubElement(joint, "origin", rpy="0 -1.5708 0", xyz="0 0 0")
    (src.parent / "mounted_right.urdf").write_text(ET.tostring(urdf, encoding="unicode"))
    data = yaml.safe_load(src.read_text())
    data["urdf"]["right"] = "mounted_right.urdf"
    data["base_frame"] = {"right": {"link": "wrist_mount"}}
    path = src.parent / "mounted.yaml"
    path.write_text(yaml.safe_dump(data))
    hand = load_hand(str(path), "right")
    assert np.allclose(_zero_tips(hand), _zero_tips(load_hand("allegro", "right")), atol=1e-4)
    with pytest.raises(InvalidInput, match="base_frame"):  # no frame given for the left
        load_hand(str(path), "left")
    data["base_frame"] = {"link": "link_1.0"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InvalidInput, match="moves with joint"):
        load_hand(str(path), "right")


@pytest.mark.parametrize("frame, match", [
    ({"rpy": [0, 1]}, "base_frame.rpy must be 3 numbers"),
    ({"rotation": [0, 0, 0]}, "unknown key 'rotation' in base_frame"),
    ({"link": "palm", "rpy": [0, 0, 0]}, "either link or xyz/rpy"),
    ({"link": "no_such_link"}, "'no_such_link' not in"),
    ([0, 0, 0], "base_frame must be a mapping"),
])
def test_bad_base_frames_are_named(third_party_hands, tmp_path, frame, match):
    path = _with(third_party_hands["leap_like"], tmp_path / "bad.yaml", base_frame=frame)
    with pytest.raises(InvalidInput, match=match):
        load_hand(path, "right")


def test_other_sides_urdf_is_refused_without_a_rotation(tmp_path):
    data = yaml.safe_load(open(load_hand("allegro").yaml_path).read())
    left = load_hand("allegro", "left").urdf_path
    data["urdf"] = {"right": left, "left": left}
    path = tmp_path / "swapped.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InvalidInput, match="is this the left hand's URDF") as err:
        load_hand(str(path), "right")
    assert "add `base_frame" not in str(err.value)
    assert load_hand(str(path), "left").frame_check.ok


def test_palm_facing_the_wrong_way_gets_a_half_turn(third_party_hands, tmp_path):
    hand = load_hand(str(_with(third_party_hands["allegro_like"], tmp_path / "h.yaml",
                               base_frame={"rpy": [np.pi, -np.pi / 2, 0]})), "right",
                     check_frame=False)
    assert not hand.frame_check.ok
    fixed = _with(third_party_hands["allegro_like"], tmp_path / "fixed.yaml",
                  base_frame=hand.frame_check.fix)
    assert load_hand(fixed, "right").frame_check.ok


# ----------------------------------------------------------------- strict YAML, meshes
def test_misspelt_key_is_an_error_naming_the_valid_ones(third_party_hands, tmp_path):
    path = _with(third_party_hands["leap_like"], tmp_path / "typo.yaml", scalling=1.2)
    with pytest.raises(InvalidInput) as err:
        load_hand(path, "right", check_frame=False)
    text = str(err.value)
    assert "unknown key 'scalling'" in text and "did you mean 'scaling'" in text
    assert "base_frame" in text and "finger_bases" in text and err.value.field == "scalling"


@pytest.mark.parametrize("name, text", [
    ("hand.urdf", '<?xml version="1.0"?>\n<robot name="x"><link name="a"/></robot>\n'),
    ("hand.yaml", '<robot name="x"><link name="a"/></robot>\n'),
])
def test_urdf_where_a_yaml_belongs_says_so(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InvalidInput, match="is a URDF, not a hand YAML; pass the hand YAML "
                       r"that points at it \(see docs/bring_your_own_hand.md\)"):
        load_hand(str(path))


def _copy_hand(kind, tmp_path, with_base_frame=True):
    return write_third_party_hand(kind, tmp_path, with_base_frame)


def test_missing_and_dae_collision_meshes_name_the_file(tmp_path):
    yaml_path = _copy_hand("leap_like", tmp_path)
    mesh = yaml_path.parent / "meshes" / "right" / "if_md_collision.stl"
    mesh.unlink()
    with pytest.raises(InvalidInput, match=f"mesh file not found: {mesh}"):
        load_hand(str(yaml_path), "right")
    urdf = yaml_path.parent / "leap_like_right.urdf"
    urdf.write_text(urdf.read_text().replace("if_md_collision.stl", "if_md_collision.dae"))
    mesh.with_suffix(".dae").write_text("<COLLADA/>")
    with pytest.raises(InvalidInput, match="MuJoCo cannot read .dae meshes: .*if_md_collision"):
        load_hand(str(yaml_path), "right")


def test_dae_visual_mesh_only_costs_the_render(tmp_path):
    yaml_path = _copy_hand("inspire_like", tmp_path)
    urdf = yaml_path.parent / "inspire_like_right.urdf"
    text = urdf.read_text()
    urdf.write_text(text.replace("index_intermediate_visual.obj", "index_intermediate.dae"))
    (yaml_path.parent / "meshes" / "right" / "index_intermediate.dae").write_text("<COLLADA/>")
    hand = load_hand(str(yaml_path), "right")
    assert len(hand.visual_problems) == 1
    assert "MuJoCo cannot read .dae meshes" in hand.visual_problems[0]
    scene = ms.build_scene([ms.describe_hand(hand, "right")], None,
                           ms.SceneOptions(object_mode="none", visual=True))
    drawn = (scene.model.geom_contype == 0) & (scene.model.geom_conaffinity == 0)
    assert drawn.sum() == len(ET.parse(urdf).getroot().findall("link/visual")) - 1


@pytest.mark.parametrize("content", ["garbage", "flat"])
def test_broken_collision_mesh_names_the_file(tmp_path, content):
    yaml_path = _copy_hand("leap_like", tmp_path)
    mesh = yaml_path.parent / "meshes" / "right" / "if_md_collision.stl"
    if content == "garbage":
        mesh.write_bytes(b"\0" * 84 + b"\5\0")
    else:  # decodes, but MuJoCo cannot make a convex hull of it
        trimesh.Trimesh([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0], [1e-3, 1e-3, 0]],
                        [[0, 1, 2], [1, 3, 2]]).export(str(mesh))
    with pytest.raises(InvalidInput, match=str(mesh)):
        ms.build_scene([ms.describe_hand(str(yaml_path), "right")])


def test_mesh_paths_resolve_package_and_relative(tmp_path):
    pkg = tmp_path / "my_hand"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "a.stl").write_bytes(b"")
    urdf = str(pkg / "urdf" / "h.urdf")
    assert resolve_mesh_path(urdf, "package://my_hand/meshes/a.stl") == str(
        pkg / "meshes" / "a.stl")
    assert resolve_mesh_path(urdf, "../meshes/a.stl") == str(pkg / "meshes" / "a.stl")
    assert resolve_mesh_path(urdf, "file://" + str(pkg / "meshes" / "a.stl")) == str(
        pkg / "meshes" / "a.stl")


# --------------------------------------------------------------------------- scaling
def test_scaling_is_derived_when_the_yaml_gives_none(third_party_hands, tmp_path):
    fixed = _with(third_party_hands["allegro_like"], tmp_path / "f.yaml",
                  base_frame={"rpy": [0, -np.pi / 2, 0]})
    hand = load_hand(fixed, "right")
    assert hand.scaling_source == "derived"
    tips = _zero_tips(hand)[:3]  # index, middle, ring: the thumb aside
    human = human_rest_tips(hand)[:3]
    expected = np.linalg.norm(tips, axis=1).mean() / np.linalg.norm(human, axis=1).mean()
    assert hand.scaling == pytest.approx(expected, abs=1e-3)
    assert 1.3 < hand.scaling < 1.5  # the shipped Allegro's hand-tuned 1.4
    given = load_hand(_with(third_party_hands["allegro_like"], tmp_path / "g.yaml", scaling=1.25,
                            base_frame={"rpy": [0, -np.pi / 2, 0]}), "right")
    assert given.scaling == 1.25 and given.scaling_source == "yaml"
    assert derived_scaling(given) == hand.scaling


def test_check_frame_is_the_one_load_uses():
    hand = load_hand("leap", "left")
    again = check_frame(hand)
    assert again.ok and np.allclose(again.fingers, hand.frame_check.fingers)


# ------------------------------------------------------------------- MuJoCo, self-collision
@pytest.fixture(scope="module")
def fixed_hands(tmp_path_factory):
    out = tmp_path_factory.mktemp("fixed")
    return {kind: write_third_party_hand(kind, out, True) for kind in KINDS}


def test_mujoco_hand_is_placed_by_its_wrist_frame(fixed_hands):
    hand = load_hand(str(fixed_hands["leap_like"]), "right")
    scene = ms.build_scene([ms.describe_hand(hand, "right")], None,
                           ms.SceneOptions(object_mode="none"))
    data = scene.make_data()
    wrist = np.array([0.1, -0.2, 0.3])
    ms.set_hand_pose(scene, data, "right", wrist, np.array([1.0, 0, 0, 0]),
                     hand.clip(np.zeros(hand.num_joints)))
    mujoco.mj_kinematics(scene.model, data)
    sim = [data.xpos[mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, "right/" + n)]
           for n in hand.fingertip_links]
    assert np.allclose(np.array(sim) - wrist, _zero_tips(hand), atol=1e-6)


def _self_contacts(scene, data):
    model = scene.model
    out = []
    for c in data.contact[:data.ncon]:
        b1, b2 = (model.body(model.geom_bodyid[g]).name for g in c.geom)
        if b1.startswith("right/") and b2.startswith("right/"):
            out.append((b1, b2, c.dist))
    return out


def test_touching_neighbours_are_excluded_and_others_still_collide(fixed_hands):
    desc = ms.describe_hand(str(fixed_hands["inspire_like"]), "right")
    scene = ms.build_scene([desc], None, ms.SceneOptions(object_mode="none"))
    pairs = scene.excluded_pairs["right"]
    assert ("right/index_proximal", "right/middle_proximal") in pairs
    assert scene.model.nexclude == len(pairs)
    data = scene.make_data()
    pose = np.array([0.0, 0.0, 0.3, 1.0, 0, 0, 0])
    ms.set_hand_pose(scene, data, "right", pose[:3], pose[3:], np.clip(0, desc.lower,
                                                                       desc.upper))
    mujoco.mj_kinematics(scene.model, data)
    mujoco.mj_collision(scene.model, data)
    assert min([d for *_, d in _self_contacts(scene, data)], default=1.0) >= 0.0
    rng = np.random.default_rng(0)
    deepest = 0.0
    for _ in range(60):  # random poses cross fingers: the pairs not excluded still collide
        ms.set_hand_pose(scene, data, "right", pose[:3], pose[3:],
                         rng.uniform(desc.lower, desc.upper))
        mujoco.mj_kinematics(scene.model, data)
        mujoco.mj_collision(scene.model, data)
        deepest = min([deepest] + [d for *_, d in _self_contacts(scene, data)])
    assert deepest < -0.003


@pytest.mark.parametrize("name", ("allegro", "leap", "inspire", "shadow"))
def test_shipped_hands_exclude_nothing(name):
    scene = ms.build_scene([ms.describe_hand(name, "right")], None,
                           ms.SceneOptions(object_mode="none"))
    assert scene.excluded_pairs == {"right": []}


def test_visual_scene_keeps_meshes_that_never_collide(fixed_hands):
    desc = ms.describe_hand(str(fixed_hands["allegro_like"]), "right")
    plain = ms.build_scene([desc], None, ms.SceneOptions(object_mode="none"))
    shown = ms.build_scene([desc], None, ms.SceneOptions(object_mode="none", visual=True))
    visual = (shown.model.geom_contype == 0) & (shown.model.geom_conaffinity == 0)
    urdf = ET.parse(desc.urdf_path).getroot()
    assert visual.sum() == len(urdf.findall("link/visual"))
    assert shown.model.ngeom - visual.sum() == plain.model.ngeom
    assert (shown.model.geom_group[~visual & (shown.geom_category == ms.CAT_HAND["right"])]
            == ms.description.COLLISION_GROUP).all()
    assert shown.excluded_pairs == plain.excluded_pairs


# --------------------------------------------------------------------------- hand check
def test_hand_check_cli_reports_and_draws(third_party_hands, tmp_path, capsys):
    import imageio.v2 as imageio

    assert main(["hand", "check", str(third_party_hands["inspire_like"]), "--side", "right",
                 "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "frame check: FAILED" in out and "fix: base_frame: {rpy: [" in out
    assert "mimic joints" in out and "0.5" in out and "scaling: 1.026 (derived" in out
    fix = load_hand(str(third_party_hands["inspire_like"]), "right",
                    check_frame=False).frame_check.fix
    fixed = _with(third_party_hands["inspire_like"], tmp_path / "fixed.yaml", base_frame=fix)
    assert main(["hand", "check", fixed, "--side", "right", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "frame check: ok" in out and "index_proximal-middle_proximal" in out
    picture = imageio.imread(tmp_path / "inspire_like_right_hand_check.png")
    assert picture.shape[:2] == (400, 960) and np.ptp(picture[:, 480:]) > 50
    urdf = third_party_hands["inspire_like"].parent / "inspire_like_right.urdf"
    assert main(["hand", "check", str(urdf)]) == 2
    assert "is a URDF" in capsys.readouterr().err


def test_replay_render_draws_visual_meshes(fixed_hands, tmp_path):
    import imageio.v2 as imageio
    from hoigpt_ros.core.sequence import rest_sequence
    from hoigpt_ros.robot import verification as ver
    from hoigpt_ros.viz.replay import render_replay

    hand = load_hand(str(fixed_hands["allegro_like"]), "right")
    n = 8
    wrist = np.tile([-0.1, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], (n, 1))
    joints = np.tile(hand.neutral(), (n, 1))
    plan = ver.JointPlan(joint_names=hand.joint_names, positions=joints,
                         time_from_start=np.arange(n) / 30.0, wrist_poses=wrist,
                         hand=hand.name)
    seq = rest_sequence(n, 30.0)
    out = render_replay({"right": plan}, seq, hand, str(tmp_path / "r.gif"), mode="scripted",
                        fps=10, width=64, height=48, progress=False)
    assert np.ptp(np.asarray(imageio.mimread(out)[0], dtype=float)) > 10
