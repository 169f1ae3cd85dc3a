"""``HOIClient``: talk to the plan node from Python (in the manner of nav2_simple_commander).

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
"""

from __future__ import annotations

import json
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Iterable, List, Optional

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node
from std_msgs.msg import String
from unique_identifier_msgs.msg import UUID

from hoigpt_msgs.action import ExecuteHOI
from hoigpt_msgs.srv import ListObjects, ListRobotHands

from .core.errors import ERROR_NAMES, SUCCESS
from .nodes.spin import SERVICE_QOS, latched_qos

STATUS_NAMES = {
    GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED",
    GoalStatus.STATUS_ABORTED: "ABORTED",
    GoalStatus.STATUS_CANCELED: "CANCELED",
    GoalStatus.STATUS_UNKNOWN: "UNKNOWN",
}
NO_CODE = -1  # error_code of a result that never came (timeout, no reason received)
REJECTION_WAIT_S = 1.0  # how long a rejected goal waits for its reason


@dataclass
class HOIResult:
    """The answer to one goal.

    ``status``: ``SUCCEEDED``, ``ABORTED``, ``CANCELED`` (the action's terminal states),
    ``REJECTED`` (the goal callback refused it; ``error_code`` / ``error_message`` are
    the node's reason), ``TIMEOUT`` (no answer within the time given) or ``UNKNOWN``.
    ``result`` is the ``ExecuteHOI.Result`` message when one came.
    """

    status: str
    error_code: int
    error_message: str
    result: Any = None
    answer_s: float = 0.0  # seconds from sending to the final answer
    stages: List[str] = field(default_factory=list)  # feedback stages, in order

    @property
    def ok(self) -> bool:
        """SUCCEEDED with error code SUCCESS."""
        return self.status == "SUCCEEDED" and self.error_code == SUCCESS

    @property
    def accepted(self) -> bool:
        """Whether the node accepted the goal (a terminal state came back)."""
        return self.status in ("SUCCEEDED", "ABORTED", "CANCELED", "UNKNOWN")

    @property
    def code_name(self) -> str:
        """The error code's name (``INVALID_INPUT``...), ``NONE`` when no code came."""
        return ERROR_NAMES.get(self.error_code, "NONE" if self.error_code == NO_CODE
                               else str(self.error_code))

    @property
    def published(self) -> bool:
        """Whether the node published the trajectory."""
        return bool(self.result is not None and self.result.published)

    @property
    def report(self) -> Any:
        """The ``VerificationReport`` message (None without a result)."""
        return None if self.result is None else self.result.report


class HOIGoal:
    """A goal in flight: send time, goal handle, result (see :meth:`HOIClient.send`)."""

    def __init__(self, goal: Any, sent_at: float, send_future: Any) -> None:
        self.goal = goal
        self.sent_at = sent_at
        self.send_future = send_future
        self.handle: Any = None
        self.result_future: Any = None
        self.answer: Optional[HOIResult] = None
        self.stages: List[str] = []
        self.response_s: Optional[float] = None  # goal response latency
        self.rejected_at: Optional[float] = None
        self.goal_id = ""  # the UUID sent with the goal (hex)

    @property
    def done(self) -> bool:
        """Whether the final answer is in."""
        return self.answer is not None


class HOIClient:
    """A client of one plan node (``execute_hoi`` and its services, ``status``)."""

    def __init__(self, node: Optional[Node] = None, executor: Any = None, *,
                 namespace: str = "", context: Any = None, name: str = "hoi_client",
                 action_name: str = "execute_hoi") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._owns_node = node is None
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
        self._rejections: "OrderedDict[str, dict]" = OrderedDict()
        self._subscriptions = [
            self.node.create_subscription(String, "status", self._on_status, latched_qos()),
            self.node.create_subscription(String, "goal_rejections", self._on_rejection, 100)]

    # ------------------------------------------------------------ plumbing
    def _on_status(self, msg: String) -> None:
        try:
            self.status = json.loads(msg.data)
        except ValueError:
            self.status = {"state": "unreadable"}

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
        if self._owns_node:
            self.node.destroy_node()
            return
        for client in self._services.values():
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
        flight: Optional[HOIGoal] = None

        def on_feedback(msg: Any) -> None:
            flight.stages.append(msg.feedback.stage)
            if feedback_callback is not None:
                feedback_callback(msg.feedback)

        goal_uuid = UUID(uuid=list(uuid.uuid4().bytes))
        flight = HOIGoal(goal, time.monotonic(), self.action.send_goal_async(
            goal, feedback_callback=on_feedback, goal_uuid=goal_uuid))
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
                flight.answer = HOIResult("REJECTED", int(reason["error_code"]),
                                          str(reason["error_message"]), None,
                                          now - flight.sent_at, list(flight.stages))
        elif flight.result_future is not None and flight.result_future.done():
            wrapped = flight.result_future.result()
            res = wrapped.result
            flight.answer = HOIResult(STATUS_NAMES.get(wrapped.status, str(wrapped.status)),
                                      int(res.error_code), res.error_message, res,
                                      now - flight.sent_at, list(flight.stages))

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
                flight.answer = HOIResult("TIMEOUT", NO_CODE, f"no answer within {timeout:g} s",
                                          None, time.monotonic() - flight.sent_at,
                                          list(flight.stages))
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


__all__ = ["HOIClient", "HOIGoal", "HOIResult", "NO_CODE"]
