"""The result of retargeting one hand side: a joint trajectory with its wrist poses."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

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
class WorldFit:
    """The object-aware fit of one hand (``world_fit.fit_in_world``); lengths in m.

    ``q`` (T, J) joints, ``base_offset`` (T, 3) of the base from the human wrist (wrist
    frame), ``tip_targets`` (T, F, 3) the fingertip targets in the world,
    ``base_transforms`` (T, 4, 4) the world base poses, ``push`` (T, 3, world) the part of
    the offset that removed proxy penetration.
    """

    q: np.ndarray
    base_offset: np.ndarray
    tip_targets: np.ndarray
    base_transforms: np.ndarray
    push: np.ndarray


@dataclass
class RetargetResult:
    """A robot hand joint trajectory for one side.

    ``positions``/``velocities`` (T, J) rad and rad/s in ``joint_names`` order,
    ``time_from_start`` (T,) s, ``wrist_poses`` (T, 7) world ``[x, y, z, qx, qy, qz, qw]``,
    ``fingertip_error_m`` (T,) mean distance between the robot fingertips and the scaled
    human fingertips (robot base frame). ``source_time`` (T,) s is the sequence time each
    point shows when the plan was time-scaled (slowed down for the hand's velocity limits;
    ``meta['time_scaling']`` has the factors), else None (the sequence's own clock).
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
    source_time: Optional[np.ndarray] = None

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

    @property
    def time_scale(self) -> float:
        """Plan duration over the sequence time it shows (1.0: not time-scaled)."""
        if self.source_time is None or self.num_frames < 2:
            return 1.0
        span = float(self.source_time[-1] - self.source_time[0])
        return float(self.time_from_start[-1] - self.time_from_start[0]) / span \
            if span > 0 else 1.0

    def summary(self) -> str:
        """One line: frames, mean fingertip error (mm), max joint velocity, time scaling."""
        scaled = "" if self.time_scale <= 1.0 + 1e-6 else (
            f", time-scaled x{self.time_scale:.2f} for the velocity limits "
            f"({self.time_from_start[-1]:.2f} s for {self.source_time[-1]:.2f} s)")
        return (f"{self.hand} {self.side} [{self.method}]: {self.num_frames} frames, "
                f"mean fingertip error {self.mean_fingertip_error_mm:.2f} mm, "
                f"max joint velocity {self.max_joint_velocity:.3f} rad/s{scaled}")

    def to_dict(self) -> Dict[str, Any]:
        """Plain lists/scalars (YAML/JSON friendly)."""
        return {"format": RESULT_FORMAT, "hand": self.hand, "side": self.side,
                "method": self.method, "joint_names": list(self.joint_names),
                "positions": self.positions.tolist(), "velocities": self.velocities.tolist(),
                "time_from_start": self.time_from_start.tolist(),
                "wrist_poses": self.wrist_poses.tolist(),
                "fingertip_error_m": self.fingertip_error_m.tolist(), "meta": dict(self.meta),
                "source_time": None if self.source_time is None else self.source_time.tolist()}

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "RetargetResult":
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(hand=str(data["hand"]), side=str(data["side"]),
                       method=str(data["method"]), joint_names=list(data["joint_names"]),
                       **{k: np.asarray(data[k], dtype=np.float64).reshape(shape(data))
                          for k, shape in _ARRAY_SHAPES.items()},
                       meta=dict(data.get("meta") or {}),
                       source_time=_source_time(data))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInput(f"not a retargeting result: {exc}", "result") from None


def _source_time(data: Dict[str, Any]) -> Optional[np.ndarray]:
    value = data.get("source_time")
    return None if value is None else np.asarray(value, dtype=np.float64).reshape(_frames(data))


def _frames(data: Dict[str, Any]) -> int:
    return len(data["time_from_start"])


_ARRAY_SHAPES = {
    "positions": lambda d: (_frames(d), len(d["joint_names"])),
    "velocities": lambda d: (_frames(d), len(d["joint_names"])),
    "time_from_start": lambda d: (_frames(d),),
    "wrist_poses": lambda d: (_frames(d), 7),
    "fingertip_error_m": lambda d: (_frames(d),),
}
