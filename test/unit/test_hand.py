"""Tests of the procedural MANO-topology hand model (hoigpt_ros.core.hand)."""

import numpy as np
import pytest
import torch

from hoigpt_ros.core import hand as H
from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.sequence import hand_feature, split_hand_feature

pytestmark = pytest.mark.unit

EYE16 = np.tile(np.eye(3), (16, 1, 1))


def random_pose(rng, frames, spread=0.3):
    """Random wrist pose plus finger angles uniformly inside the joint limits."""
    angles = rng.uniform(H.JOINT_LIMITS[..., 0], H.JOINT_LIMITS[..., 1], size=(frames, 15, 3))
    wrist = rot.axis_angle_to_matrix(rng.normal(size=(frames, 3)))
    trans = rng.normal(size=(frames, 3)) * spread
    return trans, H.full_pose(wrist, H.rotmats_from_angles(angles)), angles


@pytest.mark.parametrize("scale", [1.0, 0.8])
def test_bone_lengths_match_template_times_scale(scale):
    rng = np.random.default_rng(0)
    trans, rotmats, _ = random_pose(rng, 4)
    kp = H.hand_fk(trans, rotmats, scale=scale).keypoints
    parents = np.concatenate([H.PARENTS, H.TIP_PARENTS])
    for child in range(1, 21):
        got = np.linalg.norm(kp[:, child] - kp[:, parents[child]], axis=-1)
        want = np.linalg.norm(H.REST_KEYPOINTS[child] - H.REST_KEYPOINTS[parents[child]])
        np.testing.assert_allclose(got, want * scale, rtol=1e-9)


def test_template_is_an_average_adult_hand():
    kp = H.REST_KEYPOINTS
    hand_length = np.linalg.norm(kp[17] - kp[0])  # wrist to middle fingertip
    assert 0.18 <= hand_length <= 0.19
    mcp_span = kp[1, 1] - kp[7, 1]  # index to pinky MCP centres
    palm_breadth = mcp_span + 2 * H._PALM_RADIUS
    assert 0.08 <= palm_breadth <= 0.09


@pytest.mark.parametrize("side,thumb_sign", [("right", 1.0), ("left", -1.0)])
def test_identity_pose_follows_the_frame_convention(side, thumb_sign):
    fk = H.hand_fk(np.zeros(3), EYE16, side=side)
    kp = fk.keypoints
    np.testing.assert_allclose(kp[0], 0.0)
    tips = kp[16:20]
    assert np.all(tips[:, 0] > 0.14)  # fingers along +x
    np.testing.assert_allclose(tips[:, 2], 0.0, atol=1e-12)
    assert thumb_sign * kp[20, 1] > 0.05  # thumb side is +y (right) / -y (left)
    assert thumb_sign * (kp[16, 1] - kp[18, 1]) > 0  # index toward thumb, pinky away
    np.testing.assert_allclose(fk.transforms[..., :3, :3], EYE16)
    np.testing.assert_allclose(fk.transforms[..., :3, 3], kp[:16])


def test_flexion_curls_toward_the_palm():
    angles = np.zeros((15, 3))
    angles[0:3, 0] = 1.0  # index MCP/PIP/DIP flexion
    fk = H.hand_fk(np.zeros(3), H.full_pose(np.eye(3), H.rotmats_from_angles(angles)))
    assert fk.keypoints[16, 2] < -0.03  # palm faces -z
    # positive rotation about local +y
    np.testing.assert_allclose(H.rotmats_from_angles(angles)[0],
                               rot.axis_angle_to_matrix(np.array([0.0, 1.0, 0.0])),
                               atol=1e-12)


def test_wrist_pose_moves_the_whole_hand_rigidly():
    rotation = rot.axis_angle_to_matrix(np.array([0.3, -0.7, 1.1]))
    rotmats = EYE16.copy()
    rotmats[0] = rotation
    t = np.array([0.1, -0.2, 0.3])
    kp = H.hand_fk(t, rotmats).keypoints
    np.testing.assert_allclose(kp, H.REST_KEYPOINTS @ rotation.T + t, atol=1e-12)


def test_numpy_and_torch_agree_and_batch():
    rng = np.random.default_rng(1)
    trans, rotmats, _ = random_pose(rng, 6)
    trans, rotmats = trans.reshape(2, 3, 3), rotmats.reshape(2, 3, 16, 3, 3)
    scale = np.array([[0.9, 1.0, 1.1], [1.2, 0.95, 1.0]])
    fk_np = H.hand_fk(trans, rotmats, "left", scale)
    fk_t = H.hand_fk(torch.tensor(trans), torch.tensor(rotmats), "left", torch.tensor(scale))
    assert isinstance(fk_t.keypoints, torch.Tensor)
    assert fk_np.keypoints.shape == (2, 3, 21, 3)
    assert fk_np.transforms.shape == (2, 3, 16, 4, 4)
    np.testing.assert_allclose(fk_t.keypoints.numpy(), fk_np.keypoints, atol=1e-12)
    single = H.hand_fk(trans[1, 2], rotmats[1, 2], "left", 1.0)
    np.testing.assert_allclose(fk_np.keypoints[1, 2], single.keypoints, atol=1e-12)
    pts_np, _ = H.hand_surface(fk_np)
    pts_t, _ = H.hand_surface(fk_t)
    np.testing.assert_allclose(pts_t.numpy(), pts_np, atol=1e-12)


def test_torch_gradients_flow_through_fk_surface_and_sdf():
    feat = torch.tensor(H.pose_to_feature(np.zeros(3), EYE16), requires_grad=True)
    fk = H.hand_fk_from_feature(feat, "right")
    points, _ = H.hand_surface(fk)
    query = torch.tensor([[0.17, 0.03, 0.0], [0.05, 0.0, 0.0]])
    loss = fk.keypoints.sum() + points.square().sum() + H.hand_signed_distance(query, fk).sum()
    loss.backward()
    assert feat.grad is not None and torch.isfinite(feat.grad).all()
    assert feat.grad.abs().sum() > 0
    assert feat.grad[3:].abs().sum() > 0  # the rotations, not just the translation


def test_feature_round_trip_matches_sequence_layout():
    rng = np.random.default_rng(2)
    trans, rotmats, _ = random_pose(rng, 5)
    feat = H.pose_to_feature(trans, rotmats)
    np.testing.assert_allclose(feat, hand_feature(trans, rotmats), atol=1e-12)
    t2, r2 = split_hand_feature(feat)
    np.testing.assert_allclose(r2, rotmats, atol=1e-9)
    fk = H.hand_fk_from_feature(feat, "right")
    np.testing.assert_allclose(fk.keypoints, H.hand_fk(trans, rotmats).keypoints, atol=1e-9)


def test_mirroring_is_an_involution_and_matches_left_fk():
    rng = np.random.default_rng(3)
    trans, rotmats, _ = random_pose(rng, 7)
    feat = H.pose_to_feature(trans, rotmats)
    mirrored = H.mirror_hand_feature(feat)
    np.testing.assert_allclose(H.mirror_hand_feature(mirrored), feat, atol=0)
    _, mirrored_rot = H.feature_to_pose(mirrored)
    np.testing.assert_allclose(mirrored_rot, H.mirror_rotmats(rotmats), atol=1e-9)
    right = H.hand_fk_from_feature(feat, "right")
    left = H.hand_fk_from_feature(mirrored, "left")
    np.testing.assert_allclose(left.keypoints, H.mirror_points(right.keypoints), atol=1e-9)
    pts_r, nrm_r = H.hand_surface(right)
    pts_l, nrm_l = H.hand_surface(left)
    np.testing.assert_allclose(pts_l, H.mirror_points(pts_r), atol=1e-9)
    np.testing.assert_allclose(nrm_l, H.mirror_points(nrm_r), atol=1e-9)
    # anatomical angles are the same for a hand and its mirror image
    np.testing.assert_allclose(H.joint_angles(H.mirror_rotmats(rotmats), "left"),
                               H.joint_angles(rotmats, "right"), atol=1e-9)


def test_angles_round_trip_and_limits_clamp():
    rng = np.random.default_rng(4)
    _, rotmats, angles = random_pose(rng, 20)
    np.testing.assert_allclose(H.joint_angles(rotmats), angles, atol=1e-9)
    assert H.within_limits(rotmats).all()
    wild = angles * 3.0 + 0.4  # mostly outside the limits
    wild_rot = H.full_pose(np.eye(3), H.rotmats_from_angles(wild))
    assert not H.within_limits(wild_rot).all()
    clamped = H.clamp_finger_rotations(wild_rot)
    assert H.within_limits(clamped).all()
    np.testing.assert_allclose(clamped[:, 0], wild_rot[:, 0])  # wrist untouched
    inside = H.clamp_finger_rotations(rotmats)
    np.testing.assert_allclose(inside, rotmats, atol=1e-9)  # no-op inside the limits


def test_curl_makes_a_fist_and_spread_fans_the_fingers():
    flat = H.hand_fk(np.zeros(3), H.full_pose(np.eye(3), H.grasp_rotmats(np.zeros(5))))
    np.testing.assert_allclose(flat.keypoints, H.REST_KEYPOINTS, atol=1e-12)
    fist = H.hand_fk(np.zeros(3), H.full_pose(np.eye(3), H.grasp_rotmats(np.ones(5))))
    tips = fist.keypoints[16:20]
    assert np.all(tips[:, 0] < 0.08) and np.all(tips[:, 2] < 0)  # tips back over the palm
    spread = H.hand_fk(np.zeros(3), H.full_pose(
        np.eye(3), H.grasp_rotmats(np.zeros(5), spread=1.0))).keypoints
    assert spread[16, 1] - spread[18, 1] > flat.keypoints[16, 1] - flat.keypoints[18, 1]
    batch = H.grasp_rotmats(np.full((4, 2, 5), 0.5), spread=np.zeros((4, 2)))
    assert batch.shape == (4, 2, 15, 3, 3)


def test_surface_samples_normals_and_signed_distance():
    fk = H.hand_fk(np.zeros(3), EYE16)
    points, normals = H.hand_surface(fk)
    assert points.shape == normals.shape == (H.NUM_SURFACE_POINTS, 3)
    assert H.NUM_SURFACE_POINTS >= 700
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-9)
    sdf = H.hand_signed_distance(points, fk)
    assert np.mean(np.abs(sdf) < 1e-6) > 0.7  # most samples lie on the union's surface
    outside = H.hand_signed_distance(points + 0.002 * normals, fk)
    inside = H.hand_signed_distance(points - 0.002 * normals, fk)
    assert np.all(inside < 0)  # normals point outward...
    assert np.mean(outside > 0) > 0.8  # ...except where capsules overlap
    far = H.hand_signed_distance(np.array([[0.0, 0.0, 0.5]]), fk)
    np.testing.assert_allclose(far, 0.5 - H._PALM_RADIUS, atol=0.01)


def test_surface_layout_is_rigidly_attached():
    rng = np.random.default_rng(5)
    trans, rotmats, _ = random_pose(rng, 3)
    fk = H.hand_fk(trans, rotmats, scale=1.1)
    points, _ = H.hand_surface(fk)
    _, _, joint, _ = H.surface_layout()
    rest_points, _, _, _ = H.surface_layout()
    # every sample keeps its distance to its own joint (rigid attachment, scaled)
    got = np.linalg.norm(points - fk.joints[:, joint], axis=-1)
    want = np.linalg.norm(rest_points - H.REST_JOINTS[joint], axis=-1) * 1.1
    np.testing.assert_allclose(got, np.broadcast_to(want, got.shape), atol=1e-9)


def test_capsules_cover_keypoints():
    rng = np.random.default_rng(6)
    trans, rotmats, _ = random_pose(rng, 2)
    fk = H.hand_fk(trans, rotmats)
    capsules = H.hand_capsules(fk)
    assert len(capsules) == len(H.CAPSULE_NAMES) >= 20
    names = [c[0] for c in capsules]
    assert "index_distal" in names and "palm_middle" in names
    name, p0, p1, radius = capsules[names.index("index_distal")]
    assert p0.shape == (2, 3) and isinstance(radius, float)
    # the fingertip keypoint lies on the distal capsule surface
    np.testing.assert_allclose(np.linalg.norm(fk.keypoints[:, 16] - p1, axis=-1), radius,
                               atol=1e-9)
    sdf = H.hand_signed_distance(fk.keypoints[:, :16], fk)
    assert np.all(sdf < 0)  # every joint centre is inside the hand


@pytest.mark.parametrize("side", ["right", "left"])
def test_ik_round_trip_under_5mm(side):
    rng = np.random.default_rng(7)
    trans, rotmats, _ = random_pose(rng, 40)
    if side == "left":
        trans, rotmats = H.mirror_points(trans), H.mirror_rotmats(rotmats)
    keypoints = H.hand_fk(trans, rotmats, side, 0.9).keypoints
    fit_t, fit_r, err = H.fit_hand_to_keypoints(keypoints, side, scale=0.9)
    assert fit_t.shape == (40, 3) and fit_r.shape == (40, 16, 3, 3)
    refit = H.hand_fk(fit_t, fit_r, side, 0.9).keypoints
    mean_err = np.linalg.norm(refit - keypoints, axis=-1).mean()
    assert mean_err < 0.005
    assert err == pytest.approx(mean_err, abs=1e-6)
    assert H.within_limits(fit_r, side).all()


def test_ik_accepts_init_and_stays_within_limits_on_unreachable_targets():
    rng = np.random.default_rng(8)
    trans, rotmats, _ = random_pose(rng, 5)
    keypoints = H.hand_fk(trans, rotmats).keypoints
    _, _, err = H.fit_hand_to_keypoints(keypoints, init=(trans, rotmats), iterations=5)
    assert err < 1e-6
    bent = keypoints.copy()
    bent[:, 16] += np.array([0.0, 0.0, 0.05])  # index tip bent backwards (impossible)
    _, fit_r, err = H.fit_hand_to_keypoints(bent, iterations=30)
    assert H.within_limits(fit_r).all() and err > 0


def test_openpose_mapping_names_the_same_points():
    kp = np.arange(21 * 3, dtype=float).reshape(21, 3)
    op = H.to_openpose(kp)
    mano = dict(zip(H.KEYPOINT_NAMES, kp))
    expected = {0: "wrist", 1: "thumb_cmc", 4: "thumb_tip", 5: "index_mcp", 8: "index_tip",
                9: "middle_mcp", 12: "middle_tip", 13: "ring_mcp", 16: "ring_tip",
                17: "pinky_mcp", 20: "pinky_tip", 18: "pinky_pip", 15: "ring_dip"}
    for op_index, name in expected.items():
        np.testing.assert_array_equal(op[op_index], mano[name])
    np.testing.assert_array_equal(H.from_openpose(op), kp)
    np.testing.assert_array_equal(kp[H.MANO_TO_OPENPOSE][H.OPENPOSE_TO_MANO], kp)


def test_bad_input_raises_invalid_input_naming_the_field():
    with pytest.raises(InvalidInput, match="side"):
        H.hand_fk(np.zeros(3), EYE16, side="middle")
    with pytest.raises(InvalidInput, match="rotmats"):
        H.hand_fk(np.zeros(3), EYE16[:15])
    with pytest.raises(InvalidInput, match="scale"):
        H.hand_fk(np.zeros(3), EYE16, scale=-1.0)
    with pytest.raises(InvalidInput, match="feat"):
        H.hand_fk_from_feature(np.zeros(98))
    with pytest.raises(InvalidInput, match="keypoints"):
        H.fit_hand_to_keypoints(np.zeros((3, 20, 3)))
    nan_kp = np.zeros((2, 21, 3))
    nan_kp[1, 3, 0] = np.nan
    with pytest.raises(InvalidInput, match="keypoints"):
        H.fit_hand_to_keypoints(nan_kp)
    with pytest.raises(InvalidInput, match="angles"):
        H.rotmats_from_angles(np.zeros((14, 3)))
    fk = H.hand_fk(np.zeros(3), EYE16, side="right")
    with pytest.raises(InvalidInput, match="side"):
        H.hand_surface(fk, "left")
