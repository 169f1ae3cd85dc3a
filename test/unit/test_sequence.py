"""The HOI sequence type: layout, validation with named fields, save/load."""

import numpy as np
import pytest

from hoigpt_ros.core import sequence as sq
from hoigpt_ros.core.errors import InvalidInput
from conftest import random_sequence

pytestmark = pytest.mark.unit


def test_layout_constants():
    assert sq.FRAME_DIM == 208 and sq.HAND_DIM == 99 and sq.OBJECT_DIM == 10
    assert (sq.LEFT.start, sq.RIGHT.start, sq.OBJECT.start, sq.OBJECT.stop) == (0, 99, 198, 208)


def test_features_roundtrip(rng):
    seq = random_sequence(rng)
    feats = seq.features()
    assert feats.shape == (12, 208)
    back = sq.HOISequence.from_features(feats, fps=seq.fps)
    np.testing.assert_array_equal(back.features(), feats)


def test_hand_and_object_pack_unpack(rng):
    seq = random_sequence(rng)
    trans, rotmats = sq.split_hand_feature(seq.right.astype(np.float64))
    np.testing.assert_allclose(sq.hand_feature(trans, rotmats), seq.right, atol=1e-6)
    t, r, a = sq.split_object_feature(seq.object.astype(np.float64))
    np.testing.assert_allclose(sq.object_feature(t, r, a), seq.object, atol=1e-6)


@pytest.mark.parametrize("mutate, field", [
    (lambda s: setattr(s, "fps", 0.0), "fps"),
    (lambda s: setattr(s, "fps", -30.0), "fps"),
    (lambda s: s.left.__setitem__((3, 5), np.nan), "left"),
    (lambda s: s.object.__setitem__((0, 0), np.inf), "object"),
    (lambda s: setattr(s, "right", s.right[:, :98]), "right"),
    (lambda s: setattr(s, "object", s.object[:-1]), "object"),
    (lambda s: s.time.__setitem__(4, s.time[3]), "time"),
    (lambda s: setattr(s, "contact", s.contact[:, :1]), "contact"),
    (lambda s: setattr(s, "hand_scale", np.array([1.0, 0.0])), "hand_scale"),
])
def test_validation_names_the_field(rng, mutate, field):
    seq = random_sequence(rng)
    seq.validate()
    mutate(seq)
    with pytest.raises(InvalidInput) as info:
        seq.validate()
    assert info.value.field == field
    assert field in str(info.value)


def test_zero_frames_rejected():
    seq = sq.HOISequence(left=np.zeros((0, 99)), right=np.zeros((0, 99)),
                         object=np.zeros((0, 10)))
    with pytest.raises(InvalidInput, match="left"):
        seq.validate()


def test_save_load_exact(rng, tmp_path):
    seq = random_sequence(rng)
    seq.object_points = rng.normal(size=(32, 3)).astype(np.float32)
    path = seq.save(str(tmp_path / "s.npz"))
    back = sq.HOISequence.load(path)
    for name in ("left", "right", "object", "contact", "time", "hand_scale", "object_points"):
        np.testing.assert_array_equal(getattr(back, name), getattr(seq, name))
    assert back.captions == seq.captions and back.object_id == "box"
    assert back.meta == seq.meta and back.fps == seq.fps


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(InvalidInput, match="no such file"):
        sq.HOISequence.load(str(tmp_path / "missing.npz"))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InvalidInput, match="bad.npz"):
        sq.HOISequence.load(str(bad))
    np.savez(tmp_path / "nokey.npz", left=np.zeros((1, 99)))
    with pytest.raises(InvalidInput, match="right"):
        sq.HOISequence.load(str(tmp_path / "nokey.npz"))


def test_slice_rebases_time(rng):
    seq = random_sequence(rng)
    part = seq.slice(3, 8)
    assert part.num_frames == 5 and part.time[0] == 0.0
    np.testing.assert_array_equal(part.left, seq.left[3:8])


def test_rest_sequence_is_valid():
    seq = sq.rest_sequence(5)
    seq.validate()
    np.testing.assert_allclose(seq.left[0, 3:9], [1, 0, 0, 0, 1, 0])


def test_copy_and_slice_do_not_share_memory_with_the_original(rng):
    seq = random_sequence(rng, 12)
    seq.object_points = rng.normal(size=(16, 3))
    seq.meta["spec"] = {"radius": 0.03}
    for other in (seq.copy(), seq.slice(2, 8)):
        other.left[:] = 7.0
        other.object[:] = 7.0
        other.contact[:] = True
        other.object_points[:] = 7.0
        other.meta["spec"]["radius"] = 1.0
    assert not np.any(seq.left == 7.0) and not np.any(seq.object == 7.0)
    assert not np.any(seq.object_points == 7.0)
    assert seq.meta["spec"]["radius"] == 0.03


def test_longest_run_counts_the_longest_true_stretch():
    from hoigpt_ros.core.sequence import longest_run
    assert longest_run(np.array([], bool)) == 0
    assert longest_run(np.array([0, 0, 0], bool)) == 0
    assert longest_run(np.array([1, 1, 0, 1, 1, 1, 0, 1], bool)) == 3
    assert longest_run(np.ones(5, bool)) == 5
