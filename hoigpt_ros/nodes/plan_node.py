"""The manipulation-plan node: ``ExecuteHOI`` -> retarget -> MuJoCo gate -> publish.

Interfaces (relative names):
  * action ``execute_hoi`` (hoigpt_msgs/ExecuteHOI). Every goal is checked in the goal
    callback against the limits (:mod:`.limits`) and the file roots (:mod:`.file_roots`);
    a bad one is rejected there and the reason published on ``goal_rejections``. Accepted
    goals run one at a time in arrival order (:mod:`.goal_queue`; ``queue_length``
    running + queued at most, beyond that QUEUE_FULL). Feedback names the stage
    (``parsing``, ``generating``, ``retargeting``, ``verifying``, ``publishing``).
    A cancel is checked inside retargeting and every 250 MuJoCo steps; a canceled goal
    ends CANCELED (result code CANCELED), never SUCCEEDED; a canceled waiting goal
    leaves the queue at once. On SIGINT / SIGTERM running and waiting goals end with
    CANCELED ("shutting down") and their clients get the result before the node exits;
  * ``goal_rejections`` (std_msgs/String, JSON ``{goal_id, error_code, error_message}``):
    why a goal was rejected; ``goal_id`` is the goal's UUID in hex, as the client sent it
    (``hoigpt_ros.client.HOIClient`` reads it);
  * ``status`` (std_msgs/String, JSON, latched): ``state`` ``starting`` -> ``ready`` ->
    ``shutting_down``, with ``running``, ``queued``, ``queue_length`` and the limits.
    The node is ready when ``state`` is ``ready``: everything is loaded and served;
  * services ``list_objects`` (hoigpt_msgs/ListObjects), ``list_robot_hands``
    (hoigpt_msgs/ListRobotHands), answered from a catalogue built at start;
  * topic ``joint_trajectory`` (trajectory_msgs/JointTrajectory): only a plan that
    ``verification.gate`` released (:mod:`.release`), never on a dry run - remap it to
    a ros2_control joint_trajectory_controller's ``<controller>/joint_trajectory``;
  * topics ``verification_report`` (hoigpt_msgs/VerificationReport) and ``plan``
    (hoigpt_msgs/HOISequence), latched: the latest ones.
Parameters: :data:`.limits.PARAMETERS` (descriptions, ranges, read-only flags) and
``config/plan_node.yaml``.
"""

from __future__ import annotations

import json
import shutil
import sys
import threading
import time
from typing import Any, Callable, Optional

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.action import CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from hoigpt_msgs.action import ExecuteHOI
from hoigpt_msgs.msg import HOISequence as HOISequenceMsg
from hoigpt_msgs.msg import ObjectInfo, RobotHandInfo, VerificationReport
from hoigpt_msgs.srv import ListObjects, ListRobotHands

from ..core.errors import (CANCELED, ERROR_NAMES, INTERNAL_ERROR, SUCCESS,
                           VERIFICATION_FAILED, Canceled, HOIError, InvalidInput)
from ..robot.grasp_refit import ObjectMismatch
from ..runtime.facade import PlanOutcome, Runtime
from . import conversions as conv
from . import limits as lim
from .action_server import (CANCEL_WAIT_S, RESULT_TIMEOUT_S, GoalIdActionServer, goal_id,
                            rss_mb, share_dirs, trim_memory)
from .file_roots import FileRoots, check_hand_file, make_mesh_dir, write_mesh_file
from .generator_link import (Pending, check_hand_source, generation_hands,
                             make_generator, search_samples)
from .goal_queue import GoalQueue
from .release import TrajectoryRelease, wait_for_subscribers
from .spin import SERVICE_QOS, StatusPublisher, exit_process, latched_qos, run_node


def _descriptor(name: str, spec: lim.ParamSpec) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=name, description=spec.description,
                               read_only=spec.read_only)
    if spec.low is not None and isinstance(spec.default, int):
        desc.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                           step=1)]
    elif spec.low is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                        to_value=float(spec.high), step=0.0)]
    return desc


class PlanNode(Node):
    """Thin ROS wiring around :class:`Runtime`, the limits and the gate (see the module)."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("hoigpt_plan", **node_options)
        for name, spec in lim.PARAMETERS.items():
            default = Parameter.Type.STRING_ARRAY if isinstance(spec.default, list) \
                else spec.default
            self.declare_parameter(name, default, _descriptor(name, spec))
        values = {name: self.get_parameter_or(name, Parameter(name, value=[])).value
                  for name in lim.PARAMETERS}
        self.status = StatusPublisher(self)
        self.status.publish("starting", node=self.get_fully_qualified_name())
        self.limits = lim.Limits.from_values(values)
        # Goals' inline meshes are written here (one of the roots), removed at exit.
        self.mesh_dir, self._own_mesh_dir = make_mesh_dir("")
        self.roots = FileRoots.from_dirs(share_dirs() + [self.mesh_dir]
                                         + lim.dirs_value(values["allowed_dirs"]),
                                         self.limits.max_file_bytes)
        self.runtime = Runtime(values["model_dir"] or None,
                               values["verification_config"] or None)
        self.generator = make_generator(values["generator"], self, self.runtime,
                                        values["generator_action"],
                                        values["generator_timeout_s"])
        self.sim = self._load_robot_path()
        self.catalogue = self._catalogue()
        self._check_defaults(values["default_hand"], values["default_side"])
        check_hand_source(values["hands"])
        self.queue = GoalQueue(int(values["queue_length"]))
        self._stopping = threading.Event()
        self._canceled_waiting: set = set()
        self._objects, self._hands = self._catalogue_messages()
        self.add_on_set_parameters_callback(self._on_set_parameters)

        latched = latched_qos()
        trajectory_pub = self.create_publisher(JointTrajectory, "joint_trajectory", 10)
        self._release = TrajectoryRelease(trajectory_pub.publish, conv.trajectory_to_msg,
                                          trajectory_pub.get_subscription_count)
        del trajectory_pub  # published through self._release only
        self.report_pub = self.create_publisher(VerificationReport, "verification_report",
                                                latched)
        self.plan_pub = self.create_publisher(HOISequenceMsg, "plan", latched)
        self.rejection_pub = self.create_publisher(String, "goal_rejections", 100)
        # Goal requests are checked one at a time (the action server's own group), so they
        # queue in arrival order; the long work runs in tasks outside that group, and the
        # services have a group of their own, so neither waits for the other.
        services = MutuallyExclusiveCallbackGroup()
        self.create_service(ListObjects, "list_objects", self.on_list_objects,
                            callback_group=services)
        self.create_service(ListRobotHands, "list_robot_hands", self.on_list_hands,
                            callback_group=services)
        self.action = GoalIdActionServer(
            self, ExecuteHOI, "execute_hoi", execute_callback=self.on_execute,
            goal_callback=self.on_goal, handle_accepted_callback=self.on_accepted,
            cancel_callback=self.on_cancel, callback_group=MutuallyExclusiveCallbackGroup(),
            goal_service_qos_profile=SERVICE_QOS, result_service_qos_profile=SERVICE_QOS,
            cancel_service_qos_profile=SERVICE_QOS, result_timeout=RESULT_TIMEOUT_S)
        self._publish_status("ready", queue_length=self.queue.capacity,
                             limits=dict(vars(self.limits)), model_dir=self.runtime.model_dir)
        self.get_logger().info(f"ready (model_dir={self.runtime.model_dir}, queue_length="
                               f"{self.queue.capacity}, max_frames={self.limits.max_frames})")

    # ------------------------------------------------------------- start-up
    def _load_robot_path(self) -> lim.Simulation:
        """Import and load what every goal needs, so the first goal pays no start-up."""
        from ..robot import retarget, verification  # noqa: F401 - warm-up imports

        cfg = verification.load_config(self.runtime.verification_config)
        return lim.Simulation(cfg.simulation.timestep_s, cfg.simulation.settle_time_s)

    def _catalogue(self) -> lim.Catalogue:
        from ..core import objects
        from ..robot import hands

        return lim.Catalogue(tuple(hands.list_hands()), tuple(objects.list_objects()),
                             self.get_parameter("default_hand").value,
                             self.get_parameter("default_side").value)

    def _check_defaults(self, hand: str, side: str) -> None:
        if hand not in self.catalogue.hands:
            raise InvalidInput(f"must be a shipped hand ({', '.join(self.catalogue.hands)}), "
                               f"got {lim.shown(hand)}", "default_hand")
        if side not in lim.SIDES:
            raise InvalidInput(f"must be one of {', '.join(lim.SIDES)}, got {lim.shown(side)}",
                               "default_side")

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = {p.name: p.value for p in params}
        try:
            self._check_defaults(values.get("default_hand", self.catalogue.default_hand),
                                 values.get("default_side", self.catalogue.default_side))
            check_hand_source(values.get("hands", "prompt"))
        except HOIError as exc:
            return SetParametersResult(successful=False, reason=exc.message)
        if "default_hand" in values or "default_side" in values:
            self.catalogue = lim.Catalogue(
                self.catalogue.hands, self.catalogue.objects,
                values.get("default_hand", self.catalogue.default_hand),
                values.get("default_side", self.catalogue.default_side))
        return SetParametersResult(successful=True)

    def _catalogue_messages(self):
        objects = []
        for obj in self.runtime.list_objects():
            lo, hi = obj.bounding_box(0.0)
            info = ObjectInfo(object_id=obj.id, name=obj.name, category=obj.category,
                              articulated=bool(obj.articulated))
            info.articulation_min, info.articulation_max = (float(v) for v in
                                                            obj.articulation_range)
            info.size.x, info.size.y, info.size.z = (float(v) for v in (hi - lo))
            objects.append(info)
        hands = [RobotHandInfo(name=h.name, sides=["right", "left"],
                               joint_names=list(h.joint_names),
                               lower_limits=[float(v) for v in h.lower],
                               upper_limits=[float(v) for v in h.upper])
                 for h in self.runtime.list_hands()]
        return objects, hands

    # ------------------------------------------------------------- services
    def on_list_objects(self, request, response):
        response.objects = list(self._objects)
        return response

    def on_list_hands(self, request, response):
        response.hands = list(self._hands)
        return response

    # --------------------------------------------------------------- status
    def _publish_status(self, state: Optional[str] = None, **fields: Any) -> None:
        running, queued = self.queue.counts()
        self.status.publish(state, running=running, queued=queued, **fields)

    def begin_shutdown(self) -> None:
        """SIGINT / SIGTERM: refuse new goals, cancel the running and the waiting ones."""
        self._stopping.set()
        self.queue.close()
        self._publish_status("shutting_down")
        self.get_logger().info("shutting down: canceling the running and waiting goals")

    def idle(self) -> bool:
        """Whether no goal runs or waits (every client has had its result sent)."""
        return self.queue.idle()

    def destroy_node(self) -> None:
        """Remove the temporary mesh directory, then destroy the node."""
        if self._own_mesh_dir:
            shutil.rmtree(self.mesh_dir, ignore_errors=True)
        super().destroy_node()

    # ------------------------------------------------------------ the goals
    def _check_goal(self, goal):
        """Every check that needs no model: the limits, then the converted sequence's values."""
        summary = lim.check_goal(goal, self.limits, self.catalogue, self.roots, self.sim)
        if summary.generate and summary.obj is not None and summary.obj.vertices is not None \
                and self.get_parameter("generator").value == "in_process":
            raise InvalidInput("a text goal on a mesh object needs the generator node "
                               "(parameter generator: action); the in-process generator "
                               "takes library objects", "object.mesh")
        seq = None
        if not summary.generate:
            seq = conv.msg_to_sequence(goal.sequence, "sequence")
            lim.check_sequence(seq)
        return summary, seq

    def on_goal(self, goal) -> GoalResponse:
        """Validate a goal and reserve its place, or reject it with a published reason."""
        try:
            self._check_goal(goal)
            self.queue.reserve()
        except HOIError as exc:
            self._reject(goal, exc.code, exc.message)
            return GoalResponse.REJECT
        except Exception:  # noqa: BLE001 - a bug in the checks must not take the node down
            self.get_logger().error("goal check failed:\n" + lim.clip(_traceback(), 4000))
            self._reject(goal, INTERNAL_ERROR, "internal error while checking the goal "
                         "(see the node log)")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _reject(self, goal, code: int, message: str) -> None:
        message = lim.clip(message)
        self.rejection_pub.publish(String(data=json.dumps(
            {"goal_id": goal_id(), "error_code": int(code), "error_message": message})))
        self.get_logger().warning(f"goal rejected [{ERROR_NAMES.get(code, code)}]: {message}")

    def on_accepted(self, handle) -> None:
        """Queue an accepted goal; start it when nothing runs (the examples' queue pattern)."""
        start = self.queue.accepted(handle)
        self._publish_status()
        if start is not None:
            start.execute()

    def on_cancel(self, handle) -> CancelResponse:
        """Accept every cancel; a waiting goal leaves the queue and ends at once."""
        if self.queue.remove(handle):
            self._canceled_waiting.add(id(handle))
            handle.execute()
            self._publish_status()
        return CancelResponse.ACCEPT

    def _cancel_check(self, handle, start_rss: float) -> Callable[[], None]:
        limit = self.limits.max_goal_memory_mb

        def check() -> None:
            if self._stopping.is_set():
                raise Canceled("the plan node is shutting down")
            if handle.is_cancel_requested:
                raise Canceled("canceled by the client")
            grown = rss_mb() - start_rss
            if start_rss and grown > limit:
                raise InvalidInput(f"the goal took {grown:.0f} MB, more than "
                                   f"max_goal_memory_mb ({limit:g})", "sequence")
        return check

    def on_execute(self, handle):
        """Run one goal (or end a canceled waiting one); then start the next in the queue."""
        if id(handle) in self._canceled_waiting:
            self._canceled_waiting.discard(id(handle))
            return self._end_waiting_canceled(handle)
        result = ExecuteHOI.Result()
        try:
            self._run(handle, result)
        except Canceled as exc:
            result.error_code, result.error_message = CANCELED, exc.message
        except HOIError as exc:
            result.error_code, result.error_message = exc.code, lim.clip(exc.message)
        except Exception:  # noqa: BLE001 - a node stays up on any bug
            self.get_logger().error("execute_hoi failed:\n" + lim.clip(_traceback(), 4000))
            result.error_code = INTERNAL_ERROR
            result.error_message = "internal error (see the node log)"
        finally:
            following = self.queue.finished(handle)
        self._finish(handle, result)
        trim_memory()
        self._publish_status()
        if following is not None:
            following.execute()
        return result

    def _end_waiting_canceled(self, handle):
        deadline = time.monotonic() + CANCEL_WAIT_S
        while not handle.is_cancel_requested and time.monotonic() < deadline:
            time.sleep(0.001)  # the cancel callback has returned; the CANCELING state follows
        result = ExecuteHOI.Result(error_code=CANCELED,
                                   error_message="canceled by the client before it started")
        self._finish(handle, result)
        return result

    def _finish(self, handle, result) -> None:
        code = result.error_code
        if code == SUCCESS:
            handle.succeed()
        elif code == CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        if code not in (SUCCESS, VERIFICATION_FAILED, CANCELED):
            self.get_logger().warning(f"execute_hoi [{ERROR_NAMES.get(code, code)}]: "
                                      f"{lim.clip(result.error_message)}")

    def _feedback(self, handle, check, attempt: int = 0) -> Callable[[str], None]:
        def stage(name: str, progress: float = 0.0) -> None:
            check()
            handle.publish_feedback(ExecuteHOI.Feedback(stage=name, progress=float(progress),
                                                        attempt=attempt))
        return stage

    def _run(self, handle, result) -> None:
        goal = handle.request
        if not goal.sequence.frames:  # a text goal; without a model this is its MODEL_ERROR
            self.generator.prepare()  # the model's one-time load is not this goal's memory
        check = self._cancel_check(handle, rss_mb())
        stage = self._feedback(handle, check)
        stage("parsing")
        summary, seq = self._check_goal(goal)  # parameters may have changed since acceptance
        if summary.hand_path:
            check_hand_file(self.roots, summary.hand_path)
        header = conv.header_or_default(goal.sequence.header if goal.sequence.frames else None,
                                        self.get_parameter("frame_id").value)
        header.stamp = self.get_clock().now().to_msg()
        if summary.generate:
            seq, outcome = self._sample_until_released(handle, goal, summary, check, header,
                                                       result)
        else:
            seq = self._prepare(goal, seq, summary)
            outcome = self._plan(seq, summary, check, stage)
        check()
        result.plan = conv.sequence_to_msg(seq, header.stamp, header.frame_id)
        if outcome.report is not None:  # none when no sample's grasps fit the object
            result.report = conv.report_to_msg(outcome.report, header)
            self.report_pub.publish(result.report)
        self.plan_pub.publish(result.plan)
        if outcome.error_code != SUCCESS:
            result.error_code, result.error_message = outcome.error_code, lim.clip(
                outcome.error_message)
            return
        released = self._release.accept(outcome.results)  # the gate's type, or TypeError
        result.wrist_poses = conv.wrist_poses_to_msgs(released, header)
        if goal.dry_run:
            result.trajectory = conv.trajectory_to_msg(released, header)
        else:
            stage("publishing", 1.0)
            result.subscribers = wait_for_subscribers(
                self._release.subscribers, self.get_parameter("publish_wait_s").value,
                self._stopping.is_set)
            if result.subscribers == 0:
                self.get_logger().warning("publishing a released plan on joint_trajectory "
                                          "with no subscriber matched")
            result.trajectory = self._release.publish(released, header)
            result.published = True
        result.error_code = SUCCESS

    def _plan(self, seq, summary: lim.GoalSummary, check, stage):
        rate = self.get_parameter("rate_hz").value or None
        screen = self.get_parameter("screen_unsupported_s").value if summary.generate else 0.0
        return self.runtime.plan(seq, summary.hand_path or summary.hand, summary.side,
                                 rate_hz=rate, cancel=check, on_stage=stage,
                                 check_candidate=lambda results: lim.check_plan_steps(
                                     results, self.limits, self.sim), screen_s=screen,
                                 report_only=self.get_parameter("report_only_replays").value)

    def _sample_until_released(self, handle, goal, summary: lim.GoalSummary, check, header,
                               result):
        """Draw up to ``max_samples`` sequences (seeds seed, seed + 1, ...) until one passes.

        Every attempt's report goes into ``result.attempts``; only a refusal by the gate
        draws again (an input or model error ends the goal at once). With
        ``prefetch_samples`` the next sample is asked for before this one is retargeted
        (:func:`~.generator_link.search_samples`).
        """
        samples = int(self.get_parameter("max_samples").value)
        candidates = self.get_parameter("candidates").value
        hands = generation_hands(self.get_parameter("hands").value, summary.side)

        def start(attempt: int) -> Pending:
            return self.generator.start(goal.text, goal.object, goal.seed + attempt, check,
                                        candidates, hands)

        def attempt_sample(attempt: int, seq):
            stage = self._feedback(handle, check, attempt)
            seq, outcome = self._try_sample(goal, seq, summary, check, stage)
            if outcome.report is not None:
                result.attempts.append(conv.report_to_msg(outcome.report, header))
            return seq, outcome

        def refused(attempt: int, outcome: PlanOutcome) -> None:
            self.get_logger().info(f"sample {attempt + 1} of {samples} refused: "
                                   f"{lim.clip(outcome.error_message, 300)}")

        def generating(attempt: int) -> None:
            self._feedback(handle, check, attempt)("generating", attempt / samples)

        seq, outcome = search_samples(start, attempt_sample, samples,
                                      self.get_parameter("prefetch_samples").value,
                                      generating, refused)
        if outcome.error_code == VERIFICATION_FAILED and samples > 1:
            outcome.error_message = (f"none of {samples} samples passed the gate; the last: "
                                     f"{outcome.error_message}")
        return seq, outcome

    def _try_sample(self, goal, seq, summary: lim.GoalSummary, check, stage):
        """Prepare and plan one sample: ``(sequence, outcome)``.

        Grasps that cannot fit the goal's object are a refusal like the gate's.
        """
        try:
            seq = self._prepare(goal, seq, summary)
        except ObjectMismatch as exc:  # refused like a gate refusal: draw again
            return seq, PlanOutcome(VERIFICATION_FAILED, exc.message)
        return seq, self._plan(seq, summary, check, stage)

    def _prepare(self, goal, seq, summary: lim.GoalSummary):
        """Bound the sequence, put the goal's object in, build it; return the sequence.

        A goal's object other than the sequence's (a library id or an inline mesh) gets
        the sequence's grasps re-fitted (``Runtime.use_object``); one they cannot fit
        raises ``ObjectMismatch`` (VERIFICATION_FAILED, "object mismatch: ...").
        """
        if summary.generate:  # a generated sequence meets the same limits as a given one
            lim.check_sequence(seq)
            if seq.num_frames > self.limits.max_frames:
                raise InvalidInput(f"generated {seq.num_frames} frames, more than max_frames "
                                   f"({self.limits.max_frames})", "text")
        spec = seq.meta.get("object_spec")
        if spec is not None:
            seq.meta["object_spec"] = lim.check_object_spec(
                spec, "sequence.object_spec_json", self.limits, self.catalogue, self.roots)
        wanted = self._goal_object_spec(seq, summary.obj)
        if wanted is not None:
            seq, report = self.runtime.use_object(seq, wanted)
            if report is not None:
                self.get_logger().info(lim.clip(report.summary(), 2000))
        spec = seq.meta.get("object_spec")
        if spec is not None:
            self._build_object(spec)
        return seq

    def _goal_object_spec(self, seq, obj) -> Optional[dict]:
        """Return the spec of the goal's object when it replaces the sequence's, else None."""
        from ..core import objects

        if obj is None:
            return None
        if obj.vertices is not None:
            path = write_mesh_file(obj.vertices, obj.triangles, self.mesh_dir)
            return {"kind": "mesh", "object_id": "mesh", "path": path, "scale": obj.scale}
        if obj.object_id == seq.object_id and obj.scale == 1.0:
            return None  # the sequence's own object (its variant's sizes kept)
        return objects.get_object(obj.object_id, scale=obj.scale).spec()

    @staticmethod
    def _build_object(spec: dict) -> None:
        """Build the object once, so a bad spec is an input error here, not in the gate."""
        from ..core import objects

        try:
            objects.object_from_spec(spec)
        except HOIError as exc:
            raise HOIError(lim.clip(exc.message), "sequence.object_spec_json",
                           exc.code) from None
        except (ValueError, TypeError, KeyError, OverflowError, ZeroDivisionError) as exc:
            raise InvalidInput(f"cannot build the object: {lim.clip(exc, 200)}",
                               "sequence.object_spec_json") from None


def _traceback() -> str:
    import traceback

    return traceback.format_exc()


def main(args=None) -> int:
    """Console script ``plan_node``."""
    return exit_process(run_node(PlanNode, "plan_node", args))


if __name__ == "__main__":
    sys.exit(main())
