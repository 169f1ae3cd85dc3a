"""The plan and the sequence's object track sampled on the simulation step grid."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from ...core import rotations as rot
from ...core.errors import InvalidInput
from ...core.sequence import split_object_feature
from .. import mujoco_scene as ms
from .config import SIDE_INDEX


@dataclass
class HandTrack:
    """One hand's plan on the simulation step grid."""

    side: str
    joint_names: List[str]
    positions: np.ndarray  # (T, J) plan samples
    velocities: np.ndarray  # (T, J)
    plan_time: np.ndarray  # (T,)
    ctrl: np.ndarray  # (N, A) servo targets per step
    joints: np.ndarray  # (N, J) planned joint positions per step
    wrist_pos: np.ndarray  # (N, 3)
    wrist_quat: np.ndarray  # (N, 4) w, x, y, z
    labels: np.ndarray  # (N,) plan contact label per step


@dataclass
class Timeline:
    """Everything the replay needs, per simulation step."""

    timestep: float
    step_time: np.ndarray  # (N,) simulation time at each step
    plan_time: np.ndarray  # (N,) plan clock (held at 0 while settling)
    in_plan: np.ndarray  # (N,) bool
    hands: Dict[str, HandTrack]
    obj_pos: np.ndarray  # (N, 3)
    obj_quat: np.ndarray  # (N, 4) w, x, y, z
    obj_art: np.ndarray  # (N,)
    held: np.ndarray  # (N,) bool: any hand's label says contact
    # (N,) sequence time shown at each step: the plan clock, unless the plan was
    # time-scaled (slowed down for the hand's velocity limits; ``source_time``)
    seq_time: Optional[np.ndarray] = None


def _plan_arrays(side: str, result: Any) -> Tuple[List[str], np.ndarray, np.ndarray,
                                                  np.ndarray, np.ndarray]:
    names = [str(n) for n in getattr(result, "joint_names", [])]
    q = np.asarray(getattr(result, "positions", None), dtype=np.float64)
    t = np.asarray(getattr(result, "time_from_start", None), dtype=np.float64).reshape(-1)
    wrist = np.asarray(getattr(result, "wrist_poses", None), dtype=np.float64)
    where = f"results[{side!r}]"
    if q.ndim != 2 or q.shape[1] != len(names) or q.shape[0] < 1:
        raise InvalidInput(f"positions must be (T, {len(names)}), got {q.shape}",
                           f"{where}.positions")
    if t.shape != (q.shape[0],) or wrist.shape != (q.shape[0], 7):
        raise InvalidInput(f"need time_from_start ({q.shape[0]},) and wrist_poses "
                           f"({q.shape[0]}, 7), got {t.shape} and {wrist.shape}", where)
    for key, arr in (("positions", q), ("time_from_start", t), ("wrist_poses", wrist)):
        if not np.all(np.isfinite(arr)):
            raise InvalidInput("contains NaN or inf", f"{where}.{key}")
    if np.any(np.diff(t) <= 0):
        raise InvalidInput("must increase strictly", f"{where}.time_from_start")
    if np.any(np.linalg.norm(wrist[:, 3:], axis=1) < 1e-9):
        raise InvalidInput("zero quaternion", f"{where}.wrist_poses")
    vel = getattr(result, "velocities", None)
    vel = np.asarray(vel, dtype=np.float64) if vel is not None else None
    if vel is None or vel.shape != q.shape or not np.all(np.isfinite(vel)):
        vel = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    return names, q, vel, t, wrist


def plan_source_time(result: Any) -> np.ndarray:
    """Return the sequence time (T,) of each plan sample.

    That is ``source_time`` for a time-scaled plan, else ``time_from_start`` (a plan on the
    sequence's own clock).
    """
    t = np.asarray(getattr(result, "time_from_start", None), dtype=np.float64).reshape(-1)
    source = getattr(result, "source_time", None)
    if source is None:
        return t
    source = np.asarray(source, dtype=np.float64).reshape(-1)
    if source.shape != t.shape or not np.all(np.isfinite(source)) \
            or np.any(np.diff(source) < -1e-9):
        raise InvalidInput(f"must be finite, non-decreasing and ({len(t)},) like "
                           f"time_from_start, got {source.shape}", "source_time")
    return source


# Two sides of one plan share the object track, so they must show the sequence at the
# same time; one sample's worth of difference absorbs resampling.
SOURCE_TIME_TOLERANCE_S = 0.04


def _sequence_clock(results: Mapping[str, Any], plan_time: np.ndarray,
                    seq: Any) -> np.ndarray:
    """(N,) sequence time at each step, from the sides' ``source_time`` (they must agree).

    A plan that runs past the end of its sequence is on another clock (a time-scaled plan
    that lost its ``source_time``): the object track cannot be replayed against it.
    """
    clocks = {side: np.interp(plan_time, np.asarray(r.time_from_start, dtype=np.float64),
                              plan_source_time(r)) for side, r in results.items()}
    first = next(iter(clocks.values()))
    span = float(_seq_time(seq)[-1])
    for side, clock in clocks.items():
        if np.max(np.abs(clock - first), initial=0.0) > SOURCE_TIME_TOLERANCE_S:
            raise InvalidInput("the sides of a plan show the sequence at different times "
                               "(time-scaled differently)", f"results[{side!r}].source_time")
        if clock[-1] > span + SOURCE_TIME_TOLERANCE_S:
            raise InvalidInput(f"the plan shows {clock[-1]:.2f} s of a {span:.2f} s sequence; "
                               "a time-scaled plan needs its source_time",
                               f"results[{side!r}].time_from_start")
    return first


def interp_columns(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of every column of (T, K) ``values`` at ``t_new`` (held at ends)."""
    values = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    return np.stack([np.interp(t_new, t, values[:, k]) for k in range(values.shape[1])],
                    axis=1)


def slerp_xyzw(t_new: np.ndarray, t: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Spherical interpolation of (T, 4) x,y,z,w quaternions at ``t_new``; returns w,x,y,z."""
    return rot.xyzw_to_wxyz(rot.slerp_quaternions(t_new, t, quat_xyzw))


def _hand_track(side: str, result: Any, hb: ms.HandBinding, plan_time: np.ndarray,
                seq: Any, seq_clock: np.ndarray) -> HandTrack:
    names, q, vel, t, wrist = _plan_arrays(side, result)
    desc = hb.description
    unknown = [n for n in names if n not in desc.joint_names]
    if unknown:
        raise InvalidInput(f"joints {unknown} are not joints of hand {desc.name!r}",
                           f"results[{side!r}].joint_names")
    joints = interp_columns(plan_time, t, q)
    full = np.tile(np.clip(0.0, desc.lower, desc.upper), (len(plan_time), 1))
    full[:, [desc.joint_names.index(n) for n in names]] = joints
    return HandTrack(side=side, joint_names=names, positions=q, velocities=vel, plan_time=t,
                     ctrl=full[:, hb.actuated], joints=full,
                     wrist_pos=interp_columns(plan_time, t, wrist[:, :3]),
                     wrist_quat=slerp_xyzw(plan_time, t, wrist[:, 3:]),
                     labels=_labels(seq, side, seq_clock))


def _seq_time(seq: Any) -> np.ndarray:
    t = np.asarray(seq.time, dtype=np.float64)
    return t - t[0]


def _labels(seq: Any, side: str, plan_time: np.ndarray) -> np.ndarray:
    contact = np.asarray(seq.contact, dtype=bool)
    t = _seq_time(seq)
    idx = np.clip(np.searchsorted(t, plan_time, side="right") - 1, 0, len(t) - 1)
    return contact[idx, SIDE_INDEX[side]]


def _object_track(seq: Any, plan_time: np.ndarray) -> Tuple[np.ndarray, ...]:
    t = _seq_time(seq)
    trans, mats, art = split_object_feature(np.asarray(seq.object, dtype=np.float64))
    quat = slerp_xyzw(plan_time, t, Rotation.from_matrix(mats).as_quat())
    return interp_columns(plan_time, t, trans), quat, np.interp(plan_time, t, art)


def build_timeline(results: Mapping[str, Any], seq: Any, scene: ms.HandScene,
                   settle_time: float) -> Timeline:
    """Sample the plan and the sequence's object track on the simulation step grid."""
    dt = float(scene.model.opt.timestep)
    duration = max(float(np.asarray(r.time_from_start)[-1]) for r in results.values())
    n = int(math.ceil((settle_time + duration) / dt)) + 1
    step_time = np.arange(n) * dt
    plan_time = np.clip(step_time - settle_time, 0.0, duration)
    seq_clock = _sequence_clock(results, plan_time, seq)
    hands = {side: _hand_track(side, results[side], scene.hands[side], plan_time, seq,
                               seq_clock) for side in results}
    pos, quat, art = _object_track(seq, seq_clock)
    held = np.zeros(n, dtype=bool)
    for track in hands.values():
        held |= track.labels
    return Timeline(dt, step_time, plan_time, step_time >= settle_time - 1e-12, hands,
                    pos, quat, art, held, seq_clock)
