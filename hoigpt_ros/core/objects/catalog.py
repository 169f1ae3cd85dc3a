"""The object catalogue: builders of the procedural objects, their parameters, lookup."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from ..errors import UNKNOWN_OBJECT, HOIError, InvalidInput
from .model import (Grasp, MAX_EXTENT_M, MIN_EXTENT_M, ObjectModel, Primitive, ProceduralObject,
                    _capsule_between, _grasp, _prim, _scale_vector)
from .mesh import cached_mesh_object, mesh_key


# ============================================================ object builders
# Each builder maps resolved parameters (metres / radians / ratios) to primitives,
# grasps and an optional hinge; moving primitives are placed at articulation 0.
Built = Tuple[List[Primitive], List[Grasp], Optional[Dict[str, Any]]]


def _side_grasps(radius: float, z: float, name: str = "side") -> List[Grasp]:
    """Two side grasps of a vertical cylinder of ``radius`` at height ``z``."""
    return [_grasp(f"{name}_front", [0, 0, z], [0, 1, 0], [1, 0, 0], 2 * radius),
            _grasp(f"{name}_left", [0, 0, z], [-1, 0, 0], [0, 1, 0], 2 * radius)]


def _build_box(p) -> Built:
    h = np.array([p["size_x"], p["size_y"], p["size_z"]]) / 2.0
    prims = [_prim("box", h, [0, 0, h[2]])]
    narrow = [1, 0, 0] if h[0] <= h[1] else [0, 1, 0]
    grasps = [_grasp("top", [0, 0, 1.6 * h[2]], [0, 0, -1], narrow, 2 * min(h[0], h[1])),
              _grasp("side_front", [0, 0, h[2]], [0, 1, 0], [1, 0, 0], 2 * h[0]),
              _grasp("side_left", [0, 0, h[2]], [-1, 0, 0], [0, 1, 0], 2 * h[1])]
    return prims, grasps, None


def _build_can(p) -> Built:
    r, hh = p["radius"], p["height"] / 2.0
    prims = [_prim("cylinder", [r, hh], [0, 0, hh])]
    grasps = _side_grasps(r, hh) + [
        _grasp("top", [0, 0, 2 * hh - 0.2 * r], [0, 0, -1], [1, 0, 0], 2 * r)]
    return prims, grasps, None


def _build_bottle(p) -> Built:
    r, bh = p["radius"], p["body_height"]
    rn, nl = r * p["neck_ratio"], p["neck_length"]
    sh = 0.45 * r  # shoulder height: a flattened ellipsoid cap on the body
    cap_h = 0.35 * r
    top = bh + sh + nl
    prims = [_prim("cylinder", [r, bh / 2], [0, 0, bh / 2]),
             _prim("ellipsoid", [r, r, sh], [0, 0, bh]),
             _prim("cylinder", [rn, (sh + nl) / 2], [0, 0, bh + (sh + nl) / 2]),
             _prim("cylinder", [1.15 * rn, cap_h / 2], [0, 0, top + cap_h / 2])]
    grasps = _side_grasps(r, 0.5 * bh) + [
        _grasp("neck", [0, 0, bh + sh + 0.5 * nl], [0, 1, 0], [1, 0, 0], 2 * rn),
        _grasp("cap_top", [0, 0, top + 0.5 * cap_h], [0, 0, -1], [1, 0, 0], 2.3 * rn)]
    return prims, grasps, None


def _build_ball(p) -> Built:
    r = p["radius"]
    prims = [_prim("sphere", [r], [0, 0, r])]
    grasps = [_grasp("top", [0, 0, r], [0, 0, -1], [1, 0, 0], 2 * r),
              _grasp("side_front", [0, 0, r], [0, 1, 0], [1, 0, 0], 2 * r)]
    return prims, grasps, None


def _arc_capsules(center, radius: float, a0: float, a1: float, thickness: float,
                  segments: int, plane: str) -> List[Primitive]:
    """Capsules along a circular arc (a torus-like handle) in the x-z or x-y plane."""
    angles = np.linspace(a0, a1, segments + 1)
    c = np.asarray(center, dtype=np.float64)
    if plane == "xz":
        pts = [c + radius * np.array([math.cos(a), 0.0, math.sin(a)]) for a in angles]
    else:
        pts = [c + radius * np.array([math.cos(a), math.sin(a), 0.0]) for a in angles]
    return [_capsule_between(pts[i], pts[i + 1], thickness) for i in range(segments)]


def _build_mug(p) -> Built:
    r, h = p["radius"], p["height"]
    rh, th = p["handle_ratio"] * h, p["handle_thickness"]
    prims = [_prim("cylinder", [r, h / 2], [0, 0, h / 2])]
    prims += _arc_capsules([r, 0, h / 2], rh, -math.pi / 2, math.pi / 2, th, 6, "xz")
    grasps = [_grasp("handle", [r + rh, 0, h / 2], [-1, 0, 0], [0, 1, 0], 2 * th),
              _grasp("side_front", [0, 0, h / 2], [0, 1, 0], [1, 0, 0], 2 * r),
              _grasp("top_rim", [0, 0, h - 0.2 * r], [0, 0, -1], [0, 1, 0], 2 * r)]
    return prims, grasps, None


def _build_cup(p) -> Built:
    r, h = p["radius"], p["height"]
    foot = 0.12 * h
    prims = [_prim("cylinder", [0.75 * r, foot / 2 + 0.001], [0, 0, foot / 2 + 0.001]),
             _prim("cylinder", [r, (h - foot) / 2], [0, 0, foot + (h - foot) / 2])]
    grasps = _side_grasps(r, 0.55 * h) + [
        _grasp("top_rim", [0, 0, h - 0.2 * r], [0, 0, -1], [1, 0, 0], 2 * r)]
    return prims, grasps, None


def _build_banana(p) -> Built:
    length, r, bend = p["length"], p["radius"], p["bend"]
    arc_r = length / bend
    segments = 8
    angles = np.linspace(-bend / 2, bend / 2, segments + 1)
    mids = (angles[:-1] + angles[1:]) / 2.0
    # Thickest in the middle, tapering to 45 % at the tips.
    radii = r * (1.0 - 0.55 * (2.0 * np.abs(mids) / bend) ** 2)
    z = float(radii.max())  # the thickest segments rest on the table
    # Centre line bends in the table plane.
    centre = np.stack([arc_r * np.sin(angles), -arc_r * (1 - np.cos(angles)),
                       np.full_like(angles, z)], -1)
    y_mid = (centre[:, 1].max() + centre[:, 1].min()) / 2.0
    centre[:, 1] -= y_mid
    prims = [_capsule_between(centre[i], centre[i + 1], float(radii[i]))
             for i in range(segments)]
    mid_pt = np.array([0.0, -y_mid, z])
    grasps = [_grasp("middle_top", mid_pt, [0, 0, -1], [0, 1, 0], 2 * z),
              _grasp("end_top", centre[1], [0, 0, -1], [0, 1, 0], 2 * float(radii[0]))]
    return prims, grasps, None


def _build_hammer(p) -> Built:
    hl, hr = p["handle_length"], p["handle_radius"]
    head_len, hs = p["head_length"], p["head_size"]
    x0 = -(hl + hs) / 2.0  # centre the bounding box on the origin
    prims = [_prim("cylinder", [hr, hl / 2], [x0 + hl / 2, 0, hs], [1, 0, 0]),
             _prim("box", [hs, head_len / 2, hs], [x0 + hl, 0, hs])]
    grip = [x0 + 0.3 * hl, 0, hs]
    grasps = [_grasp("handle_top", grip, [0, 0, -1], [0, 1, 0], 2 * hr),
              _grasp("handle_side", grip, [0, 1, 0], [0, 0, 1], 2 * hr),
              _grasp("head_top", [x0 + hl, 0, 2 * hs], [0, 0, -1], [1, 0, 0], 2 * hs)]
    return prims, grasps, None


def _build_plate(p) -> Built:
    r, t = p["radius"], p["thickness"]
    prims = [_prim("cylinder", [0.6 * r, 0.2 * t], [0, 0, 0.2 * t]),
             _prim("cylinder", [r, 0.35 * t], [0, 0, 0.65 * t])]
    grasps = [_grasp("rim", [r - 0.3 * t, 0, 0.65 * t], [-1, 0, 0], [0, 0, 1], 0.7 * t),
              _grasp("rim_top", [r - 0.01, 0, t], [0, 0, -1], [1, 0, 0], 0.02)]
    return prims, grasps, None


def _build_spray_bottle(p) -> Built:
    r, bh, hh = p["radius"], p["body_height"], p["head_height"]
    rn, neck = 0.45 * r, 0.2 * r
    hz = bh + neck + hh / 2
    prims = [_prim("cylinder", [r, bh / 2], [0, 0, bh / 2]),
             _prim("cylinder", [rn, neck / 2 + 0.001], [0, 0, bh + neck / 2]),
             _prim("box", [0.7 * r, 0.4 * r, hh / 2], [0.2 * r, 0, hz]),
             _prim("cylinder", [0.12 * r, 0.25 * r], [1.15 * r, 0, hz + 0.2 * hh], [1, 0, 0]),
             _capsule_between([0.85 * r, 0, hz - 0.1 * hh], [1.05 * r, 0, hz - 0.6 * hh],
                              0.1 * r)]
    grasps = _side_grasps(r, 0.5 * bh, "body") + [
        _grasp("neck", [0, 0, bh + neck / 2], [1, 0, 0], [0, 1, 0], 2 * rn),
        _grasp("head", [0.2 * r, 0, hz], [0, 0, -1], [0, 1, 0], 0.8 * r)]
    return prims, grasps, None


def _build_pan(p) -> Built:
    r, d, hl = p["radius"], p["depth"], p["handle_length"]
    hr = 0.012
    prims = [_prim("cylinder", [r, d / 2], [0, 0, d / 2]),
             _capsule_between([0.9 * r, 0, 0.8 * d], [r + hl, 0, 0.8 * d], hr)]
    grasps = [_grasp("handle", [r + 0.6 * hl, 0, 0.8 * d], [0, 0, -1], [0, 1, 0], 2 * hr),
              _grasp("rim", [-r, 0, d], [1, 0, 0], [0, 0, 1], 0.3 * d)]
    return prims, grasps, None


def _build_phone(p) -> Built:
    h = np.array([p["width"], p["length"], p["thickness"]]) / 2.0
    prims = [_prim("box", h, [0, 0, h[2]])]
    grasps = [_grasp("pinch_sides", [0, 0, h[2]], [0, 0, -1], [1, 0, 0], 2 * h[0]),
              _grasp("edge", [0, -h[1], h[2]], [0, 1, 0], [0, 0, 1], 2 * h[2])]
    return prims, grasps, None


def _build_egg(p) -> Built:
    a, b = p["length"] / 2.0, p["width"] / 2.0
    prims = [_prim("ellipsoid", [a, b, b], [0, 0, b])]
    grasps = [_grasp("top", [0, 0, b], [0, 0, -1], [0, 1, 0], 2 * b),
              _grasp("ends", [0, 0, b], [0, 0, -1], [1, 0, 0], 2 * a)]
    return prims, grasps, None


def _lid_hinge(back_y: float, z: float, hi: float) -> Dict[str, Any]:
    # Axis -x: a positive angle lifts the front (-y) edge of a lid hinged at the back.
    return dict(axis=[-1.0, 0.0, 0.0], origin=[0.0, back_y, z], range=(0.0, hi))


def _build_box_lid(p) -> Built:
    hx, hy, hz, lt = p["size_x"] / 2, p["size_y"] / 2, p["size_z"] / 2, p["lid_thickness"]
    base_top = 2 * hz - lt
    prims = [_prim("box", [hx, hy, base_top / 2], [0, 0, base_top / 2]),
             _prim("box", [hx, hy, lt / 2], [0, 0, base_top + lt / 2], part="moving")]
    grasps = [_grasp("lid_front_edge", [0, -hy, base_top + lt / 2], [0, 1, 0], [0, 0, 1],
                     lt, "moving"),
              _grasp("lid_top", [0, -0.7 * hy, 2 * hz], [0, 0, -1], [0, 1, 0],
                     0.6 * hy, "moving"),
              _grasp("base_side", [0, 0, base_top / 2], [0, 1, 0], [1, 0, 0], 2 * hx)]
    return prims, grasps, _lid_hinge(hy, base_top, p["max_angle"])


def _build_laptop(p) -> Built:
    hx, hy = p["width"] / 2, p["depth"] / 2
    bt, st = p["base_thickness"], p["screen_thickness"]
    prims = [_prim("box", [hx, hy, bt / 2], [0, 0, bt / 2]),
             _prim("box", [hx, hy, st / 2], [0, 0, bt + st / 2], part="moving")]
    grasps = [_grasp("screen_front_edge", [0, -hy, bt + st / 2], [0, 1, 0], [0, 0, 1],
                     st, "moving"),
              _grasp("screen_corner", [hx, -hy, bt + st / 2], [-1, 0, 0], [0, 0, 1],
                     st, "moving"),
              _grasp("base_front", [0, -hy, bt / 2], [0, 1, 0], [0, 0, 1], bt)]
    return prims, grasps, _lid_hinge(hy, bt, p["max_angle"])


def _build_waffle_iron(p) -> Built:
    r, bh, lh = p["radius"], p["base_height"], p["lid_height"]
    hw, hlen, ht = 0.35 * r, 0.3 * r, 0.008
    prims = [_prim("cylinder", [r, bh / 2], [0, 0, bh / 2]),
             _prim("box", [hw, hlen / 2, ht], [0, -(r + hlen / 2) + 0.005, 0.5 * bh]),
             _prim("box", [0.5 * r, 0.06 * r, 0.5 * bh], [0, r, 0.5 * bh]),
             _prim("cylinder", [r, lh / 2], [0, 0, bh + lh / 2], part="moving"),
             _prim("box", [hw, hlen / 2, ht], [0, -(r + hlen / 2) + 0.005, bh + 0.5 * lh],
                   part="moving")]
    handle = [0, -(r + 0.6 * hlen), bh + 0.5 * lh]
    grasps = [_grasp("lid_handle", handle, [0, 1, 0], [0, 0, 1], 2 * ht, "moving"),
              _grasp("lid_handle_top", handle, [0, 0, -1], [1, 0, 0], 2 * hw, "moving"),
              _grasp("base_handle", [0, -(r + 0.6 * hlen), 0.5 * bh], [0, 1, 0], [0, 0, 1],
                     2 * ht)]
    return prims, grasps, _lid_hinge(r, bh, p["max_angle"])


@dataclass(frozen=True)
class Param:
    """An object parameter: default, the scale axis it follows, and a plausible range.

    ``axis`` is 'x', 'y', 'z', 'xy' (geometric mean of sx, sy), 'iso' (cube root of the
    product) or None (a ratio or angle, not scaled).
    """

    default: float
    axis: Optional[str]
    lo: float
    hi: float


@dataclass(frozen=True)
class ObjectType:
    """A registered procedural object type."""

    name: str
    category: str
    density: float  # kg/m^3 of the solid union (hollow objects get an effective value)
    params: Dict[str, Param]
    build: Callable[[Dict[str, float]], Built]


def _ptab(**kw: Tuple[float, Optional[str], float, float]) -> Dict[str, Param]:
    return {k: Param(*v) for k, v in kw.items()}


_REGISTRY: Dict[str, ObjectType] = {
    "box": ObjectType("box", "container", 250.0, _ptab(
        size_x=(0.16, "x", 0.08, 0.30), size_y=(0.12, "y", 0.06, 0.22),
        size_z=(0.10, "z", 0.04, 0.20)), _build_box),
    "can": ObjectType("can", "container", 900.0, _ptab(
        radius=(0.033, "xy", 0.025, 0.045), height=(0.12, "z", 0.08, 0.18)), _build_can),
    "bottle": ObjectType("bottle", "container", 800.0, _ptab(
        radius=(0.035, "xy", 0.025, 0.045), body_height=(0.16, "z", 0.12, 0.22),
        neck_ratio=(0.4, None, 0.3, 0.5), neck_length=(0.05, "z", 0.03, 0.07)),
        _build_bottle),
    "ball": ObjectType("ball", "toy", 400.0, _ptab(
        radius=(0.035, "iso", 0.02, 0.11)), _build_ball),
    "mug": ObjectType("mug", "kitchenware", 650.0, _ptab(
        radius=(0.04, "xy", 0.03, 0.05), height=(0.095, "z", 0.07, 0.12),
        handle_ratio=(0.3, None, 0.24, 0.36), handle_thickness=(0.007, "iso", 0.005, 0.01)),
        _build_mug),
    "cup": ObjectType("cup", "kitchenware", 300.0, _ptab(
        radius=(0.04, "xy", 0.03, 0.05), height=(0.09, "z", 0.06, 0.12)), _build_cup),
    "banana": ObjectType("banana", "food", 950.0, _ptab(
        length=(0.19, "iso", 0.15, 0.23), radius=(0.018, "iso", 0.014, 0.022),
        bend=(1.0, None, 0.6, 1.4)), _build_banana),
    "hammer": ObjectType("hammer", "tool", 1500.0, _ptab(
        handle_length=(0.25, "x", 0.2, 0.32), handle_radius=(0.013, "iso", 0.01, 0.016),
        head_length=(0.1, "y", 0.08, 0.13), head_size=(0.022, "iso", 0.018, 0.028)),
        _build_hammer),
    "plate": ObjectType("plate", "kitchenware", 1200.0, _ptab(
        radius=(0.12, "xy", 0.09, 0.15), thickness=(0.016, "z", 0.01, 0.022)), _build_plate),
    "spray_bottle": ObjectType("spray bottle", "container", 600.0, _ptab(
        radius=(0.035, "xy", 0.028, 0.042), body_height=(0.17, "z", 0.13, 0.2),
        head_height=(0.06, "z", 0.045, 0.07)), _build_spray_bottle),
    "pan": ObjectType("pan", "kitchenware", 500.0, _ptab(
        radius=(0.12, "xy", 0.09, 0.15), depth=(0.045, "z", 0.03, 0.06),
        handle_length=(0.18, "x", 0.14, 0.22)), _build_pan),
    "phone": ObjectType("phone", "electronics", 2100.0, _ptab(
        width=(0.072, "x", 0.065, 0.08), length=(0.15, "y", 0.13, 0.17),
        thickness=(0.008, "z", 0.007, 0.01)), _build_phone),
    "egg": ObjectType("egg", "food", 1030.0, _ptab(
        length=(0.06, "x", 0.05, 0.07), width=(0.044, "iso", 0.038, 0.05)), _build_egg),
    "box_lid": ObjectType("box", "articulated", 300.0, _ptab(
        size_x=(0.2, "x", 0.12, 0.3), size_y=(0.14, "y", 0.08, 0.2),
        size_z=(0.08, "z", 0.05, 0.14), lid_thickness=(0.012, "z", 0.008, 0.02),
        max_angle=(1.9, None, 1.6, 2.2)), _build_box_lid),
    "laptop": ObjectType("laptop", "articulated", 900.0, _ptab(
        width=(0.32, "x", 0.28, 0.38), depth=(0.22, "y", 0.19, 0.26),
        base_thickness=(0.015, "z", 0.012, 0.02), screen_thickness=(0.007, "z", 0.005, 0.01),
        max_angle=(2.3, None, 2.0, 2.5)), _build_laptop),
    "waffle_iron": ObjectType("waffle iron", "articulated", 700.0, _ptab(
        radius=(0.11, "xy", 0.09, 0.13), base_height=(0.05, "z", 0.04, 0.07),
        lid_height=(0.035, "z", 0.025, 0.045), max_angle=(1.6, None, 1.3, 1.9)),
        _build_waffle_iron),
}


# ============================================================ public constructors
def list_objects() -> List[str]:
    """Ids of the procedural objects, sorted."""
    return sorted(_REGISTRY)


def _object_type(object_id: Any) -> ObjectType:
    if not isinstance(object_id, str) or object_id not in _REGISTRY:
        raise HOIError(f"unknown object {object_id!r}; known: {', '.join(list_objects())}",
                       "object_id", UNKNOWN_OBJECT)
    return _REGISTRY[object_id]


def _axis_factor(s: np.ndarray, axis: Optional[str]) -> float:
    if axis is None:
        return 1.0
    if axis == "xy":
        return float(math.sqrt(s[0] * s[1]))
    if axis == "iso":
        return float(np.cbrt(np.prod(s)))
    return float(s["xyz".index(axis)])


def _resolve_params(kind: ObjectType, scale: np.ndarray, params: Dict[str, Any]):
    unknown = sorted(set(params) - set(kind.params))
    if unknown:
        raise InvalidInput(f"unknown parameter(s) {unknown}; known: {sorted(kind.params)}",
                           f"params.{unknown[0]}")
    out = {}
    for key, spec in kind.params.items():
        value = params.get(key, spec.default)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise InvalidInput(f"must be a number, got {value!r}", f"params.{key}")
        if not math.isfinite(value) or value <= 0:
            raise InvalidInput(f"must be a positive finite number, got {value}",
                               f"params.{key}")
        if spec.axis is None and not spec.lo <= value <= spec.hi:
            raise InvalidInput(f"must be in [{spec.lo}, {spec.hi}], got {value}",
                               f"params.{key}")
        out[key] = value * _axis_factor(scale, spec.axis)
    return out


def _check_extent(model: ObjectModel, field: str) -> None:
    lo, hi = model.bounding_box(0.0)
    extent = float(np.max(hi - lo))
    if extent > MAX_EXTENT_M or extent < MIN_EXTENT_M:
        raise InvalidInput(
            f"object size {extent:.4g} m is outside [{MIN_EXTENT_M}, {MAX_EXTENT_M}] m; "
            f"pass a --scale that brings it into range (metres expected)", field)


def get_object(object_id: str, scale: Any = 1.0, **params: Any) -> ObjectModel:
    """Build a procedural object; ``scale`` (number or per-axis (sx, sy, sz)) scales the sizes.

    ``params`` override the type's defaults (see ``_REGISTRY``); lengths in metres,
    ratios and angles unscaled. Unknown ids raise :class:`HOIError` with
    ``code = UNKNOWN_OBJECT``; bad values raise :class:`InvalidInput`.
    """
    kind = _object_type(object_id)
    resolved = _resolve_params(kind, _scale_vector(scale), params)
    prims, grasps, hinge = kind.build(resolved)
    model = ProceduralObject(object_id, kind.name, kind.category, resolved, prims, grasps,
                             hinge, kind.density)
    _check_extent(model, "scale")
    return model


def make_random_object(object_id: str, rng: Optional[np.random.Generator] = None
                       ) -> ObjectModel:
    """Build an object of type ``object_id`` with every parameter drawn in its range."""
    kind = _object_type(object_id)
    rng = np.random.default_rng() if rng is None else rng
    params = {k: float(rng.uniform(p.lo, p.hi)) for k, p in kind.params.items()}
    return get_object(object_id, **params)


def object_from_spec(spec: Any) -> ObjectModel:
    """Rebuild an object from :meth:`ObjectModel.spec` (a dict or its JSON string)."""
    if isinstance(spec, str):
        try:
            spec = json.loads(spec)
        except json.JSONDecodeError as exc:
            raise InvalidInput(f"not valid JSON: {exc}", "spec")
    if not isinstance(spec, dict):
        raise InvalidInput(f"must be a dict, got {type(spec).__name__}", "spec")
    kind = spec.get("kind", "procedural")
    if kind == "procedural":
        params = spec.get("params", {})
        if not isinstance(params, dict):
            raise InvalidInput("must be a dict", "spec.params")
        return get_object(spec.get("object_id"), **params)
    if kind == "mesh":
        if "path" not in spec:
            raise InvalidInput("mesh spec needs a 'path'", "spec.path")
        return cached_mesh_object(spec["path"], spec.get("object_id"), spec.get("scale", 1.0),
                                  bool(spec.get("recenter", True)))
    raise InvalidInput(f"must be 'procedural' or 'mesh', got {kind!r}", "spec.kind")


def object_key(spec: Any, object_id: str = "") -> str:
    """Return a key that is equal for two specs (or a library id) of the same shape.

    Mesh specs compare by file content (sha256), scale and recentring, so one mesh
    copied to another path is the same object; procedural ones by id and parameters.
    """
    if not spec:
        spec = get_object(object_id).spec() if object_id in _REGISTRY else {"id": object_id}
    if isinstance(spec, str):
        spec = json.loads(spec)
    if spec.get("kind") == "mesh":
        return mesh_key(spec)
    if spec.get("kind", "procedural") == "procedural" and "object_id" in spec:
        full = object_from_spec(spec).spec()
        params = {k: round(float(v), 9) for k, v in sorted(full["params"].items())}
        return json.dumps(["procedural", full["object_id"], params])
    return json.dumps(spec, sort_keys=True, default=str)
