"""Unit tests of the decode-time contact refinement (hoigpt_ros.models.refine)."""

import numpy as np
import pytest

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.models.evaluate import object_model, plausibility
from hoigpt_ros.models.refine import RefineConfig, refine_penetration
from hoigpt_ros.models.synthetic import synthetic_sequence

pytestmark = pytest.mark.unit


def pushed_in(seed: int, frames: int = 24, inside: int = 12, share: float = 0.6):
    """A synthetic sequence whose hands are moved ``share`` of the way to the object's
    centre in the first ``inside`` frames (deep in the object), and the object's exact
    model."""
    seq = synthetic_sequence(seed, frames, num_points=1024)
    obj = object_model(seq)
    lo, hi = obj.bounding_box()
    centre = seq.object[:, :3] + np.array([0.0, 0.0, 0.5 * (hi - lo)[2]])
    for side in ("left", "right"):
        hand = getattr(seq, side)
        hand[:inside, :3] += share * (centre[:inside] - hand[:inside, :3])
    return seq, obj


@pytest.mark.parametrize("seed", [0, 3, 5])
def test_refinement_moves_hands_out_of_the_object_and_only_their_translations(seed):
    seq, obj = pushed_in(seed)
    before = plausibility(seq, obj, iv_stride=4)
    assert before["pen_mm"] > 10.0  # the planted penetration, by the exact SDF
    out, report = refine_penetration(seq)
    after = plausibility(out, obj, iv_stride=4)
    assert after["pen_mm"] < 0.5 and after["iv_cm3"] < 0.2 * before["iv_cm3"]
    assert report["depth_before_mm"] > 10.0 and report["depth_after_mm"] < 0.5
    assert report["frames_moved"] >= 12 and 0 < report["mean_push_mm"] <= report["max_push_mm"]
    for side in ("left", "right"):
        new, old = getattr(out, side), getattr(seq, side)
        np.testing.assert_array_equal(new[:, 3:], old[:, 3:])  # rotations untouched
        np.testing.assert_array_equal(new[12:], old[12:])      # frames outside untouched
    np.testing.assert_array_equal(out.object, seq.object)
    assert not np.shares_memory(out.right, seq.right)  # a copy; the input is unchanged


@pytest.mark.parametrize("seed", [2, 4])  # a box and a bottle
def test_the_escape_search_frees_hands_sunk_past_the_mean_normal(seed):
    # 90% of the way in, the inside samples lie behind faces on several sides: the mean
    # normal is weak or leads nowhere shallower, so the push alone leaves the hand deep
    seq, obj = pushed_in(seed, frames=12, inside=12, share=0.9)
    plain = plausibility(refine_penetration(seq, RefineConfig(escape=False))[0], obj, 2)
    out, report = refine_penetration(seq)
    searched = plausibility(out, obj, 2)
    assert plain["iv_cm3"] > 15.0 and searched["iv_cm3"] < 0.1 * plain["iv_cm3"]
    assert searched["pen_mm"] < 0.5 * plain["pen_mm"]
    for side in ("left", "right"):
        np.testing.assert_array_equal(getattr(out, side)[:, 3:], getattr(seq, side)[:, 3:])
    with pytest.raises(InvalidInput, match="refine.escape"):
        RefineConfig.from_dict(dict(escape="on"))


def test_a_sequence_without_penetration_is_returned_unchanged():
    seq = synthetic_sequence(1, 24, num_points=1024)
    for side in ("left", "right"):
        getattr(seq, side)[:, 2] += 0.5  # hands half a metre above everything
    out, report = refine_penetration(seq)
    assert report["depth_before_mm"] == 0.0 and report["frames_moved"] == 0
    assert report["max_push_mm"] == 0.0
    np.testing.assert_array_equal(out.features(), seq.features())
    out0, report0 = refine_penetration(pushed_in(1)[0], RefineConfig(iterations=0))
    assert report0["depth_before_mm"] > 0 and report0["frames_moved"] == 0


def test_refine_config_errors_name_the_field():
    with pytest.raises(InvalidInput, match="refine.iterations"):
        RefineConfig(iterations=-1).validate()
    with pytest.raises(InvalidInput, match="refine.max_push_m"):
        RefineConfig.from_dict(dict(max_push_m=0))
    with pytest.raises(InvalidInput, match="refine.enabled"):
        RefineConfig.from_dict(dict(enabled="yes"))
    with pytest.raises(InvalidInput, match="refine.bogus"):
        RefineConfig.from_dict(dict(bogus=1))
    with pytest.raises(InvalidInput, match="refine.iterations"):
        RefineConfig(iterations=True).validate()
    seq = synthetic_sequence(1, 8)
    seq.object_normals = seq.object_normals[:-1]
    with pytest.raises(InvalidInput, match="object_normals"):
        refine_penetration(seq)
    seq = synthetic_sequence(1, 8)
    seq.object_points = seq.object_points[:, :2]
    with pytest.raises(InvalidInput, match="object_points"):
        refine_penetration(seq)
    seq = synthetic_sequence(1, 8)
    seq.object_normals[0, 0] = np.nan
    with pytest.raises(InvalidInput, match="object_normals"):
        refine_penetration(seq)


def test_frames_out_of_reach_are_skipped_without_changing_the_result(monkeypatch):
    from hoigpt_ros.models import refine
    seq, _ = pushed_in(2, frames=32, inside=10)
    for side in ("left", "right"):
        getattr(seq, side)[20:, 2] += 0.5  # far above the object: skipped by the reach test
    fast, fast_report = refine_penetration(seq)
    monkeypatch.setattr(refine, "_REACH", dict(left=1e9, right=1e9))  # every frame
    full, full_report = refine_penetration(seq)
    np.testing.assert_array_equal(fast.features(), full.features())
    assert fast_report == full_report and fast_report["frames_moved"] >= 10
