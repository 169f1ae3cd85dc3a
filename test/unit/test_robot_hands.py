"""Robot hand descriptions: shipped URDFs in MuJoCo/pinocchio/dex-retargeting, YAML checks."""

import importlib.util
import os
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hoigpt_ros.core.errors import UNKNOWN_HAND, HOIError, InvalidInput
from hoigpt_ros.robot.hands import (FALLBACK_METHOD, RETARGET_METHODS, SIDES, list_hands,
                                    load_hand)
from hoigpt_ros.robot.retarget_dex import DEX_TYPES, DexRetargeter

pytestmark = pytest.mark.unit
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _hand_urdf_gen():
    """Import the developer script ``scripts/hand_urdf_gen.py`` (not part of the package)."""
    path = os.path.join(REPO, "scripts", "hand_urdf_gen.py")
    spec = importlib.util.spec_from_file_location("hand_urdf_gen", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module


SHIPPED = ("allegro", "inspire", "leap", "shadow")
EXPECTED_JOINTS = {"allegro": (16, 16), "leap": (16, 16), "shadow": (20, 24), "inspire": (6, 12)}

TWO_FINGER_URDF = """<?xml version="1.0"?>
<robot name="gripper2">
  <link name="base"><inertial><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><geometry><box size="0.06 0.06 0.02"/></geometry></collision></link>
  {fingers}
</robot>
"""
FINGER = """
  <link name="{f}_prox"><inertial><mass value="0.02"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <link name="{f}_dist"><inertial><mass value="0.02"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <link name="{f}_tip"><inertial><mass value="0.001"/>
    <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial></link>
  <joint name="{f}_j1" type="revolute"><parent link="base"/><child link="{f}_prox"/>
    <origin xyz="0.06 {y} 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.5" velocity="5" effort="1"/></joint>
  <joint name="{f}_j2" type="revolute"><parent link="{f}_prox"/><child link="{f}_dist"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.5" velocity="5" effort="1"/></joint>
  <joint name="{f}_tipj" type="fixed"><parent link="{f}_dist"/><child link="{f}_tip"/>
    <origin xyz="0.04 0 0"/></joint>
"""
TWO_FINGER_YAML = """name: gripper2
urdf: {{right: {urdf}, left: {urdf}}}
base_link: base
fingertips: [a_tip, b_tip]
keypoint_links: {{index_tip: a_tip, thumb_tip: b_tip}}
scaling: 1.0
{extra}
"""


def write_custom_hand(tmp_path, extra: str = "", urdf_text: str = None) -> str:
    urdf = tmp_path / "gripper2.urdf"
    fingers = FINGER.format(f="a", y=0.02) + FINGER.format(f="b", y=-0.02)
    urdf.write_text(urdf_text if urdf_text is not None else
                    TWO_FINGER_URDF.format(fingers=fingers))
    cfg = tmp_path / "gripper2.yaml"
    cfg.write_text(TWO_FINGER_YAML.format(urdf=urdf.name, extra=extra))
    return str(cfg)


def test_list_hands_names_the_shipped_hands():
    assert set(SHIPPED) <= set(list_hands())


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("side", SIDES)
def test_shipped_hand_loads_everywhere(name, side):
    hand = load_hand(name, side)
    actuated, total = EXPECTED_JOINTS[name]
    assert (hand.num_joints, len(hand.all_joint_names)) == (actuated, total)
    model = mujoco.MjModel.from_xml_path(hand.urdf_path)
    assert model.nq == total and (model.body_mass[1:] > 0).all()
    assert mujoco.MjSpec.from_file(hand.urdf_path).compile().nq == total
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0, "the zero pose must be free of self-contact"
    assert pin.buildModelFromUrdf(hand.urdf_path).nq == total
    dex = DexRetargeter(hand, "dex_position")
    assert set(hand.joint_names) <= set(dex.retargeting.joint_names)
    # numpy FK agrees with pinocchio at a random pose
    q = np.random.default_rng(1).uniform(hand.lower, hand.upper, (1, hand.num_joints))
    pmodel = pin.buildModelFromUrdf(hand.urdf_path)
    pdata = pmodel.createData()
    qp = np.zeros(pmodel.nq)
    for name_j, value in zip(hand.all_joint_names, hand.kinematics.all_positions(q)[0]):
        qp[pmodel.joints[pmodel.getJointId(name_j)].idx_q] = value
    pin.framesForwardKinematics(pmodel, pdata, qp)
    ref = [pdata.oMf[pmodel.getFrameId(t)].translation for t in hand.fingertip_links]
    np.testing.assert_allclose(hand.fingertip_positions(q)[0], ref, atol=1e-9)


def test_left_hand_mirrors_right_thumb_side():
    right, left = load_hand("allegro", "right"), load_hand("allegro", "left")
    q = right.neutral()[None]
    tips_r, tips_l = right.fingertip_positions(q)[0], left.fingertip_positions(q)[0]
    np.testing.assert_allclose(tips_l, tips_r * [1, -1, 1], atol=1e-9)
    thumb = right.fingertip_links.index("link_15.0_tip")
    assert tips_r[thumb, 1] > 0 > tips_l[thumb, 1]


def test_shadow_and_inspire_couplings():
    shadow = load_hand("shadow")
    assert shadow.mimic["FFJ1"] == ("FFJ2", 1.0, 0.0)
    inspire = load_hand("inspire")
    joint, mult, offset = inspire.mimic["index_intermediate_joint"]
    assert (joint, mult, offset) == ("index_proximal_joint", 1.06399, -0.04545)
    model = mujoco.MjModel.from_xml_path(inspire.urdf_path)
    assert model.neq == 6  # the mimics arrive in MuJoCo as joint equalities


def test_generator_matches_committed_urdfs(tmp_path):
    for path in _hand_urdf_gen().write_all(str(tmp_path)):
        shipped = os.path.join(os.path.dirname(load_hand("allegro").urdf_path),
                               os.path.basename(path))
        with open(path) as new, open(shipped) as old:
            assert new.read() == old.read(), f"{shipped} is stale: rerun the generator"


def test_custom_two_finger_hand_from_yaml(tmp_path):
    hand = load_hand(write_custom_hand(tmp_path), "right")
    assert hand.name == "gripper2" and hand.joint_names == ["a_j1", "a_j2", "b_j1", "b_j2"]
    np.testing.assert_allclose(hand.fingertip_positions(np.zeros((1, 4)))[0],
                               [[0.15, 0.02, 0], [0.15, -0.02, 0]], atol=1e-12)
    assert mujoco.MjModel.from_xml_path(hand.urdf_path).nq == 4


def test_unknown_hand_name():
    with pytest.raises(HOIError) as err:
        load_hand("no_such_hand")
    assert err.value.code == UNKNOWN_HAND and "no_such_hand" in err.value.message


def test_yaml_naming_a_missing_link(tmp_path):
    cfg = write_custom_hand(tmp_path)
    text = open(cfg).read().replace("thumb_tip: b_tip", "thumb_tip: c_tip")
    open(cfg, "w").write(text)
    with pytest.raises(InvalidInput, match="c_tip"):
        load_hand(cfg)


def test_yaml_naming_a_missing_joint(tmp_path):
    with pytest.raises(InvalidInput, match="z_j9"):
        load_hand(write_custom_hand(tmp_path, "hold_joints: {z_j9: 0.0}"))


def test_unparsable_urdf(tmp_path):
    with pytest.raises(InvalidInput, match="gripper2.urdf"):
        load_hand(write_custom_hand(tmp_path, urdf_text="<robot><link name='a'>"))


def test_bad_side_and_bad_number(tmp_path):
    with pytest.raises(InvalidInput, match="side"):
        load_hand("allegro", "middle")
    with pytest.raises(InvalidInput, match="low_pass_alpha"):
        load_hand(write_custom_hand(tmp_path, "low_pass_alpha: 3"))


def test_default_method_from_yaml(tmp_path):
    shipped = {name: load_hand(name).default_method for name in SHIPPED}
    assert shipped == {"allegro": "dls", "leap": "dls", "inspire": "dls",
                       "shadow": "dex_vector"}
    assert load_hand(write_custom_hand(tmp_path)).default_method == FALLBACK_METHOD
    chosen = load_hand(write_custom_hand(tmp_path, "default_method: dex_position"))
    assert chosen.default_method == "dex_position"
    with pytest.raises(InvalidInput, match="default_method") as err:
        load_hand(write_custom_hand(tmp_path, "default_method: fastest"))
    assert err.value.field == "default_method"
    assert set(RETARGET_METHODS) == {"dls", *DEX_TYPES}
