"""Third-party-style fixture hands: written to a folder, small, loadable, with their traits."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.robot.hand_fixtures import KINDS, main, write_third_party_hand
from hoigpt_ros.robot.hands import load_hand

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("private_cache")]


def _meshes(urdf_path, tag):
    root = ET.parse(urdf_path).getroot()
    return [m.get("filename") for e in root.iter(tag) for m in e.iter("mesh")]


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_fixture_files_have_third_party_traits(third_party_hands, kind):
    yaml_path = third_party_hands[kind]
    hand_dir = yaml_path.parent
    size = sum(p.stat().st_size for p in hand_dir.rglob("*") if p.is_file())
    assert size < 1_000_000
    text = yaml_path.read_text()
    assert "base_frame" not in text and "scaling" not in text
    urdf = hand_dir / f"{kind}_right.urdf"
    root = ET.parse(urdf).getroot()
    for link in root.iter("link"):  # collision geometry is meshes only
        for coll in link.iter("collision"):
            assert coll.find("geometry/mesh") is not None
    collision, visual = _meshes(urdf, "collision"), _meshes(urdf, "visual")
    assert len(collision) >= 10 and len(visual) == len(set(visual)) >= 10
    for name in collision:
        rel = name.split(f"package://{kind}/")[-1]
        mesh = trimesh.load(hand_dir / rel, force="mesh")
        assert 12 <= len(mesh.faces) <= 800
    assert (KINDS[kind].mesh_prefix.startswith("package://")) == collision[0].startswith(
        "package://")


def test_inspire_like_keeps_mimics_and_gets_tight_velocity(third_party_hands):
    root = ET.parse(third_party_hands["inspire_like"].parent / "inspire_like_right.urdf").getroot()
    assert len(root.findall("joint/mimic")) >= 5
    velocities = {float(limit.get("velocity")) for limit in root.iter("limit")}
    assert velocities == {0.5}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_fixture_fingers_point_along_z_at_zero_pose(third_party_hands, kind):
    hand = load_hand(str(third_party_hands[kind]), "right", check_frame=False)
    tips = hand.fingertip_positions(hand.clip(np.zeros(hand.num_joints))[None])[0]
    non_thumb = [i for i, kp in enumerate(hand.fingertip_keypoints) if kp != "thumb_tip"]
    direction = tips[non_thumb].mean(axis=0)
    assert direction[2] / np.linalg.norm(direction) > 0.9


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_fixture_loads_once_its_frame_is_given(tmp_path, kind):
    for side in ("right", "left"):
        with pytest.raises(InvalidInput, match="base_frame"):
            load_hand(str(write_third_party_hand(kind, tmp_path / "raw")), side)
        hand = load_hand(str(write_third_party_hand(kind, tmp_path / "fixed", True)), side)
        tips = hand.fingertip_positions(hand.clip(np.zeros(hand.num_joints))[None])[0]
        assert tips[:, 0].mean() > 0.05  # fingers along the wrist frame's +x


def test_unknown_kind_and_module_entry_point(tmp_path, capsys):
    with pytest.raises(InvalidInput, match="allegro_like"):
        write_third_party_hand("robotiq_like", tmp_path)
    assert main([str(tmp_path), "--kind", "leap_like"]) == 0
    assert (tmp_path / "leap_like" / "leap_like.yaml").is_file()
    assert "leap_like.yaml" in capsys.readouterr().out
