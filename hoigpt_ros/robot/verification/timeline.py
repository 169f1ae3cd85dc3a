"""The plan and the sequence's object track sampled on the simulation step grid."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Tuple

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


def interp_columns(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of every column of (T, K) ``values`` at ``t_new`` (held at ends)."""
    values = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    return np.stack([np.interp(t_new, t, values[:, k]) for k in range(values.shape[1])],
                    axis=1)


def slerp_xyzw(t_new: np.ndarray, t: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Spherical interpolation of (T, 4) x,y,z,w quaternions at ``t_new``; returns w,x,y,z."""
    return rot.xyzw_to_wxyz(rot.slerp_quaternions(t_new, t, quat_xyzw))


def _hand_track(side: str, result: Any, hb: ms.HandBinding, plan_time: np.ndarray,
                seq: Any) -> HandTrack:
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
                     labels=_labels(seq, side, plan_time))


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
    hands = {side: _hand_track(side, results[side], scene.hands[side], plan_time, seq)
             for side in results}
    pos, quat, art = _object_track(seq, plan_time)
    held = np.zeros(n, dtype=bool)
    for track in hands.values():
        held |= track.labels
    return Timeline(dt, step_time, plan_time, step_time >= settle_time - 1e-12, hands,
                    pos, quat, art, held)
