"""Unit tests of the HOI tokenizer: features, codebook, model, losses, training, files."""

import json
import os

import numpy as np
import pytest
import torch

from hoigpt_ros.core.errors import HOIError, InvalidInput
from hoigpt_ros.models import features as feat
from hoigpt_ros.models.checkpoint import WEIGHTS_FILE, load_model_dir, read_config, save_model_dir
from hoigpt_ros.models.losses import LossConfig, TokenizerObjective, _recon_pair
from hoigpt_ros.models.quantizer import EMACodebook
from hoigpt_ros.models.runtime import TokenizerRuntime
from hoigpt_ros.models.synthetic import synthetic_sequence, synthetic_sequences
from hoigpt_ros.models.tokenizer import HOITokenizer, TokenizerConfig, TokenLayout
from hoigpt_ros.models.trainer import (TokenizerTrainer, initial_model, parse_config,
                                       train_tokenizer)

# Tiny models: the shared one_thread fixture avoids OpenMP oversubscription.
pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY_MODEL = dict(width=32, code_dim=32, depth=2, hand_codes=64, object_codes=64,
                  joint_codes=64, pointnet_dim=32, num_points=128)


def tiny_doc(steps=6, **model):
    """A tiny config: trains a step in a few tens of milliseconds."""
    return dict(model=dict(TINY_MODEL, **model),
                loss=dict(geo_frames=2, geo_object_points=32, geo_hand_points=32),
                train=dict(steps=steps, batch_size=4, warmup_steps=1, val_every=3,
                           val_batches=1, ckpt_every=0, log_every=2),
                data=dict(synthetic=dict(sequences=4, frames=64)))


def tiny_inputs(model, batch=2, frames=16, seed=0):
    gen = torch.Generator().manual_seed(seed)
    n = model.config.num_points
    return (torch.randn(batch, frames, 99, generator=gen),
            torch.randn(batch, frames, 99, generator=gen),
            torch.randn(batch, frames, 10, generator=gen),
            torch.randn(batch, n, 6, generator=gen))


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    torch.set_num_threads(1)
    out = str(tmp_path_factory.mktemp("run"))
    summary = train_tokenizer(tiny_doc(steps=6), out, progress=False)
    assert summary["status"] == "complete"
    return out


# ------------------------------------------------------------------ features
def test_mirror_matches_core_hand_and_is_an_involution(rng):
    from hoigpt_ros.core import hand
    x = rng.normal(size=(5, 99))
    np.testing.assert_allclose(feat.mirror_hand(x, "xz"), hand.mirror_hand_feature(x))
    for mirror in feat.MIRRORS:
        np.testing.assert_allclose(feat.mirror_hand(feat.mirror_hand(x, mirror), mirror), x)
    with pytest.raises(InvalidInput, match="mirror"):
        feat.mirror_hand(x, "yz")


@pytest.mark.parametrize("mirror,world", [("sagittal", [-1.0, 1.0, 1.0]),
                                          ("xz", [1.0, -1.0, 1.0])])
def test_mirrored_left_hand_is_the_reflected_left_hand(mirror, world):
    from hoigpt_ros.core import hand
    left = synthetic_sequence(3, 20).features()[:, :99].astype(np.float64)
    as_left = hand.hand_fk_from_feature(left, "left", 1.1).keypoints
    as_right = hand.hand_fk_from_feature(feat.mirror_hand(left, mirror), "right", 1.1).keypoints
    np.testing.assert_allclose(as_right, as_left * np.array(world), atol=1e-9)


def test_sagittal_mirror_puts_resting_hands_together():
    """Hands resting symmetrically left and right of the object coincide in model space."""
    frames = synthetic_sequence(1, 8).features().astype(np.float64)
    frames[:, 198:201] = [0.05, 0.4, 0.03]
    frames[:, 99:102] = [0.24, 0.0, 0.06]
    frames[:, 0:3] = [-0.14, 0.0, 0.06]  # mirror image of the right hand about x = 0.05
    left, right, _ = feat.to_model_space(frames)
    np.testing.assert_allclose(left[:, :3], right[:, :3], atol=1e-12)
    left_xz, right_xz, _ = feat.to_model_space(frames, mirror="xz")
    assert np.linalg.norm(left_xz[0, :3] - right_xz[0, :3]) > 0.7


def test_normalizer_records_its_mirror(tmp_path):
    frames = synthetic_sequence(6, 24).features().astype(np.float64)
    feat.Normalizer.fit([frames]).save(str(tmp_path))
    doc = json.loads((tmp_path / feat.STATS_FILE).read_text())
    assert doc["mirror"] == "sagittal" and doc["version"] == feat.STATS_VERSION
    del doc["mirror"]  # a file written before version 3
    (tmp_path / feat.STATS_FILE).write_text(json.dumps(doc))
    old = feat.Normalizer.load(str(tmp_path))
    assert old.mirror == "xz"
    np.testing.assert_allclose(old.denormalize(*old.normalize(frames)), frames, atol=1e-9)
    doc["mirror"] = "diagonal"
    (tmp_path / feat.STATS_FILE).write_text(json.dumps(doc))
    with pytest.raises(HOIError, match="mirror"):
        feat.Normalizer.load(str(tmp_path))


def test_feature_transform_is_invertible_numpy_and_torch():
    frames = synthetic_sequence(3, 40).features().astype(np.float64)
    norm = feat.Normalizer.fit([frames])
    back = norm.denormalize(*norm.normalize(frames))
    np.testing.assert_allclose(back, frames, atol=1e-9)
    t = torch.from_numpy(frames)
    np.testing.assert_allclose(norm.denormalize(*norm.normalize(t)).numpy(), frames, atol=1e-9)


def test_placement_transform_is_invertible_and_canonical():
    frames = synthetic_sequence(4, 40).features().astype(np.float64)
    place = feat.placement_of(frames)
    norm = feat.Normalizer.fit([frames], placement=True)
    np.testing.assert_allclose(norm.denormalize(*norm.normalize(frames), place), frames,
                               atol=1e-9)
    t = torch.from_numpy(frames)
    back = norm.denormalize(*norm.normalize(t), feat.placement_of(t))
    np.testing.assert_allclose(back.numpy(), frames, atol=1e-9)
    left, right, obj = feat.to_model_space(frames, place)
    np.testing.assert_allclose(obj[0, :2], 0.0, atol=1e-12)  # over the origin ...
    assert obj[0, 4] == pytest.approx(0.0, abs=1e-12)         # ... heading 0
    assert obj[0, 2] == pytest.approx(frames[0, 200])         # height kept
    # rigid: hand-object distances are unchanged
    np.testing.assert_allclose(np.linalg.norm(right[:, :3], axis=1),
                               np.linalg.norm(frames[:, 99:102] - frames[:, 198:201], axis=1))
    cond = norm.placement_condition(place)
    expect = [np.cos(place[2]), np.sin(place[2])]
    assert cond.shape == (4,) and cond[2:] == pytest.approx(expect)


def test_translation_only_placement_keeps_the_heading_and_world_axes():
    frames = synthetic_sequence(4, 40).features().astype(np.float64)
    place = feat.placement_of(frames)
    assert abs(place[2]) > 1e-3  # the test needs a turned object
    norm = feat.Normalizer.fit([frames], placement=True, placement_yaw=False)
    for x in (frames, torch.from_numpy(frames)):
        p = feat.placement_of(x)
        back = norm.denormalize(*norm.normalize(x, p), p)
        np.testing.assert_allclose(np.asarray(back), frames, atol=1e-9)
    left, right, obj = feat.to_model_space(frames, feat.heading_free(place))
    np.testing.assert_allclose(obj[0, :2], 0.0, atol=1e-12)      # over the origin ...
    np.testing.assert_allclose(obj[:, 3:10], frames[:, 201:208])  # ... rotation untouched
    np.testing.assert_allclose(right[:, :3], frames[:, 99:102] - frames[:, 198:201])
    raw_left, _, _ = feat.to_model_space(frames)
    np.testing.assert_allclose(left, raw_left)  # hands in world axes, mirrored as before
    cond = norm.placement_condition(place)
    assert cond[2:] == pytest.approx([1.0, 0.0])  # the heading is no condition


def test_placement_yaw_is_recorded_and_checked_against_the_config(tmp_path, trained_run):
    frames = synthetic_sequence(6, 24).features().astype(np.float64)
    feat.Normalizer.fit([frames], placement=True, placement_yaw=False).save(str(tmp_path))
    assert feat.Normalizer.load(str(tmp_path)).placement_yaw is False
    data = json.load(open(tmp_path / feat.STATS_FILE))
    del data["placement_yaw"]  # files written before the option: heading canonical too
    json.dump(data, open(tmp_path / feat.STATS_FILE, "w"))
    assert feat.Normalizer.load(str(tmp_path)).placement_yaw is True
    data["placement_yaw"] = "no"
    json.dump(data, open(tmp_path / feat.STATS_FILE, "w"))
    with pytest.raises(HOIError, match="placement_yaw"):
        feat.Normalizer.load(str(tmp_path))
    model = HOITokenizer(TokenizerConfig(**TINY_MODEL, placement=True))
    other = str(tmp_path / "other")
    save_model_dir(other, model, feat.Normalizer.fit([frames], placement=True,
                                                     placement_yaw=False), {})
    with pytest.raises(HOIError, match="placement_yaw"):
        load_model_dir(other)


def test_placement_normalizer_file_roundtrip(tmp_path):
    frames = synthetic_sequence(6, 24).features().astype(np.float64)
    norm = feat.Normalizer.fit([frames], placement=True)
    norm.save(str(tmp_path))
    back = feat.Normalizer.load(str(tmp_path))
    assert back.placement
    np.testing.assert_allclose(back.placement_mean, norm.placement_mean)
    assert not feat.Normalizer.fit([frames]).placement


def test_hand_translation_is_relative_to_object():
    frames = synthetic_sequence(1, 8).features().astype(np.float64)
    left, right, obj = feat.to_model_space(frames)
    np.testing.assert_allclose(right[:, :3], frames[:, 99:102] - frames[:, 198:201])
    rel_left = frames[:, 0:3] - frames[:, 198:201]
    np.testing.assert_allclose(left[:, :3], rel_left * np.array([-1, 1, 1]))
    np.testing.assert_allclose(obj, frames[:, 198:])


def test_normalizer_file_roundtrip_and_corrupt_file(tmp_path):
    norm = feat.Normalizer.fit([synthetic_sequence(2, 16).features()])
    norm.save(str(tmp_path))
    again = feat.Normalizer.load(str(tmp_path))
    np.testing.assert_allclose(again.hand_std, norm.hand_std)
    (tmp_path / feat.STATS_FILE).write_text('{"hand_mean": [1, 2]}')
    with pytest.raises(HOIError, match="hand_mean"):
        feat.Normalizer.load(str(tmp_path))


# ------------------------------------------------------------------ codebook
def test_ema_codebook_moves_used_codes_and_resets_dead_ones():
    vq = EMACodebook(8, 4, mu=0.5).train()
    gen = torch.Generator().manual_seed(0)
    base = torch.randn(8, 4, 1, generator=gen).repeat(1, 1, 4)  # 8 distinct vectors
    vq(base, gen)
    target = torch.full((2, 4, 16), 3.0)  # then all encoder outputs are one point
    for _ in range(30):
        vq(target, gen)
    # the one code in use converged to it; every dead code was reset onto the batch
    np.testing.assert_allclose(vq.codebook.numpy(), 3.0, atol=1e-3)


def test_codebook_fit_finds_the_clusters_and_keeps_its_codes_alive():
    gen = torch.Generator().manual_seed(0)
    centres = 10.0 * torch.randn(4, 3, generator=gen)
    points = (centres.repeat_interleave(50, 0) + 0.01 * torch.randn(200, 3, generator=gen))
    vq = EMACodebook(4, 3).train()
    vq.fit(points, per_batch=40, iterations=10, gen=gen)
    dist = torch.cdist(centres, vq.codebook).min(dim=1).values
    assert bool(vq.initialized) and float(dist.max()) < 0.05  # one code per cluster
    np.testing.assert_allclose(vq.code_count.numpy(), 10.0)  # 40 per batch, 1/4 each
    before = vq.codebook.clone()
    vq(points[:40].T[None], gen)  # a training step: fitted codes are not reset as dead
    assert float((vq.codebook - before).abs().max()) < 0.05
    many = EMACodebook(8, 3).train()  # more codes than clusters: none left empty
    many.fit(points, per_batch=40, iterations=10, gen=gen)
    assert len(set(many.quantize(points).tolist())) == 8


def test_quantizer_straight_through_gradient_and_commitment():
    vq = EMACodebook(16, 4).train()
    z = torch.randn(2, 4, 8, requires_grad=True)
    q, commit, idx = vq(z)
    assert idx.shape == (2, 8) and commit.item() >= 0
    q.sum().backward()
    np.testing.assert_allclose(z.grad.numpy(), 1.0)


# --------------------------------------------------------------------- model
@pytest.mark.parametrize("arch,cross,down_t,keys", [
    ("decomposed", True, 2, ("hand_left", "hand_right", "object")),
    ("decomposed", False, 2, ("hand_left", "hand_right", "object")),
    ("joint", True, 2, ("joint",)),
    ("decomposed", True, 3, ("hand_left", "hand_right", "object")),
])
def test_model_shapes(arch, cross, down_t, keys):
    torch.manual_seed(0)
    model = HOITokenizer(TokenizerConfig(architecture=arch, cross_condition=cross,
                                         down_t=down_t, **TINY_MODEL)).train()
    left, right, obj, pts = tiny_inputs(model, frames=32)
    out = model(left, right, obj, pts, mask_prob=0.2)
    assert out["left"].shape == left.shape and out["object"].shape == obj.shape
    assert tuple(out["indices"]) == keys
    assert all(v.shape == (2, 32 // 2 ** down_t) for v in out["indices"].values())
    assert hasattr(model, "obj_reenc") == (arch == "decomposed" and cross)


def test_hands_are_decoded_conditioned_on_object_tokens_only_when_cross_conditioned():
    for cross in (True, False):
        torch.manual_seed(0)
        model = HOITokenizer(TokenizerConfig(cross_condition=cross, **TINY_MODEL))
        left, right, obj, pts = tiny_inputs(model, batch=1, frames=16)
        model.train()
        model(left, right, obj, pts)  # initialises the codebooks
        model.eval()
        ids = model.encode_indices(left, right, obj, pts)
        other = dict(ids, object=(ids["object"] + 7) % 64)
        a = model.decode_indices(ids, pts)
        b = model.decode_indices(other, pts)
        changed = not torch.allclose(a[1], b[1])
        assert changed == cross
        assert not torch.allclose(a[2], b[2])  # the object always follows its tokens


def test_length_must_be_multiple_of_downsampling():
    model = HOITokenizer(TokenizerConfig(**TINY_MODEL))
    left, right, obj, pts = tiny_inputs(model, frames=18)
    with pytest.raises(InvalidInput, match="frames"):
        model.encode_indices(left, right, obj, pts)


def test_pointnet_is_frozen_and_seeded():
    a = HOITokenizer(TokenizerConfig(**TINY_MODEL)).pointnet
    torch.manual_seed(123)  # the global RNG must not matter
    b = HOITokenizer(TokenizerConfig(**TINY_MODEL)).pointnet
    assert all(not p.requires_grad for p in a.parameters())
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa, pb)


def test_config_validation_names_the_field():
    with pytest.raises(InvalidInput, match="model.widht"):
        TokenizerConfig.from_dict(dict(widht=3))
    with pytest.raises(InvalidInput, match="model.architecture"):
        TokenizerConfig.from_dict(dict(architecture="tree"))
    with pytest.raises(InvalidInput, match="loss.commit"):
        LossConfig.from_dict(dict(commit=-1))


# -------------------------------------------------------------------- losses
def test_geometric_losses_reach_the_hand_decoder():
    torch.manual_seed(0)
    seqs = synthetic_sequences(2, 16)
    frames = torch.from_numpy(np.stack([s.features() for s in seqs]))
    pts = torch.from_numpy(np.stack([np.concatenate([s.object_points[:128],
                                                     s.object_normals[:128]], -1)
                                     for s in seqs]))
    model = HOITokenizer(TokenizerConfig(**TINY_MODEL)).train()
    norm = feat.Normalizer.fit([s.features() for s in seqs])
    only_geo = LossConfig(recon_hand=0, recon_object=0, velocity=0, commit=0, penetration=1,
                          contact_approach=1, contact_region=1, mask_prob=0)
    objective = TokenizerObjective(model, norm, only_geo)
    assert objective.geometry
    total, parts = objective(frames, pts, torch.ones(2, 16, dtype=torch.bool),
                             torch.ones(2, 2), torch.Generator().manual_seed(0))
    assert {"penetration", "contact_approach", "contact_region"} <= set(parts)
    total.backward()
    grad = model.hand_dec.head[-1].weight.grad
    assert grad is not None and grad.abs().sum() > 0


def test_root_rotation_weights_only_the_wrist_rotation_columns():
    target = torch.zeros(1, 4, 99)
    weight = torch.ones(1, 4)
    for column, scaled in ((3, True), (8, True), (9, False), (0, False)):
        pred = target.clone()
        pred[..., column] = 1.0
        plain = _recon_pair(pred, target, weight, 2.0, "l1")[0]
        heavy = _recon_pair(pred, target, weight, 2.0, "l1", root_rotation=4.0)[0]
        # column weights sum 6 + 96 = 102 (translation 2), 6 + 24 + 90 = 120 (rotation 4)
        factor = (4.0 if scaled else 1.0) * 102.0 / 120.0
        assert float(heavy / plain) == pytest.approx(factor, rel=1e-6), column
    with pytest.raises(InvalidInput) as err:
        LossConfig.from_dict(dict(root_rotation=-1.0))
    assert err.value.field == "loss.root_rotation"


def test_articulation_term_is_the_squared_error_of_the_angle_column_only():
    from hoigpt_ros.models.losses import articulation_error
    target = torch.zeros(2, 4, 10)
    weight = torch.tensor([[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 0.0, 0.0]])  # 2 padded frames
    pred = target.clone()
    pred[..., :9] = 5.0  # every other column wrong: not this term's business
    assert float(articulation_error(pred, target, weight)) == 0.0
    pred[..., 9] = 3.0
    pred[1, 2:, 9] = 100.0  # padding does not count
    assert float(articulation_error(pred, target, weight)) == pytest.approx(9.0)
    with pytest.raises(InvalidInput) as err:
        LossConfig.from_dict(dict(articulation=-1.0))
    assert err.value.field == "loss.articulation"


def test_articulation_term_trains_the_decoded_angle():
    torch.manual_seed(0)
    seqs = synthetic_sequences(2, 16)
    for s in seqs:  # one lid opening over the window, one closed
        s.object[:, 9] = 0.0
    seqs[0].object[:, 9] = np.linspace(0.0, 1.4, 16)
    frames = torch.from_numpy(np.stack([s.features() for s in seqs]))
    pts = torch.randn(2, 128, 6)
    norm = feat.Normalizer.fit([s.features() for s in seqs])
    mask = torch.ones(2, 16, dtype=torch.bool)
    only = dict(recon_hand=0, recon_object=0, velocity=0, commit=0, penetration=0,
                contact_approach=0, contact_region=0, mask_prob=0)
    model = HOITokenizer(TokenizerConfig(**TINY_MODEL)).train()
    objective = TokenizerObjective(model, norm, LossConfig(articulation=1.0, **only))
    first = None
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(40):
        total, parts = objective(frames, pts, mask, torch.ones(2, 2), quantize=False)
        first = float(parts["articulation"].detach()) if first is None else first
        opt.zero_grad()
        total.backward()
        opt.step()
    assert float(parts["articulation"].detach()) < 0.3 * first


def test_keypoint_loss_is_the_world_keypoint_distance_and_trains_the_decoder():
    torch.manual_seed(0)
    seqs = synthetic_sequences(2, 16)
    frames = torch.from_numpy(np.stack([s.features() for s in seqs]))
    pts = torch.randn(2, 128, 6)
    model = HOITokenizer(TokenizerConfig(**TINY_MODEL)).train()
    norm = feat.Normalizer.fit([s.features() for s in seqs])
    only_kp = LossConfig(recon_hand=0, recon_object=0, velocity=0, commit=0, penetration=0,
                         contact_approach=0, contact_region=0, mask_prob=0, keypoints=1.0)
    objective = TokenizerObjective(model, norm, only_kp)
    mask = torch.ones(2, 16, dtype=torch.bool)
    mask[1, 8:] = False  # padded frames do not count
    total, parts = objective(frames, pts, mask, torch.ones(2, 2))
    assert float(total.detach()) == float(parts["keypoints"].detach()) > 0
    total.backward()
    grad = model.hand_dec.head[-1].weight.grad
    assert grad is not None and grad.abs().sum() > 0
    # the decoded object pose is detached: without the cross-conditioning path nothing
    # of this term reaches the object decoder (it is trained by its own loss)
    naive = HOITokenizer(TokenizerConfig(**TINY_MODEL, cross_condition=False)).train()
    TokenizerObjective(naive, norm, only_kp)(frames, pts, mask, torch.ones(2, 2))[0].backward()
    obj_grad = naive.obj_dec.head[-1].weight.grad
    assert obj_grad is None or float(obj_grad.abs().sum()) == 0.0
    assert float(naive.hand_dec.head[-1].weight.grad.abs().sum()) > 0
    # zero for a perfect reconstruction; a 1 cm wrist shift on real frames costs 1 cm
    shifted = frames.clone()
    shifted[..., 99:102] += torch.tensor([0.01, 0.0, 0.0], dtype=frames.dtype)
    shifted[1, 8:, 99:102] += 0.5  # padded frames: ignored
    dist = objective._keypoints(shifted, frames, mask.to(frames.dtype), torch.ones(2, 2), None)
    assert float(dist) == pytest.approx(0.5, abs=1e-6)  # mean of left 0 and right 1 cm
    objective.loss_cfg.keypoint_frames = 4
    dist = objective._keypoints(shifted, frames, mask.to(frames.dtype), torch.ones(2, 2),
                                torch.Generator().manual_seed(0))
    assert float(dist) == pytest.approx(0.5, abs=1e-6)
    with pytest.raises(InvalidInput, match="loss.keypoint_frames"):
        LossConfig.from_dict(dict(keypoint_frames=2.5))


# ------------------------------------------------------------------ training
def test_training_reduces_the_reconstruction_loss(tmp_path):
    doc = tiny_doc(steps=50)
    doc["train"].update(lr=3e-3, batch_size=8, decay_at=[], val_every=0)
    doc["loss"].update(penetration=0, contact_approach=0, contact_region=0, mask_prob=0)
    doc["data"]["synthetic"]["sequences"] = 8
    trainer = TokenizerTrainer(doc, str(tmp_path), progress=False)
    history = [trainer.train_step() for _ in range(50)]
    trainer.close()

    def recon(parts):
        return parts["recon_hand"] + parts["recon_object"]
    early = np.mean([recon(p) for p in history[:3]])
    late = np.mean([recon(p) for p in history[-3:]])
    assert late < 0.85 * early


def test_resume_continues_exactly_like_an_uninterrupted_run(tmp_path):
    straight = str(tmp_path / "straight")
    chunked = str(tmp_path / "chunked")
    train_tokenizer(tiny_doc(steps=6), straight, progress=False)
    first = train_tokenizer(tiny_doc(steps=6), chunked, max_steps=3, progress=False)
    assert first["status"] == "paused" and first["step"] == 3
    second = train_tokenizer(tiny_doc(steps=6), chunked, resume=True, progress=False)
    assert second["status"] == "complete" and second["step"] == 6
    a, b = load_model_dir(straight)[0].state_dict(), load_model_dir(chunked)[0].state_dict()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    assert os.path.getsize(os.path.join(chunked, "train.log")) > 0


def test_branch_matches_a_run_from_scratch_and_refuses_other_changes(tmp_path):
    from hoigpt_ros.models.trainer import branch_run

    def doc(**loss):
        d = tiny_doc(steps=6)
        d["loss"] = dict(d["loss"], geo_start_step=4, **loss)
        return d
    base, branch, scratch = (str(tmp_path / n) for n in ("base", "branch", "scratch"))
    train_tokenizer(doc(), base, max_steps=4, progress=False)
    assert branch_run(base, branch, doc(penetration=0.0)) == 4
    train_tokenizer(doc(penetration=0.0), branch, resume=True, progress=False)
    train_tokenizer(doc(penetration=0.0), scratch, progress=False)
    a, b = load_model_dir(branch)[0].state_dict(), load_model_dir(scratch)[0].state_dict()
    for key in a:  # the geometric weight acts from step 4 on: the branch is exact
        assert torch.equal(a[key], b[key]), key
    assert read_config(branch)["loss"]["penetration"] == 0.0
    other = tiny_doc(steps=6)
    other["train"] = dict(other["train"], lr=1e-3)
    with pytest.raises(InvalidInput) as err:
        branch_run(base, str(tmp_path / "x"), dict(other, loss=doc()["loss"]))
    assert err.value.field == "branch_from"
    train_tokenizer(doc(), base, resume=True, progress=False)  # now past geo_start_step
    with pytest.raises(InvalidInput, match="past geo_start_step"):
        branch_run(base, str(tmp_path / "y"), doc(contact_region=0.0))


def test_keep_steps_keeps_a_usable_model_of_that_step(tmp_path):
    doc = tiny_doc(steps=4)
    doc["train"]["keep_steps"] = [2]
    kept_run, short_run = str(tmp_path / "kept"), str(tmp_path / "short")
    train_tokenizer(doc, kept_run, progress=False)
    train_tokenizer(tiny_doc(steps=4), short_run, max_steps=2, progress=False)
    kept = os.path.join(kept_run, "step_2")
    a, b = load_model_dir(kept)[0].state_dict(), load_model_dir(short_run)[0].state_dict()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    assert read_config(kept)["meta"]["step"] == 2
    rt = TokenizerRuntime(kept)
    assert rt.backend == "onnxruntime"
    seq = synthetic_sequence(1, 32)
    assert rt.reconstruct(seq).num_frames == 32
    doc["train"]["keep_steps"] = [0]
    with pytest.raises(InvalidInput) as err:
        TokenizerTrainer(doc, str(tmp_path / "bad"), progress=False)
    assert err.value.field == "train.keep_steps"


def test_init_from_starts_a_new_run_from_a_model_and_checks_its_config(tmp_path):
    source, tuned = str(tmp_path / "source"), str(tmp_path / "tuned")
    train_tokenizer(tiny_doc(steps=3), source, progress=False)
    doc = tiny_doc(steps=2)
    doc["name"] = "tuned"
    summary = train_tokenizer(doc, tuned, max_steps=0, progress=False, init_from=source)
    assert summary["step"] == 0
    a, b = load_model_dir(source)[0].state_dict(), load_model_dir(tuned)[0].state_dict()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    np.testing.assert_array_equal(feat.Normalizer.load(tuned).hand_mean,
                                  feat.Normalizer.load(source).hand_mean)
    train_tokenizer(doc, tuned, resume=True, progress=False)
    meta = read_config(tuned)["meta"]
    assert meta["step"] == 2 and meta["initialized_at_step"] == 3
    assert meta["initialized_from"] == "source"  # its name (no config name: the folder)
    doc["train"]["keep_steps"] = [1]
    train_tokenizer(doc, str(tmp_path / "kept"), progress=False, init_from=source)
    assert read_config(str(tmp_path / "kept" / "step_1"))["meta"]["initialized_at_step"] == 3
    with open(os.path.join(tuned, "MODEL_CARD.md"), encoding="utf-8") as fh:
        assert "Initialised from: `source` at its step 3" in fh.read()
    trained = load_model_dir(tuned)[0].state_dict()
    assert any(not torch.equal(trained[k], a[k]) for k in a)  # it did train on
    other = tiny_doc(steps=2, width=24)
    with pytest.raises(InvalidInput) as err:
        train_tokenizer(other, str(tmp_path / "x"), progress=False, init_from=source)
    assert err.value.field == "model.width"
    # the codebooks' update settings may change: same weights, the new EMA and threshold
    relaxed = tiny_doc(steps=1, reset_threshold=0.25, ema_mu=0.95)
    model = initial_model(source, parse_config(relaxed)[0])[0]
    assert (model.hand_vq.reset_threshold, model.obj_vq.reset_threshold) == (0.25, 0.25)
    assert model.hand_vq.mu == model.obj_vq.mu == 0.95 and model.config.ema_mu == 0.95
    for key, value in model.state_dict().items():
        assert torch.equal(value, a[key]), key


def test_quantize_start_step_warms_up_without_codebooks_then_fits_them(tmp_path):
    doc = tiny_doc(steps=3)
    doc["loss"]["quantize_start_step"] = 2
    doc["train"]["fit_windows"] = 3  # of the tiny set's 4 windows
    trainer = TokenizerTrainer(doc, str(tmp_path / "run"), progress=False)
    try:
        for _ in range(2):  # warm-up: the codebooks are untouched (never initialised)
            parts = trainer.train_step()
            assert parts["commit"] == 0.0 and not bool(trainer.model.hand_vq.initialized)
        trainer.train_step()  # fits the codebooks by k-means, then quantises
        for key in ("hand_left", "object"):
            vq = trainer.model.codebook(key)
            assert bool(vq.initialized) and float(vq.code_count.sum()) > 0
        assert trainer.model.hand_vq.codebook.abs().sum() > 0
        assert trainer.quantizing
    finally:
        trainer.close()
    bad = tiny_doc()
    bad["loss"]["quantize_start_step"] = 1.5
    with pytest.raises(InvalidInput) as err:
        TokenizerTrainer(bad, str(tmp_path / "bad"), progress=False)
    assert err.value.field == "loss.quantize_start_step"
    bad = tiny_doc()
    bad["train"]["fit_windows"] = 0
    with pytest.raises(InvalidInput) as err:
        TokenizerTrainer(bad, str(tmp_path / "bad2"), progress=False)
    assert err.value.field == "train.fit_windows"


def test_codebook_freeze_step_stops_the_codebook_updates(tmp_path):
    doc = tiny_doc(steps=4)
    doc["loss"].update(quantize_start_step=1, codebook_freeze_step=2)
    trainer = TokenizerTrainer(doc, str(tmp_path / "run"), progress=False)
    try:
        trainer.train_step()
        trainer.train_step()  # step 1: fitted, then one EMA update
        before = {k: v.clone() for k, v in trainer.model.hand_vq.state_dict().items()}
        encoder = trainer.model.hand_enc.inp.weight.clone()
        trainer.train_step()  # step 2: frozen
        for key, value in trainer.model.hand_vq.state_dict().items():
            assert torch.equal(value, before[key]), key
        assert not torch.equal(trainer.model.hand_enc.inp.weight, encoder)  # still trains
    finally:
        trainer.close()
    bad = tiny_doc()
    bad["loss"].update(quantize_start_step=3, codebook_freeze_step=3)
    with pytest.raises(InvalidInput) as err:
        TokenizerTrainer(bad, str(tmp_path / "bad"), progress=False)
    assert err.value.field == "loss.codebook_freeze_step"


def test_init_from_may_resize_codebooks_that_it_refits(trained_run, tmp_path):
    bigger = tiny_doc(steps=2, hand_codes=128)
    with pytest.raises(InvalidInput, match="quantize_start_step") as err:
        TokenizerTrainer(bigger, str(tmp_path / "no"), progress=False, init_from=trained_run)
    assert err.value.field == "model.hand_codes"
    bigger["loss"]["quantize_start_step"] = 1
    trainer = TokenizerTrainer(bigger, str(tmp_path / "run"), progress=False,
                               init_from=trained_run)
    try:
        source = load_model_dir(trained_run)[0].state_dict()
        state = trainer.model.state_dict()
        assert state["hand_vq.codebook"].shape == (128, 32)
        assert not bool(trainer.model.hand_vq.initialized)
        for key, value in source.items():  # all else carried over, the object codebook too
            if not key.startswith("hand_vq."):
                assert torch.equal(state[key], value), key
        trainer.train_step()
        trainer.train_step()  # fitted by k-means to the carried-over encoder's latents
        assert bool(trainer.model.hand_vq.initialized)
        assert trainer.model.hand_vq.codebook.abs().sum() > 0
    finally:
        trainer.close()


def test_init_from_adds_decoder_context_blocks_that_start_as_the_identity(trained_run,
                                                                          tmp_path):
    source = load_model_dir(trained_run)[0].eval()
    deeper = tiny_doc(steps=2, decoder_context=2)
    trainer = TokenizerTrainer(deeper, str(tmp_path / "run"), progress=False,
                               init_from=trained_run)
    try:
        model = trainer.model.eval()
        assert len(model.hand_dec.context) == 2 and len(model.obj_dec.context) == 2
        inputs = tiny_inputs(model)
        with torch.no_grad():
            want, got = source(*inputs), model(*inputs)
        for key in ("left", "right", "object"):
            assert torch.equal(want[key], got[key]), key
        model.train()
        trainer.train_step()
        assert trainer.model.hand_dec.context[0].proj.weight.abs().sum() > 0  # it trains
        trainer.save("complete")
    finally:
        trainer.close()
    shallower = tiny_doc(steps=2)
    with pytest.raises(InvalidInput) as err:
        TokenizerTrainer(shallower, str(tmp_path / "no"), progress=False,
                         init_from=str(tmp_path / "run"))
    assert err.value.field == "model.decoder_context"
    with pytest.raises(InvalidInput) as err:
        TokenizerConfig.from_dict(dict(decoder_context=-1))
    assert err.value.field == "model.decoder_context"


def test_decoder_only_training_keeps_encoders_and_codebooks(trained_run, tmp_path):
    doc = tiny_doc(steps=3, decoder_context=1)
    doc["train"]["trainable"] = "decoder"
    trainer = TokenizerTrainer(doc, str(tmp_path / "run"), progress=False,
                               init_from=trained_run)
    try:
        before = {k: v.clone() for k, v in trainer.model.state_dict().items()}
        trainer.train_step()
        trainer.train_step()
        after = trainer.model.state_dict()
        frozen = HOITokenizer.ENCODER_PARTS + ("hand_vq", "obj_vq", "pointnet")
        for key, value in before.items():
            if key.split(".")[0] in frozen:
                assert torch.equal(after[key], value), key
        for key in ("hand_dec.context.0.proj.weight", "obj_dec.head.2.weight",
                    "hand_fuse.weight", "side_dec"):
            assert not torch.equal(after[key], before[key]), key
    finally:
        trainer.close()
    for train, loss in ((dict(trainable="encoder"), {}),
                        (dict(trainable="decoder"), dict(quantize_start_step=2))):
        bad = tiny_doc()
        bad["train"].update(train)
        bad["loss"].update(loss)
        with pytest.raises(InvalidInput) as err:
            parse_config(bad)
        assert err.value.field == "train.trainable"


def test_time_budget_pauses_resumably(tmp_path):
    out = str(tmp_path / "run")
    summary = train_tokenizer(tiny_doc(steps=50), out, max_minutes=1e-9, progress=False)
    assert summary["status"] == "paused" and summary["step"] == 1
    assert os.path.isfile(os.path.join(out, "train_state.pt"))


def test_train_cli_on_a_corpus_directory(tmp_path):
    from hoigpt_ros.cli import main
    from hoigpt_ros.data.corpus_io import write_corpus
    seqs = (synthetic_sequences(4, 64, 0, "train") + synthetic_sequences(2, 64, 50, "val")
            + synthetic_sequences(2, 64, 90, "test"))
    corpus = str(tmp_path / "corpus")
    write_corpus(seqs, corpus)
    out = str(tmp_path / "run")
    code = main(["train", "tokenizer", "--config",
                 os.path.join(REPO, "config", "tokenizer", "tiny.yaml"), "--data", corpus,
                 "--out", out, "--max-steps", "2", "--no-progress"])
    assert code == 0
    model, _, doc = load_model_dir(out)
    # the model directory names the corpus by its manifest, never by this machine's path
    assert doc["meta"]["step"] == 2 and "sequences (corpus)" in doc["meta"]["data"]
    assert str(tmp_path) not in doc["meta"]["data"]
    assert model.config.width == 32
    code = main(["eval", "tokenizer", "--runs", out, "--data", corpus, "--split", "test",
                 "--iv-stride", "32"])
    assert code == 0


def test_train_cli_rejects_a_missing_corpus(tmp_path, capsys):
    from hoigpt_ros.cli import main
    code = main(["train", "tokenizer", "--config",
                 os.path.join(REPO, "config", "tokenizer", "tiny.yaml"), "--data",
                 str(tmp_path / "nope"), "--out", str(tmp_path / "run")])
    assert code == 2 and "data" in capsys.readouterr().err


def test_train_cli_refuses_init_from_with_resume_or_a_missing_model(tmp_path, capsys):
    from hoigpt_ros.cli import main
    tiny = os.path.join(REPO, "config", "tokenizer", "tiny.yaml")
    code = main(["train", "tokenizer", "--config", tiny, "--out", str(tmp_path / "run"),
                 "--init-from", str(tmp_path), "--resume"])
    assert code == 2 and "init_from" in capsys.readouterr().err
    code = main(["train", "tokenizer", "--config", tiny, "--out", str(tmp_path / "run"),
                 "--init-from", str(tmp_path / "nope")])
    assert code == 2 and "no such model directory" in capsys.readouterr().err


# ----------------------------------------------------------- files / tokens
def test_model_directory_roundtrip_without_pickle(trained_run, tmp_path):
    model, norm, doc = load_model_dir(trained_run)
    copy = str(tmp_path / "copy")
    save_model_dir(copy, model, norm, {k: v for k, v in doc.items() if k != "meta"})
    assert sorted(os.listdir(copy)) == ["config.yaml", "model.safetensors",
                                        "normalization.json"]
    again = load_model_dir(copy)[0]
    left, right, obj, pts = tiny_inputs(model, batch=1, frames=16)
    a = model.encode_indices(left, right, obj, pts)
    b = again.encode_indices(left, right, obj, pts)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_truncated_weights_raise_naming_the_file(trained_run, tmp_path):
    model, norm, doc = load_model_dir(trained_run)
    broken = str(tmp_path / "broken")
    save_model_dir(broken, model, norm, {})
    path = os.path.join(broken, WEIGHTS_FILE)
    data = open(path, "rb").read()
    open(path, "wb").write(data[:len(data) // 2])
    with pytest.raises(HOIError, match=WEIGHTS_FILE):
        load_model_dir(broken)


def test_mismatched_tensor_shape_raises_naming_the_tensor(trained_run, tmp_path):
    model, norm, _ = load_model_dir(trained_run)
    other = str(tmp_path / "other")
    save_model_dir(other, model, norm, {})
    wider = HOITokenizer(TokenizerConfig(**dict(TINY_MODEL, hand_codes=32)))
    from safetensors.torch import save_file
    save_file({k: v.contiguous() for k, v in wider.state_dict().items()},
              os.path.join(other, WEIGHTS_FILE))
    with pytest.raises(HOIError, match=r"model\.safetensors.*hand_vq\.codebook"):
        load_model_dir(other)


def test_placement_mismatch_between_config_and_statistics_is_refused(trained_run, tmp_path):
    model, _, _ = load_model_dir(trained_run)
    other = str(tmp_path / "other")
    frames = synthetic_sequence(6, 24).features()
    save_model_dir(other, model, feat.Normalizer.fit([frames], placement=True), {})
    with pytest.raises(HOIError, match="placement"):
        load_model_dir(other)


def test_token_layout_flatten_unflatten():
    layout = TokenLayout(hand_codes=64, object_codes=32, offset=1000)
    tokens = dict(hand_left=[1, 2], hand_right=[3, 63], object=[0, 31])
    ids = layout.flatten(tokens)
    assert ids == [layout.hoi_start, 1001, 1003, 1064, 1002, 1063, 1095, layout.hoi_end]
    back = layout.unflatten(ids)
    assert {k: v.tolist() for k, v in back.items()} == tokens
    assert len(layout.token_strings()) == layout.size == 64 + 32 + 3
    with pytest.raises(InvalidInput, match="tokens"):
        layout.unflatten([1001, 1002, 1003])  # an object slot holding a hand id
    with pytest.raises(InvalidInput, match="tokens.object"):
        layout.flatten(dict(tokens, object=[0, 32]))


def test_runtime_encode_decode_api(trained_run):
    rt = TokenizerRuntime(trained_run, backend="torch")
    seq = synthetic_sequence(77, 50)
    tokens = rt.encode(seq)
    assert set(tokens) == {"hand_left", "hand_right", "object"}
    assert all(v.shape == (13,) and v.dtype == np.int64 for v in tokens.values())
    rec = rt.decode(tokens, seq.object_points, seq.object_normals, num_frames=50)
    rec.validate()
    assert rec.num_frames == 50 and rec.object_points is not None
    assert rt.decode(tokens, seq.object_points).num_frames == 52
    with pytest.raises(InvalidInput, match="tokens.object"):
        rt.decode(dict(tokens, object=tokens["object"][:-1] * 0 + 999), seq.object_points)
    with pytest.raises(InvalidInput, match="object_points"):
        bad = seq.copy()
        bad.object_points = None
        rt.encode(bad)


def test_eval_table_rows_with_and_without_refinement(trained_run):
    from hoigpt_ros.models.evaluate import evaluate_runs, format_table
    seqs = synthetic_sequences(2, 32, seed=300)
    rows = evaluate_runs([trained_run], seqs, iv_stride=16, refine="both")
    assert [r.get("refined") for r in rows] == [None, False, True]
    gt, plain, refined = rows
    assert gt["mpjpe_mm"] == 0.0 and plain["mpjpe_mm"] > 0.0
    assert refined["pen_mm"] <= plain["pen_mm"] + 1e-9
    assert plain["usage_%"] == refined["usage_%"]  # the same tokens
    table = format_table(rows)
    name = os.path.basename(trained_run)
    assert f"{name} +refine" in table and "contact refinement" in table
    assert "Opening deg" in table and all("opening_deg" in r for r in rows)
    with pytest.raises(InvalidInput, match="refine"):
        evaluate_runs([trained_run], seqs, refine="sometimes")


def test_opening_error_counts_only_sequences_whose_object_opens():
    from hoigpt_ros.models.evaluate import reconstruction_errors
    gt = synthetic_sequence(5, 20)
    gt.object[:, 9] = 0.0
    closed = gt.copy()
    assert "opening_deg" not in reconstruction_errors(gt, closed)  # nothing opens
    gt.object[:, 9] = np.linspace(0.0, 1.0, 20)  # a lid opened by 1 rad
    errors = reconstruction_errors(gt, closed)  # ... decoded as never opening
    assert errors["opening_deg"] == pytest.approx(np.degrees(0.5))
    assert errors["artic_deg"] == errors["opening_deg"]


def test_runtime_decode_refines_on_request_and_keeps_the_hand_scale(trained_run):
    rt = TokenizerRuntime(trained_run, backend="torch")
    assert rt.refine_config.enabled is False  # the tiny run's config has no refine section
    seq = synthetic_sequence(78, 32)
    seq.hand_scale[:] = (0.9, 1.1)
    tokens = rt.encode(seq)
    args = (tokens, seq.object_points, seq.object_normals, 32, 30.0, "", None)
    plain = rt.decode(*args, seq.hand_scale)
    assert rt.last_refine_report is None
    np.testing.assert_allclose(plain.hand_scale, [0.9, 1.1])
    refined = rt.decode(*args, seq.hand_scale, refine=True)
    report = rt.last_refine_report
    assert report is not None
    moved = sum(int(np.count_nonzero(np.any(getattr(refined, s) != getattr(plain, s), 1)))
                for s in ("left", "right"))
    assert moved == report["frames_moved"]  # the report says what changed
    np.testing.assert_array_equal(refined.right[:, 3:], plain.right[:, 3:])
    np.testing.assert_array_equal(refined.object, plain.object)
    # a model whose config turns the refinement on decodes without normals unrefined
    rt.refine_config.enabled = True
    assert rt.decode(tokens, seq.object_points, None, 32).num_frames == 32
    assert rt.last_refine_report is None
    rt.decode(*args, seq.hand_scale)
    assert rt.last_refine_report is not None
    rt.refine_config.enabled = False
    with pytest.raises(InvalidInput, match="hand_scale"):
        rt.decode(*args, (1.0, -1.0))
    with pytest.raises(InvalidInput, match="object_normals"):
        rt.decode(tokens, seq.object_points, None, refine=True)
