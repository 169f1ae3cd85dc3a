"""User object meshes: fixtures, loading errors, identity, the convex parts, the scene."""

import os

import mujoco
import numpy as np
import pytest
import trimesh

from hoigpt_ros.core import objects
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.objects import mesh as mesh_mod
from hoigpt_ros.core.objects.catalog import object_key
from hoigpt_ros.core.objects.mesh_fixtures import FIXTURE_KINDS, write_object_mesh
from hoigpt_ros.robot import mujoco_scene as ms
from hoigpt_ros.robot.mujoco_scene import convex

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module", autouse=True)
def shared_cache(tmp_path_factory):
    """One decomposition cache for the whole test session (not the user's)."""
    before = os.environ.get("HOIGPT_CACHE_DIR")
    os.environ["HOIGPT_CACHE_DIR"] = str(tmp_path_factory.getbasetemp() / "hoigpt_cache")
    yield
    if before is None:
        os.environ.pop("HOIGPT_CACHE_DIR")
    else:
        os.environ["HOIGPT_CACHE_DIR"] = before


@pytest.mark.parametrize("kind", FIXTURE_KINDS)
def test_fixtures_are_small_closed_and_not_convex(kind, tmp_path):
    path = write_object_mesh(kind, tmp_path)
    assert path.suffix == ".obj" and path.stat().st_size < 200_000
    again = write_object_mesh(kind, tmp_path / "again")
    assert path.read_bytes() == again.read_bytes()  # the cache key is the content
    tm = trimesh.load(path, force="mesh")
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    assert tm.bounds[0, 2] == pytest.approx(0.0, abs=1e-6)
    assert tm.convex_hull.volume > convex.CONVEX_VOLUME_RATIO * tm.volume
    obj = objects.object_from_spec(mesh_mod.mesh_spec(path))
    if kind == "mug":  # the cavity (inner radius 38 mm) is outside the mug's material
        assert obj.signed_distance(_mug_cavity(obj)[0])[0] > 0.03


def _mug_cavity(obj):
    """Points in the mug's cavity: its cup's axis lies 42 mm in from the side away from
    the handle (the mesh is recentred on its footprint, handle included)."""
    axis_x = obj.bounding_box()[0][0] + 0.042
    return np.array([[axis_x, 0.0, 0.05], [axis_x, 0.0, 0.09], [axis_x - 0.012, 0.01, 0.03]])


def test_unknown_fixture_is_refused(tmp_path):
    with pytest.raises(InvalidInput, match="mug"):
        write_object_mesh("teapot", tmp_path)


def test_mesh_spec_errors_name_the_field(tmp_path, monkeypatch):
    with pytest.raises(InvalidInput) as err:
        mesh_mod.mesh_spec(tmp_path / "missing.obj")
    assert err.value.field == "path" and "no such file" in err.value.message
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 not a mesh" * 10)
    with pytest.raises(InvalidInput) as err:
        mesh_mod.mesh_spec(garbage)
    assert err.value.field in ("path", "mesh.faces")
    empty = tmp_path / "empty.obj"
    empty.write_text("v 0 0 0\nv 1 0 0\n")
    with pytest.raises(InvalidInput) as err:
        mesh_mod.mesh_spec(empty)
    assert err.value.field in ("path", "mesh.faces")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 0.1 0 0\nv 0 nan 0\nf 1 2 3\n")
    with pytest.raises(InvalidInput) as err:
        mesh_mod.mesh_spec(nan)
    assert err.value.field == "mesh.vertices"
    mug = write_object_mesh("mug", tmp_path)
    for scale in (0.0, -1.0, float("inf")):
        with pytest.raises(InvalidInput) as err:
            mesh_mod.mesh_spec(mug, scale)
        assert err.value.field == "scale"
    with pytest.raises(InvalidInput) as err:
        mesh_mod.mesh_spec(mug, 100.0)  # 12 m across
    assert err.value.field == "scale" and "outside" in err.value.message
    monkeypatch.setattr(mesh_mod, "MAX_MESH_TRIANGLES", 100)
    with pytest.raises(InvalidInput) as err:
        mesh_mod.mesh_spec(tmp_path / "mug.obj", 1.001)  # a new cache entry
    assert err.value.field == "mesh.faces" and "more than 100" in err.value.message


def test_object_identity_is_the_shape_not_the_path(tmp_path):
    first = write_object_mesh("bottle", tmp_path / "a")
    second = write_object_mesh("bottle", tmp_path / "b")
    a, b = mesh_mod.mesh_spec(first), mesh_mod.mesh_spec(second)
    assert a["path"] != b["path"] and object_key(a) == object_key(b)
    assert object_key(a) != object_key(mesh_mod.mesh_spec(first, 1.1))
    assert object_key(a) != object_key(mesh_mod.mesh_spec(write_object_mesh("mug", tmp_path)))
    mug = objects.get_object("mug")
    assert object_key(None, "mug") == object_key(mug.spec())
    assert object_key(None, "mug") != object_key(objects.get_object("mug", scale=1.2).spec())


def test_a_mesh_is_loaded_once_per_file_version(tmp_path):
    path = write_object_mesh("banana", tmp_path)
    spec = mesh_mod.mesh_spec(path)
    assert objects.object_from_spec(spec) is objects.object_from_spec(dict(spec))
    before = objects.object_from_spec(spec)
    trimesh.creation.box(extents=[0.05, 0.04, 0.03]).export(path)
    after = objects.object_from_spec(spec)
    assert after is not before and after.bounding_box()[1][2] == pytest.approx(0.03)


def _inside_any(parts, points):
    """Whether each point lies in the convex hull of some part (half-space test)."""
    inside = np.zeros(len(points), dtype=bool)
    for v, f in parts:
        hull = trimesh.Trimesh(v, f).convex_hull
        offsets = points[:, None] - hull.triangles[None, :, 0]
        inside |= np.all(np.einsum("fi,pfi->pf", hull.face_normals, offsets) <= 1e-9, axis=1)
    return inside


@pytest.mark.parametrize("method, coverage", [("voxel", 0.75), ("coacd", 0.9)])
def test_the_convex_parts_leave_the_mug_cavity_open(method, coverage, tmp_path):
    obj = objects.object_from_spec(mesh_mod.mesh_spec(write_object_mesh("mug", tmp_path)))
    prim = obj.primitives()[0]
    parts = convex.convex_parts(prim["vertices"], prim["faces"], method, cache=tmp_path)
    assert 2 <= len(parts) <= convex.MAX_PARTS
    cavity = _mug_cavity(obj)
    assert obj.signed_distance(cavity)[0].min() > 0.01
    assert not _inside_any(parts, cavity).any()
    wall = obj.sample_surface(400, seed=1)[0]
    covered = _inside_any(parts, wall - 0.002 * obj.sample_surface(400, seed=1)[1])
    # The parts cover the material just under the surface; the voxel fallback misses
    # some of the 4 mm wall (its pitch is ~10 mm for a mug).
    assert covered.mean() > coverage
    assert list(tmp_path.glob("*.npz")), "the decomposition is cached on disk"
    again = convex.convex_parts(prim["vertices"], prim["faces"], method, cache=tmp_path)
    assert len(again) == len(parts)
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(again, parts))


def test_a_convex_mesh_is_one_part_and_a_bad_method_is_refused(tmp_path):
    box = trimesh.creation.box(extents=[0.1, 0.06, 0.04])
    parts = convex.convex_parts(box.vertices, box.faces, cache=tmp_path)
    assert len(parts) == 1 and not list(tmp_path.glob("*.npz"))
    with pytest.raises(InvalidInput) as err:
        convex.convex_parts(box.vertices, box.faces, method="vhacd", cache=tmp_path)
    assert err.value.field == "convex_method"


def test_the_scene_has_one_object_geom_per_convex_part(tmp_path):
    obj = objects.object_from_spec(mesh_mod.mesh_spec(write_object_mesh("banana", tmp_path)))
    prim = obj.primitives()[0]
    parts = convex.convex_parts(prim["vertices"], prim["faces"])
    scene = ms.build_scene([ms.describe_hand("allegro", "right")], ms.object_geometry(obj),
                           ms.SceneOptions(object_mode="free"))
    geoms = np.flatnonzero(scene.geom_category == ms.CAT_OBJECT)
    assert len(geoms) == len(parts) >= 2
    assert set(scene.model.geom_type[geoms].tolist()) == {int(mujoco.mjtGeom.mjGEOM_MESH)}
    body = scene.model.geom_bodyid[geoms[0]]
    assert scene.model.body_mass[body] == pytest.approx(ms.object_geometry(obj).mass)


def test_a_flat_mesh_is_refused_naming_the_vertices(tmp_path):
    from hoigpt_ros.core import objects
    from hoigpt_ros.core.errors import InvalidInput

    path = tmp_path / "sheet.obj"
    path.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n")
    with pytest.raises(InvalidInput, match="flat") as err:
        objects.object_from_spec({"kind": "mesh", "object_id": "sheet", "path": str(path)})
    assert err.value.field == "mesh.vertices"
