"""``hoigpt record OUT.mcap`` and ``hoigpt caption-bag IN.mcap``: MCAP for Foxglove.

* ``hoigpt record OUT.mcap [--domain N] [--topics plan,joint_trajectory] [--duration S]``
  subscribes (rclpy) to the plans (``plan``, ``hoi_sequence``), markers
  (``hoi_markers``), trajectories (``joint_trajectory``), reports
  (``verification_report``), captions (``caption``, ``caption_segment``) and observed
  frames (``observed_frames``) and writes every message as it arrives (CDR, as
  published) with its ROS 2 message definition embedded (``ros2msg`` schemas with their
  dependencies), so Foxglove and ``mcap_ros2`` decode the file without ROS. It stops
  after ``--duration`` seconds or at SIGINT; the file is complete either way.
* ``hoigpt caption-bag IN.mcap [--topic observed_frames] [--object box] [--json]``
  reads the ``hoigpt_msgs/msg/HOIFrame`` messages of one topic, segments them with
  :mod:`hoigpt_ros.runtime.segmentation` (the captioner node's rule and defaults) and
  prints one caption per segment. A frame whose time goes back starts a new stream, as
  in the node; malformed frames are skipped and counted.

Errors (exit 2, ``error [code]: field: message``): a missing or unreadable file
(``path``), an output whose folder is missing (``out``), a bag without the topic or
with another message type on it (``topic``), an unknown topic name (``topics``).
Files are written only at the path given.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import signal
import sys
import threading
import time
from typing import Any, Dict, Iterator, List, Optional, Tuple

from ..core.errors import HOIError, InvalidInput

HOI_FRAME = "hoigpt_msgs/msg/HOIFrame"
TOPICS: Dict[str, str] = {  # what ``record`` subscribes to by default: topic -> type
    "plan": "hoigpt_msgs/msg/HOISequence",
    "hoi_sequence": "hoigpt_msgs/msg/HOISequence",
    "hoi_markers": "visualization_msgs/msg/MarkerArray",
    "joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "verification_report": "hoigpt_msgs/msg/VerificationReport",
    "caption": "std_msgs/msg/String",
    "caption_segment": "hoigpt_msgs/msg/HOISequence",
    "observed_frames": HOI_FRAME,
}
SEPARATOR = "=" * 80  # between the definitions of a concatenated ros2msg schema
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
              "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}


# ------------------------------------------------------------ definitions
def _msg_file(type_name: str) -> str:
    from ament_index_python.packages import (PackageNotFoundError,
                                             get_package_share_directory)

    pkg, _, name = type_name.split("/")
    try:
        path = os.path.join(get_package_share_directory(pkg), "msg", f"{name}.msg")
    except PackageNotFoundError:
        raise InvalidInput(f"no package {pkg!r} for {type_name}", "topics") from None
    if not os.path.isfile(path):
        raise InvalidInput(f"no definition {path} for {type_name}", "topics")
    return path


def _dependencies(type_name: str, text: str) -> List[str]:
    """Message types that the fields of ``text`` (a .msg of ``type_name``) name."""
    pkg = type_name.split("/")[0]
    out = []
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if len(words) < 2 or "=" in words[1] or "=" in words[0]:
            continue  # blank, comment or constant
        base = words[0].split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVES:
            continue
        dep_pkg, _, name = base.rpartition("/")
        out.append(f"{dep_pkg or pkg}/msg/{name}")
    return out


def message_definition(type_name: str) -> str:
    """Return the concatenated ros2msg definition of ``type_name`` (as rosbag2 writes it)."""
    with open(_msg_file(type_name)) as fh:
        main = fh.read()
    parts, seen = [main.rstrip("\n")], {type_name}
    todo = _dependencies(type_name, main)
    while todo:
        dep = todo.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        with open(_msg_file(dep)) as fh:
            text = fh.read()
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip()}")
        todo += _dependencies(dep, text)
    return "\n".join(parts) + "\n"


def message_class(type_name: str) -> Any:
    """Import the rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        raise InvalidInput(f"cannot import {type_name}", "topics") from None


class McapRecorder:
    """An MCAP file of ROS 2 CDR messages with their definitions (``mcap`` writer)."""

    def __init__(self, path: str) -> None:
        from mcap.writer import CompressionType, Writer

        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise InvalidInput(f"no such folder: {folder}", "out")
        self.path = path
        self._file = open(path, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="hoigpt record")
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._lock = threading.Lock()
        self.counts: Dict[str, int] = {}

    def channel(self, topic: str, type_name: str) -> int:
        """Register ``topic`` with the definition of ``type_name``; return its channel id."""
        with self._lock:
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    type_name, "ros2msg", message_definition(type_name).encode())
            if topic not in self._channels:
                self._channels[topic] = self._writer.register_channel(
                    topic, "cdr", self._schemas[type_name])
                self.counts[topic] = 0
            return self._channels[topic]

    def write(self, topic: str, data: bytes, log_time_ns: Optional[int] = None) -> None:
        """Append one serialized message of a registered topic."""
        stamp = time.time_ns() if log_time_ns is None else int(log_time_ns)
        with self._lock:
            self._writer.add_message(self._channels[topic], stamp, bytes(data), stamp,
                                     self.counts[topic])
            self.counts[topic] += 1

    def close(self) -> None:
        """Write the summary and close the file."""
        with self._lock:
            if not self._file.closed:
                self._writer.finish()
                self._file.close()


# ------------------------------------------------------------------ record
def _topics(text: str) -> Dict[str, str]:
    """``--topics``: names of :data:`TOPICS` or ``name:pkg/msg/Type``, comma separated."""
    if not text:
        return dict(TOPICS)
    out = {}
    for item in (t.strip() for t in text.split(",") if t.strip()):
        name, _, type_name = item.partition(":")
        type_name = type_name or TOPICS.get(name.lstrip("/"), "")
        if type_name.count("/") != 2:
            raise InvalidInput(f"unknown topic {name!r}: give name:pkg/msg/Type or one of "
                               f"{', '.join(TOPICS)}", "topics")
        out[name] = type_name
    return out


def _record(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    topics = _topics(args.topics)
    classes = {name: message_class(t) for name, t in topics.items()}
    recorder = McapRecorder(args.out)
    for name, type_name in topics.items():
        recorder.channel(name, type_name)
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=args.domain)
    node = rclpy.create_node("hoigpt_record", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    for name in topics:
        node.create_subscription(classes[name], name,
                                 lambda data, topic=name: recorder.write(topic, data),
                                 qos, raw=True)
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    deadline = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    print(f"recording {', '.join(topics)} on domain {args.domain} to {args.out}",
          file=sys.stderr)
    try:
        while not stop.is_set() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        signal.signal(signal.SIGINT, previous)
        node.destroy_node()
        rclpy.shutdown(context=context)
        recorder.close()
    total = sum(recorder.counts.values())
    print(f"{args.out}: {total} messages " + json.dumps(recorder.counts))
    return 0


# ------------------------------------------------------------- caption-bag
def read_frames(path: str, topic: str) -> Iterator[Tuple[int, Any]]:
    """Yield ``(index, HOIFrame)`` of ``topic`` in ``path``; errors name the file or topic."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from hoigpt_msgs.msg import HOIFrame

    if not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", "path")
    with open(path, "rb") as fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
        except (McapError, ValueError, EOFError) as exc:
            raise InvalidInput(f"{path} is not a readable MCAP file ({exc})", "path") from None
        channels = {} if summary is None else summary.channels
        found = [c for c in channels.values() if c.topic.lstrip("/") == topic.lstrip("/")]
        if not found:
            names = sorted({c.topic for c in channels.values()})
            raise InvalidInput(f"{path} has no topic {topic!r} (it has: "
                               f"{', '.join(names) or 'none'})", "topic")
        schema = summary.schemas.get(found[0].schema_id)
        if schema is None or schema.name != HOI_FRAME:
            raise InvalidInput(f"{topic!r} in {path} holds "
                               f"{schema.name if schema else 'unknown'} messages, not "
                               f"{HOI_FRAME}", "topic")
        try:
            for i, (_, _, message) in enumerate(reader.iter_messages(topics=[found[0].topic])):
                yield i, deserialize_message(message.data, HOIFrame)
        except McapError as exc:
            raise InvalidInput(f"{path} is damaged: {exc}", "path") from None


def bag_observations(path: str, topic: str) -> Tuple[List[List[Any]], List[str]]:
    """Observed frames of a bag, split into streams where time goes back; and the errors."""
    from ..nodes import conversions as conv
    from ..nodes import limits as lim

    streams: List[List[Any]] = [[]]
    errors = []
    for i, frame in read_frames(path, topic):
        current = streams[-1]
        try:
            obs = conv.frame_to_observation(frame, f"{topic}[{i}]",
                                            current[-1] if current else None)
            lim.check_observation(obs, f"{topic}[{i}]")
        except HOIError as exc:
            errors.append(exc.message)
            continue
        if current and obs.time <= current[-1].time:
            streams.append([])
        streams[-1].append(obs)
    return [s for s in streams if s], errors


def caption_bag(path: str, topic: str, object_id: str, model: Optional[str] = None):
    """Segment and caption the HOIFrames of a bag: ``[(Segment, caption)]`` and the errors."""
    from ..runtime import segmentation as sg
    from ..runtime.facade import Runtime

    runtime = Runtime(model or None)
    obj = runtime.object_for(object_id)
    streams, errors = bag_observations(path, topic)
    out = []
    for observations in streams:
        for segment, seq in sg.segment_observations(observations, obj):
            out.append((segment, runtime.caption(seq)))
    return out, errors


def _caption_bag(args: argparse.Namespace) -> int:
    captions, errors = caption_bag(args.path, args.topic, args.object, args.model)
    if args.json:
        print(json.dumps({"path": args.path, "topic": args.topic, "skipped_frames":
                          len(errors), "segments": [dict(s.to_dict(), caption=c)
                                                    for s, c in captions]}, indent=2))
    else:
        for segment, caption in captions:
            print(f"{segment.start_time:7.2f}-{segment.end_time:7.2f} s  ({segment.hands})  "
                  f"{caption}")
        if not captions:
            print("no action segment found")
    if errors:
        print(f"skipped {len(errors)} malformed frame(s); first: {errors[0]}", file=sys.stderr)
    return 0


def register(subparsers: Any) -> None:
    """Add the ``record`` and ``caption-bag`` subcommands."""
    p = subparsers.add_parser(
        "record", help="record plans, markers, trajectories, reports and captions to MCAP",
        description="Subscribe to the HOIGPT topics and write them to OUT.mcap with their "
        "ROS 2 message definitions (Foxglove opens it). Stops at SIGINT or --duration.")
    p.add_argument("out", metavar="OUT.mcap", help="file to write")
    p.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", 0)),
                   help="ROS domain id (default: $ROS_DOMAIN_ID or 0)")
    p.add_argument("--topics", default="", help="comma-separated topics, each a name of the "
                   f"defaults ({', '.join(TOPICS)}) or name:pkg/msg/Type (default: all)")
    p.add_argument("--duration", type=float, default=0.0,
                   help="seconds to record (0: until SIGINT)")
    p.set_defaults(func=_record)
    p = subparsers.add_parser(
        "caption-bag", help="segment and caption the HOIFrames recorded in an MCAP file",
        description="Read hoigpt_msgs/HOIFrame messages from IN.mcap, segment them into "
        "actions (the captioner node's rule) and print one caption per segment.")
    p.add_argument("path", metavar="IN.mcap", help="recorded file")
    p.add_argument("--topic", default="observed_frames", help="topic of the HOIFrames")
    p.add_argument("--object", default="box", help="library object the frames show")
    p.add_argument("--model", default=None, help="model directory (default: embedded)")
    p.add_argument("--json", action="store_true", help="print the segments as JSON")
    p.set_defaults(func=_caption_bag)
