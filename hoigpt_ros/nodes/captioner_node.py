"""The captioner node: observed HOI frames -> action segments -> captions.

Interfaces (relative names):
  * subscribes ``observed_frames`` (hoigpt_msgs/HOIFrame): a tracker's stream, each hand
    as a MANO-style pose or as 21 keypoints (fitted with the hand IK). A frame is
    checked on arrival (finite numbers, unit quaternions, 0 or 21 keypoints, positions
    within +-10 m); a bad one is dropped, counted in ``status`` and logged naming the
    field. A frame whose time is not after the previous one starts a new stream (the
    tracker restarted): the old one is segmented to its end first;
  * publishes per segment (:mod:`hoigpt_ros.runtime.segmentation`, the rule there) a
    caption on ``caption`` (std_msgs/String) and the segment on ``caption_segment``
    (hoigpt_msgs/HOISequence, the caption in ``captions``);
  * service ``caption_hoi`` (hoigpt_msgs/CaptionHOI): an empty ``sequence`` captions the
    buffered window (the last ``window_s`` seconds), a given one that sequence (MANO
    poses or keypoints; checked against the limits: frames, rate, duration, size,
    strings, the object under the file roots). Errors: INVALID_INPUT naming the field,
    UNKNOWN_OBJECT, MODEL_ERROR, INTERNAL_ERROR (a bug; the node stays up). Captions are
    greedy: ``num_captions`` above 1 and ``sample`` are INVALID_INPUT;
  * ``status`` (std_msgs/String, JSON, latched): ``state`` ``starting`` -> ``ready`` ->
    ``shutting_down``, with ``buffered_frames``, ``segments``, ``rejected_frames``,
    ``last_rejection`` and the limits. Ready means the models are loaded and warm.
Parameters: :data:`PARAMETERS` (descriptions, ranges) and ``config/captioner_node.yaml``.
A stream silent for ``flush_after_s`` is ended, so its last segment is captioned.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from typing import Any, Dict, List, Optional, Tuple

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from std_msgs.msg import String

from hoigpt_msgs.msg import HOIFrame
from hoigpt_msgs.msg import HOISequence as HOISequenceMsg
from hoigpt_msgs.srv import CaptionHOI

from ..core.errors import (INTERNAL_ERROR, INVALID_INPUT, MODEL_ERROR, SUCCESS,
                           UNKNOWN_OBJECT, HOIError, InvalidInput)
from ..runtime import segmentation as sg
from ..runtime.facade import Runtime
from . import conversions as conv
from . import limits as lim
from .generator_limits import check_caption_options
from .file_roots import FileRoots
from .spin import StatusPublisher, declare_parameters, exit_process, latched_qos, run_node

SERVICE_CODES = (SUCCESS, INVALID_INPUT, UNKNOWN_OBJECT, MODEL_ERROR, INTERNAL_ERROR)
LOG_EVERY_S = 5.0  # a flood of bad frames logs one line per this many seconds
P = lim.ParamSpec

PARAMETERS: Dict[str, lim.ParamSpec] = {
    "model_dir": lim.PARAMETERS["model_dir"],
    "object_id": P("box", "Library object the observed stream shows (its point cloud "
                   "conditions the tokenizer; distances use its shape); read once at start."),
    "object_spec_json": P("", "Object spec JSON of the observed object instead of "
                          "object_id (procedural, or a mesh under allowed_dirs); read once "
                          "at start."),
    "frame_id": P("world", "Frame of published segments."),
    "allowed_dirs": P([], "Directories (besides the package share and config/) under "
                      "which object specs may name meshes."),
    "window_s": P(30.0, "Seconds of observed frames kept (what caption_hoi captions for an "
                  "empty request); holds max_segment_s + min_idle_s.", 1.0, 600.0),
    "min_segment_s": P(0.5, "Shortest segment (s); a shorter piece joins the next one or "
                       "is dropped before an idle gap.", 0.05, 60.0),
    "max_segment_s": P(10.0, "Longest segment (s); a longer one is cut at its least "
                       "active frame.", 0.5, 300.0),
    "min_idle_s": P(0.4, "Stillness (s) that ends a segment.", 0.05, 10.0),
    "hand_idle_speed": P(0.04, "Wrist speed (m/s) below which a hand is still.", 0.001,
                         10.0),
    "object_idle_speed": P(0.02, "Object speed (m/s) below which it is still.", 0.001,
                           10.0),
    "object_idle_rotation": P(0.3, "Object rotation / articulation speed (rad/s) below "
                              "which it is still.", 0.01, 100.0),
    "lift_height_m": P(0.02, "Rise above its lowest height (m) at which the object counts "
                       "as held.", 0.001, 1.0),
    "contact_distance_m": P(0.01, "Keypoint-to-surface distance (m) that counts as contact "
                            "(besides the tracker's in_contact).", 0.0, 0.2),
    "fit_iterations": P(60, "Adam steps of the hand IK fit of keypoint hands.", 0, 1000),
    "segment_period_s": P(0.25, "How often the stream is segmented (s).", 0.01, 10.0),
    "flush_after_s": P(1.0, "A stream silent this long (s) is ended and its last segment "
                       "captioned.", 0.1, 60.0),
    "max_frames": P(1800, "Most frames in a caption_hoi request's sequence.", 2, 100000),
    "max_duration_s": lim.PARAMETERS["max_duration_s"],
    "min_fps": lim.PARAMETERS["min_fps"],
    "max_fps": lim.PARAMETERS["max_fps"],
    "max_string_length": P(256, "Longest name string (object ids, frame_id, a caption).",
                           16, 65536),
    "max_text_length": lim.PARAMETERS["max_text_length"],
    "max_json_length": lim.PARAMETERS["max_json_length"],
    "max_json_depth": lim.PARAMETERS["max_json_depth"],
    "max_captions": P(16, "Most captions in a request's sequence.", 0, 10000),
    "max_message_mb": P(16.0, "Largest caption_hoi request, estimated serialized size "
                        "(MB).", 0.1, 1024.0),
    "max_file_bytes": P(10 * 1024 * 1024, "Largest mesh an object spec may name (bytes).",
                        1024, 1024 * 1024 * 1024),
}


def _share_dirs() -> List[str]:
    from ..resources import share_roots

    return [str(root / sub) for root in share_roots() for sub in ("config", "sim")]


class CaptionerNode(Node):
    """Thin ROS wiring around the stream segmenter and :meth:`Runtime.caption`."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("hoigpt_captioner", **node_options)
        values = declare_parameters(self, PARAMETERS)
        self.status = StatusPublisher(self)
        self.status.publish("starting", node=self.get_fully_qualified_name())
        self.limits = lim.Limits.from_values(values)
        self.config = sg.SegmentationConfig.from_values(values)
        self.frame_id = values["frame_id"]
        self.roots = FileRoots.from_dirs(_share_dirs() + lim.dirs_value(values["allowed_dirs"]),
                                         self.limits.max_file_bytes)
        self.catalogue = self._catalogue()
        self.runtime = Runtime(values["model_dir"] or None)
        self.obj = self._object(values["object_id"], values["object_spec_json"],
                                "object_spec_json")
        self.stream = sg.StreamSegmenter(self.config, self.obj)
        self._stream_lock = threading.Lock()  # the stream: frames in, segments out
        self._model_lock = threading.Lock()  # Runtime is not thread-safe
        self._pending: List[Tuple[sg.Segment, Any]] = []
        self._last_frame = None  # (wall time, Observation) of the newest frame
        self._counts = {"segments": 0, "rejected_frames": 0}
        self._last_log = 0.0
        self._stopping = threading.Event()
        self._busy = 0
        self._warm_up()

        self.caption_pub = self.create_publisher(String, "caption", 10)
        self.segment_pub = self.create_publisher(HOISequenceMsg, "caption_segment",
                                                 latched_qos(10))
        self.create_subscription(HOIFrame, "observed_frames", self.on_frame, 1000,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.create_timer(float(values["segment_period_s"]), self.on_timer,
                          callback_group=MutuallyExclusiveCallbackGroup())
        self.flush_after_s = float(values["flush_after_s"])
        self.create_service(CaptionHOI, "caption_hoi", self.on_caption,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self._publish_status("ready", limits=dict(vars(self.limits)),
                             segmentation=dict(vars(self.config)),
                             model_dir=self.runtime.model_dir, object_id=self.obj.id)
        self.get_logger().info(f"ready (model_dir={self.runtime.model_dir}, object="
                               f"{self.obj.id}, window_s={self.config.window_s:g})")

    # ------------------------------------------------------------- start-up
    def _catalogue(self) -> lim.Catalogue:
        from ..core import objects

        return lim.Catalogue((), tuple(objects.list_objects()))

    def _object(self, object_id: str, spec_json: str, field: str):
        """Build the object of a request or the parameters: a checked spec, else a library id."""
        spec = None
        if spec_json:
            spec = lim.check_object_spec(lim.parse_json(spec_json, field, self.limits), field,
                                         self.limits, self.catalogue, self.roots)
        elif object_id not in self.catalogue.objects:
            raise HOIError(f"unknown object {lim.shown(object_id)}; known: "
                           f"{', '.join(self.catalogue.objects)}",
                           field.replace("object_spec_json", "object_id"), UNKNOWN_OBJECT)
        try:
            return self.runtime.object_for(object_id, spec)
        except HOIError as exc:
            raise HOIError(lim.clip(exc.message), field, exc.code) from None
        except (ValueError, TypeError, KeyError, OverflowError, ZeroDivisionError) as exc:
            raise InvalidInput(f"cannot build the object: {lim.clip(exc, 200)}", field) from None

    def _warm_up(self) -> None:
        """Caption a still sequence once, so the first segment pays no model loading."""
        from ..core.sequence import rest_sequence

        seq = rest_sequence(16, object_id=self.obj.id)
        seq.object_points, seq.object_normals = sg.surface_samples(self.obj)
        self.runtime.caption(seq)

    # --------------------------------------------------------------- status
    def _publish_status(self, state: Optional[str] = None, **fields: Any) -> None:
        self.status.publish(state, buffered_frames=len(self.stream), **self._counts, **fields)

    def begin_shutdown(self) -> None:
        """SIGINT / SIGTERM: stop captioning new segments; answer what runs."""
        self._stopping.set()
        self._publish_status("shutting_down")
        self.get_logger().info("shutting down")

    def idle(self) -> bool:
        """Whether no caption is being computed."""
        return self._busy == 0

    # --------------------------------------------------------------- stream
    def on_frame(self, msg: HOIFrame) -> None:
        """Check and buffer one observed frame (a new stream when its time goes back)."""
        try:
            with self._stream_lock:
                previous = self._last_frame[1] if self._last_frame else None
                obs = conv.frame_to_observation(msg, "observed_frames", previous)
                lim.check_observation(obs, "observed_frames")
                last = self.stream.last_time
                if last is not None and obs.time <= last:
                    self._pending += self.stream.flush()
                    self.stream.reset()
                self.stream.push(obs)
                self._last_frame = (time.monotonic(), obs)
        except HOIError as exc:
            self._reject_frame(exc)

    def _reject_frame(self, exc: HOIError) -> None:
        self._counts["rejected_frames"] += 1
        reason = f"{exc.field}: {lim.clip(exc.message, 200)}"
        self._publish_status(last_rejection=reason)
        now = time.monotonic()
        if now - self._last_log > LOG_EVERY_S:
            self._last_log = now
            self.get_logger().warning(f"observed frame dropped ({self._counts['rejected_frames']}"
                                      f" so far): {reason}")

    def on_timer(self) -> None:
        """Segment the stream; caption and publish every segment that closed."""
        if self._stopping.is_set():
            return
        try:
            with self._stream_lock:
                silent = (self._last_frame is not None
                          and time.monotonic() - self._last_frame[0] > self.flush_after_s)
                closed = self._pending + (self.stream.flush() if silent else self.stream.poll())
                self._pending = []
                if silent:
                    self._last_frame = None
            for segment, seq in closed:
                self._publish_segment(segment, seq)
        except Exception:  # noqa: BLE001 - a bug must not take the node down
            self.get_logger().error("segmenting failed:\n" + lim.clip(traceback.format_exc(),
                                                                      4000))

    def _publish_segment(self, segment: sg.Segment, seq) -> None:
        caption = self._caption(seq)
        seq.captions = [caption]
        msg = conv.sequence_to_msg(seq, self.get_clock().now().to_msg(), self.frame_id)
        self.segment_pub.publish(msg)
        self.caption_pub.publish(String(data=caption))
        self._counts["segments"] += 1
        self._publish_status()
        self.get_logger().info(f"segment {segment.start_time:.2f}-{segment.end_time:.2f} s "
                               f"({segment.hands}): {caption}")

    def _caption(self, seq) -> str:
        self._busy += 1
        try:
            with self._model_lock:
                return self.runtime.caption(seq)
        finally:
            self._busy -= 1

    # -------------------------------------------------------------- service
    def on_caption(self, request, response):
        """Caption the given sequence, or the buffered window for an empty one."""
        try:
            seq = self._request_sequence(request)
            response.captions = [self._caption(seq)]
            response.error_code, response.error_message = SUCCESS, ""
        except HOIError as exc:
            code = exc.code if exc.code in SERVICE_CODES else INVALID_INPUT
            response.error_code = code
            response.error_message = lim.clip(f"{exc.field}: {exc.message}" if exc.field
                                              else exc.message)
        except Exception:  # noqa: BLE001 - the node stays up on any bug
            self.get_logger().error("caption_hoi failed:\n" + lim.clip(traceback.format_exc(),
                                                                       4000))
            response.error_code = INTERNAL_ERROR
            response.error_message = "internal error (see the node log)"
        return response

    def _request_sequence(self, request):
        check_caption_options(request)
        msg = request.sequence
        if not msg.frames:
            with self._stream_lock:
                seq = self.stream.window()
            if seq is None:
                raise InvalidInput("is empty and no observed frame is buffered yet",
                                   "sequence.frames")
            return seq
        lim.check_sequence_message(msg, self.limits, self.catalogue, self.roots)
        obj = self.obj
        if msg.object_spec_json or msg.object_id:
            obj = self._object(msg.object_id, msg.object_spec_json, "sequence.object_spec_json")
        observations = conv.msg_to_observations(msg)
        for i, obs in enumerate(observations):
            lim.check_observation(obs, f"sequence.frames[{i}]")
        seq = sg.sequence_from_observations(observations, obj, self.config)
        lim.check_sequence(seq)
        return seq


def main(args=None) -> int:
    """Console script ``hoigpt_captioner``."""
    return exit_process(run_node(CaptionerNode, "hoigpt_captioner", args))


if __name__ == "__main__":
    sys.exit(main())
