"""A simulated robot hand for launch-file and DDS testing (pure logic, no rclpy).

:class:`SimulatedHand` holds a MuJoCo scene (one hand on a fixed wrist above the table,
optionally an object resting in front of it), accepts joint trajectories the way a
``joint_trajectory_controller`` does (joints matched by name, the trajectory starts from
the current state, joints not named hold their position) and steps the physics when
:meth:`advance` is called with elapsed wall time, scaled by ``rate_factor``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence

import numpy as np

from ..core.errors import InvalidInput
from . import mujoco_scene as ms

import mujoco  # noqa: E402

DEFAULT_WRIST_POS = (-0.12, 0.0, 0.2)  # m, world: wrist above the table, tips towards +x
DEFAULT_OBJECT_POS = (0.3, 0.0, 0.0)  # m, world: object on the table beyond the fingertips
MAX_STEPS_PER_ADVANCE = 5000  # bounds one call so a stalled caller cannot hang the node


@dataclass
class ActiveTrajectory:
    """A trajectory re-expressed on the simulation clock over every hand joint."""

    start_time: float  # simulation time of the first knot (s)
    times: np.ndarray  # (K,) knot times from start (s), starts at 0
    positions: np.ndarray  # (K, J) over all hand joints (rad)

    @property
    def end_time(self) -> float:
        """Simulation time of the last knot."""
        return self.start_time + float(self.times[-1])

    def target(self, sim_time: float) -> np.ndarray:
        """Linearly interpolated joint targets at ``sim_time`` (held after the end)."""
        t = np.clip(sim_time - self.start_time, 0.0, self.times[-1])
        return np.array([np.interp(t, self.times, self.positions[:, j])
                         for j in range(self.positions.shape[1])])


class SimulatedHand:
    """One robot hand in MuJoCo, driven by joint trajectories at ``rate_factor`` x real time."""

    def __init__(self, hand: Any, side: str = "right", object_id: str = "",
                 rate_factor: float = 1.0, options: Optional[ms.SceneOptions] = None,
                 wrist_pos: Sequence[float] = DEFAULT_WRIST_POS) -> None:
        if not np.isfinite(rate_factor) or rate_factor <= 0:
            raise InvalidInput(f"must be > 0, got {rate_factor}", "rate_factor")
        self.rate_factor = float(rate_factor)
        self.description = ms.describe_hand(hand, side)
        geometry = self._object(object_id)
        opts = options or ms.SceneOptions()
        opts.object_mode = "free" if geometry is not None else "none"
        # A stepped physical simulation: contacts must act only on real touch (a detection
        # margin makes MuJoCo push fingers apart, and the thumb off the palm, 1-2 cm early).
        opts.detection_margin = 0.0
        self.scene = ms.build_scene([self.description], geometry, opts)
        self.data = self.scene.make_data()
        self.binding = self.scene.hands[self.description.side]
        self._hold = np.clip(0.0, self.description.lower, self.description.upper)
        ms.set_hand_pose(self.scene, self.data, side, np.asarray(wrist_pos, float),
                         np.array([1.0, 0.0, 0.0, 0.0]), self._hold)
        ms.set_object_pose(self.scene, self.data, np.asarray(DEFAULT_OBJECT_POS),
                           np.array([1.0, 0.0, 0.0, 0.0]))
        mujoco.mj_forward(self.scene.model, self.data)
        self.trajectory: Optional[ActiveTrajectory] = None
        self._debt = 0.0  # simulated time owed to the caller but not yet stepped

    @staticmethod
    def _object(object_id: str) -> Optional[ms.ObjectGeometry]:
        if not object_id:
            return None
        from ..core import objects  # the object library is only needed with an object
        return ms.object_geometry(objects.get_object(object_id), object_id)

    # ------------------------------------------------------------------ state
    @property
    def joint_names(self) -> list:
        """The hand's joint names (the order of :meth:`joint_positions`)."""
        return list(self.description.joint_names)

    @property
    def sim_time(self) -> float:
        """Simulated time in seconds."""
        return float(self.data.time)

    def joint_positions(self) -> np.ndarray:
        """Joint positions (J,) in rad."""
        return self.data.qpos[self.binding.qpos_adr].copy()

    def joint_velocities(self) -> np.ndarray:
        """Joint velocities (J,) in rad/s."""
        return self.data.qvel[self.binding.dof_adr].copy()

    def object_pose(self) -> Optional[tuple]:
        """Object (position (3,), quaternion x, y, z, w (4,)), or None without an object."""
        if self.scene.obj is None:
            return None
        pos, quat_wxyz, _ = ms.object_state(self.scene, self.data)
        return pos, quat_wxyz[[1, 2, 3, 0]]

    @property
    def busy(self) -> bool:
        """Whether a trajectory is still running."""
        return self.trajectory is not None and self.sim_time < self.trajectory.end_time

    # ------------------------------------------------------------------ commands
    def set_trajectory(self, joint_names: Sequence[str], times: Sequence[float],
                       positions: Sequence[Sequence[float]]) -> ActiveTrajectory:
        """Start a trajectory now (replacing any running one); raises InvalidInput if bad.

        ``times`` are seconds from now (time_from_start), ``positions`` (K, len(joint_names)).
        """
        names = [str(n) for n in joint_names]
        unknown = [n for n in names if n not in self.description.joint_names]
        if unknown or not names or len(set(names)) != len(names):
            raise InvalidInput(f"unknown or repeated joints {unknown or names}; this hand has "
                               f"{self.description.joint_names}", "joint_names")
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        q = np.asarray(positions, dtype=np.float64)
        if q.ndim != 2 or q.shape != (len(t), len(names)) or len(t) == 0:
            raise InvalidInput(f"need ({len(t)}, {len(names)}) positions, got {q.shape}",
                               "points")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
            raise InvalidInput("contains NaN or inf", "points")
        if np.any(t < 0) or np.any(np.diff(t) <= 0):
            raise InvalidInput("time_from_start must be >= 0 and increase strictly", "points")
        self.trajectory = self._on_clock(names, t, q)
        return self.trajectory

    def _on_clock(self, names: list, t: np.ndarray, q: np.ndarray) -> ActiveTrajectory:
        # Like joint_trajectory_controller: start from the current command, so a first
        # point with time_from_start > 0 is approached smoothly; unnamed joints hold.
        current = self.command()
        idx = [self.description.joint_names.index(n) for n in names]
        full = np.tile(current, (len(t), 1))
        full[:, idx] = q
        if t[0] > 0:
            t = np.r_[0.0, t]
            full = np.vstack([current, full])
        return ActiveTrajectory(self.sim_time, t, full)

    def command(self) -> np.ndarray:
        """Return the joint targets (J,) the servos hold now."""
        if self.trajectory is None:
            return self._hold.copy()
        return self.trajectory.target(self.sim_time)

    # ------------------------------------------------------------------ stepping
    def advance(self, wall_dt: float) -> int:
        """Simulate ``wall_dt * rate_factor`` seconds; returns the number of steps taken."""
        if not np.isfinite(wall_dt) or wall_dt < 0:
            raise InvalidInput(f"must be >= 0, got {wall_dt}", "wall_dt")
        dt = self.scene.model.opt.timestep
        self._debt += wall_dt * self.rate_factor
        steps = min(int(self._debt / dt), MAX_STEPS_PER_ADVANCE)
        self._debt = min(self._debt - steps * dt, dt)  # drop time we cannot catch up
        for _ in range(steps):
            self.step()
        return steps

    def step(self) -> None:
        """One physics step with the current trajectory targets."""
        hb = self.binding
        self.data.ctrl[hb.actuator_ids] = self.command()[hb.actuated]
        mujoco.mj_step(self.scene.model, self.data)
