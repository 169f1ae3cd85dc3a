"""Decode-time contact attachment (models/attach.py) on real corpus sequences and objects."""

import numpy as np
import pytest

from hoigpt_ros.core import objects
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.data import procedural
from hoigpt_ros.models.attach import (AttachConfig, attach_hands, label_contacts,
                                      support_frames, unheld_seconds, unreachable_seconds)

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def corpus_case():
    seq = procedural.generate_sequence(9)  # a can lifted and put down by the right hand
    obj = objects.object_from_spec(seq.meta["object_spec"])
    return seq, obj


def test_labels_agree_with_the_corpus_labels(corpus_case):
    seq, obj = corpus_case
    labels = label_contacts(seq, obj)
    assert labels.shape == seq.contact.shape
    assert np.mean(labels == seq.contact) > 0.9
    assert labels[:, 1].any()


def test_a_hand_hovering_beside_the_lifted_object_is_brought_onto_it(corpus_case):
    seq, obj = corpus_case
    needs = support_frames(seq)
    assert needs.sum() > 10
    off = seq.copy()
    off.right[:, 1] += 0.015  # 1.5 cm off the can in every frame (fingers clear of it)
    assert not label_contacts(off, obj)[needs, 1].any()
    out, report = attach_hands(off, obj)
    still = support_frames(out) & ~out.contact.any(axis=1)
    assert report["unsupported_after"] < report["unsupported_before"]
    assert still.sum() <= 2, still.sum()
    assert out.contact[needs, 1].mean() > 0.9
    # moves are bounded by the displacement, and nothing changes far from the carry
    moved = np.linalg.norm(out.right[:, :3] - off.right[:, :3], axis=1)
    assert moved.max() < 0.03
    quiet = np.ones(seq.num_frames, bool)
    for k in np.flatnonzero(needs):
        quiet[max(0, k - 15):k + 16] = False
    assert quiet.any() and moved[quiet].max() < 1e-6
    # rotations and the left hand are untouched
    assert np.array_equal(out.right[:, 3:], off.right[:, 3:])
    assert np.array_equal(out.left, off.left)


def test_an_object_drifting_with_no_hand_near_is_held_still(corpus_case):
    seq, obj = corpus_case
    drift = seq.copy()
    rng = np.random.default_rng(0)
    drift.object[:, :2] += np.cumsum(rng.normal(0, 0.002, (seq.num_frames, 2)), axis=0)
    for side in ("left", "right"):
        getattr(drift, side)[:, 0] += 1.0  # both hands a metre away
    out, report = attach_hands(drift, obj)
    # nothing is near in any frame: nothing tells the object's pose, it is left as is
    assert report["held_frames"] == 0
    hands_back = drift.copy()
    hands_back.right[:] = seq.right  # the right hand returns for the carry
    out, report = attach_hands(hands_back, obj)
    assert report["held_frames"] > 0
    far = ~support_frames(seq) & ~label_contacts(seq, obj).any(axis=1)
    steps = np.linalg.norm(np.diff(out.object[:, :2], axis=0), axis=1)
    # with no hand within reach the object stands still (steps of held runs are 0)
    assert np.median(steps[far[1:]]) < 1e-6


def test_a_carried_object_is_within_reach_and_a_floating_one_is_not(corpus_case):
    seq, obj = corpus_case
    assert unreachable_seconds(seq, obj) == 0.0  # the corpus hand carries it throughout
    away = seq.copy()
    away.right[:, 0] += 1.0  # the right hand a metre off: nothing reaches the lifted can
    away.left[:, 0] += 1.0
    carried = support_frames(seq)
    runs = np.diff(np.concatenate([[0], carried.astype(int), [0]]))
    longest = (np.flatnonzero(runs < 0) - np.flatnonzero(runs > 0)).max()
    assert unreachable_seconds(away, obj) == pytest.approx(longest / seq.fps)


def test_bad_settings_name_the_field():
    with pytest.raises(InvalidInput, match="attach.max_reach_m"):
        AttachConfig.from_dict({"max_reach_m": 0.01, "attach_radius_m": 0.03})
    with pytest.raises(InvalidInput, match="attach.squeeze_m"):
        AttachConfig.from_dict({"squeeze_m": float("nan")})
    with pytest.raises(InvalidInput, match="attach"):
        AttachConfig.from_dict({"sqeeze_m": 0.001})


def test_a_sequence_shorter_than_the_ramps_is_attached(corpus_case):
    seq, obj = corpus_case
    needs = np.flatnonzero(support_frames(seq))
    short = seq.slice(int(needs[0]), int(needs[0]) + 6)
    out, report = attach_hands(short, obj)
    assert out.num_frames == 6 and report["support_frames"] >= 0
    assert out.contact.shape == (6, 2)


def test_a_one_hand_plan_attaches_only_its_hand(corpus_case):
    seq, obj = corpus_case
    off = seq.copy()
    off.right[:, 1] += 0.015  # the carrying hand 1.5 cm off the can
    # the left hand as near as the right one: attached too unless the plan leaves it out
    off.left[:, :3] = off.right[:, :3] + np.array([0.0, -0.005, 0.0])
    both, _ = attach_hands(off, obj)
    right, _ = attach_hands(off, obj, sides=("right",))
    assert not np.array_equal(both.left, off.left)
    assert np.array_equal(right.left, off.left)
    assert right.contact[support_frames(seq), 1].mean() > 0.9
    assert unreachable_seconds(off, obj, sides=("left",)) == unreachable_seconds(off, obj)
    with pytest.raises(InvalidInput) as err:
        attach_hands(off, obj, sides=("third",))
    assert err.value.field == "sides"


def test_unheld_seconds_read_the_stretch_the_gate_calls_unsupported(corpus_case):
    seq, obj = corpus_case
    assert unheld_seconds(seq) <= 0.2  # the corpus hand holds the can while it moves
    dropped = seq.copy()
    dropped.contact[:] = False  # no hand labelled in contact: the carry is unheld
    carried = support_frames(seq)
    runs = np.diff(np.concatenate([[0], carried.astype(int), [0]]))
    longest = (np.flatnonzero(runs < 0) - np.flatnonzero(runs > 0)).max()
    assert unheld_seconds(dropped) == pytest.approx(longest / seq.fps)
    # a plan retargets only some hands: the others' contacts hold nothing
    holding = np.flatnonzero(seq.contact[carried].any(axis=0))
    other = [side for k, side in enumerate(("left", "right")) if k not in holding]
    if other:
        assert unheld_seconds(seq, sides=other) == pytest.approx(longest / seq.fps)
    assert unheld_seconds(seq, sides=[("left", "right")[k] for k in holding]) <= 0.2
