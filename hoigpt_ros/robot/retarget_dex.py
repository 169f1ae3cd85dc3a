"""dex-retargeting backend: per-frame nlopt SLSQP through its ``SeqRetargeting``.

Methods ``dex_position``, ``dex_vector`` and ``dex_dexpilot`` build a
``RetargetingConfig.from_dict`` from a :class:`~hoigpt_ros.robot.hands.RobotHand`: the URDF,
the target links of the hand YAML, and indices into the 21 MANO-order human keypoints we
hand it (already scaled and expressed in the robot base frame). dex-retargeting imports
``torch`` and ``six`` without declaring them; both are in this project's environment.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any, Dict, List, Tuple

import numpy as np

from ..core.errors import InvalidInput
from ..core.hand import KEYPOINT_NAMES
from .hands import RobotHand

DEX_TYPES = {"dex_position": "position", "dex_vector": "vector", "dex_dexpilot": "dexpilot"}
_DEXPILOT_FINGER_ORDER = ("thumb", "index", "middle", "ring", "pinky")


def _dexpilot_tips(hand: RobotHand) -> List[Tuple[str, str]]:
    """(finger, tip link) pairs thumb first, the order DexPilot's pair list assumes."""
    by_finger = {kp[:-4]: link for kp, link in hand.keypoint_links.items()
                 if kp.endswith("_tip") and link in hand.fingertip_links}
    return [(f, by_finger[f]) for f in _DEXPILOT_FINGER_ORDER if f in by_finger]


def dex_config(hand: RobotHand, method: str) -> Dict[str, Any]:
    """Build the ``RetargetingConfig.from_dict`` dictionary for ``hand`` and ``method``."""
    kind = DEX_TYPES.get(method)
    if kind is None:
        raise InvalidInput(f"not a dex-retargeting method: {method!r}", "method")
    free = [n for n in hand.joint_names if n not in hand.hold_joints]
    cfg: Dict[str, Any] = {"type": kind, "urdf_path": hand.urdf_path,
                           "target_joint_names": free, "low_pass_alpha": 1.0,
                           "add_dummy_free_joint": False}
    tip_idx = [KEYPOINT_NAMES.index(hand.fingertip_keypoints[i])
               for i in range(len(hand.fingertip_links))]
    if kind == "position":
        cfg["target_link_names"] = list(hand.keypoint_links.values())
        cfg["target_link_human_indices"] = hand.keypoint_indices.tolist()
    elif kind == "vector":
        cfg["target_origin_link_names"] = [hand.base_link] * len(hand.fingertip_links)
        cfg["target_task_link_names"] = list(hand.fingertip_links)
        cfg["target_link_human_indices"] = [[0] * len(tip_idx), tip_idx]
    else:
        tips = _dexpilot_tips(hand)
        cfg["wrist_link_name"] = hand.base_link
        cfg["finger_tip_link_names"] = [link for _, link in tips]
        cfg["target_link_human_indices"] = _dexpilot_indices([f for f, _ in tips])
    cfg.update(hand.dex_retargeting.get(kind, {}) if isinstance(
        hand.dex_retargeting.get(kind), dict) else {})
    return cfg


def _dexpilot_indices(fingers: List[str]) -> List[List[int]]:
    """Return DexPilot's (origin, task) pairs (finger pairs, wrist -> tip) as MANO indices."""
    from dex_retargeting.optimizer import DexPilotOptimizer

    origin, task = DexPilotOptimizer.generate_link_indices(len(fingers))
    names = ["wrist"] + [f"{f}_tip" for f in fingers]
    return [[KEYPOINT_NAMES.index(names[i]) for i in origin],
            [KEYPOINT_NAMES.index(names[i]) for i in task]]


class DexRetargeter:
    """A built ``SeqRetargeting`` for one hand side and one dex method."""

    def __init__(self, hand: RobotHand, method: str) -> None:
        from dex_retargeting.retargeting_config import RetargetingConfig

        self.hand, self.method = hand, method
        self.kind = DEX_TYPES[method]
        cfg = dex_config(hand, method)
        with contextlib.redirect_stdout(io.StringIO()):  # it prints a notice for dexpilot
            self.retargeting = RetargetingConfig.from_dict(cfg).build()
        names = list(self.retargeting.joint_names)
        self._columns = np.array([names.index(n) for n in hand.joint_names])
        fixed = self.retargeting.optimizer.fixed_joint_names
        self._fixed = np.array([hand.hold_joints.get(n, 0.0) for n in fixed])
        self._indices = np.asarray(self.retargeting.optimizer.target_link_human_indices)

    def reference(self, keypoints: np.ndarray) -> np.ndarray:
        """Return the optimiser's reference for (21, 3) keypoints in the robot base frame."""
        if self.kind == "position":
            return keypoints[self._indices]
        return keypoints[self._indices[1]] - keypoints[self._indices[0]]

    def solve(self, keypoints: np.ndarray, init: np.ndarray) -> np.ndarray:
        """Solve joint values (T, J) for (T, 21, 3) robot-frame targets, frame by frame.

        The targets come from ``RobotHand.targets`` (already scaled, so ``scaling_factor``
        stays 1); ``init`` (J,) seeds the first frame.
        """
        self.retargeting.reset()
        names = list(self.retargeting.joint_names)
        target_idx = self.retargeting.optimizer.idx_pin2target
        full = np.zeros(len(names))
        full[self._columns] = init
        self.retargeting.last_qpos = full[target_idx].astype(np.float32)
        out = np.empty((keypoints.shape[0], self.hand.num_joints))
        for t, frame in enumerate(keypoints):
            with contextlib.redirect_stdout(io.StringIO()):  # nlopt failures are printed
                qpos = self.retargeting.retarget(self.reference(frame),
                                                 fixed_qpos=self._fixed)
            out[t] = qpos[self._columns]
        return out
