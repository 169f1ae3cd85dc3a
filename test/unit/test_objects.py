"""Object library: analytic SDFs, sampling, articulation, specs, mesh loading."""

import json
import math

import numpy as np
import pytest
import trimesh

from hoigpt_ros.core import objects as objlib
from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core.errors import UNKNOWN_OBJECT, HOIError, InvalidInput

pytestmark = pytest.mark.unit

REQUIRED = ("box", "can", "bottle", "ball", "mug", "cup", "banana", "hammer", "plate",
            "box_lid", "laptop", "waffle_iron")
ARTICULATED = ("box_lid", "laptop", "waffle_iron")


# ------------------------------------------------------------ reference SDFs (independent)
def ref_box(q, h):
    d = np.abs(q) - h
    return np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(-1), 0)


def ref_cylinder(q, r, h):
    d = np.stack([np.hypot(q[:, 0], q[:, 1]) - r, np.abs(q[:, 2]) - h], -1)
    return np.minimum(d.max(-1), 0) + np.linalg.norm(np.maximum(d, 0), axis=-1)


def ref_capsule(q, r, h):
    seg = np.stack([0 * q[:, 0], 0 * q[:, 0], np.clip(q[:, 2], -h, h)], -1)
    return np.linalg.norm(q - seg, axis=-1) - r


def ref_primitive(points, prim):
    """SDF of one exported primitive dict (MuJoCo size, quat w,x,y,z)."""
    w, x, y, z = prim["quat"]
    r = rot.quaternion_to_matrix(np.array([x, y, z, w]))
    q = (points - prim["pos"]) @ r
    s = prim["size"]
    if prim["type"] == "box":
        return ref_box(q, s)
    if prim["type"] == "cylinder":
        return ref_cylinder(q, s[0], s[1])
    if prim["type"] == "capsule":
        return ref_capsule(q, s[0], s[1])
    if prim["type"] == "sphere":
        return np.linalg.norm(q, axis=-1) - s[0]
    raise AssertionError(prim["type"])


def random_points(obj, n=3000, seed=0, margin=0.03, art=0.0):
    lo, hi = obj.bounding_box(art)
    rng = np.random.default_rng(seed)
    return lo - margin + rng.random((n, 3)) * (hi - lo + 2 * margin)


# ------------------------------------------------------------ registry
def test_registry_lists_required_objects_and_articulation():
    ids = objlib.list_objects()
    assert len(ids) >= 12
    for oid in REQUIRED:
        assert oid in ids
    for oid in ids:
        obj = objlib.get_object(oid)
        assert obj.articulated == (oid in ARTICULATED)
        lo, hi = obj.articulation_range
        assert (hi > lo) == obj.articulated
        assert isinstance(obj.name, str) and obj.name


def test_every_object_rests_on_the_table_centred():
    for oid in objlib.list_objects():
        lo, hi = objlib.get_object(oid).bounding_box(0.0)
        assert abs(lo[2]) < 1e-9, oid  # resting on z = 0
        assert np.all(hi - lo > 0.005) and np.all(hi - lo < 0.5), oid
        centre = (lo[:2] + hi[:2]) / 2
        assert np.all(np.abs(centre) < 0.6 * (hi[:2] - lo[:2])), oid


def test_masses_are_plausible():
    expect = {"can": (0.2, 0.6), "ball": (0.03, 0.2), "mug": (0.15, 0.6),
              "laptop": (0.8, 2.5), "phone": (0.1, 0.3)}
    for oid in objlib.list_objects():
        mass = objlib.get_object(oid).mass
        lo, hi = expect.get(oid, (0.01, 5.0))
        assert lo < mass < hi, (oid, mass)


# ------------------------------------------------------------ analytic SDFs
def test_sphere_sdf_exact():
    ball = objlib.get_object("ball", radius=0.04)
    pts = random_points(ball, 4000)
    sd, closest, normal = ball.signed_distance(pts)
    centre = np.array([0, 0, 0.04])
    expect = np.linalg.norm(pts - centre, axis=-1) - 0.04
    np.testing.assert_allclose(sd, expect, atol=1e-5)
    assert (sd < 0).any() and (sd > 0).any()
    np.testing.assert_allclose(np.linalg.norm(closest - centre, axis=-1), 0.04, atol=1e-9)
    np.testing.assert_allclose(normal, (pts - centre) / (expect + 0.04)[:, None], atol=1e-9)


def test_box_sdf_exact_inside_outside_edges_corners():
    box = objlib.get_object("box", size_x=0.2, size_y=0.1, size_z=0.06)
    h, c = np.array([0.1, 0.05, 0.03]), np.array([0, 0, 0.03])
    pts = random_points(box, 4000)
    np.testing.assert_allclose(box.signed_distance(pts)[0], ref_box(pts - c, h), atol=1e-5)
    special = np.array([
        [0.1 + 0.003, 0.05 + 0.004, 0.06 + 0.012],  # outside a corner: 3-4-12 -> 13 mm
        [0.1 + 0.003, 0.05 + 0.004, 0.03],  # outside an edge: 5 mm
        [0.0, 0.0, 0.03],  # centre: depth = smallest half-extent
        [0.099, 0.0, 0.03],  # 1 mm inside the +x face
        [0.1, 0.05, 0.06],  # exactly on a corner
    ])
    sd, closest, normal = box.signed_distance(special)
    np.testing.assert_allclose(sd, [0.013, 0.005, -0.03, -0.001, 0.0], atol=1e-9)
    np.testing.assert_allclose(closest[0], [0.1, 0.05, 0.06], atol=1e-12)
    np.testing.assert_allclose(normal[0], np.array([3, 4, 12]) / 13.0, atol=1e-9)
    np.testing.assert_allclose(normal[3], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0, atol=1e-12)


def test_cylinder_sdf_exact_including_rim():
    can = objlib.get_object("can", radius=0.03, height=0.1)
    c = np.array([0, 0, 0.05])
    pts = random_points(can, 4000)
    np.testing.assert_allclose(can.signed_distance(pts)[0], ref_cylinder(pts - c, 0.03, 0.05),
                               atol=1e-5)
    special = np.array([[0.03 + 0.003, 0, 0.1 + 0.004],  # off the rim: 5 mm
                        [0, 0, 0.05],  # centre: depth = radius (0.03 < 0.05)
                        [0.0, 0.0, 0.098]])  # 2 mm below the cap
    sd, closest, normal = can.signed_distance(special)
    np.testing.assert_allclose(sd, [0.005, -0.03, -0.002], atol=1e-9)
    np.testing.assert_allclose(closest[0], [0.03, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(normal[2], [0, 0, 1], atol=1e-12)


def test_capsule_and_union_sdf_match_exported_primitives():
    """The union SDF is the min over the exported primitives' SDFs (mug = cylinder+capsules)."""
    for oid in ("mug", "banana", "hammer", "pan", "laptop", "waffle_iron"):
        obj = objlib.get_object(oid)
        art = 0.7 if obj.articulated else 0.0
        pts = random_points(obj, 2000, seed=3, art=art)
        prims = obj.primitives(art)
        expect = np.min([ref_primitive(pts, p) for p in prims], axis=0)
        np.testing.assert_allclose(obj.signed_distance(pts, art)[0], expect, atol=1e-5,
                                   err_msg=oid)
    assert {"cylinder", "capsule"} <= {p["type"] for p in objlib.get_object("mug").primitives()}


def test_ellipsoid_sdf_closest_point_is_exact():
    egg = objlib.get_object("egg", length=0.07, width=0.04)
    e, c = np.array([0.035, 0.02, 0.02]), np.array([0, 0, 0.02])
    pts = random_points(egg, 3000, seed=5, margin=0.02)
    pts[:5] = c + np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.005, 0], [0.03, 0, 0.0],
                            [0, 0, 0.015]])  # centre and symmetry-plane points
    sd, closest, normal = egg.signed_distance(pts)
    q = closest - c
    np.testing.assert_allclose(np.sum((q / e) ** 2, -1), 1.0, atol=1e-9)  # on the surface
    v = pts - closest
    assert np.abs(np.linalg.norm(np.cross(v, normal), axis=-1)).max() < 1e-9  # along n
    inside = np.sum(((pts - c) / e) ** 2, -1) < 1
    assert np.array_equal(sd < 0, inside)
    assert abs(sd[0] + 0.02) < 1e-9  # centre: depth = smallest radius
    # No surface point is closer than the reported distance (dense brute force).
    dense, _ = egg.sample_surface(200000, seed=1)
    from scipy.spatial import cKDTree
    bf, _ = cKDTree(dense).query(pts)
    assert np.all(np.abs(sd) <= bf + 1e-9)
    assert np.all(bf - np.abs(sd) < 3e-4)


def test_sdf_normals_match_finite_difference_gradient():
    for oid in ("can", "ball", "box", "egg", "mug"):
        obj = objlib.get_object(oid)
        pts = random_points(obj, 500, seed=11)
        _, _, normal = obj.signed_distance(pts)
        h = 1e-7
        grad = np.stack([(obj.signed_distance(pts + h * e)[0]
                          - obj.signed_distance(pts - h * e)[0]) / (2 * h)
                         for e in np.eye(3)], -1)
        ok = np.linalg.norm(grad - normal, axis=-1) < 1e-4
        assert ok.mean() > 0.98, oid  # the rest sit on medial axes/seams


def test_bad_points_and_articulation_raise_invalid_input():
    can = objlib.get_object("can")
    with pytest.raises(InvalidInput) as err:
        can.signed_distance(np.array([[0, 0, np.nan]]))
    assert err.value.field == "points"
    with pytest.raises(InvalidInput):
        can.signed_distance(np.zeros((4, 2)))
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("laptop").signed_distance(np.zeros((2, 3)), float("nan"))
    assert err.value.field == "articulation"


# ------------------------------------------------------------ articulation
def test_box_lid_moves_with_angle():
    box = objlib.get_object("box_lid", size_x=0.2, size_y=0.14, size_z=0.08, lid_thickness=0.01)
    lid_spot = np.array([[0.0, -0.05, 0.075]])  # inside the closed lid, near the front
    above_hinge = np.array([[0.0, 0.075, 0.07 + 0.1]])  # where the open lid stands
    assert box.signed_distance(lid_spot, 0.0)[0][0] < 0
    assert box.signed_distance(above_hinge, 0.0)[0][0] > 0.05
    open_angle = math.pi / 2
    assert box.signed_distance(lid_spot, open_angle)[0][0] > 0.004
    sd_open = box.signed_distance(above_hinge, open_angle)[0][0]
    assert -0.006 < sd_open < 0  # inside the now vertical lid
    assert box.bounding_box(open_angle)[1][2] > box.bounding_box(0.0)[1][2] + 0.1
    assert box.part_of(above_hinge, open_angle)[0]
    assert not box.part_of(np.array([[0, 0, 0.01]]), open_angle)[0]
    edge0 = [g for g in box.grasp_candidates(0.0) if g["name"] == "lid_front_edge"][0]
    edge1 = [g for g in box.grasp_candidates(open_angle) if g["name"] == "lid_front_edge"][0]
    assert edge1["center"][2] > edge0["center"][2] + 0.1
    # Per-point articulation equals separate calls.
    pts = np.concatenate([lid_spot, above_hinge])
    both = box.signed_distance(pts, np.array([0.0, open_angle]))[0]
    np.testing.assert_allclose(both, [box.signed_distance(lid_spot, 0.0)[0][0], sd_open])
    # Beyond the hinge range the angle is clamped to the stop.
    hi = box.articulation_range[1]
    np.testing.assert_allclose(box.signed_distance(pts, hi + 1.0)[0],
                               box.signed_distance(pts, hi)[0])


def test_laptop_opening_exposes_screen():
    laptop = objlib.get_object("laptop")
    closed = laptop.bounding_box(0.0)
    opened = laptop.bounding_box(math.pi / 2)
    assert opened[1][2] - closed[1][2] > 0.15
    screen = [p for p in laptop.primitives(math.pi / 2) if p["part"] == "moving"]
    assert len(screen) == 1 and screen[0]["pos"][2] > 0.1


# ------------------------------------------------------------ sampling
@pytest.mark.parametrize("oid", ["mug", "bottle", "box_lid", "waffle_iron", "egg", "banana"])
def test_sample_surface_on_surface_with_matching_normals(oid):
    obj = objlib.get_object(oid)
    art = 0.8 if obj.articulated else 0.0
    pts, nrm = obj.sample_surface(1024, articulation=art, seed=2)
    assert pts.shape == (1024, 3) and nrm.shape == (1024, 3)
    sd, _, normal = obj.signed_distance(pts, art)
    assert np.abs(sd).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0, atol=1e-9)
    assert np.mean(np.sum(nrm * normal, -1) > 0.999) > 0.99
    h = 1e-7
    grad = np.stack([(obj.signed_distance(pts + h * e, art)[0]
                      - obj.signed_distance(pts - h * e, art)[0]) / (2 * h)
                     for e in np.eye(3)], -1)
    assert np.mean(np.sum(grad * nrm, -1) > 0.99) > 0.97


def test_sample_surface_deterministic_and_area_uniform():
    box = objlib.get_object("box", size_x=0.2, size_y=0.1, size_z=0.05)
    a, _ = box.sample_surface(4000, seed=7)
    b, _ = box.sample_surface(4000, seed=7)
    c, _ = box.sample_surface(4000, seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    top = np.mean(np.abs(a[:, 2] - 0.05) < 1e-12)
    areas = np.array([0.2 * 0.1, 0.2 * 0.05, 0.1 * 0.05])
    expect_top = areas[0] / (2 * areas.sum())
    assert abs(top - expect_top) < 0.03
    # Shared faces between the lid and the base of a closed box are not surface.
    lid_box = objlib.get_object("box_lid")
    pts, _ = lid_box.sample_surface(3000, seed=0)
    seam_z = lid_box.hinge["origin"][2]
    interior = (np.abs(pts[:, 2] - seam_z) < 1e-9) & (np.abs(pts[:, 0]) < 0.09) & (
        np.abs(pts[:, 1]) < 0.06)
    assert not interior.any()


def test_sample_surface_rejects_bad_n():
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("can").sample_surface(0)
    assert err.value.field == "n"


# ------------------------------------------------------------ params, scale, specs
def test_scale_and_params():
    can = objlib.get_object("can", radius=0.03, height=0.1)
    big = objlib.get_object("can", scale=2.0, radius=0.03, height=0.1)
    tall = objlib.get_object("can", scale=(1.0, 1.0, 1.5), radius=0.03, height=0.1)
    assert big.params == {"radius": 0.06, "height": 0.2}
    np.testing.assert_allclose(tall.bounding_box()[1], [0.03, 0.03, 0.15])
    np.testing.assert_allclose(can.bounding_box()[1], [0.03, 0.03, 0.1])


def test_bad_object_requests_name_the_field():
    with pytest.raises(HOIError) as err:
        objlib.get_object("teapot")
    assert err.value.code == UNKNOWN_OBJECT and err.value.field == "object_id"
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("can", radius=-1)
    assert err.value.field == "params.radius"
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("can", diameter=0.1)
    assert err.value.field == "params.diameter"
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("bottle", neck_ratio=3.0)
    assert err.value.field == "params.neck_ratio"
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("can", scale=(1, 2))
    assert err.value.field == "scale"
    with pytest.raises(InvalidInput) as err:
        objlib.get_object("can", scale=100.0)
    assert err.value.field == "scale" and "--scale" in err.value.message


def test_spec_round_trip_exact_for_random_objects():
    rng = np.random.default_rng(4)
    for oid in objlib.list_objects():
        obj = objlib.make_random_object(oid, rng)
        text = json.dumps(obj.spec())
        again = objlib.object_from_spec(json.loads(text))
        assert again.id == oid and again.params == obj.params
        art = 0.5 * obj.articulation_range[1]
        pts = random_points(obj, 300, seed=1, art=art)
        assert np.array_equal(obj.signed_distance(pts, art)[0],
                              again.signed_distance(pts, art)[0])
    a = objlib.make_random_object("mug", np.random.default_rng(9))
    b = objlib.make_random_object("mug", np.random.default_rng(9))
    c = objlib.make_random_object("mug", np.random.default_rng(10))
    assert a.params == b.params != c.params
    for key, spec in objlib._REGISTRY["mug"].params.items():
        assert spec.lo <= a.params[key] <= spec.hi
    with pytest.raises(InvalidInput) as err:
        objlib.object_from_spec({"kind": "cloud"})
    assert err.value.field == "spec.kind"


# ------------------------------------------------------------ exports
def test_primitives_mesh_and_grasps_are_consistent():
    for oid in objlib.list_objects():
        obj = objlib.get_object(oid)
        art = 0.6 * obj.articulation_range[1]
        prims = obj.primitives(art)
        assert prims and all(p["type"] in objlib.PRIMITIVE_TYPES for p in prims)
        assert all(p["part"] in objlib.PARTS for p in prims)
        np.testing.assert_allclose([np.linalg.norm(p["quat"]) for p in prims], 1.0)
        lo, hi = obj.bounding_box(art)
        mesh = obj.mesh(art)
        assert isinstance(mesh, trimesh.Trimesh) and mesh.is_watertight
        np.testing.assert_allclose(mesh.bounds, np.stack([lo, hi]), atol=2e-3, err_msg=oid)
        grasps = obj.grasp_candidates(art)
        assert grasps, oid
        for g in grasps:
            assert set(g) >= {"name", "part", "center", "approach", "closing_axis", "width"}
            assert abs(np.linalg.norm(g["approach"]) - 1) < 1e-9
            assert abs(np.linalg.norm(g["closing_axis"]) - 1) < 1e-9
            assert abs(g["approach"] @ g["closing_axis"]) < 1e-9
            assert 0 < g["width"] < np.linalg.norm(hi - lo)
            assert np.all(g["center"] > lo - 0.01) and np.all(g["center"] < hi + 0.01)
            # The grasp centre is on or inside the object, or within a finger's reach.
            assert obj.signed_distance(g["center"], art)[0] < 0.015, (oid, g["name"])


# ------------------------------------------------------------ mesh objects
def write_obj(path, vertices, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_mesh_object_sdf_matches_analytic_sphere(tmp_path):
    r = 0.05
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=r)
    path = tmp_path / "sphere.obj"
    sphere.export(path)
    obj = objlib.load_mesh_object(str(path), recenter=False)
    assert obj.id == "sphere" and not obj.articulated
    # Hausdorff gap between sphere and polyhedron: r minus the closest face plane.
    faceting = r - np.abs(np.sum(sphere.face_normals * sphere.triangles[:, 0], -1)).min()
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.08, 0.08, (3000, 3))
    sd, closest, normal = obj.signed_distance(pts)
    expect = np.linalg.norm(pts, axis=-1) - r
    assert np.abs(sd - expect).max() < faceting + 1e-6
    clear = np.abs(expect) > 2 * faceting
    assert np.array_equal(sd[clear] < 0, expect[clear] < 0)
    # The candidate search finds the exact closest triangle (brute force on a subset).
    sub = pts[:150]
    tri = obj.mesh().triangles  # the OBJ file rounds the coordinates
    rep = np.repeat(sub, len(tri), axis=0)
    corners = [np.tile(tri[:, i], (len(sub), 1)) for i in range(3)]
    allc = objlib._closest_on_triangles(rep, *corners)
    bf = np.linalg.norm(rep - allc, axis=-1).reshape(len(sub), -1).min(1)
    np.testing.assert_allclose(np.abs(sd[:150]), bf, atol=1e-9)
    samples, snormals = obj.sample_surface(500, seed=1)
    assert np.abs(obj.signed_distance(samples)[0]).max() < 1e-9
    assert objlib.object_from_spec(obj.spec()).bounding_box()[1][0] == obj.bounding_box()[1][0]
    prim = obj.primitives()
    assert len(prim) == 1 and prim[0]["type"] == "mesh" and prim[0]["faces"].shape[1] == 3
    assert abs(obj.volume() - 4 / 3 * math.pi * r ** 3) / (4 / 3 * math.pi * r ** 3) < 0.02


def test_mesh_object_recentres_and_scales(tmp_path):
    box = trimesh.creation.box(extents=[100, 60, 40])  # millimetres
    box.apply_translation([500, 0, 300])
    path = tmp_path / "box.stl"
    box.export(path)
    with pytest.raises(InvalidInput) as err:
        objlib.load_mesh_object(str(path))
    assert err.value.field == "scale" and "--scale" in err.value.message
    assert "100" in err.value.message
    obj = objlib.load_mesh_object(str(path), scale=0.001)
    lo, hi = obj.bounding_box()
    np.testing.assert_allclose(lo, [-0.05, -0.03, 0.0], atol=1e-12)
    np.testing.assert_allclose(hi, [0.05, 0.03, 0.04], atol=1e-12)
    assert obj.signed_distance(np.array([0, 0, 0.02]))[0] == pytest.approx(-0.02)


def test_mesh_loading_errors(tmp_path):
    with pytest.raises(InvalidInput) as err:
        objlib.load_mesh_object(str(tmp_path / "missing.obj"))
    assert err.value.field == "path"
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    with pytest.raises(InvalidInput) as err:
        objlib.load_mesh_object(str(empty))
    assert err.value.field in ("mesh.faces", "path")
    degenerate = write_obj(tmp_path / "flat.obj", [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]],
                           [[0, 1, 2], [0, 0, 1]])
    with pytest.raises(InvalidInput) as err:
        objlib.load_mesh_object(degenerate)
    assert err.value.field == "mesh.faces" and "degenerate" in err.value.message
    nan = write_obj(tmp_path / "nan.obj", [[0, 0, 0], [0.1, 0, 0], [0, float("nan"), 0]],
                    [[0, 1, 2]])
    with pytest.raises(InvalidInput) as err:
        objlib.load_mesh_object(nan)
    assert err.value.field == "mesh.vertices"
    tiny = trimesh.creation.box(extents=[0.001, 0.001, 0.001])
    tiny.export(tmp_path / "tiny.ply")
    with pytest.raises(InvalidInput) as err:
        objlib.load_mesh_object(str(tmp_path / "tiny.ply"))
    assert err.value.field == "scale"
