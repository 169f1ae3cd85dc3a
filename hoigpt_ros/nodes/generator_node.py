"""The generator node: language <-> HOI over ROS 2, thin over :class:`Runtime`.

Interfaces (relative names):
  * action ``generate_hoi`` (hoigpt_msgs/GenerateHOI): text + object (a library id or an
    inline mesh) -> ``num_samples`` sequences. Feedback streams the tokens
    (``tokens_generated`` over all samples, ``tokens_total`` the expected total, 0 when
    the model decides the length, ``sample_index`` of the latest token, ``stage``
    ``language_model`` then ``publishing``), at most every ``feedback_period_s``;
  * action ``complete_hoi`` (hoigpt_msgs/CompleteHOI): predict, interpolate or hands
    from the object; the result keeps the partial sequence's length (stages
    ``language_model``, ``publishing``);
  * service ``caption_hoi`` (hoigpt_msgs/CaptionHOI): greedy caption (one caption: the
    runtime decodes captions greedily only); ``list_objects`` (hoigpt_msgs/ListObjects);
  * ``goal_rejections`` (std_msgs/String, JSON ``{goal_id, error_code, error_message}``)
    and ``status`` (std_msgs/String, JSON, latched: ``starting`` -> ``ready`` ->
    ``shutting_down``), as the plan node's;
  * topics ``hoi_sequence`` (hoigpt_msgs/HOISequence, every result sequence) and
    ``hoi_markers`` (visualization_msgs/MarkerArray, :mod:`.markers`), latched, in the
    ``frame_id`` parameter's frame (REP 103).

Both actions share the plan node's semantics: every goal is checked in its goal callback
(:mod:`.generator_limits`; a bad one is rejected with the reason on ``goal_rejections``),
accepted goals of either action run one at a time in arrival order (:mod:`.goal_queue`,
``queue_length``, QUEUE_FULL beyond), a cancel is honoured between tokens and a
canceled goal never ends SUCCEEDED; on SIGINT / SIGTERM the running and waiting goals
end CANCELED ("shutting down") and their clients get the result before the node exits.
The language model is used by one request at a time (a caption waits for a running
goal). An inline mesh is written as PLY under ``mesh_dir``, one of the file roots, so a
result's ``object_spec_json`` names a file the node (and ``allowed_dirs`` peers) may
open again. Parameters: :data:`.generator_limits.PARAMETERS` and
``config/generator_node.yaml``.
"""

from __future__ import annotations

import json
import shutil
import sys
import threading
import time
import traceback
from dataclasses import replace
from functools import partial
from typing import Any, Callable, List, Optional

from rclpy.action import CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from hoigpt_msgs.action import CompleteHOI, GenerateHOI
from hoigpt_msgs.msg import HOISequence as HOISequenceMsg
from hoigpt_msgs.msg import ObjectInfo
from hoigpt_msgs.srv import CaptionHOI, ListObjects

from ..core.errors import (CANCELED, ERROR_NAMES, INTERNAL_ERROR, SUCCESS, Canceled,
                           HOIError, InvalidInput)
from ..runtime.facade import Runtime
from . import conversions as conv
from . import generator_limits as gl
from . import limits as lim
from . import markers
from .action_server import (CANCEL_WAIT_S, RESULT_TIMEOUT_S, GoalIdActionServer, goal_id,
                            rss_mb, share_dirs, trim_memory)
from .file_roots import FileRoots, make_mesh_dir, write_mesh_file
from .goal_queue import GoalQueue
from .spin import (SERVICE_QOS, StatusPublisher, declare_parameters, exit_process, latched_qos,
                   run_node)

NODE_NAME = "hoigpt_generator"
WARMUP_TEXT = "pick up the box with the right hand"
WARMUP_S = 0.2  # the warm-up generation's length


def _log_bug(node: Node, what: str) -> str:
    """Log the exception being handled with its traceback; return the client's message."""
    node.get_logger().error(f"{what} failed:\n" + lim.clip(traceback.format_exc(), 4000))
    return f"internal error in {what} (see the node log)"


class QueuedActions:
    """The plan node's action semantics for several actions sharing one :class:`GoalQueue`.

    ``serve`` makes an action server whose goal callback runs ``check(goal)`` (an
    :class:`HOIError` rejects the goal with its reason on ``goal_rejections``) and whose
    execution runs ``run(handle, result, stop)``; ``stop()`` raises :class:`Canceled`
    when the client canceled or the node shuts down.
    """

    def __init__(self, node: Node, queue: GoalQueue, on_change: Callable[[], None]) -> None:
        self.node, self.queue, self._on_change = node, queue, on_change
        self.stopping = threading.Event()
        self._canceled_waiting: set = set()
        self._rejections = node.create_publisher(String, "goal_rejections", 100)
        # One group for every action's goal callback: requests are checked in arrival order.
        self._group = MutuallyExclusiveCallbackGroup()

    def serve(self, action_type: Any, name: str, check: Callable[[Any], Any],
              run: Callable[[Any, Any, "StopCheck"], None]) -> Any:
        """Create the action server ``name`` of ``action_type``."""
        return GoalIdActionServer(
            self.node, action_type, name, callback_group=self._group,
            execute_callback=partial(self._execute, action_type, name, run),
            goal_callback=partial(self._on_goal, name, check),
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel,
            goal_service_qos_profile=SERVICE_QOS, result_service_qos_profile=SERVICE_QOS,
            cancel_service_qos_profile=SERVICE_QOS, result_timeout=RESULT_TIMEOUT_S)

    def _on_goal(self, name: str, check: Callable[[Any], Any], goal: Any) -> GoalResponse:
        try:
            check(goal)
            self.queue.reserve()
            return GoalResponse.ACCEPT
        except HOIError as exc:
            self.reject(name, exc.code, exc.message)
        except Exception:  # noqa: BLE001 - a bug in the checks must not take the node down
            self.reject(name, INTERNAL_ERROR, _log_bug(self.node, f"{name} goal check"))
        return GoalResponse.REJECT

    def reject(self, name: str, code: int, message: str) -> None:
        """Publish why the goal being checked was rejected."""
        text = lim.clip(message)
        self._rejections.publish(String(data=json.dumps(
            {"goal_id": goal_id(), "error_code": int(code), "error_message": text})))
        self.node.get_logger().warning(f"{name} goal rejected "
                                       f"[{ERROR_NAMES.get(code, code)}]: {text}")

    def _on_accepted(self, handle: Any) -> None:
        first = self.queue.accepted(handle)
        self._on_change()
        if first is not None:
            first.execute()

    def _on_cancel(self, handle: Any) -> CancelResponse:
        if self.queue.remove(handle):  # waiting: it ends now, without running
            self._canceled_waiting.add(id(handle))
            handle.execute()
            self._on_change()
        return CancelResponse.ACCEPT

    def _execute(self, action_type: Any, name: str, run: Callable, handle: Any) -> Any:
        result = action_type.Result()
        if id(handle) in self._canceled_waiting:
            self._canceled_waiting.discard(id(handle))
            deadline = time.monotonic() + CANCEL_WAIT_S
            while not handle.is_cancel_requested and time.monotonic() < deadline:
                time.sleep(0.001)  # the cancel callback returned; CANCELING follows
            result.error_code, result.error_message = CANCELED, "canceled before it started"
            self._end(handle, result, name)
            return result
        try:
            run(handle, result, StopCheck(handle, self.stopping))
        except Canceled as exc:
            result.error_code, result.error_message = CANCELED, exc.message
        except HOIError as exc:
            result.error_code, result.error_message = exc.code, lim.clip(exc.message)
        except Exception:  # noqa: BLE001 - a node stays up on any bug
            result.error_code, result.error_message = INTERNAL_ERROR, _log_bug(self.node, name)
        finally:
            following = self.queue.finished(handle)
        self._end(handle, result, name)
        trim_memory()
        self._on_change()
        if following is not None:
            following.execute()
        return result

    def _end(self, handle: Any, result: Any, name: str) -> None:
        if result.error_code == SUCCESS:
            handle.succeed()
        elif result.error_code == CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
            if result.error_code != CANCELED:
                self.node.get_logger().warning(
                    f"{name} [{ERROR_NAMES.get(result.error_code, result.error_code)}]: "
                    f"{lim.clip(result.error_message)}")


class StopCheck:
    """Called, raises :class:`Canceled` once the client canceled or the node shuts down."""

    def __init__(self, handle: Any, stopping: threading.Event) -> None:
        self.handle, self.stopping = handle, stopping

    def stopped(self) -> bool:
        """Whether the goal should stop (the runtime's ``should_stop`` predicate)."""
        return self.stopping.is_set() or self.handle.is_cancel_requested

    def __call__(self) -> None:
        """Raise :class:`Canceled` when the goal should stop."""
        if self.stopping.is_set():
            raise Canceled(f"{NODE_NAME} is shutting down")
        if self.handle.is_cancel_requested:
            raise Canceled("canceled by the client")


class TokenFeedback:
    """``GenerateHOI`` feedback from the runtime's per-token callback (rate-limited)."""

    def __init__(self, handle: Any, total: int, period_s: float) -> None:
        self.handle, self.total, self.period_s = handle, int(total), float(period_s)
        self.count = 0
        self._last = 0.0

    def token(self, sample: int, token_id: int) -> None:  # noqa: ARG002 - callback signature
        """Count one token; publish when ``period_s`` has passed since the last message."""
        self.count += 1
        now = time.monotonic()
        if now - self._last >= self.period_s:
            self.publish("language_model", sample)

    def publish(self, stage: str, sample: int = 0) -> None:
        """Publish the counts now."""
        self._last = time.monotonic()
        self.handle.publish_feedback(GenerateHOI.Feedback(
            tokens_generated=self.count, tokens_total=max(self.total, self.count),
            sample_index=int(sample), stage=stage))


class GeneratorNode(Node):
    """Thin ROS wiring around :class:`Runtime`'s language capabilities (see the module)."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **node_options)
        values = declare_parameters(self, gl.PARAMETERS)
        self.status = StatusPublisher(self)
        self.status.publish("starting", node=self.get_fully_qualified_name())
        self.limits = gl.GeneratorLimits.from_values(values)
        self.mesh_dir, self._own_mesh_dir = make_mesh_dir(values["mesh_dir"])
        self.roots = FileRoots.from_dirs(share_dirs() + [self.mesh_dir]
                                         + lim.dirs_value(values["allowed_dirs"]),
                                         self.limits.max_file_bytes)
        self.runtime = Runtime(values["model_dir"] or None,
                               language_backend=values["language_backend"])
        self._lm_lock = threading.Lock()  # the language runtime is not thread-safe
        self._load_model(bool(values["warmup"]))
        self.catalogue = lim.Catalogue((), tuple(o.id for o in self.runtime.list_objects()))
        self._objects = [self._object_info(o) for o in self.runtime.list_objects()]
        self.queue = GoalQueue(int(values["queue_length"]), NODE_NAME, NODE_NAME)
        self.actions = QueuedActions(self, self.queue, self._publish_status)
        latched = latched_qos(10)
        self.sequence_pub = self.create_publisher(HOISequenceMsg, "hoi_sequence", latched)
        self.marker_pub = self.create_publisher(MarkerArray, "hoi_markers", latched_qos())
        services = MutuallyExclusiveCallbackGroup()  # never waits for a goal check
        self.create_service(ListObjects, "list_objects", self.on_list_objects,
                            callback_group=services)
        self.create_service(CaptionHOI, "caption_hoi", self.on_caption,
                            callback_group=MutuallyExclusiveCallbackGroup(),
                            qos_profile=SERVICE_QOS)
        self.generate_server = self.actions.serve(GenerateHOI, "generate_hoi",
                                                  self._check_generate, self._run_generate)
        self.complete_server = self.actions.serve(CompleteHOI, "complete_hoi",
                                                  self._check_complete, self._run_complete)
        self._publish_status("ready", queue_length=self.queue.capacity,
                             limits=self.limits.shown(), model_dir=self.runtime.model_dir,
                             backend=self.runtime.language().backend)
        self.get_logger().info(f"ready (model_dir={self.runtime.model_dir}, queue_length="
                               f"{self.queue.capacity})")

    # ------------------------------------------------------------- start-up
    def _load_model(self, warmup: bool) -> None:
        """Load the language model (and with ``warmup`` its text encoder) before ``ready``."""
        language = self.runtime.language()  # MODEL_ERROR without one: exits with status 2
        window = language.cfg.max_steps * language.frames_per_step
        self.limits = replace(self.limits, max_complete_frames=window)
        if warmup:
            self.runtime.generate(WARMUP_TEXT, object_id="box", duration=WARMUP_S)

    @staticmethod
    def _object_info(obj: Any) -> ObjectInfo:
        lo, hi = (v for v in obj.bounding_box(0.0))
        info = ObjectInfo(object_id=obj.id, name=obj.name, category=obj.category,
                          articulated=bool(obj.articulated),
                          articulation_min=float(obj.articulation_range[0]),
                          articulation_max=float(obj.articulation_range[1]))
        info.size.x, info.size.y, info.size.z = (float(v) for v in hi - lo)
        return info

    # --------------------------------------------------------------- status
    def _publish_status(self, state: Optional[str] = None, **fields: Any) -> None:
        running, queued = self.queue.counts()
        self.status.publish(state, running=running, queued=queued, rss_mb=rss_mb(), **fields)

    def begin_shutdown(self) -> None:
        """SIGINT / SIGTERM: refuse new goals, cancel the running and the waiting ones."""
        self.actions.stopping.set()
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

    # ------------------------------------------------------------- services
    def on_list_objects(self, request: Any, response: Any) -> Any:
        """Answer ``list_objects`` from the catalogue built at start."""
        response.objects = list(self._objects)
        return response

    def on_caption(self, request: Any, response: Any) -> Any:
        """Answer ``caption_hoi``: check the sequence, then caption it greedily."""
        try:
            seq, _ = gl.check_caption(request, self.limits, self.catalogue, self.roots)
            self._with_points(seq)
            with self._lm_lock:
                response.captions = [self.runtime.caption(seq)]
            response.error_code = SUCCESS
        except HOIError as exc:
            response.error_code, response.error_message = exc.code, lim.clip(exc.message)
        except Exception:  # noqa: BLE001 - a node stays up on any bug
            response.error_code, response.error_message = INTERNAL_ERROR, _log_bug(
                self, "caption_hoi")
        return response

    # ------------------------------------------------------------ the goals
    def _check_generate(self, goal: Any) -> gl.GenerateRequest:
        return gl.check_generate(goal, self.limits, self.catalogue,
                                 self.get_parameter("default_temperature").value,
                                 self.get_parameter("default_candidates").value)

    def _check_complete(self, goal: Any) -> gl.CompleteRequest:
        return gl.check_complete(goal, self.limits, self.catalogue, self.roots,
                                 self.runtime.completion_known_frames)

    def _tokens_total(self, req: gl.GenerateRequest) -> int:
        """Estimate the tokens of all samples: a triplet per step, plus each window's markers."""
        steps = self.runtime.language().steps_for(req.duration)
        if steps is None:
            return 0
        windows = -(-steps // self.runtime.language().cfg.max_steps)
        return req.num_samples * req.candidates * (3 * steps + 3 * windows)

    def _object_spec(self, obj: gl.ObjectRequest) -> Optional[dict]:
        """Return the spec of the goal's object: a mesh written under ``mesh_dir``, or None."""
        if obj.vertices is None:
            if obj.scale == 1.0:
                return None
            from ..core import objects

            return objects.get_object(obj.object_id, scale=obj.scale).spec()
        path = write_mesh_file(obj.vertices, obj.triangles, self.mesh_dir)
        return {"kind": "mesh", "object_id": "mesh", "path": path, "scale": obj.scale}

    def _run_generate(self, handle: Any, result: Any, stop: "StopCheck") -> None:
        req = self._check_generate(handle.request)  # parameters may have changed since
        feedback = TokenFeedback(handle, self._tokens_total(req),
                                 self.get_parameter("feedback_period_s").value)
        feedback.publish("language_model")
        with self._lm_lock:
            stop()
            seqs = self._stoppable(stop, lambda: self.runtime.generate(
                req.text, object_id=req.obj.object_id or None,
                object_spec=self._object_spec(req.obj), duration=req.duration,
                num_samples=req.num_samples, seed=req.seed, temperature=req.temperature,
                callback=feedback.token, should_stop=stop.stopped,
                candidates=req.candidates, hands=req.hands))
        stop()  # a goal canceled while decoding still ends CANCELED
        feedback.publish("publishing", req.num_samples - 1)
        result.sequences = self._publish(seqs)
        result.error_code = SUCCESS

    def _run_complete(self, handle: Any, result: Any, stop: "StopCheck") -> None:
        req = self._check_complete(handle.request)
        self._with_points(req.sequence)
        handle.publish_feedback(CompleteHOI.Feedback(stage="language_model"))
        with self._lm_lock:
            stop()
            done = self._stoppable(stop, lambda: self.runtime.complete(
                req.sequence, req.mode, seed=req.seed,
                temperature=self.get_parameter("default_temperature").value, text=req.text))
        stop()  # the facade's completion has no cancel hook: checked before and after
        handle.publish_feedback(CompleteHOI.Feedback(stage="publishing"))
        result.sequence = self._publish([done])[0]
        result.error_code = SUCCESS

    @staticmethod
    def _stoppable(stop: "StopCheck", work: Callable[[], Any]) -> Any:
        """Run ``work``; an error after a cancel (half-generated codes) is the cancel."""
        try:
            return work()
        except Exception:  # noqa: BLE001 - re-raised unless the goal was canceled
            stop()
            raise

    def _publish(self, seqs: List[Any]) -> List[Any]:
        """Publish each sequence on ``hoi_sequence`` and all of them on ``hoi_markers``."""
        frame_id = self.get_parameter("frame_id").value
        stamp = self.get_clock().now().to_msg()
        msgs, specs = [], []
        for k, seq in enumerate(seqs):
            msg = conv.sequence_to_msg(seq, stamp, frame_id)
            self.sequence_pub.publish(msg)
            msgs.append(msg)
            specs += markers.sequence_markers(
                seq, self._object_model(seq), self.get_parameter("marker_frames").value,
                self.get_parameter("max_marker_triangles").value, f"sample_{k}")
        self.marker_pub.publish(markers.to_marker_array(specs, frame_id, stamp))
        return msgs

    def _object_model(self, seq: Any) -> Any:
        """Build the sequence's object (its checked spec, else its library id)."""
        try:
            return self.runtime.object_for(seq.object_id, seq.meta.get("object_spec"))
        except HOIError as exc:
            raise HOIError(lim.clip(exc.message), "sequence.object_spec_json", exc.code) \
                from None
        except (ValueError, TypeError, KeyError, OverflowError, ZeroDivisionError) as exc:
            raise InvalidInput(f"cannot build the object: {lim.clip(exc, 200)}",
                               "sequence.object_spec_json") from None

    def _with_points(self, seq: Any) -> None:
        """Give a received sequence its object's surface samples (the tokenizer reads them)."""
        if seq.object_points is None:
            count = self.runtime.language().tokenizer.config.num_points
            points, normals = self._object_model(seq).sample_surface(count, seed=0)[:2]
            seq.object_points, seq.object_normals = points, normals


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``hoigpt_generator``."""
    return exit_process(run_node(GeneratorNode, NODE_NAME, args))


if __name__ == "__main__":
    sys.exit(main())
