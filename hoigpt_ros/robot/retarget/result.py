"""The result of retargeting one hand side: a joint trajectory with its wrist poses."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List

import numpy as np

from ...core.errors import InvalidInput
from ..hands import FALLBACK_METHOD, RETARGET_METHODS


METHODS = RETARGET_METHODS


DEFAULT_METHOD = FALLBACK_METHOD


SIDE_CHOICES = ("right", "left", "both")


RESULT_FORMAT = 1


# The velocity bound sits below the limit so that resampling and the central differences
# of the reported velocities cannot land on (or over) the limit the gate checks.
VELOCITY_MARGIN = 0.9


@dataclass
class RetargetResult:
    """A robot hand joint trajectory for one side.

    ``positions``/``velocities`` (T, J) rad and rad/s in ``joint_names`` order,
    ``time_from_start`` (T,) s, ``wrist_poses`` (T, 7) world ``[x, y, z, qx, qy, qz, qw]``,
    ``fingertip_error_m`` (T,) mean distance between the robot fingertips and the scaled
    human fingertips (robot base frame).
    """

    hand: str
    side: str
    method: str
    joint_names: List[str]
    positions: np.ndarray
    velocities: np.ndarray
    time_from_start: np.ndarray
    wrist_poses: np.ndarray
    fingertip_error_m: np.ndarray
    meta: Dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        """Number of trajectory points T."""
        return int(self.positions.shape[0])

    @property
    def mean_fingertip_error_mm(self) -> float:
        """Mean fingertip error over the trajectory in millimetres."""
        return float(np.mean(self.fingertip_error_m) * 1e3) if self.num_frames else 0.0

    @property
    def max_joint_velocity(self) -> float:
        """Largest absolute joint velocity (rad/s)."""
        return float(np.abs(self.velocities).max()) if self.velocities.size else 0.0

    def summary(self) -> str:
        """One line: frames, mean fingertip error (mm), max joint velocity."""
        return (f"{self.hand} {self.side} [{self.method}]: {self.num_frames} frames, "
                f"mean fingertip error {self.mean_fingertip_error_mm:.2f} mm, "
                f"max joint velocity {self.max_joint_velocity:.3f} rad/s")

    def to_dict(self) -> Dict[str, Any]:
        """Plain lists/scalars (YAML/JSON friendly)."""
        return {"format": RESULT_FORMAT, "hand": self.hand, "side": self.side,
                "method": self.method, "joint_names": list(self.joint_names),
                "positions": self.positions.tolist(), "velocities": self.velocities.tolist(),
                "time_from_start": self.time_from_start.tolist(),
                "wrist_poses": self.wrist_poses.tolist(),
                "fingertip_error_m": self.fingertip_error_m.tolist(), "meta": dict(self.meta)}

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "RetargetResult":
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(hand=str(data["hand"]), side=str(data["side"]),
                       method=str(data["method"]), joint_names=list(data["joint_names"]),
                       **{k: np.asarray(data[k], dtype=np.float64).reshape(shape(data))
                          for k, shape in _ARRAY_SHAPES.items()},
                       meta=dict(data.get("meta") or {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInput(f"not a retargeting result: {exc}", "result") from None


def _frames(data: Dict[str, Any]) -> int:
    return len(data["time_from_start"])


_ARRAY_SHAPES = {
    "positions": lambda d: (_frames(d), len(d["joint_names"])),
    "velocities": lambda d: (_frames(d), len(d["joint_names"])),
    "time_from_start": lambda d: (_frames(d),),
    "wrist_poses": lambda d: (_frames(d), 7),
    "fingertip_error_m": lambda d: (_frames(d),),
}
