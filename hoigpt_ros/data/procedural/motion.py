"""Motion primitives of the procedural corpus: the plan state, reach, hold, carry, release."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...core import objects
from ...core import rotations as rot
from .. import grasping


GENERATOR_NAME = "hoigpt-procedural"


GENERATOR_VERSION = "1.1"  # 1.1: per-frame depth and table limits


FPS = 30.0


VERBS = ("approach", "grasp", "lift", "place", "move", "rotate", "shake", "pour", "open",
         "close", "pass", "hand over", "inspect")


DEFAULT_UNSEEN = ("egg", "spray_bottle", "waffle_iron")


VARIANTS_PER_TYPE = 6


NUM_POINTS = 1024


MIN_SECONDS, MAX_SECONDS = 2.0, 12.0


PENETRATION_LIMIT_M = 0.002


# Single frames may not go deeper than this into the object, nor any hand keypoint this
# far below the table: version 1.0 kept rare one-frame spikes of 12-60 mm (release
# phases), which no robot replay can reproduce and the MuJoCo gate rightly refuses.
MAX_FRAME_PENETRATION_M = 0.008


TABLE_SLACK_M = 0.003


_POUR_TYPES = {"mug", "cup", "bottle", "can", "pan", "spray_bottle"}


_SYMMETRIC = {"box", "can", "bottle", "ball", "cup", "plate", "phone", "egg", "box_lid",
              "laptop"}


_R_REST = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # fingers +y


_REST_XY = {"left": np.array([-0.24, 0.0]), "right": np.array([0.24, 0.0])}


_REST_CURL = np.array([0.2, 0.22, 0.25, 0.24, 0.1])


_OPEN_CURL = np.full(5, 0.05)


# Every hand surface sample lies within this of one of the 21 keypoints (half the
# longest capsule, a palm capsule of ~7 cm, plus the largest radius), with a margin.
_KEYPOINT_SLACK_M = 0.06


# ============================================================ small maths
def _min_jerk(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n + 1)[1:] if n > 0 else np.zeros(0)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _frames(seconds: float) -> int:
    return max(2, int(round(seconds * FPS)))


# ============================================================ objects and grasps
@functools.lru_cache(maxsize=256)
def object_variant(object_type: str, variant: int, seed: int) -> objects.ObjectModel:
    """Instance ``variant`` of ``object_type`` (deterministic for the corpus seed)."""
    key = [seed, variant] + [ord(c) for c in object_type]
    return objects.make_random_object(object_type, np.random.default_rng(key))


@functools.lru_cache(maxsize=256)
def _object_cloud(object_type: str, variant: int, seed: int):
    obj = object_variant(object_type, variant, seed)
    return obj.sample_surface(NUM_POINTS, seed=variant)


@functools.lru_cache(maxsize=256)
def _sdf(object_type: str, variant: int, seed: int) -> grasping.CulledSDF:
    obj = object_variant(object_type, variant, seed)
    lo, hi = obj.articulation_range
    return grasping.CulledSDF(obj, (lo, 0.5 * (lo + hi), hi))


def _extra_candidates(obj: objects.ObjectModel, art: float) -> List[dict]:
    """Top-down grasps on the moving part (flat lids cannot be pinched at the edge)."""
    if obj.hinge is None:
        return []
    out = []
    origin = np.asarray(obj.hinge["origin"], dtype=np.float64)
    h = grasping.hinge_rotation(np.asarray(obj.hinge["axis"], dtype=np.float64), art)
    for c in obj.grasp_candidates(0.0):
        a = np.asarray(c["approach"], dtype=np.float64)
        if c["part"] != "moving" or abs(a[2]) > 0.5:
            continue
        center = np.asarray(c["center"], dtype=np.float64) + 0.03 * a
        out.append(dict(name=c["name"] + "_top", part="moving",
                        center=h @ (center - origin) + origin, approach=h @ [0.0, 0.0, -1.0],
                        closing_axis=h @ a, width=0.02))
    return out


@functools.lru_cache(maxsize=8192)
def _grasp(object_type: str, variant: int, seed: int, art_key: int, cand: int, mirrored: bool,
           side: str, option: int) -> Optional[grasping.Grasp]:
    obj = object_variant(object_type, variant, seed)
    art = art_key / 1000.0
    candidate = _candidates(obj, art)[cand]
    if mirrored:
        candidate = grasping.mirror_candidate(candidate)
    rotation = grasping.orientation_options(np.asarray(candidate["approach"]),
                                            np.asarray(candidate["closing_axis"]))[option]
    return grasping.synthesize_grasp(obj, _sdf(object_type, variant, seed), candidate, side,
                                     rotation, art, table_z=0.0)


# ============================================================ sequence state
@dataclass
class _Hand:
    side: str
    grasp: Optional[grasping.Grasp] = None
    pos: List[np.ndarray] = field(default_factory=list)
    rot: List[np.ndarray] = field(default_factory=list)
    curl: List[np.ndarray] = field(default_factory=list)


@dataclass
class _Plan:
    """Everything a sequence generator needs; frames are appended op by op."""

    obj: objects.ObjectModel
    key: Tuple[str, int, int]
    rng: np.random.Generator
    hands: Dict[str, _Hand]
    obj_pos: List[np.ndarray] = field(default_factory=list)
    obj_rot: List[np.ndarray] = field(default_factory=list)
    obj_art: List[float] = field(default_factory=list)
    drift_phase: np.ndarray = field(default_factory=lambda: np.zeros(4))
    segments: List[Dict[str, Any]] = field(default_factory=list)

    @property
    def t(self) -> int:
        return len(self.obj_pos)

    def pose(self) -> Tuple[np.ndarray, np.ndarray, float]:
        return self.obj_rot[-1], self.obj_pos[-1], self.obj_art[-1]

    def holders(self) -> List[str]:
        return [s for s, h in self.hands.items() if h.grasp is not None]


def _rest_pose(plan: _Plan, side: str, t: int) -> Tuple[np.ndarray, np.ndarray]:
    """Resting hand pose at frame ``t``: palm down beside the body, with idle drift."""
    k = 0 if side == "left" else 2
    phase = plan.drift_phase[k:k + 2]
    drift = 0.004 * np.array([math.sin(0.9 * t / FPS + phase[0]),
                              math.sin(0.6 * t / FPS + phase[1])])
    xy = _REST_XY[side] + drift
    return _R_REST, np.array([xy[0], xy[1], _rest_height()])


@functools.lru_cache(maxsize=1)
def _rest_height() -> float:
    pts = grasping.hand_frame_points("right", _REST_CURL)[0] @ _R_REST.T
    return float(-pts[:, 2].min() + 0.002)


def _world_grasp(plan: _Plan, g: grasping.Grasp, r_o: np.ndarray, p_o: np.ndarray,
                 art: float) -> Tuple[np.ndarray, np.ndarray]:
    r_l, p_l = grasping.grasp_pose(g, plan.obj, art)
    return r_o @ r_l, r_o @ p_l + p_o


def _append(plan: _Plan, r_o: np.ndarray, p_o: np.ndarray, art: float,
            free: Dict[str, Tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
    """Append one frame: object pose, attached hands follow it, ``free`` hands as given."""
    t = plan.t
    plan.obj_rot.append(r_o)
    plan.obj_pos.append(p_o)
    plan.obj_art.append(float(art))
    for side, h in plan.hands.items():
        if side in free:
            r, p, c = free[side]
        elif h.grasp is not None:
            r, p = _world_grasp(plan, h.grasp, r_o, p_o, art)
            c = h.grasp.curl
        else:
            r, p = _rest_pose(plan, side, t)
            c = _REST_CURL
        h.rot.append(r)
        h.pos.append(p)
        h.curl.append(c)


def _hold(plan: _Plan, n: int) -> None:
    r_o, p_o, art = plan.pose()
    for _ in range(n):
        _append(plan, r_o, p_o, art, {})


def _carry(plan: _Plan, rots: np.ndarray, poss: np.ndarray, arts: np.ndarray) -> None:
    if not plan.holders():
        raise RuntimeError("carry without a holding hand")  # a generator bug, never input
    for r, p, a in zip(rots, poss, arts):
        _append(plan, r, p, a, {})


def _pregrasp(r_g: np.ndarray, p_g: np.ndarray, approach_w: np.ndarray) -> np.ndarray:
    return p_g - 0.08 * approach_w + np.array([0.0, 0.0, 0.04])


def _reach(plan: _Plan, sides: Sequence[str], grasps: Dict[str, grasping.Grasp],
           seconds: float) -> None:
    """Free hands travel to their grasps: rest -> pre-grasp (open) -> grasp (closing)."""
    n = _frames(seconds)
    n1 = int(0.6 * n)
    r_o, p_o, art = plan.pose()
    paths = {}
    for side in sides:
        h = plan.hands[side]
        r0, p0, c0 = h.rot[-1], h.pos[-1], h.curl[-1]
        r_g, p_g = _world_grasp(plan, grasps[side], r_o, p_o, art)
        g_rot, _ = grasping.grasp_pose(grasps[side], plan.obj, art)
        approach_w = r_o @ (g_rot @ np.array([0.0, 0.0, -1.0]))
        p_pre = _pregrasp(r_g, p_g, approach_w)
        s1, s2 = _min_jerk(n1), _min_jerk(n - n1)
        rots = np.concatenate([rot.slerp_matrices(r0, r_g, s1), np.repeat(r_g[None], n - n1, 0)])
        poss = np.concatenate([p0 + s1[:, None] * (p_pre - p0),
                               p_pre + s2[:, None] * (p_g - p_pre)])
        curls = np.concatenate([c0 + s1[:, None] * (_OPEN_CURL - c0),
                                _OPEN_CURL + s2[:, None] * (grasps[side].curl - _OPEN_CURL)])
        paths[side] = (rots, poss, curls)
    for i in range(n):
        _append(plan, r_o, p_o, art, {s: (paths[s][0][i], paths[s][1][i], paths[s][2][i])
                                      for s in sides})
    for side in sides:
        plan.hands[side].grasp = grasps[side]


def _release(plan: _Plan, sides: Sequence[str], seconds: float) -> None:
    """Open the holding hands, back off along the approach and return to rest."""
    n = _frames(seconds)
    n1 = int(0.4 * n)
    r_o, p_o, art = plan.pose()
    paths = {}
    for side in sides:
        h = plan.hands[side]
        g = h.grasp
        r_g, p_g = _world_grasp(plan, g, r_o, p_o, art)
        g_rot, _ = grasping.grasp_pose(g, plan.obj, art)
        approach_w = r_o @ (g_rot @ np.array([0.0, 0.0, -1.0]))
        p_pre = _pregrasp(r_g, p_g, approach_w)
        r_end, p_end = _rest_pose(plan, side, plan.t + n - 1)
        s1, s2 = _min_jerk(n1), _min_jerk(n - n1)
        rots = np.concatenate([np.repeat(r_g[None], n1, 0), rot.slerp_matrices(r_g, r_end, s2)])
        poss = np.concatenate([p_g + s1[:, None] * (p_pre - p_g),
                               p_pre + s2[:, None] * (p_end - p_pre)])
        curls = np.concatenate([g.curl + s1[:, None] * (_OPEN_CURL - g.curl),
                                _OPEN_CURL + s2[:, None] * (_REST_CURL - _OPEN_CURL)])
        paths[side] = (rots, poss, curls)
        h.grasp = None
    for i in range(n):
        _append(plan, r_o, p_o, art, {s: (paths[s][0][i], paths[s][1][i], paths[s][2][i])
                                      for s in sides})


# ============================================================ choosing grasps
def _orientation_score(plan: _Plan, r_local: np.ndarray, side: str) -> float:
    """How natural a wrist orientation (object frame) is at the current object pose."""
    r_w = plan.pose()[0] @ r_local
    fingers, thumb = r_w[:, 0], r_w[:, 1] * (1.0 if side == "right" else -1.0)
    approach = -r_w[:, 2]
    outward = 1.0 if side == "right" else -1.0
    score = 1.0 * fingers[1] + 0.5 * thumb[2] - 0.8 * max(0.0, -approach[1])
    score += 0.6 * max(0.0, -outward * approach[0])  # come from the hand's own side
    return score - 2.0 * max(0.0, -fingers[1] - 0.3)


def _candidates(obj: objects.ObjectModel, art: float) -> List[dict]:
    return obj.grasp_candidates(art) + _extra_candidates(obj, art)


def _find_grasps(plan: _Plan, sides: Sequence[str], part: Optional[str] = None,
                 exclude: Optional[grasping.Grasp] = None) -> Optional[Dict[str, grasping.Grasp]]:
    """Grasps for ``sides`` at the current pose (two hands: a candidate and its mirror).

    Orientations are ranked by naturalness (plus a little noise) before any closing
    search runs, so only the few best are synthesised.
    """
    otype, variant, seed = plan.key
    # Grasps are made on the closed object: a moving-part grasp follows the hinge, and
    # one that collides at the current angle fails the sequence's penetration check.
    art, art_key = 0.0, 0
    ranked = []
    for cand, c in enumerate(_candidates(plan.obj, art)):
        if part is not None and c["part"] != part:
            continue
        if exclude is not None and c["name"] == exclude.name:
            continue
        rotations = grasping.orientation_options(np.asarray(c["approach"]),
                                                 np.asarray(c["closing_axis"]))
        for option, r in enumerate(rotations):
            score = _orientation_score(plan, r, sides[0]) + 0.4 * plan.rng.random()
            ranked.append((score, cand, option))
    ranked.sort(key=lambda x: -x[0])
    for _, cand, option in ranked[:6]:
        got = {}
        for i, side in enumerate(sides):
            g = _grasp(otype, variant, seed, art_key, cand, i == 1, side, option)
            if g is None:
                break
            got[side] = g
        if len(got) == len(sides):
            return got
    return None
