"""Contact geometry: frames, world SDF, point clouds, metrics and the eq. 4-7 losses."""

import math

import numpy as np
import pytest
import torch

from hoigpt_ros.core import geometry as G
from hoigpt_ros.core import objects as objlib
from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core.errors import InvalidInput

pytestmark = pytest.mark.unit


def pose(t, aa=(0.0, 0.0, 0.0), art=0.0):
    r = rot.axis_angle_to_matrix(np.asarray(aa, dtype=np.float64))
    return np.concatenate([np.asarray(t, dtype=np.float64), rot.matrix_to_rotation_6d(r),
                           [art]])


def test_frames_round_trip_numpy_and_torch():
    rng = np.random.default_rng(0)
    feats = np.stack([pose(rng.normal(size=3), rng.normal(size=3), 0.3) for _ in range(4)])
    pts = rng.normal(size=(4, 50, 3))
    local = G.to_object_frame(pts, feats)
    np.testing.assert_allclose(G.from_object_frame(local, feats), pts, atol=1e-12)
    r, t, art = G.object_transform(feats)
    np.testing.assert_allclose(local[1, 0], r[1].T @ (pts[1, 0] - t[1]), atol=1e-12)
    np.testing.assert_allclose(art, 0.3)
    local_t = G.to_object_frame(torch.tensor(pts), torch.tensor(feats))
    np.testing.assert_allclose(local_t.numpy(), local, atol=1e-12)
    with pytest.raises(InvalidInput) as err:
        G.object_transform(np.zeros((3, 9)))
    assert err.value.field == "obj_feat"


def test_signed_distance_world_posed_ball_and_per_frame_articulation():
    ball = objlib.get_object("ball", radius=0.03)
    feats = np.stack([pose([0.1, 0.2, 0.0]), pose([0.0, 0.0, 0.5], [math.pi / 2, 0, 0])])
    pts = np.random.default_rng(1).normal(scale=0.05, size=(2, 100, 3)) + feats[:, None, :3]
    sd, closest, normal = G.signed_distance_world(ball, pts, feats)
    r, t, _ = G.object_transform(feats)
    centres = t + np.einsum("tij,j->ti", r, [0, 0, 0.03])
    expect = np.linalg.norm(pts - centres[:, None], axis=-1) - 0.03
    np.testing.assert_allclose(sd, expect, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(closest - centres[:, None], axis=-1), 0.03,
                               atol=1e-9)
    np.testing.assert_allclose(normal, (pts - closest) / sd[..., None], atol=1e-6)
    laptop = objlib.get_object("laptop")
    feats = np.stack([pose([0, 0, 0], art=a) for a in (0.0, 1.0, 2.0)])
    pts = np.tile(np.random.default_rng(2).uniform(-0.2, 0.2, (1, 200, 3)), (3, 1, 1))
    sd, _, _ = G.signed_distance_world(laptop, pts, feats)
    for i, a in enumerate((0.0, 1.0, 2.0)):
        np.testing.assert_allclose(sd[i], laptop.signed_distance(pts[i], a)[0])
    assert not np.allclose(sd[0], sd[2])
    with pytest.raises(InvalidInput) as err:
        G.signed_distance_world(laptop, pts[:2], feats)
    assert err.value.field == "points_world"


def test_point_cloud_distance_numpy_and_torch_agree():
    ball = objlib.get_object("ball", radius=0.05)
    cloud, normals = ball.sample_surface(1024, seed=0)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.1, 0.1, (2000, 3)) + [0, 0, 0.05]
    dist, sign, idx = G.point_cloud_distance(pts, cloud, normals)
    exact = ball.signed_distance(pts)[0]
    assert np.all(dist >= np.abs(exact) - 1e-12)
    assert np.all(dist - np.abs(exact) < 0.008)  # spacing of a 1024-point cloud
    clear = np.abs(exact) > 0.01
    assert np.array_equal(sign[clear] < 0, exact[clear] < 0)
    np.testing.assert_allclose(dist, np.linalg.norm(pts - cloud[idx], axis=-1))
    d_t, s_t, i_t = G.point_cloud_distance(torch.tensor(pts), torch.tensor(cloud),
                                           torch.tensor(normals))
    np.testing.assert_allclose(d_t.numpy(), dist, atol=1e-9)
    assert np.array_equal(i_t.numpy(), idx) and np.array_equal(s_t.numpy(), sign)
    with pytest.raises(InvalidInput) as err:
        G.point_cloud_distance(pts, cloud, normals[:10])
    assert err.value.field == "cloud_normals"


def test_penetration_stats_on_planted_penetration():
    box = objlib.get_object("box", size_x=0.2, size_y=0.2, size_z=0.1)
    feats = np.stack([pose([0.5, 0, 0])] * 3)
    hand = np.zeros((3, 4, 3))
    hand[:, :, :] = [0.5, 0.0, 0.2]  # 10 cm above the box
    hand[1, 0] = [0.5, 0.0, 0.097]  # 3 mm deep
    hand[2, 0] = [0.5, 0.05, 0.099]  # 1 mm deep
    hand[2, 1] = [0.52, 0.0, 0.095]  # 5 mm deep
    stats = G.penetration_stats(box, hand, feats, threshold=0.002)
    assert stats["max_depth_m"] == pytest.approx(0.005)
    assert stats["mean_depth_m"] == pytest.approx((0.003 + 0.001 + 0.005) / 3)
    assert stats["frac_frames_above"] == pytest.approx(2 / 3)
    np.testing.assert_allclose(stats["per_frame_max"], [0.0, 0.003, 0.005], atol=1e-12)
    assert stats["num_penetrating"] == 3
    labels = G.contact_labels(box, hand, feats, threshold=0.005)
    assert labels.tolist() == [False, True, True]
    hand[0, 0] = [0.5, 0.0, 0.103]  # 3 mm above: touching within 5 mm
    assert G.contact_labels(box, hand, feats, threshold=0.005)[0]
    clear = G.penetration_stats(box, hand + [0, 0, 1.0], feats)
    assert clear["max_depth_m"] == 0 and clear["mean_depth_m"] == 0


def test_interpenetration_volume_matches_sphere_volume():
    box = objlib.get_object("box", size_x=0.2, size_y=0.2, size_z=0.2)
    feat = pose([0.3, -0.1, 0.0], [0, 0, 0.4])
    centre = np.array([0.3, -0.1, 0.1])
    r = 0.03

    def inside_sphere(points):
        return np.linalg.norm(points - centre, axis=-1) < r

    full = 4 / 3 * math.pi * r ** 3
    vol = G.interpenetration_volume(box, feat, inside_sphere, pitch=0.002)
    assert abs(vol - full) / full < 0.03
    top = np.array([0.3, -0.1, 0.2])  # sphere centred on the top face: half inside

    def half_sphere(points):
        return np.linalg.norm(points - top, axis=-1) < r

    half = G.interpenetration_volume(box, feat, half_sphere, pitch=0.002)
    assert abs(half - full / 2) / (full / 2) < 0.05
    assert G.interpenetration_volume(box, feat, lambda p: np.zeros(len(p), bool)) == 0.0
    with pytest.raises(InvalidInput) as err:
        G.interpenetration_volume(box, feat, inside_sphere, pitch=0.0)
    assert err.value.field == "pitch"


# ------------------------------------------------------------ torch losses
def plane_cloud(n_side=41, size=0.2):
    """A square grid on the plane z = 0 (through the origin), normals +z, (1, N, 3)."""
    g = torch.linspace(-size / 2, size / 2, n_side, dtype=torch.float64)
    xx, yy = torch.meshgrid(g, g, indexing="ij")
    pts = torch.stack([xx.reshape(-1), yy.reshape(-1), torch.zeros(n_side * n_side,
                                                                   dtype=torch.float64)], -1)
    nrm = torch.zeros_like(pts)
    nrm[:, 2] = 1.0
    return pts[None], nrm[None]


def hand_at(z_values, xy=(0.0, 0.0)):
    """(1, T, P, 3) hand points at the given heights."""
    z = torch.tensor(z_values, dtype=torch.float64)
    pts = torch.zeros(*z.shape, 3, dtype=torch.float64)
    pts[..., 0], pts[..., 1], pts[..., 2] = xy[0], xy[1], z
    return pts[None]


def test_penetration_loss_zero_outside_positive_inside_with_outward_gradient():
    cloud, normals = plane_cloud()
    outside = hand_at([[0.01, 0.02], [0.05, 0.1]])
    assert G.penetration_loss(outside, cloud, normals).item() == 0.0
    inside = hand_at([[0.01, -0.004], [0.02, -0.002]]).requires_grad_(True)
    loss = G.penetration_loss(inside, cloud, normals)
    assert loss.item() == pytest.approx((0.004 ** 2 + 0.002 ** 2) / 2)
    loss.backward()
    grad = inside.grad
    assert torch.isfinite(grad).all()
    assert (-grad[0, 0, 1, 2] > 0) and (-grad[0, 1, 1, 2] > 0)  # descent moves it up, out
    assert grad[0, 0, 0].abs().sum() == 0  # points outside get no gradient
    # A padded frame is ignored.
    mask = torch.tensor([[True, False]])
    masked = G.penetration_loss(inside.detach(), cloud, normals, mask)
    assert masked.item() == pytest.approx(0.004 ** 2)
    # Per-frame clouds (B, T, N, 3) give the same result.
    per_frame = G.penetration_loss(inside.detach(), cloud[:, None].expand(1, 2, -1, -1),
                                   normals[:, None].expand(1, 2, -1, -1))
    assert per_frame.item() == pytest.approx(loss.item())


def test_contact_approach_loss_only_counts_joints_within_phi():
    cloud, _ = plane_cloud()
    far = hand_at([[0.05, 0.08, 0.1]])
    assert G.contact_approach_loss(far, cloud, phi=0.02).item() == 0.0
    joints = hand_at([[0.01, 0.015, 0.1]]).requires_grad_(True)
    loss = G.contact_approach_loss(joints, cloud, phi=0.02)
    assert loss.item() == pytest.approx((0.01 + 0.015) / 3)
    loss.backward()
    assert torch.isfinite(joints.grad).all()
    assert joints.grad[0, 0, 0, 2] > 0 and joints.grad[0, 0, 2].abs().sum() == 0
    touching = hand_at([[0.0]]).requires_grad_(True)  # exactly on a cloud point
    G.contact_approach_loss(touching, cloud).backward()
    assert torch.isfinite(touching.grad).all()


def test_contact_region_loss_rewards_matching_contact():
    cloud, _ = plane_cloud()
    gt = hand_at([[0.002, 0.003, 0.05]])  # two GT contact vertices, one far
    same = G.contact_region_loss(gt, gt, cloud, tau=0.01)
    lifted = gt.clone()
    lifted[..., :2, 2] += 0.02
    worse = G.contact_region_loss(gt, lifted, cloud, tau=0.01)
    assert worse.item() > same.item() + 0.5
    far_changed = gt.clone()
    far_changed[..., 2, 2] = 0.3  # a non-contact vertex: not part of the loss
    assert G.contact_region_loss(gt, far_changed, cloud).item() == pytest.approx(same.item())
    none = hand_at([[0.05, 0.06]])
    assert G.contact_region_loss(none, none, cloud).item() == 0.0
    pred = lifted.clone().requires_grad_(True)
    G.contact_region_loss(gt, pred, cloud, tau=0.01).backward()
    assert torch.isfinite(pred.grad).all() and pred.grad[0, 0, 0, 2] > 0


def test_geometric_loss_combines_terms_and_masks():
    cloud, normals = plane_cloud()
    gt = hand_at([[0.002, 0.05], [0.003, 0.05]])
    pred = hand_at([[-0.003, 0.05], [0.5, -0.5]])  # frame 1 is padding (absurd values)
    joints = hand_at([[0.01, 0.2], [0.5, -0.5]])
    mask = torch.tensor([[True, False]])
    out = G.geometric_loss(pred, joints, gt, cloud, normals, lam=2.0, beta=3.0, gamma=0.5,
                           mask=mask)
    assert out.total.item() == pytest.approx(2.0 * out.penetration.item()
                                             + 3.0 * out.contact.item()
                                             + 0.5 * out.region.item())
    assert out.penetration.item() == pytest.approx(0.003 ** 2)
    assert out.contact.item() == pytest.approx(0.01 / 2)
    unmasked = G.geometric_loss(pred, joints, gt, cloud, normals)
    assert unmasked.penetration.item() > 0.1  # the padding frame would dominate


def test_transform_object_points_matches_numpy_and_articulation():
    laptop = objlib.get_object("laptop")
    pts, nrm = laptop.sample_surface(512, seed=0)
    moving = laptop.part_of(pts)
    assert moving.any() and not moving.all()
    feats = np.stack([pose([0.1, 0.0, 0.0], [0, 0, 0.3], 0.0),
                      pose([0.0, 0.2, 0.1], [0.2, 0, 0], 1.2)])
    feat_t = torch.tensor(feats[None], requires_grad=True)
    world, wn = G.transform_object_points(torch.tensor(pts), feat_t, torch.tensor(nrm),
                                          torch.tensor(moving), laptop.hinge)
    assert world.shape == (1, 2, 512, 3)
    np.testing.assert_allclose(world[0, 0].detach().numpy(),
                               G.from_object_frame(pts, feats[0]), atol=1e-12)
    sd, _, normal = G.signed_distance_world(laptop, world[0].detach().numpy(), feats)
    assert np.abs(sd).max() < 1e-9  # the opened screen points are still on the surface
    agree = np.sum(normal * wn[0].detach().numpy(), -1) > 0.999
    assert agree.mean() > 0.98
    world.sum().backward()
    assert torch.isfinite(feat_t.grad).all() and feat_t.grad[0, 1, 9] != 0


def test_inside_vote_agrees_with_exact_sdf_on_a_thin_object():
    """A 1024-point cloud of a phone-thin box: one nearest sample misjudges points near
    its edges (the paper's test); the vote of several agrees with the exact SDF."""
    phone = objlib.get_object("phone")
    pts, nrm = phone.sample_surface(1024, seed=0)
    lo, hi = phone.bounding_box()
    rng = np.random.default_rng(3)
    query = rng.uniform(lo - 0.05, hi + 0.05, size=(4000, 3))
    sd = phone.signed_distance(query)[0]
    as_t = [torch.as_tensor(a, dtype=torch.float64) for a in (query, pts, nrm)]
    vote = G.inside_by_vote(as_t[0][None, None], as_t[1][None], as_t[2][None])[0, 0].numpy()
    near, n1 = G._nearest_on_object(as_t[0][None, None], as_t[1][None], as_t[2][None])
    single = (((as_t[0][None, None] - near) * n1).sum(-1) < 0)[0, 0].numpy()
    far_out = sd > 0.01
    assert (vote & far_out).sum() == 0
    assert (single & far_out).sum() > 0  # the single-sample test is fooled here
    deep_in = sd < -0.002
    assert deep_in.sum() > 10 and vote[deep_in].mean() > 0.9
