"""``HOIClient``: talk to the HOIGPT nodes from Python (in the manner of nav2_simple_commander).

    import rclpy
    from hoigpt_ros.client import HOIClient

    rclpy.init()
    client = HOIClient()
    client.wait_until_ready(timeout=60.0)
    result = client.execute(sequence=seq, robot_hand="allegro", dry_run=True,
                            feedback_callback=lambda fb: print(fb.stage))
    if result.ok: ...                 # SUCCEEDED with error_code SUCCESS
    print(result.status, result.code_name, result.error_message)
    client.close(); rclpy.shutdown()

Goals can also be sent without waiting (:meth:`HOIClient.send`, then
:meth:`HOIClient.wait`), canceled (:meth:`HOIClient.cancel`, which returns how long the
answer took), and the catalogue listed (:meth:`HOIClient.list_objects`,
:meth:`HOIClient.list_robot_hands`). A goal the node rejects comes back as a result
with status ``REJECTED`` and the node's reason (code and message, from the
``goal_rejections`` topic). The client spins its own executor in the calling thread;
use one client from one thread.

The generator node (``hoigpt_generator``) is reached through the same client:

    client.wait_for_generator(timeout=60.0)
    made = client.generate("pick up the mug with the right hand", object_id="mug",
                           duration=2.0, feedback_callback=lambda fb: print(
                               fb.tokens_generated, fb.tokens_total))
    if made.ok: seqs = made.core_sequences()     # hoigpt_ros.core HOISequence objects
    done = client.complete(seqs[0], mode="predict")            # CompleteResult
    text = client.caption(seqs[0])                             # CaptionResult
    print(text.ok, text.caption)

:meth:`HOIClient.send_generate` / :meth:`HOIClient.send_complete` send without waiting
(then :meth:`HOIClient.wait`, :meth:`HOIClient.cancel`), as :meth:`HOIClient.send`.
"""

from __future__ import annotations

import json
import time
import uuid
from collections import OrderedDict
from typing import Any, Callable, Dict, Iterable, List, Optional

from rclpy.action import ActionClient
from rclpy.node import Node
from std_msgs.msg import String
from unique_identifier_msgs.msg import UUID

from hoigpt_msgs.action import CompleteHOI, ExecuteHOI, GenerateHOI
from hoigpt_msgs.srv import CaptionHOI, ListObjects, ListRobotHands

# The answers' classes, re-exported: ``from hoigpt_ros.client import HOIResult``.
from .client_results import (NO_CODE, STATUS_NAMES, CaptionResult, CompleteResult,
                             GenerateResult, HOIGoal, HOIResult)
from .nodes.spin import SERVICE_QOS, latched_qos

REJECTION_WAIT_S = 1.0  # how long a rejected goal waits for its reason
PLANNER_NODE = "hoigpt_plan"  # the plan node's name: whose status ``status`` holds
STATUS_DEPTH = 20  # latched status messages kept: one per node of a bring-up, and spare
GENERATOR_NODE = "hoigpt_generator"  # the generator's node name (its status says it)
COMPLETION_MODES = {"predict": CompleteHOI.Goal.MODE_PREDICT,
                    "interpolate": CompleteHOI.Goal.MODE_INTERPOLATE,
                    "hands": CompleteHOI.Goal.MODE_HANDS_FROM_OBJECT}


class HOIClient:
    """A client of the plan node (``execute_hoi``, its services, ``status``) and the generator.

    The generator's actions and service (``generate_hoi``, ``complete_hoi``,
    ``caption_hoi``) are made on first use, so a plan-node client creates none.
    """

    def __init__(self, node: Optional[Node] = None, executor: Any = None, *,
                 namespace: str = "", context: Any = None, name: str = "hoi_client",
                 action_name: str = "execute_hoi", planner_node: str = PLANNER_NODE) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._owns_node = node is None
        self.planner_node = planner_node
        self.node = node or rclpy.create_node(name, namespace=namespace, context=context)
        if executor is None:
            executor = SingleThreadedExecutor(context=self.node.context)
            executor.add_node(self.node)
        self.executor = executor
        self.action = ActionClient(self.node, ExecuteHOI, action_name,
                                   goal_service_qos_profile=SERVICE_QOS,
                                   result_service_qos_profile=SERVICE_QOS,
                                   cancel_service_qos_profile=SERVICE_QOS)
        self._services = {ListObjects: self.node.create_client(ListObjects, "list_objects"),
                          ListRobotHands: self.node.create_client(ListRobotHands,
                                                                  "list_robot_hands")}
        self.status: Dict[str, Any] = {}
        self.statuses: Dict[str, Dict[str, Any]] = {}  # node name -> its latest status
        self._generator: Dict[str, Any] = {}  # the generator's clients, made on first use
        self._rejections: "OrderedDict[str, dict]" = OrderedDict()
        self._subscriptions = [
            self.node.create_subscription(String, "status", self._on_status,
                                          latched_qos(STATUS_DEPTH)),
            self.node.create_subscription(String, "goal_rejections", self._on_rejection, 100)]

    # ------------------------------------------------------------ plumbing
    def _on_status(self, msg: String) -> None:
        # Every node of a bring-up announces itself on the same relative ``status`` topic;
        # ``status`` is the planner's (or a node's that does not say its name).
        try:
            data = json.loads(msg.data)
        except ValueError:
            data = {"state": "unreadable"}
        if not isinstance(data, dict):
            return
        name = str(data.get("node", ""))
        self.statuses[name] = data
        if name.rsplit("/", 1)[-1] in ("", self.planner_node):
            self.status = data

    def _on_rejection(self, msg: String) -> None:
        try:
            data = json.loads(msg.data)
        except ValueError:
            return
        self._rejections[str(data.get("goal_id", ""))] = data
        while len(self._rejections) > 1000:
            self._rejections.popitem(last=False)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin this client's executor until ``predicate()`` or ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(0.05, left))
        return True

    def close(self) -> None:
        """Destroy what this client made (its node too, when it made it)."""
        self.action.destroy()
        for name in ("generate_hoi", "complete_hoi"):
            if name in self._generator:
                self._generator[name].destroy()
        if self._owns_node:
            self.node.destroy_node()
            return
        for client in list(self._services.values()) + [
                self._generator[k] for k in ("caption_hoi",) if k in self._generator]:
            self.node.destroy_client(client)
        for subscription in self._subscriptions:
            self.node.destroy_subscription(subscription)

    # ----------------------------------------------------------- readiness
    @property
    def state(self) -> str:
        """Return what the node last announced ('' before any status arrived)."""
        return str(self.status.get("state", ""))

    def wait_until_ready(self, timeout: float = 60.0, require_status: bool = True) -> bool:
        """Wait until the node says ``ready`` and its action server and services answer.

        ``require_status=False`` skips the status topic (a node without one).
        """
        def ready() -> bool:
            return ((not require_status or self.state == "ready")
                    and self.action.server_is_ready()
                    and all(c.service_is_ready() for c in self._services.values()))
        return self.spin_until(ready, timeout)

    # ------------------------------------------------------------- goals
    @staticmethod
    def make_goal(sequence: Any = None, **fields: Any) -> Any:
        """Build an ``ExecuteHOI.Goal``; ``sequence``: a core ``HOISequence`` or a message."""
        goal = ExecuteHOI.Goal()
        if sequence is not None:
            if not hasattr(sequence, "frames"):
                from .nodes.conversions import sequence_to_msg

                sequence = sequence_to_msg(sequence)
            goal.sequence = sequence
        for key, value in fields.items():
            if key == "object_id":
                goal.object.object_id = value
            else:
                setattr(goal, key, value)
        return goal

    def send(self, goal: Any = None, feedback_callback: Optional[Callable[[Any], None]] = None,
             **fields: Any) -> HOIGoal:
        """Send a goal without waiting; returns the :class:`HOIGoal` to :meth:`wait` on."""
        if goal is None:
            goal = self.make_goal(**fields)
        return self._send(self.action, goal, feedback_callback, HOIResult)

    def _send(self, action: ActionClient, goal: Any,
              feedback_callback: Optional[Callable[[Any], None]], result_type: type) -> HOIGoal:
        flight: Optional[HOIGoal] = None

        def on_feedback(msg: Any) -> None:
            flight.feedback = msg.feedback
            if not flight.stages or flight.stages[-1] != msg.feedback.stage \
                    or action is self.action:  # token feedback repeats its stage
                flight.stages.append(msg.feedback.stage)
            if feedback_callback is not None:
                feedback_callback(msg.feedback)

        goal_uuid = UUID(uuid=list(uuid.uuid4().bytes))
        flight = HOIGoal(goal, time.monotonic(), action.send_goal_async(
            goal, feedback_callback=on_feedback, goal_uuid=goal_uuid), result_type)
        flight.goal_id = bytes(goal_uuid.uuid).hex()
        return flight

    def _advance(self, flight: HOIGoal) -> None:
        """Move a goal along: response -> result request -> answer (never blocks)."""
        if flight.done:
            return
        now = time.monotonic()
        if flight.handle is None and flight.send_future.done():
            flight.handle = flight.send_future.result()
            flight.response_s = now - flight.sent_at
            if flight.handle.accepted:
                flight.result_future = flight.handle.get_result_async()
            else:
                flight.rejected_at = now
        if flight.rejected_at is not None:
            reason = self._rejections.get(flight.goal_id)
            if reason is not None or now - flight.rejected_at > REJECTION_WAIT_S:
                reason = reason or {"error_code": NO_CODE, "error_message":
                                    "rejected (no reason received)"}
                flight.answer = flight.result_type(
                    "REJECTED", int(reason["error_code"]), str(reason["error_message"]),
                    None, now - flight.sent_at, list(flight.stages))
        elif flight.result_future is not None and flight.result_future.done():
            wrapped = flight.result_future.result()
            res = wrapped.result
            flight.answer = flight.result_type(
                STATUS_NAMES.get(wrapped.status, str(wrapped.status)), int(res.error_code),
                res.error_message, res, now - flight.sent_at, list(flight.stages))

    def wait(self, flights: Iterable[HOIGoal], timeout: float = 120.0) -> List[HOIResult]:
        """Spin until every goal has its answer (or ``timeout``); answers in the same order."""
        flights = list(flights)

        def all_done() -> bool:
            for flight in flights:
                self._advance(flight)
            return all(f.done for f in flights)

        self.spin_until(all_done, timeout)
        for flight in flights:
            if not flight.done:
                flight.answer = flight.result_type(
                    "TIMEOUT", NO_CODE, f"no answer within {timeout:g} s", None,
                    time.monotonic() - flight.sent_at, list(flight.stages))
        return [f.answer for f in flights]

    def execute(self, goal: Any = None,
                feedback_callback: Optional[Callable[[Any], None]] = None,
                timeout: float = 120.0, **fields: Any) -> HOIResult:
        """Send a goal (a message, or :meth:`make_goal` fields) and wait for its answer."""
        return self.wait([self.send(goal, feedback_callback, **fields)], timeout)[0]

    def cancel(self, flight: HOIGoal, timeout: float = 5.0) -> Optional[float]:
        """Cancel a goal; returns the seconds until the node's answer (None: no answer).

        A goal whose response has not come yet is waited for first (up to ``timeout``).
        """
        if not self.spin_until(lambda: (self._advance(flight), flight.handle is not None
                                        or flight.done)[1], timeout):
            return None
        if flight.handle is None or not flight.handle.accepted:
            return None
        start = time.monotonic()
        future = flight.handle.cancel_goal_async()
        if not self.spin_until(future.done, timeout):
            return None
        return time.monotonic() - start

    # ----------------------------------------------------------- services
    def _call(self, srv_type: Any, timeout: float) -> Any:
        client = self._services[srv_type]
        if not self.spin_until(client.service_is_ready, timeout):
            raise TimeoutError(f"{client.srv_name} is not available")
        future = client.call_async(srv_type.Request())
        if not self.spin_until(future.done, timeout):
            raise TimeoutError(f"{client.srv_name} did not answer within {timeout:g} s")
        return future.result()

    def list_objects(self, timeout: float = 10.0) -> list:
        """Return the library objects the node knows (``hoigpt_msgs/ObjectInfo``)."""
        return list(self._call(ListObjects, timeout).objects)

    def list_robot_hands(self, timeout: float = 10.0) -> list:
        """Return the robot hands the node knows (``hoigpt_msgs/RobotHandInfo``)."""
        return list(self._call(ListRobotHands, timeout).hands)

    # ---------------------------------------------------------- generator
    def _generator_client(self, name: str) -> Any:
        """Return the generator's action or service client ``name`` (made on first use)."""
        if name not in self._generator:
            if name == "caption_hoi":
                made = self.node.create_client(CaptionHOI, name, qos_profile=SERVICE_QOS)
            else:
                made = ActionClient(self.node, GenerateHOI if name == "generate_hoi"
                                    else CompleteHOI, name,
                                    goal_service_qos_profile=SERVICE_QOS,
                                    result_service_qos_profile=SERVICE_QOS,
                                    cancel_service_qos_profile=SERVICE_QOS)
            self._generator[name] = made
        return self._generator[name]

    def wait_for_generator(self, timeout: float = 60.0, node: str = GENERATOR_NODE) -> bool:
        """Wait until the generator node ``node`` says ``ready`` and its interfaces answer."""
        actions = [self._generator_client(n) for n in ("generate_hoi", "complete_hoi")]
        caption = self._generator_client("caption_hoi")

        def ready() -> bool:
            said = any(name.rsplit("/", 1)[-1] == node and s.get("state") == "ready"
                       for name, s in self.statuses.items())
            return (said and all(a.server_is_ready() for a in actions)
                    and caption.service_is_ready())
        return self.spin_until(ready, timeout)

    @staticmethod
    def mesh_msg(vertices: Any, triangles: Any) -> Any:
        """``shape_msgs/Mesh`` of (V, 3) vertices (m) and (F, 3) vertex indices."""
        from geometry_msgs.msg import Point
        from shape_msgs.msg import Mesh, MeshTriangle

        mesh = Mesh()
        mesh.vertices = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices]
        mesh.triangles = [MeshTriangle(vertex_indices=[int(i) for i in t]) for t in triangles]
        return mesh

    @staticmethod
    def make_generate_goal(text: str = "", object_id: str = "", mesh: Any = None,
                           **fields: Any) -> Any:
        """Build a ``GenerateHOI.Goal``; ``mesh``: a ``shape_msgs/Mesh`` or (V, F) arrays."""
        goal = GenerateHOI.Goal(text=text)
        goal.object.object_id = object_id
        if mesh is not None:
            goal.object.mesh = mesh if hasattr(mesh, "triangles") \
                else HOIClient.mesh_msg(*mesh)
        for key, value in fields.items():
            if key == "scale":
                goal.object.scale = float(value)
            else:
                setattr(goal, key, value)
        return goal

    def send_generate(self, text: str = "", object_id: str = "", goal: Any = None,
                      feedback_callback: Optional[Callable[[Any], None]] = None,
                      **fields: Any) -> HOIGoal:
        """Send a ``generate_hoi`` goal without waiting (fields: :meth:`make_generate_goal`)."""
        goal = goal if goal is not None else self.make_generate_goal(text, object_id,
                                                                     **fields)
        return self._send(self._generator_client("generate_hoi"), goal, feedback_callback,
                          GenerateResult)

    def generate(self, text: str = "", object_id: str = "", goal: Any = None,
                 feedback_callback: Optional[Callable[[Any], None]] = None,
                 timeout: float = 120.0, **fields: Any) -> GenerateResult:
        """Generate HOI sequences from text and wait (``duration``, ``num_samples``, ...)."""
        return self.wait([self.send_generate(text, object_id, goal, feedback_callback,
                                             **fields)], timeout)[0]

    @staticmethod
    def make_complete_goal(partial: Any, mode: str = "predict", **fields: Any) -> Any:
        """Build a ``CompleteHOI.Goal``; ``partial``: a core ``HOISequence`` or a message."""
        if mode not in COMPLETION_MODES:
            raise ValueError(f"mode must be one of {', '.join(COMPLETION_MODES)}, got {mode!r}")
        if not hasattr(partial, "frames"):
            from .nodes.conversions import sequence_to_msg

            partial = sequence_to_msg(partial)
        goal = CompleteHOI.Goal(partial=partial, mode=COMPLETION_MODES[mode])
        for key, value in fields.items():
            setattr(goal, key, value)
        return goal

    def send_complete(self, partial: Any = None, mode: str = "predict", goal: Any = None,
                      feedback_callback: Optional[Callable[[Any], None]] = None,
                      **fields: Any) -> HOIGoal:
        """Send a ``complete_hoi`` goal without waiting (``text``, ``seed``, ``duration``)."""
        goal = goal if goal is not None else self.make_complete_goal(partial, mode, **fields)
        return self._send(self._generator_client("complete_hoi"), goal, feedback_callback,
                          CompleteResult)

    def complete(self, partial: Any = None, mode: str = "predict", goal: Any = None,
                 feedback_callback: Optional[Callable[[Any], None]] = None,
                 timeout: float = 120.0, **fields: Any) -> CompleteResult:
        """Complete a sequence (``predict``, ``interpolate`` or ``hands``) and wait."""
        return self.wait([self.send_complete(partial, mode, goal, feedback_callback,
                                             **fields)], timeout)[0]

    def caption(self, sequence: Any = None, request: Any = None, timeout: float = 60.0,
                **fields: Any) -> CaptionResult:
        """Caption a sequence (core ``HOISequence`` or message) through ``caption_hoi``."""
        client = self._generator_client("caption_hoi")
        if request is None:
            if not hasattr(sequence, "frames"):
                from .nodes.conversions import sequence_to_msg

                sequence = sequence_to_msg(sequence)
            request = CaptionHOI.Request(sequence=sequence, **fields)
        start = time.monotonic()
        if not self.spin_until(client.service_is_ready, timeout):
            return CaptionResult("UNAVAILABLE", NO_CODE, f"{client.srv_name} is not available")
        future = client.call_async(request)
        if not self.spin_until(future.done, max(0.0, timeout - (time.monotonic() - start))):
            return CaptionResult("TIMEOUT", NO_CODE, f"no answer within {timeout:g} s",
                                 answer_s=time.monotonic() - start)
        answer = future.result()
        return CaptionResult("SUCCEEDED", int(answer.error_code), answer.error_message,
                             list(answer.captions), time.monotonic() - start)


__all__ = ["HOIClient", "HOIGoal", "HOIResult", "GenerateResult", "CompleteResult",
           "CaptionResult", "NO_CODE"]
