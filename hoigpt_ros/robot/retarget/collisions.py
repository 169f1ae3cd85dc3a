"""Collision proxies of a robot hand (spheres on its links) and collision resolution."""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ...core.errors import HOIError, InvalidInput
from ...core.geometry import object_transform, signed_distance_world, to_object_frame
from ..hands import RobotHand, load_hand
from .options import WorldFitOptions
from .filters import zero_phase_lowpass
from .mesh_proxy import box_surface_points, mesh_spheres
from .jacobians import (frame_normal_equations, jacobian_columns, jacobian_rows, joint_axes,
                        link_ancestry)


@dataclass
class CollisionProxy:
    """Spheres standing in for a hand's URDF collision geometry: link, centre, radius."""

    links: List[str]
    centers: np.ndarray  # (P, 3) in each link's frame
    radii: np.ndarray  # (P,)


def _collision_points(geom: ET.Element, origin: np.ndarray, urdf_path: str,
                      palm: bool) -> List[Tuple[np.ndarray, float]]:
    """Sphere centres/radii covering one URDF collision geometry (in the link frame).

    Meshes get spheres fitted once per file (:mod:`.mesh_proxy`); primitives are covered
    exactly as before (boxes by a zero-radius grid on their faces).
    """
    def place(local: np.ndarray) -> np.ndarray:
        return origin[:3, :3] @ local + origin[:3, 3]

    if geom.find("mesh") is not None:
        return mesh_spheres(urdf_path, geom.find("mesh"), origin, palm)
    sphere, cyl, box = geom.find("sphere"), geom.find("cylinder"), geom.find("box")
    if sphere is not None:
        return [(place(np.zeros(3)), float(sphere.get("radius", "0")))]
    if cyl is not None:
        radius, length = float(cyl.get("radius", "0")), float(cyl.get("length", "0"))
        count = max(2, int(np.ceil(length / max(radius, 1e-3))) + 1)
        return [(place(np.array([0.0, 0.0, z])), radius)
                for z in np.linspace(-length / 2, length / 2, count)]
    if box is not None:  # a grid on each face, zero radius
        size = np.array([float(v) for v in box.get("size", "0 0 0").split()])
        return [(place(p), 0.0) for p in box_surface_points(size)]
    return []


@functools.lru_cache(maxsize=16)
def collision_proxy(urdf_path: str) -> CollisionProxy:
    """Sphere proxy of every ``<collision>`` sphere/cylinder/box/mesh in the URDF."""
    from ..retarget_kinematics import _origin
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot parse URDF {urdf_path}: {exc}", "urdf") from None
    links, centers, radii = [], [], []
    moved = _moved_links(root)
    for link in root.findall("link"):
        for coll in link.findall("collision"):
            geom = coll.find("geometry")
            if geom is None:
                continue
            for center, radius in _collision_points(geom, _origin(coll, "collision"),
                                                    urdf_path, link.get("name") not in moved):
                links.append(link.get("name", ""))
                centers.append(center)
                radii.append(radius)
    return CollisionProxy(links, np.reshape(centers, (-1, 3)), np.asarray(radii))


def _moved_links(root: ET.Element) -> set:
    """Names of the links below some non-fixed joint of a parsed URDF."""
    parent = {j.find("child").get("link"): (j.find("parent").get("link"), j.get("type"))
              for j in root.findall("joint")
              if j.find("child") is not None and j.find("parent") is not None}
    moved = set()
    for link in parent:
        node = link
        while node in parent:
            node, kind = parent[node]
            if kind != "fixed":
                moved.add(link)
                break
    return moved


@functools.lru_cache(maxsize=16)
def _proxy_groups(urdf_path: str) -> Tuple[Tuple[str, np.ndarray, np.ndarray], ...]:
    """Per link of the proxy: its name, its spheres' indices and their centres (4, n).

    Centres are homogeneous columns, so placing a link's spheres is one matrix product of
    its frames (T, 4, 4) for every frame of a batch.
    """
    proxy = collision_proxy(urdf_path)
    links = np.array(proxy.links)
    groups = []
    for name in dict.fromkeys(proxy.links):
        index = np.flatnonzero(links == name)
        groups.append((name, index, np.vstack([proxy.centers[index].T, np.ones(len(index))])))
    return tuple(groups)


def place_proxy(hand: RobotHand, frames: Dict[str, np.ndarray]) -> np.ndarray:
    """Proxy sphere centres (T, P, 3) in the base frame from FK ``frames`` (T, 4, 4 each)."""
    groups = _proxy_groups(hand.urdf_path)
    count = frames[hand.kinematics.model.root].shape[0]
    out = np.empty((count, len(collision_proxy(hand.urdf_path).radii), 3))
    for name, index, homogeneous in groups:
        placed = np.ascontiguousarray(frames[name]).reshape(-1, 4) @ homogeneous
        out[:, index] = placed.reshape(count, 4, -1)[:, :3].transpose(0, 2, 1)
    return out


def base_to_world(rot_w: np.ndarray, pos_w: np.ndarray, points: np.ndarray) -> np.ndarray:
    """World points (T, P, 3) from base-frame ``points`` and base rotations/positions.

    A batched matrix product (``einsum`` over the same indices is ~15x slower).
    """
    return points @ rot_w.transpose(0, 2, 1) + pos_w[:, None]


def proxy_points(hand: RobotHand, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Proxy sphere centres (T, P, 3) in the base frame for joints (T, J), and radii (P,)."""
    return (place_proxy(hand, hand.kinematics.forward(q)),
            collision_proxy(hand.urdf_path).radii)


@functools.lru_cache(maxsize=32)
def _finger_radius_cached(urdf_path: str, yaml_path: str, side: str) -> float:
    hand = load_hand(yaml_path, side)
    proxy = collision_proxy(urdf_path)
    tips = hand.fingertip_positions(hand.neutral()[None])[0]
    centers, _ = proxy_points(hand, hand.neutral()[None])
    gap = np.abs(np.linalg.norm(centers[0][:, None] - tips[None], axis=-1)
                 - proxy.radii[:, None])  # ~0 for a sphere whose surface holds the tip
    best = np.argmin(np.where(proxy.radii[:, None] > 0, gap, np.inf), axis=0)
    return float(np.max(proxy.radii[best])) if proxy.radii.max(initial=0) > 0 else 0.0


def finger_radius(hand: RobotHand) -> float:
    """Radius (m) of the robot fingertip spheres (the proxy sphere at each fingertip)."""
    return _finger_radius_cached(hand.urdf_path, hand.yaml_path, hand.side)


def _object_bounds(obj: Any, obj_feats: np.ndarray) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Object-frame box (lo, hi) holding the object at every articulation of the sequence."""
    art = np.asarray(object_transform(obj_feats)[2], dtype=np.float64).reshape(-1)
    stride = max(len(art) // 16, 1)
    samples = np.unique(np.r_[np.linspace(art.min(), art.max(), 9), art[::stride]])
    try:
        boxes = [obj.bounding_box(float(a)) for a in samples]
    except (NotImplementedError, AttributeError, HOIError):
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def proxy_signed_distance(obj: Any, world: np.ndarray, obj_feats: np.ndarray,
                          reach: float) -> Tuple[np.ndarray, np.ndarray]:
    """Signed distance (T, P) and normal (T, P, 3) of world points (T, P, 3) to the object.

    Only points within ``reach`` of the object's bounding box are queried exactly (most
    of a hand's collision spheres are far from the object); the others get their distance
    to that box, a lower bound of the true distance, and a zero normal. Callers use the
    result only where it is below ``reach``, so the answer there is exact.
    """
    bounds = _object_bounds(obj, obj_feats)
    if bounds is None:
        sd, _, normal = signed_distance_world(obj, world, obj_feats)
        return np.asarray(sd), np.asarray(normal)
    local = to_object_frame(world, obj_feats)
    outside = np.maximum(np.maximum(bounds[0] - local, local - bounds[1]), 0.0)
    sd = np.linalg.norm(outside, axis=-1)
    normal = np.zeros(world.shape)
    t, p = np.nonzero(sd <= reach)
    if t.size:
        near_sd, _, near_normal = signed_distance_world(obj, world[t, p][:, None],
                                                        obj_feats[t])
        sd[t, p] = np.asarray(near_sd)[:, 0]
        normal[t, p] = np.asarray(near_normal)[:, 0]
    return sd, normal


def _penetration_push(hand: RobotHand, q: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                      obj: Any, obj_feats: Optional[np.ndarray],
                      opts: WorldFitOptions) -> np.ndarray:
    """World translation (T, 3) that lifts the proxy out of its deepest penetration."""
    centers, radii = proxy_points(hand, q)
    world = base_to_world(rot_w, pos_w, centers)
    push = np.zeros((q.shape[0], 3))
    table = radii - world[..., 2]  # (T, P) depth below the table plane
    if obj is not None and obj_feats is not None:
        reach = float(radii.max(initial=0.0)) + opts.tolerated_depth_m + 0.01
        sd, normal = proxy_signed_distance(obj, world, obj_feats, reach)
        depth = radii - sd
        worst = np.argmax(depth, axis=1)
        rows = np.arange(q.shape[0])
        amount = depth[rows, worst] - opts.tolerated_depth_m
        on = amount > 0
        push[on] = np.asarray(normal)[rows, worst][on] * (amount[on, None]
                                                          + opts.push_margin_m)
    lift = table.max(axis=1) - opts.tolerated_depth_m
    push[:, 2] = np.maximum(push[:, 2], np.where(lift > 0, lift + opts.push_margin_m, 0.0))
    return push


def _contact_pull(hand: RobotHand, q: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                  obj: Any, obj_feats: Optional[np.ndarray], contact: np.ndarray,
                  opts: WorldFitOptions, band: Optional[float] = None,
                  keep: Optional[float] = None) -> np.ndarray:
    """World translation (T, 3) closing a small gap to the object where the human touches it.

    Humans often hold with finger sides or the palm, which the fingertip targets do not
    place; where the labels say contact and the nearest proxy sphere is within ``band``
    (default ``pull_band_m``) of the surface, the base moves that gap less ``keep``
    (default ``-contact_squeeze_m``: that far into it) towards it.
    """
    band = opts.pull_band_m if band is None else band
    keep = -opts.contact_squeeze_m if keep is None else keep
    pull = np.zeros((q.shape[0], 3))
    if obj is None or obj_feats is None or not contact.any():
        return pull
    centers, radii = proxy_points(hand, q)
    world = base_to_world(rot_w, pos_w, centers)
    reach = float(radii.max(initial=0.0)) + band + 0.01
    sd, normal = proxy_signed_distance(obj, world, obj_feats, reach)
    gap = sd - radii
    rows = np.arange(q.shape[0])
    nearest = np.argmin(gap, axis=1)
    amount = gap[rows, nearest] - keep
    on = contact & (amount > 0) & (amount < band)
    pull[on] = -np.asarray(normal)[rows, nearest][on] * amount[on, None]
    return pull


def close_contact_gaps(hand: RobotHand, q: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                       obj: Any, obj_feats: Optional[np.ndarray], contact: np.ndarray,
                       options: Optional[WorldFitOptions] = None) -> np.ndarray:
    """World translation (T, 3) of the base closing the contact gaps a resolution left.

    Resolving collisions moves the base and fingers out of the object and can leave the
    hand a few millimetres short of a surface the human hand touches (the gate then finds
    a moving object unsupported). Where the labels say contact and the nearest proxy
    sphere is within ``close_band_m`` of the surface, the base moves so that it ends
    ``close_to_m`` off it, unless some sphere would then be deeper than
    ``tolerated_depth_m`` in the object or below the table: those frames keep their pose.
    """
    opts = options or WorldFitOptions()
    pull = _contact_pull(hand, q, rot_w, pos_w, obj, obj_feats, contact, opts,
                         opts.close_band_m, opts.close_to_m)
    for _ in range(2):  # the smoothed moves are checked again
        pull = zero_phase_lowpass(_unless_deep(hand, q, rot_w, pos_w, obj, obj_feats, pull,
                                               opts), hand.low_pass_alpha)
    return _unless_deep(hand, q, rot_w, pos_w, obj, obj_feats, pull, opts)


def _unless_deep(hand: RobotHand, q: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                 obj: Any, obj_feats: np.ndarray, pull: np.ndarray, opts: WorldFitOptions
                 ) -> np.ndarray:
    """``pull`` (T, 3) with no move where it would put a sphere deeper than the tolerance."""
    moved = np.flatnonzero(np.any(pull != 0.0, axis=1))
    if not len(moved):
        return pull
    centers, radii = proxy_points(hand, q[moved])
    world = base_to_world(rot_w[moved], pos_w[moved] + pull[moved], centers)
    sd, _ = proxy_signed_distance(obj, world, obj_feats[moved],
                                  float(radii.max(initial=0.0)) + 0.01)
    deep = (radii - sd).max(axis=1) > opts.tolerated_depth_m
    low = (radii - world[..., 2]).max(axis=1) > opts.tolerated_depth_m
    out = pull.copy()
    out[moved[deep | low]] = 0.0
    return out


# Collision resolution on the robot's own collision proxy. The fingertip targets and the
# finger-finger clearance act on bone lines; the pushes above move the base only. Where a
# hand wraps an object (or pinches it) the robot's longer fingers still pass through it
# or through each other, and no base translation can fix both sides. So, at the frames
# where some proxy sphere is too deep in the object, the table or another finger, damped
# Gauss-Newton steps on the joints *and* the base offset move exactly those spheres out.
@dataclass
class ProxyLayout:
    """Per-hand constants of the proxy: joint ancestry, finger pairs that may collide."""

    ancestry: np.ndarray  # (P, n_all) 1 where a moving joint moves the sphere's link
    pair_a: np.ndarray  # (Q,) sphere index of each cross-finger pair, grouped by link pair
    pair_b: np.ndarray  # (Q,)
    # Clearance (Q,) >= 0 of the pair's two fingers at the zero pose: fingers built closer
    # than the resolver's gap goal (parallel Inspire fingers) are held only to that.
    pair_rest_gap: np.ndarray
    # Broad phase: the pairs of link pair g are pair_a/b[block_start[g]:block_start[g + 1]];
    # a link's spheres lie within link_reach of their mean (link_average @ centres).
    block_start: np.ndarray  # (G + 1,)
    block_links: np.ndarray  # (G, 2) indices of the two links (rows of link_average)
    link_average: np.ndarray  # (L, P) mean over each link's spheres
    link_reach: np.ndarray  # (L,) max over its spheres of |centre - mean| + radius


def _finger_of_links(hand: RobotHand) -> Dict[str, str]:
    """Link -> its finger: the link below the palm on its branch ('' for the palm and above).

    The palm is the first link from the root with more than one child, so a root that
    holds the palm on a fixed joint (a wrist frame added for ``base_frame``, a mounting
    flange) does not make the whole hand one finger.
    """
    parent = {j.child: j.parent for j in hand.kinematics.model.joints}
    children: Dict[str, List[str]] = {}
    for child, par in parent.items():
        children.setdefault(par, []).append(child)
    palm = hand.kinematics.model.root
    while len(children.get(palm, [])) == 1:
        palm = children[palm][0]
    out = {}
    for link in list(parent) + [hand.kinematics.model.root]:
        chain = [link]
        while chain[-1] in parent:
            chain.append(parent[chain[-1]])
        out[link] = chain[chain.index(palm) - 1] if palm in chain[1:] else ""
    return out


@functools.lru_cache(maxsize=32)
def _proxy_layout_cached(urdf_path: str, yaml_path: str, side: str) -> ProxyLayout:
    hand = load_hand(yaml_path, side)
    proxy = collision_proxy(urdf_path)
    ancestry = link_ancestry(hand, proxy.links)
    finger = _finger_of_links(hand)
    owner = np.array([finger.get(link, "") for link in proxy.links])
    ia, ib = np.triu_indices(len(owner), 1)
    keep = (owner[ia] != owner[ib]) & (owner[ia] != "") & (owner[ib] != "") \
        & (proxy.radii[ia] > 0) & (proxy.radii[ib] > 0)
    ia, ib = ia[keep], ib[keep]
    # Link pairs already touching at the zero pose are structural (the gate excludes them).
    centers, radii = proxy_points(hand, hand.clip(np.zeros(hand.num_joints))[None])
    gap = np.linalg.norm(centers[0, ia] - centers[0, ib], axis=-1) - radii[ia] - radii[ib]
    links = np.array(proxy.links)
    touching = {(a, b) for a, b in zip(links[ia][gap < 0], links[ib][gap < 0])}
    keep = np.array([(a, b) not in touching and (b, a) not in touching
                     for a, b in zip(links[ia], links[ib])], dtype=bool)
    fingers = [tuple(sorted(pair)) for pair in zip(owner[ia[keep]], owner[ib[keep]])]
    rest: Dict[Tuple[str, str], float] = {}
    for pair, clearance in zip(fingers, gap[keep]):
        rest[pair] = min(rest.get(pair, np.inf), max(float(clearance), 0.0))
    return _with_broad_phase(ancestry, ia[keep], ib[keep], urdf_path,
                             np.array([rest[pair] for pair in fingers]))


def _with_broad_phase(ancestry: np.ndarray, pair_a: np.ndarray, pair_b: np.ndarray,
                      urdf_path: str, rest_gap: np.ndarray) -> ProxyLayout:
    """Build the layout: sphere pairs grouped by link pair, and each link's bound."""
    proxy = collision_proxy(urdf_path)
    groups = _proxy_groups(urdf_path)
    names = len(groups)
    link_of = np.zeros(len(proxy.radii), dtype=int)
    for g, (_, index, _) in enumerate(groups):
        link_of[index] = g
    average = np.zeros((names, len(link_of)))
    average[link_of, np.arange(len(link_of))] = 1.0
    average /= average.sum(axis=1, keepdims=True)
    spread = np.linalg.norm(proxy.centers - (average @ proxy.centers)[link_of], axis=1)
    reach = np.zeros(names)
    np.maximum.at(reach, link_of, spread + proxy.radii)
    key = link_of[pair_a] * names + link_of[pair_b]
    order = np.argsort(key, kind="stable")
    blocks, start = np.unique(key[order], return_index=True)
    return ProxyLayout(ancestry, pair_a[order], pair_b[order], rest_gap[order],
                       np.r_[start, len(order)].astype(int),
                       np.stack([blocks // names, blocks % names], axis=1),
                       average, reach)


def _self_excess(layout: ProxyLayout, world: np.ndarray, radii: np.ndarray,
                 gap_goal: float) -> np.ndarray:
    """Excess (T, Q) of every finger sphere pair: r_a + r_b + gap - distance.

    The gap is ``gap_goal``, or the pair's fingers' clearance at rest where that is less.
    Exact wherever it can be positive; ``-inf`` where the link bounds of the pair's two
    links are apart by more than their reaches plus the gap (no pair of theirs is close):
    most link pairs are far apart in most frames, and Q is thousands of pairs.
    """
    out = np.full((world.shape[0], len(layout.pair_a)), -np.inf)
    means = layout.link_average @ world  # (T, L, 3)
    la, lb = layout.block_links[:, 0], layout.block_links[:, 1]
    apart = np.linalg.norm(means[:, la] - means[:, lb], axis=-1)
    t, g = np.nonzero(apart < layout.link_reach[la] + layout.link_reach[lb] + gap_goal)
    if t.size == 0:
        return out
    counts = np.diff(layout.block_start)[g]
    first = np.repeat(layout.block_start[g] - np.cumsum(counts) + counts, counts)
    k = first + np.arange(counts.sum())
    frames = np.repeat(t, counts)
    a, b = layout.pair_a[k], layout.pair_b[k]
    dist = np.linalg.norm(world[frames, a] - world[frames, b], axis=-1)
    out[frames, k] = radii[a] + radii[b] + np.minimum(gap_goal, layout.pair_rest_gap[k]) - dist
    return out


def point_jacobian(hand: RobotHand, axes: np.ndarray, origins: np.ndarray,
                   centers: np.ndarray, spheres: np.ndarray) -> np.ndarray:
    """Jacobians (K, 3, J) of proxy sphere centres (K, 3) w.r.t. the actuated joints.

    ``axes``/``origins`` (K, n_all, 3) are the joint axes and origins of each row's frame
    (:func:`.jacobians.joint_axes`), ``spheres`` (K,) the proxy index of each centre.
    """
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    return jacobian_columns(hand, axes, origins, centers, layout.ancestry[spheres])


def _violations(hand: RobotHand, q: np.ndarray, world: np.ndarray, rot_w: np.ndarray,
                obj: Any, obj_feats: Optional[np.ndarray], opts: WorldFitOptions
                ) -> Tuple[np.ndarray, ...]:
    """Object/table (T, P) and self (T, Q) excess depths, and the object normals (T, P, 3)."""
    proxy = collision_proxy(hand.urdf_path)
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    radii = proxy.radii
    obj_excess = np.full(world.shape[:2], -np.inf)
    normal = np.zeros(world.shape)
    if obj is not None and obj_feats is not None:
        reach = float(radii.max(initial=0.0)) + 0.01
        sd, normal = proxy_signed_distance(obj, world, obj_feats, reach)
        obj_excess = radii - sd - opts.object_depth_goal_m
    table_excess = radii - world[..., 2] - opts.object_depth_goal_m
    if len(layout.pair_a) == 0:  # no finger pairs can collide (e.g. a 1-DoF-finger hand)
        return obj_excess, table_excess, np.zeros((len(world), 0)), normal
    self_excess = _self_excess(layout, world, radii, opts.self_gap_goal_m)
    return obj_excess, table_excess, self_excess, normal


def _resolution_step(hand: RobotHand, q: np.ndarray, d: np.ndarray, rot_w: np.ndarray,
                     excess: Tuple[np.ndarray, ...],
                     opts: WorldFitOptions) -> Tuple[np.ndarray, np.ndarray]:
    """One damped Gauss-Newton step (on frames ``q``/``d`` given) out of the excesses."""
    obj_excess, table_excess, self_excess, normal = excess
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    count, joints = q.shape
    free = np.array([n not in hand.hold_joints for n in hand.joint_names], dtype=float)
    frames, axes, origins = joint_axes(hand, q)
    centers = place_proxy(hand, frames)

    def rows_of(t: np.ndarray, p: np.ndarray, direction: np.ndarray,
                with_offset: bool) -> np.ndarray:
        rows = jacobian_rows(hand, axes[t], origins[t], centers[t, p],
                             layout.ancestry[p], direction) * free
        return np.concatenate([rows, direction * float(with_offset)], axis=1)

    up = np.einsum("tji,j->ti", rot_w, np.array([0.0, 0.0, 1.0]))
    terms = []
    # Spheres within ``resolve_guard_m`` of violating enter with a zero residual: the step
    # then keeps them where they are instead of pushing them in while it frees the others.
    guard = -opts.resolve_guard_m
    for depth_excess, direction in ((obj_excess, None), (table_excess, up)):
        t, p = np.nonzero(depth_excess > guard)
        local = (np.einsum("kji,kj->ki", rot_w[t], normal[t, p]) if direction is None
                 else direction[t])
        terms.append((t, rows_of(t, p, local, True), depth_excess[t, p].clip(0.0)))
    t, k = np.nonzero(self_excess > guard)
    a, b = layout.pair_a[k], layout.pair_b[k]
    diff = centers[t, a] - centers[t, b]
    unit = diff / np.linalg.norm(diff, axis=-1).clip(1e-9)[:, None]
    terms.append((t, rows_of(t, a, unit, False) - rows_of(t, b, unit, False),
                  self_excess[t, k].clip(0.0)))
    t = np.concatenate([x[0] for x in terms])
    order = np.argsort(t, kind="stable")
    rows = np.concatenate([x[1] for x in terms])[order]
    res = np.concatenate([x[2] for x in terms])[order]
    t = t[order]
    hess, grad = frame_normal_equations(t, rows.reshape(-1, joints + 3), res, count)
    hess += np.diag(np.r_[np.full(joints, opts.resolve_damping),
                          np.full(3, opts.resolve_offset_damping)])
    step = np.linalg.solve(hess, grad[..., None])[..., 0]
    q = hand.clip(q + np.clip(step[:, :joints] * free, -opts.max_step, opts.max_step))
    return q, d + np.clip(step[:, joints:], -opts.max_offset_step, opts.max_offset_step)


def resolve_collisions(hand: RobotHand, q: np.ndarray, d: np.ndarray, rot_w: np.ndarray,
                       pos_w: np.ndarray, obj: Any = None,
                       obj_feats: Optional[np.ndarray] = None,
                       options: Optional[WorldFitOptions] = None
                       ) -> Tuple[np.ndarray, np.ndarray]:
    """Joints (T, J) and base offsets (T, 3, wrist frame) with the proxy out of collisions.

    Only frames where a proxy sphere is deeper than ``object_depth_goal_m`` in the object
    or the table, or two fingers' spheres are closer than ``self_gap_goal_m``, change.
    The midpoints between frames are checked too (a player interpolates the plan, and a
    fast hand can pass through a small object between two clear frames): a step that
    clears a midpoint is applied to both of its frames. The linearised steps are not
    monotone (freeing one sphere can push another, not yet violating, into the object or a
    neighbouring finger; the next step frees that one), so each frame returns the state of
    the iteration where its merit (:meth:`_StateExcess.frame_merit`) was lowest, unless
    that spoils a midpoint with a neighbour taken from another pass (:func:`_consistent`):
    no frame leaves with a worse merit than it came in with.
    """
    opts = options or WorldFitOptions()
    q, d = q.copy(), d.copy()
    feats = None if obj_feats is None else np.asarray(obj_feats, dtype=np.float64)
    states = _StateExcess(hand, rot_w, pos_w, obj, feats, opts)
    every = np.arange(q.shape[0])
    states.evaluate(q, d, np.arange(states.size))
    first_q, first_d = q.copy(), d.copy()
    best, best_q, best_d = states.frame_merit(every), q.copy(), d.copy()
    for _ in range(opts.resolve_iterations):
        hit = np.flatnonzero(states.worst > opts.resolve_tolerance_m)
        if hit.size == 0:
            break
        step_q, step_d, moved = _frame_steps(states, q, d, hit)
        q[moved] = hand.clip(q[moved] + step_q[moved])
        d[moved] = d[moved] + step_d[moved]
        states.evaluate(q, d, states.around(moved))
        merit = states.frame_merit(moved)
        improved = merit < best[moved] - 1e-6
        better = moved[improved]
        best[better], best_q[better], best_d[better] = merit[improved], q[better], d[better]
    stale = np.flatnonzero(np.any(best_q != q, axis=1) | np.any(best_d != d, axis=1))
    states.evaluate(best_q, best_d, states.around(stale))  # it holds the last pass
    return _consistent(states, best, best_q, best_d, first_q, first_d)


def _consistent(states: "_StateExcess", best: np.ndarray, best_q: np.ndarray,
                best_d: np.ndarray, first_q: np.ndarray, first_d: np.ndarray
                ) -> Tuple[np.ndarray, np.ndarray]:
    """Each frame's best state, unless it spoils a midpoint with a neighbour from another pass.

    ``states`` holds the excesses at the best states. Two neighbouring frames taken from
    different passes were never checked together: where their midpoint is worse than
    either frame's recorded merit, both go back to the state they came in with (checked
    together before the first pass), repeated until no such midpoint is left.
    """
    q, d = best_q.copy(), best_d.copy()
    count = states.count
    original = np.all(q == first_q, axis=1) & np.all(d == first_d, axis=1)
    while count > 1:
        mid = states.kinds[:, count:].clip(0.0).sum(axis=0)
        spoilt = np.flatnonzero((mid > np.maximum(best[:-1], best[1:]) + 1e-6)
                                & ~(original[:-1] & original[1:]))
        if spoilt.size == 0:
            break
        frames = np.unique(np.r_[spoilt, spoilt + 1])
        q[frames], d[frames], original[frames] = first_q[frames], first_d[frames], True
        states.evaluate(q, d, states.around(frames))
    return q, d


def _frame_steps(states: "_StateExcess", q: np.ndarray, d: np.ndarray, hit: np.ndarray
                 ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame joint and offset steps (T, J), (T, 3) out of the ``hit`` states; moved frames.

    A frame gets the mean of its own step and those of its neighbouring midpoints, each
    clipped to the options' per-iteration bounds.
    """
    count, opts = q.shape[0], states.opts
    joint, offset, rot, _, _ = (
        None if x is None else x[hit]
        for x in _with_midpoints(q, d, states.rot_w, states.pos_w, states.feats))
    q_new, d_new = _resolution_step(states.hand, joint, offset, rot, states.excess(hit), opts)
    dq, dd = q_new - joint, d_new - offset
    step_q, step_d, votes = np.zeros_like(q), np.zeros_like(d), np.zeros(count)
    mid = hit >= count
    for shift in (0, 1):  # midpoint k lies between frames k and k + 1
        idx = np.where(mid, hit - count + shift, hit)
        use = mid | (shift == 0)
        np.add.at(step_q, idx[use], dq[use])
        np.add.at(step_d, idx[use], dd[use])
        np.add.at(votes, idx[use], 1.0)
    step_q, step_d = (x / votes.clip(1.0)[:, None] for x in (step_q, step_d))
    return (np.clip(step_q, -opts.max_step, opts.max_step),
            np.clip(step_d, -opts.max_offset_step, opts.max_offset_step),
            np.flatnonzero(votes > 0))


class _StateExcess:
    """Excess depths of the frames and the midpoints between them, updated where changed.

    States ``0 .. T-1`` are the frames, ``T + k`` the midpoint between frames ``k`` and
    ``k + 1``; ``kinds`` (3, 2T - 1) is each state's largest object, table and self excess.
    """

    def __init__(self, hand: RobotHand, rot_w: np.ndarray, pos_w: np.ndarray, obj: Any,
                 feats: Optional[np.ndarray], opts: WorldFitOptions) -> None:
        self.hand, self.rot_w, self.pos_w = hand, rot_w, pos_w
        self.obj, self.feats, self.opts = obj, feats, opts
        self.count = rot_w.shape[0]
        self.size = 2 * self.count - 1
        self.kinds = np.full((3, self.size), -np.inf)  # object, table, self worst per state
        self._excess: Optional[List[np.ndarray]] = None

    def evaluate(self, q: np.ndarray, d: np.ndarray, idx: np.ndarray) -> None:
        """Recompute the excesses of states ``idx`` at joints ``q`` and offsets ``d``."""
        if idx.size == 0:
            return
        joint, offset, rot, pos, feats = (
            None if x is None else x[idx]
            for x in _with_midpoints(q, d, self.rot_w, self.pos_w, self.feats))
        centers, _ = proxy_points(self.hand, joint)
        world = base_to_world(rot, pos, centers + offset[:, None])
        excess = _violations(self.hand, joint, world, rot, self.obj, feats, self.opts)
        if self._excess is None:
            self._excess = [np.zeros((self.size,) + e.shape[1:], dtype=e.dtype)
                            for e in excess]
        for full, part in zip(self._excess, excess):
            full[idx] = part
        self.kinds[:, idx] = [np.max(e, axis=1, initial=-np.inf) for e in excess[:3]]

    @property
    def worst(self) -> np.ndarray:
        """(2T - 1,) each state's largest excess over every check."""
        return self.kinds.max(axis=0)

    def excess(self, idx: np.ndarray) -> Tuple[np.ndarray, ...]:
        """Object, table and self excesses and object normals of states ``idx``."""
        return tuple(e[idx] for e in self._excess)

    def around(self, frames: np.ndarray) -> np.ndarray:
        """States that change when ``frames`` move: the frames and their midpoints."""
        after = self.count + frames[frames < self.count - 1]
        before = self.count + frames[frames > 0] - 1
        return np.unique(np.r_[frames, after, before])

    def frame_merit(self, frames: np.ndarray) -> np.ndarray:
        """Sum (F,) over object, table and self of each frame's worst positive excess.

        A frame's worst is over its own state and its two midpoints. Summed per kind, so a
        frame whose object contact improves is not held back by a table overlap no step
        can clear, and a step that trades one kind for another deeper one is not taken.
        """
        kinds = self.kinds.clip(0.0)
        merit = kinds[:, frames].copy()
        for side, mids in ((frames > 0, frames - 1), (frames < self.count - 1, frames)):
            merit[:, side] = np.maximum(merit[:, side], kinds[:, self.count + mids[side]])
        return merit.sum(axis=0)


def _with_midpoints(q: np.ndarray, d: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                    feats: Optional[np.ndarray]) -> Tuple[Any, ...]:
    """Frames then the T - 1 midpoints between them: q, d, rot_w, pos_w, object features.

    Midpoint rotations are the earlier frame's (the check needs only nearby points) and
    object features are averaged (``rotation_6d_to_matrix`` re-orthonormalises).
    """
    def mid(x: Optional[np.ndarray]) -> Optional[np.ndarray]:
        return None if x is None else np.concatenate([x, 0.5 * (x[:-1] + x[1:])])

    return mid(q), mid(d), np.concatenate([rot_w, rot_w[:-1]]), mid(pos_w), mid(feats)
