"""The one trajectory file (TRAJ.npz) that ``retarget`` writes and ``verify``/``demo`` read.

A TRAJ.npz holds the sequence's own arrays, so ``HOISequence.load`` reads it as the
sequence the plan was made from (the gate needs its object track and contact labels),
plus, for each planned side, ``plan_<side>_<key>`` arrays: ``joint_names``, ``hand``,
``positions``, ``velocities``, ``time_from_start``, ``wrist_poses`` and, for a plan
time-scaled to the hand's velocity limits, ``source_time`` (the sequence time of each
sample, so the gate compares the robot with the human at the right moments). Both hands
of a ``--side both`` plan live in the same file.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from ..core.errors import InvalidInput

SIDES = ("left", "right")
PLAN_KEYS = ("positions", "velocities", "time_from_start", "wrist_poses", "source_time")
REQUIRED_KEYS = ("positions", "time_from_start", "wrist_poses")


@dataclass
class JointPlan:
    """The fields of a ``retarget.RetargetResult`` that verification reads.

    ``positions``/``velocities`` are (T, J) rad and rad/s, ``time_from_start`` (T,) s,
    ``wrist_poses`` (T, 7) ``[x, y, z, qx, qy, qz, qw]`` in the world frame,
    ``source_time`` (T,) s the sequence time of each sample (None: ``time_from_start``).
    TRAJ.npz files load into this type; a RetargetResult can be passed anywhere it is.
    """

    joint_names: List[str]
    positions: np.ndarray
    time_from_start: np.ndarray
    wrist_poses: np.ndarray
    velocities: Optional[np.ndarray] = None
    side: str = "right"
    hand: str = ""
    source_time: Optional[np.ndarray] = None


def save_plan(path: str, results: Mapping[str, Any], seq: Any) -> str:
    """Write a TRAJ.npz: the sequence's arrays (so ``HOISequence.load`` reads it) + the plan."""
    written = seq.save(path)
    with np.load(written, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for side, res in results.items():
        arrays[f"plan_{side}_joint_names"] = np.array([str(n) for n in res.joint_names])
        arrays[f"plan_{side}_hand"] = np.array(str(getattr(res, "hand", "")))
        for key in PLAN_KEYS:
            value = getattr(res, key, None)
            if value is not None:
                arrays[f"plan_{side}_{key}"] = np.asarray(value, dtype=np.float64)
    np.savez_compressed(written, **arrays)
    return written


def _side_plan(arrays: Mapping[str, np.ndarray], side: str, path: str) -> JointPlan:
    missing = [k for k in REQUIRED_KEYS if f"plan_{side}_{k}" not in arrays]
    if missing:
        raise InvalidInput(f"{path} lacks plan_{side}_{missing[0]}", f"plan_{side}")
    get = arrays.get
    return JointPlan(
        joint_names=[str(n) for n in arrays[f"plan_{side}_joint_names"]],
        positions=arrays[f"plan_{side}_positions"],
        time_from_start=arrays[f"plan_{side}_time_from_start"],
        wrist_poses=arrays[f"plan_{side}_wrist_poses"],
        velocities=get(f"plan_{side}_velocities"), side=side,
        hand=str(get(f"plan_{side}_hand", "")), source_time=get(f"plan_{side}_source_time"))


def load_plan(path: str) -> Dict[str, JointPlan]:
    """Return the plan stored in a TRAJ.npz by :func:`save_plan` ({} for a plain sequence file)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k.startswith("plan_")}
    except (OSError, ValueError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "path") from exc
    return {side: _side_plan(arrays, side, path) for side in SIDES
            if f"plan_{side}_joint_names" in arrays}
