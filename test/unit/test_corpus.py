"""The procedural corpus: determinism, physics rules, captions, splits, CLI."""

import numpy as np
import pytest

from hoigpt_ros.cli import main as hoigpt_main
from hoigpt_ros.core import geometry, hand, objects
from hoigpt_ros.core.sequence import HOISequence
from hoigpt_ros.data.captions import hand_phrase, hands_from_contact
from hoigpt_ros.data.corpus_io import CorpusReader, write_corpus
from hoigpt_ros.data.procedural import (MAX_FRAME_PENETRATION_M, TABLE_SLACK_M, VERBS,
                                        CorpusConfig, generate_sequence, iter_sequences)

pytestmark = pytest.mark.unit

CONFIG = CorpusConfig(seed=11, unseen_fraction=0.3)
NUM = 20


@pytest.fixture(scope="module")
def corpus():
    return [generate_sequence(i, CONFIG) for i in range(NUM)]


def test_same_seed_same_arrays_any_worker_count(corpus):
    again = list(iter_sequences(3, CONFIG, workers=2))
    for a, b in zip(corpus[:3], again):
        np.testing.assert_array_equal(a.features(), b.features())
        np.testing.assert_array_equal(a.contact, b.contact)
        assert a.captions == b.captions and a.meta == b.meta
    other = generate_sequence(0, CorpusConfig(seed=12))
    assert other.features().shape != corpus[0].features().shape or not np.array_equal(
        other.features(), corpus[0].features())


def test_sequences_are_valid_and_within_duration(corpus):
    for seq in corpus:
        seq.validate()
        assert seq.fps == 30.0 and 2.0 <= seq.duration <= 12.0
        assert 1 <= len(seq.meta["segments"]) <= 4
        assert {s["verb"] for s in seq.meta["segments"]} <= set(VERBS)
        assert seq.object_points.shape == (1024, 3) and seq.object_normals.shape == (1024, 3)
        obj = objects.object_from_spec(seq.meta["object_spec"])
        assert obj.id == seq.object_id


def test_object_rests_unless_held_and_moves_only_in_contact(corpus):
    for seq in corpus:
        obj = seq.object.astype(np.float64)
        moved = np.zeros(seq.num_frames, dtype=bool)
        moved[1:] = np.abs(np.diff(obj, axis=0)).max(axis=1) > 1e-6
        touching = seq.contact.any(axis=1)
        assert not np.any(moved & ~touching), seq.meta["id"]
        free = ~touching
        assert np.all(np.abs(obj[free, 2]) < 1e-3), seq.meta["id"]  # base on the table
        still = free.copy()
        still[1:] &= free[:-1]
        assert not np.any(moved & still)


def _hand_points(seq, side):
    fk = hand.hand_fk_from_feature(seq.hand(side).astype(np.float64), side)
    return np.asarray(hand.hand_surface(fk)[0])


def test_penetration_under_2mm_in_95_percent_of_frames(corpus):
    over, total = 0, 0
    for seq in corpus:
        obj = objects.object_from_spec(seq.meta["object_spec"])
        frames = np.arange(0, seq.num_frames, 4)
        feats = seq.object[frames].astype(np.float64)
        worst = np.zeros(len(frames))
        for side in ("left", "right"):
            pts = _hand_points(seq, side)[frames]
            stats = geometry.penetration_stats(obj, pts, feats)
            worst = np.maximum(worst, stats["per_frame_max"])
        over += int(np.sum(worst > 0.002))
        total += len(frames)
    assert over / total <= 0.05


def test_no_frame_deep_in_the_object_or_below_the_table(corpus):
    """Generator 1.1: single-frame spikes (release phases of 1.0) are redrawn."""
    for seq in corpus:
        assert seq.meta["max_penetration_m"] <= MAX_FRAME_PENETRATION_M, seq.meta["id"]
        for side in ("left", "right"):
            fk = hand.hand_fk_from_feature(seq.hand(side).astype(np.float64), side)
            assert np.asarray(fk.keypoints)[..., 2].min() >= -TABLE_SLACK_M, seq.meta["id"]


def test_contact_labels_match_geometry(corpus):
    seq = corpus[0]
    obj = objects.object_from_spec(seq.meta["object_spec"])
    frames = np.arange(0, seq.num_frames, 3)
    for col, side in enumerate(("left", "right")):
        labels = geometry.contact_labels(obj, _hand_points(seq, side)[frames],
                                         seq.object[frames].astype(np.float64))
        assert np.array_equal(labels, seq.contact[frames, col])


def test_caption_hand_wording_follows_contact(corpus):
    for seq in corpus:
        assert len(seq.captions) >= 4
        third_person = seq.captions[1]
        position = 0
        for seg in seq.meta["segments"]:
            hands = hands_from_contact(seq.contact[seg["start"]:seg["end"]])
            assert hands == seg["hands"]
            phrase = hand_phrase(hands)
            found = third_person.find(phrase, position)
            assert found >= 0, (third_person, phrase)
            position = found + len(phrase)
        held = seq.meta["heldout_captions"]
        assert len(held) >= 4 and not set(held) & set(seq.captions)


def test_splits_disjoint_and_unseen_objects_never_in_train(corpus, tmp_path):
    write_corpus(corpus, str(tmp_path))
    reader = CorpusReader(str(tmp_path))
    splits = {s: set(reader.ids(s)) for s in ("train", "val", "test", "unseen_object")}
    assert sum(len(v) for v in splits.values()) == NUM
    for a in splits:
        for b in splits:
            assert a == b or not splits[a] & splits[b]
    train_objects = {reader.entry(i)["object_id"] for i in splits["train"]}
    unseen_objects = {reader.entry(i)["object_id"] for i in splits["unseen_object"]}
    assert splits["unseen_object"], "fixture should hold unseen-object sequences"
    assert unseen_objects <= set(CONFIG.unseen_objects)
    assert not train_objects & set(CONFIG.unseen_objects)


def test_procedural_corpus_round_trip_exact(corpus, tmp_path):
    write_corpus(corpus[:5], str(tmp_path), shard_size=2)
    reader = CorpusReader(str(tmp_path))
    for seq in corpus[:5]:
        back = reader.get(seq.meta["id"])
        np.testing.assert_array_equal(back.features(), seq.features())
        np.testing.assert_array_equal(back.contact, seq.contact)
        np.testing.assert_array_equal(back.object_points, seq.object_points)
        assert back.captions == seq.captions and back.meta == seq.meta


def test_cli_synth_stats_export(tmp_path, capsys):
    out = tmp_path / "corpus"
    assert hoigpt_main(["data", "synth", "--out", str(out), "--num", "3", "--seed", "5",
                        "--workers", "1", "--quiet"]) == 0
    assert hoigpt_main(["data", "stats", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "verb (segments)" in printed and "frames pen > 2 mm" in printed
    reader = CorpusReader(str(out))
    seq_id = reader.ids()[0]
    target = tmp_path / "one.npz"
    assert hoigpt_main(["data", "export", str(out), "--id", seq_id, "--out",
                        str(target)]) == 0
    loaded = HOISequence.load(str(target))
    np.testing.assert_array_equal(loaded.features(), reader.get(seq_id).features())
    assert hoigpt_main(["data", "export", str(out), "--id", "nope", "--out",
                        str(target)]) == 2
    assert hoigpt_main(["data", "synth", "--out", str(out), "--num", "0"]) == 2
