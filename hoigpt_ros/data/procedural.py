"""The procedural HOI corpus: physically consistent two-hand manipulation sequences.

World: z up, table plane z = 0, the person on the -y side. Each sequence has one object
(a random instance of a :mod:`hoigpt_ros.core.objects` type) and 1-4 actions. Rules:

* the object moves (pose or articulation) only while a hand holds it; otherwise it rests
  upright on the table (base at z = 0) and does not move;
* a held object moves rigidly with the holding hand(s): each hand keeps a grasp fixed
  in the frame of the part it holds (:mod:`.grasping`: fingertips closed onto the SDF);
* free hands rest on the table beside the body with a small idle drift, or reach /
  retreat along min-jerk paths through a pre-grasp pose;
* contact labels come from :func:`hoigpt_ros.core.geometry.contact_labels`, and caption
  hand wording (left / right / both) from those labels per action segment.

Sequences are deterministic for ``(seed, index)``; a sequence that breaks a rule (object
moving without contact, penetration > 2 mm on more than 2% of its frames) is redrawn.
"""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import time
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from ..core import geometry, hand, objects
from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import HOISequence, hand_feature, object_feature
from . import grasping
from .corpus_io import write_corpus
from .captions import HELDOUT_TEMPLATES, TRAIN_TEMPLATES, describe, hands_from_contact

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


def _slerp(r0: np.ndarray, r1: np.ndarray, s: np.ndarray) -> np.ndarray:
    delta = rot.matrix_to_axis_angle(r0.T @ r1)
    return r0[None] @ rot.axis_angle_to_matrix(s[:, None] * delta[None])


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
        rots = np.concatenate([_slerp(r0, r_g, s1), np.repeat(r_g[None], n - n1, 0)])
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
        rots = np.concatenate([np.repeat(r_g[None], n1, 0), _slerp(r_g, r_end, s2)])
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


# ============================================================ actions
class _Skip(Exception):
    """The action cannot be done from the current state (the planner picks another)."""


def _ensure_held(plan: _Plan, sides: Sequence[str], part: Optional[str] = None) -> None:
    missing = [s for s in sides if plan.hands[s].grasp is None]
    extra = [s for s in plan.holders() if s not in sides]
    if extra:
        _release(plan, extra, plan.rng.uniform(0.7, 1.0))
    if missing:
        grasps = _find_grasps(plan, missing if len(missing) == len(sides) else missing, part)
        if grasps is None:
            raise _Skip("no grasp")
        _reach(plan, missing, grasps, plan.rng.uniform(0.8, 1.3))


def _lifted(plan: _Plan) -> bool:
    return plan.obj_pos[-1][2] > 0.02


def _table_target(plan: _Plan, min_move: float = 0.08) -> np.ndarray:
    p = plan.obj_pos[-1]
    for _ in range(20):
        xy = np.array([plan.rng.uniform(-0.12, 0.12), plan.rng.uniform(0.26, 0.42)])
        if np.linalg.norm(xy - p[:2]) >= min_move:
            return np.array([xy[0], xy[1], 0.0])
    return np.array([xy[0], xy[1], 0.0])


def _move_object(plan: _Plan, p1: np.ndarray, r1: Optional[np.ndarray], seconds: float,
                 via_height: Optional[float] = None) -> None:
    """Carry the object to ``p1`` (and ``r1``); optionally over a via height."""
    r0, p0, art = plan.pose()
    r1 = r0 if r1 is None else r1
    n = _frames(seconds)
    s = _min_jerk(n)
    pos = p0[None] + s[:, None] * (p1 - p0)[None]
    if via_height is not None:
        bump = np.sin(np.pi * s) * max(0.0, via_height - max(p0[2], p1[2]))
        pos[:, 2] += bump
    _carry(plan, _slerp(r0, r1, s), pos, np.full(n, art))


def _lift_phase(plan: _Plan) -> None:
    r0, p0, _ = plan.pose()
    height = plan.rng.uniform(0.12, 0.22)
    target = np.array([0.7 * p0[0], min(p0[1], 0.32), height])
    _move_object(plan, target, None, plan.rng.uniform(0.8, 1.3))
    _hold(plan, _frames(plan.rng.uniform(0.2, 0.5)))


def _put_down(plan: _Plan, target: np.ndarray, seconds: float, via: float) -> None:
    r0 = plan.pose()[0]
    yaw = math.atan2(r0[1, 0], r0[0, 0]) + plan.rng.uniform(-0.4, 0.4)
    _move_object(plan, target, _rz(yaw), seconds, via)
    _hold(plan, _frames(0.2))


def _act(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    """Append the frames of one action (raises _Skip when it does not apply)."""
    rng = plan.rng
    otype = plan.key[0]
    if verb in ("open", "close"):
        if plan.obj.hinge is None or _lifted(plan):
            raise _Skip("not articulated")
        lo, hi = plan.obj.articulation_range
        art = plan.obj_art[-1]
        goal = rng.uniform(0.6, 0.95) * hi if verb == "open" else lo
        if (verb == "open") == (art > 0.3 * hi):
            raise _Skip("already in that state")
        sides = sides[:1]
        _ensure_held(plan, sides, part="moving")
        n = _frames(rng.uniform(1.0, 1.8))
        r_o, p_o, _ = plan.pose()
        arts = art + _min_jerk(n) * (goal - art)
        _carry(plan, np.repeat(r_o[None], n, 0), np.repeat(p_o[None], n, 0), arts)
        _release(plan, sides, rng.uniform(0.7, 1.0))
        return
    if plan.obj.hinge is not None and plan.obj_art[-1] > 0.05 and verb not in (
            "approach", "grasp"):
        raise _Skip("open lid")  # carry articulated objects only when closed
    if verb in ("approach", "grasp"):
        if plan.holders():
            raise _Skip("already held")
        _ensure_held(plan, sides)
        _hold(plan, _frames(rng.uniform(0.2, 0.4) if verb == "approach" else
                            rng.uniform(0.4, 0.7)))
        return
    if verb == "pass":
        holders = plan.holders()
        if len(holders) != 1 or not _lifted(plan):
            raise _Skip("pass needs one holding hand in the air")
        giver = holders[0]
        taker = "left" if giver == "right" else "right"
        grasps = _find_grasps(plan, [taker], exclude=plan.hands[giver].grasp)
        if grasps is None:
            raise _Skip("no grasp for the other hand")
        _reach(plan, [taker], grasps, rng.uniform(0.8, 1.2))
        _hold(plan, _frames(0.3))
        _release(plan, [giver], rng.uniform(0.7, 1.0))
        return
    _ensure_held(plan, sides)
    if verb == "lift":
        if _lifted(plan):
            raise _Skip("already lifted")
        _lift_phase(plan)
    elif verb in ("place", "move", "hand over"):
        if verb == "hand over":
            far = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.5, 0.6), 0.0])
            _move_object(plan, far + [0, 0, rng.uniform(0.12, 0.2)], None,
                         rng.uniform(1.0, 1.5), via_height=0.2)
            _hold(plan, _frames(rng.uniform(0.4, 0.7)))
            _put_down(plan, far, rng.uniform(0.6, 0.9), None)
        else:
            via = rng.uniform(0.08, 0.16) if verb == "place" else rng.uniform(0.02, 0.05)
            _put_down(plan, _table_target(plan), rng.uniform(1.0, 1.6), via)
        _release(plan, sides, rng.uniform(0.7, 1.0))
    elif verb == "rotate":
        r0, p0, _ = plan.pose()
        turn = rng.choice([-1.0, 1.0]) * rng.uniform(0.7, 1.5)
        _move_object(plan, p0, _rz(turn) @ r0, rng.uniform(1.0, 1.6))
        if not _lifted(plan):
            _release(plan, sides, rng.uniform(0.7, 1.0))
    elif verb in ("shake", "pour", "inspect"):
        if not _lifted(plan):
            raise _Skip("lift first")
        {"shake": _shake, "pour": _pour, "inspect": _inspect}[verb](plan, otype)
    else:
        raise InvalidInput(f"unknown verb {verb!r}", "verb")


def _shake(plan: _Plan, otype: str) -> None:
    r0, p0, art = plan.pose()
    n = _frames(plan.rng.uniform(1.0, 1.6))
    axis = _rz(plan.rng.uniform(0, np.pi)) @ np.array([1.0, 0.0, 0.3])
    t = np.arange(1, n + 1) / FPS
    envelope = np.sin(np.pi * np.arange(1, n + 1) / n)
    offset = 0.03 * np.sin(2 * np.pi * 3.5 * t) * envelope
    _carry(plan, np.repeat(r0[None], n, 0), p0[None] + offset[:, None] * axis[None],
           np.full(n, art))


def _pour(plan: _Plan, otype: str) -> None:
    if otype not in _POUR_TYPES:
        raise _Skip("not a container")
    r0, p0, _ = plan.pose()
    lo, hi = plan.obj.bounding_box(0.0)
    pivot = p0 + r0 @ np.array([0.0, 0.0, hi[2]])
    sign = 1.0 if plan.rng.random() < 0.5 else -1.0
    tilt = rot.axis_angle_to_matrix(np.array([0.0, sign * plan.rng.uniform(1.4, 1.9), 0.0]))
    for r_goal, seconds in ((tilt @ r0, plan.rng.uniform(0.8, 1.2)), (None, 0.6),
                            (r0, plan.rng.uniform(0.8, 1.2))):
        if r_goal is None:
            _hold(plan, _frames(seconds))
            continue
        ra, pa, art = plan.pose()
        n = _frames(seconds)
        rots = _slerp(ra, r_goal, _min_jerk(n))
        poss = pivot[None] + np.einsum("nij,j->ni", rots @ ra.T, pa - pivot)
        _carry(plan, rots, poss, np.full(n, art))


def _inspect(plan: _Plan, otype: str) -> None:
    r0, p0, _ = plan.pose()
    near = np.array([0.0, 0.18, plan.rng.uniform(0.25, 0.32)])
    _move_object(plan, near, None, plan.rng.uniform(0.8, 1.1))
    look = _rz(plan.rng.uniform(-0.9, 0.9)) @ rot.axis_angle_to_matrix(
        np.array([plan.rng.uniform(-0.4, 0.4), 0.0, 0.0])) @ r0
    _move_object(plan, near, look, plan.rng.uniform(0.8, 1.2))
    _move_object(plan, near, r0, plan.rng.uniform(0.6, 0.9))


# ============================================================ planning
_ON_TABLE_VERBS = ("approach", "grasp", "lift", "place", "move", "rotate", "open", "close",
                   "hand over")
_HELD_TABLE_VERBS = ("lift", "place", "move", "rotate", "hand over")
_IN_AIR_VERBS = ("place", "rotate", "shake", "pour", "inspect", "pass", "hand over")
_TWO_HAND_VERBS = {"approach", "grasp", "lift", "place", "move", "hand over", "inspect",
                   "shake"}


def _snapshot(plan: _Plan):
    return plan.t, {s: h.grasp for s, h in plan.hands.items()}, len(plan.segments)


def _restore(plan: _Plan, snap) -> None:
    t, grasps, nseg = snap
    for lst in (plan.obj_pos, plan.obj_rot, plan.obj_art):
        del lst[t:]
    for side, h in plan.hands.items():
        for lst in (h.pos, h.rot, h.curl):
            del lst[t:]
        h.grasp = grasps[side]
    del plan.segments[nseg:]


def _candidate_verbs(plan: _Plan) -> Tuple[str, ...]:
    if not plan.holders():
        return _ON_TABLE_VERBS
    return _IN_AIR_VERBS if _lifted(plan) else _HELD_TABLE_VERBS


def _choose_sides(plan: _Plan, verb: str) -> List[str]:
    holders = plan.holders()
    if holders:
        return holders
    u = plan.rng.random()
    if (u < 0.18 and verb in _TWO_HAND_VERBS and plan.key[0] in _SYMMETRIC):
        return ["left", "right"]
    return ["left"] if u < 0.45 else ["right"]


def _verb_weight(plan: _Plan, verb: str) -> float:
    """Favour the verbs that few states allow, so that every verb is well represented."""
    if verb in ("open", "close"):
        return 4.0 if plan.obj.hinge is not None else 0.0
    if verb == "pour":
        return 2.5 if plan.key[0] in _POUR_TYPES else 0.0
    if verb == "pass":
        return 2.5 if len(plan.holders()) == 1 else 0.0
    if verb in ("shake", "inspect"):
        return 1.5
    return 1.0


def _try_action(plan: _Plan) -> bool:
    verbs = [v for v in _candidate_verbs(plan) if _verb_weight(plan, v) > 0]
    weights = np.array([_verb_weight(plan, v) for v in verbs])
    order = plan.rng.choice(len(verbs), size=min(6, len(verbs)), replace=False,
                            p=weights / weights.sum())
    for verb in (verbs[i] for i in order):
        verb = str(verb)
        snap = _snapshot(plan)
        start = plan.t
        try:
            _act(plan, verb, _choose_sides(plan, verb))
        except _Skip:
            _restore(plan, snap)
            continue
        if plan.t / FPS > MAX_SECONDS:
            _restore(plan, snap)
            return False
        plan.segments.append(dict(verb=verb, start=start, end=plan.t))
        return True
    return False


def _new_plan(rng: np.random.Generator, object_type: str, variant: int, seed: int) -> _Plan:
    obj = object_variant(object_type, variant, seed)
    hands = {s: _Hand(s) for s in ("left", "right")}
    plan = _Plan(obj, (object_type, variant, seed), rng, hands,
                 drift_phase=rng.uniform(0, 2 * np.pi, 4))
    xy = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.28, 0.38)])
    _append(plan, _rz(rng.uniform(-np.pi, np.pi)), np.array([xy[0], xy[1], 0.0]), 0.0, {})
    _hold(plan, _frames(rng.uniform(0.2, 0.5)) - 1)
    return plan


# ============================================================ contact and penetration
def _relative_frames(plan: _Plan, side: str) -> Tuple[np.ndarray, np.ndarray]:
    """Hand pose in the object frame, per frame: rotation (T, 3, 3) and position (T, 3)."""
    r_o, p_o = np.stack(plan.obj_rot), np.stack(plan.obj_pos)
    h = plan.hands[side]
    r_h, p_h = np.stack(h.rot), np.stack(h.pos)
    r_rel = np.swapaxes(r_o, 1, 2) @ r_h
    p_rel = np.einsum("tji,tj->ti", r_o, p_h - p_o)
    return r_rel, p_rel


def hand_object_queries(plan: _Plan) -> Tuple[np.ndarray, np.ndarray]:
    """Contact labels (T, 2) and per-frame max penetration (T,) via core.geometry.

    Frames whose hand-object relative pose repeats (a steady grasp) are evaluated once,
    and hand points outside the object's bounding box (+ margin) are left out: neither
    changes the result, since such points can neither touch nor penetrate.
    """
    n = plan.t
    contact = np.zeros((n, 2), dtype=bool)
    penetration = np.zeros(n)
    sdf = _sdf(*plan.key)
    art = np.asarray(plan.obj_art)
    for col, side in enumerate(("left", "right")):
        r_rel, p_rel = _relative_frames(plan, side)
        curl = np.stack(plan.hands[side].curl)
        near = _frames_near_box(side, r_rel, p_rel, curl, sdf)
        if near.size == 0:
            continue
        keys = np.round(np.concatenate([r_rel[near].reshape(-1, 9), p_rel[near], curl[near],
                                        art[near, None]], axis=1), 6)
        uniq, first, inverse = np.unique(keys, axis=0, return_index=True,
                                         return_inverse=True)
        frames = near[first]
        local = (grasping.hand_frame_points(side, curl[frames])
                 @ np.swapaxes(r_rel[frames], 1, 2) + p_rel[frames][:, None, :])
        labels, pen = _query_frames(plan.obj, sdf, local, art[frames])
        inverse = np.asarray(inverse).reshape(-1)
        contact[near, col] = labels[inverse]
        penetration[near] = np.maximum(penetration[near], pen[inverse])
    return contact, penetration


def _frames_near_box(side: str, r_rel: np.ndarray, p_rel: np.ndarray, curl: np.ndarray,
                     sdf: grasping.CulledSDF) -> np.ndarray:
    """Frames where some hand surface sample may lie inside the object's culling box."""
    rotmats = hand.full_pose(r_rel, hand.grasp_rotmats(curl, side=side))
    kp = np.asarray(hand.hand_fk(p_rel, rotmats, side).keypoints)  # (T, 21, 3)
    gap = np.linalg.norm(np.maximum(0.0, np.maximum(sdf.lo - kp, kp - sdf.hi)), axis=2)
    return np.flatnonzero(gap.min(axis=1) < _KEYPOINT_SLACK_M)


def _query_frames(obj: objects.ObjectModel, sdf: grasping.CulledSDF, local: np.ndarray,
                  art: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Contact labels and max penetration of (F, P, 3) object-frame hand points.

    Only points inside the object's box (+ margin) can touch; frames are grouped by how
    many such points they have, so padding stays small.
    """
    inside = np.all((local >= sdf.lo) & (local <= sdf.hi), axis=2)
    counts = inside.sum(axis=1)
    labels = np.zeros(len(local), dtype=bool)
    pen = np.zeros(len(local))
    order = [i for i in np.argsort(counts) if counts[i] > 0]
    far = sdf.hi + 1.0
    for chunk in range(0, len(order), 12):
        idx = np.asarray(order[chunk:chunk + 12])
        width = int(counts[idx].max())
        packed = np.tile(far, (len(idx), width, 1))
        for row, i in enumerate(idx):
            packed[row, :counts[i]] = local[i][inside[i]]
        feats = object_feature(np.zeros((len(idx), 3)), np.tile(np.eye(3), (len(idx), 1, 1)),
                               art[idx])
        got = geometry.contact_labels(obj, packed, feats)
        labels[idx] = got
        if got.any():  # penetration implies contact
            pen[idx[got]] = geometry.penetration_stats(
                obj, packed[got], feats[got])["per_frame_max"]
    return labels, pen


def _moving_frames(plan: _Plan) -> np.ndarray:
    """(T,) bool: the object pose or articulation changed from the previous frame."""
    pos, rots, art = np.stack(plan.obj_pos), np.stack(plan.obj_rot), np.asarray(plan.obj_art)
    moved = np.zeros(plan.t, dtype=bool)
    moved[1:] = ((np.abs(np.diff(pos, axis=0)).max(axis=1) > 1e-9)
                 | (np.abs(np.diff(rots, axis=0)).reshape(-1, 9).max(axis=1) > 1e-9)
                 | (np.abs(np.diff(art)) > 1e-9))
    return moved


# ============================================================ public API
@dataclass(frozen=True)
class CorpusConfig:
    """What the generator draws from: object types per split, split fractions."""

    seed: int = 0
    unseen_objects: Tuple[str, ...] = DEFAULT_UNSEEN
    unseen_fraction: float = 0.05
    val_fraction: float = 0.05
    test_fraction: float = 0.05
    max_attempts: int = 8

    def seen_objects(self) -> List[str]:
        """Object types that may appear in train/val/test."""
        return [o for o in objects.list_objects() if o not in self.unseen_objects]


def _draw_setting(rng: np.random.Generator, config: CorpusConfig) -> Tuple[str, str, int]:
    u = rng.random()
    if u < config.unseen_fraction and config.unseen_objects:
        split, pool = "unseen_object", list(config.unseen_objects)
    else:
        v = rng.random()
        split = ("val" if v < config.val_fraction else "test"
                 if v < config.val_fraction + config.test_fraction else "train")
        pool = config.seen_objects()
    return split, str(pool[rng.integers(len(pool))]), int(rng.integers(VARIANTS_PER_TYPE))


def _build(plan: _Plan, n_actions: int) -> None:
    for _ in range(n_actions):
        if not _try_action(plan):
            break
    if plan.t < _frames(MIN_SECONDS):
        _hold(plan, _frames(MIN_SECONDS) - plan.t)


def _features(plan: _Plan) -> Dict[str, np.ndarray]:
    out = {}
    for side, h in plan.hands.items():
        fingers = hand.grasp_rotmats(np.stack(h.curl), side=side)
        rotmats = hand.full_pose(np.stack(h.rot), fingers)
        out[side] = hand_feature(np.stack(h.pos), np.asarray(rotmats))
    out["object"] = object_feature(np.stack(plan.obj_pos), np.stack(plan.obj_rot),
                                   np.asarray(plan.obj_art))
    return out


def _lowest_keypoint(feats: Dict[str, np.ndarray]) -> float:
    """Lowest z (m) of any hand keypoint in :func:`_features` output (table at z = 0)."""
    return min(float(np.asarray(hand.hand_fk_from_feature(feats[side], side).keypoints)
                     [..., 2].min()) for side in ("left", "right"))


def _segments_with_hands(plan: _Plan, contact: np.ndarray) -> Optional[List[Dict[str, Any]]]:
    segments = []
    for seg in plan.segments:
        hands = hands_from_contact(contact[seg["start"]:seg["end"]])
        if hands is None:
            return None
        segments.append(dict(seg, hands=hands))
    return segments


def _attempt(index: int, attempt: int, config: CorpusConfig) -> Optional[HOISequence]:
    rng = np.random.default_rng([config.seed, index, attempt])
    split, otype, variant = _draw_setting(rng, config)
    plan = _new_plan(rng, otype, variant, config.seed)
    _build(plan, int(rng.choice([1, 2, 3, 4], p=[0.25, 0.35, 0.25, 0.15])))
    if not plan.segments or plan.t / FPS > MAX_SECONDS:
        return None
    contact, penetration = hand_object_queries(plan)
    moving = _moving_frames(plan)
    if np.any(moving & ~contact.any(axis=1)):
        return None
    over = float(np.mean(penetration > PENETRATION_LIMIT_M))
    if over > 0.02 or penetration.max() > MAX_FRAME_PENETRATION_M:
        return None
    feats = _features(plan)
    if _lowest_keypoint(feats) < -TABLE_SLACK_M:
        return None
    segments = _segments_with_hands(plan, contact)
    if segments is None:
        return None
    clauses = [(s["verb"], s["hands"]) for s in segments]
    points, normals = _object_cloud(otype, variant, config.seed)
    meta = dict(id=f"proc-{config.seed}-{index:06d}", split=split,
                object_spec=plan.obj.spec(), object_type=otype, variant=variant,
                segments=segments, heldout_captions=describe(clauses, plan.obj.name,
                                                             HELDOUT_TEMPLATES),
                max_penetration_m=float(penetration.max()), frac_frames_over_2mm=over,
                generator=dict(name=GENERATOR_NAME, version=GENERATOR_VERSION),
                attempt=attempt)
    captions = describe(clauses, plan.obj.name, TRAIN_TEMPLATES)
    return HOISequence(left=feats["left"], right=feats["right"], object=feats["object"],
                       fps=FPS, object_id=otype, captions=captions, contact=contact,
                       object_points=points, object_normals=normals, meta=meta)


def generate_sequence(index: int, config: Optional[CorpusConfig] = None) -> HOISequence:
    """Sequence ``index`` of the corpus for ``config.seed`` (deterministic)."""
    config = config or CorpusConfig()
    if int(index) < 0:
        raise InvalidInput(f"must be >= 0, got {index}", "index")
    for attempt in range(config.max_attempts):
        seq = _attempt(int(index), attempt, config)
        if seq is not None:
            return seq
    raise RuntimeError(f"sequence {index}: no valid draw in {config.max_attempts} attempts")


def _generate_one(args: Tuple[int, CorpusConfig]) -> HOISequence:
    return generate_sequence(*args)


def iter_sequences(num: int, config: CorpusConfig, workers: int = 1,
                   progress: bool = False) -> Iterator[HOISequence]:
    """Sequences ``0..num-1`` in order, from ``workers`` processes (same output for any)."""
    if int(num) < 1:
        raise InvalidInput(f"must be >= 1, got {num}", "num")
    if int(workers) < 1:
        raise InvalidInput(f"must be >= 1, got {workers}", "workers")
    jobs = ((i, config) for i in range(int(num)))
    bar = tqdm(total=int(num), unit="seq", disable=not progress, desc="synth")
    try:
        if int(workers) == 1:
            for job in jobs:
                yield _generate_one(job)
                bar.update()
        else:
            ctx = multiprocessing.get_context("fork" if hasattr(os, "fork") else "spawn")
            with ctx.Pool(int(workers)) as pool:
                for seq in pool.imap(_generate_one, jobs, chunksize=4):
                    yield seq
                    bar.update()
    finally:
        bar.close()


def synthesize_corpus(out_dir: str, num: int, seed: int = 0, workers: int = 2,
                      shard_size: int = 500, progress: bool = True,
                      config: Optional[CorpusConfig] = None) -> Dict[str, Any]:
    """Generate ``num`` sequences into a corpus directory; returns the manifest."""
    config = config or CorpusConfig(seed=int(seed))
    extra: Dict[str, Any] = dict(
        generator=dict(name=GENERATOR_NAME, version=GENERATOR_VERSION), seed=config.seed,
        workers=int(workers), unseen_objects=list(config.unseen_objects), verbs=list(VERBS))
    started = time.perf_counter()

    def timed() -> Iterator[HOISequence]:
        yield from iter_sequences(num, config, workers, progress)
        extra["generation_seconds"] = round(time.perf_counter() - started, 3)

    return write_corpus(timed(), out_dir, shard_size=shard_size, manifest_extra=extra)
