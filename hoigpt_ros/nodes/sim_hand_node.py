"""``sim_hand_node``: a MuJoCo-simulated robot hand behind ROS 2 topics.

Subscribes ``joint_trajectory`` (trajectory_msgs/JointTrajectory, joints matched by
name, as a joint_trajectory_controller does) and publishes ``joint_states``
(sensor_msgs/JointState) and ``object_pose`` (geometry_msgs/PoseStamped, frame
``world``). All topic names are relative, so they can be namespaced or remapped.
A latched ``status`` (std_msgs/String, JSON) says ``ready`` once the scene is built.
With ``use_sim_time`` the physics follows the ROS clock (``/clock``): it advances by
the clock's steps (times ``rate_factor``), stands still while the clock does, and
stamps are clock time; otherwise it follows the wall clock.
The physics lives in :mod:`hoigpt_ros.robot.sim_hand`; this file only wires ROS.
"""

from __future__ import annotations

import sys
import time
from typing import List, Optional

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .spin import StatusPublisher, exit_process, run_node
from ..core.errors import HOIError
from ..robot.sim_hand import SimulatedHand

PARAMETERS = (  # name, default, description, (low, high) or None; all read once: read-only
    ("hand", "allegro", "Robot hand: a name from config/hands (allegro, leap, shadow, "
     "inspire), a hand YAML file or a URDF path.", None),
    ("side", "right", "Which hand: 'left' or 'right'.", None),
    ("rate_factor", 1.0, "Simulated seconds per clock second (1.0 = real time; the ROS "
     "clock with use_sim_time).", (0.01, 100.0)),
    ("publish_rate_hz", 50.0, "Rate of joint_states / object_pose messages and of the "
     "physics catch-up timer (Hz).", (1.0, 1000.0)),
    ("object_id", "", "Object from the object library placed on the table ('' = none).", None),
    ("frame_id", "world", "frame_id of the published object pose.", None),
)
MAX_CLOCK_STEP_S = 1.0  # a larger jump of the (sim) clock is not simulated in one go


class SimHandNode(Node):
    """Owns a :class:`SimulatedHand` and keeps it stepping in (scaled) real time."""

    def __init__(self) -> None:
        super().__init__("sim_hand")
        self.status = StatusPublisher(self)
        self.status.publish("starting", node=self.get_fully_qualified_name())
        for name, default, text, bounds in PARAMETERS:
            # Numbers accept `-p rate_factor:=2` as well as `:=2.0`.
            descriptor = ParameterDescriptor(description=text, read_only=True,
                                             dynamic_typing=isinstance(default, float))
            if bounds is not None:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=bounds[0], to_value=bounds[1], step=0.0)]
            self.declare_parameter(name, default, descriptor)
        p = {name: self.get_parameter(name).value for name, _, _, _ in PARAMETERS}
        rate_hz = float(p["publish_rate_hz"])
        if not 1.0 <= rate_hz <= 1000.0:  # an int value skips the descriptor's range
            raise HOIError(f"must be in [1, 1000], got {rate_hz}", "publish_rate_hz")
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.frame_id = str(p["frame_id"])
        self.sim = SimulatedHand(str(p["hand"]), str(p["side"]), str(p["object_id"]),
                                 float(p["rate_factor"]))
        self.joint_pub = self.create_publisher(JointState, "joint_states", 10)
        self.object_pub = self.create_publisher(PoseStamped, "object_pose", 10)
        self.create_subscription(JointTrajectory, "joint_trajectory", self.on_trajectory, 10)
        self._last_wall = time.monotonic()
        self._last_clock = self.get_clock().now().nanoseconds
        self.create_timer(1.0 / rate_hz, self.on_timer)
        self.get_logger().info(
            f"simulating {self.sim.description.name} ({self.sim.description.side}), "
            f"{len(self.sim.joint_names)} joints, dt "
            f"{self.sim.scene.model.opt.timestep * 1e3:.1f} ms, x{self.sim.rate_factor}"
            f"{' of the ROS clock (use_sim_time)' if self.sim_time else ''}")
        self.status.publish("ready", hand=self.sim.description.name,
                            side=self.sim.description.side, joints=len(self.sim.joint_names),
                            use_sim_time=self.sim_time)

    def on_trajectory(self, msg: JointTrajectory) -> None:
        """Start a trajectory; a bad one is logged and rejected, the node stays up."""
        times = [float(pt.time_from_start.sec) + pt.time_from_start.nanosec * 1e-9
                 for pt in msg.points]
        positions: List[List[float]] = [list(pt.positions) for pt in msg.points]
        try:
            traj = self.sim.set_trajectory(list(msg.joint_names), times, positions)
        except HOIError as exc:
            self.get_logger().error(f"rejected trajectory: {exc.message}")
            return
        self.get_logger().info(f"trajectory accepted: {len(msg.points)} points, "
                               f"{traj.times[-1]:.2f} s")

    def _elapsed(self) -> float:
        """Seconds since the last tick: of the ROS clock with use_sim_time, else wall time."""
        if self.sim_time:
            now_ns = self.get_clock().now().nanoseconds
            dt = (now_ns - self._last_clock) * 1e-9 if self._last_clock > 0 else 0.0
            self._last_clock = now_ns
            return min(max(dt, 0.0), MAX_CLOCK_STEP_S)  # a clock reset is no time at all
        now = time.monotonic()
        dt, self._last_wall = now - self._last_wall, now
        return dt

    def on_timer(self) -> None:
        """Advance the physics by the time elapsed and publish the state."""
        self.sim.advance(self._elapsed())
        stamp = self.get_clock().now().to_msg()
        state = JointState()
        state.header.stamp = stamp
        state.name = self.sim.joint_names
        state.position = self.sim.joint_positions().tolist()
        state.velocity = self.sim.joint_velocities().tolist()
        self.joint_pub.publish(state)
        pose = self.sim.object_pose()
        if pose is not None:
            msg = PoseStamped()
            msg.header.stamp, msg.header.frame_id = stamp, self.frame_id
            (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) = \
                (float(v) for v in pose[0])
            (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
             msg.pose.orientation.w) = (float(v) for v in pose[1])
            self.object_pub.publish(msg)


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``sim_hand_node`` console script."""
    return exit_process(run_node(SimHandNode, "sim_hand_node", argv, threads=1))


if __name__ == "__main__":
    sys.exit(main())
