"""Grasp refit: human grasps made for one object re-fitted onto a user's mesh, or refused."""

import numpy as np
import pytest
import trimesh

from hoigpt_ros.core import geometry, hand, objects
from hoigpt_ros.core.errors import VERIFICATION_FAILED
from hoigpt_ros.core.objects.mesh import mesh_spec
from hoigpt_ros.core.objects.mesh_fixtures import write_object_mesh
from hoigpt_ros.data import procedural
from hoigpt_ros.robot import grasp_refit as gr
from hoigpt_ros.runtime.facade import Runtime

pytestmark = pytest.mark.unit
GROUPS = ("palm", "index", "middle", "pinky", "ring", "thumb")


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    out = tmp_path_factory.mktemp("meshes")
    return {kind: mesh_spec(write_object_mesh(kind, out)) for kind in ("mug", "bottle")}


@pytest.fixture(scope="module")
def mug_sequence():
    seq = procedural.generate_sequence(3)  # the left hand moves a procedural mug
    assert seq.object_id == "mug" and seq.contact[:, 0].any()
    return seq


def held_gaps(seq, obj, side, frames):
    """Median over ``frames`` of each hand part's distance to ``obj`` (m, < 0 inside)."""
    fk = hand.hand_fk_from_feature(np.asarray(seq.hand(side), dtype=np.float64), side)
    points = np.asarray(hand.hand_surface(fk, side)[0])[frames]
    sd = geometry.signed_distance_world(obj, points, np.asarray(seq.object[frames],
                                                                dtype=np.float64))[0]
    joint = hand.surface_layout()[2]
    parts = [joint == 0] + [np.isin(joint, hand.FINGER_JOINTS[f]) for f in range(5)]
    return dict(zip(GROUPS, np.median(np.stack([sd[:, p].min(axis=1) for p in parts], 1),
                                      axis=0))), float(sd.min())


def test_a_mug_grasp_replayed_on_a_bottle_no_longer_closes_on_air(mug_sequence, meshes):
    bottle = objects.object_from_spec(meshes["bottle"])
    held = slice(*gr._segments(mug_sequence.contact[:, 0])[0])
    before, _ = held_gaps(gr.with_object(mug_sequence, bottle), bottle, "left", held)
    assert before["thumb"] > 0.01 and before["palm"] > 0.01  # the thumb grips nothing
    refit, report = gr.refit_to_object(mug_sequence, bottle)
    after, deepest = held_gaps(refit, bottle, "left", held)
    touching = [g for g, gap in after.items() if gap < gr.CONTACT_THRESHOLD_M]
    assert "thumb" in touching and len(touching) >= 3, after
    assert deepest > -0.003  # pressed onto the surface, not into it
    left = [s for s in report.segments if s.side == "left"]
    assert left and 0.0 < left[0].shift_m <= gr.MAX_SHIFT_M
    assert refit.meta["object_spec"]["path"] == meshes["bottle"]["path"]
    assert refit.object_id == "bottle" and refit.contact[held, 0].mean() > 0.9
    assert "grasp refit onto bottle" in report.summary()
    # the rest of the sequence is the recorded one, far from the grasps
    np.testing.assert_allclose(refit.left[:5], mug_sequence.left[:5], atol=1e-6)
    np.testing.assert_array_equal(refit.object, mug_sequence.object)


def test_a_grasp_that_cannot_make_contact_refuses_the_plan(mug_sequence, tmp_path):
    coaster = tmp_path / "coaster.stl"  # 8 mm thin: nothing to hold at the handle's height
    trimesh.creation.box(extents=[0.06, 0.06, 0.008]).export(coaster)
    with pytest.raises(gr.ObjectMismatch) as err:
        Runtime.use_object(mug_sequence, mesh_spec(coaster))
    assert err.value.code == VERIFICATION_FAILED
    assert err.value.message.startswith("object: object mismatch: the left hand's grasp")
    assert "coaster" in err.value.message and "frames" in err.value.message


def test_the_same_mesh_elsewhere_and_no_refit_keep_the_hands(mug_sequence, meshes, tmp_path):
    on_mug = gr.with_object(mug_sequence, objects.object_from_spec(meshes["mug"]))
    copy = mesh_spec(write_object_mesh("mug", tmp_path))  # same bytes, another path
    assert copy["path"] != meshes["mug"]["path"]
    same, report = Runtime.use_object(on_mug, copy)
    assert report is None and same.meta["object_spec"]["path"] == copy["path"]
    np.testing.assert_array_equal(same.left, on_mug.left)
    kept, report = Runtime.use_object(mug_sequence, meshes["bottle"], refit=False)
    assert report is None and kept.object_id == "bottle"
    np.testing.assert_array_equal(kept.left, mug_sequence.left)
    np.testing.assert_array_equal(kept.contact, mug_sequence.contact)


def test_the_grid_distance_is_exact_near_the_surface(meshes):
    mug = objects.object_from_spec(meshes["mug"])
    grid = gr.GridSDF(mug)
    points, normals = mug.sample_surface(300, seed=3)[:2]
    rng = np.random.default_rng(0)
    near = points + normals * rng.uniform(-0.002, 0.003, (300, 1))
    np.testing.assert_allclose(grid.signed_distance(near)[0], mug.signed_distance(near)[0],
                               atol=1e-9)
    off = points + normals * 0.008  # inside the grid, outside the exact band
    error = np.abs(grid.signed_distance(off)[0] - mug.signed_distance(off)[0])
    assert np.percentile(error, 90) < 0.001 and error.max() < grid.pitch
    far = points + normals * 0.05  # most beyond the grid: far points read far
    got, exact = grid.signed_distance(far)[0], mug.signed_distance(far)[0]
    assert np.all((got > gr.EXACT_BAND_M) == (exact > gr.EXACT_BAND_M))


def test_a_procedural_object_is_its_own_fast_distance():
    can = objects.get_object("can")
    assert gr._fast_sdf(can) is can


def test_a_brief_touch_is_not_a_grasp_to_refit(mug_sequence, tmp_path):
    """A contact shorter than MIN_HOLD_S holds nothing: kept as recorded, not refused."""
    coaster = tmp_path / "coaster.stl"  # the left hand's real grasp is refused on it
    trimesh.creation.box(extents=[0.06, 0.06, 0.008]).export(coaster)
    touch = mug_sequence.copy()
    first = int(np.flatnonzero(mug_sequence.contact[:, 0])[0])
    touch.contact = np.zeros_like(mug_sequence.contact)
    touch.contact[first:first + 2, 0] = True  # 2 frames (67 ms at 30 fps)
    refit, report = Runtime.use_object(touch, mesh_spec(coaster))
    assert [(s.side, s.start, s.stop, s.touch) for s in report.segments] == [
        ("left", first, first + 2, True)]
    assert "a touch, not a grasp" in report.summary()
    np.testing.assert_allclose(refit.left, touch.left, atol=1e-6)
