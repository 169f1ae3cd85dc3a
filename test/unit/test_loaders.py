"""ARCTIC and GRAB loaders against small fixture files written in the datasets' formats."""

import numpy as np
import pytest

from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core.hand import hand_fk_from_feature
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.sequence import split_hand_feature, split_object_feature
from hoigpt_ros.data.arctic import load_arctic_sequence
from hoigpt_ros.data.captions import canonical_caption, describe, HELDOUT_TEMPLATES
from hoigpt_ros.data.grab import load_grab_sequence
from hoigpt_ros.data.mano_params import MANO_TO_HAND, mano_hand_feature, template_wrist_offset

pytestmark = pytest.mark.unit

F = 20


def _mano_side(rng, frames):
    return dict(rot=rng.normal(0, 0.5, (frames, 3)), pose=rng.normal(0, 0.3, (frames, 45)),
                trans=rng.normal(0, 0.2, (frames, 3)), shape=rng.normal(0, 1, (frames, 10)))


@pytest.fixture
def arctic_files(tmp_path):
    rng = np.random.default_rng(3)
    mano = dict(left=_mano_side(rng, F), right=_mano_side(rng, F))
    obj = np.zeros((F, 7))
    obj[:, 0] = np.linspace(0.0, 1.2, F)
    obj[:, 1:4] = rng.normal(0, 0.4, (F, 3))
    obj[:, 4:7] = rng.normal(0, 300.0, (F, 3))  # millimetres
    mano_path = tmp_path / "box_use_01.mano.npy"
    obj_path = tmp_path / "box_use_01.object.npy"
    np.save(mano_path, mano, allow_pickle=True)
    np.save(obj_path, obj)
    desc = tmp_path / "description.txt"
    desc.write_text("1-10 open, right\n11-20 lift, both\n")
    return mano, obj, str(mano_path), str(obj_path), str(desc)


def test_arctic_values_units_and_fps(arctic_files):
    mano, obj, mano_path, obj_path, desc = arctic_files
    seq = load_arctic_sequence(mano_path, obj_path, desc)
    assert seq.fps == 30.0 and seq.num_frames == F and seq.object_id == "box"
    trans, rmats, _ = split_object_feature(seq.object.astype(np.float64))
    np.testing.assert_allclose(trans, obj[:, 4:7] / 1000.0, atol=1e-5)
    np.testing.assert_allclose(rmats, rot.axis_angle_to_matrix(obj[:, 1:4]), atol=1e-5)
    np.testing.assert_allclose(seq.object[:, 9], obj[:, 0], atol=1e-6)
    for side in ("left", "right"):
        wrist, joints = split_hand_feature(seq.hand(side).astype(np.float64))
        expected = mano[side]["trans"] + template_wrist_offset(side)
        np.testing.assert_allclose(wrist, expected, atol=1e-5)
        c = MANO_TO_HAND[side]
        np.testing.assert_allclose(joints[:, 0],
                                   rot.axis_angle_to_matrix(mano[side]["rot"]) @ c.T, atol=1e-5)
        fingers = rot.axis_angle_to_matrix(mano[side]["pose"].reshape(F, 15, 3))
        np.testing.assert_allclose(joints[:, 1:], c @ fingers @ c.T, atol=1e-5)


@pytest.mark.parametrize("side", ["left", "right"])
def test_mano_frame_maps_onto_hand_model_frame(side):
    # MANO's flat template at identity: fingers along -x (right) / +x (left), thumb side
    # +z, back of the hand +y. Our FK of the converted pose must point the same way.
    feat, scale, info = mano_hand_feature(np.zeros((1, 3)), np.zeros((1, 45)),
                                          np.zeros((1, 3)), side)
    assert scale == 1.0 and info["wrist_joint"] == "template_J0"
    fk = hand_fk_from_feature(feat, side)
    wrist, middle_mcp, middle_tip = fk.keypoints[0, 0], fk.keypoints[0, 4], fk.keypoints[0, 17]
    along = (middle_tip - middle_mcp) / np.linalg.norm(middle_tip - middle_mcp)
    np.testing.assert_allclose(along, [-1.0 if side == "right" else 1.0, 0, 0], atol=1e-6)
    thumb_side = fk.joints[0, 1] - fk.joints[0, 7]  # index MCP minus pinky MCP
    assert thumb_side[2] > 0.03 and abs(thumb_side[1]) < 1e-6
    np.testing.assert_allclose(wrist, template_wrist_offset(side), atol=1e-9)


def test_arctic_description_captions_segments_and_contact(arctic_files):
    _, _, mano_path, obj_path, desc = arctic_files
    seq = load_arctic_sequence(mano_path, obj_path, desc)
    assert "Open the box with right hand." in seq.captions
    assert "Lift the box with both hands." in seq.captions
    assert seq.captions[0] == "Open the box with right hand, then lift the box with both hands."
    assert seq.meta["segments"] == [dict(verb="open", start=0, end=10, hands="right"),
                                    dict(verb="lift", start=10, end=20, hands="both")]
    assert not seq.contact[:10, 0].any() and seq.contact[:10, 1].all()
    assert seq.contact[10:].all()


def test_arctic_object_id_override_and_no_description(arctic_files):
    _, _, mano_path, obj_path, _ = arctic_files
    seq = load_arctic_sequence(mano_path, obj_path, object_id="laptop")
    assert seq.object_id == "laptop" and seq.captions == [] and not seq.contact.any()


def test_arctic_missing_file_and_key(arctic_files, tmp_path):
    mano, obj, mano_path, obj_path, desc = arctic_files
    with pytest.raises(InvalidInput, match="no such file") as err:
        load_arctic_sequence(str(tmp_path / "nope.mano.npy"), obj_path)
    assert err.value.field == "mano_npy"
    del mano["right"]["trans"]
    broken = tmp_path / "broken.mano.npy"
    np.save(broken, mano, allow_pickle=True)
    with pytest.raises(InvalidInput, match="broken.mano.npy.*right.trans") as err:
        load_arctic_sequence(str(broken), obj_path)
    assert err.value.field == "right.trans"


def test_arctic_bad_description_and_frame_mismatch(arctic_files, tmp_path):
    _, obj, mano_path, obj_path, _ = arctic_files
    bad = tmp_path / "bad.txt"
    bad.write_text("5-99 open, right\n")
    with pytest.raises(InvalidInput, match="outside"):
        load_arctic_sequence(mano_path, obj_path, str(bad))
    short = tmp_path / "short.object.npy"
    np.save(short, obj[:5])
    with pytest.raises(InvalidInput, match="frames"):
        load_arctic_sequence(mano_path, str(short))


def _grab_hand(rng, frames):
    params = dict(global_orient=rng.normal(0, 0.5, (frames, 3)),
                  hand_pose=rng.normal(0, 1, (frames, 24)),
                  transl=rng.normal(0, 0.3, (frames, 3)),
                  fullpose=rng.normal(0, 0.3, (frames, 45)))
    return dict(params=params, vtemp="tools/subject_meshes/male/s1_rhand.ply")


def _write_grab(path, left_frames, right_frames, frames=80, drop=None):
    rng = np.random.default_rng(5)
    contact = np.zeros((frames, 6), dtype=np.int64)
    contact[list(right_frames), 2] = 41  # R_Index1
    contact[list(left_frames), 4] = 26  # L_Index1
    obj = dict(params=dict(global_orient=rng.normal(0, 0.5, (frames, 3)),
                           transl=rng.normal(0, 0.3, (frames, 3))))
    data = dict(framerate=np.array(120.0), lhand=_grab_hand(rng, frames),
                rhand=_grab_hand(rng, frames), object=obj,
                contact=dict(body=np.zeros((frames, 4)), object=contact),
                obj_name=np.array("mug"))
    if drop:
        top, key = drop
        del data[top]["params"][key]
    np.savez(path, **{k: np.asarray(v, dtype=object) if isinstance(v, dict) else v
                      for k, v in data.items()})
    return data


def test_grab_downsample_crop_and_values(tmp_path):
    path = tmp_path / "mug_lift_1.npz"
    data = _write_grab(path, left_frames=range(40, 50), right_frames=range(20, 60))
    seq = load_grab_sequence(str(path))
    # 80 frames at 120 fps -> 20 at 30 fps; contact on downsampled frames 5..14.
    assert seq.fps == 30.0 and seq.num_frames == 10
    assert seq.meta["crop"] == [20, 60]
    src = data["object"]["params"]["transl"][20:60:4]
    np.testing.assert_allclose(seq.object[:, :3], src, atol=1e-5)
    go = data["rhand"]["params"]["global_orient"][20:60:4]
    _, joints = split_hand_feature(seq.right.astype(np.float64))
    np.testing.assert_allclose(joints[:, 0], rot.axis_angle_to_matrix(go) @ MANO_TO_HAND[
        "right"].T, atol=1e-5)
    assert seq.contact[:, 1].all()
    assert seq.contact[:, 0].tolist() == [False] * 5 + [True] * 3 + [False] * 2
    assert seq.captions == ["Lift the mug with both hands."]
    assert seq.object_id == "mug"


def test_grab_right_hand_only_caption(tmp_path):
    path = tmp_path / "apple_pass_2.npz"
    _write_grab(path, left_frames=[], right_frames=range(8, 40))
    seq = load_grab_sequence(str(path))
    assert seq.captions == ["Pass the apple with right hand."]
    assert seq.meta["segments"][0]["hands"] == "right"
    assert seq.num_frames == 8  # downsampled frames 2..9


def test_grab_missing_key_and_file(tmp_path):
    path = tmp_path / "mug_lift_1.npz"
    _write_grab(path, left_frames=[], right_frames=range(20, 60), drop=("rhand", "fullpose"))
    with pytest.raises(InvalidInput, match="mug_lift_1.npz.*rhand.params.fullpose") as err:
        load_grab_sequence(str(path))
    assert err.value.field == "rhand.params.fullpose"
    with pytest.raises(InvalidInput, match="no such file"):
        load_grab_sequence(str(tmp_path / "missing_lift_1.npz"))


def test_grab_without_contact_is_rejected(tmp_path):
    path = tmp_path / "mug_lift_1.npz"
    _write_grab(path, left_frames=[], right_frames=[])
    with pytest.raises(InvalidInput, match="no frame has hand-object contact"):
        load_grab_sequence(str(path))


def test_caption_forms():
    assert canonical_caption("lift", "mug", "right") == "Lift the mug with right hand."
    assert canonical_caption("hand over", "cup", "left") == "Hand over the cup with left hand."
    train = describe([("open", "left"), ("lift", "both")], "box")
    assert "The person opens the box with the left hand, then lifts it with both hands." \
        in train
    assert train[0] == "Open the box with left hand, then lift it with both hands."
    held = describe([("open", "left")], "box", HELDOUT_TEMPLATES)
    assert not set(held) & set(describe([("open", "left")], "box"))
    with pytest.raises(InvalidInput):
        canonical_caption("lift", "mug", "third")
