"""The manipulation-plan node: ``ExecuteHOI`` -> retarget -> MuJoCo gate -> publish.

Interfaces (relative names):
  * action ``execute_hoi`` (hoigpt_msgs/ExecuteHOI): goals run one at a time, in order;
    feedback names the stage; cancel is honoured between stages;
  * service ``list_objects`` (hoigpt_msgs/ListObjects), ``list_robot_hands``
    (hoigpt_msgs/ListRobotHands);
  * topic ``joint_trajectory`` (trajectory_msgs/JointTrajectory): published only when the
    gate passed and the goal is not a dry run — remap it to a ros2_control
    joint_trajectory_controller's ``<controller>/joint_trajectory``;
  * topics ``verification_report`` (hoigpt_msgs/VerificationReport) and ``plan``
    (hoigpt_msgs/HOISequence, transient local: the latest plan).
"""

from __future__ import annotations

import sys
import threading

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from trajectory_msgs.msg import JointTrajectory

from hoigpt_msgs.action import ExecuteHOI
from hoigpt_msgs.msg import HOISequence as HOISequenceMsg
from hoigpt_msgs.msg import ObjectInfo, RobotHandInfo, VerificationReport
from hoigpt_msgs.srv import ListObjects, ListRobotHands

from ..core.errors import CANCELED, INTERNAL_ERROR, INVALID_INPUT, HOIError
from ..runtime.facade import Runtime
from . import conversions as conv
from .spin import run_node

PARAMETERS = {
    "model_dir": ("", "model directory ('' = $HOIGPT_MODEL_DIR or the embedded default)"),
    "verification_config": ("", "verification thresholds YAML ('' = config/verification.yaml)"),
    "default_hand": ("allegro", "robot hand used when a goal names none"),
    "default_side": ("right", "hand side used when a goal names none: right, left or both"),
    "rate_hz": (0.0, "trajectory rate in Hz (0 = the plan's frame rate)"),
    "frame_id": ("world", "frame of published poses when the input header has none"),
}


class Canceled(Exception):
    """The goal was canceled between stages."""


class PlanNode(Node):
    def __init__(self) -> None:
        super().__init__("hoigpt_plan")
        for name, (default, text) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        p = self.get_parameter
        self.runtime = Runtime(p("model_dir").value or None,
                               p("verification_config").value or None)
        self.goal_lock = threading.Lock()  # one goal at a time, in arrival order
        group = ReentrantCallbackGroup()
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.trajectory_pub = self.create_publisher(JointTrajectory, "joint_trajectory", 10)
        self.report_pub = self.create_publisher(VerificationReport, "verification_report",
                                                latched)
        self.plan_pub = self.create_publisher(HOISequenceMsg, "plan", latched)
        self.create_service(ListObjects, "list_objects", self.on_list_objects,
                            callback_group=group)
        self.create_service(ListRobotHands, "list_robot_hands", self.on_list_hands,
                            callback_group=group)
        self.action = ActionServer(
            self, ExecuteHOI, "execute_hoi", execute_callback=self.on_execute,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT, callback_group=group)
        self.get_logger().info(f"ready (model_dir={self.runtime.model_dir})")

    # ------------------------------------------------------------------ services
    def on_list_objects(self, request, response):
        for obj in self.runtime.list_objects():
            lo, hi = obj.bounding_box(0.0)
            info = ObjectInfo(object_id=obj.id, name=obj.name, category=obj.category,
                              articulated=bool(obj.articulated))
            info.articulation_min, info.articulation_max = (float(v) for v in
                                                            obj.articulation_range)
            info.size.x, info.size.y, info.size.z = (float(v) for v in (hi - lo))
            response.objects.append(info)
        return response

    def on_list_hands(self, request, response):
        for hand in self.runtime.list_hands():
            lower, upper = hand.lower, hand.upper
            response.hands.append(RobotHandInfo(
                name=hand.name, sides=["right", "left"], joint_names=list(hand.joint_names),
                lower_limits=[float(v) for v in lower], upper_limits=[float(v) for v in upper]))
        return response

    # -------------------------------------------------------------------- action
    def _stage(self, handle, stage: str, progress: float) -> None:
        if handle.is_cancel_requested:
            raise Canceled(stage)
        handle.publish_feedback(ExecuteHOI.Feedback(stage=stage, progress=float(progress)))

    def _sequence(self, goal, handle):
        if goal.sequence.frames:
            self._stage(handle, "parsing", 0.0)
            seq = conv.msg_to_sequence(goal.sequence, "sequence")
        else:
            self._stage(handle, "generating", 0.0)
            seq = self.runtime.generate(goal.text, seed=goal.seed)[0]
        if goal.object.mesh.vertices:
            raise HOIError("mesh objects are accepted by GenerateHOI only; ExecuteHOI "
                           "replays library objects (give object.object_id)", "object.mesh",
                           INVALID_INPUT)
        if goal.object.object_id:
            self.runtime.object_for(goal.object.object_id)
            if goal.object.object_id != seq.object_id:
                seq.object_id = goal.object.object_id
                seq.meta.pop("object_spec", None)
        return seq

    def _run(self, goal, handle, result):
        seq = self._sequence(goal, handle)
        hand = goal.robot_hand or self.get_parameter("default_hand").value
        side = goal.side or self.get_parameter("default_side").value
        rate = self.get_parameter("rate_hz").value or None
        self._stage(handle, "retargeting", 0.0)
        header = conv.header_or_default(goal.sequence.header if goal.sequence.frames else None,
                                        self.get_parameter("frame_id").value)
        header.stamp = self.get_clock().now().to_msg()
        outcome_candidate = self.runtime.retarget(seq, hand, side, rate_hz=rate)
        self._stage(handle, "verifying", 0.0)
        report = self.runtime.verify(outcome_candidate, seq, hand)
        result.report = conv.report_to_msg(report, header)
        result.plan = conv.sequence_to_msg(seq, header.stamp, header.frame_id)
        result.trajectory = conv.trajectory_to_msg(outcome_candidate, header)
        result.wrist_poses = conv.wrist_poses_to_msgs(outcome_candidate, header)
        self.report_pub.publish(result.report)
        self.plan_pub.publish(result.plan)
        if not report.passed:
            result.error_code = ExecuteHOI.Result.VERIFICATION_FAILED
            result.error_message = "verification failed: " + report.reason()
            return
        if not goal.dry_run:
            self._stage(handle, "publishing", 1.0)
            self.trajectory_pub.publish(result.trajectory)
            result.published = True
        result.error_code = ExecuteHOI.Result.SUCCESS

    def on_execute(self, handle):
        result = ExecuteHOI.Result()
        with self.goal_lock:
            try:
                self._run(handle.request, handle, result)
            except Canceled as stage:
                result.error_code, result.error_message = CANCELED, f"canceled before {stage}"
                handle.canceled()
                return result
            except HOIError as exc:
                result.error_code, result.error_message = exc.code, exc.message
            except Exception as exc:  # noqa: BLE001 - a node stays up on any bug
                self.get_logger().error(f"execute_hoi failed: {exc!r}")
                result.error_code = INTERNAL_ERROR
                result.error_message = f"internal error: {exc}"
        if result.error_code == ExecuteHOI.Result.SUCCESS:
            handle.succeed()
        else:
            self.get_logger().warning(f"execute_hoi refused: {result.error_message}")
            handle.abort()
        return result


def main(args=None) -> int:
    """Console script ``plan_node``."""
    return run_node(PlanNode, "plan_node", args)


if __name__ == "__main__":
    sys.exit(main())
