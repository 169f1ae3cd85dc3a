"""Verb handlers (one table, verb -> handler) and the choice of the next action."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...core import rotations as rot
from ...core.errors import InvalidInput
from .motion import (FPS, MAX_SECONDS, object_variant, _Hand, _POUR_TYPES, _Plan, _SYMMETRIC,
                     _append, _carry, _find_grasps, _frames, _hold, _min_jerk, _reach, _release,
                     _rz)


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
    _carry(plan, rot.slerp_matrices(r0, r1, s), pos, np.full(n, art))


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


def _open_or_close(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    rng = plan.rng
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


def _approach_or_grasp(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    rng = plan.rng
    if plan.holders():
        raise _Skip("already held")
    _ensure_held(plan, sides)
    _hold(plan, _frames(rng.uniform(0.2, 0.4) if verb == "approach" else
                        rng.uniform(0.4, 0.7)))


def _pass(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    rng = plan.rng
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


def _lift(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    if _lifted(plan):
        raise _Skip("already lifted")
    _lift_phase(plan)


def _hand_over(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    rng = plan.rng
    far = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.5, 0.6), 0.0])
    _move_object(plan, far + [0, 0, rng.uniform(0.12, 0.2)], None,
                 rng.uniform(1.0, 1.5), via_height=0.2)
    _hold(plan, _frames(rng.uniform(0.4, 0.7)))
    _put_down(plan, far, rng.uniform(0.6, 0.9), None)
    _release(plan, sides, rng.uniform(0.7, 1.0))


def _place_or_move(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    rng = plan.rng
    via = rng.uniform(0.08, 0.16) if verb == "place" else rng.uniform(0.02, 0.05)
    _put_down(plan, _table_target(plan), rng.uniform(1.0, 1.6), via)
    _release(plan, sides, rng.uniform(0.7, 1.0))


def _rotate(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    rng = plan.rng
    r0, p0, _ = plan.pose()
    turn = rng.choice([-1.0, 1.0]) * rng.uniform(0.7, 1.5)
    _move_object(plan, p0, _rz(turn) @ r0, rng.uniform(1.0, 1.6))
    if not _lifted(plan):
        _release(plan, sides, rng.uniform(0.7, 1.0))


def _in_the_air(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    if not _lifted(plan):
        raise _Skip("lift first")
    _AIR_MOTIONS[verb](plan, plan.key[0])


@dataclass(frozen=True)
class _VerbHandler:
    """How one verb acts: its frames, and the state it needs first."""

    run: Callable[[_Plan, str, Sequence[str]], None]
    holds_first: bool = True  # the acting hands grasp the object before the action
    with_open_lid: bool = False  # allowed while an articulated object is open


def _act(plan: _Plan, verb: str, sides: Sequence[str]) -> None:
    """Append the frames of one action (raises _Skip when it does not apply)."""
    handler = _VERB_HANDLERS.get(verb)
    if handler is None:
        raise InvalidInput(f"unknown verb {verb!r}", "verb")
    if not handler.with_open_lid and plan.obj.hinge is not None and plan.obj_art[-1] > 0.05:
        raise _Skip("open lid")  # carry articulated objects only when closed
    if handler.holds_first:
        _ensure_held(plan, sides)
    handler.run(plan, verb, sides)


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
        rots = rot.slerp_matrices(ra, r_goal, _min_jerk(n))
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


_AIR_MOTIONS: Dict[str, Callable[[_Plan, str], None]] = {
    "shake": _shake, "pour": _pour, "inspect": _inspect}


_VERB_HANDLERS: Dict[str, _VerbHandler] = {
    "open": _VerbHandler(_open_or_close, holds_first=False, with_open_lid=True),
    "close": _VerbHandler(_open_or_close, holds_first=False, with_open_lid=True),
    "approach": _VerbHandler(_approach_or_grasp, holds_first=False, with_open_lid=True),
    "grasp": _VerbHandler(_approach_or_grasp, holds_first=False, with_open_lid=True),
    "pass": _VerbHandler(_pass, holds_first=False),
    "lift": _VerbHandler(_lift),
    "place": _VerbHandler(_place_or_move),
    "move": _VerbHandler(_place_or_move),
    "hand over": _VerbHandler(_hand_over),
    "rotate": _VerbHandler(_rotate),
    "shake": _VerbHandler(_in_the_air),
    "pour": _VerbHandler(_in_the_air),
    "inspect": _VerbHandler(_in_the_air),
}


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
